//! Theorem 1: "In a deterministic transitioned MDP, a Lyapunov policy π is a reliable policy."
//!
//! * [`literal`]: the statement as printed, Def. 3 ⇒ Def. 2, on deterministic MDPs. It is false:
//!   condition (2) of Def. 3 constrains only states of D, while the proof (Eq. 13) applies it at
//!   every state `s_{t−1}` of the trajectory. A trajectory that leaves D through a state whose
//!   uncertainty has not grown, then climbs above `c`, refutes it (`fixtures/counterexamples/`).
//! * [`reachable`]: the variant `thm1.reachable`, proved in `theory/thm1.md`. Hypothesis: the
//!   Lyapunov decrease `ζ(s',π) ≤ ζ(s,π)` holds for every state `s` reachable from `D ∩ G` under π,
//!   every `â ∈ supp π(·|s)` and every `s' ∈ supp P(·|s,â)`. Conclusion: π is reliable. It needs
//!   neither determinism nor condition (1). Def. 3 on D implies the hypothesis when the reachable
//!   set stays in D (`dataset_closed`), which is the hypothesis that makes the printed theorem true.

use super::lyapunov::{Cond2Violation, Def3Verdict, cond2_at};
use super::reliable::Def2Verdict;
use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// The verdict on one implication "hypothesis ⇒ conclusion" on one instance.
#[derive(Clone, Debug, Serialize)]
pub struct Implication {
    /// `false` when the statement does not apply (e.g. a stochastic MDP for the literal theorem).
    pub applicable: bool,
    pub hypothesis: Tri,
    pub conclusion: Tri,
    /// `hypothesis ⇒ conclusion`; `false` exactly on a counterexample.
    pub holds: Tri,
    /// The instance refutes the statement: hypothesis true, conclusion false.
    pub counterexample: bool,
}

impl Implication {
    pub fn new(applicable: bool, hypothesis: Tri, conclusion: Tri) -> Self {
        let holds = if applicable {
            hypothesis.implies(conclusion)
        } else {
            Tri::Unknown
        };
        Implication {
            applicable,
            hypothesis,
            conclusion,
            holds,
            counterexample: applicable && hypothesis.is_true() && conclusion.is_false(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct LiteralVerdict {
    #[serde(flatten)]
    pub implication: Implication,
    /// States on the exit trajectory that are not in D: there, Def. 3 (2) was never required, which
    /// is where the proof's Eq. 13 step fails.
    pub trajectory_states_outside_d: Vec<usize>,
}

/// Theorem 1 as stated: on a deterministic MDP, Def. 3 ⇒ Def. 2.
pub fn literal<S: Scalar>(
    mdp: &TabularMdp<S>,
    def3: &Def3Verdict<S>,
    def2: &Def2Verdict<S>,
    d_states: &[usize],
) -> LiteralVerdict {
    let imp = Implication::new(mdp.is_deterministic(), def3.lyapunov, def2.holds);
    let outside = def2
        .exit
        .as_ref()
        .map(|t| {
            t.states
                .iter()
                .copied()
                .filter(|s| d_states.binary_search(s).is_err())
                .collect()
        })
        .unwrap_or_default();
    LiteralVerdict {
        implication: imp,
        trajectory_states_outside_d: outside,
    }
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct ReachableVerdict<S: Scalar> {
    #[serde(flatten)]
    pub implication: Implication,
    /// Where the closed-loop Lyapunov decrease fails on the reachable set.
    pub violations: Vec<Cond2Violation<S>>,
    /// Every state reachable from `D ∩ G` is in D (then Def. 3 (2) implies the hypothesis).
    pub dataset_closed: bool,
}

/// `thm1.reachable`: the closed-loop Lyapunov decrease on `Reach_π(D ∩ G)` ⇒ π reliable.
pub fn reachable<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    def2: &Def2Verdict<S>,
    d_states: &[usize],
    tol: f64,
) -> ReachableVerdict<S> {
    let mut violations = Vec::new();
    let mut hyp = Tri::True;
    for &s in &def2.reachable {
        hyp = hyp.and(cond2_at(mdp, policy, zeta_pi, s, tol, &mut violations));
    }
    let dataset_closed = def2
        .reachable
        .iter()
        .all(|s| d_states.binary_search(s).is_ok());
    ReachableVerdict {
        implication: Implication::new(true, hyp, def2.holds),
        violations,
        dataset_closed,
    }
}
