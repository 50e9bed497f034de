//! Does any policy satisfy Definition 3 (Eq. 3) on this MDP, this ζ and this c? (`def3.exists`)
//!
//! Def. 3 asks, for every `s ∈ D`, (1) `ζ(s,π) ≤ c` and (2) `ζ(s',π) ≤ ζ(s,π)` for every
//! `â ∈ supp π(·|s)` and `s' ∈ supp P(·|s,â)`, with `ζ(s,π) = Σ_a π(a|s) ζ(s,a)` and ζ(s,a) the
//! given table (held fixed: where the fixture computes ζ from a value function and a policy, it is
//! the table for the fixture's own policy). Prop. 2 claims that LUC's policy is Lyapunov; on an
//! instance where no policy is, that claim fails vacuously, and says nothing about LUC.
//!
//! **Decided exactly, for every stationary policy.** A state outside D carries no condition of its
//! own and enters (2) only through `ζ(s',π)`, which a policy makes as small as `m(s') = min_a
//! ζ(s',a)`. For `s ∈ D` write `v(s) = ζ(s,π)`; (2) says `v(s') ≤ v(s)` along the support. Let
//! `low(s)` be the least value of `v(s)` over choices consistent with the successors' lows:
//!
//! `low(s) = min over supports S ⊆ A with |S| ≤ 2 of max(L_S, lo_S)`, subject to
//! `max(L_S, lo_S) ≤ min(hi_S, c)`,
//!
//! where `lo_S`, `hi_S` are the least and largest `ζ(s,a)` on S and `L_S` the largest `low(s')`
//! (or `m(s')` outside D) over the successors of S. A value in `[lo_S, hi_S]` is a mixture of
//! the two actions (an end point by one action alone, whose successors are fewer), and a larger
//! support only adds successors, so two actions suffice. Starting from `low = min_a ζ(s,a)` and
//! iterating the (monotone) map, the lows only rise, through a finite set of values, to a fixed
//! point. A Lyapunov policy exists iff every `low(s)`, `s ∈ D`, is finite at the fixed point:
//! every Lyapunov π has `ζ(s,π) ≥ low(s)` at every round (by induction), and conversely the
//! policy that realises each `low(s)` (the mixture of its two actions with weight
//! `(low − lo)/(hi − lo)` on the more uncertain one; the least uncertain action outside D) is
//! Lyapunov, and is replayed through [`super::lyapunov::check_lyapunov`]. Restricted to
//! one-action supports the same fixed point decides the deterministic policies.
//!
//! Each round reads the lows of the round before (a Jacobi iteration; `rounds` counts them, the
//! last one changing nothing). A state's new choice is a function of its successors' values
//! alone, so a state none of whose successors changed in the last round keeps the choice it has
//! and is not computed again: after the first round, a round costs the states next to a change
//! and one pass over the successor table, and the rounds, the values and the blocked states are
//! those of computing every state every round.
//!
//! When none exists, the evidence is the blocking set: the states of D left without a consistent
//! choice, in the round each was emptied, with for each action why it fails.
//!
//! **f64 instances are decided exactly** on the rationals their doubles are (every finite double
//! is one; NaN and ±∞, which have none, are read as 0, and −0 is 0): the fixed point sits on ties
//! (`low(s)` equals a successor's value), where rounding a mixture would leave every
//! tolerance-based comparison undecided. That needs no big rationals except for the weights of
//! mixtures:
//!
//! - The fixed point never forms a number: every value it holds is a given `ζ(s,a)` (a least or
//!   largest one, compared with another or with c). Once −0, NaN and ±∞ are replaced by +0
//!   (`exact_double`), a double stands for one rational and distinct doubles for distinct
//!   rationals, in the same order, so each `<`, `<=` and `==` of two of them (the IEEE
//!   comparisons, with no tolerance) is the comparison of their rationals. The fixed point on
//!   the doubles is the one on the rationals, choice for choice, round for round and blocked
//!   state for blocked state, at the same numbers; a number in a blocking reason is printed from
//!   the double, which is its rational rounded to the nearest double.
//! - The witness's `ζ(s,π)` is a double: `ζ(s,a)` where it plays one action, and at a mixture
//!   `(1 − w)·lo + w·hi = v` exactly for `w = (v − lo)/(hi − lo)`, with `v` the fixed point's
//!   value. The replay through `check_lyapunov` runs in f64 with tolerance 0 (exact comparisons
//!   of those doubles), on the exact support: both actions of a mixture, even where a rounded
//!   weight is 0. It decides what the replay in rationals decides.
//! - The reported weights of a mixture, `w` and `1 − w`, are computed in rationals and rounded to
//!   the nearest doubles, state by state, only for the witness reported (the deterministic one
//!   when there is one).
//!
//! [`check_on_rationals`] converts the whole instance and decides it in rational arithmetic
//! throughout; it is kept as the reference the property suite holds [`check_exists`] to, field
//! by field.

