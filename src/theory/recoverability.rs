//! Definition 4 (Eq. 21), recoverability: `R(π)|_{s₀,a₀} = inf_{T≥0} E[d(s_T,a_T)]/d(s₀,a₀)`,
//! for a deterministic stationary `π` ([`recoverability`]), and the factors Lemma 3, Corollary 1
//! and Lemma 4 build from it ([`inverse_recoverability`]). `R` is exact when the pair
//! distribution repeats (always within `|S||A| + 1` steps in a deterministic MDP), otherwise
//! bracketed between the minimum over `T ≤ H` and the minimum of `d/d₀` over the pairs reachable
//! at all.
//!
//! Products with `+∞` (an `R` of 0) are kept as brackets ([`Bound`]): a statement is refuted only
//! where its right-hand side is finite with every factor decided, so no reading of `0·∞` is
//! ever needed to refute.

use crate::mdp::Rows;
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// A right-hand side known to lie in `[lo, hi]`; `None` is `+∞` (for `hi`: `+∞` or a product
/// `0·∞` the statement leaves undefined).
#[derive(Clone, Debug, Serialize)]
pub struct Bound<S: Scalar> {
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub lo: Option<S>,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub hi: Option<S>,
}

impl<S: Scalar> Bound<S> {
    pub(crate) fn exact(x: S) -> Self {
        Bound {
            lo: Some(x.clone()),
            hi: Some(x),
        }
    }
    /// `lhs ≤ RHS`: true when `lhs ≤ lo`, false when `lhs > hi` (finite), unknown otherwise.
    pub fn verdict(&self, lhs: &S, tol: f64) -> Tri {
        let le_lo = match &self.lo {
            None => Tri::True,
            Some(lo) => lhs.leq(lo, tol),
        };
        if le_lo == Tri::True {
            return Tri::True;
        }
        match &self.hi {
            Some(hi) if lhs.leq(hi, tol) == Tri::False => Tri::False,
            _ => Tri::Unknown,
        }
    }
    pub(crate) fn add(&self, o: &Bound<S>) -> Bound<S> {
        let f = |a: &Option<S>, b: &Option<S>| match (a, b) {
            (Some(x), Some(y)) => Some(x.clone() + y.clone()),
            _ => None,
        };
        Bound {
            lo: f(&self.lo, &o.lo),
            hi: f(&self.hi, &o.hi),
        }
    }
    /// The product of two nonnegative brackets: the lower end reads `0·∞` as 0 (a valid lower
    /// bound under any reading), the upper end as undefined (`None`).
    pub(crate) fn mul(&self, o: &Bound<S>) -> Bound<S> {
        let zero = |a: &Option<S>| matches!(a, Some(x) if *x == S::zero());
        let lo = if zero(&self.lo) || zero(&o.lo) {
            Some(S::zero())
        } else {
            match (&self.lo, &o.lo) {
                (Some(x), Some(y)) => Some(x.clone() * y.clone()),
                _ => None,
            }
        };
        let hi = match (&self.hi, &o.hi) {
            (Some(x), Some(y)) => Some(x.clone() * y.clone()),
            _ => None,
        };
        Bound { lo, hi }
    }
}

/// `x/y` for `x, y ≥ 0` with `x/0 = ∞` (`x > 0`) and `0/0 = 0` (only met with `γ^t = 0`, where the
/// factor multiplies a left-hand side that is 0 too).
fn ratio<S: Scalar>(x: &S, y: &S) -> Option<S> {
    if *y == S::zero() {
        if *x == S::zero() {
            Some(S::zero())
        } else {
            None
        }
    } else {
        Some(x.clone() / y.clone())
    }
}

fn opt_max<S: Scalar>(a: Option<S>, b: Option<S>) -> Option<S> {
    match (a, b) {
        (Some(x), Some(y)) => Some(S::max_of(x, y)),
        _ => None,
    }
}

/// `R(π)|_{s₀,a₀}` of Definition 4 (Eq. 21) for a deterministic stationary π, `R ∈ [lo, hi]`.
#[derive(Clone, Debug, Serialize)]
pub struct Recoverability<S: Scalar> {
    #[serde(serialize_with = "crate::num::ser")]
    pub lo: S,
    #[serde(serialize_with = "crate::num::ser")]
    pub hi: S,
    /// `lo == hi`: the infimum over every `T ≥ 0` is decided.
    pub exact: bool,
    /// The largest `T` evaluated.
    pub horizon: usize,
    /// The `T ≤ horizon` attaining `hi`.
    pub argmin: usize,
}

