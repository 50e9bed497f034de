//! Definition 3, Lyapunov policy (Eq. 3): given f and D, π is a Lyapunov policy if
//! (1) `∀ s ∈ D: ζ_f(s,π) ≤ c`, and
//! (2) `∀ s ∈ D: max_{â ∈ π} ζ_f(M(s,â), π) ≤ ζ_f(s,π)`, M the deterministic transition.
//!
//! "â ∈ π" is read as `â ∈ supp π(·|s)`. On a stochastic MDP, `M(s,â)` is read as every
//! `s' ∈ supp P(·|s,â)` (the support reading, recorded in the verdict). [`check_cond2_empirical`]
//! reads (2) under the empirical model `P̂` of D instead (App. C.1).

use crate::mdp::{LoggedSupport, Policy, Sample, TabularMdp};
use crate::num::{Scalar, Tri};
use serde::Serialize;

/// A state of D where condition (1) fails or is undecided.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Cond1Violation<S: Scalar> {
    pub state: usize,
    #[serde(serialize_with = "crate::num::ser")]
    pub zeta_pi: S,
    /// `ζ(s,π) − c` (> 0 on a violation).
    #[serde(serialize_with = "crate::num::ser")]
    pub margin: S,
    pub status: Tri,
}

/// A state of D, an action in the support of π and a successor where condition (2) fails.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Cond2Violation<S: Scalar> {
    pub state: usize,
    pub action: usize,
    pub successor: usize,
    /// `ζ(M(s,â),π)`.
    #[serde(serialize_with = "crate::num::ser")]
    pub zeta_next: S,
    /// `ζ(s,π)`.
    #[serde(serialize_with = "crate::num::ser")]
    pub zeta_here: S,
    /// `ζ(M(s,â),π) − ζ(s,π)` (> 0 on a violation).
    #[serde(serialize_with = "crate::num::ser")]
    pub margin: S,
    pub status: Tri,
}

#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Def3Verdict<S: Scalar> {
    pub cond1: Tri,
    pub cond2: Tri,
    pub lyapunov: Tri,
    /// `"deterministic"` (M is a function) or `"support"` (stochastic MDP, every successor).
    pub reading: &'static str,
    pub cond1_violations: Vec<Cond1Violation<S>>,
    pub cond2_violations: Vec<Cond2Violation<S>>,
}

/// Condition (2) of Definition 3 at one state: every `â ∈ supp π(·|s)` and every successor
/// `s' ∈ supp P(·|s,â)` has `ζ(s',π) ≤ ζ(s,π)`. Pushes each violation; returns the verdict.
pub fn cond2_at<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    s: usize,
    tol: f64,
    out: &mut Vec<Cond2Violation<S>>,
) -> Tri {
    let mut ok = Tri::True;
    for a in 0..mdp.n_actions {
        if !policy.in_support(s, a) {
            continue;
        }
        for &t in mdp.support(s, a) {
            ok = ok.and(decrease(zeta_pi, s, a, t as usize, tol, out));
        }
    }
    ok
}

/// The Lyapunov decrease along one step `s --a--> t`, `ζ(t,π) ≤ ζ(s,π)`; pushes a violation
/// (or an undecided comparison) and returns the verdict.
fn decrease<S: Scalar>(
    zeta_pi: &[S],
    s: usize,
    a: usize,
    t: usize,
    tol: f64,
    out: &mut Vec<Cond2Violation<S>>,
) -> Tri {
    let v = zeta_pi[t].leq(&zeta_pi[s], tol);
    if v != Tri::True {
        out.push(Cond2Violation {
            state: s,
            action: a,
            successor: t,
            zeta_next: zeta_pi[t].clone(),
            zeta_here: zeta_pi[s].clone(),
            margin: zeta_pi[t].clone() - zeta_pi[s].clone(),
            status: v.not(),
        });
    }
    v
}

