//! Lemma 2 (Eq. 29–32): for any policy π and pair `(s₀,a₀)`,
//! `Risk(π)|_{s₀,a₀} = sup_T E_π[ζ_T/ζ₀] = sup_T E_π[(Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀)/(ζ₀γ^T)]`,
//! with `ζ_t = ζ(s_t,a_t)` along `s₀ a₀ s₁ a₁ …`, `a_t ∼ π(·|s_t)` for `t ≥ 1`.
//!
//! **For every T, by induction.** On every path, `Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀ = γ^T ζ_T`
//! is an inductive invariant: at `T = 0` both sides are `ζ₀`, and going from `T` to `T + 1` adds
//! `γ^{T+1}ζ_{T+1} − γ^Tζ_T` to the left and turns `γ^Tζ_T` into `γ^{T+1}ζ_{T+1}` on the right.
//! So the two expectations agree at every `T` where `ζ₀γ^T ≠ 0`, and so do their suprema: the
//! lemma holds for every `T ≥ 0` wherever it is defined. It is undefined where `ζ₀ = 0`, or
//! `γ = 0` and `T ≥ 1`: those terms are skipped and counted.
//!
//! **The cross-check, bounded.** The checker enumerates every trajectory prefix up to the horizon
//! `H` (lowered to fit the prefix budget), checks the path identity on each, and the two
//! expectations for every `T ≤ H` (both computed independently, exactly in rational mode): a check
//! of the arithmetic, whose coverage the verdict states.
//!
//! **The risk itself**, `sup_{T≥0} E[ζ_T/ζ₀]`, is enclosed: below by the maximum over `T ≤ H`,
//! above by that and the largest `ζ(s,a)/ζ₀` over the pairs the chain can occupy after `H`
//! steps (the closure of its support at step `H + 1`). Where the two meet the supremum is exact.

use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// A prefix where the identity fails (only possible beyond the tolerance in f64 mode).
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Lemma2Failure<S: Scalar> {
    pub s0: usize,
    pub a0: usize,
    pub length: usize,
    /// `Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀` (path) or the expected ratio (expectation).
    #[serde(serialize_with = "crate::num::ser")]
    pub lhs: S,
    #[serde(serialize_with = "crate::num::ser")]
    pub rhs: S,
    /// `"path"` or `"expectation"`.
    pub kind: &'static str,
}

/// The recoverability risk `sup_{T≥0} E[ζ_T/ζ₀]` of one starting pair, enclosed.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct PairRisk<S: Scalar> {
    pub s0: usize,
    pub a0: usize,
    /// `max_{T ≤ H} E[ζ_T/ζ₀]`, a lower bound of the risk (`None` when `ζ₀ = 0`).
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub risk_lower: Option<S>,
    pub argmax_t: Option<usize>,
    /// An upper bound of the risk: `risk_lower` or the largest `ζ(s,a)/ζ₀` over the pairs
    /// occupied after step `H`, whichever is larger.
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub risk_upper: Option<S>,
    /// The two bounds meet: `risk_lower` is the supremum over every `T ≥ 0`.
    pub exact: bool,
}

/// The largest `ζ(s,a)`, `π(a|s) > 0`, over the pairs the chain started at `(s0, a0)` can occupy
/// at any step after `h`; `None` when it can occupy none (no successor). `reach_max[s]` is that
/// maximum over everything reachable from `s` ([`pair_max_reachable`]), so only the support of
/// `s_{h+1}` is propagated, sparsely.
fn zeta_after<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    reach_max: &[Option<S>],
    mark: &mut [bool],
    s0: usize,
    a0: usize,
    h: usize,
) -> Option<S> {
    let mut cur: Vec<usize> = Vec::new();
    let push = |u: usize, into: &mut Vec<usize>, mark: &mut [bool]| {
        if !mark[u] {
            mark[u] = true;
            into.push(u);
        }
    };
    for &u in mdp.support(s0, a0) {
        push(u as usize, &mut cur, mark);
    }
    // The support of s_{h+1}.
    for _ in 1..=h {
        for &s in &cur {
            mark[s] = false;
        }
        let mut next = Vec::new();
        for &s in &cur {
            for a in policy.support(s) {
                for &u in mdp.support(s, a) {
                    push(u as usize, &mut next, mark);
                }
            }
        }
        cur = next;
    }
    for &s in &cur {
        mark[s] = false;
    }
    cur.iter()
        .filter_map(|&s| reach_max[s].clone())
        .reduce(S::max_of)
}

