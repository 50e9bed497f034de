//! Proposition 2: "if π(a|s) ∝ f(s,a), the Lyapunov value estimation (Eq. 5) induces a Lyapunov
//! policy (Definition 3)" — false (`luc experiment prop2`, `theory/prop2.md`); the committed,
//! shrunk counterexamples are reproduced here from their MDP and dataset by the method itself.
//!
//! What holds, proved in `theory/prop2.md` and checked here in exact arithmetic: in a
//! deterministic MDP with ζ the Bellman gap of Eq. 4 (known reward), a policy whose support at every
//! dataset state *and at every successor of those* consists of pairs the data saw is Lyapunov for
//! every threshold c ≥ 0 — for any f. This is the step 1) the paper's proof assumes "perfectly
//! confirmed", extended to the successors; it is a property of the policy's support, not of LUC.

use crate::r#gen::{self as g, Shape};
use luc::certificate::ClaimId;
use luc::experiment::prop2::{FailureKind, Prop2Config, Reading, refuted_as};
use luc::fixture::{AnyInstance, load};
use luc::mdp::{DatasetStates, Instance, Sample, dataset_states, zeta_pi};
use luc::num::{Rational, Tri};
use luc::solve::PolicyForm;
use luc::solve::luc::{LucPenalty, Method};
use luc::theory::lyapunov::check_lyapunov;
use luc::uncertainty::{Backup, BellmanGap, RewardModel, Unvisited, bellman_gap};
use num_traits::Zero;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use std::path::Path;

/// Makes the instance satisfy the closed-support hypothesis: π is restricted to visited actions
/// where a state has some, and tuples are added for every π-action at every state reachable from
/// D under π until the set of first components is closed under π's successors.
fn close_support(inst: &mut Instance<Rational>) {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let mut visited = vec![false; n * m];
    for x in &inst.dataset {
        visited[x.s * m + x.a] = true;
    }
    for s in 0..n {
        let seen: Vec<usize> = (0..m).filter(|&a| visited[s * m + a]).collect();
        if seen.is_empty() {
            continue;
        }
        let keep: Vec<usize> = seen
            .iter()
            .copied()
            .filter(|&a| inst.policy.in_support(s, a))
            .collect();
        let keep = if keep.is_empty() { vec![seen[0]] } else { keep };
        let p = g::q(1, keep.len() as i64);
        for a in 0..m {
            inst.policy.probs[s * m + a] = if keep.contains(&a) {
                p.clone()
            } else {
                Rational::zero()
            };
        }
    }
    let mut in_d = vec![false; n];
    let mut stack: Vec<usize> = inst.dataset.iter().map(|x| x.s).collect();
    while let Some(s) = stack.pop() {
        if std::mem::replace(&mut in_d[s], true) {
            continue;
        }
        for a in inst.policy.support(s).collect::<Vec<_>>() {
            let t = inst.mdp.next(s, a).expect("deterministic");
            if !visited[s * m + a] {
                visited[s * m + a] = true;
                inst.dataset.push(Sample {
                    s,
                    a,
                    r: Rational::zero(),
                    next: t,
                });
            }
            if !in_d[t] {
                stack.push(t);
            }
        }
    }
}

proptest! {
    #![proptest_config(g::config("properties/regressions/prop2.txt", 256))]

    /// The closed-support hypothesis makes every policy Lyapunov under the Eq. 4 gap, for any f
    /// (here the instance's ζ table, an arbitrary rational table) and with c = 0.
    #[test]
    fn closed_support_makes_any_policy_lyapunov(case in g::instances(Shape::general().deterministic())) {
        let mut inst = case.0;
        close_support(&mut inst);
        let spec = BellmanGap {
            f: inst.zeta.clone(),
            backup: Backup::Policy,
            reward: RewardModel::Known,
            unvisited: Unvisited::ZeroModel,
        };
        let zeta = bellman_gap(&inst.mdp, &inst.dataset, &inst.policy, &spec);
        let n = inst.mdp.n_states;
        let zp = zeta_pi(&inst.policy, &zeta, n);
        let d = dataset_states(n, &inst.dataset, DatasetStates::First);
        for &s in &d {
            prop_assert!(zp[s].is_zero(), "ζ(s{s},π) = {} on D", zp[s]);
        }
        let v = check_lyapunov(&inst.mdp, &inst.policy, &zp, &Rational::zero(), &d, 0.0);
        prop_assert_eq!(v.lyapunov, Tri::True);
    }
}

/// Without the hypothesis on the successors it fails: the support in D alone (the paper's step 1)
/// is not enough. Found among the first 200 fixed random instances.
#[test]
fn support_on_d_alone_is_not_enough() {
    let mut runner = proptest::test_runner::TestRunner::new_with_rng(
        proptest::test_runner::Config::default(),
        proptest::test_runner::TestRng::from_seed(
            proptest::test_runner::RngAlgorithm::ChaCha,
            &[7; 32],
        ),
    );
    let strat = g::instances(Shape::general().deterministic());
    let mut found = false;
    for _ in 0..200 {
        let mut inst = strat.new_tree(&mut runner).unwrap().current().0;
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        // π restricted to visited actions on D only (no tuples added for successors).
        let mut visited = vec![false; n * m];
        for x in &inst.dataset {
            visited[x.s * m + x.a] = true;
        }
        let d = dataset_states(n, &inst.dataset, DatasetStates::First);
        for &s in &d {
            let a0 = (0..m).find(|&a| visited[s * m + a]).unwrap();
            for a in 0..m {
                inst.policy.probs[s * m + a] = if a == a0 { g::int(1) } else { Rational::zero() };
            }
        }
        let spec = BellmanGap {
            f: inst.zeta.clone(),
            backup: Backup::Policy,
            reward: RewardModel::Known,
            unvisited: Unvisited::ZeroModel,
        };
        let zeta = bellman_gap(&inst.mdp, &inst.dataset, &inst.policy, &spec);
        let zp = zeta_pi(&inst.policy, &zeta, n);
        let v = check_lyapunov(&inst.mdp, &inst.policy, &zp, &Rational::zero(), &d, 0.0);
        if v.cond1 == Tri::True && v.cond2 == Tri::False {
            found = true;
            break;
        }
    }
    assert!(
        found,
        "no instance where support on D holds and Def. 3 (2) fails"
    );
}

