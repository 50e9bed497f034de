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

use super::reach::Condensation;
use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;
use std::cell::{OnceCell, RefCell};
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

/// `E[ζ(s',π) | s] ≤ ζ(s,π)` at `s`.
fn local_supermartingale<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    s: usize,
    tol: f64,
) -> bool {
    let mut e = S::zero();
    for a in policy.support(s) {
        for (t, p) in mdp.transitions(s, a) {
            e += &(policy.prob(s, a).clone() * p * zeta_pi[t].clone());
        }
    }
    e.leq(&zeta_pi[s], tol).is_true()
}

/// Proposition 3 on every `s ∈ D` and every `T ≥ 1`, decided as the module documentation says;
/// each start is checked one `T` at a time for at most
/// `min(max_steps, work_budget / (|D| (|P| + |S|)))` steps. `reach` is π's support graph on `mdp`
/// condensed ([`Condensation::new`]).
#[allow(clippy::too_many_arguments)]
pub fn check_prop3<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    reach: &Condensation,
    threshold: &S,
    d_states: &[usize],
    d_weights: &[(usize, u64)],
    max_steps: usize,
    work_budget: usize,
    tol: f64,
) -> Prop3Verdict<S> {
    let step_cap = step_cap(mdp, d_states.len(), max_steps, work_budget);
    let mut out = unchecked(step_cap);
    if d_states.is_empty() {
        out.undecided_reason = Some("D is empty".into());
        return out;
    }
    if let Some(mean) = mean_zeta_on_d(zeta_pi, d_weights) {
        out.hypothesis = mean.leq(threshold, tol);
        out.mean_zeta_on_d = Some(mean);
    }
    out.checked = true;
    debug_assert_eq!(
        reach.comp.len(),
        mdp.n_states,
        "a condensation of another model"
    );
    let chain = Chain::new(mdp, policy, zeta_pi, reach, d_states, step_cap, tol);
    // The conjunctions over the starts and the `(s, T)` checked start from "no case refutes".
    (out.bound, out.identity, out.closed_variant) = (Tri::True, Tri::True, Tri::True);
    let mut tally = Tally::new();
    for &s0 in d_states {
        let (start, start_ok) = check_start(&chain, s0, &mut out);
        record_start(&mut out, &mut tally, start, start_ok);
    }
    tally.finish(&mut out, step_cap, S::EXACT);
    out.max_delta_on_d = Some(chain.max_delta);
    out.argmax_delta = Some(chain.argmax_delta);
    out
}

/// The harness's step cap per start (not a step of the proof): `min(max_steps, work_budget /
/// (|D| (|P| + |S|)))`, at least 1, so that propagating the exact distributions of every start
/// stays within the work budget.
fn step_cap<S: Scalar>(
    mdp: &TabularMdp<S>,
    n_d: usize,
    max_steps: usize,
    work_budget: usize,
) -> usize {
    let per_step = n_d
        .max(1)
        .saturating_mul(mdp.n_transitions() + mdp.n_states);
    max_steps.min(work_budget / per_step.max(1)).max(1)
}

/// The verdict before anything is checked: every claim unknown, nothing covered.
fn unchecked<S: Scalar>(step_cap: usize) -> Prop3Verdict<S> {
    Prop3Verdict {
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
    }
}

/// The left side of the statement's hypothesis (Eq. 72–73), `E_{d(s₀)} ζ(s₀,π)` with `d` the
/// empirical distribution of the dataset's first components (`d_weights`: state and count);
/// `None` when the counts sum to 0.
fn mean_zeta_on_d<S: Scalar>(zeta_pi: &[S], d_weights: &[(usize, u64)]) -> Option<S> {
    let total: u64 = d_weights.iter().map(|w| w.1).sum();
    if total == 0 {
        return None;
    }
    let mut acc = S::zero();
    for &(s, w) in d_weights {
        acc += &(S::from_u64(w) * zeta_pi[s].clone());
    }
    Some(acc / S::from_u64(total))
}

/// `M = max_{s∈D} δ(s)`, the maximal one-step growth on D that the right side of the proof's
/// bound (Eq. 81) scales, and the first state of D attaining it. `d_states` is not empty.
fn max_on_d<S: Scalar>(delta: &[S], d_states: &[usize]) -> (S, usize) {
    let (mut best, mut arg) = (delta[d_states[0]].clone(), d_states[0]);
    for &s in d_states {
        if delta[s] > best {
            best = delta[s].clone();
            arg = s;
        }
    }
    (best, arg)
}

