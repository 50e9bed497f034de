//! Definition 1 (Eq. 2), the f–π reliable region `G_f(π) = { s : ζ_f(s,π) ≤ c }` with
//! `ζ_f(s,π) = E_{a∼π(·|s)} ζ_f(s,a)`.

use crate::r#gen::{self as g, Shape};
use luc::num::{Scalar, Tri};
use luc::theory::region::reliable_region;
use proptest::prelude::*;

proptest! {
    #![proptest_config(g::config("properties/regressions/region.txt", 1024))]

    /// Def. 1 (Eq. 2), exact: `s ∈ G_f(π)` iff `Σ_a π(a|s) ζ(s,a) ≤ c`, computed directly; the
    /// region partitions `S` into `inside` and `outside`, with nothing undecided.
    #[test]
    fn region_is_the_sublevel_set_of_zeta_pi(case in g::instances(Shape::general())) {
        let inst = &case.0;
        let c = g::threshold(inst);
        let naive = g::naive_zeta_pi(inst);
        prop_assert_eq!(&inst.zeta_pi(), &naive);
        let g = reliable_region(inst.zeta_pi(), c.clone(), 1e-9);
        let member = g::naive_in_g(inst);
        for (s, &inside) in member.iter().enumerate() {
            prop_assert_eq!(g.member[s], Tri::from_bool(inside), "state {}", s);
            prop_assert_eq!(g.surely_in(s), inside);
            prop_assert_eq!(g.maybe_in(s), inside);
        }
        prop_assert_eq!(&g.inside, &g::mask_to_list(&member));
        let outside: Vec<bool> = member.iter().map(|b| !b).collect();
        prop_assert_eq!(&g.outside, &g::mask_to_list(&outside));
        prop_assert!(g.undecided.is_empty());
        prop_assert_eq!(&g.threshold, &c);
    }

    /// Def. 1 is monotone in the threshold: `c ≤ c'` ⇒ `G_c(π) ⊆ G_{c'}(π)`.
    #[test]
    fn region_grows_with_the_threshold(case in g::instances(Shape::general()), j in 0..g::ZVALS.len()) {
        let inst = &case.0;
        let c = g::threshold(inst);
        let (p, d) = g::ZVALS[j];
        let c2 = g::q(p, d);
        let g1 = reliable_region(inst.zeta_pi(), c.clone(), 1e-9);
        let g2 = reliable_region(inst.zeta_pi(), c2.clone(), 1e-9);
        let (small, big) = if c <= c2 { (&g1, &g2) } else { (&g2, &g1) };
        for s in &small.inside {
            prop_assert!(big.inside.contains(s), "state {} in G_c but not in G_c'", s);
        }
    }

    /// Def. 1 in `f64` (three-valued within the tolerance): the region partitions `S` into
    /// inside / outside / undecided according to the rule of `Scalar::leq`, and it never
    /// contradicts the exact region (an exact verdict is only ever weakened to "undecided").
    #[test]
    fn f64_region_is_consistent_with_the_exact_one(case in g::instances(Shape::general())) {
        let inst = &case.0;
        let fi = g::to_f64(inst);
        let tol = 1e-9;
        let c = fi.threshold.unwrap();
        let g = reliable_region(fi.zeta_pi(), c, tol);
        let exact = g::naive_in_g(inst);
        let n = inst.mdp.n_states;
        prop_assert_eq!(g.inside.len() + g.outside.len() + g.undecided.len(), n);
        let naive = g::naive_zeta_pi(inst);
        for (s, &inside) in exact.iter().enumerate() {
            let z = g.zeta_pi[s];
            let expected = if z == c || z <= c - tol {
                Tri::True
            } else if z > c + tol {
                Tri::False
            } else {
                Tri::Unknown
            };
            prop_assert_eq!(g.member[s], expected, "state {}: ζ(s,π) = {}, c = {}", s, z, c);
            prop_assert_eq!(g.inside.contains(&s), expected == Tri::True);
            prop_assert_eq!(g.outside.contains(&s), expected == Tri::False);
            prop_assert_eq!(g.undecided.contains(&s), expected == Tri::Unknown);
            prop_assert_ne!(g.member[s], Tri::from_bool(!inside), "state {} contradicts exact mode", s);
            prop_assert!((z - naive[s].as_f64()).abs() <= 1e-12);
        }
    }
}
