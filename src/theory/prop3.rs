//! Proposition 3 (Eq. 72–81), the one-step bound on the trajectory sum. For a policy π and
//! `s ∈ D`, with `ζ_t = ζ(s_t,π)` and `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)`, the proof's
//! chain (78)–(81) concludes
//!
//! `E_{τ_T∼π, s₀=s} Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ) · max_{s'∈D} δ(s')`,
//!
//! under the hypothesis `E_{d(s₀)} ζ(s₀,π) ≤ c` (d the empirical state distribution of D). The
//! checker computes both sides exactly for every `T ≤ H` by propagating the state distribution
//! (no sampling), and also the identity that the proof's step (a) rests on,
//! `E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] = Σ_{t<T} γ^t E[δ(s_t)]`, which always holds.
//!
//! The bound needs step (c), "states reached from D stay in D". The variant the harness proves
//! (`closed` below): if every state reached within `T−1` steps lies in D, the bound holds for `T`.
//! With the policy class Π = {π}, the `min_π` of the printed statement is this per-policy form.

use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// The worst `(s, T)` for the bound, or a failing one.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Prop3Point<S: Scalar> {
    pub state: usize,
    pub length: usize,
    /// `E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t]`.
    #[serde(serialize_with = "crate::num::ser")]
    pub lhs: S,
    /// `(1−γ^T)/(1−γ) · max_{D} δ`.
    #[serde(serialize_with = "crate::num::ser")]
    pub rhs: S,
    /// Whether every state reached from `state` within `T−1` steps is in D.
    pub closed: bool,
    /// A reached state outside D with the largest δ, if any.
    pub escape: Option<usize>,
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Prop3Verdict<S: Scalar> {
    /// Whether the check ran (it is skipped past the work budget).
    pub checked: bool,
    pub horizon: usize,
    /// The paper's hypothesis `E_{d(s₀)} ζ(s₀,π) ≤ c`.
    pub hypothesis: Tri,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub mean_zeta_on_d: Option<S>,
    /// The bound for every `s ∈ D`, `T ≤ H`.
    pub bound: Tri,
    /// The identity of step (a) for every `s ∈ D`, `T ≤ H`.
    pub identity: Tri,
    /// The variant: the bound holds at every `(s, T)` whose reach stays in D.
    pub closed_variant: Tri,
    /// `max_{s∈D} δ(s)` and the state attaining it.
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub max_delta_on_d: Option<S>,
    pub argmax_delta: Option<usize>,
    pub failures: Vec<Prop3Point<S>>,
    /// The pair with the smallest margin `rhs − lhs` (the tightest case).
    pub tightest: Option<Prop3Point<S>>,
}

/// `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)` for every state.
pub fn one_step_growth<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
) -> Vec<S> {
    (0..mdp.n_states)
        .map(|s| {
            let mut e = S::zero();
            for a in policy.support(s) {
                let pa = policy.prob(s, a).clone();
                for (t, p) in mdp.transitions(s, a) {
                    e += &(pa.clone() * p * zeta_pi[t].clone());
                }
            }
            mdp.gamma.clone() * e - zeta_pi[s].clone()
        })
        .collect()
}