/// What every start shares: the chain `P_π` with `ζ(·,π)`, D, δ on every state (the growth the
/// proof's step (a) sums) and the constants of the right side of Eq. 81.
struct Chain<'a, S: Scalar> {
    mdp: &'a TabularMdp<S>,
    policy: &'a Policy<S>,
    zeta_pi: &'a [S],
    /// D, sorted.
    d_states: &'a [usize],
    /// `δ(s) = γ E_{s'∼P(·|s,π)} ζ(s',π) − ζ(s,π)` for every state.
    delta: Vec<S>,
    /// `M = max_D δ` and the state attaining it.
    max_delta: S,
    argmax_delta: usize,
    /// `1 − γ`.
    one_minus_g: S,
    /// `M/(1−γ)`, the limit of `RHS_T` as `T → ∞`.
    m_over: S,
    gamma_zero: bool,
    step_cap: usize,
    tol: f64,
    /// Per state, the least and largest `ζ(·,π)` over the states it reaches (itself included).
    reach_range: Vec<(S, S)>,
    /// The condensed support graph, for [`Chain::supermartingale_from`].
    condensation: &'a Condensation,
    /// Per state: `E[ζ(s',π) | s] ≤ ζ(s,π)` at every state it reaches; computed when first asked.
    supermartingale: OnceCell<Vec<bool>>,
    /// The dense scratch vector of [`Walk::push_forward`], zero between uses, shared by the
    /// starts so that a start costs what its distributions touch, not `|S|`.
    scratch: RefCell<Vec<S>>,
}

impl<'a, S: Scalar> Chain<'a, S> {
    fn new(
        mdp: &'a TabularMdp<S>,
        policy: &'a Policy<S>,
        zeta_pi: &'a [S],
        condensation: &'a Condensation,
        d_states: &'a [usize],
        step_cap: usize,
        tol: f64,
    ) -> Self {
        let delta = one_step_growth(mdp, policy, zeta_pi);
        let (max_delta, argmax_delta) = max_on_d(&delta, d_states);
        let one_minus_g = S::one() - mdp.gamma.clone();
        let m_over = max_delta.clone() / one_minus_g.clone();
        Chain {
            mdp,
            policy,
            zeta_pi,
            d_states,
            delta,
            max_delta,
            argmax_delta,
            one_minus_g,
            m_over,
            gamma_zero: mdp.gamma == S::zero(),
            step_cap,
            tol,
            reach_range: condensation.fold(
                |s| (zeta_pi[s].clone(), zeta_pi[s].clone()),
                |(lo, hi), (lo2, hi2)| (if lo2 < lo { lo2 } else { lo }, S::max_of(hi, hi2)),
            ),
            condensation,
            supermartingale: OnceCell::new(),
            scratch: RefCell::new(Vec::new()),
        }
    }

    /// `ζ(·,π)` is a supermartingale (`E[ζ(s',π) | s] ≤ ζ(s,π)`) at every state reachable from
    /// `s0`, itself included.
    fn supermartingale_from(&self, s0: usize) -> bool {
        self.supermartingale.get_or_init(|| {
            self.condensation.fold(
                |s| local_supermartingale(self.mdp, self.policy, self.zeta_pi, s, self.tol),
                |a, b| a && b,
            )
        })[s0]
    }

    /// The zeroed scratch vector of `|S|` entries.
    fn take_scratch(&self) -> Vec<S> {
        let mut v = std::mem::take(&mut *self.scratch.borrow_mut());
        if v.len() != self.mdp.n_states {
            v = vec![S::zero(); self.mdp.n_states];
        }
        v
    }

    /// `s ∈ D`: the membership step (c) of the proof assumes for every reached state.
    fn in_d(&self, s: usize) -> bool {
        self.d_states.binary_search(&s).is_ok()
    }
}

