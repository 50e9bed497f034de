//! Proposition 3 (Eq. 72–81), the one-step bound on the trajectory sum. For a policy π and
//! `s ∈ D`, with `ζ_t = ζ(s_t,π)` and `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)`, the proof's
//! chain (78)–(81) concludes, for every `T ≥ 1`,
//!
//! `LHS_T(s) = E_{τ_T∼π, s₀=s} Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ) · M = RHS_T`,
//! `M = max_{s'∈D} δ(s')`,
//!
//! under the hypothesis `E_{d(s₀)} ζ(s₀,π) ≤ c` (d the empirical state distribution of D).
//!
//! **Deciding it for every T.** The left side telescopes to `γ^T E ζ_T − ζ₀`, so with
//! `b_T = γ^T (E ζ_T + M/(1−γ))` and `L = ζ₀ + M/(1−γ)` the bound at `T` reads `b_T ≤ L`, and
//! `b_T → 0` geometrically: `|b_T| ≤ γ^T (max ζ + |M|/(1−γ))`, and `b_T ≤ γ^T (ζ_hi + M/(1−γ))`
//! with `ζ_hi` the largest `ζ(·,π)` reachable from `s`. Hence, per start:
//! * `L > 0` (the limit inequality is strict): every `T` with `γ^T (ζ_hi + M/(1−γ)) ≤ L` holds,
//!   and so does every later one; the `T` before that settling length are checked one by one;
//! * `L < 0`: the bound fails at some `T` (since `b_T → 0 > L`); the first failing `T` is found
//!   by checking one by one, and past the step cap the lower bound
//!   `b_T ≥ γ^T (ζ_lo + M/(1−γ))` (`ζ_lo` the least reachable `ζ(·,π)`) names a `T` at which it
//!   fails;
//! * `L = 0` (a tight limit): the bound reads `E ζ_T ≤ ζ₀` for every `T`. (In f64, `L` within
//!   the tolerance of 0; the shortcuts below then need the computed `L ≥ 0`.) Decided true when
//!   `ζ(·,π)` is a supermartingale on the states reachable from `s` (`E[ζ(s',π) | s] ≤ ζ(s,π)`
//!   at each: then `E ζ_T` never rises above `ζ₀`), when `ζ_hi + M/(1−γ) ≤ 0`, or when the state
//!   distribution repeats exactly (`μ_T = μ_{T'}` makes `b` geometric along each residue class:
//!   `b_{t+kp} = γ^{kp} b_t`; in f64 only a point mass counts, since a rounded distribution can
//!   repeat by rounding alone); decided false at a failing `T`; otherwise undecided after
//!   [`TIGHT_STEPS`] steps at most, with the reason.
//!
//! The distributions are propagated exactly (no sampling; rationals for exact fixtures). A start
//! that reaches the step cap before it is decided leaves the claim `bounded`, with the `T`
//! covered. Also computed on every `(s, T)` checked: the identity that the proof's step (a)
//! rests on, `LHS_T = Σ_{t<T} γ^t E[δ(s_t)]`, which always holds.
//!
//! The bound needs step (c), "states reached from D stay in D". The variant the harness proves
//! (`closed` below): if every state reached within `T−1` steps lies in D, the bound holds for `T`.
//! With the policy class Π = {π}, the `min_π` of the printed statement is this per-policy form.

use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;
use std::collections::HashMap;
use std::hash::{Hash, Hasher};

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

/// How a start's "for every T ≥ 1" was settled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Settled {
    /// `L > 0`: past `settle_length` every `T` holds by the geometric bound.
    Margin,
    /// A failing `T` was found (the first one).
    Counterexample,
    /// The state distribution repeated exactly: every later `T` repeats a checked one, scaled.
    Periodic,
    /// `ζ_hi + M/(1−γ) ≤ 0`: every `b_T ≤ 0 ≤ L`.
    NonPositive,
    /// A tight limit, and `ζ(·,π)` is a supermartingale on the reachable states: `E ζ_T ≤ ζ₀`.
    Supermartingale,
    /// `γ = 0`: `b_T = 0` for every `T ≥ 1`, so `T = 1` decides every `T`.
    GammaZero,
    /// The step cap was reached first: only `T ≤ steps` is covered.
    Budget,
    /// `L < 0` and the step cap was reached first: the bound fails at `fails_by`, a `T` given by
    /// the geometric lower bound of `b_T`.
    FailsBy,
    /// The limit is tight (`L = 0`, or within the f64 tolerance) and neither a repetition of the
    /// distribution nor the sign test settled it within the step cap.
    Tight,
}

