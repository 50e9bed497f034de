//! Invariance under renaming states: the paper's statements (Def. 1–3, Thm. 1, Lemma 2, Prop. 1,
//! Prop. 3) quantify over states without ordering them, so relabelling the states of an instance
//! by a permutation (`Instance::permute_states`) must not change any verdict, and every reported
//! set of states must map through the permutation.

use crate::r#gen::{self as g, Shape};
use proptest::prelude::*;

fn mapped(set: &[usize], perm: &[usize]) -> Vec<usize> {
    let mut v: Vec<usize> = set.iter().map(|&s| perm[s]).collect();
    v.sort_unstable();
    v
}

proptest! {
    #![proptest_config(g::config("properties/regressions/invariance.txt", 128))]

    /// Every certificate verdict is invariant under `permute_states`, and the region, `D ∩ G`,
    /// the reachable set (overall and per start), the invariant set W, the dataset states, the
    /// optimal actions of π* and the shortest exit's length map through the permutation.
    #[test]
    fn verdicts_are_invariant_under_state_renaming(p in g::permuted(Shape::general().with_reward())) {
        let (inst, perm) = (&p.case.0, &p.perm);
        let pinst = inst.permute_states(perm);
        prop_assert_eq!(pinst.mdp.is_deterministic(), inst.mdp.is_deterministic());
        let a = g::certify(inst);
        let b = g::certify(&pinst);
        for (id, claim) in &a.certificate.claims {
            let other = &b.certificate.claims[id];
            prop_assert_eq!(claim.holds, other.holds, "claim {}", id);
            prop_assert_eq!(claim.status, other.status, "claim {}", id);
            prop_assert_eq!(claim.counterexample, other.counterexample, "claim {}", id);
        }
        prop_assert_eq!(&a.certificate.summary.counterexamples, &b.certificate.summary.counterexamples);
        prop_assert_eq!(a.certificate.summary.exit_code, b.certificate.summary.exit_code);

        // The typed verdicts named in the brief, one by one.
        prop_assert_eq!(a.def2.holds, b.def2.holds);
        prop_assert_eq!(a.def3.cond1, b.def3.cond1);
        prop_assert_eq!(a.def3.cond2, b.def3.cond2);
        prop_assert_eq!(a.thm1.implication.holds, b.thm1.implication.holds);
        prop_assert_eq!(a.thm1_reachable.implication.holds, b.thm1_reachable.implication.holds);
        prop_assert_eq!(a.thm1_reachable.dataset_closed, b.thm1_reachable.dataset_closed);
        prop_assert_eq!(a.lemma2.holds, b.lemma2.holds);
        prop_assert_eq!(a.prop3.hypothesis, b.prop3.hypothesis);
        prop_assert_eq!(a.prop3.bound, b.prop3.bound);
        prop_assert_eq!(a.prop3.identity, b.prop3.identity);
        prop_assert_eq!(a.prop3.closed_variant, b.prop3.closed_variant);
        prop_assert_eq!(&a.prop3.max_delta_on_d, &b.prop3.max_delta_on_d);
        prop_assert_eq!(a.prop1.implication.hypothesis, b.prop1.implication.hypothesis);
        prop_assert_eq!(a.prop1.implication.conclusion, b.prop1.implication.conclusion);
        prop_assert_eq!(a.prop1.witness_reliable, b.prop1.witness_reliable);
        prop_assert_eq!(a.prop1.coverage.computed, b.prop1.coverage.computed);
        prop_assert_eq!(&a.prop1.coverage.c_star, &b.prop1.coverage.c_star);
        prop_assert_eq!(a.prop1.coverage.pi_star_reliable, b.prop1.coverage.pi_star_reliable);
        prop_assert_eq!(mapped(&a.prop1.coverage.uncovered_states, perm), b.prop1.coverage.uncovered_states.clone());
        for (s, &ps) in perm.iter().enumerate() {
            prop_assert_eq!(&a.prop1.coverage.optimal_actions[s], &b.prop1.coverage.optimal_actions[ps]);
        }

        // Sets of states map through perm.
        prop_assert_eq!(mapped(&a.certificate.model.d_states, perm), b.certificate.model.d_states.clone());
        prop_assert_eq!(mapped(&a.region.inside, perm), b.region.inside.clone());
        prop_assert_eq!(mapped(&a.region.outside, perm), b.region.outside.clone());
        prop_assert_eq!(mapped(&a.def2.starts, perm), b.def2.starts.clone());
        prop_assert_eq!(mapped(&a.def2.reachable, perm), b.def2.reachable.clone());
        let per_a = a.def2.per_start.clone().unwrap();
        let per_b = b.def2.per_start.clone().unwrap();
        for (s, reach) in &per_a {
            let (_, other) = per_b.iter().find(|(t, _)| *t == perm[*s]).expect("start maps");
            prop_assert_eq!(&mapped(reach, perm), other);
        }
        prop_assert_eq!(mapped(&a.prop1.invariant, perm), b.prop1.invariant.clone());
        let cond1 = |r: &luc::certificate::Report<luc::num::Rational>| -> Vec<usize> {
            r.def3.cond1_violations.iter().map(|x| x.state).collect()
        };
        prop_assert_eq!(mapped(&cond1(&a), perm), cond1(&b));
        let mut c2a: Vec<(usize, usize, usize)> =
            a.def3.cond2_violations.iter().map(|x| (perm[x.state], x.action, perm[x.successor])).collect();
        let mut c2b: Vec<(usize, usize, usize)> =
            b.def3.cond2_violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        c2a.sort_unstable();
        c2b.sort_unstable();
        prop_assert_eq!(c2a, c2b);
        prop_assert_eq!(
            a.def2.exit.as_ref().map(|t| t.states.len()),
            b.def2.exit.as_ref().map(|t| t.states.len())
        );
        // ζ(s,π) and ζ(s,a) move with their states.
        let (za, zb) = (inst.zeta_pi(), pinst.zeta_pi());
        for s in 0..inst.mdp.n_states {
            prop_assert_eq!(&za[s], &zb[perm[s]]);
        }
    }
}
