//! Lemma 3 (App. A.2, Eq. 33), as printed and repaired (`theory/lemma3.md`): the contraction of
//! the Bellman optimality operator `T` of a kernel ([`super::bellman`]) in `‖·‖_d`, with the
//! recoverability factor of Definition 4 ([`super::recoverability`]) as printed and the
//! concentrability `C_t` in the repair ([`concentrability`]).

use super::bellman::{greedy, iterate, max_values};
use super::recoverability::{Bound, inverse_recoverability};
use super::thm2::d_norm;
use crate::mdp::Rows;
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// Lemma 3's "pessimistic" policy of `f₁` and `f₂`: `π₁(·|s)` where `f₁(s,π₁) ≤ f₂(s,π₂)`,
/// otherwise `π₂(·|s)`, `πᵢ` the greedy policy of `fᵢ` (ties between the two values: π₁, the
/// first clause as printed).
pub fn pessimistic<S: Scalar>(f1: &[S], f2: &[S], m: usize) -> Vec<usize> {
    let (g1, g2) = (greedy(f1, m), greedy(f2, m));
    let (v1, v2) = (max_values(f1, m), max_values(f2, m));
    (0..g1.len())
        .map(|s| if v1[s] <= v2[s] { g1[s] } else { g2[s] })
        .collect()
}

/// The `t`-step concentrability of `d` under the kernel `rows`, the factor of the repaired Lemma 3:
/// `C_t = max_x ν_t(x)/d(x)`, `ν_t(x) = sup_σ P_{x₀~d, σ}(x_t = x)` over every (history-dependent)
/// policy σ for the actions `a₁ … a_t` (`a₀` is the data's). `ν_t(x)` is the `t`-step max-DP
/// `U_j(y) = Σ_{s'} P(s'|y) max_{a'} U_{j−1}(s',a')`, `U₀ = 1_x`, weighted by `d`. `None` is
/// `C_t = ∞`: a pair without data is reached with positive probability. `C₀ = 1`.
pub fn concentrability<S: Scalar>(rows: &Rows<S>, d: &[S], m: usize, t: usize) -> Option<S> {
    let np = rows.len();
    let n = np / m.max(1);
    let mut best = S::one();
    if t == 0 {
        return Some(best);
    }
    for x in 0..np {
        let mut u = vec![S::zero(); np];
        u[x] = S::one();
        for _ in 0..t {
            let v = max_values(&u, m);
            u = rows
                .iter()
                .map(|row| {
                    let mut e = S::zero();
                    for (s2, p) in row {
                        e += &(p.clone() * v[*s2].clone());
                    }
                    e
                })
                .collect();
        }
        debug_assert_eq!(u.len(), n * m);
        let mut nu = S::zero();
        for (w, y) in d.iter().zip(&u) {
            nu += &(w.clone() * y.clone());
        }
        if nu > S::zero() {
            if d[x] == S::zero() {
                return None;
            }
            best = S::max_of(best, nu / d[x].clone());
        }
    }
    Some(best)
}

/// Lemma 3 (Eq. 33) or Corollary 1 (Eq. 44) on one instance.
#[derive(Clone, Debug, Serialize)]
pub struct Contraction<S: Scalar> {
    pub t: usize,
    /// `‖T^t f₁ − T^t f₂‖_d` (Corollary 1: `‖T^t f₁ − f*‖_d`).
    #[serde(serialize_with = "crate::num::ser")]
    pub lhs: S,
    /// `‖f₁ − f₂‖_d`.
    #[serde(serialize_with = "crate::num::ser")]
    pub norm: S,
    /// The policy the printed recoverability is taken for (π̂, or π₁ for Corollary 1).
    pub policy: Vec<usize>,
    /// The printed right-hand side.
    pub rhs: Bound<S>,
    /// Every `R` of the printed right-hand side decided exactly.
    pub r_exact: bool,
    /// `C_t` of the repaired statement (`None`: ∞).
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub c_t: Option<S>,
    /// The repaired right-hand side `γ^t C_t ‖f₁ − f₂‖_d` (`+∞` when `C_t = ∞`).
    pub repaired_rhs: Bound<S>,
    pub printed: Tri,
    pub repaired: Tri,
}

