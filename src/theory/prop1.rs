//! Proposition 1 (existence of a reliable policy): "Suppose the dataset has a sufficient coverage
//! over the optimal policy, i.e. `sup_{s,a} π*(a|s)/π_β(a|s) ≤ C*`. Then there exists a reliable
//! policy."
//!
//! The conclusion is decided exactly. Let `W` be the greatest fixed point
//! `W = νX. { s : ∃a, ζ(s,a) ≤ c ∧ supp P(·|s,a) ⊆ X }` — the largest set of states in which some
//! policy can keep the agent while keeping `ζ(s,π) ≤ c`. Every set that a reliable policy keeps the
//! agent in lies inside `W` (a state with `ζ(s,π) ≤ c` has an action in the support of π with
//! `ζ(s,a) ≤ c`, and all of π's successors stay in the set). A reliable policy exists iff every
//! `s ∈ D \ W` has an action with `ζ(s,a) > c` (so a policy can put `s` outside `G_f(π)`); the
//! witness plays a surviving action in `W` and the most uncertain action elsewhere, and is
//! replayed through the Def. 2 checker. When none exists, the evidence is a state of D that is in
//! `G_f(π)` for every π (all its actions have `ζ ≤ c`) but outside `W`, with, for each action, the
//! successor removed earlier from `W` (its removal rank).
//!
//! The hypothesis is read on the dataset states: `π̂_β(a|s) = N(s,a)/N(s)` for `s ∈ D`, and the
//! coverage holds when some optimal policy `π*` plays at every `s ∈ D` an action seen there
//! (then `C* = max_s N(s)/N(s,π*(s))`). `π*` is computed by exact policy iteration (needs `reward`).

use super::bellman::{Improvement, policy_iteration};
use super::region::reliable_region;
use super::reliable::check_reliable;
use super::thm1::Implication;
use crate::mdp::{EmpiricalModel, Policy, Sample, TabularMdp, zeta_pi};
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// Why a state of D forces every policy to fail: for each action, what removed it.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Blocking<S: Scalar> {
    pub state: usize,
    /// `ζ(s,a)` per action (all `≤ c`).
    #[serde(serialize_with = "crate::num::ser_vec")]
    pub zeta: Vec<S>,
    /// Per action, a successor outside `W` and its removal rank.
    pub killers: Vec<(usize, usize)>,
    pub rank: usize,
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Coverage<S: Scalar> {
    pub computed: bool,
    pub reason: Option<String>,
    /// Optimal actions per state.
    pub optimal_actions: Vec<Vec<usize>>,
    /// The covered optimal policy used (deterministic).
    pub pi_star: Vec<usize>,
    pub uncovered_states: Vec<usize>,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub c_star: Option<S>,
    /// The proof sketch's claim: π* itself is reliable.
    pub pi_star_reliable: Tri,
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Prop1Verdict<S: Scalar> {
    #[serde(flatten)]
    pub implication: Implication,
    /// `W`, the largest controlled-invariant set of low-uncertainty states.
    pub invariant: Vec<usize>,
    /// A reliable policy (one action per state), when one exists.
    pub witness: Option<Vec<usize>>,
    /// The witness replayed through the Def. 2 checker.
    pub witness_reliable: Tri,
    pub blocking: Vec<Blocking<S>>,
    pub coverage: Coverage<S>,
}

/// The greatest fixed point `W` with, per state outside it, its removal rank, and per pair the
/// successor that removed it (`usize::MAX` when the pair has `ζ > c`). Linear time (worklist).
///
/// `optimistic` (f64 only) counts a pair whose `ζ(s,a) ≤ c` is undecided as low-uncertainty; the
/// default (pessimistic) does not. In exact mode the two coincide.
pub fn invariant_set<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    tol: f64,
) -> (Vec<bool>, Vec<usize>, Vec<usize>, Vec<Tri>) {
    invariant_set_with(mdp, zeta, c, tol, false)
}