/// Definition 4 (Eq. 21): `R(π)|_{s₀,a₀} = inf_{T≥0} E_{s_T,a_T ~ P(·|π,s₀,a₀)} d(s_T,a_T) /
/// d(s₀,a₀)`, trajectories of the kernel `rows` (the operator's own, as in the proof's Eq. 38–41)
/// with `a_t = σ(s_t)` for `t ≥ 1`; `None` where `d(s₀,a₀) = 0` (the ratio is undefined). The pair
/// distribution `μ_T` is propagated for `T ≤ max_horizon`: `hi = min_{T ≤ H} μ_T·d/d₀`. If `μ_T`
/// equals an earlier `μ_{T'}` the sequence is periodic from `T'` on and `R = hi` exactly (in a
/// deterministic MDP within `|S||A| + 1` steps). Otherwise `lo` is `min(hi, min d/d₀)` over the
/// pairs the chain can reach at all (every later `μ_T·d` is an average of those), or 0 if some
/// reachable row loses mass (`P̂` at a pair without data).
pub fn recoverability<S: Scalar>(
    rows: &Rows<S>,
    sigma: &[usize],
    d: &[S],
    start: usize,
    m: usize,
    max_horizon: usize,
) -> Option<Recoverability<S>> {
    let np = rows.len();
    let d0 = d[start].clone();
    if d0 <= S::zero() {
        return None;
    }
    let mut mu = vec![S::zero(); np];
    mu[start] = S::one();
    let mut seen = vec![mu.clone()];
    let (mut hi, mut argmin, mut horizon, mut exact) = (S::one(), 0, 0, false);
    for t in 1..=max_horizon {
        let mut next = vec![S::zero(); np];
        for (k, w) in mu.iter().enumerate() {
            if *w == S::zero() {
                continue;
            }
            for (s2, p) in &rows[k] {
                next[s2 * m + sigma[*s2]] += &(w.clone() * p.clone());
            }
        }
        mu = next;
        horizon = t;
        let mut x = S::zero();
        for (w, dk) in mu.iter().zip(d) {
            x += &(w.clone() * dk.clone());
        }
        let x = x / d0.clone();
        if x < hi {
            hi = x;
            argmin = t;
        }
        if seen.contains(&mu) {
            exact = true;
            break;
        }
        seen.push(mu.clone());
    }
    let lo = if exact {
        hi.clone()
    } else {
        // The pairs reachable at some T ≥ 0 under σ.
        let mut reach = vec![false; np];
        let mut stack = vec![start];
        let mut leaks = false;
        while let Some(k) = stack.pop() {
            if std::mem::replace(&mut reach[k], true) {
                continue;
            }
            let mut mass = S::zero();
            for (s2, p) in &rows[k] {
                mass += p;
                let k2 = s2 * m + sigma[*s2];
                if !reach[k2] {
                    stack.push(k2);
                }
            }
            leaks |= mass != S::one();
        }
        if leaks {
            S::zero()
        } else {
            let mut lo = hi.clone();
            for k in (0..np).filter(|&k| reach[k]) {
                let r = d[k].clone() / d0.clone();
                if r < lo {
                    lo = r;
                }
            }
            lo
        }
    };
    let exact = exact || lo == hi;
    Some(Recoverability {
        lo,
        hi,
        exact,
        horizon,
        argmin,
    })
}

/// `sup_{(s₀,a₀): d>0} γ^t / R(σ)|_{s₀,a₀}` (Lemma 3, Eq. 33) or, with `sum`, `Σ_{(s₀,a₀): d>0}`
/// (Corollary 1, Eq. 44; Lemma 4's `R(π) = Σ 1/R(π)|_{s₀,a₀}` with `gt = 1`), as a bracket; and
/// whether every `R` was decided exactly.
pub fn inverse_recoverability<S: Scalar>(
    rows: &Rows<S>,
    sigma: &[usize],
    d: &[S],
    m: usize,
    gt: &S,
    sum: bool,
    max_horizon: usize,
) -> (Bound<S>, bool) {
    let mut acc = Bound::exact(S::zero());
    let mut exact = true;
    for k in 0..rows.len() {
        let Some(r) = recoverability(rows, sigma, d, k, m, max_horizon) else {
            continue;
        };
        exact &= r.exact;
        let b = Bound {
            lo: ratio(gt, &r.hi),
            hi: ratio(gt, &r.lo),
        };
        acc = if sum {
            acc.add(&b)
        } else {
            Bound {
                lo: opt_max(acc.lo, b.lo),
                hi: opt_max(acc.hi, b.hi),
            }
        };
    }
    (acc, exact)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{EmpiricalModel, TabularMdp};
    use crate::test_util::{q, sample};

    #[test]
    fn recoverability_is_exact_on_a_deterministic_path_and_bracketed_otherwise() {
        // s0 → s1 → s2 → s1 (cycle), one action; d = (1/2, 1/4, 1/4) over s0, s1, s2... with s2
        // given no data: R from s0 is 0 (reached at T = 2).
        let mdp = TabularMdp::deterministic(
            vec!["s0".into(), "s1".into(), "s2".into()],
            vec!["a0".into()],
            q(1, 2),
            vec![1, 2, 1],
            None,
        );
        let data = vec![sample(0, 0, q(0, 1), 1), sample(1, 0, q(0, 1), 2)];
        let d = EmpiricalModel::new(3, 1, &data).density();
        let rows = mdp.rows();
        let r = recoverability(&rows, &[0, 0, 0], &d, 0, 1, 64).unwrap();
        assert!(r.exact);
        assert_eq!(
            (r.lo.clone(), r.hi.clone(), r.argmin),
            (q(0, 1), q(0, 1), 2)
        );
        assert!(recoverability(&rows, &[0, 0, 0], &d, 2, 1, 64).is_none());
        // Stochastic: s0 → s1 or s2 (1/2 each), both absorbing, d(s0) = d(s2) = 1/2: μ_T repeats
        // from T = 1 and R = 1/2.
        let st = TabularMdp::stochastic(
            vec!["s0".into(), "s1".into(), "s2".into()],
            vec!["a0".into()],
            q(1, 2),
            vec![
                vec![(1, q(1, 2)), (2, q(1, 2))],
                vec![(1, q(1, 1))],
                vec![(2, q(1, 1))],
            ],
            None,
        );
        let data = vec![sample(0, 0, q(0, 1), 2), sample(2, 0, q(0, 1), 2)];
        let d = EmpiricalModel::new(3, 1, &data).density();
        let r = recoverability(&st.rows(), &[0, 0, 0], &d, 0, 1, 64).unwrap();
        assert!(r.exact);
        assert_eq!(r.hi, q(1, 2));
    }
}