use super::lyapunov::check_lyapunov;
use crate::mdp::{Policy, TabularMdp, zeta_pi};
use crate::num::{Num, Rational, Scalar, Tri, rational_to_f64};
use num_traits::{One, Zero};
use serde::Serialize;
use std::any::TypeId;
use std::borrow::Cow;

/// A state of D that no policy can make satisfy Def. 3, and when it became so.
#[derive(Clone, Debug, Serialize)]
pub struct Blocked {
    pub state: usize,
    /// The round of the fixed point at which the state had no consistent choice left.
    pub round: usize,
    /// Per action: why playing it alone fails (`"ζ(s,a) > c"`, or the successor whose least
    /// reachable uncertainty exceeds `ζ(s,a)`, or that itself has no consistent choice).
    pub reasons: Vec<String>,
}

/// Whether some policy, and some deterministic policy, satisfies Def. 3.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct ExistsVerdict<S: Scalar> {
    /// Over every stationary (stochastic) policy.
    pub exists: Tri,
    /// Over deterministic policies.
    pub exists_deterministic: Tri,
    /// A Lyapunov policy, `π(a|s)` pair-major, when one exists (deterministic when one is).
    #[serde(serialize_with = "crate::num::ser_opt_vec")]
    pub witness: Option<Vec<S>>,
    /// The witness replayed through the Def. 3 checker.
    pub witness_lyapunov: Tri,
    /// The states of D no policy can satisfy (empty when one exists).
    pub blocking: Vec<Blocked>,
    /// Rounds of the fixed point (the stochastic one).
    pub rounds: usize,
}

/// The fixed point, per state: its value (`low(s)` for `s ∈ D`, `min_z(s)` outside D), whether it
/// is open (has a consistent choice left; the value means nothing where not), and the choice
/// realising the value, `(lo action, hi action)` (one action twice where it is played alone);
/// then the blocking states and the rounds. The values sit apart from the flags (rather than as
/// `Option`s) so that the successors' random reads touch the smallest table.
struct Fixpoint<S> {
    value: Vec<S>,
    open: Vec<bool>,
    choice: Vec<(u32, u32)>,
    blocked: Vec<Blocked>,
    rounds: usize,
}

impl<S> Fixpoint<S> {
    /// The value of an open state; `None` where no consistent choice is left.
    fn value(&self, s: usize) -> Option<&S> {
        self.open[s].then(|| &self.value[s])
    }
}

