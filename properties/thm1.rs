//! Theorem 1: "In an MDP with deterministic transitions, a Lyapunov policy (Def. 3) is a reliable
//! policy (Def. 2)" — as printed (`thm1.literal`, refuted by search below), and the proved variant
//! `thm1.reachable` (closed-loop Lyapunov decrease on `Reach_π(D ∩ G)` ⇒ reliable, any MDP).

use crate::r#gen::{self as g, Shape};
use luc::certificate::ClaimId;
use luc::mdp::{Instance, dataset_states};
use luc::num::{Rational, Scalar, Tri};
use luc::theory::lyapunov::check_lyapunov;
use luc::theory::region::reliable_region;
use luc::theory::reliable::check_reliable;
use luc::theory::thm1::{LiteralVerdict, ReachableVerdict, literal, reachable};
use proptest::prelude::*;

/// The literal and the reachable verdicts of Theorem 1 on an instance.
fn thm1<S: Scalar>(inst: &Instance<S>) -> (LiteralVerdict, ReachableVerdict<S>, Vec<usize>) {
    let tol = 1e-9;
    let c = inst.threshold.clone().unwrap();
    let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
    let zp = inst.zeta_pi();
    let g = reliable_region(zp.clone(), c.clone(), tol);
    let def2 = check_reliable(&inst.mdp, &inst.policy, &g, &d, 0);
    let def3 = check_lyapunov(&inst.mdp, &inst.policy, &zp, &c, &d, tol);
    let lit = literal(&inst.mdp, &def3, &def2, &d);
    let reach = reachable(&inst.mdp, &inst.policy, &zp, &def2, &d, tol);
    (lit, reach, d)
}

/// Whether an instance refutes Theorem 1 as printed.
pub fn literal_counterexample(inst: &Instance<Rational>) -> bool {
    thm1(inst).0.implication.counterexample
}

/// Case budget of the search for a counterexample to the literal Theorem 1.
const LITERAL_BUDGET: u32 = 1000;
const LITERAL_FIXTURE: &str = "fixtures/counterexamples/thm1-literal.json";

fn literal_search() -> g::Found {
    g::search(
        g::instances(Shape::general().deterministic()),
        LITERAL_BUDGET,
        g::SEARCH_SEED,
        literal_counterexample,
    )
    .unwrap_or_else(|| {
        panic!("no counterexample to the literal Theorem 1 in {LITERAL_BUDGET} cases")
    })
}