/// Per state `s`, the largest `ζ(s',a)` with `π(a|s') > 0` over every `s'` reachable from `s`
/// (`s` included), for every state at once ([`super::reach::Condensation`]).
fn pair_max_reachable<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta: &[S],
    reach: &super::reach::Condensation,
) -> Vec<Option<S>> {
    let m = mdp.n_actions;
    let own = |s: usize| {
        policy
            .support(s)
            .map(|a| zeta[s * m + a].clone())
            .reduce(S::max_of)
    };
    let join = |a: Option<S>, b: Option<S>| match (a, b) {
        (Some(x), Some(y)) => Some(S::max_of(x, y)),
        (x, None) => x,
        (None, y) => y,
    };
    reach.fold(own, join)
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Lemma2Verdict<S: Scalar> {
    pub holds: Tri,
    pub horizon_requested: usize,
    /// The largest `T` for which every prefix was enumerated.
    pub horizon_checked: usize,
    /// Whether every starting pair was enumerated to `horizon_checked`.
    pub complete: bool,
    pub pairs_checked: usize,
    pub prefixes_checked: usize,
    pub path_identities_checked: usize,
    pub expectation_identities_checked: usize,
    /// Expectation terms skipped because they are undefined (`ζ₀ = 0`, or `γ = 0` with `T ≥ 1`).
    pub undefined_terms: usize,
    pub failures: Vec<Lemma2Failure<S>>,
    /// Per pair (first 1000), the risk enclosed.
    pub risks: Vec<PairRisk<S>>,
}

/// Largest horizon `≤ h` whose total prefix count stays within `budget`, and that count.
fn affordable_horizon<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    d_states: &[usize],
    h: usize,
    budget: usize,
) -> usize {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let supp: Vec<f64> = (0..n).map(|s| policy.support(s).count() as f64).collect();
    let mut y = vec![0f64; n];
    for &s in d_states {
        y[s] = 1.0;
    }
    let mut total = d_states.len() as f64 * m as f64;
    if total > budget as f64 {
        return 0;
    }
    for t in 1..=h {
        let mut next = vec![0f64; n];
        for s in 0..n {
            if y[s] == 0.0 {
                continue;
            }
            for a in 0..m {
                if t > 1 && !policy.in_support(s, a) {
                    continue;
                }
                for &u in mdp.support(s, a) {
                    next[u as usize] += y[s];
                }
            }
        }
        let level: f64 = (0..n).map(|s| next[s] * supp[s]).sum();
        total += level;
        if total > budget as f64 {
            return t - 1;
        }
        y = next;
    }
    h
}

struct Walk<'a, S: Scalar> {
    mdp: &'a TabularMdp<S>,
    policy: &'a Policy<S>,
    zeta: &'a [S],
    tol: f64,
    horizon: usize,
    gpow: Vec<S>,
    zeta0: S,
    s0: usize,
    a0: usize,
    /// Per `T`: `E[ζ_T]` and `E[telescoped sum + ζ₀]`.
    e_zeta: Vec<S>,
    e_tel: Vec<S>,
    prefixes: usize,
    paths_checked: usize,
    failures: Vec<Lemma2Failure<S>>,
    ok: Tri,
}

impl<S: Scalar> Walk<'_, S> {
    /// At a prefix ending with `(s_t, a_t)`: `prob` its probability, `tel` the telescoped sum.
    fn visit(&mut self, t: usize, s: usize, a: usize, prob: S, tel: S) {
        let m = self.mdp.n_actions;
        let z = self.zeta[s * m + a].clone();
        self.prefixes += 1;
        // Path identity: Σ_{t'<t}[γ^{t'+1}ζ_{t'+1} − γ^{t'}ζ_{t'}] + ζ₀ = γ^t ζ_t.
        let lhs = tel.clone() + self.zeta0.clone();
        let rhs = self.gpow[t].clone() * z.clone();
        let v = lhs.identity_eq(&rhs, self.tol);
        self.paths_checked += 1;
        if v != Tri::True && self.failures.len() < 20 {
            self.failures.push(Lemma2Failure {
                s0: self.s0,
                a0: self.a0,
                length: t,
                lhs: lhs.clone(),
                rhs,
                kind: "path",
            });
        }
        self.ok = self.ok.and(v);
        self.e_zeta[t] += &(prob.clone() * z.clone());
        self.e_tel[t] += &(prob.clone() * lhs);
        if t == self.horizon {
            return;
        }
        for (u, p) in self.mdp.transitions(s, a) {
            for b in 0..m {
                let pb = self.policy.prob(u, b);
                if *pb <= S::zero() {
                    continue;
                }
                let zu = self.zeta[u * m + b].clone();
                let step = self.gpow[t + 1].clone() * zu - self.gpow[t].clone() * z.clone();
                let q = prob.clone() * p.clone() * pb.clone();
                self.visit(t + 1, u, b, q, tel.clone() + step);
            }
        }
    }
}

