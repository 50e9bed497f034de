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
//! When none exists, the evidence is the blocking set: the states of D left without a consistent
//! choice, in the round each was emptied, with for each action why it fails.
//!
//! An f64 instance is decided exactly on the rationals its doubles are (every double is one): the
//! fixed point sits on ties (`low(s)` equals a successor's value), where rounding a mixture would
//! leave every tolerance-based comparison undecided. The witness is replayed in those rationals.

use super::lyapunov::check_lyapunov;
use crate::mdp::{Policy, TabularMdp, zeta_pi};
use crate::num::{Rational, Scalar, Tri};
use serde::Serialize;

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

/// The least value `v(s)` per state of D (`None`: no consistent choice) and the choice realising
/// it, `(lo action, hi action, value)`, at the fixed point; plus the blocking states.
type Fixpoint<S> = (Vec<Option<(usize, usize, S)>>, Vec<Blocked>, usize);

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
    let min_z: Vec<S> = (0..n)
        .map(|s| {
            (0..m)
                .map(|a| z(s, a).clone())
                .reduce(|x, y| if y < x { y } else { x })
                .unwrap_or_else(S::zero)
        })
        .collect();
    // low[s] for s ∈ D; outside D the least uncertainty min_z.
    let mut low: Vec<Option<(usize, usize, S)>> = (0..n)
        .map(|s| {
            let a = (0..m)
                .min_by(|&a, &b| z(s, a).partial_cmp(z(s, b)).unwrap())
                .unwrap_or(0);
            Some((a, a, min_z[s].clone()))
        })
        .collect();
    let value = |low: &[Option<(usize, usize, S)>], s: usize| -> Option<S> {
        if in_d[s] {
            low[s].as_ref().map(|x| x.2.clone())
        } else {
            Some(min_z[s].clone())
        }
    };
    let mut blocked: Vec<Blocked> = Vec::new();
    let mut round = 0;
    loop {
        round += 1;
        let mut changed = false;
        let mut next = low.clone();
        for s in (0..n).filter(|&s| in_d[s] && low[s].is_some()) {
            // L over the successors of one action: None when a successor has no choice.
            let l_of = |a: usize| -> Option<S> {
                let mut l: Option<S> = None;
                for &t in mdp.support(s, a) {
                    let v = value(&low, t as usize)?;
                    l = Some(match l {
                        None => v,
                        Some(x) => S::max_of(x, v),
                    });
                }
                Some(l.unwrap_or_else(|| z(s, a).clone()))
            };
            let ls: Vec<Option<S>> = (0..m).map(l_of).collect();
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
            let old = low[s].as_ref().map(|x| x.2.clone());
            if best.as_ref().map(|x| &x.2) != old.as_ref() {
                changed = true;
                if best.is_none() {
                    let reasons = (0..m)
                        .map(|a| {
                            if !le(z(s, a), c) {
                                format!("action {a}: ζ(s,a) = {} > c", show(z(s, a)))
                            } else {
                                match mdp.support(s, a).iter().find_map(|&t| {
                                    let t = t as usize;
                                    match value(&low, t) {
                                        None => Some(format!(
                                            "action {a}: successor {t} has no consistent choice"
                                        )),
                                        Some(v) if !le(&v, z(s, a)) => Some(format!(
                                            "action {a}: successor {t} cannot go below ζ = {} > ζ(s,a) = {}",
                                            show(&v),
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
            }
            next[s] = best;
        }
        low = next;
        // The values rise through a finite set; the bound is a safety net.
        if !changed || round > n.saturating_mul(n).saturating_mul(m) + 8 {
            break;
        }
    }
    (low, blocked, round)
}

fn witness_policy<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    in_d: &[bool],
    low: &[Option<(usize, usize, S)>],
) -> Policy<S> {
    let m = mdp.n_actions;
    let mut probs = vec![S::zero(); mdp.n_states * m];
    for s in 0..mdp.n_states {
        let Some((a, b, v)) = &low[s] else { continue };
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
    let back = |x: &Rational| S::from_num(&crate::num::Num::Float(crate::num::rational_to_f64(x)));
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
        let (low, blocked, rounds) = fixpoint(mdp, zeta, c, &in_d, &le, pairs, show);
        if d_states.iter().all(|&s| low[s].is_some()) {
            let pi = witness_policy(mdp, zeta, &in_d, &low);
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
        (Tri::False, None, Tri::Unknown, blocked, rounds)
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
