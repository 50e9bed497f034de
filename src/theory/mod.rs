//! One checker per statement of the paper. Each takes plain data and returns a typed verdict with
//! its evidence; none prints or reads files.
//!
//! | statement | checker |
//! |---|---|
//! | Def. 1, reliable region `G_f(π) = {s : ζ_f(s,π) ≤ c}` (Eq. 2) | [`region`] |
//! | Def. 2, reliable policy | [`reliable`] |
//! | Def. 3, Lyapunov policy (Eq. 3) | [`lyapunov`] |
//! | Def. 3: does any policy satisfy it? | [`lyapunov_exists`] |
//! | Thm. 1, Lyapunov ⇒ reliable (App. A.1, Eq. 13) | [`thm1`] |
//! | Lemma 2, the telescoping identity (Eq. 29–32) | [`lemma2`] |
//! | Prop. 3, the one-step bound on the trajectory sum (Eq. 72–81) | [`prop3`] |
//! | Prop. 1, existence of a reliable policy (App. A.1) | [`prop1`] |
//! | Thm. 2, the estimation error bound (Eq. 12) | [`thm2`] |
//! | Lemma 1, the concentration of ζ (Eq. 23) | [`lemma1`] |
//! | Def. 4, recoverability (Eq. 21) | [`recoverability`] |
//! | Lemma 3, the contraction in `‖·‖_d` (Eq. 33) | [`lemma3`] |
//! | Cor. 1, Lemma 3 against the fixed point (Eq. 44) | [`cor1`] |
//! | Lemma 4, the error of the iterates (Eq. 45) | [`lemma4`] |
//! | Lemma 5, the iterate against the fixed point of `T̂` (Eq. 52) | [`lemma5`] |
//!
//! [`bellman`] holds what several statements share: the Bellman optimality operator of Eq. 1 (Π
//! all policies) of a kernel given per pair, and its fixed point `Q*` by policy iteration. The
//! random instances the statements of App. A.2 are measured on are in [`crate::experiment`].

pub mod bellman;
pub mod cor1;
pub mod lemma1;
pub mod lemma2;
pub mod lemma3;
pub mod lemma4;
pub mod lemma5;
pub mod lyapunov;
pub mod lyapunov_exists;
pub mod prop1;
pub mod prop3;
pub mod reach;
pub mod recoverability;
pub mod region;
pub mod reliable;
pub mod thm1;
pub mod thm2;

use crate::num::Scalar;
use serde::Serialize;

/// Knobs of a check, recorded in the certificate.
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    /// Tolerance of `f64` comparisons (ignored in exact mode).
    pub tolerance: f64,
    /// Trajectory length up to which Lemma 2's cross-check enumerates prefixes (and its lower
    /// bound of the risk looks).
    pub horizon: usize,
    /// Most trajectory prefixes Lemma 2's cross-check enumerates.
    pub path_budget: usize,
    /// Most lengths `T` Prop. 3 checks one by one from a start before the claim is only
    /// `bounded`.
    pub max_steps: usize,
    /// Most `|D| × T × (|transitions| + |S|)` work Prop. 3 spends on exact distributions.
    pub work_budget: usize,
    /// Per-start reachable sets are listed when `|D ∩ G| × |S|` is at most this.
    pub per_start_limit: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            tolerance: 1e-9,
            horizon: 6,
            path_budget: 200_000,
            max_steps: 10_000,
            work_budget: 50_000_000,
            per_start_limit: 1_000_000,
        }
    }
}

/// A finite trajectory `s₀ a₀ s₁ … s_t`, with `ζ(s_i, π)` at every state.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Trajectory<S: Scalar> {
    pub states: Vec<usize>,
    pub actions: Vec<usize>,
    #[serde(serialize_with = "crate::num::ser_vec")]
    pub zeta_pi: Vec<S>,
}

/// Multi-source breadth-first search over the support graph of `π`: edges `s → s'` with
/// `π(a|s) > 0` and `P(s'|s,a) > 0`. Returns the visit order and, per state, the predecessor
/// state and action (`usize::MAX` for sources and unvisited states).
pub(crate) fn bfs<S: Scalar>(
    mdp: &crate::mdp::TabularMdp<S>,
    policy: &crate::mdp::Policy<S>,
    sources: &[usize],
) -> (Vec<usize>, Vec<(usize, usize)>, Vec<bool>) {
    let n = mdp.n_states;
    let mut seen = vec![false; n];
    let mut parent = vec![(usize::MAX, usize::MAX); n];
    let mut order = Vec::new();
    for &s in sources {
        if !seen[s] {
            seen[s] = true;
            order.push(s);
        }
    }
    let mut head = 0;
    while head < order.len() {
        let s = order[head];
        head += 1;
        for a in 0..mdp.n_actions {
            if !policy.in_support(s, a) {
                continue;
            }
            for &t in mdp.support(s, a) {
                let t = t as usize;
                if !seen[t] {
                    seen[t] = true;
                    parent[t] = (s, a);
                    order.push(t);
                }
            }
        }
    }
    (order, parent, seen)
}

/// The path from a BFS source to `target` through the parent table.
pub(crate) fn path_to<S: Scalar>(
    parent: &[(usize, usize)],
    target: usize,
    zeta_pi: &[S],
) -> Trajectory<S> {
    let mut states = vec![target];
    let mut actions = Vec::new();
    let mut cur = target;
    while parent[cur].0 != usize::MAX {
        let (p, a) = parent[cur];
        states.push(p);
        actions.push(a);
        cur = p;
    }
    states.reverse();
    actions.reverse();
    let zeta_pi = states.iter().map(|&s| zeta_pi[s].clone()).collect();
    Trajectory {
        states,
        actions,
        zeta_pi,
    }
}
