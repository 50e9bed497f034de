//! The LUC value estimation (Eq. 5, 6, 8; `theory/luc-estimation.md`): the exact relations between
//! the penalties of Eq. 5, Eq. 8 and the baseline, and that Eq. 5 and Eq. 8 are different
//! objectives (their estimations induce different policies on some problems).

use crate::r#gen as g;
use luc::experiment::RandomProblem;
use luc::num::Rational;
use luc::solve::PolicyForm;
use luc::solve::luc::{EstimationConfig, LucPenalty, Method, estimate, penalty};
use luc::uncertainty::ensemble::{EnsembleConfig, fit};
use proptest::prelude::*;

fn rat() -> impl Strategy<Value = Rational> {
    (0i64..=40, 1i64..=8).prop_map(|(p, q)| g::q(p, q))
}

proptest! {
    #![proptest_config(g::config("properties/regressions/estimation.txt", 256))]

    /// `pen₅(s,a) − pen₈(s,a) = ζ(s,π) − ζ(s,a) + β(1−γ) E ζ(s',π)` and
    /// `pen₈(s,a) = pen_baseline(s,a) + β(γ E ζ(s',π) − ζ(s,a))`, exactly.
    #[test]
    fn penalty_identities(b in 0i64..=8, gm in 0i64..=9, z in rat(), zp in rat(), zn in rat()) {
        let beta = g::q(b, 8);
        let gamma = g::q(gm, 10);
        let p5 = penalty(Method::Luc, LucPenalty::Eq5, &beta, &gamma, &z, &zp, &zn);
        let p8 = penalty(Method::Luc, LucPenalty::Eq8, &beta, &gamma, &z, &zp, &zn);
        let pb = penalty(Method::Baseline, LucPenalty::Eq8, &beta, &gamma, &z, &zp, &zn);
        let one = g::int(1);
        prop_assert_eq!(&p5 - &p8, &zp - &z + &beta * (&one - &gamma) * &zn);
        prop_assert_eq!(p8, pb + &beta * (&gamma * &zn - &z));
    }

    /// Averaged over a policy's actions at a state, Eq. 5 exceeds Eq. 8 by exactly
    /// `β(1−γ) E_{a~π} E ζ(s',π) ≥ 0`.
    #[test]
    fn policy_average_gap(
        b in 0i64..=8, gm in 0i64..=9,
        rows in proptest::collection::vec((1i64..=4, rat(), rat()), 1..=4),
    ) {
        let beta = g::q(b, 8);
        let gamma = g::q(gm, 10);
        let w: i64 = rows.iter().map(|r| r.0).sum();
        let pis: Vec<Rational> = rows.iter().map(|r| g::q(r.0, w)).collect();
        let zp: Rational = pis.iter().zip(&rows).map(|(p, r)| p * &r.1).sum();
        let mut diff = g::int(0);
        let mut next = g::int(0);
        for (p, r) in pis.iter().zip(&rows) {
            let p5 = penalty(Method::Luc, LucPenalty::Eq5, &beta, &gamma, &r.1, &zp, &r.2);
            let p8 = penalty(Method::Luc, LucPenalty::Eq8, &beta, &gamma, &r.1, &zp, &r.2);
            diff += p * (p5 - p8);
            next += p * &r.2;
        }
        prop_assert_eq!(diff, &beta * (g::int(1) - &gamma) * next);
    }
}

/// Eq. 5 and Eq. 8 are different objectives: among the first 100 random problems (fixed seeds),
/// some have different greedy LUC policies under the two.
#[test]
fn eq5_and_eq8_induce_different_policies() {
    let problems = RandomProblem::default();
    let mut differ = 0;
    for seed in 0..100 {
        let p = problems.draw(seed);
        let (n, m, gamma) = (p.mdp.n_states, p.mdp.n_actions, p.mdp.gamma);
        let e = fit(
            n,
            m,
            gamma,
            &p.dataset,
            None,
            &EnsembleConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let z = e.std();
        let cfg = EstimationConfig {
            policy: PolicyForm::Greedy,
            ..Default::default()
        };
        let a = estimate(n, m, gamma, &p.dataset, &z, &cfg).unwrap();
        let b = estimate(
            n,
            m,
            gamma,
            &p.dataset,
            &z,
            &EstimationConfig {
                penalty: LucPenalty::Eq5,
                ..cfg
            },
        )
        .unwrap();
        if let (Some(pa), Some(pb)) = (a.policy, b.policy)
            && pa.probs != pb.probs
        {
            differ += 1;
        }
    }
    assert!(
        differ > 0,
        "Eq. 5 and Eq. 8 gave the same greedy policy on all 100 problems"
    );
    eprintln!("Eq. 5 and Eq. 8 differ in their greedy policy on {differ} of 100 problems");
}

/// **Eq. 8 telescopes.** For any fixed policy π on a dataset that contains every pair, the
/// fixed point of the LUC (Eq. 8) evaluation equals the baseline's plus `β̂·β·ζ(s,a)`:
/// `Y = (1−β)ζ + βγ E ζ(s',π) + γ E Y(s',π)` is solved by `Y = Z − βζ`, `Z = ζ + γ E Z(s',π)` the
/// baseline's discounted penalty. So LUC's Eq. 8 is the baseline with the penalty of the *current*
/// pair reduced by β — its greedy policy favours the more uncertain action by `β̂βζ(s,a)`.
#[test]
fn eq8_is_the_baseline_plus_beta_zeta() {
    use luc::mdp::Sample;
    use luc::solve::luc::evaluate;
    let problems = RandomProblem::default();
    for seed in 0..200 {
        let mut p = problems.draw(seed);
        let (n, m, gamma) = (p.mdp.n_states, p.mdp.n_actions, p.mdp.gamma);
        // Every pair in D: no OOD pairs.
        for s in 0..n {
            for a in 0..m {
                let t = p.mdp.next(s, a).unwrap();
                p.dataset.push(Sample {
                    s,
                    a,
                    r: p.reward[s * m + a],
                    next: t,
                });
            }
        }
        let e = fit(
            n,
            m,
            gamma,
            &p.dataset,
            None,
            &EnsembleConfig {
                seed,
                ..Default::default()
            },
        )
        .unwrap();
        let z = e.std();
        let cfg = EstimationConfig {
            beta_hat: 0.7,
            beta: 0.3,
            tolerance: 1e-13,
            ..Default::default()
        };
        for pi in [
            p.behaviour.clone(),
            luc::solve::policy_from(&z, n, m, PolicyForm::Greedy).unwrap(),
        ] {
            let l = evaluate(n, m, gamma, &p.dataset, &z, &pi, &cfg).unwrap();
            let b = evaluate(n, m, gamma, &p.dataset, &z, &pi, &cfg.baseline()).unwrap();
            for (k, ((fl, fb), zk)) in l.f.iter().zip(&b.f).zip(&z).enumerate() {
                let want = fb + 0.7 * 0.3 * zk;
                assert!(
                    (fl - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "problem {seed}, pair {k}: LUC {fl} vs baseline + β̂βζ {want}"
                );
            }
        }
    }
}
