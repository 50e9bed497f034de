//! Lemma 4 (App. A.2, Eq. 45), as printed, read with `‖Δ₀‖_d = ‖f₀ − f*‖_d`, and repaired
//! (`theory/lemma4.md`), for exact or approximate iterates of the Bellman optimality operator `T`
//! of a kernel.

use super::bellman::{bellman_max, greedy};
use super::lemma3::{concentrability, pessimistic};
use super::recoverability::{Bound, inverse_recoverability};
use super::thm2::d_norm;
use crate::mdp::Rows;
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// Lemma 4 (Eq. 45) on one sequence `f₀ … f_k`.
#[derive(Clone, Debug, Serialize)]
pub struct Lemma4<S: Scalar> {
    pub k: usize,
    /// `‖f_k − f*‖_d`.
    #[serde(serialize_with = "crate::num::ser")]
    pub lhs: S,
    /// `ε_max = max_{t ≤ k−1} ‖f_{t+1} − T f_t‖_d` (0 for exact iterates).
    #[serde(serialize_with = "crate::num::ser")]
    pub eps_max: S,
    /// `Δ₀ = ‖f₀ − f*‖_∞` (as printed; `‖Δ₀‖_d = Δ₀`, d summing to 1).
    #[serde(serialize_with = "crate::num::ser")]
    pub delta0: S,
    /// `‖f₀ − f*‖_d` (the other reading of `‖Δ₀‖_d`).
    #[serde(serialize_with = "crate::num::ser")]
    pub delta0_d: S,
    /// `R(π₀) = Σ_{(s₀,a₀): d>0} 1/R(π₀)|_{s₀,a₀}`.
    pub r_pi0: Bound<S>,
    /// `Σ_{t=1}^k R(π̂_{t−1}) γ^t`.
    pub r_sum: Bound<S>,
    /// The printed right-hand side, `Δ₀` the sup norm.
    pub rhs: Bound<S>,
    /// The same with `‖Δ₀‖_d` read as `‖f₀ − f*‖_d`.
    pub rhs_d: Bound<S>,
    /// The repaired right-hand side `γ^k Δ₀ + Σ_{j<k} γ^j C_j ε_j`.
    pub repaired_rhs: Bound<S>,
    pub printed: Tri,
    pub printed_d: Tri,
    pub repaired: Tri,
}

/// Lemma 4 (App. A.2, Eq. 45) for a sequence `fs = [f₀, …, f_k]` (exact iterates `f_{t+1} = T f_t`,
/// or any sequence: the approximate reading) and the fixed point `f*` of `T`:
/// `‖f_k − f*‖_d ≤ R(π₀)γ^k‖Δ₀‖_d + ε_max Σ_{t=1}^k R(π̂_{t−1})γ^t + ε_max`, with
/// `R(π) = Σ_{(s₀,a₀): d>0} 1/R(π)|_{s₀,a₀}` (the sum over pairs with data, where Eq. 21 is
/// defined), `ε_max = max_{t≤k−1} ‖f_{t+1} − T f_t‖_d`, `Δ₀ = ‖f₀ − f*‖_∞`, π₀ the greedy policy of
/// `f₀`, and π̂_{t−1} the pessimistic policy of `f_t` and `T f_{t−1}` (the pair the proof's Eq. 47–48
/// applies Lemma 3 to). `rhs_d` reads `‖Δ₀‖_d` as `‖f₀ − f*‖_d`. Repaired (proved on
/// `theory/lemma4.md` from the repaired Lemma 3): `‖f_k − f*‖_d ≤ γ^k Δ₀ + Σ_{j=0}^{k−1} γ^j C_j
/// ε_{k−j}`, `ε_i = ‖f_i − T f_{i−1}‖_d`, a term with `f_i = T f_{i−1}` everywhere being 0 and one
/// with `C_j = ∞` otherwise `+∞`.
#[allow(clippy::too_many_arguments)]
pub fn lemma4<S: Scalar>(
    rows: &Rows<S>,
    reward: &[S],
    gamma: &S,
    d: &[S],
    fs: &[Vec<S>],
    f_star: &[S],
    m: usize,
    max_horizon: usize,
    tol: f64,
) -> Lemma4<S> {
    let k = fs.len() - 1;
    let backups: Vec<Vec<S>> = fs[..k]
        .iter()
        .map(|f| bellman_max(rows, reward, gamma, f, m))
        .collect();
    let errs: Vec<S> = (0..k).map(|t| d_norm(d, &fs[t + 1], &backups[t])).collect();
    let exact_step: Vec<bool> = (0..k).map(|t| fs[t + 1] == backups[t]).collect();
    let eps_max = errs.iter().fold(S::zero(), |a, b| S::max_of(a, b.clone()));
    let lhs = d_norm(d, &fs[k], f_star);
    let delta0 = fs[0].iter().zip(f_star).fold(S::zero(), |a, (x, y)| {
        S::max_of(a, (x.clone() - y.clone()).abs())
    });
    let delta0_d = d_norm(d, &fs[0], f_star);
    let one = S::one();
    let r_of =
        |sigma: Vec<usize>| inverse_recoverability(rows, &sigma, d, m, &one, true, max_horizon).0;
    let r_pi0 = r_of(greedy(&fs[0], m));
    let mut r_sum = Bound::exact(S::zero());
    for t in 1..=k {
        let r = r_of(pessimistic(&fs[t], &backups[t - 1], m));
        r_sum = r_sum.add(&r.mul(&Bound::exact(gamma.powi(t))));
    }
    let eps = Bound::exact(eps_max.clone());
    let gk = gamma.powi(k);
    let tail = eps.mul(&r_sum).add(&eps);
    let rhs = r_pi0
        .mul(&Bound::exact(gk.clone() * delta0.clone()))
        .add(&tail);
    let rhs_d = r_pi0
        .mul(&Bound::exact(gk.clone() * delta0_d.clone()))
        .add(&tail);
    let mut repaired_rhs = Bound::exact(gk * delta0.clone());
    for j in 0..k {
        let i = k - j; // ε_i = ‖f_i − T f_{i−1}‖_d
        if exact_step[i - 1] {
            continue;
        }
        let term = match concentrability(rows, d, m, j) {
            Some(c) => Bound::exact(gamma.powi(j) * c * errs[i - 1].clone()),
            None => Bound { lo: None, hi: None },
        };
        repaired_rhs = repaired_rhs.add(&term);
    }
    let printed = rhs.verdict(&lhs, tol);
    let printed_d = rhs_d.verdict(&lhs, tol);
    let repaired = repaired_rhs.verdict(&lhs, tol);
    Lemma4 {
        k,
        lhs,
        eps_max,
        delta0,
        delta0_d,
        r_pi0,
        r_sum,
        rhs,
        rhs_d,
        repaired_rhs,
        printed,
        printed_d,
        repaired,
    }
}