/// One start's limit `L = ζ₀ + M/(1−γ)` of `RHS_T − LHS_T` in Eq. 81 (the left side telescopes
/// to `γ^T E ζ_T − ζ₀`) and the tests on it that decide "every `T ≥ 1`".
struct Limit<S: Scalar> {
    /// `L`.
    limit: S,
    /// `L > 0` beyond the tolerance: the bound settles by the geometric margin.
    strict: bool,
    /// `L < 0` beyond the tolerance: the bound fails at some `T`.
    violated: bool,
    /// `ζ_lo + M/(1−γ)` and `ζ_hi + M/(1−γ)`, with `ζ_lo`, `ζ_hi` the least and largest
    /// reachable `ζ(·,π)`: `γ^T · lower ≤ b_T ≤ γ^T · upper`.
    lower: S,
    upper: S,
    /// The computed `L ≥ 0`, which every shortcut bounding `b_T` by 0 or by `γ^T L` needs (in
    /// f64 a tight `L` may be slightly negative, and then none of them applies).
    l_nonneg: bool,
    /// `upper ≤ 0` (and `L ≥ 0`): every `b_T ≤ 0 ≤ L`.
    non_positive: bool,
    /// A tight limit (`L = 0`, or within the tolerance) that neither the sign test nor `γ = 0`
    /// settles.
    tight: bool,
}

impl<S: Scalar> Limit<S> {
    fn of(c: &Chain<'_, S>, s0: usize) -> Self {
        let limit = c.zeta_pi[s0].clone() + c.m_over.clone();
        let strict = limit.leq(&S::zero(), c.tol).is_false();
        let violated = S::zero().leq(&limit, c.tol).is_false();
        let (zlo, zhi) = &c.reach_range[s0];
        let upper = zhi.clone() + c.m_over.clone();
        let lower = zlo.clone() + c.m_over.clone();
        let l_nonneg = limit >= S::zero();
        let non_positive = upper.leq(&S::zero(), c.tol).is_true() && l_nonneg;
        let tight = !strict && !violated && !non_positive && !c.gamma_zero;
        Limit {
            limit,
            strict,
            violated,
            lower,
            upper,
            l_nonneg,
            non_positive,
            tight,
        }
    }
}

/// One start `s₀ ∈ D`: the bound of Eq. 81 for every `T ≥ 1`, decided by the supermartingale
/// shortcut of a tight limit, or by checking `T = 1, 2, …` until a later-`T` argument settles
/// the rest, and past the step cap by the geometric lower bound when `L < 0`. Also returns the
/// conjunction of the comparisons checked one by one.
fn check_start<S: Scalar>(
    c: &Chain<'_, S>,
    s0: usize,
    out: &mut Prop3Verdict<S>,
) -> (Prop3Start<S>, Tri) {
    let lim = Limit::of(c, s0);
    if lim.tight && lim.l_nonneg && c.supermartingale_from(s0) {
        // E ζ_T ≤ ζ₀ for every T, so b_T ≤ γ^T L ≤ L (L ≥ 0): nothing to propagate.
        let start = Prop3Start {
            state: s0,
            limit_margin: lim.limit,
            all_t: Tri::True,
            settled: Settled::Supermartingale,
            steps: 0,
            fails_by: None,
        };
        return (start, Tri::True);
    }
    let (mut settled, steps, start_ok) = check_lengths(c, s0, &lim, out);
    if settled == Settled::Budget && lim.tight {
        settled = Settled::Tight;
    }
    let mut fails_by = None;
    if settled == Settled::Budget && lim.violated {
        fails_by = first_failing_length(&c.mdp.gamma, &lim.lower, &lim.limit, c.tol);
        settled = Settled::FailsBy;
    }
    let start = Prop3Start {
        state: s0,
        limit_margin: lim.limit,
        all_t: all_lengths(settled, start_ok),
        settled,
        steps,
        fails_by,
    };
    (start, start_ok)
}

