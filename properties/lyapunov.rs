//! Definition 3 (Lyapunov policy, Eq. 3): given f and D, π is a Lyapunov policy if
//! (1) `∀ s ∈ D: ζ_f(s,π) ≤ c`, and (2) `∀ s ∈ D: max_{â ∈ π} ζ_f(M(s,â), π) ≤ ζ_f(s,π)`,
//! with "â ∈ π" read as `â ∈ supp π(·|s)` and, on a stochastic MDP, `M(s,â)` as every
//! `s' ∈ supp P(·|s,â)`. The empirical reading (App. C.1, `def3.empirical`) takes the
//! successors from D instead: `s'` with `N(s,â,s') > 0`.

use crate::r#gen::{self as g, Shape};
use luc::mdp::{Instance, Sample, dataset_states};
use luc::num::{Rational, Tri};
use luc::theory::lyapunov::{check_cond2_empirical, check_lyapunov};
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

    /// Def. 3 (2) under P̂ against a direct evaluation from the tuples: its violations are exactly
    /// the triples `(s, â, s')` with `s ∈ D`, `π(â|s) > 0`, a tuple `(s, â, ·, s')` in D and
    /// `ζ(s',π) > ζ(s,π)`; its unlogged support pairs exactly the `(s, â)` with no tuple.
    #[test]
    fn empirical_cond2_agrees_with_direct_evaluation(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let n = inst.mdp.n_states;
        let m = inst.mdp.n_actions;
        let zp = g::naive_zeta_pi(inst);
        let d = g::naive_in_d(inst);
        let mut bad = BTreeSet::new();
        let mut unlogged = BTreeSet::new();
        let mut logged = BTreeSet::new();
        for s in (0..n).filter(|&s| d[s]) {
            for a in (0..m).filter(|&a| inst.policy.probs[s * m + a] > Rational::from_integer(0.into())) {
                let next: BTreeSet<usize> =
                    inst.dataset.iter().filter(|x| x.s == s && x.a == a).map(|x| x.next).collect();
                if next.is_empty() {
                    unlogged.insert((s, a));
                }
                for t in next {
                    logged.insert((s, a));
                    if zp[t] > zp[s] {
                        bad.insert((s, a, t));
                    }
                }
            }
        }
        let d_list = dataset_states(n, &inst.dataset, inst.dataset_states);
        let v = check_cond2_empirical(&inst.policy, &inst.zeta_pi(), &inst.dataset, &d_list, 1e-9);
        prop_assert_eq!(v.cond2, Tri::from_bool(bad.is_empty()));
        let got: BTreeSet<_> = v.violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        prop_assert_eq!(got.len(), v.violations.len(), "duplicate violations");
        prop_assert_eq!(&got, &bad);
        for x in &v.violations {
            prop_assert_eq!(&x.margin, &(&zp[x.successor] - &zp[x.state]));
        }
        let got_u: BTreeSet<_> = v.unlogged_support_pairs.iter().map(|p| (p.state, p.action)).collect();
        prop_assert_eq!(got_u, unlogged);
        prop_assert_eq!(v.logged_support_pairs, logged.len());
    }

    /// On a deterministic MDP whose every support pair at D is logged (the dataset completed with
    /// one tuple per missing pair, until D is closed under it), `supp P̂ = supp P` there and the
    /// two readings of Def. 3 (2) agree: the same verdict and the same violating triples.
    #[test]
    fn empirical_equals_true_when_every_support_pair_is_logged(case in g::mixed(Shape::general().deterministic())) {
        let mut inst = case.0.clone();
        complete_support(&mut inst);
        let n = inst.mdp.n_states;
        let d = dataset_states(n, &inst.dataset, inst.dataset_states);
        let zp = inst.zeta_pi();
        let t = check_lyapunov(&inst.mdp, &inst.policy, &zp, &g::threshold(&inst), &d, 1e-9);
        let e = check_cond2_empirical(&inst.policy, &zp, &inst.dataset, &d, 1e-9);
        prop_assert!(e.unlogged_support_pairs.is_empty());
        prop_assert_eq!(e.cond2, t.cond2);
        let tv: BTreeSet<_> = t.cond2_violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        let ev: BTreeSet<_> = e.violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        prop_assert_eq!(ev, tv);
    }

    /// With data drawn from P (`supp P̂ ⊆ supp P`, as the generator and the fixture loader
    /// guarantee), the empirical reading is never stricter: every empirical violation is a true
    /// one, so (2) under P ⇒ (2) under P̂; each true violation it misses has a successor D never
    /// logged from that pair, or a pair D never logged.
    #[test]
    fn empirical_is_never_stricter_on_data_from_p(case in g::mixed(Shape::general())) {
        let inst = &case.0;
        let n = inst.mdp.n_states;
        let d = dataset_states(n, &inst.dataset, inst.dataset_states);
        let zp = inst.zeta_pi();
        let t = check_lyapunov(&inst.mdp, &inst.policy, &zp, &g::threshold(inst), &d, 1e-9);
        let e = check_cond2_empirical(&inst.policy, &zp, &inst.dataset, &d, 1e-9);
        let tv: BTreeSet<_> = t.cond2_violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        let ev: BTreeSet<_> = e.violations.iter().map(|x| (x.state, x.action, x.successor)).collect();
        prop_assert!(ev.is_subset(&tv), "empirical {:?} ⊄ true {:?}", ev, tv);
        if t.cond2 == Tri::True {
            prop_assert_eq!(e.cond2, Tri::True);
        }
        for &(s, a, s2) in tv.difference(&ev) {
            prop_assert!(!inst.dataset.iter().any(|x| (x.s, x.a, x.next) == (s, a, s2)));
        }
    }
}