/// Definition 3: conditions (1) and (2) separately, over the dataset states `d_states`.
pub fn check_lyapunov<S: Scalar>(
    mdp: &TabularMdp<S>,
    policy: &Policy<S>,
    zeta_pi: &[S],
    threshold: &S,
    d_states: &[usize],
    tol: f64,
) -> Def3Verdict<S> {
    let mut cond1 = Tri::True;
    let mut cond2 = Tri::True;
    let mut v1 = Vec::new();
    let mut v2 = Vec::new();
    for &s in d_states {
        let c1 = zeta_pi[s].leq(threshold, tol);
        if c1 != Tri::True {
            v1.push(Cond1Violation {
                state: s,
                zeta_pi: zeta_pi[s].clone(),
                margin: zeta_pi[s].clone() - threshold.clone(),
                status: c1.not(),
            });
        }
        cond1 = cond1.and(c1);
        cond2 = cond2.and(cond2_at(mdp, policy, zeta_pi, s, tol, &mut v2));
    }
    Def3Verdict {
        cond1,
        cond2,
        lyapunov: cond1.and(cond2),
        reading: if mdp.is_deterministic() {
            "deterministic"
        } else {
            "support"
        },
        cond1_violations: v1,
        cond2_violations: v2,
    }
}

/// A pair `(s, â)` with `s ∈ D`, `â ∈ supp π(·|s)` and `N(s,â) = 0`: `P̂(·|s,â)` is undefined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct UnloggedSupportPair {
    pub state: usize,
    pub action: usize,
}

/// Definition 3 (2) as the offline agent can check it: under the support of the empirical model
/// `P̂` of D instead of the true `P`.
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Def3EmpiricalVerdict<S: Scalar> {
    pub cond2: Tri,
    /// The triples `(s, â, s')` with `N(s,â,s') > 0` and `ζ(s',π) > ζ(s,π)` (or undecided).
    pub violations: Vec<Cond2Violation<S>>,
    /// The support pairs that were logged, and so checked.
    pub logged_support_pairs: usize,
    /// The support pairs with no tuple in D: no successor under `P̂`, nothing checked there.
    pub unlogged_support_pairs: Vec<UnloggedSupportPair>,
}

/// Definition 3 (2) under the empirical model (Eq. 3, with `M(s,â)` read as every
/// `s' ∈ supp P̂(·|s,â)`, i.e. `N(s,â,s') > 0`): for every `s ∈ D`, every `â ∈ supp π(·|s)`
/// and every successor logged from `(s, â)`, `ζ(s',π) ≤ ζ(s,π)`.
///
/// This is the form an offline agent can evaluate: it knows D, not `P`. The paper's own
/// limitation (App. C.1: in stochastic MDPs "with incomplete dataset coverage of transition
/// outcomes" the method may stray from low-uncertainty regions) is the gap between this and
/// [`check_lyapunov`]'s (2): a successor in `supp P` that D never shows is not checked here.
///
/// Reading at a support pair with `N(s,â) = 0`: `P̂(·|s,â)` is undefined, read as giving no
/// successor, so the condition is vacuous there; such pairs are listed in
/// `unlogged_support_pairs` (never silently). With data drawn from `P`,
/// `supp P̂(·|s,â) ⊆ supp P(·|s,â)`, so this reading is never stricter than the true one.
pub fn check_cond2_empirical<S: Scalar>(
    policy: &Policy<S>,
    zeta_pi: &[S],
    dataset: &[Sample<S>],
    d_states: &[usize],
    tol: f64,
) -> Def3EmpiricalVerdict<S> {
    let logged_support = LoggedSupport::new(dataset);
    let mut cond2 = Tri::True;
    let mut violations = Vec::new();
    let mut logged = 0;
    let mut unlogged = Vec::new();
    for &s in d_states {
        for a in policy.support(s) {
            let successors = logged_support.successors(s, a);
            if successors.len() == 0 {
                unlogged.push(UnloggedSupportPair {
                    state: s,
                    action: a,
                });
                continue;
            }
            logged += 1;
            for t in successors {
                cond2 = cond2.and(decrease(zeta_pi, s, a, t, tol, &mut violations));
            }
        }
    }
    Def3EmpiricalVerdict {
        cond2,
        violations,
        logged_support_pairs: logged,
        unlogged_support_pairs: unlogged,
    }
}