/// The one-by-one check from `s0`: `LHS_T ≤ RHS_T` (Eq. 81) and the identity of step (a) at
/// `T = 1, 2, …` up to the step cap ([`TIGHT_STEPS`] for a tight limit), stopping at the first
/// failing `T` or when every later `T` is settled. Returns how it stopped, the last `T` checked
/// and the conjunction of the comparisons.
fn check_lengths<S: Scalar>(
    c: &Chain<'_, S>,
    s0: usize,
    lim: &Limit<S>,
    out: &mut Prop3Verdict<S>,
) -> (Settled, usize, Tri) {
    let cap = if lim.tight {
        c.step_cap.min(TIGHT_STEPS)
    } else {
        c.step_cap
    };
    let mut walk = Walk::new(c, s0);
    let mut repeats = Repeats::new(lim.tight && lim.l_nonneg, &walk.mu);
    let mut start_ok = Tri::True;
    let mut settled = Settled::Budget;
    let mut steps = 0usize;
    for t in 0..cap {
        let rhs = walk.advance(c);
        steps = t + 1; // T
        let vb = record_length(out, s0, steps, &walk, &rhs, c.tol);
        start_ok = start_ok.and(vb);
        if vb.is_false() {
            settled = Settled::Counterexample;
            break;
        }
        if let Some(s) = settled_later(c, lim, &walk.gt) {
            settled = s;
            break;
        }
        if repeats.repeated(&walk.mu) {
            settled = Settled::Periodic;
            break;
        }
    }
    // Zero again: `push_forward` clears every entry it touches.
    *c.scratch.borrow_mut() = walk.dense;
    (settled, steps, start_ok)
}

/// One start's propagation, exact: the state distribution `μ_t` and the running sums of the
/// proof's chain at `T = t`.
struct Walk<S: Scalar> {
    /// `μ_t`, sparse.
    mu: Dist<S>,
    /// `E ζ_t`.
    e_zeta: S,
    /// `LHS_T = E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t]`.
    lhs: S,
    /// `Σ_{t<T} γ^t E δ(s_t)`, the right side of step (a)'s identity.
    ident: S,
    /// `γ^t`.
    gt: S,
    /// Every state reached so far is in D (step (c)).
    closed: bool,
    /// A reached state outside D with the largest δ.
    escape: Option<usize>,
    /// Scratch for `μ_{t+1}`: a dense vector and the states it touches.
    dense: Vec<S>,
    touched: Vec<usize>,
}

impl<S: Scalar> Walk<S> {
    fn new(c: &Chain<'_, S>, s0: usize) -> Self {
        Walk {
            mu: vec![(s0, S::one())],
            e_zeta: c.zeta_pi[s0].clone(),
            lhs: S::zero(),
            ident: S::zero(),
            gt: S::one(),
            closed: c.in_d(s0),
            escape: None,
            dense: c.take_scratch(),
            touched: Vec::new(),
        }
    }

    /// From `T = t` to `T = t + 1`: adds the term `γ^{t+1} E ζ_{t+1} − γ^t E ζ_t` to `LHS` and
    /// `γ^t E δ(s_t)` to step (a)'s sum, moves to `μ_{t+1}`, and returns
    /// `RHS_{t+1} = (1−γ^{t+1})/(1−γ) · M`.
    fn advance(&mut self, c: &Chain<'_, S>) -> S {
        let e_delta = self.growth_on_reach(c);
        let e_next = self.push_forward(c);
        let gt = std::mem::replace(&mut self.gt, S::zero());
        let g1 = gt.clone() * c.mdp.gamma.clone();
        let lhs = std::mem::replace(&mut self.lhs, S::zero());
        self.lhs = lhs + g1.clone() * e_next.clone() - gt.clone() * self.e_zeta.clone();
        let ident = std::mem::replace(&mut self.ident, S::zero());
        self.ident = ident + gt * e_delta;
        let rhs = (S::one() - g1.clone()) / c.one_minus_g.clone() * c.max_delta.clone();
        self.e_zeta = e_next;
        self.gt = g1;
        rhs
    }

    /// `E δ(s_t)` under `μ_t`, the term of step (a)'s sum, and step (c)'s question: every state
    /// `μ_t` reaches is in D (else the one with the largest δ is the escape).
    fn growth_on_reach(&mut self, c: &Chain<'_, S>) -> S {
        let mut e_delta = S::zero();
        for (s, p) in &self.mu {
            e_delta += &(p.clone() * c.delta[*s].clone());
            if !c.in_d(*s) {
                self.closed = false;
                if self.escape.is_none_or(|e| c.delta[*s] > c.delta[e]) {
                    self.escape = Some(*s);
                }
            }
        }
        e_delta
    }