/// [`invariant_set`], choosing how undecided pairs count.
pub fn invariant_set_with<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    tol: f64,
    optimistic: bool,
) -> (Vec<bool>, Vec<usize>, Vec<usize>, Vec<Tri>) {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let good: Vec<Tri> = zeta.iter().map(|z| z.leq(c, tol)).collect();
    let mut alive: Vec<bool> = good
        .iter()
        .map(|g| {
            if optimistic {
                !g.is_false()
            } else {
                g.is_true()
            }
        })
        .collect();
    let mut cnt: Vec<usize> = (0..n)
        .map(|s| (0..m).filter(|&a| alive[s * m + a]).count())
        .collect();
    // Predecessor pairs in CSR form.
    let mut deg = vec![0usize; n + 1];
    for k in 0..n * m {
        if alive[k] {
            for &t in mdp.support(k / m, k % m) {
                deg[t as usize + 1] += 1;
            }
        }
    }
    for i in 0..n {
        deg[i + 1] += deg[i];
    }
    let mut fill = deg.clone();
    let mut pred = vec![0u32; deg[n]];
    for k in 0..n * m {
        if alive[k] {
            for &t in mdp.support(k / m, k % m) {
                pred[fill[t as usize]] = k as u32;
                fill[t as usize] += 1;
            }
        }
    }
    let mut in_w = vec![true; n];
    let mut rank = vec![usize::MAX; n];
    let mut killer = vec![usize::MAX; n * m];
    let mut queue: Vec<usize> = (0..n).filter(|&s| cnt[s] == 0).collect();
    for &s in &queue {
        in_w[s] = false;
        rank[s] = 0;
    }
    let mut head = 0;
    while head < queue.len() {
        let t = queue[head];
        head += 1;
        for &k in &pred[deg[t]..deg[t + 1]] {
            let k = k as usize;
            if alive[k] {
                alive[k] = false;
                killer[k] = t;
                let s = k / m;
                cnt[s] -= 1;
                if cnt[s] == 0 && in_w[s] {
                    in_w[s] = false;
                    rank[s] = rank[t] + 1;
                    queue.push(s);
                }
            }
        }
    }
    let _ = &alive;
    (in_w, rank, killer, good)
}

/// Proposition 1: the paper's coverage hypothesis, the existence of a reliable policy, the witness.
pub fn check_prop1<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    data: &[Sample<S>],
    d_states: &[usize],
    tol: f64,
) -> Prop1Verdict<S> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let (in_w, rank, killer, good) = invariant_set(mdp, zeta, c, tol);
    let blocking_of = |in_w: &[bool], rank: &[usize], killer: &[usize]| {
        let mut exists = Tri::True;
        let mut blocking = Vec::new();
        for &s in d_states {
            if in_w[s] {
                continue;
            }
            // Can a policy put s outside G? Needs an action with ζ(s,a) > c.
            let can_exclude = (0..m)
                .map(|a| good[s * m + a].not())
                .fold(Tri::False, Tri::or);
            if can_exclude.is_false() {
                blocking.push(Blocking {
                    state: s,
                    zeta: (0..m).map(|a| zeta[s * m + a].clone()).collect(),
                    killers: (0..m)
                        .map(|a| {
                            let k = killer[s * m + a];
                            (k, rank.get(k).copied().unwrap_or(usize::MAX))
                        })
                        .collect(),
                    rank: rank[s],
                });
            }
            exists = exists.and(can_exclude);
        }
        (exists, blocking)
    };
    let (mut exists, mut blocking) = blocking_of(&in_w, &rank, &killer);
    if !S::EXACT && !exists.is_true() {
        // Undecided pairs were counted as uncertain; a "no" must survive counting them as low.
        let (w_opt, rank_opt, killer_opt, _) = invariant_set_with(mdp, zeta, c, tol, true);
        let (e_opt, b_opt) = blocking_of(&w_opt, &rank_opt, &killer_opt);
        if e_opt.is_false() {
            exists = Tri::False;
            blocking = b_opt;
        } else {
            exists = Tri::Unknown;
        }
    }
    // Witness: a surviving action inside W, the most uncertain action elsewhere.
    let mut witness = vec![0usize; n];
    for s in 0..n {
        witness[s] = if in_w[s] {
            (0..m)
                .find(|&a| good[s * m + a].is_true() && killer[s * m + a] == usize::MAX)
                .unwrap_or(0)
        } else {
            (0..m).fold(0, |b, a| {
                if zeta[s * m + a] > zeta[s * m + b] {
                    a
                } else {
                    b
                }
            })
        };
    }
    let witness_reliable = if exists.is_false() {
        Tri::Unknown
    } else {
        replay(mdp, zeta, c, &witness, d_states, tol)
    };
    let invariant: Vec<usize> = (0..n).filter(|&s| in_w[s]).collect();

    let coverage = coverage(mdp, zeta, c, data, d_states, tol);
    let hyp = if coverage.computed {
        Tri::from_bool(coverage.uncovered_states.is_empty())
    } else {
        Tri::Unknown
    };
    Prop1Verdict {
        implication: Implication::new(true, hyp, exists),
        invariant,
        witness: if exists.is_false() {
            None
        } else {
            Some(witness)
        },
        witness_reliable,
        blocking,
        coverage,
    }
}