/// A committed counterexample to Proposition 2 and how it was produced.
struct Committed {
    file: &'static str,
    policy: PolicyForm,
    penalty: LucPenalty,
    reading: Reading,
    /// The random problem it was shrunk from (the ensemble's seed follows from it).
    seed: u64,
    /// Whether some policy is Lyapunov on it (`def3.exists`): a genuine failure of LUC, or a
    /// vacuous one.
    kind: FailureKind,
}

const SOFTMAX: PolicyForm = PolicyForm::Softmax { temperature: 0.1 };

const COMMITTED: &[Committed] = &[
    Committed {
        file: "fixtures/counterexamples/prop2-luc-greedy-ensemble.json",
        policy: PolicyForm::Greedy,
        penalty: LucPenalty::Eq8,
        reading: Reading::Ensemble,
        seed: 1,
        kind: FailureKind::Genuine,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-greedy-bellman-gap.json",
        policy: PolicyForm::Greedy,
        penalty: LucPenalty::Eq8,
        reading: Reading::BellmanGap,
        seed: 28,
        kind: FailureKind::Vacuous,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-softmax-ensemble.json",
        policy: SOFTMAX,
        penalty: LucPenalty::Eq8,
        reading: Reading::Ensemble,
        seed: 1,
        kind: FailureKind::Genuine,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-greedy-eq8-genuine.json",
        policy: PolicyForm::Greedy,
        penalty: LucPenalty::Eq8,
        reading: Reading::Ensemble,
        seed: 6,
        kind: FailureKind::Genuine,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-greedy-eq5-genuine.json",
        policy: PolicyForm::Greedy,
        penalty: LucPenalty::Eq5,
        reading: Reading::Ensemble,
        seed: 6,
        kind: FailureKind::Genuine,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-softmax-eq8-genuine.json",
        policy: SOFTMAX,
        penalty: LucPenalty::Eq8,
        reading: Reading::Ensemble,
        seed: 2,
        kind: FailureKind::Genuine,
    },
    Committed {
        file: "fixtures/counterexamples/prop2-luc-softmax-eq5-genuine.json",
        policy: SOFTMAX,
        penalty: LucPenalty::Eq5,
        reading: Reading::Ensemble,
        seed: 2,
        kind: FailureKind::Genuine,
    },
];

fn cfg_for(c: &Committed) -> Prop2Config {
    let mut cfg = Prop2Config::default();
    cfg.estimation.policy = c.policy;
    cfg.estimation.penalty = c.penalty;
    cfg
}

fn load_f64(rel: &str) -> Instance<f64> {
    match load(Path::new(&g::package_path(rel))) {
        Ok(AnyInstance::Float(i)) => i,
        Ok(_) => panic!("{rel}: expected an f64 fixture"),
        Err(e) => panic!("{rel}: {e}"),
    }
}

/// Each committed counterexample is reproduced by the method: LUC run on the fixture's MDP and
/// dataset (with the recorded ensemble seed) yields the fixture's policy and ζ bit for bit, and
/// `luc check` refutes Definition 3 for it.
#[test]
fn committed_counterexamples_are_reproduced_by_luc() {
    for c in COMMITTED {
        let fx = load_f64(c.file);
        let cfg = cfg_for(c);
        let ens = luc::experiment::prop2::ensemble_seed(&cfg, c.seed);
        let (kind, got) = refuted_as(
            &cfg,
            &fx.mdp,
            &fx.dataset,
            ens,
            c.seed,
            Method::Luc,
            c.reading,
            None,
        )
        .unwrap_or_else(|| panic!("{}: LUC's policy is not refuted any more", c.file));
        assert_eq!(kind, c.kind, "{}: genuine or vacuous", c.file);
        assert_eq!(got.policy.probs, fx.policy.probs, "{}: policy", c.file);
        assert_eq!(got.zeta, fx.zeta, "{}: ζ", c.file);
        assert_eq!(got.threshold, fx.threshold, "{}: c", c.file);
        let rep = g::certify(&fx);
        let claim = rep.certificate.claim(ClaimId::Def3Lyapunov);
        assert_eq!(
            claim.holds,
            Some(false),
            "{}: Def. 3 is not refuted",
            c.file
        );
        // The certificate's own `def3.exists` agrees with the kind.
        let exists = rep.certificate.claim(ClaimId::Def3Exists);
        assert_eq!(
            exists.holds,
            Some(c.kind == FailureKind::Genuine),
            "{}",
            c.file
        );
    }
}

/// Rewrites the committed counterexamples from their random problems (shrunk).
#[test]
#[ignore]
fn regenerate_prop2() {
    for c in COMMITTED {
        let cfg = cfg_for(c);
        let inst = luc::experiment::prop2::shrink(&cfg, c.seed, Method::Luc, c.reading)
            .unwrap_or_else(|| panic!("{}: problem {} does not refute", c.file, c.seed));
        let text = serde_json::to_string_pretty(&luc::fixture::to_json(&inst)).unwrap();
        std::fs::write(g::package_path(c.file), text + "\n").unwrap();
    }
}
