//! Lemma 2 (Eq. 29–32): `Risk(π)|_{s₀,a₀} = sup_T E_π[ζ_T/ζ₀]
//! = sup_T E_π[(Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀)/(ζ₀γ^T)]` (a telescoping identity), and the
//! identity behind step (a) of Prop. 3's proof,
//! `E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] = Σ_{t<T} γ^t E δ(s_t)`.

use crate::r#gen::{self as g, Shape};
use crate::prop3::prop3;
use luc::mdp::{Instance, dataset_states};
use luc::num::{Rational, Tri};
use luc::theory::lemma2::{Lemma2Verdict, check_lemma2};
use luc::theory::reach::Condensation;
use num_traits::{One, Zero};
use proptest::prelude::*;

fn lemma2(inst: &Instance<Rational>) -> Lemma2Verdict<Rational> {
    let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
    check_lemma2(
        &inst.mdp,
        &inst.policy,
        &inst.zeta,
        &Condensation::new(&inst.mdp, &inst.policy),
        &d,
        inst.horizon.unwrap(),
        200_000,
        1e-9,
    )
}

/// Brute force: `E[ζ_T]` for `T = 0..=h` from the pair `(s₀, a₀)`, over every prefix
/// `s₀ a₀ s₁ a₁ … s_T a_T` with `s_{t+1} ∼ P(·|s_t,a_t)` and `a_t ∼ π(·|s_t)` for `t ≥ 1`, and
/// the number of prefixes.
fn expected_zeta(
    inst: &Instance<Rational>,
    s0: usize,
    a0: usize,
    h: usize,
) -> (Vec<Rational>, usize) {
    struct Acc<'a> {
        inst: &'a Instance<Rational>,
        h: usize,
        e: Vec<Rational>,
        count: usize,
    }
    fn go(acc: &mut Acc, t: usize, s: usize, a: usize, p: Rational) {
        let m = acc.inst.mdp.n_actions;
        acc.count += 1;
        acc.e[t] += &p * &acc.inst.zeta[s * m + a];
        if t == acc.h {
            return;
        }
        for (u, pu) in acc.inst.mdp.transitions(s, a) {
            for b in 0..m {
                let pb = acc.inst.policy.probs[u * m + b].clone();
                if pb > Rational::zero() {
                    go(acc, t + 1, u, b, &p * &pu * pb);
                }
            }
        }
    }
    let mut acc = Acc {
        inst,
        h,
        e: vec![Rational::zero(); h + 1],
        count: 0,
    };
    go(&mut acc, 0, s0, a0, Rational::one());
    (acc.e, acc.count)
}

/// The bounded risk `max_{T ≤ h} E[ζ_T]/ζ₀` and the first `T` attaining it, or `None` if `ζ₀ = 0`.
fn brute_risk(
    inst: &Instance<Rational>,
    s0: usize,
    a0: usize,
    h: usize,
) -> Option<(Rational, usize)> {
    let z0 = inst.zeta[s0 * inst.mdp.n_actions + a0].clone();
    if z0.is_zero() {
        return None;
    }
    let (e, _) = expected_zeta(inst, s0, a0, h);
    let mut best: Option<(Rational, usize)> = None;
    for (t, et) in e.iter().enumerate() {
        let r = et / &z0;
        if best.as_ref().is_none_or(|b| r > b.0) {
            best = Some((r, t));
        }
    }
    best
}

