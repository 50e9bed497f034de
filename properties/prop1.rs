//! Proposition 1 (existence): "if `sup_{s,a} π*(a|s)/π_β(a|s) ≤ C*` (coverage of the optimal
//! policy), a reliable policy exists" — refuted by search below — and the exact decision
//! procedure behind the checker: a reliable policy exists iff every `s ∈ D` outside the greatest
//! fixed point `W = νX.{ s : ∃a, ζ(s,a) ≤ c ∧ supp P(·|s,a) ⊆ X }` has an action with `ζ(s,a) > c`.

use crate::r#gen::{self as g, Shape};
use luc::certificate::ClaimId;
use luc::mdp::{Instance, dataset_states};
use luc::num::{Rational, Scalar, Tri};
use luc::theory::bellman::{Improvement, policy_iteration};
use luc::theory::prop1::{Prop1Verdict, check_prop1, invariant_set};
use proptest::prelude::*;

/// Prop. 1 on an instance, as the certificate runs it.
pub fn prop1<S: Scalar>(inst: &Instance<S>) -> Prop1Verdict<S> {
    let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
    let c = inst.threshold.clone().unwrap();
    check_prop1(&inst.mdp, &inst.zeta, &c, &inst.dataset, &d, 1e-9)
}

/// Whether an instance refutes Prop. 1: the coverage hypothesis holds, no reliable policy exists.
pub fn existence_counterexample(inst: &Instance<Rational>) -> bool {
    prop1(inst).implication.counterexample
}

/// `W` by the definition: start from `S` and remove, until nothing changes, every state with no
/// action `a` such that `ζ(s,a) ≤ c` and `supp P(·|s,a) ⊆ X`.
fn naive_w(inst: &Instance<Rational>) -> Vec<bool> {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let c = g::threshold(inst);
    let mut x = vec![true; n];
    loop {
        let next: Vec<bool> = (0..n)
            .map(|s| {
                x[s] && (0..m).any(|a| {
                    inst.zeta[s * m + a] <= c
                        && inst.mdp.transitions(s, a).iter().all(|&(t, _)| x[t])
                })
            })
            .collect();
        if next == x {
            return x;
        }
        x = next;
    }
}

const EXISTENCE_BUDGET: u32 = 1000;
const EXISTENCE_FIXTURE: &str = "fixtures/counterexamples/prop1-existence.json";

fn existence_search() -> g::Found {
    g::search(
        g::instances(Shape::general().with_reward()),
        EXISTENCE_BUDGET,
        g::SEARCH_SEED,
        existence_counterexample,
    )
    .unwrap_or_else(|| panic!("no counterexample to Prop. 1 in {EXISTENCE_BUDGET} cases"))
}

