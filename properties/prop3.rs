//! Proposition 3 (Eq. 72–81): if `E_{d(s₀)} ζ(s₀,π) ≤ c`, then for `s ∈ D` and every `T`,
//! `E_{τ_T∼π, s₀=s} Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ) · max_{s'∈D} δ(s')` with
//! `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)` — refuted by search below — and the variant the
//! harness proves (`closed_variant`): the bound holds at every `(s, T)` whose reach within `T−1`
//! steps stays in D. The checker decides the bound for every `T ≥ 1`; the suites hold that
//! decision against trajectory enumeration and against an independent long propagation.

use crate::r#gen::{self as g, Shape};
use luc::certificate::ClaimId;
use luc::mdp::{Instance, dataset_states};
use luc::num::{Rational, Scalar, Tri};
use luc::theory::prop3::{Prop3Verdict, Settled, check_prop3};
use luc::theory::reach::Condensation;
use num_traits::{One, Zero};
use proptest::prelude::*;

/// Prop. 3 on an instance, with the certificate's weights (first components of D).
pub fn prop3<S: Scalar>(inst: &Instance<S>) -> Prop3Verdict<S> {
    let d = dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states);
    let w = g::first_component_weights(inst);
    let c = inst.threshold.clone().unwrap();
    check_prop3(
        &inst.mdp,
        &inst.policy,
        &inst.zeta_pi(),
        &Condensation::new(&inst.mdp, &inst.policy),
        &c,
        &d,
        &w,
        10_000,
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
        prop_assert!(v.checked || g::naive_in_d(&case.0).iter().all(|b| !b));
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

        let mut closed_variant = true;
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
            let first_fail = (1..=h).find(|&t| lhs[t] > geometric(&gamma, t) * &best);
            for t in 1..=h {
                if closed[t] {
                    closed_variant &= lhs[t] <= geometric(&gamma, t) * &best;
                }
            }
            let start = v.starts.iter().find(|x| x.state == s0).unwrap();
            let listed = v.failures.iter().find(|f| f.state == s0);
            match first_fail {
                // A failure within H: the start is refuted at exactly that first T.
                Some(t) => {
                    prop_assert_eq!(start.all_t, Tri::False);
                    let f = listed.unwrap();
                    prop_assert_eq!(f.length, t);
                    prop_assert_eq!(&f.lhs, &lhs[t]);
                    prop_assert_eq!(&f.rhs, &(geometric(&gamma, t) * &best));
                    prop_assert_eq!(f.closed, closed[t]);
                }
                // None within H: any failure the checker reports lies beyond H.
                None => {
                    if let Some(f) = listed {
                        prop_assert!(f.length > h);
                    }
                }
            }
        }
        if v.bound == Tri::True {
            prop_assert!(v.failures.is_empty());
        }
        prop_assert_ne!(v.closed_variant, Tri::False);
        prop_assert!(closed_variant);
    }

    /// The decision for every `T ≥ 1` against an independent dense propagation to `T = 30`
    /// (exact): a start decided true has no failure up to 30, a refuted start's first failing
    /// `T` is the first one the propagation finds, and a start left undecided is a tight limit or
    /// a capped one.
    #[test]
    fn prop3_all_t_decision_agrees_with_long_propagation(case in g::instances(Shape::tiny())) {
        let inst = &case.0;
        let v = prop3(inst);
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let gamma = inst.mdp.gamma.clone();
        let zp = g::naive_zeta_pi(inst);
        let d_list = g::mask_to_list(&g::naive_in_d(inst));
        if d_list.is_empty() {
            prop_assert!(!v.checked);
            return Ok(());
        }
        let best = v.max_delta_on_d.clone().unwrap();
        for &s0 in &d_list {
            let mut mu = vec![Rational::zero(); n];
            mu[s0] = Rational::one();
            let mut first_fail = None;
            for t in 1..=30usize {
                let mut next = vec![Rational::zero(); n];
                for (s, ms) in mu.iter().enumerate() {
                    if ms.is_zero() {
                        continue;
                    }
                    for a in 0..m {
                        for (u, p) in inst.mdp.transitions(s, a) {
                            next[u] += ms * &inst.policy.probs[s * m + a] * p;
                        }
                    }
                }
                mu = next;
                let e: Rational = (0..n).map(|s| &mu[s] * &zp[s]).sum();
                let lhs = gamma.powi(t) * e - &zp[s0];
                if lhs > geometric(&gamma, t) * &best {
                    first_fail = Some(t);
                    break;
                }
            }
            let start = v.starts.iter().find(|x| x.state == s0).unwrap();
            match start.all_t {
                Tri::True => prop_assert_eq!(first_fail, None),
                Tri::False => {
                    let f = v.failures.iter().find(|f| f.state == s0).unwrap();
                    if f.length <= 30 {
                        prop_assert_eq!(first_fail, Some(f.length));
                    } else {
                        prop_assert_eq!(first_fail, None);
                    }
                }
                Tri::Unknown => prop_assert!(matches!(start.settled, Settled::Tight | Settled::Budget)),
            }
        }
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
    bound_search().assert_refutes(ClaimId::Prop3Bound);
}