    /// `μ_{t+1} = μ_t P_π`, exactly, sorted by state; returns `E ζ_{t+1}`.
    fn push_forward(&mut self, c: &Chain<'_, S>) -> S {
        for (s, p) in &self.mu {
            for a in c.policy.support(*s) {
                let pa = c.policy.prob(*s, a).clone();
                for (u, q) in c.mdp.transitions(*s, a) {
                    if self.dense[u] == S::zero() {
                        self.touched.push(u);
                    }
                    self.dense[u] += &(p.clone() * pa.clone() * q);
                }
            }
        }
        let mut next = Vec::with_capacity(self.touched.len());
        let mut e_next = S::zero();
        self.touched.sort_unstable();
        for &u in &self.touched {
            let p = std::mem::replace(&mut self.dense[u], S::zero());
            if p == S::zero() {
                continue;
            }
            e_next += &(p.clone() * c.zeta_pi[u].clone());
            next.push((u, p));
        }
        self.touched.clear();
        self.mu = next;
        e_next
    }
}

/// Records the pair `(s0, T)` just checked: step (a)'s identity, the proved variant when the
/// reach stayed in D (step (c)), the tightest pair so far and, when `LHS_T ≤ RHS_T` fails, the
/// failure. Returns that comparison.
fn record_length<S: Scalar>(
    out: &mut Prop3Verdict<S>,
    s0: usize,
    length: usize,
    walk: &Walk<S>,
    rhs: &S,
    tol: f64,
) -> Tri {
    let vb = walk.lhs.leq(rhs, tol);
    out.identity = out.identity.and(walk.lhs.identity_eq(&walk.ident, tol));
    if walk.closed {
        out.closed_variant = out.closed_variant.and(vb);
    }
    let point = || Prop3Point {
        state: s0,
        length,
        lhs: walk.lhs.clone(),
        rhs: rhs.clone(),
        closed: walk.closed,
        escape: walk.escape,
    };
    let margin = rhs.clone() - walk.lhs.clone();
    if out
        .tightest
        .as_ref()
        .is_none_or(|p| margin < p.rhs.clone() - p.lhs.clone())
    {
        out.tightest = Some(point());
    }
    if vb.is_false() && out.failures.len() < 50 {
        out.failures.push(point());
    }
    vb
}

/// Whether every `T` after the one just checked is settled, with `gt = γ^T`: by `γ = 0`
/// (`b_T = 0`), by the sign test `ζ_hi + M/(1−γ) ≤ 0`, or, for `L > 0`, by the geometric margin
/// `γ^T (ζ_hi + M/(1−γ)) ≤ L`.
fn settled_later<S: Scalar>(c: &Chain<'_, S>, lim: &Limit<S>, gt: &S) -> Option<Settled> {
    if c.gamma_zero {
        return Some(Settled::GammaZero);
    }
    if lim.non_positive {
        return Some(Settled::NonPositive);
    }
    if lim.strict
        && (gt.clone() * lim.upper.clone())
            .leq(&lim.limit, c.tol)
            .is_true()
    {
        return Some(Settled::Margin);
    }
    None
}

/// The distributions seen from a tight start with `L ≥ 0`, for the repetition test: `μ_T =
/// μ_{T'}` makes `b` geometric along each residue class, so the checked `T` decide the rest.
struct Repeats<S: Scalar> {
    on: bool,
    seen: HashMap<u64, Vec<Dist<S>>>,
    /// Distribution entries kept, at most [`PERIOD_MEMORY`].
    kept: usize,
}

impl<S: Scalar> Repeats<S> {
    fn new(on: bool, mu0: &Dist<S>) -> Self {
        let mut r = Repeats {
            on,
            seen: HashMap::new(),
            kept: 0,
        };
        if on {
            r.seen.entry(dist_hash(mu0)).or_default().push(mu0.clone());
            r.kept += 1;
        }
        r
    }

    /// Whether `mu` repeats a distribution seen before (and keeps it otherwise). In f64 a
    /// stochastic distribution can repeat by rounding alone (it converges to a floating-point
    /// fixed point); only a point mass, propagated without rounding, repeats as a proof.
    fn repeated(&mut self, mu: &Dist<S>) -> bool {
        let exact_repeat = S::EXACT || (mu.len() == 1 && mu[0].1 == S::one());
        if self.on && exact_repeat && self.kept + mu.len() <= PERIOD_MEMORY {
            let bucket = self.seen.entry(dist_hash(mu)).or_default();
            if bucket.contains(mu) {
                return true;
            }
            self.kept += mu.len();
            bucket.push(mu.clone());
        }
        false
    }
}