/// Adds a tuple `(s, â, 0, M(s,â))` for every support pair of a state of D with none, until D
/// (under the instance's reading) is closed: then every support pair at D is logged.
fn complete_support(inst: &mut Instance<Rational>) {
    let n = inst.mdp.n_states;
    loop {
        let d = dataset_states(n, &inst.dataset, inst.dataset_states);
        let mut added = false;
        for &s in &d {
            for a in inst.policy.support(s).collect::<Vec<_>>() {
                if inst.dataset.iter().any(|x| x.s == s && x.a == a) {
                    continue;
                }
                let next = inst.mdp.support(s, a)[0] as usize;
                inst.dataset.push(Sample {
                    s,
                    a,
                    r: Rational::from_integer(0.into()),
                    next,
                });
                added = true;
            }
        }
        if !added {
            return;
        }
    }
}

/// The inclusion `supp P̂ ⊆ supp P` is what makes the empirical reading never stricter (the
/// property above could fail without it): on `def3-empirical` (where the readings disagree the
/// other way, (2) failing under P and holding under P̂), a tuple `calm --sail--> storm`, which P
/// cannot produce, makes the empirical reading report a violation the true one does not have.
#[test]
fn a_successor_outside_supp_p_makes_the_empirical_reading_stricter() {
    use luc::fixture::{AnyInstance, parse};
    let text = luc::examples::get("def3-empirical").unwrap();
    let AnyInstance::Exact(mut inst) = parse(text, "def3-empirical", "def3-empirical").unwrap()
    else {
        panic!("def3-empirical is exact")
    };
    let idx = |names: &[String], x: &str| names.iter().position(|n| n == x).unwrap();
    let (calm, storm) = (
        idx(&inst.mdp.state_names, "calm"),
        idx(&inst.mdp.state_names, "storm"),
    );
    let sail = idx(&inst.mdp.action_names, "sail");
    let n = inst.mdp.n_states;
    let check = |inst: &Instance<Rational>| {
        let d = dataset_states(n, &inst.dataset, inst.dataset_states);
        let zp = inst.zeta_pi();
        let t = check_lyapunov(&inst.mdp, &inst.policy, &zp, &g::threshold(inst), &d, 0.0);
        let e = check_cond2_empirical(&inst.policy, &zp, &inst.dataset, &d, 0.0);
        let tv: BTreeSet<_> = t
            .cond2_violations
            .iter()
            .map(|x| (x.state, x.action, x.successor))
            .collect();
        let ev: BTreeSet<_> = e
            .violations
            .iter()
            .map(|x| (x.state, x.action, x.successor))
            .collect();
        (t.cond2, e.cond2, tv, ev)
    };
    let (t, e, _, ev) = check(&inst);
    assert_eq!((t, e), (Tri::False, Tri::True));
    assert!(ev.is_empty());
    assert!(!inst.mdp.support(calm, sail).contains(&(storm as u32)));
    inst.dataset.push(Sample {
        s: calm,
        a: sail,
        r: Rational::from_integer(0.into()),
        next: storm,
    });
    let (_, e, tv, ev) = check(&inst);
    assert_eq!(e, Tri::False);
    assert!(!ev.is_subset(&tv), "{ev:?} vs {tv:?}");
}
