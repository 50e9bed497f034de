//! Proposition 3 (Eq. 72–81): if `E_{d(s₀)} ζ(s₀,π) ≤ c`, then for `s ∈ D` and every `T`,
//! `E_{τ_T∼π, s₀=s} Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ) · max_{s'∈D} δ(s')` with
//! `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)` — refuted by search below — and the variant the
//! harness proves (`closed_variant`): the bound holds at every `(s, T)` whose reach within `T−1`
//! steps stays in D.

use crate::r#gen::{self as g, Shape};
use luc::mdp::{Instance, dataset_states};
use luc::num::{Rational, Scalar, Tri};
use luc::theory::prop3::{Prop3Verdict, check_prop3};
use num_traits::{One, Zero};
use proptest::prelude::*;

/// Prop. 3 on an instance, with the certificate's weights (first components of D).
pub fn prop3<S: Scalar>(inst: &Instance<S>) -> Prop3Verdict<S> {
    let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
    let w = g::first_component_weights(inst);
    let h = inst.horizon.unwrap_or(4);
    let c = inst.threshold.clone().unwrap();
    check_prop3(
        &inst.mdp,
        &inst.policy,
        &inst.zeta_pi(),
        &c,
        &d,
        &w,
        h,
        50_000_000,
        1e-9,
    )
}

/// Whether an instance refutes Prop. 3's bound (the `prop3.bound` counterexample).
pub fn bound_counterexample(inst: &Instance<Rational>) -> bool {
    let v = prop3(inst);
    v.hypothesis == Tri::True && v.bound == Tri::False
}

const BOUND_BUDGET: u32 = 1000;
const BOUND_FIXTURE: &str = "fixtures/counterexamples/prop3-bound.json";

fn bound_search() -> g::Found {
    g::search(
        g::instances(Shape::general()),
        BOUND_BUDGET,
        g::SEARCH_SEED,
        bound_counterexample,
    )
    .unwrap_or_else(|| panic!("no counterexample to Prop. 3's bound in {BOUND_BUDGET} cases"))
}

/// `(1−γ^T)/(1−γ)`.
fn geometric(gamma: &Rational, t: usize) -> Rational {
    (0..t).fold(Rational::zero(), |acc, k| acc + gamma.powi(k))
}