fn fixpoint<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    in_d: &[bool],
    le: &dyn Fn(&S, &S) -> bool,
    pairs: bool,
    show: &dyn Fn(&S) -> String,
) -> Fixpoint<S> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let z = |s: usize, a: usize| &zeta[s * m + a];
    // Before the first round every state is at its least uncertainty min_z(s), by its action.
    let mut value: Vec<S> = Vec::with_capacity(n);
    let mut choice: Vec<(u32, u32)> = Vec::with_capacity(n);
    for s in 0..n {
        let min_z = (0..m)
            .map(|a| z(s, a).clone())
            .reduce(|x, y| if y < x { y } else { x })
            .unwrap_or_else(S::zero);
        let a = (0..m)
            .min_by(|&a, &b| z(s, a).partial_cmp(z(s, b)).unwrap())
            .unwrap_or(0) as u32;
        value.push(min_z);
        choice.push((a, a));
    }
    let mut open = vec![true; n];
    // The states whose value changed in the last round (every state, before the first).
    let mut dirty = vec![true; n];
    // The values changed in this round, applied when it ends: every round reads the last one's.
    let mut updates: Vec<(usize, Option<S>)> = Vec::new();
    let mut blocked: Vec<Blocked> = Vec::new();
    // L per action of the state at hand (one buffer for every state and round).
    let mut ls: Vec<Option<S>> = Vec::with_capacity(m);
    let mut round = 0;
    loop {
        round += 1;
        let mut changed = false;
        for s in 0..n {
            if !in_d[s] || !open[s] {
                continue;
            }
            // A state's new choice reads only its successors' values: where none of them changed
            // in the last round, it is the choice it already has, and is not computed again.
            if round > 1 && !(0..m).any(|a| mdp.support(s, a).iter().any(|&t| dirty[t as usize])) {
                continue;
            }
            // L over the successors of one action: None when a successor has no choice.
            let l_of = |a: usize| -> Option<S> {
                let mut l: Option<S> = None;
                for &t in mdp.support(s, a) {
                    let t = t as usize;
                    if !open[t] {
                        return None;
                    }
                    let v = value[t].clone();
                    l = Some(match l {
                        None => v,
                        Some(x) => S::max_of(x, v),
                    });
                }
                Some(l.unwrap_or_else(|| z(s, a).clone()))
            };
            ls.clear();
            ls.extend((0..m).map(l_of));
            let mut best: Option<(usize, usize, S)> = None;
            for a in 0..m {
                for b in a..m {
                    if b != a && !pairs {
                        continue;
                    }
                    let (Some(la), Some(lb)) = (&ls[a], &ls[b]) else {
                        continue;
                    };
                    let (lo_a, hi_a) = if z(s, a) <= z(s, b) { (a, b) } else { (b, a) };
                    let (lo, hi) = (z(s, lo_a).clone(), z(s, hi_a).clone());
                    let l = S::max_of(la.clone(), lb.clone());
                    let v = S::max_of(l, lo.clone());
                    if !(le(&v, &hi) && le(&v, c)) {
                        continue;
                    }
                    // A mixture only where one action alone does not reach v.
                    let choice = if v == lo {
                        (lo_a, lo_a, v)
                    } else if v == hi {
                        (hi_a, hi_a, v)
                    } else {
                        (lo_a, hi_a, v)
                    };
                    if best.as_ref().is_none_or(|x| choice.2 < x.2) {
                        best = Some(choice);
                    }
                }
            }
            if best.as_ref().is_none_or(|x| x.2 != value[s]) {
                changed = true;
                if best.is_none() {
                    let reasons = (0..m)
                        .map(|a| {
                            if !le(z(s, a), c) {
                                format!("action {a}: ζ(s,a) = {} > c", show(z(s, a)))
                            } else {
                                match mdp.support(s, a).iter().find_map(|&t| {
                                    let t = t as usize;
                                    match open[t].then(|| &value[t]) {
                                        None => Some(format!(
                                            "action {a}: successor {t} has no consistent choice"
                                        )),
                                        Some(v) if !le(v, z(s, a)) => Some(format!(
                                            "action {a}: successor {t} cannot go below ζ = {} > ζ(s,a) = {}",
                                            show(v),
                                            show(z(s, a))
                                        )),
                                        _ => None,
                                    }
                                }) {
                                    Some(r) => r,
                                    None => format!("action {a}: no mixture with it fits"),
                                }
                            }
                        })
                        .collect();
                    blocked.push(Blocked {
                        state: s,
                        round,
                        reasons,
                    });
                }
                updates.push((s, best.as_ref().map(|x| x.2.clone())));
            }
            // The choice is read by no state of this round: it is set now.
            if let Some((a, b, _)) = best {
                choice[s] = (a as u32, b as u32);
            }
        }
        dirty.fill(false);
        for (s, v) in updates.drain(..) {
            match v {
                Some(v) => value[s] = v,
                None => open[s] = false,
            }
            dirty[s] = true;
        }
        // The values rise through a finite set; the bound is a safety net.
        if !changed || round > n.saturating_mul(n).saturating_mul(m) + 8 {
            break;
        }
    }
    Fixpoint {
        value,
        open,
        choice,
        blocked,
        rounds: round,
    }
}

