//! Definition 3 (Lyapunov policy, Eq. 3): given f and D, π is a Lyapunov policy if
//! (1) `∀ s ∈ D: ζ_f(s,π) ≤ c`, and (2) `∀ s ∈ D: max_{â ∈ π} ζ_f(M(s,â), π) ≤ ζ_f(s,π)`,
//! with "â ∈ π" read as `â ∈ supp π(·|s)` and, on a stochastic MDP, `M(s,â)` as every
//! `s' ∈ supp P(·|s,â)`.

use crate::r#gen::{self as g, Shape};
use luc::mdp::dataset_states;
use luc::num::Tri;
use luc::theory::lyapunov::check_lyapunov;
use proptest::prelude::*;
use std::collections::BTreeSet;

proptest! {
    #![proptest_config(g::config("properties/regressions/lyapunov.txt", 1024))]

    /// Def. 3 (1) and (2) against a direct evaluation: (1) fails exactly at the states of D with
    /// `ζ(s,π) > c`; (2) evaluates `max` over `supp π(·|s)` × `supp P(·|s,â)` and its violations are
    /// exactly the triples `(s, â, s')` with `ζ(s',π) > ζ(s,π)`, with the right margins.
    #[test]
    fn def3_agrees_with_direct_evaluation(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let n = inst.mdp.n_states;
        let c = g::threshold(inst);
        let zp = g::naive_zeta_pi(inst);
        let d = g::naive_in_d(inst);

        let c1_bad: BTreeSet<usize> = (0..n).filter(|&s| d[s] && zp[s] > c).collect();
        let mut c2_bad = BTreeSet::new();
        let mut cond2 = true;
        for s in (0..n).filter(|&s| d[s]) {
            // max over the support of π and of P, as printed.
            let worst = g::moves(inst, s).iter().map(|&(_, t)| zp[t].clone()).max();
            if worst.is_some_and(|w| w > zp[s]) {
                cond2 = false;
            }
            for (a, t) in g::moves(inst, s) {
                if zp[t] > zp[s] {
                    c2_bad.insert((s, a, t));
                }
            }
        }
        prop_assert_eq!(cond2, c2_bad.is_empty());

        let d_list = dataset_states(n, &inst.dataset, inst.dataset_states);
        let v = check_lyapunov(&inst.mdp, &inst.policy, &inst.zeta_pi(), &c, &d_list, 1e-9);
        prop_assert_eq!(v.cond1, Tri::from_bool(c1_bad.is_empty()));
        prop_assert_eq!(v.cond2, Tri::from_bool(cond2));
        prop_assert_eq!(v.lyapunov, Tri::from_bool(c1_bad.is_empty() && cond2));
        prop_assert_eq!(v.reading, if inst.mdp.is_deterministic() { "deterministic" } else { "support" });

        let got1: BTreeSet<usize> = v.cond1_violations.iter().map(|x| x.state).collect();
        prop_assert_eq!(got1.len(), v.cond1_violations.len(), "duplicate cond1 violations");
        prop_assert_eq!(&got1, &c1_bad);
        for x in &v.cond1_violations {
            prop_assert_eq!(&x.zeta_pi, &zp[x.state]);
            prop_assert_eq!(&x.margin, &(&zp[x.state] - &c));
            prop_assert_eq!(x.status, Tri::True);
        }
        let got2: BTreeSet<(usize, usize, usize)> =
            v.cond2_violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        prop_assert_eq!(got2.len(), v.cond2_violations.len(), "duplicate cond2 violations");
        prop_assert_eq!(&got2, &c2_bad);
        for x in &v.cond2_violations {
            prop_assert_eq!(&x.zeta_next, &zp[x.successor]);
            prop_assert_eq!(&x.zeta_here, &zp[x.state]);
            prop_assert_eq!(&x.margin, &(&zp[x.successor] - &zp[x.state]));
            prop_assert_eq!(x.status, Tri::True);
        }
    }

    /// Def. 3 in `f64`: a condition decided in `f64` is decided as in exact arithmetic, and a
    /// condition false in exact arithmetic is false in `f64` (the generated margins are far above
    /// the tolerance).
    #[test]
    fn f64_def3_agrees_with_exact(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let fi = g::to_f64(inst);
        let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
        let ve = check_lyapunov(&inst.mdp, &inst.policy, &inst.zeta_pi(), &g::threshold(inst), &d, 1e-9);
        let vf = check_lyapunov(&fi.mdp, &fi.policy, &fi.zeta_pi(), &fi.threshold.unwrap(), &d, 1e-9);
        for (e, f) in [(ve.cond1, vf.cond1), (ve.cond2, vf.cond2), (ve.lyapunov, vf.lyapunov)] {
            prop_assert!(f == e || f == Tri::Unknown, "exact {:?}, f64 {:?}", e, f);
            if e == Tri::False {
                prop_assert_eq!(f, Tri::False);
            }
        }
        let sure = |v: &[(usize, usize, usize, Tri)]| -> BTreeSet<(usize, usize, usize)> {
            v.iter().filter(|x| x.3 == Tri::True).map(|x| (x.0, x.1, x.2)).collect()
        };
        let e2: Vec<_> = ve.cond2_violations.iter().map(|x| (x.state, x.action, x.successor, x.status)).collect();
        let f2: Vec<_> = vf.cond2_violations.iter().map(|x| (x.state, x.action, x.successor, x.status)).collect();
        prop_assert_eq!(sure(&e2), sure(&f2));
    }
}