proptest! {
    #![proptest_config(g::config("properties/regressions/prop1.txt", 256))]

    /// The greatest fixed point `W` from `prop1::invariant_set` equals the naive
    /// iterate-until-stable computation; removal ranks are 0 exactly for states with no action of
    /// `ζ ≤ c`, and a removed pair's killer is a successor removed earlier.
    #[test]
    fn invariant_set_is_the_greatest_fixed_point(case in g::instances(Shape::general())) {
        let inst = &case.0;
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let c = g::threshold(inst);
        let (in_w, rank, killer, good) = invariant_set(&inst.mdp, &inst.zeta, &c, 1e-9);
        prop_assert_eq!(&in_w, &naive_w(inst));
        for s in 0..n {
            let any_good = (0..m).any(|a| inst.zeta[s * m + a] <= c);
            prop_assert_eq!(in_w[s], rank[s] == usize::MAX);
            if !in_w[s] {
                prop_assert_eq!(rank[s] == 0, !any_good, "state {}", s);
            }
            for a in 0..m {
                let k = s * m + a;
                prop_assert_eq!(good[k], Tri::from_bool(inst.zeta[k] <= c));
                if killer[k] != usize::MAX {
                    let t = killer[k];
                    prop_assert!(good[k].is_true());
                    prop_assert!(!in_w[t]);
                    prop_assert!(inst.mdp.support(s, a).contains(&(t as u32)));
                    if !in_w[s] {
                        prop_assert!(rank[t] < rank[s]);
                    }
                } else if good[k].is_true() && in_w[s] {
                    prop_assert!(inst.mdp.support(s, a).iter().all(|&t| in_w[t as usize]));
                }
            }
        }
        let v = prop1(inst);
        prop_assert_eq!(&v.invariant, &g::mask_to_list(&in_w));
    }

    /// Prop. 1's witness: whenever a reliable policy is said to exist, the witness replays as
    /// reliable (through Def. 2 and through an independent reachability check); when none is said
    /// to exist, there is a blocking state — in D, outside W, with every action of `ζ ≤ c`, each
    /// action killed by a successor removed earlier.
    #[test]
    fn prop1_witness_or_blocking_state(case in g::instances(Shape::general())) {
        let inst = &case.0;
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let c = g::threshold(inst);
        let v = prop1(inst);
        let d = g::naive_in_d(inst);
        let w = naive_w(inst);
        prop_assert_ne!(v.implication.conclusion, Tri::Unknown);
        if v.implication.conclusion == Tri::True {
            prop_assert_eq!(v.witness_reliable, Tri::True);
            let witness = v.witness.clone().expect("a witness");
            prop_assert!(g::naive_reliable_deterministic(inst, &witness), "witness {:?} is not reliable", witness);
            prop_assert!(v.blocking.is_empty());
        } else {
            prop_assert!(v.witness.is_none());
            prop_assert!(!v.blocking.is_empty());
            for b in &v.blocking {
                prop_assert!(d[b.state] && !w[b.state]);
                prop_assert!((0..m).all(|a| inst.zeta[b.state * m + a] <= c));
                prop_assert_eq!(b.killers.len(), m);
                for (a, &(t, r)) in b.killers.iter().enumerate() {
                    prop_assert!(t < n && !w[t]);
                    prop_assert!(inst.mdp.support(b.state, a).contains(&(t as u32)));
                    prop_assert!(r < b.rank);
                }
            }
        }
        // The verdict by definition: some s ∈ D \ W has every action of ζ ≤ c ⟺ none exists.
        let blocked = (0..n).any(|s| d[s] && !w[s] && (0..m).all(|a| inst.zeta[s * m + a] <= c));
        prop_assert_eq!(v.implication.conclusion, Tri::from_bool(!blocked));
    }

    /// Existence against brute force on tiny instances: a reliable policy exists iff one of the
    /// `|A|^|S|` deterministic policies is reliable (a reliable stochastic policy yields a
    /// deterministic one: keep an action of `ζ ≤ c` inside its reachable set, an action of
    /// `ζ > c` at the states of D outside it).
    #[test]
    fn prop1_existence_agrees_with_policy_enumeration(case in g::instances(Shape::tiny())) {
        let inst = &case.0;
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let any = g::all_deterministic_policies(n, m).iter().any(|p| g::naive_reliable_deterministic(inst, p));
        prop_assert_eq!(prop1(inst).implication.conclusion, Tri::from_bool(any));
    }

    /// π* for the coverage hypothesis: the exact Q from policy iteration satisfies the Bellman
    /// optimality equation `Q(s,a) = r(s,a) + γ Σ_s' P(s'|s,a) max_a' Q(s',a')`; the coverage
    /// verdict is "every first-component state of D has an optimal action seen there", and
    /// `C* = max_s N(s) / max_{a* seen} N(s,a*)`.
    #[test]
    fn prop1_coverage_uses_the_optimal_q(case in g::instances(Shape::general().with_reward())) {
        let inst = &case.0;
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let reward = inst.mdp.reward.clone().unwrap();
        let rule = Improvement::Tolerance(1e-9);
        let qv = policy_iteration(&inst.mdp.rows(), &reward, &inst.mdp.gamma, n, m, rule)
            .expect("π* is computable");
        let vmax: Vec<Rational> = (0..n).map(|s| (0..m).map(|a| qv[s * m + a].clone()).max().unwrap()).collect();
        for s in 0..n {
            for a in 0..m {
                let mut e = Rational::from_integer(0.into());
                for (t, p) in inst.mdp.transitions(s, a) {
                    e += p * &vmax[t];
                }
                prop_assert_eq!(&qv[s * m + a], &(&reward[s * m + a] + &inst.mdp.gamma * e), "Q({}, {})", s, a);
            }
        }
        let v = prop1(inst);
        let cov = &v.coverage;
        prop_assert!(cov.computed);
        let mut counts = vec![0u64; n * m];
        for x in &inst.dataset {
            counts[x.s * m + x.a] += 1;
        }
        let mut uncovered = Vec::new();
        let mut c_star: Option<Rational> = None;
        for s in 0..n {
            let opt: Vec<usize> = (0..m).filter(|&a| qv[s * m + a] == vmax[s]).collect();
            prop_assert_eq!(&cov.optimal_actions[s], &opt);
            prop_assert!(opt.contains(&cov.pi_star[s]));
            let ns: u64 = (0..m).map(|a| counts[s * m + a]).sum();
            if ns == 0 {
                continue;
            }
            match opt.iter().map(|&a| counts[s * m + a]).max().filter(|&k| k > 0) {
                None => uncovered.push(s),
                Some(k) => {
                    let r = g::q(ns as i64, k as i64);
                    c_star = Some(c_star.map_or(r.clone(), |x| x.max(r)));
                }
            }
        }
        prop_assert_eq!(&cov.uncovered_states, &uncovered);
        prop_assert_eq!(v.implication.hypothesis, Tri::from_bool(uncovered.is_empty()));
        prop_assert_eq!(cov.c_star.clone(), if uncovered.is_empty() { c_star } else { None });
        prop_assert_eq!(cov.pi_star_reliable, Tri::from_bool(g::naive_reliable_deterministic(inst, &cov.pi_star)));
    }
}