fn witness_policy<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    in_d: &[bool],
    fx: &Fixpoint<S>,
) -> Policy<S> {
    let m = mdp.n_actions;
    let mut probs = vec![S::zero(); mdp.n_states * m];
    for s in 0..mdp.n_states {
        let Some(v) = fx.value(s) else { continue };
        let (a, b) = (fx.choice[s].0 as usize, fx.choice[s].1 as usize);
        if !in_d[s] || a == b {
            probs[s * m + a] = S::one();
        } else {
            let (lo, hi) = (&zeta[s * m + a], &zeta[s * m + b]);
            let w = (v.clone() - lo.clone()) / (hi.clone() - lo.clone());
            probs[s * m + b] = w.clone();
            probs[s * m + a] = S::one() - w;
        }
    }
    Policy {
        n_actions: m,
        probs,
    }
}

/// `def3.exists`: decides whether some policy (and some deterministic policy) satisfies Def. 3
/// (Eq. 3) for the table `zeta` (pair-major), threshold `c` and dataset states `d_states`. The
/// tolerance is not used: an f64 instance is decided exactly on its values (module docs).
pub fn check_exists<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    d_states: &[usize],
    _tol: f64,
) -> ExistsVerdict<S> {
    if S::EXACT {
        return check_exact(mdp, zeta, c, d_states, &|x: &S| x.show());
    }
    // Every inexact scalar is f64 today; any other one is decided on the converted instance.
    if TypeId::of::<S>() == TypeId::of::<f64>() {
        check_doubles(mdp, zeta, c, d_states)
    } else {
        check_on_rationals(mdp, zeta, c, d_states)
    }
}

/// The double whose rational is the one the instance is decided on: `x` itself, except that
/// `-0` becomes `+0` (both are the rational 0) and NaN and ±∞ become `+0` (they have no rational;
/// the conversion reads them as 0). On these doubles `x ↦ x as a rational` is one to one and
/// keeps the order, so every comparison of two of them is the comparison of their rationals.
fn exact_double(x: f64) -> f64 {
    if x.is_finite() && x != 0.0 { x } else { 0.0 }
}