/// Proposition 3 on every `s ∈ D` and `T ≤ horizon`.
#[allow(clippy::too_many_arguments)]
pub fn check_prop3<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    threshold: &S,
    d_states: &[usize],
    d_weights: &[(usize, u64)],
    horizon: usize,
    work_budget: usize,
    tol: f64,
) -> Prop3Verdict<S> {
    let n = mdp.n_states;
    let mut out = Prop3Verdict {
        checked: false,
        horizon,
        hypothesis: Tri::Unknown,
        mean_zeta_on_d: None,
        bound: Tri::Unknown,
        identity: Tri::Unknown,
        closed_variant: Tri::Unknown,
        max_delta_on_d: None,
        argmax_delta: None,
        failures: Vec::new(),
        tightest: None,
    };
    if d_states.is_empty() {
        return out;
    }
    // The paper's hypothesis, with d the empirical distribution of first components.
    let total: u64 = d_weights.iter().map(|w| w.1).sum();
    if total > 0 {
        let mut acc = S::zero();
        for &(s, w) in d_weights {
            acc += &(S::from_u64(w) * zeta_pi[s].clone());
        }
        let mean = acc / S::from_u64(total);
        out.hypothesis = mean.leq(threshold, tol);
        out.mean_zeta_on_d = Some(mean);
    }
    let work = d_states
        .len()
        .saturating_mul(horizon.max(1))
        .saturating_mul(mdp.n_transitions() + n);
    if work > work_budget {
        return out;
    }
    out.checked = true;
    let delta = one_step_growth(mdp, policy, zeta_pi);
    let (mut best, mut arg) = (delta[d_states[0]].clone(), d_states[0]);
    for &s in d_states {
        if delta[s] > best {
            best = delta[s].clone();
            arg = s;
        }
    }
    let one_minus_g = S::one() - mdp.gamma.clone();
    let in_d = |s: usize| d_states.binary_search(&s).is_ok();
    let (mut bound, mut identity, mut closed_v) = (Tri::True, Tri::True, Tri::True);
    for &s0 in d_states {
        // μ_t as a sparse distribution (state, probability).
        let mut mu: Vec<(usize, S)> = vec![(s0, S::one())];
        let mut e_prev = zeta_pi[s0].clone(); // E ζ_0
        let mut lhs = S::zero();
        let mut ident = S::zero(); // Σ_{t<T} γ^t E δ(s_t)
        let mut gt = S::one(); // γ^t
        let mut closed = in_d(s0);
        let mut escape: Option<usize> = None;
        let mut dense = vec![S::zero(); n];
        let mut touched: Vec<usize> = Vec::new();
        for t in 0..horizon {
            // T = t + 1.
            let mut e_delta = S::zero();
            for (s, p) in &mu {
                e_delta += &(p.clone() * delta[*s].clone());
                if !in_d(*s) {
                    closed = false;
                    if escape.is_none_or(|e| delta[*s] > delta[e]) {
                        escape = Some(*s);
                    }
                }
            }
            // μ_{t+1}
            for (s, p) in &mu {
                for a in policy.support(*s) {
                    let pa = policy.prob(*s, a).clone();
                    for (u, q) in mdp.transitions(*s, a) {
                        if dense[u] == S::zero() {
                            touched.push(u);
                        }
                        dense[u] += &(p.clone() * pa.clone() * q);
                    }
                }
            }
            let mut next = Vec::with_capacity(touched.len());
            let mut e_next = S::zero();
            touched.sort_unstable();
            for &u in &touched {
                let p = std::mem::replace(&mut dense[u], S::zero());
                e_next += &(p.clone() * zeta_pi[u].clone());
                next.push((u, p));
            }
            touched.clear();
            let g1 = gt.clone() * mdp.gamma.clone();
            lhs = lhs + g1.clone() * e_next.clone() - gt.clone() * e_prev.clone();
            ident = ident + gt.clone() * e_delta;
            let big_t = t + 1;
            let rhs = (S::one() - g1.clone()) / one_minus_g.clone() * best.clone();
            let vb = lhs.leq(&rhs, tol);
            let vi = lhs.identity_eq(&ident, tol);
            identity = identity.and(vi);
            bound = bound.and(vb);
            if closed {
                closed_v = closed_v.and(vb);
            }
            let point = || Prop3Point {
                state: s0,
                length: big_t,
                lhs: lhs.clone(),
                rhs: rhs.clone(),
                closed,
                escape,
            };
            if vb != Tri::True && out.failures.len() < 50 {
                out.failures.push(point());
            }
            let margin = rhs.clone() - lhs.clone();
            if out
                .tightest
                .as_ref()
                .is_none_or(|p| margin < p.rhs.clone() - p.lhs.clone())
            {
                out.tightest = Some(point());
            }
            mu = next;
            e_prev = e_next;
            gt = g1;
        }
    }
    out.bound = bound;
    out.identity = identity;
    out.closed_variant = closed_v;
    out.max_delta_on_d = Some(best);
    out.argmax_delta = Some(arg);
    out
}