proptest! {
    #![proptest_config(g::config("properties/regressions/prop3.txt", 256))]

    /// The proved variant of Prop. 3: wherever every state reached from `s ∈ D` within `T−1` steps
    /// lies in D, `E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] = Σ_{t<T} γ^t E δ(s_t) ≤ Σ_{t<T} γ^t max_D δ`,
    /// so `closed_variant` is never false (exact, deterministic and stochastic MDPs).
    #[test]
    fn prop3_closed_variant_is_never_false(case in g::instances(Shape::general())) {
        let v = prop3(&case.0);
        prop_assert!(v.checked || v.horizon == 0 || g::naive_in_d(&case.0).iter().all(|b| !b));
        prop_assert_ne!(v.closed_variant, Tri::False, "failures: {:?}", v.failures);
        for p in &v.failures {
            prop_assert!(!p.closed, "a failing point with closed reach: {:?}", p);
            prop_assert!(p.escape.is_some());
        }
    }

    /// Prop. 3's two sides against brute force on tiny instances: the left side by enumerating
    /// every trajectory of `T ≤ H` transitions with its probability, the right side from δ
    /// computed directly, the hypothesis from the empirical distribution of first components;
    /// `bound`, `closed_variant` and the listed failures agree.
    #[test]
    fn prop3_agrees_with_trajectory_enumeration(case in g::instances(Shape::tiny())) {
        let inst = &case.0;
        let v = prop3(inst);
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let gamma = inst.mdp.gamma.clone();
        let h = inst.horizon.unwrap();
        let zp = g::naive_zeta_pi(inst);
        let d = g::naive_in_d(inst);
        let d_list = g::mask_to_list(&d);
        if d_list.is_empty() {
            return Ok(());
        }
        // δ(s) = γ Σ_a π(a|s) Σ_s' P(s'|s,a) ζ(s',π) − ζ(s,π).
        let delta: Vec<Rational> = (0..n).map(|s| {
            let mut e = Rational::zero();
            for a in 0..m {
                for (t, p) in inst.mdp.transitions(s, a) {
                    e += &inst.policy.probs[s * m + a] * &p * &zp[t];
                }
            }
            &gamma * e - &zp[s]
        }).collect();
        let best = d_list.iter().map(|&s| delta[s].clone()).max().unwrap();
        prop_assert_eq!(v.max_delta_on_d.as_ref(), Some(&best));
        // The hypothesis: Σ_s N(s) ζ(s,π) / N ≤ c over first components.
        let total = inst.dataset.len() as i64;
        let mean = inst.dataset.iter().fold(Rational::zero(), |acc, x| acc + &zp[x.s]) / g::int(total);
        prop_assert_eq!(v.mean_zeta_on_d.as_ref(), Some(&mean));
        prop_assert_eq!(v.hypothesis, Tri::from_bool(mean <= g::threshold(inst)));

        let (mut bound, mut closed_variant, mut fails) = (true, true, 0usize);
        for &s0 in &d_list {
            // lhs[T] = Σ_paths P(path) Σ_{t<T} (γ^{t+1} ζ_{t+1} − γ^t ζ_t); closed[T]: s_0..s_{T−1} ∈ D.
            let mut lhs = vec![Rational::zero(); h + 1];
            let mut closed = vec![true; h + 1];
            g::for_each_trajectory(inst, s0, h, &mut |states, actions| {
                let t_len = actions.len();
                // The probability of this trajectory (action and successor chosen at each step).
                let mut p = Rational::one();
                for (w, &a) in states.windows(2).zip(actions) {
                    let pt = inst.mdp.transitions(w[0], a).into_iter().find(|x| x.0 == w[1]).unwrap().1;
                    p = p * &inst.policy.probs[w[0] * m + a] * pt;
                }
                let mut sum = Rational::zero();
                for t in 0..t_len {
                    sum += gamma.powi(t + 1) * &zp[states[t + 1]] - gamma.powi(t) * &zp[states[t]];
                }
                lhs[t_len] += p * sum;
                if !d[states[t_len]] {
                    for flag in closed.iter_mut().skip(t_len + 1) {
                        *flag = false;
                    }
                }
            });
            for t in 1..=h {
                let rhs = geometric(&gamma, t) * &best;
                let ok = lhs[t] <= rhs;
                bound &= ok;
                if closed[t] {
                    closed_variant &= ok;
                }
                if !ok {
                    if fails < 50 {
                        let f = &v.failures[fails];
                        prop_assert_eq!((f.state, f.length), (s0, t));
                        prop_assert_eq!(&f.lhs, &lhs[t]);
                        prop_assert_eq!(&f.rhs, &rhs);
                        prop_assert_eq!(f.closed, closed[t]);
                    }
                    fails += 1;
                }
            }
        }
        prop_assert_eq!(v.bound, Tri::from_bool(bound));
        prop_assert_eq!(v.closed_variant, Tri::from_bool(closed_variant));
        prop_assert_eq!(v.failures.len(), fails.min(50));
        prop_assert!(closed_variant);
    }

    /// Prop. 3 in `f64`: never contradicts the exact verdicts, and the proved variant is never false.
    #[test]
    fn f64_prop3_agrees_with_exact(case in g::instances(Shape::general())) {
        let ve = prop3(&case.0);
        let vf = prop3(&g::to_f64(&case.0));
        prop_assert_ne!(vf.closed_variant, Tri::False);
        for (e, f) in [(ve.hypothesis, vf.hypothesis), (ve.bound, vf.bound), (ve.identity, vf.identity)] {
            prop_assert!(f == e || f == Tri::Unknown, "exact {:?}, f64 {:?}", e, f);
        }
    }
}

/// Prop. 3's bound as printed is false: a proptest search (2–10 states, deterministic or
/// stochastic, fixed seed) finds, within the case budget, an instance satisfying the hypothesis
/// `E_{d(s₀)} ζ(s₀,π) ≤ c` on which the bound fails; the shrunk instance is certified as a
/// `prop3.bound` counterexample.
#[test]
fn prop3_bound_search_finds_counterexample() {
    bound_search().assert_refutes("prop3.bound");
}

/// Regression: the committed counterexample to Prop. 3's bound
/// (`fixtures/counterexamples/prop3-bound.json`, found by the search above) is certified as one,
/// while the step-(a) identity and the closed variant hold.
#[test]
fn prop3_bound_counterexample_fixture() {
    let inst = g::load_exact(BOUND_FIXTURE);
    let rep = g::certify(&inst);
    let claims = &rep.certificate.claims;
    assert_eq!(claims["prop3.bound"].holds, Some(false));
    assert!(claims["prop3.bound"].counterexample);
    assert_eq!(rep.prop3.hypothesis, Tri::True);
    assert_eq!(rep.prop3.identity, Tri::True);
    assert_ne!(rep.prop3.closed_variant, Tri::False);
    assert!(
        rep.prop3
            .failures
            .iter()
            .all(|p| !p.closed && p.escape.is_some())
    );
}

/// Rewrites `fixtures/counterexamples/prop3-bound.json` from the search.
#[test]
#[ignore = "writes fixtures/counterexamples/prop3-bound.json"]
fn regenerate_prop3_bound_fixture() {
    let f = bound_search();
    let description = format!(
        "Proposition 3's bound (Eq. 78-81) fails although its hypothesis E_d ζ(s0,π) ≤ c holds: \
         a trajectory from D reaches a state outside D whose one-step growth δ exceeds max_D δ \
         (step (c) of the proof assumes reached states stay in D). {}",
        f.provenance(
            "prop3_bound_search_finds_counterexample",
            "properties/prop3.rs",
            "MDPs of 2-10 states and 1-4 actions, deterministic or stochastic"
        )
    );
    g::write_fixture(
        &g::package_path(BOUND_FIXTURE),
        "prop3-bound",
        description,
        &f.case.0,
    );
}