/// `def3.exists` of an instance in doubles (`S` is f64, so `<`, `<=` and `==` are the IEEE
/// comparisons), decided on its [`exact_double`]s with exact comparisons and rational arithmetic
/// only for the weights of mixtures (module docs).
fn check_doubles<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    d_states: &[usize],
) -> ExistsVerdict<S> {
    let exact = |x: &S| S::from_num(&Num::Float(exact_double(x.as_f64())));
    let is_exact = |x: &S| x.as_f64().to_bits() == exact_double(x.as_f64()).to_bits();
    // A copy of the table only where some value is −0, NaN or ±∞.
    let zeta: Cow<[S]> = if zeta.iter().all(is_exact) {
        Cow::Borrowed(zeta)
    } else {
        Cow::Owned(zeta.iter().map(exact).collect())
    };
    let zeta: &[S] = &zeta;
    let c = exact(c);
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut in_d = vec![false; n];
    for &s in d_states {
        in_d[s] = true;
    }
    let le = |a: &S, b: &S| a <= b;
    // `rational_to_f64(x as a rational) == x` for every exact double: the conversion's rendering.
    let show = |x: &S| x.show();
    // One table of π(a|s) serves every replay and becomes the reported witness.
    let mut table = vec![S::zero(); n * m];
    let mut zp = vec![S::zero(); n];
    let mut decide = |pairs: bool| -> (Fixpoint<S>, Option<Tri>) {
        let fx = fixpoint(mdp, zeta, &c, &in_d, &le, pairs, &show);
        if !d_states.iter().all(|&s| fx.open[s]) {
            return (fx, None);
        }
        fill_support(&mut table, &mut zp, m, zeta, &in_d, &fx);
        let support = Policy {
            n_actions: m,
            probs: std::mem::take(&mut table),
        };
        let replay = check_lyapunov(mdp, &support, &zp, &c, d_states, 0.0).lyapunov;
        table = support.probs;
        (fx, Some(replay))
    };
    let (det_fx, det_replay) = decide(false);
    let (sto_fx, sto_replay) = decide(true);
    // A witness that fails its replay would be a bug of the fixed point: undecided.
    let verdict = |replay: Option<Tri>| match replay {
        None => Tri::False,
        Some(r) if r.is_true() => Tri::True,
        Some(_) => Tri::Unknown,
    };
    let reported = match (det_replay, sto_replay) {
        (Some(r), _) => Some((&det_fx, r)),
        (None, Some(r)) => Some((&sto_fx, r)),
        _ => None,
    };
    let (witness, witness_lyapunov) = match reported {
        Some((fx, r)) => {
            fill_support(&mut table, &mut zp, m, zeta, &in_d, fx);
            (Some(witness_probs(table, m, zeta, &in_d, fx)), r)
        }
        None => (None, Tri::Unknown),
    };
    ExistsVerdict {
        exists: verdict(sto_replay),
        exists_deterministic: verdict(det_replay),
        witness,
        witness_lyapunov,
        blocking: if sto_replay.is_some() {
            Vec::new()
        } else {
            sto_fx.blocked
        },
        rounds: sto_fx.rounds,
    }
}

/// Writes the support of the witness of a fixed point in doubles into `table` (weight 1 on each
/// of its actions, 0 elsewhere) and its exact `ζ(·,π)` into `zp`, as the replay reads them.
/// [`check_lyapunov`] reads π only through `in_support`: the support is the exact one, not that
/// of the rounded weights, where a weight of a mixture may round to 0. `ζ(s,π)` is a double:
/// `ζ(s,a)` for one action, and for a mixture `lo + w (hi − lo) = v`, the fixed point's value.
fn fill_support<S: Scalar>(
    table: &mut [S],
    zp: &mut [S],
    m: usize,
    zeta: &[S],
    in_d: &[bool],
    fx: &Fixpoint<S>,
) {
    table.fill(S::zero());
    for s in 0..fx.open.len() {
        let Some(v) = fx.value(s) else {
            zp[s] = S::zero();
            continue;
        };
        let (a, b) = (fx.choice[s].0 as usize, fx.choice[s].1 as usize);
        table[s * m + a] = S::one();
        if !in_d[s] || a == b {
            zp[s] = zeta[s * m + a].clone();
        } else {
            table[s * m + b] = S::one();
            zp[s] = v.clone();
        }
    }
}

/// The witness of a fixed point in doubles as the verdict reports it, `π(a|s)` pair-major, from
/// its support (from [`fill_support`]): 1 on a lone action stays; on a mixture the weights
/// `w = (v − lo)/(hi − lo)` and `1 − w` are computed in rationals and rounded to the nearest
/// doubles (the rounding of the exact witness, state by state).
fn witness_probs<S: Scalar>(
    mut probs: Vec<S>,
    m: usize,
    zeta: &[S],
    in_d: &[bool],
    fx: &Fixpoint<S>,
) -> Vec<S> {
    let q = |x: &S| x.to_rational().unwrap_or_else(Rational::zero);
    let back = |x: &Rational| S::from_num(&Num::Float(rational_to_f64(x)));
    for s in 0..fx.open.len() {
        let Some(v) = fx.value(s) else { continue };
        let (a, b) = (fx.choice[s].0 as usize, fx.choice[s].1 as usize);
        if in_d[s] && a != b {
            let (lo, hi) = (q(&zeta[s * m + a]), q(&zeta[s * m + b]));
            let w = (q(v) - &lo) / (hi - lo);
            probs[s * m + b] = back(&w);
            probs[s * m + a] = back(&(Rational::one() - w));
        }
    }
    probs
}

