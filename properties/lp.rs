//! The LPs of `src/solve/lp.rs` (`theory/lp.md`): the occupancy-measure LP of a discounted MDP
//! (its optimum is `Σ ρ₀ V*`, its dual `V*`), the reliable LP on `W` (the largest invariant
//! subset of G) and the exact re-check of their certificates (`luc verify`).
//!
//! * the LP optimum and dual equal value iteration's `V*` to 1e-7, and the certificate verifies;
//! * `W` contains every set with the invariance property (brute force over subsets);
//! * the reliable optimum is at most the unconstrained one, at least the return of every
//!   deterministic policy that keeps all it reaches inside its own reliable region (brute force),
//!   and the policy read off it keeps the agent in `W` with `ζ(s,π) ≤ c`, exactly;
//! * a certificate with one dual value of a start state altered is rejected;
//! * (feature `highs`) HiGHS and clarabel agree on both LPs to 1e-7, both certificates verify,
//!   on small instances and on random MDPs of a few hundred states, and an altered HiGHS
//!   certificate is rejected.

use crate::r#gen::{self as g, Shape};
use luc::mdp::Instance;
use luc::num::Rational;
use luc::solve::lp::{
    LpCertificate, LpData, LpKind, LpSettings, Starts, certify_lp, read_policy, verify,
};
use luc::solve::value_iteration;
use num_traits::{One, Zero};
use proptest::prelude::*;

fn settings(starts: Starts, reliable: bool) -> LpSettings {
    LpSettings {
        starts,
        reliable,
        ..Default::default()
    }
}

/// `V*` by value iteration on the f64 MDP.
fn v_star(inst: &Instance<Rational>) -> Vec<f64> {
    let f = inst.to_f64();
    let r = f.mdp.reward.clone().expect("with_reward");
    let (q, conv) = value_iteration(&f.mdp, &r, 1e-13, 100_000);
    assert_eq!(conv.status, luc::solve::Status::Converged);
    let m = f.mdp.n_actions;
    q.chunks(m)
        .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        .collect()
}

/// States reachable from `starts` under `pol` (exact rows).
fn reachable(
    data: &LpData,
    pol: &[(usize, Vec<(usize, Rational)>)],
    starts: &[usize],
) -> Option<Vec<usize>> {
    let m = data.m();
    let mut seen = vec![false; data.n()];
    let mut stack: Vec<usize> = starts.to_vec();
    for &s in starts {
        seen[s] = true;
    }
    while let Some(s) = stack.pop() {
        let row = &pol.iter().find(|e| e.0 == s)?.1;
        for (a, _) in row {
            for (t, _) in &data.trans[s * m + a] {
                if !seen[*t] {
                    seen[*t] = true;
                    stack.push(*t);
                }
            }
        }
    }
    Some((0..data.n()).filter(|&s| seen[s]).collect())
}

/// Does the set `u` have W's defining property (every state has an action that stays in `u`
/// with ζ ≤ c)?
fn invariant(data: &LpData, u: &[bool]) -> bool {
    let m = data.m();
    let c = data.threshold.clone().unwrap();
    (0..data.n()).filter(|&s| u[s]).all(|s| {
        (0..m).any(|a| {
            let k = s * m + a;
            data.zeta[k] <= c && data.trans[k].iter().all(|&(t, _)| u[t])
        })
    })
}