/// The exact iterates `f_t = T^t f₀`, `t ≤ k` (Lemma 4 as printed: "k iterations of
/// `f_k = T f_{k−1}`").
pub fn exact_iterates<S: Scalar>(
    rows: &Rows<S>,
    reward: &[S],
    gamma: &S,
    f0: &[S],
    k: usize,
    m: usize,
) -> Vec<Vec<S>> {
    let mut fs = vec![f0.to_vec()];
    for _ in 0..k {
        let next = bellman_max(rows, reward, gamma, fs.last().expect("f0"), m);
        fs.push(next);
    }
    fs
}

/// Approximate iterates `f_{t+1} = T f_t + e_{t+1}` (Lemma 4's `ε_max` reading), `errors[t]` the
/// table `e_{t+1}`.
pub fn approximate_iterates<S: Scalar>(
    rows: &Rows<S>,
    reward: &[S],
    gamma: &S,
    f0: &[S],
    errors: &[Vec<S>],
    m: usize,
) -> Vec<Vec<S>> {
    let mut fs = vec![f0.to_vec()];
    for e in errors {
        let b = bellman_max(rows, reward, gamma, fs.last().expect("f0"), m);
        fs.push(b.into_iter().zip(e).map(|(x, y)| x + y.clone()).collect());
    }
    fs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{EmpiricalModel, Sample, TabularMdp};
    use crate::num::Rational;
    use crate::test_util::{q, sample};
    use crate::theory::bellman::optimal_q;
    use crate::theory::cor1::corollary1;
    use crate::theory::lemma3::lemma3;

    /// One state, actions a0 (reward 0) and a1 (reward 1), both self-loops, γ = 1/2, data only at
    /// a0: `Q* = (1, 2)`.
    fn one_state() -> (TabularMdp<Rational>, Vec<Sample<Rational>>) {
        let mdp = TabularMdp::deterministic(
            vec!["s0".into()],
            vec!["a0".into(), "a1".into()],
            q(1, 2),
            vec![0, 0],
            Some(vec![q(0, 1), q(1, 1)]),
        );
        (mdp, vec![sample(0, 0, q(0, 1), 0)])
    }

    #[test]
    fn values_hidden_off_the_data_refute_lemma3_cor1_and_lemma4_d_reading() {
        let (mdp, data) = one_state();
        let model = EmpiricalModel::new(1, 2, &data);
        let d = model.density();
        let rows = mdp.rows();
        let r = mdp.reward.clone().unwrap();
        let g = mdp.gamma.clone();
        let fs = optimal_q(&rows, &r, &g, 1, 2).unwrap();
        assert_eq!(fs, vec![q(1, 1), q(2, 1)]);
        let f1 = vec![q(1, 1), q(0, 1)];
        let c = corollary1(&rows, &r, &g, &d, &f1, &fs, 2, 1, 64, 0.0);
        assert_eq!(c.lhs, q(1, 2));
        assert_eq!(c.norm, q(0, 1));
        assert!(c.r_exact);
        assert_eq!(c.printed, Tri::False);
        assert_eq!(c.c_t, None);
        assert_eq!(c.repaired, Tri::True);
        let l3 = lemma3(&rows, &r, &g, &d, &f1, &fs, 2, 1, 64, 0.0);
        assert_eq!(l3.policy, vec![0]);
        assert_eq!(l3.printed, Tri::False);
        let seq = exact_iterates(&rows, &r, &g, &f1, 1, 2);
        let l4 = lemma4(&rows, &r, &g, &d, &seq, &fs, 2, 64, 0.0);
        assert_eq!(l4.lhs, q(1, 2));
        assert_eq!(l4.delta0, q(2, 1));
        assert_eq!(l4.printed, Tri::True);
        // Read with ‖f₀ − f*‖_d the first term is 0, but π̂₀ (greedy of f₁ = T f₀) plays a1, which
        // has no data: R(π̂₀) = ∞ multiplies ε_max = 0, a product the statement leaves undefined,
        // so this instance is not counted as a refutation (the committed `lemma4-delta0-d` is one
        // with every factor finite).
        assert_eq!(l4.printed_d, Tri::Unknown);
        assert_eq!(l4.r_sum.hi, None);
        assert_eq!(l4.repaired, Tri::True);
    }
}
