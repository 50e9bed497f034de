//! Definition 2, reliable policy: π is reliable if for every `s ∈ D ∩ G_f(π)`, every state
//! `s_t ∈ supp P(s_t | s₀ = s, π)` (any `t ≥ 0`) lies in `G_f(π)`.
//!
//! Reachability uses the support of `P` and of `π`, so the checker covers stochastic MDPs too.
//! It is one breadth-first search, linear in the size of the transition table; the first state
//! outside `G` in BFS order ends a *shortest* violating trajectory.

use super::region::Region;
use super::{Trajectory, bfs, path_to};
use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Def2Verdict<S: Scalar> {
    pub holds: Tri,
    /// `D ∩ G` (states of D that may be in G).
    pub starts: Vec<usize>,
    /// Every state reachable from `D ∩ G` under π (sorted).
    pub reachable: Vec<usize>,
    /// Per start, its reachable set, when small enough to list (`None` otherwise).
    pub per_start: Option<Vec<(usize, Vec<usize>)>>,
    /// A shortest trajectory from `D ∩ G` to a state outside `G` (on failure).
    pub exit: Option<Trajectory<S>>,
    /// A shortest trajectory to a state whose membership is within tolerance (f64 only).
    pub undecided_exit: Option<Trajectory<S>>,
}

/// Definition 2: decides whether `policy` is reliable for the region `g` and the dataset states
/// `d_states` (sorted, under the reading recorded in the certificate).
pub fn check_reliable<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    g: &Region<S>,
    d_states: &[usize],
    per_start_limit: usize,
) -> Def2Verdict<S> {
    let starts_sure: Vec<usize> = d_states
        .iter()
        .copied()
        .filter(|&s| g.surely_in(s))
        .collect();
    let starts: Vec<usize> = d_states
        .iter()
        .copied()
        .filter(|&s| g.maybe_in(s))
        .collect();

    // Falsification: from starts surely in G, a state surely outside.
    let (order, parent, seen) = bfs(mdp, policy, &starts_sure);
    let exit = order
        .iter()
        .find(|&&s| g.member[s] == Tri::False)
        .map(|&s| path_to(&parent, s, &g.zeta_pi));

    // Verification: from every start that may be in G, only states surely inside.
    let (order, parent, seen) = if starts.len() == starts_sure.len() {
        (order, parent, seen)
    } else {
        bfs(mdp, policy, &starts)
    };
    let undecided_exit = if exit.is_none() {
        order
            .iter()
            .find(|&&s| g.member[s] != Tri::True)
            .map(|&s| path_to(&parent, s, &g.zeta_pi))
    } else {
        None
    };
    let holds = if exit.is_some() {
        Tri::False
    } else if undecided_exit.is_some() {
        Tri::Unknown
    } else {
        Tri::True
    };
    // Sorted by a scan of the visited marks: O(|S|), where sorting the BFS order is O(k log k).
    let reachable: Vec<usize> = if order.len().saturating_mul(16) < seen.len() {
        let mut r = order;
        r.sort_unstable();
        r
    } else {
        drop(order);
        seen.iter()
            .enumerate()
            .filter(|(_, v)| **v)
            .map(|(s, _)| s)
            .collect()
    };

    let per_start = if starts.len().saturating_mul(mdp.n_states) <= per_start_limit {
        Some(
            starts
                .iter()
                .map(|&s| {
                    let (mut o, _, _) = bfs(mdp, policy, &[s]);
                    o.sort_unstable();
                    (s, o)
                })
                .collect(),
        )
    } else {
        None
    };
    Def2Verdict {
        holds,
        starts,
        reachable,
        per_start,
        exit,
        undecided_exit,
    }
}