proptest! {
    #![proptest_config(g::config("properties/regressions/lp.txt", 48))]

    /// The primal LP's optimum equals `Σ ρ₀ V*` and its dual equals `V*` (uniform ρ₀ on all
    /// states), to 1e-7; the certificate passes `verify`.
    #[test]
    fn lp_equals_value_iteration(case in g::instances(Shape::small().with_reward())) {
        let inst = &case.0;
        let cert = certify_lp(inst, &settings(Starts::All, false)).unwrap();
        let v = v_star(inst);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        prop_assert!((cert.optimal.value - mean).abs() <= 1e-7,
            "LP {} vs VI {}", cert.optimal.value, mean);
        for &(s, vs) in &cert.optimal.v {
            prop_assert!((vs - v[s]).abs() <= 1e-7, "v({s}) = {vs} vs V* {}", v[s]);
        }
        let rep = verify(&cert, 1e-7).unwrap();
        prop_assert!(rep.accepted, "{rep:?}");
    }

    /// `W` is the largest invariant subset: every subset with the property lies inside it.
    #[test]
    fn region_is_the_largest_invariant_set(case in g::instances(Shape::small().with_reward())) {
        let data = LpData::from_instance(&case.0).unwrap();
        let w = data.invariant_region().unwrap();
        prop_assert!(invariant(&data, &w));
        let n = data.n();
        for mask in 0u32..(1 << n) {
            let u: Vec<bool> = (0..n).map(|s| mask >> s & 1 == 1).collect();
            if invariant(&data, &u) {
                prop_assert!((0..n).all(|s| !u[s] || w[s]), "{u:?} ⊄ W = {w:?}");
            }
        }
    }

    /// The reliable LP: below the optimum, above every deterministic policy that keeps all it
    /// reaches inside its own G, its policy stays in W with ζ(s,π) ≤ c exactly, and both
    /// certificates verify.
    #[test]
    fn reliable_lp_brackets_the_reliable_policies(case in g::instances(Shape::tiny().with_reward())) {
        let inst = &case.0;
        let data = LpData::from_instance(inst).unwrap();
        let cert = certify_lp(inst, &settings(Starts::All, true)).unwrap();
        let Some(rel) = cert.reliable.as_ref() else {
            // Only an empty W (no start state in it) may skip it, and it says why.
            let w = data.invariant_region().unwrap();
            prop_assert!(!w.iter().any(|&x| x));
            prop_assert!(cert.reliable_skipped.as_deref().unwrap_or("").contains("no start state in W"));
            return Ok(());
        };
        prop_assert!(rel.value <= cert.optimal.value + 1e-7);
        let rep = verify(&cert, 1e-7).unwrap();
        prop_assert!(rep.accepted, "{rep:?}");
        // The read policy is exactly feasible.
        let pol = read_policy(&data, rel).unwrap();
        let w = rel.region.clone().unwrap();
        let reach = reachable(&data, &pol, &rel.starts).unwrap();
        let c = data.threshold.clone().unwrap();
        let m = data.m();
        for s in &reach {
            prop_assert!(w.binary_search(s).is_ok(), "reached {s} outside W");
            let row = &pol.iter().find(|e| e.0 == *s).unwrap().1;
            let z = row.iter().fold(Rational::zero(), |acc, (a, p)| acc + p.clone() * data.zeta[s * m + a].clone());
            prop_assert!(z <= c, "ζ({s},π) = {z} > c");
            let total = row.iter().fold(Rational::zero(), |acc, (_, p)| acc + p.clone());
            prop_assert!(total == Rational::one());
        }
        // Brute force over deterministic policies.
        let (n, m) = (data.n(), data.m());
        let f = inst.to_f64();
        let r = f.mdp.reward.clone().unwrap();
        let mut choice = vec![0usize; n];
        loop {
            let pol: Vec<(usize, Vec<(usize, Rational)>)> =
                (0..n).map(|s| (s, vec![(choice[s], Rational::one())])).collect();
            let reach = reachable(&data, &pol, &rel.starts).unwrap();
            if reach.iter().all(|&s| data.zeta[s * m + choice[s]] <= c) {
                let p = luc::mdp::Policy::<f64>::deterministic(m, &choice);
                // policy_evaluation gives Q^π; V^π(s) = Q^π(s, choice[s]).
                let q = luc::solve::policy_evaluation(&f.mdp, &r, &p).unwrap();
                let val = rel.starts.iter().map(|&s| q[s * m + choice[s]]).sum::<f64>()
                    / rel.starts.len() as f64;
                prop_assert!(val <= rel.value + 1e-7, "{choice:?} reaches {val} > {}", rel.value);
            }
            let mut i = 0;
            while i < n {
                choice[i] += 1;
                if choice[i] < m { break; }
                choice[i] = 0;
                i += 1;
            }
            if i == n { break; }
        }
    }

    /// One dual value of a start state altered (by ±1/100) makes `verify` reject the
    /// certificate; the unaltered one is accepted.
    #[test]
    fn an_altered_dual_is_rejected(
        case in g::instances(Shape::small().with_reward()),
        which in 0usize..1000,
        up in any::<bool>(),
    ) {
        let cert = certify_lp(&case.0, &settings(Starts::Dataset, false)).unwrap();
        prop_assert!(verify(&cert, 1e-7).unwrap().accepted);
        let starts = cert.optimal.starts.clone();
        let s = starts[which % starts.len()];
        let mut bad: LpCertificate = cert.clone();
        let e = bad.optimal.v.iter_mut().find(|e| e.0 == s).unwrap();
        e.1 += if up { 0.01 } else { -0.01 };
        let rep = verify(&bad, 1e-7).unwrap();
        prop_assert!(!rep.accepted, "altered v({s}) accepted: {rep:?}");
        prop_assert_eq!(rep.checks[0].kind, LpKind::Optimal);
    }
}

