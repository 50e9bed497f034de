//! Linear MDPs (the setting of PEVI, Jin et al. 2021, which the paper cites for its uncertainty
//! quantifier): features `φ(s,a) ∈ ℝ^d` with
//!
//! * transitions `P(s'|s,a) = ⟨φ(s,a), μ(s')⟩` for a measure `μ: S → ℝ^d`, and
//! * rewards `r(s,a) = ⟨φ(s,a), θ⟩`,
//!
//! and the elliptical uncertainty `Γ(s,a) = β·sqrt(φ(s,a)ᵀ Λ⁻¹ φ(s,a))` with the regularised Gram
//! matrix of the dataset `Λ = λI + Σ_{(s,a)∈D} φ(s,a)φ(s,a)ᵀ`.
//!
//! Validation of `P` is exact where the numbers are rational: every `⟨φ(s,a), μ(s')⟩` must be
//! nonnegative and each row must sum to 1. Γ involves a square root, so it is computed in `f64`
//! (nalgebra's Cholesky factorisation of Λ); a Λ that is not positive definite is an error.

use crate::error::{Error, Result};
use crate::mdp::Sample;
use crate::num::Scalar;
use nalgebra::{DMatrix, DVector};

/// The linear structure of a finite MDP: `φ` for every pair and, optionally, `μ` and `θ`.
#[derive(Clone, Debug)]
pub struct LinearMdp<S> {
    pub n_states: usize,
    pub n_actions: usize,
    /// The feature dimension `d`.
    pub dim: usize,
    /// `φ(s,a)`, pair-major: `phi[(s·m + a)·d + i]`.
    pub phi: Vec<S>,
    /// `μ(s')`, state-major: `mu[s'·d + i]`, when the transitions are given through it.
    pub mu: Option<Vec<S>>,
    /// `θ`, when the rewards are given through it.
    pub theta: Option<Vec<S>>,
}

/// Why `⟨φ, μ⟩` is not a transition kernel.
#[derive(Clone, Debug, PartialEq)]
pub enum KernelError<S> {
    /// `P(s'|s,a) = ⟨φ(s,a), μ(s')⟩ < 0`.
    Negative {
        s: usize,
        a: usize,
        next: usize,
        p: S,
    },
    /// `Σ_{s'} P(s'|s,a) ≠ 1`.
    Sum { s: usize, a: usize, sum: S },
}

fn dot<S: Scalar>(x: &[S], y: &[S]) -> S {
    let mut acc = S::zero();
    for (a, b) in x.iter().zip(y) {
        acc += &(a.clone() * b.clone());
    }
    acc
}

impl<S: Scalar> LinearMdp<S> {
    /// `φ(s,a)`.
    pub fn phi(&self, s: usize, a: usize) -> &[S] {
        let k = (s * self.n_actions + a) * self.dim;
        &self.phi[k..k + self.dim]
    }

    /// The transition rows `P(·|s,a)` from `μ`, pair-major, without zero entries; an error names
    /// the first pair whose row is not a distribution. `tol` is the f64 tolerance of the sum (exact
    /// arithmetic ignores it); in f64 a probability in `(−tol, 0)` is read as 0.
    pub fn kernel(&self, tol: f64) -> std::result::Result<Vec<Vec<(u32, S)>>, KernelError<S>> {
        let Some(mu) = &self.mu else {
            return Ok(Vec::new());
        };
        let (n, m, d) = (self.n_states, self.n_actions, self.dim);
        let mut rows = Vec::with_capacity(n * m);
        for s in 0..n {
            for a in 0..m {
                let phi = self.phi(s, a);
                let mut row = Vec::new();
                let mut sum = S::zero();
                for t in 0..n {
                    let p = dot(phi, &mu[t * d..(t + 1) * d]);
                    if p < S::zero() {
                        if S::EXACT || p.as_f64() < -tol {
                            return Err(KernelError::Negative { s, a, next: t, p });
                        }
                        continue;
                    }
                    sum += &p;
                    if p > S::zero() {
                        row.push((t as u32, p));
                    }
                }
                let ok = if S::EXACT {
                    sum == S::one()
                } else {
                    (sum.as_f64() - 1.0).abs() <= tol
                };
                if !ok {
                    return Err(KernelError::Sum { s, a, sum });
                }
                rows.push(row);
            }
        }
        Ok(rows)
    }