/// One start `s ∈ D`: how far the bound was decided.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Prop3Start<S: Scalar> {
    pub state: usize,
    /// `L = ζ₀ + M/(1−γ)`, the limit of `RHS_T − LHS_T` as `T → ∞`.
    #[serde(serialize_with = "crate::num::ser")]
    pub limit_margin: S,
    /// The bound for every `T ≥ 1` from this start.
    pub all_t: Tri,
    pub settled: Settled,
    /// The `T` checked one by one (`1..=steps`).
    pub steps: usize,
    /// `L < 0` and the step cap came first: the bound fails at `T = fails_by` (and maybe
    /// earlier), since `b_T ≥ γ^T (ζ_lo + M/(1−γ)) > L` there (`ζ_lo` the least reachable
    /// `ζ(·,π)`).
    pub fails_by: Option<usize>,
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Prop3Verdict<S: Scalar> {
    /// Whether the check ran (it does whenever D is not empty).
    pub checked: bool,
    /// The step cap per start: `min(max_steps, work_budget / (|D| (|P| + |S|)))`.
    pub step_cap: usize,
    /// Every start was decided for every `T ≥ 1` (no start stopped at the cap or undecided).
    pub complete: bool,
    /// Starts that reached the step cap with every comparison covered true: only these make
    /// the claim `bounded` rather than `undecided`.
    pub capped_starts: usize,
    /// Starts with a tight limit no sufficient condition settled.
    pub tight_starts: usize,
    /// Starts left unknown by a comparison within the f64 tolerance.
    pub tolerance_starts: usize,
    /// A start with `L < 0` past the cap and the `T` by which it fails, when no failing `T` was
    /// found one by one.
    pub first_fails_by: Option<(usize, usize)>,
    /// The `T` up to which every start was checked or decided (`usize::MAX` serialised as
    /// `null` when every start is decided for all `T`).
    pub covered_length: Option<usize>,
    /// The longest `T` checked one by one from any start.
    pub longest_checked: usize,
    /// The paper's hypothesis `E_{d(s₀)} ζ(s₀,π) ≤ c`.
    pub hypothesis: Tri,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub mean_zeta_on_d: Option<S>,
    /// The bound for every `s ∈ D` and every `T ≥ 1` (unknown when bounded or tight).
    pub bound: Tri,
    /// Why `bound` is unknown, if it is.
    pub undecided_reason: Option<String>,
    /// The identity of step (a) on every `(s, T)` checked.
    pub identity: Tri,
    /// The variant: the bound holds at every `(s, T)` checked whose reach stays in D.
    pub closed_variant: Tri,
    /// `max_{s∈D} δ(s)` and the state attaining it.
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub max_delta_on_d: Option<S>,
    pub argmax_delta: Option<usize>,
    /// Per start (the first 1000), how it was decided.
    pub starts: Vec<Prop3Start<S>>,
    /// The first failing `T` of each refuting start (the first 50).
    pub failures: Vec<Prop3Point<S>>,
    /// The pair with the smallest margin `rhs − lhs` among those checked (the tightest case).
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

/// The least and the largest `ζ(·,π)` over `reach`, the states reachable from a start (itself
/// first, as the search lists them).
fn reachable_range<S: Scalar>(zeta_pi: &[S], reach: &[usize]) -> (S, S) {
    let z0 = zeta_pi[reach[0]].clone();
    reach.iter().fold((z0.clone(), z0), |(lo, hi), &s| {
        let z = zeta_pi[s].clone();
        (if z < lo { z.clone() } else { lo }, S::max_of(hi, z))
    })
}

/// A hash of a sparse distribution (exact values hash through their nearest `f64`: equal
/// distributions hash alike; a collision is resolved by comparing the values).
fn dist_hash<S: Scalar>(mu: &[(usize, S)]) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for (s, p) in mu {
        s.hash(&mut h);
        p.as_f64().to_bits().hash(&mut h);
    }
    h.finish()
}

/// A sparse state distribution: `(state, probability)`, sorted by state.
type Dist<S> = Vec<(usize, S)>;

/// Most distribution entries kept for the repetition test of tight starts.
const PERIOD_MEMORY: usize = 4_000_000;

/// Most lengths checked from a tight start that no sufficient condition settles (the exact
/// distributions' numbers grow with every step, and no number of steps can decide it).
pub const TIGHT_STEPS: usize = 512;

/// `E[ζ(s',π) | s] ≤ ζ(s,π)` at every state of `reach`, the states reachable from a start.
fn supermartingale<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    reach: &[usize],
    tol: f64,
) -> bool {
    reach.iter().all(|&s| {
        let mut e = S::zero();
        for a in policy.support(s) {
            for (t, p) in mdp.transitions(s, a) {
                e += &(policy.prob(s, a).clone() * p * zeta_pi[t].clone());
            }
        }
        e.leq(&zeta_pi[s], tol).is_true()
    })
}