/// `def3.exists` decided on the rationals an inexact instance's values are, in rational
/// arithmetic throughout: every probability, ζ value and `c` converted (NaN and ±∞ read as 0),
/// the exact decision run on the copy, the witness rounded back to the nearest doubles. Slow (big
/// integers at every step); [`check_exists`] gives the same verdict on f64 without it, and the
/// property suite holds the two to the same bytes.
pub fn check_on_rationals<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    d_states: &[usize],
) -> ExistsVerdict<S> {
    let q = |x: &S| {
        x.to_rational()
            .unwrap_or_else(|| Rational::from_integer(0.into()))
    };
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let rows: Vec<Vec<(u32, Rational)>> = (0..n * m)
        .map(|k| {
            mdp.transitions(k / m, k % m)
                .into_iter()
                .map(|(t, p)| (t as u32, q(&p)))
                .collect()
        })
        .collect();
    let mq = TabularMdp::stochastic(
        mdp.state_names.clone(),
        mdp.action_names.clone(),
        q(&mdp.gamma),
        rows,
        None,
    );
    let zq: Vec<Rational> = zeta.iter().map(q).collect();
    let v = check_exact(&mq, &zq, &q(c), d_states, &|x: &Rational| {
        crate::num::rational_to_f64(x).show()
    });
    let back = |x: &Rational| S::from_num(&Num::Float(crate::num::rational_to_f64(x)));
    ExistsVerdict {
        exists: v.exists,
        exists_deterministic: v.exists_deterministic,
        witness: v.witness.map(|w| w.iter().map(back).collect()),
        witness_lyapunov: v.witness_lyapunov,
        blocking: v.blocking,
        rounds: v.rounds,
    }
}

fn check_exact<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    d_states: &[usize],
    show: &dyn Fn(&S) -> String,
) -> ExistsVerdict<S> {
    let n = mdp.n_states;
    let mut in_d = vec![false; n];
    for &s in d_states {
        in_d[s] = true;
    }
    let le = |a: &S, b: &S| a <= b;
    let decide = |pairs: bool| -> (Tri, Option<Policy<S>>, Tri, Vec<Blocked>, usize) {
        let fx = fixpoint(mdp, zeta, c, &in_d, &le, pairs, show);
        let rounds = fx.rounds;
        if d_states.iter().all(|&s| fx.open[s]) {
            let pi = witness_policy(mdp, zeta, &in_d, &fx);
            let zp = zeta_pi(&pi, zeta, n);
            let replay = check_lyapunov(mdp, &pi, &zp, c, d_states, 0.0).lyapunov;
            // A witness that fails its replay would be a bug of the fixed point: undecided.
            let verdict = if replay.is_true() {
                Tri::True
            } else {
                Tri::Unknown
            };
            return (verdict, Some(pi), replay, Vec::new(), rounds);
        }
        (Tri::False, None, Tri::Unknown, fx.blocked, rounds)
    };
    let (det, det_pi, det_replay, _, _) = decide(false);
    let (sto, sto_pi, sto_replay, blocking, rounds) = decide(true);
    let (witness, witness_lyapunov) = match (det_pi, sto_pi) {
        (Some(p), _) => (Some(p.probs), det_replay),
        (None, Some(p)) => (Some(p.probs), sto_replay),
        _ => (None, Tri::Unknown),
    };
    ExistsVerdict {
        exists: sto,
        exists_deterministic: det,
        witness,
        witness_lyapunov,
        blocking,
        rounds,
    }
}