/// Prop. 1 as printed is false: a proptest search (with reward tables, fixed seed) finds, within
/// the case budget, an instance where the optimal policy is covered by the data but no policy is
/// reliable; the shrunk instance is certified as a `prop1.existence` counterexample.
#[test]
fn prop1_existence_search_finds_counterexample() {
    existence_search().assert_refutes(ClaimId::Prop1Existence);
}

/// Regression: the committed counterexample to Prop. 1
/// (`fixtures/counterexamples/prop1-existence.json`, found by the search above): coverage holds,
/// no reliable policy exists (no deterministic policy is reliable), and a blocking state is named.
#[test]
fn prop1_existence_counterexample_fixture() {
    let inst = g::load_exact(EXISTENCE_FIXTURE);
    let rep = g::certify(&inst);
    let cert = &rep.certificate;
    assert_eq!(cert.claim(ClaimId::Prop1Existence).holds, Some(false));
    assert!(cert.claim(ClaimId::Prop1Existence).counterexample);
    assert_eq!(rep.prop1.implication.hypothesis, Tri::True);
    assert!(!rep.prop1.blocking.is_empty());
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    assert!(
        !g::all_deterministic_policies(n, m)
            .iter()
            .any(|p| g::naive_reliable_deterministic(&inst, p))
    );
}

/// Rewrites `fixtures/counterexamples/prop1-existence.json` from the search.
#[test]
#[ignore = "writes fixtures/counterexamples/prop1-existence.json"]
fn regenerate_prop1_existence_fixture() {
    let f = existence_search();
    let description = format!(
        "Proposition 1 fails: the dataset covers an optimal policy (every state of D has an \
         optimal action seen there, so C* is finite), yet no policy is reliable: a state of D has \
         ζ(s,a) ≤ c for every action, so it is in G_f(π) for every π, and every action can lead \
         out of the greatest invariant low-uncertainty set W. {}",
        f.provenance(
            "prop1_existence_search_finds_counterexample",
            "properties/prop1.rs",
            "MDPs of 2-10 states and 1-4 actions with reward tables"
        )
    );
    g::write_fixture(
        &g::package_path(EXISTENCE_FIXTURE),
        "prop1-existence",
        description,
        &f.case.0,
    );
}