/// Proposition 3 on every `s ∈ D` and every `T ≥ 1`, decided as the module documentation says;
/// each start is checked one `T` at a time for at most
/// `min(max_steps, work_budget / (|D| (|P| + |S|)))` steps.
#[allow(clippy::too_many_arguments)]
pub fn check_prop3<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    threshold: &S,
    d_states: &[usize],
    d_weights: &[(usize, u64)],
    max_steps: usize,
    work_budget: usize,
    tol: f64,
) -> Prop3Verdict<S> {
    let n = mdp.n_states;
    let per_step = d_states
        .len()
        .max(1)
        .saturating_mul(mdp.n_transitions() + n);
    let step_cap = max_steps.min(work_budget / per_step.max(1)).max(1);
    let mut out = Prop3Verdict {
        checked: false,
        step_cap,
        complete: false,
        capped_starts: 0,
        tight_starts: 0,
        tolerance_starts: 0,
        first_fails_by: None,
        covered_length: Some(0),
        longest_checked: 0,
        hypothesis: Tri::Unknown,
        mean_zeta_on_d: None,
        bound: Tri::Unknown,
        undecided_reason: None,
        identity: Tri::Unknown,
        closed_variant: Tri::Unknown,
        max_delta_on_d: None,
        argmax_delta: None,
        starts: Vec::new(),
        failures: Vec::new(),
        tightest: None,
    };
    if d_states.is_empty() {
        out.undecided_reason = Some("D is empty".into());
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
    let m_over = best.clone() / one_minus_g.clone(); // M/(1−γ)
    let gamma_zero = mdp.gamma == S::zero();
    let in_d = |s: usize| d_states.binary_search(&s).is_ok();
    let (mut bound, mut identity, mut closed_v) = (Tri::True, Tri::True, Tri::True);
    let mut covered = usize::MAX;
    let (mut n_budget, mut n_tight, mut n_tolerance) = (0usize, 0usize, 0usize);
    for &s0 in d_states {
        let limit = zeta_pi[s0].clone() + m_over.clone(); // L
        // The sign of L: strict (> 0), violated (< 0) or tight (0, or within the tolerance).
        let strict = limit.leq(&S::zero(), tol).is_false();
        let violated = S::zero().leq(&limit, tol).is_false();
        // γ^T · lower ≤ b_T ≤ γ^T · upper. A start with L < 0 fails at some T (b_T → 0 > L):
        // the one-by-one check finds the first, and past the step cap the lower bound names
        // a T by which it fails.
        let (reach, _, _) = super::bfs(mdp, policy, &[s0]);
        let (zlo, zhi) = reachable_range(zeta_pi, &reach);
        let upper = zhi + m_over.clone();
        let lower = zlo + m_over.clone();
        // The shortcuts below bound b_T by 0 or by γ^T L, which is at most L only when L ≥ 0;
        // in f64 a tight L may be slightly negative, and then none of them applies.
        let l_nonneg = limit >= S::zero();
        let non_positive = upper.leq(&S::zero(), tol).is_true() && l_nonneg;
        // μ_t as a sparse distribution (state, probability).
        let mut mu: Vec<(usize, S)> = vec![(s0, S::one())];
        let mut seen: HashMap<u64, Vec<Dist<S>>> = HashMap::new();
        let mut kept = 0usize;
        let tight = !strict && !violated && !non_positive && !gamma_zero;
        if tight && l_nonneg && supermartingale(mdp, policy, zeta_pi, &reach, tol) {
            // E ζ_T ≤ ζ₀ for every T, so b_T ≤ γ^T L ≤ L (L ≥ 0): nothing to propagate.
            bound = bound.and(Tri::True);
            if out.starts.len() < 1000 {
                out.starts.push(Prop3Start {
                    state: s0,
                    limit_margin: limit,
                    all_t: Tri::True,
                    settled: Settled::Supermartingale,
                    steps: 0,
                    fails_by: None,
                });
            }
            continue;
        }
        let track_period = tight && l_nonneg;
        let cap = if tight {
            step_cap.min(TIGHT_STEPS)
        } else {
            step_cap
        };
        if track_period {
            seen.entry(dist_hash(&mu)).or_default().push(mu.clone());
            kept += 1;
        }
        let mut e_prev = zeta_pi[s0].clone(); // E ζ_0
        let mut lhs = S::zero();
        let mut ident = S::zero(); // Σ_{t<T} γ^t E δ(s_t)
        let mut gt = S::one(); // γ^t
        let mut closed = in_d(s0);
        let mut escape: Option<usize> = None;
        let mut dense = vec![S::zero(); n];
        let mut touched: Vec<usize> = Vec::new();
        let mut start_ok = Tri::True;
        let mut settled = Settled::Budget;
        let mut steps = 0usize;
        for t in 0..cap {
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
                if p == S::zero() {
                    continue;
                }
                e_next += &(p.clone() * zeta_pi[u].clone());
                next.push((u, p));
            }
            touched.clear();
            let g1 = gt.clone() * mdp.gamma.clone();
            lhs = lhs + g1.clone() * e_next.clone() - gt.clone() * e_prev.clone();
            ident = ident + gt.clone() * e_delta;
            let big_t = t + 1;
            steps = big_t;
            let rhs = (S::one() - g1.clone()) / one_minus_g.clone() * best.clone();
            let vb = lhs.leq(&rhs, tol);
            identity = identity.and(lhs.identity_eq(&ident, tol));
            start_ok = start_ok.and(vb);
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
            let margin = rhs.clone() - lhs.clone();
            if out
                .tightest
                .as_ref()
                .is_none_or(|p| margin < p.rhs.clone() - p.lhs.clone())
            {
                out.tightest = Some(point());
            }
            if vb.is_false() {
                if out.failures.len() < 50 {
                    out.failures.push(point());
                }
                settled = Settled::Counterexample;
                break;
            }
            mu = next;
            e_prev = e_next;
            gt = g1;
            // Every later T is settled?
            if gamma_zero {
                settled = Settled::GammaZero;
                break;
            }
            if non_positive {
                settled = Settled::NonPositive;
                break;
            }
            if strict && (gt.clone() * upper.clone()).leq(&limit, tol).is_true() {
                settled = Settled::Margin;
                break;
            }
            // In f64 a stochastic distribution can repeat by rounding alone (it converges to a
            // floating-point fixed point); only a point mass, propagated without rounding,
            // repeats as a proof.
            let exact_repeat = S::EXACT || (mu.len() == 1 && mu[0].1 == S::one());
            if track_period && exact_repeat && kept + mu.len() <= PERIOD_MEMORY {
                let bucket = seen.entry(dist_hash(&mu)).or_default();
                if bucket.contains(&mu) {
                    settled = Settled::Periodic;
                    break;
                }
                kept += mu.len();
                bucket.push(mu.clone());
            }
        }
        if settled == Settled::Budget && tight {
            settled = Settled::Tight;
        }
        // L < 0 past the cap: it fails by the first T with γ^T · lower > L (lower < 0 here, or
        // T = 1 would have failed).
        let mut fails_by = None;
        if settled == Settled::Budget && violated {
            let mut g = mdp.gamma.clone();
            for t in 1..=usize::MAX {
                if (g.clone() * lower.clone()).leq(&limit, tol).is_false() {
                    fails_by = Some(t);
                    break;
                }
                g = g * mdp.gamma.clone();
            }
            settled = Settled::FailsBy;
        }
        let all_t = match settled {
            Settled::Counterexample | Settled::FailsBy => Tri::False,
            Settled::Budget | Settled::Tight => Tri::Unknown,
            _ => start_ok,
        };
        match settled {
            Settled::Budget if start_ok.is_true() => {
                n_budget += 1;
                covered = covered.min(steps);
            }
            Settled::Budget => {
                n_tolerance += 1;
                covered = covered.min(steps);
            }
            Settled::Tight => {
                n_tight += 1;
                covered = covered.min(steps);
            }
            _ if all_t == Tri::Unknown => n_tolerance += 1,
            _ => {}
        }
        out.longest_checked = out.longest_checked.max(steps);
        bound = bound.and(all_t);
        if out.starts.len() < 1000 {
            out.starts.push(Prop3Start {
                state: s0,
                limit_margin: limit,
                all_t,
                settled,
                steps,
                fails_by,
            });
        }
        if let Some(t) = fails_by
            && out.first_fails_by.is_none()
        {
            out.first_fails_by = Some((s0, t));
        }
    }
    out.complete = n_budget == 0 && n_tight == 0 && n_tolerance == 0;
    out.capped_starts = n_budget;
    out.tight_starts = n_tight;
    out.tolerance_starts = n_tolerance;
    out.covered_length = (covered != usize::MAX).then_some(covered);
    if bound == Tri::Unknown {
        let mut why = Vec::new();
        if n_budget > 0 {
            why.push(format!(
                "{n_budget} start(s) reached the step cap ({step_cap}) undecided: T ≤ {covered} covered"
            ));
        }
        if n_tight > 0 {
            why.push(format!(
                "{n_tight} start(s) have a tight limit (ζ₀ + max_D δ/(1−γ) = 0{}) and a state distribution that did not repeat within {covered} steps",
                if S::EXACT { "" } else { " within the tolerance" }
            ));
        }
        if n_tolerance > 0 {
            why.push(format!(
                "{n_tolerance} start(s) with a comparison within the f64 tolerance"
            ));
        }
        out.undecided_reason = Some(why.join("; "));
    }
    out.bound = bound;
    out.identity = identity;
    out.closed_variant = closed_v;
    out.max_delta_on_d = Some(best);
    out.argmax_delta = Some(arg);
    out
}