/// Regression: the committed counterexample to Prop. 3's bound
/// (`fixtures/counterexamples/prop3-bound.json`, found by the search above) is certified as one,
/// while the step-(a) identity and the closed variant hold.
#[test]
fn prop3_bound_counterexample_fixture() {
    let inst = g::load_exact(BOUND_FIXTURE);
    let rep = g::certify(&inst);
    let cert = &rep.certificate;
    assert_eq!(cert.claim(ClaimId::Prop3Bound).holds, Some(false));
    assert!(cert.claim(ClaimId::Prop3Bound).counterexample);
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

/// A chain `d0 → x1 → … → xk → z` (γ = 1/2, ζ = 0 but ζ(xk) = `zk`) beside `dA → dB` (ζ 0, 2),
/// D = {d0, dA}: `max_D δ = 1`, so `L = 2` from d0 and the bound at `T` reads
/// `2^{−T}(ζ(s_T) + 2) ≤ 2`, which first fails at `T = k` exactly when `zk > 2^{k+1} − 2`.
fn late_chain(k: usize, zk: &str) -> Instance<Rational> {
    let mut states: Vec<String> = vec!["d0".into()];
    states.extend((1..=k).map(|i| format!("x{i}")));
    states.extend(["z".into(), "dA".into(), "dB".into()]);
    let mut next: Vec<String> = (1..=k).map(|i| format!("[\"x{i}\"]")).collect();
    next.push("[\"z\"]".into()); // xk → z
    next.extend(["[\"z\"]".into(), "[\"dB\"]".into(), "[\"dB\"]".into()]);
    let mut zeta: Vec<String> = vec!["[\"0\"]".into(); k];
    zeta.push(format!("[\"{zk}\"]"));
    zeta.extend(["[\"0\"]".into(), "[\"0\"]".into(), "[\"2\"]".into()]);
    let names: Vec<String> = states.iter().map(|s| format!("\"{s}\"")).collect();
    let text = format!(
        r#"{{"format":"luc-mdp/1","gamma":"1/2","states":[{}],"actions":["go"],
        "next":[{}],"dataset":[["d0","go","0","x1"],["dA","go","0","dB"]],
        "zeta":[{}],"policy":[{}],"threshold":"1"}}"#,
        names.join(","),
        next.join(","),
        zeta.join(","),
        vec!["[\"1\"]"; states.len()].join(",")
    );
    match luc::fixture::parse(&text, "late", "late").unwrap() {
        luc::fixture::AnyInstance::Exact(i) => i,
        _ => unreachable!(),
    }
}

/// The bound is a claim for every T: a violation that first appears at T = 8 (past the default
/// horizon of Lemma 2's cross-check) and one at T = 66 (past the largest horizon the CLI accepts)
/// are both found, at exactly that T, and refute `prop3.bound`.
#[test]
fn prop3_late_violations_are_found() {
    for (k, zk) in [(8usize, "512"), (66, "147573952589676412928")] {
        let inst = late_chain(k, zk);
        let rep = g::certify(&inst);
        let cl = rep.certificate.claim(ClaimId::Prop3Bound);
        assert_eq!(cl.holds, Some(false), "k = {k}");
        assert_eq!(cl.status, "falsified");
        assert!(cl.counterexample);
        let f = &rep.prop3.failures[0];
        assert_eq!((f.state, f.length), (0, k), "first failure at T = {k}");
        assert!(rep.prop3.complete);
    }
}

/// Just below the threshold of the late violation (`ζ(xk) = 2^{k+1} − 4`) the bound holds for
/// every T, and the certificate says so only after checking past the violation's T.
#[test]
fn prop3_holds_for_every_t_when_the_margin_settles_it() {
    let inst = late_chain(66, "147573952589676412924");
    let rep = g::certify(&inst);
    let cl = rep.certificate.claim(ClaimId::Prop3Bound);
    assert_eq!((cl.holds, cl.status), (Some(true), "verified"));
    assert!(rep.prop3.complete && rep.prop3.longest_checked >= 66);
    assert!(
        rep.prop3
            .starts
            .iter()
            .all(|s| s.settled == Settled::Margin)
    );
}