/// Lemma 2 on every trajectory prefix of length `≤ horizon` from every `(s₀, a₀)`, `s₀ ∈ D`.
/// `reach` is π's support graph on `mdp` condensed ([`super::reach::Condensation::new`]), for the
/// risk's upper bounds; Prop. 3's checker reads the same one.
#[allow(clippy::too_many_arguments)]
pub fn check_lemma2<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta: &[S],
    reach: &super::reach::Condensation,
    d_states: &[usize],
    horizon: usize,
    path_budget: usize,
    tol: f64,
) -> Lemma2Verdict<S> {
    debug_assert_eq!(
        reach.comp.len(),
        mdp.n_states,
        "a condensation of another model"
    );
    let m = mdp.n_actions;
    let h = affordable_horizon(mdp, policy, d_states, horizon, path_budget);
    let gpow: Vec<S> = (0..=h + 1).map(|k| mdp.gamma.powi(k)).collect();
    let mut out = Lemma2Verdict {
        holds: Tri::True,
        horizon_requested: horizon,
        horizon_checked: h,
        complete: true,
        pairs_checked: 0,
        prefixes_checked: 0,
        path_identities_checked: 0,
        expectation_identities_checked: 0,
        undefined_terms: 0,
        failures: Vec::new(),
        risks: Vec::new(),
    };
    // Lemma 2's upper bounds of the risk: computed once, when the first is needed.
    let mut reach_max: Option<Vec<Option<S>>> = None;
    let mut mark = vec![false; mdp.n_states];
    'outer: for &s0 in d_states {
        for a0 in 0..m {
            if out.prefixes_checked >= path_budget {
                out.complete = false;
                break 'outer;
            }
            let zeta0 = zeta[s0 * m + a0].clone();
            let mut w = Walk {
                mdp,
                policy,
                zeta,
                tol,
                horizon: h,
                gpow: gpow.clone(),
                zeta0: zeta0.clone(),
                s0,
                a0,
                e_zeta: vec![S::zero(); h + 1],
                e_tel: vec![S::zero(); h + 1],
                prefixes: 0,
                paths_checked: 0,
                failures: Vec::new(),
                ok: Tri::True,
            };
            w.visit(0, s0, a0, S::one(), S::zero());
            out.pairs_checked += 1;
            out.prefixes_checked += w.prefixes;
            out.path_identities_checked += w.paths_checked;
            out.holds = out.holds.and(w.ok);
            out.failures.extend(w.failures);
            // Expectations: E[(Σ + ζ₀)/(ζ₀γ^T)] against E[ζ_T/ζ₀].
            let mut risk: Option<(S, usize)> = None;
            for t in 0..=h {
                if zeta0 <= S::zero() {
                    // Both sides divide by ζ₀: the term and the risk are undefined.
                    out.undefined_terms += 1;
                    continue;
                }
                // The risk (Definition 5) does not involve γ: defined whenever ζ₀ > 0.
                let rhs = w.e_zeta[t].clone() / zeta0.clone();
                if risk.as_ref().is_none_or(|(r, _)| rhs > *r) {
                    risk = Some((rhs.clone(), t));
                }
                let denom = zeta0.clone() * gpow[t].clone();
                if denom <= S::zero() {
                    // γ = 0 and T ≥ 1: the telescoped form divides by γ^T = 0.
                    out.undefined_terms += 1;
                    continue;
                }
                let lhs = w.e_tel[t].clone() / denom;
                // Compared before dividing (E[Σ + ζ₀] against γ^T E[ζ_T]): the division by ζ₀γ^T
                // would magnify f64 rounding; in exact mode the two forms are equivalent.
                let v = w.e_tel[t].identity_eq(&(gpow[t].clone() * w.e_zeta[t].clone()), tol);
                out.expectation_identities_checked += 1;
                if v != Tri::True && out.failures.len() < 40 {
                    out.failures.push(Lemma2Failure {
                        s0,
                        a0,
                        length: t,
                        lhs,
                        rhs,
                        kind: "expectation",
                    });
                }
                out.holds = out.holds.and(v);
            }
            if out.risks.len() < 1000 {
                let reach_max =
                    reach_max.get_or_insert_with(|| pair_max_reachable(mdp, policy, zeta, reach));
                let upper = risk.as_ref().map(|(lo, _)| {
                    match zeta_after(mdp, policy, reach_max, &mut mark, s0, a0, h) {
                        Some(z) => S::max_of(lo.clone(), z / zeta0.clone()),
                        None => lo.clone(),
                    }
                });
                let exact = matches!((&risk, &upper), (Some((lo, _)), Some(up)) if lo == up);
                out.risks.push(PairRisk {
                    s0,
                    a0,
                    argmax_t: risk.as_ref().map(|r| r.1),
                    risk_lower: risk.map(|r| r.0),
                    risk_upper: upper,
                    exact,
                });
            }
        }
    }
    if out.pairs_checked == 0 {
        out.holds = Tri::Unknown;
    }
    out
}