/// `L < 0` past the step cap: the bound fails by the first `T` with `γ^T (ζ_lo + M/(1−γ)) > L`,
/// since `b_T` is at least that (`lower < 0` here, or `T = 1` would have failed).
fn first_failing_length<S: Scalar>(gamma: &S, lower: &S, limit: &S, tol: f64) -> Option<usize> {
    let mut g = gamma.clone();
    for t in 1..=usize::MAX {
        if (g.clone() * lower.clone()).leq(limit, tol).is_false() {
            return Some(t);
        }
        g = g * gamma.clone();
    }
    None
}

/// A start's "for every `T ≥ 1`": false when a failing `T` was found or named, unknown when the
/// step cap came first, else the comparisons checked (true, or unknown within the tolerance).
fn all_lengths(settled: Settled, start_ok: Tri) -> Tri {
    match settled {
        Settled::Counterexample | Settled::FailsBy => Tri::False,
        Settled::Budget | Settled::Tight => Tri::Unknown,
        _ => start_ok,
    }
}

/// Adds one decided start to the verdict: the bound's conjunction, the longest `T` checked, the
/// first `T` named by the lower bound, and the start itself (the first 1000).
fn record_start<S: Scalar>(
    out: &mut Prop3Verdict<S>,
    tally: &mut Tally,
    start: Prop3Start<S>,
    start_ok: Tri,
) {
    tally.count(start.settled, start_ok, start.all_t, start.steps);
    out.longest_checked = out.longest_checked.max(start.steps);
    out.bound = out.bound.and(start.all_t);
    if let Some(t) = start.fails_by
        && out.first_fails_by.is_none()
    {
        out.first_fails_by = Some((start.state, t));
    }
    if out.starts.len() < 1000 {
        out.starts.push(start);
    }
}

/// The starts left undecided, by cause, and the `T` up to which every start is covered.
struct Tally {
    /// Reached the step cap with every comparison true.
    capped: usize,
    /// A tight limit no sufficient condition settled.
    tight: usize,
    /// Left unknown by a comparison within the f64 tolerance.
    tolerance: usize,
    /// The least `T` reached by a start that stopped undecided (`usize::MAX`: none).
    covered: usize,
}

impl Tally {
    fn new() -> Self {
        Tally {
            capped: 0,
            tight: 0,
            tolerance: 0,
            covered: usize::MAX,
        }
    }

    fn count(&mut self, settled: Settled, start_ok: Tri, all_t: Tri, steps: usize) {
        match settled {
            Settled::Budget if start_ok.is_true() => {
                self.capped += 1;
                self.covered = self.covered.min(steps);
            }
            Settled::Budget => {
                self.tolerance += 1;
                self.covered = self.covered.min(steps);
            }
            Settled::Tight => {
                self.tight += 1;
                self.covered = self.covered.min(steps);
            }
            _ if all_t == Tri::Unknown => self.tolerance += 1,
            _ => {}
        }
    }

    /// Writes the counts, the coverage and, when the bound is unknown, why (`exact`: the
    /// scalar is exact, so a tight limit is exactly 0).
    fn finish<S: Scalar>(&self, out: &mut Prop3Verdict<S>, step_cap: usize, exact: bool) {
        let (n_budget, n_tight, n_tolerance, covered) =
            (self.capped, self.tight, self.tolerance, self.covered);
        out.complete = n_budget == 0 && n_tight == 0 && n_tolerance == 0;
        out.capped_starts = n_budget;
        out.tight_starts = n_tight;
        out.tolerance_starts = n_tolerance;
        out.covered_length = (covered != usize::MAX).then_some(covered);
        if out.bound != Tri::Unknown {
            return;
        }
        let mut why = Vec::new();
        if n_budget > 0 {
            why.push(format!(
                "{n_budget} start(s) reached the step cap ({step_cap}) undecided: T ≤ {covered} covered"
            ));
        }
        if n_tight > 0 {
            why.push(format!(
                "{n_tight} start(s) have a tight limit (ζ₀ + max_D δ/(1−γ) = 0{}) and a state distribution that did not repeat within {covered} steps",
                if exact { "" } else { " within the tolerance" }
            ));
        }
        if n_tolerance > 0 {
            why.push(format!(
                "{n_tolerance} start(s) with a comparison within the f64 tolerance"
            ));
        }
        out.undecided_reason = Some(why.join("; "));
    }
}