proptest! {
    #![proptest_config(g::config("properties/regressions/thm1.txt", 512))]

    /// `thm1.reachable` (proved in theory/thm1.md): if `ζ(s',π) ≤ ζ(s,π)` for every `s` reachable
    /// from `D ∩ G`, `â ∈ supp π(·|s)`, `s' ∈ supp P(·|s,â)`, then π is reliable — on deterministic
    /// and stochastic MDPs, exact. The checker's hypothesis is also checked against a direct
    /// evaluation over the brute-force reachable set, and `dataset_closed` against D.
    #[test]
    fn thm1_reachable_is_never_refuted(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let (_, r, _) = thm1(inst);
        prop_assert!(!r.implication.counterexample);
        prop_assert_ne!(r.implication.holds, Tri::False);
        prop_assert!(r.implication.applicable);

        let n = inst.mdp.n_states;
        let (g, d) = (g::naive_in_g(inst), g::naive_in_d(inst));
        let zp = g::naive_zeta_pi(inst);
        let starts: Vec<usize> = (0..n).filter(|&s| d[s] && g[s]).collect();
        let dist = g::layered_reach(inst, &starts);
        let reach: Vec<usize> = (0..n).filter(|&s| dist[s].is_some()).collect();
        let hyp = reach.iter().all(|&s| g::moves(inst, s).iter().all(|&(_, t)| zp[t] <= zp[s]));
        prop_assert_eq!(r.implication.hypothesis, Tri::from_bool(hyp));
        prop_assert_eq!(r.violations.is_empty(), hyp);
        prop_assert_eq!(r.dataset_closed, reach.iter().all(|&s| d[s]));
        if hyp {
            prop_assert_eq!(r.implication.conclusion, Tri::True);
        }
    }

    /// `thm1.reachable` in `f64` (tolerance 1e-9) is never refuted either: a chain of decided
    /// decreases from a start surely in G never ends surely outside G.
    #[test]
    fn f64_thm1_reachable_is_never_refuted(case in g::mixed(Shape::general())) {
        let (_, r, _) = thm1(&g::to_f64(&case.0));
        prop_assert!(!r.implication.counterexample);
        prop_assert_ne!(r.implication.holds, Tri::False);
    }

    /// Theorem 1 as printed, on its own terms: it applies exactly to deterministic MDPs; its
    /// hypothesis is Def. 3 and its conclusion Def. 2. On a counterexample the exit trajectory
    /// passes through a state outside D before leaving G — where Def. 3 (2) was never required,
    /// the step of the proof (Eq. 13) that fails — and `trajectory_states_outside_d` lists
    /// exactly the exit's states outside D.
    #[test]
    fn thm1_literal_is_def3_implies_def2(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let c = g::threshold(inst);
        let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
        let region = reliable_region(inst.zeta_pi(), c.clone(), 1e-9);
        let def2 = check_reliable(&inst.mdp, &inst.policy, &region, &d, 0);
        let def3 = check_lyapunov(&inst.mdp, &inst.policy, &inst.zeta_pi(), &c, &d, 1e-9);
        let lit = literal(&inst.mdp, &def3, &def2, &d);
        let imp = &lit.implication;
        prop_assert_eq!(imp.applicable, inst.mdp.is_deterministic());
        prop_assert_eq!(imp.hypothesis, def3.lyapunov);
        prop_assert_eq!(imp.conclusion, def2.holds);
        let cx = imp.applicable && imp.hypothesis == Tri::True && imp.conclusion == Tri::False;
        prop_assert_eq!(imp.counterexample, cx);
        prop_assert_eq!(imp.holds, if imp.applicable { Tri::from_bool(!cx) } else { Tri::Unknown });
        let dm = g::naive_in_d(inst);
        match &def2.exit {
            Some(t) => {
                let outside: Vec<usize> = t.states.iter().copied().filter(|&s| !dm[s]).collect();
                prop_assert_eq!(&lit.trajectory_states_outside_d, &outside);
                if cx {
                    let before_exit = &t.states[..t.states.len() - 1];
                    prop_assert!(before_exit.iter().any(|&s| !dm[s]), "exit {:?} stays in D = {:?}", t.states, d);
                }
            }
            None => prop_assert!(lit.trajectory_states_outside_d.is_empty()),
        }
    }

    /// The repair of Theorem 1 the checker documents: Def. 3 together with "every state reachable
    /// from `D ∩ G` is in D" (`dataset_closed`) implies reliability, on any MDP.
    #[test]
    fn lyapunov_and_dataset_closed_imply_reliable(case in g::mixed(Shape::general())) {
        let (lit, r, _) = thm1(&case.0);
        if lit.implication.hypothesis == Tri::True && r.dataset_closed {
            prop_assert_eq!(r.implication.hypothesis, Tri::True);
            prop_assert_eq!(lit.implication.conclusion, Tri::True);
        }
    }
}

/// Theorem 1 as printed is false: a proptest search over deterministic MDPs (2–10 states, 1–4
/// actions, fixed seed) finds a Lyapunov policy that is not reliable within the case budget, and
/// the instance it shrinks to is certified as a counterexample.
#[test]
fn literal_thm1_search_finds_counterexample() {
    literal_search().assert_refutes(ClaimId::Thm1Literal);
}

/// Regression: the committed counterexample to Theorem 1 as printed
/// (`fixtures/counterexamples/thm1-literal.json`, found by the search above) is certified as one:
/// π is a Lyapunov policy (Def. 3), it is not reliable (Def. 2), and the proved variant is not
/// refuted.
#[test]
fn thm1_literal_counterexample_fixture() {
    let inst = g::load_exact(LITERAL_FIXTURE);
    assert!(inst.mdp.is_deterministic());
    let rep = g::certify(&inst);
    let cert = &rep.certificate;
    assert_eq!(cert.claim(ClaimId::Thm1Literal).holds, Some(false));
    assert!(cert.claim(ClaimId::Thm1Literal).counterexample);
    assert_eq!(cert.claim(ClaimId::Def3Lyapunov).holds, Some(true));
    assert_eq!(cert.claim(ClaimId::Def2Reliable).holds, Some(false));
    assert!(!cert.claim(ClaimId::Thm1Reachable).counterexample);
    assert!(
        rep.certificate
            .summary
            .counterexamples
            .contains(&ClaimId::Thm1Literal)
    );
}

/// Rewrites `fixtures/counterexamples/thm1-literal.json` from the search (run with
/// `cargo test --test properties -- --ignored regenerate`).
#[test]
#[ignore = "writes fixtures/counterexamples/thm1-literal.json"]
fn regenerate_thm1_literal_fixture() {
    let f = literal_search();
    let description = format!(
        "Theorem 1 as printed fails: π is a Lyapunov policy (Def. 3 holds on D) but not reliable \
         (Def. 2): a trajectory from D ∩ G leaves D through a state where Def. 3 (2) is never \
         required, then leaves G. {}",
        f.provenance(
            "literal_thm1_search_finds_counterexample",
            "properties/thm1.rs",
            "deterministic MDPs of 2-10 states and 1-4 actions"
        )
    );
    g::write_fixture(
        &g::package_path(LITERAL_FIXTURE),
        "thm1-literal",
        description,
        &f.case.0,
    );
}