/// Def. 2 for the deterministic policy `actions`.
fn replay<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    actions: &[usize],
    d_states: &[usize],
    tol: f64,
) -> Tri {
    let pol: Policy<S> = Policy::deterministic(mdp.n_actions, actions);
    let zp = zeta_pi(&pol, zeta, mdp.n_states);
    let g = reliable_region(zp, c.clone(), tol);
    check_reliable(mdp, &pol, &g, d_states, 0).holds
}

fn coverage<S: Scalar>(
    mdp: &TabularMdp<S>,
    zeta: &[S],
    c: &S,
    data: &[Sample<S>],
    d_states: &[usize],
    tol: f64,
) -> Coverage<S> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut cov = Coverage {
        computed: false,
        reason: None,
        optimal_actions: Vec::new(),
        pi_star: Vec::new(),
        uncovered_states: Vec::new(),
        c_star: None,
        pi_star_reliable: Tri::Unknown,
    };
    let Some(reward) = &mdp.reward else {
        cov.reason = Some("no `reward` table: π* is undefined".into());
        return cov;
    };
    // Q* by policy iteration (exact in rational mode), up to a size limit.
    let limit = if S::EXACT { 40 } else { 400 };
    let q = if n > limit {
        None
    } else {
        let rule = Improvement::Tolerance(tol);
        policy_iteration(&mdp.rows(), reward, &mdp.gamma, n, m, rule).ok()
    };
    let Some(q) = q else {
        cov.reason = Some(format!(
            "π* is computed for at most {limit} states in {} mode",
            S::MODE
        ));
        return cov;
    };
    let counts = EmpiricalModel::counts(n, m, data);
    let mut c_star: Option<S> = None;
    for s in 0..n {
        let mut best = q[s * m].clone();
        for a in 1..m {
            best = S::max_of(best, q[s * m + a].clone());
        }
        let opt: Vec<usize> = (0..m)
            .filter(|&a| best.leq(&q[s * m + a], tol).is_true())
            .collect();
        let ns: u64 = (0..m).map(|a| counts[s * m + a]).sum();
        let seen = opt
            .iter()
            .copied()
            .filter(|&a| counts[s * m + a] > 0)
            .max_by_key(|&a| counts[s * m + a]);
        let chosen = seen.unwrap_or(opt[0]);
        // s occurs as a first component of D.
        if ns > 0 {
            match seen {
                Some(a) => {
                    let ratio = S::from_u64(ns) / S::from_u64(counts[s * m + a]);
                    c_star = Some(match c_star {
                        None => ratio,
                        Some(cs) => S::max_of(cs, ratio),
                    });
                }
                None => cov.uncovered_states.push(s),
            }
        }
        cov.optimal_actions.push(opt);
        cov.pi_star.push(chosen);
    }
    cov.computed = true;
    cov.c_star = if cov.uncovered_states.is_empty() {
        c_star
    } else {
        None
    };
    cov.pi_star_reliable = replay(mdp, zeta, c, &cov.pi_star, d_states, tol);
    cov
}