/// Lemma 3 and Corollary 1 share this: `‖T^t f₁ − tf₂‖_d` against the printed factor of the
/// recoverability of `sigma` (a supremum, or with `sum` a sum, over the pairs with data) and the
/// repaired `γ^t C_t`, both times `‖f₁ − f₂‖_d`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn contraction<S: Scalar>(
    rows: &Rows<S>,
    reward: &[S],
    gamma: &S,
    d: &[S],
    (f1, f2, tf2): (&[S], &[S], &[S]),
    sigma: Vec<usize>,
    sum: bool,
    m: usize,
    t: usize,
    max_horizon: usize,
    tol: f64,
) -> Contraction<S> {
    let tf1 = iterate(rows, reward, gamma, f1, t, m);
    let lhs = d_norm(d, &tf1, tf2);
    let norm = d_norm(d, f1, f2);
    let gt = gamma.powi(t);
    let (factor, r_exact) = inverse_recoverability(rows, &sigma, d, m, &gt, sum, max_horizon);
    let rhs = factor.mul(&Bound::exact(norm.clone()));
    let c_t = concentrability(rows, d, m, t);
    let repaired_rhs = match &c_t {
        Some(c) => Bound::exact(gt * c.clone() * norm.clone()),
        None => Bound { lo: None, hi: None },
    };
    let printed = rhs.verdict(&lhs, tol);
    let repaired = repaired_rhs.verdict(&lhs, tol);
    Contraction {
        t,
        lhs,
        norm,
        policy: sigma,
        rhs,
        r_exact,
        c_t,
        repaired_rhs,
        printed,
        repaired,
    }
}

/// Lemma 3 (App. A.2, Eq. 33), as printed: `‖T^t f₁ − T^t f₂‖_d ≤ sup_{(s₀,a₀): d>0}
/// γ^t / R(π̂)|_{s₀,a₀} · ‖f₁ − f₂‖_d`, π̂ the [`pessimistic`] policy of `f₁, f₂`, `R` of
/// Definition 4 under the operator's kernel `rows`. Repaired (what the proof's Eq. 34–41 does
/// show, with the maximiser of the *larger* value at each step and a pointwise density ratio in
/// place of the averaged one): `‖T^t f₁ − T^t f₂‖_d ≤ γ^t C_t ‖f₁ − f₂‖_d`, [`concentrability`].
#[allow(clippy::too_many_arguments)]
pub fn lemma3<S: Scalar>(
    rows: &Rows<S>,
    reward: &[S],
    gamma: &S,
    d: &[S],
    f1: &[S],
    f2: &[S],
    m: usize,
    t: usize,
    max_horizon: usize,
    tol: f64,
) -> Contraction<S> {
    let tf2 = iterate(rows, reward, gamma, f2, t, m);
    contraction(
        rows,
        reward,
        gamma,
        d,
        (f1, f2, &tf2),
        pessimistic(f1, f2, m),
        false,
        m,
        t,
        max_horizon,
        tol,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{EmpiricalModel, TabularMdp};
    use crate::test_util::{q, sample};

    #[test]
    fn the_pessimistic_policy_fails_even_with_every_pair_in_the_data() {
        let mdp = TabularMdp::deterministic(
            vec!["s0".into()],
            vec!["a0".into(), "a1".into()],
            q(1, 2),
            vec![0, 0],
            Some(vec![q(0, 1), q(0, 1)]),
        );
        let mut data: Vec<_> = (0..9).map(|_| sample(0, 0, q(0, 1), 0)).collect();
        data.push(sample(0, 1, q(0, 1), 0));
        let d = EmpiricalModel::new(1, 2, &data).density();
        let rows = mdp.rows();
        let r = mdp.reward.clone().unwrap();
        let (f1, f2) = (vec![q(1, 1), q(0, 1)], vec![q(0, 1), q(3, 1)]);
        let l3 = lemma3(&rows, &r, &q(1, 2), &d, &f1, &f2, 2, 1, 64, 0.0);
        assert_eq!(l3.lhs, q(1, 1));
        assert_eq!(l3.norm, q(6, 5));
        assert_eq!(l3.rhs.hi, Some(q(3, 5)));
        assert_eq!(l3.printed, Tri::False);
        assert_eq!(l3.c_t, Some(q(10, 1)));
        assert_eq!(l3.repaired, Tri::True);
    }
}