    /// `r(s,a) = ⟨φ(s,a), θ⟩` for every pair, when `θ` is given.
    pub fn rewards(&self) -> Option<Vec<S>> {
        let theta = self.theta.as_ref()?;
        let (n, m) = (self.n_states, self.n_actions);
        Some(
            (0..n * m)
                .map(|k| dot(self.phi(k / m, k % m), theta))
                .collect(),
        )
    }

    /// The regularised Gram matrix `Λ = λI + Σ_{(s,a)∈D} φ(s,a)φ(s,a)ᵀ` (one term per sample).
    pub fn gram(&self, data: &[Sample<S>], lambda: f64) -> DMatrix<f64> {
        let d = self.dim;
        let mut g = DMatrix::<f64>::identity(d, d) * lambda;
        for x in data {
            let v = DVector::from_iterator(d, self.phi(x.s, x.a).iter().map(Scalar::as_f64));
            g.ger(1.0, &v, &v, 1.0);
        }
        g
    }

    /// The elliptical uncertainty `Γ(s,a) = β·sqrt(φᵀ Λ⁻¹ φ)` for every pair (PEVI's quantifier),
    /// pair-major. Λ is factorised once (Cholesky); an error if it is not positive definite, as
    /// happens with `λ = 0` when the dataset's features do not span ℝ^d.
    pub fn elliptical_bonus(&self, data: &[Sample<S>], beta: f64, lambda: f64) -> Result<Vec<f64>> {
        if !(beta.is_finite() && beta >= 0.0) {
            return Err(Error::Usage(format!("β = {beta} must be finite and ≥ 0")));
        }
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(Error::Usage(format!("λ = {lambda} must be finite and ≥ 0")));
        }
        let d = self.dim;
        let chol = self.gram(data, lambda).cholesky().ok_or_else(|| {
            Error::Unsupported(format!(
                "Λ = λI + Σ_D φφᵀ (λ = {lambda}, |D| = {}, d = {d}) is not positive definite: \
                 the dataset's features do not span ℝ^{d}; use λ > 0",
                data.len()
            ))
        })?;
        let (n, m) = (self.n_states, self.n_actions);
        let mut out = Vec::with_capacity(n * m);
        for k in 0..n * m {
            let v = DVector::from_iterator(d, self.phi(k / m, k % m).iter().map(Scalar::as_f64));
            let w = chol.solve(&v);
            // φᵀΛ⁻¹φ ≥ 0 in exact arithmetic; clamp the rounding of a tiny value.
            out.push(beta * v.dot(&w).max(0.0).sqrt());
        }
        Ok(out)
    }

    /// The tabular features: `φ(s,a) = e_{(s,a)}` (d = |S||A|), under which every finite MDP is
    /// linear and Γ reduces to `β/sqrt(λ + N(s,a))`, the count-based bonus.
    pub fn tabular(n_states: usize, n_actions: usize) -> LinearMdp<S> {
        let d = n_states * n_actions;
        let mut phi = vec![S::zero(); d * d];
        for k in 0..d {
            phi[k * d + k] = S::one();
        }
        LinearMdp {
            n_states,
            n_actions,
            dim: d,
            phi,
            mu: None,
            theta: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::Rational;
    use crate::test_util::q as r;

    /// Two states, one action, d = 2: φ(s) = e_s, μ(0) = (1/2, 1/4), μ(1) = (1/2, 3/4).
    fn small() -> LinearMdp<Rational> {
        LinearMdp {
            n_states: 2,
            n_actions: 1,
            dim: 2,
            phi: vec![r(1, 1), r(0, 1), r(0, 1), r(1, 1)],
            mu: Some(vec![r(1, 2), r(1, 4), r(1, 2), r(3, 4)]),
            theta: Some(vec![r(1, 1), r(-1, 3)]),
        }
    }

    #[test]
    fn kernel_and_rewards_are_exact() {
        let l = small();
        let k = l.kernel(0.0).unwrap();
        assert_eq!(k[0], vec![(0, r(1, 2)), (1, r(1, 2))]);
        assert_eq!(k[1], vec![(0, r(1, 4)), (1, r(3, 4))]);
        assert_eq!(l.rewards().unwrap(), vec![r(1, 1), r(-1, 3)]);
    }

    #[test]
    fn kernel_errors_name_the_pair() {
        let mut l = small();
        l.mu = Some(vec![r(1, 2), r(-1, 4), r(1, 2), r(3, 4)]);
        assert_eq!(
            l.kernel(0.0).unwrap_err(),
            KernelError::Negative {
                s: 1,
                a: 0,
                next: 0,
                p: r(-1, 4)
            }
        );
        l.mu = Some(vec![r(1, 2), r(1, 4), r(1, 3), r(3, 4)]);
        assert_eq!(
            l.kernel(0.0).unwrap_err(),
            KernelError::Sum {
                s: 0,
                a: 0,
                sum: r(5, 6)
            }
        );
    }

    #[test]
    fn tabular_features_give_the_count_bonus() {
        let l = LinearMdp::<f64>::tabular(3, 2);
        let data: Vec<Sample<f64>> = [(0, 0), (0, 0), (0, 0), (1, 1)]
            .iter()
            .map(|&(s, a)| Sample {
                s,
                a,
                r: 0.0,
                next: 0,
            })
            .collect();
        let (beta, lambda) = (2.0, 1.0);
        let g = l.elliptical_bonus(&data, beta, lambda).unwrap();
        let mut counts = [0.0; 6];
        for x in &data {
            counts[x.s * 2 + x.a] += 1.0;
        }
        for k in 0..6 {
            let want = beta / (lambda + counts[k]).sqrt();
            assert!((g[k] - want).abs() < 1e-12, "pair {k}: {} vs {want}", g[k]);
        }
    }

    #[test]
    fn singular_gram_is_an_error_not_a_nan() {
        let l = LinearMdp::<f64>::tabular(2, 1);
        let data = vec![Sample {
            s: 0,
            a: 0,
            r: 0.0,
            next: 0,
        }];
        let e = l.elliptical_bonus(&data, 1.0, 0.0).unwrap_err().to_string();
        assert!(e.contains("not positive definite"), "{e}");
        assert!(l.elliptical_bonus(&data, 1.0, 1e-3).is_ok());
    }

    /// Γ against a direct inverse on a non-tabular feature map.
    #[test]
    fn bonus_matches_an_explicit_inverse() {
        let l = LinearMdp::<f64> {
            n_states: 3,
            n_actions: 1,
            dim: 2,
            phi: vec![1.0, 0.0, 0.5, 0.5, 0.0, 1.0],
            mu: None,
            theta: None,
        };
        let data: Vec<Sample<f64>> = [0, 1, 1]
            .iter()
            .map(|&s| Sample {
                s,
                a: 0,
                r: 0.0,
                next: 0,
            })
            .collect();
        let g = l.elliptical_bonus(&data, 1.5, 0.5).unwrap();
        let lam = l.gram(&data, 0.5).try_inverse().unwrap();
        for s in 0..3 {
            let v = DVector::from_row_slice(l.phi(s, 0));
            let want = 1.5 * (v.transpose() * &lam * &v)[(0, 0)].sqrt();
            assert!((g[s] - want).abs() < 1e-12);
        }
    }
}