/// A step cap below the violation's T leaves the claim `bounded` with the T covered, never
/// `verified`, and `holds` null.
#[test]
fn prop3_capped_is_bounded_not_verified() {
    let inst = late_chain(66, "147573952589676412928");
    let settings = luc::theory::Settings {
        max_steps: 10,
        ..Default::default()
    };
    let rep = luc::certificate::certify(&inst, &settings).unwrap();
    let cl = rep.certificate.claim(ClaimId::Prop3Bound);
    assert_eq!((cl.holds, cl.status), (None, "bounded"));
    assert_eq!(rep.prop3.covered_length, Some(10));
    assert!(cl.reading.contains("covered T ≤ 10"), "{}", cl.reading);
}

/// Tight limits (`ζ₀ + max_D δ/(1−γ) = 0`, so the bound reads `E ζ_T ≤ ζ₀`), γ = 1/2, D = {s0},
/// `s0 → ½ s1 + ½ s2`, ζ(s0, s1, s2) = 1, 3/2, 1/2:
/// * `s1 → ½ s1 + ½ s2`, `s2 → s2`: ζ is a supermartingale on the reach, decided true;
/// * `s1 → s4 → s1` (ζ(s4) = 1, so ζ rises at s4), `s2 → s3 → s2` (ζ(s3) = 3/4, rises at s2):
///   not a supermartingale, but the distribution repeats with period 2 (`E ζ_T` = 1, 7/8, …),
///   decided true;
/// * `s1 → ½ s1 + ½ s2`, `s2 → ½ s2 + ½ s3`, `s3 → s3`, ζ(s3) = 3/4: ζ rises at s2 and the
///   distribution never repeats; `E ζ_T ≤ 1` at every T, but no sufficient condition of the
///   checker proves it: `undecided` with the reason, never `verified`;
/// * the same with ζ(s3) = 2: `E ζ_T → 2 > 1`, decided false at the first T where it exceeds 1.
#[test]
fn prop3_tight_limits() {
    let tight = |rows: &str, z3: &str| {
        let text = format!(
            r#"{{"format":"luc-mdp/1","gamma":"1/2","states":["s0","s1","s2","s3","s4"],"actions":["go"],
            "transitions":[[[["s1","1/2"],["s2","1/2"]]],{rows},[[["s1","1"]]]],
            "dataset":[["s0","go","0","s1"]],"zeta":[["1"],["3/2"],["1/2"],["{z3}"],["1"]],
            "policy":[["1"],["1"],["1"],["1"],["1"]],"threshold":"2"}}"#
        );
        match luc::fixture::parse(&text, "tight", "tight").unwrap() {
            luc::fixture::AnyInstance::Exact(i) => g::certify(&i),
            _ => unreachable!(),
        }
    };
    let half = r#"[[["s1","1/2"],["s2","1/2"]]]"#;
    let cases = [
        (
            format!(r#"{half},[[["s2","1"]]],[[["s3","1"]]]"#),
            "1/2",
            Some(true),
            Settled::Supermartingale,
        ),
        (
            r#"[[["s4","1"]]],[[["s3","1"]]],[[["s2","1"]]]"#.to_string(),
            "3/4",
            Some(true),
            Settled::Periodic,
        ),
        (
            format!(r#"{half},[[["s2","1/2"],["s3","1/2"]]],[[["s3","1"]]]"#),
            "3/4",
            None,
            Settled::Tight,
        ),
        (
            format!(r#"{half},[[["s2","1/2"],["s3","1/2"]]],[[["s3","1"]]]"#),
            "2",
            Some(false),
            Settled::Counterexample,
        ),
    ];
    for (rows, z3, holds, settled) in cases {
        let rep = tight(&rows, z3);
        let cl = rep.certificate.claim(ClaimId::Prop3Bound);
        assert_eq!(cl.holds, holds, "{rows} ζ(s3) = {z3}: {}", cl.reading);
        assert_eq!(rep.prop3.starts[0].settled, settled, "{rows} ζ(s3) = {z3}");
        assert_eq!(rep.prop3.starts[0].limit_margin, g::int(0));
        if holds.is_none() {
            assert_eq!(cl.status, "undecided");
            let why = rep.prop3.undecided_reason.as_ref().unwrap();
            assert!(why.contains("tight limit"), "{why}");
        }
    }
}

/// Past the step cap a start with `L < 0` is still decided false, at the `T` the geometric lower
/// bound names, and that `T` is a real failure: `d0 → x1 → x1`, ζ = 1, 0, γ = 1/2, D = {d0}
/// (`L = −1`; the bound holds at T = 1 with equality and fails at T = 2). With one step allowed
/// the certificate says it fails at T = 2, which the uncapped check confirms.
#[test]
fn prop3_negative_limit_past_the_cap_is_falsified_at_a_named_t() {
    let text = r#"{"format":"luc-mdp/1","gamma":"1/2","states":["d0","x1"],"actions":["go"],
        "next":[["x1"],["x1"]],"dataset":[["d0","go","0","x1"]],"zeta":[["1"],["0"]],
        "policy":[["1"],["1"]],"threshold":"2"}"#;
    let inst = match luc::fixture::parse(text, "neg", "neg").unwrap() {
        luc::fixture::AnyInstance::Exact(i) => i,
        _ => unreachable!(),
    };
    let capped = luc::theory::Settings {
        max_steps: 1,
        ..Default::default()
    };
    let rep = luc::certificate::certify(&inst, &capped).unwrap();
    let cl = rep.certificate.claim(ClaimId::Prop3Bound);
    assert_eq!((cl.holds, cl.status), (Some(false), "falsified"));
    assert!(cl.counterexample);
    assert_eq!(rep.prop3.first_fails_by, Some((0, 2)));
    assert_eq!(rep.prop3.starts[0].settled, Settled::FailsBy);
    let full = g::certify(&inst);
    assert_eq!(full.prop3.failures[0].length, 2);
}

/// In f64 a tight limit that is slightly negative is not settled by the shortcuts that need
/// `L ≥ 0` (a supermartingale, a repeating point mass): never `verified` where the exact
/// instance is refuted (regressions found by review: γ = 1/20 with ζ = 1/2, 0.499999998 on a
/// two-state chain; a 2-cycle beside a data state with ζ = 1 + 10⁻¹²).
#[test]
fn prop3_f64_near_tight_limits_are_not_verified() {
    for (f64_text, exact_text) in [
        (
            r#"{"format":"luc-mdp/1","gamma":0.05,"states":["s0","s1"],"actions":["a0"],"next":[[1],[1]],
               "zeta":[[0.5],[0.499999998]],"threshold":1.0,"dataset":[[0,0,0.0,1]],"policy":[[1.0],[1.0]]}"#,
            r#"{"format":"luc-mdp/1","gamma":"1/20","states":["s0","s1"],"actions":["a0"],"next":[[1],[1]],
               "zeta":[["1/2"],["0.499999998"]],"threshold":"1","dataset":[[0,0,"0",1]],"policy":[["1"],["1"]]}"#,
        ),
        (
            r#"{"format":"luc-mdp/1","gamma":0.5,"states":["s0","s1","s2","s3"],"actions":["a0"],
               "next":[[1],[2],[1],[3]],"zeta":[[1.0],[0.1],[0.2],[1.000000000001]],"threshold":5.0,
               "dataset":[[0,0,0.0,1],[3,0,0.0,3]],"policy":[[1.0],[1.0],[1.0],[1.0]]}"#,
            r#"{"format":"luc-mdp/1","gamma":"1/2","states":["s0","s1","s2","s3"],"actions":["a0"],
               "next":[[1],[2],[1],[3]],"zeta":[["1"],["1/10"],["1/5"],["1.000000000001"]],"threshold":"5",
               "dataset":[[0,0,"0",1],[3,0,"0",3]],"policy":[["1"],["1"],["1"],["1"]]}"#,
        ),
    ] {
        let exact = match luc::fixture::parse(exact_text, "x", "x").unwrap() {
            luc::fixture::AnyInstance::Exact(i) => g::certify(&i),
            _ => unreachable!(),
        };
        assert_eq!(
            exact.certificate.claim(ClaimId::Prop3Bound).holds,
            Some(false)
        );
        let float = match luc::fixture::parse(f64_text, "f", "f").unwrap() {
            luc::fixture::AnyInstance::Float(i) => g::certify(&i),
            _ => unreachable!(),
        };
        let cl = float.certificate.claim(ClaimId::Prop3Bound);
        assert_ne!(cl.holds, Some(true), "{}", cl.reading);
    }
}