proptest! {
    #![proptest_config(g::config("properties/regressions/lemma2.txt", 128))]

    /// Lemma 2 holds on every instance in exact mode: every path identity and every expectation
    /// identity up to the horizon, from every `(s₀ ∈ D, a₀)` (`Unknown` only when D is empty).
    #[test]
    fn lemma2_identity_holds_exactly(case in g::instances(Shape::general())) {
        let inst = &case.0;
        let v = lemma2(inst);
        prop_assert_ne!(v.holds, Tri::False, "failures: {:?}", v.failures);
        prop_assert!(v.failures.is_empty());
        let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
        prop_assert_eq!(v.holds, if d.is_empty() { Tri::Unknown } else { Tri::True });
        prop_assert_eq!(v.path_identities_checked, v.prefixes_checked);
        if v.complete && v.horizon_checked == v.horizon_requested {
            prop_assert_eq!(v.pairs_checked, d.len() * inst.mdp.n_actions);
        }
    }

    /// The identity of Prop. 3's step (a), `E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] = Σ_{t<T} γ^t E δ(s_t)`,
    /// is never false in exact mode.
    #[test]
    fn prop3_step_a_identity_is_never_false(case in g::instances(Shape::general())) {
        let v = prop3(&case.0);
        prop_assert_ne!(v.identity, Tri::False);
        if v.checked {
            prop_assert_eq!(v.identity, Tri::True);
        }
    }

    /// Lemma 2's expectations against brute force on tiny instances (γ = 0 included): from every
    /// `(s₀ ∈ D, a₀)` the enumerated prefixes are counted alike, and the reported bounded risk
    /// `max_{T ≤ H} E[ζ_T/ζ₀]` and its argmax equal those from `E[ζ_T]` computed by enumerating
    /// every prefix with its probability; the undefined terms are exactly those with `ζ₀ = 0`, or `γ = 0` and `T ≥ 1`.
    #[test]
    fn lemma2_risk_agrees_with_brute_force_expectation(case in g::instances(Shape::tiny().horizon(3))) {
        let inst = &case.0;
        let v = lemma2(inst);
        let h = v.horizon_checked;
        prop_assert_eq!(h, 3);
        let m = inst.mdp.n_actions;
        let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
        let mut prefixes = 0;
        let mut undefined = 0;
        let mut i = 0;
        for &s0 in &d {
            for a0 in 0..m {
                let (_, count) = expected_zeta(inst, s0, a0, h);
                prefixes += count;
                if inst.zeta[s0 * m + a0].is_zero() {
                    undefined += h + 1;
                } else if inst.mdp.gamma.is_zero() {
                    // γ^T = 0 for T ≥ 1: the telescoped form is undefined, the risk is not.
                    undefined += h;
                }
                let r = &v.risks[i];
                i += 1;
                prop_assert_eq!((r.s0, r.a0), (s0, a0));
                let b = brute_risk(inst, s0, a0, h);
                prop_assert_eq!(r.risk_lower.clone(), b.as_ref().map(|x| x.0.clone()), "risk of ({}, {})", s0, a0);
                prop_assert_eq!(r.argmax_t, b.as_ref().map(|x| x.1));
                // The enclosure of sup_T: every E[ζ_T/ζ₀] for T up to H + 5, by brute force, is at
                // most the upper bound, and equals the lower bound's maximum when it is exact.
                if let (Some(lo), Some(up)) = (&r.risk_lower, &r.risk_upper) {
                    prop_assert!(lo <= up);
                    let long = brute_risk(inst, s0, a0, h + 5).unwrap().0;
                    prop_assert!(&long <= up, "risk over T ≤ {} is {:?} > upper {:?}", h + 5, long, up);
                    if r.exact {
                        prop_assert_eq!(&long, lo);
                    }
                } else {
                    prop_assert!(r.risk_upper.is_none() && !r.exact);
                }
            }
        }
        prop_assert_eq!(v.prefixes_checked, prefixes);
        prop_assert_eq!(v.undefined_terms, undefined);
    }

    /// Lemma 2's path budget (`Settings::path_budget`, "most trajectory prefixes Lemma 2
    /// enumerates"): the checked horizon is the largest `T ≤ H` whose prefixes, counted by brute
    /// force, fit in the budget, every pair is then enumerated completely, and no more prefixes
    /// than the budget are visited.
    #[test]
    fn lemma2_respects_the_path_budget(case in g::instances(Shape::tiny()), extra in 0usize..40, frac in 0usize..=4) {
        let inst = &case.0;
        let m = inst.mdp.n_actions;
        let h = inst.horizon.unwrap();
        let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
        // total[t]: prefixes of length ≤ t from every (s₀ ∈ D, a₀).
        let total: Vec<usize> = (0..=h)
            .map(|t| d.iter().flat_map(|&s0| (0..m).map(move |a0| (s0, a0))).map(|(s0, a0)| expected_zeta(inst, s0, a0, t).1).sum())
            .collect();
        let budget = total[h] * frac / 4 + extra;
        let reach = Condensation::new(&inst.mdp, &inst.policy);
        let v = check_lemma2(&inst.mdp, &inst.policy, &inst.zeta, &reach, &d, h, budget, 1e-9);
        if total[0] <= budget {
            let expect = (0..=h).filter(|&t| total[t] <= budget).max().unwrap();
            prop_assert_eq!(v.horizon_checked, expect);
            prop_assert!(v.complete);
            prop_assert_eq!(v.prefixes_checked, total[expect]);
            prop_assert!(v.prefixes_checked <= budget);
        } else {
            prop_assert_eq!(v.horizon_checked, 0);
        }
        prop_assert_ne!(v.holds, Tri::False);
    }
}

/// Regression (a bug found by this suite, fixed in lemma2.rs): with γ = 0 the reported risk `max_{T ≤ H} E[ζ_T/ζ₀]` (documented on
/// `PairRisk::risk_lower`, Def. 5 — which does not involve γ) ignores every `T ≥ 1`: the terms are
/// skipped as "undefined" for the identity's right side `(…)/(ζ₀γ^T)`, and the same `continue`
/// also drops them from the risk. Here `s0 → s1` with `ζ(s0,·) = 1/4`, `ζ(s1,·) = 1`: the true
/// bounded risk is `E[ζ_1]/ζ_0 = 4` at `T = 1`; the checker reports `1` at `T = 0`.
#[test]
fn lemma2_risk_with_gamma_zero_counts_every_horizon() {
    let text = r#"{"format":"luc-mdp/1","gamma":"0","states":2,"actions":1,
        "next":[[1],[1]],"dataset":[[0,0,"0",1]],"zeta":[["1/4"],["1"]],
        "policy":[["1"],["1"]],"threshold":"1","horizon":2}"#;
    let inst = match luc::fixture::parse(text, "gamma0", "gamma0").unwrap() {
        luc::fixture::AnyInstance::Exact(i) => i,
        _ => unreachable!(),
    };
    let v = lemma2(&inst);
    let (risk, t) = brute_risk(&inst, 0, 0, 2).unwrap();
    assert_eq!((risk.clone(), t), (g::int(4), 1));
    assert_eq!(
        v.risks[0].risk_lower,
        Some(risk),
        "reported risk {:?} at T = {:?}",
        v.risks[0].risk_lower,
        v.risks[0].argmax_t
    );
    assert_eq!(v.risks[0].argmax_t, Some(t));
}