/// clarabel stopped by its iteration limit is reported as such, not as a number.
#[test]
fn a_solver_failure_is_an_error() {
    let text = luc::examples::get("figure1-offline").unwrap();
    let luc::fixture::AnyInstance::Exact(inst) =
        luc::fixture::parse(text, "figure1-offline", "figure1-offline").unwrap()
    else {
        panic!("exact fixture")
    };
    let err = certify_lp(
        &inst,
        &LpSettings {
            max_iter: 1,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("MaxIterations"), "{err}");
}

/// Both solvers on one instance: the optimal and the reliable optima agree to 1e-7, each
/// certificate is accepted and records its solver, and an altered dual of the HiGHS certificate
/// is rejected.
#[cfg(feature = "highs")]
fn solvers_agree(
    inst: &Instance<impl luc::num::Scalar>,
    starts: Starts,
) -> Result<(), TestCaseError> {
    use luc::solve::lp::{Solver, SolverChoice};
    let with = |solver| LpSettings {
        solver,
        ..settings(starts, true)
    };
    let a = certify_lp(inst, &with(SolverChoice::Clarabel)).unwrap();
    let b = certify_lp(inst, &with(SolverChoice::Highs)).unwrap();
    prop_assert_eq!(a.optimal.solver, Solver::Clarabel);
    prop_assert_eq!(b.optimal.solver, Solver::Highs);
    prop_assert!(
        (a.optimal.value - b.optimal.value).abs() <= 1e-7,
        "optimal: clarabel {} vs HiGHS {}",
        a.optimal.value,
        b.optimal.value
    );
    prop_assert_eq!(a.reliable.is_some(), b.reliable.is_some());
    if let (Some(ra), Some(rb)) = (&a.reliable, &b.reliable) {
        prop_assert_eq!(rb.solver, Solver::Highs);
        prop_assert!(
            (ra.value - rb.value).abs() <= 1e-7,
            "reliable: clarabel {} vs HiGHS {}",
            ra.value,
            rb.value
        );
    }
    for cert in [&a, &b] {
        let rep = verify(cert, 1e-7).unwrap();
        prop_assert!(rep.accepted, "{rep:?}");
    }
    let mut bad: LpCertificate = b.clone();
    let s = bad.optimal.starts[0];
    bad.optimal.v.iter_mut().find(|e| e.0 == s).unwrap().1 += 0.01;
    prop_assert!(
        !verify(&bad, 1e-7).unwrap().accepted,
        "altered HiGHS v({s}) accepted"
    );
    Ok(())
}

#[cfg(feature = "highs")]
proptest! {
    #![proptest_config(g::config("properties/regressions/lp.txt", 32))]

    /// HiGHS and clarabel agree on both LPs of small instances and both certificates verify.
    #[test]
    fn highs_agrees_with_clarabel(case in g::instances(Shape::small().with_reward()), all in any::<bool>()) {
        solvers_agree(&case.0, if all { Starts::All } else { Starts::Dataset })?;
    }
}

#[cfg(feature = "highs")]
#[path = "../benches/lp_instance.rs"]
mod lp_instance;

/// HiGHS and clarabel agree on random MDPs of a few hundred states (the size where `auto`
/// switches solvers), both LPs, and both certificates verify.
#[cfg(feature = "highs")]
#[test]
fn highs_agrees_with_clarabel_on_random_mdps() {
    for (n, seed) in [(150, 1), (400, 2)] {
        solvers_agree(&lp_instance::random_lp_instance(n, seed), Starts::Dataset).unwrap();
    }
}
