//! Algorithms on finite MDPs: exact policy evaluation, value iteration, policies induced by a
//! value function, and (in [`luc`]) the offline value estimations the paper compares: the
//! one-step-pessimistic baseline and the LUC estimation of Eq. 5–8.
//!
//! Conventions (`theory/conventions.md`): operators without the (1−γ) normalisation;
//! `Q^π = r + γ P V^π`, `V^π(s) = Σ_a π(a|s) Q^π(s,a)`.

pub mod lp;
pub mod luc;

use crate::error::{Error, Result};
use crate::mdp::{Policy, TabularMdp};
use crate::num::{Scalar, linear_solve};
use serde::{Deserialize, Serialize};

/// Exact policy evaluation: `Q^π` (pair-major) from `(I − γ P_π) V = r_π`, by Gaussian
/// elimination (rational where the input is). `None` if the system is singular (it is not for
/// γ < 1).
pub fn policy_evaluation<S: Scalar>(
    mdp: &TabularMdp<S>,
    reward: &[S],
    policy: &Policy<S>,
) -> Option<Vec<S>> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut a_mat = vec![vec![S::zero(); n]; n];
    let mut b = vec![S::zero(); n];
    for s in 0..n {
        a_mat[s][s] = S::one();
        for a in policy.support(s) {
            let p = policy.prob(s, a).clone();
            b[s] += &(p.clone() * reward[s * m + a].clone());
            for (t, q) in mdp.transitions(s, a) {
                a_mat[s][t] = a_mat[s][t].clone() - mdp.gamma.clone() * p.clone() * q;
            }
        }
    }
    let v = linear_solve(a_mat, b)?;
    Some(q_from_v(mdp, reward, &v))
}

/// `Q(s,a) = r(s,a) + γ Σ_{s'} P(s'|s,a) V(s')`.
pub fn q_from_v<S: Scalar>(mdp: &TabularMdp<S>, reward: &[S], v: &[S]) -> Vec<S> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut q = Vec::with_capacity(n * m);
    for s in 0..n {
        for a in 0..m {
            let mut e = S::zero();
            for (t, p) in mdp.transitions(s, a) {
                e += &(p * v[t].clone());
            }
            q.push(reward[s * m + a].clone() + mdp.gamma.clone() * e);
        }
    }
    q
}

/// How an iteration ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The residual met the tolerance.
    Converged,
    /// The iteration budget ran out first.
    MaxIterations,
    /// A value became infinite or NaN.
    Diverged,
    /// The policy the method asks for does not exist (e.g. `π ∝ f` with negative `f`).
    Undefined,
}

/// The result of an iterative method: where it stopped and why.
#[derive(Clone, Debug, Serialize)]
pub struct Convergence {
    pub status: Status,
    pub iterations: usize,
    /// `‖f_k − f_{k−1}‖_∞` at the last sweep.
    pub residual: f64,
    /// Why the status is `undefined` or `diverged`, when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// Value iteration for `Q*` in f64: stops when `‖Q_k − Q_{k−1}‖_∞ ≤ tol` or after `max_iter`.
pub fn value_iteration(
    mdp: &TabularMdp<f64>,
    reward: &[f64],
    tol: f64,
    max_iter: usize,
) -> (Vec<f64>, Convergence) {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut q = vec![0.0; n * m];
    let mut v = vec![0.0; n];
    let mut residual = f64::INFINITY;
    for it in 1..=max_iter {
        for s in 0..n {
            v[s] = q[s * m..(s + 1) * m]
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
        }
        let next = q_from_v(mdp, reward, &v);
        residual = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        q = next;
        if !residual.is_finite() {
            return (q, conv(Status::Diverged, it, residual, None));
        }
        if residual <= tol {
            return (q, conv(Status::Converged, it, residual, None));
        }
    }
    (q, conv(Status::MaxIterations, max_iter, residual, None))
}

fn conv(status: Status, iterations: usize, residual: f64, reason: Option<String>) -> Convergence {
    Convergence {
        status,
        iterations,
        residual,
        reason,
    }
}

/// How a policy is read off a value function `f` ("π ∝ f" in Proposition 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum PolicyForm {
    /// `π(a|s) ∝ exp(f(s,a)/τ)`; the default reading (τ = 0.1).
    Softmax { temperature: f64 },
    /// The limit τ → 0: uniform over `argmax_a f(s,a)` (exact ties).
    Greedy,
    /// The literal reading of "π(a|s) ∝ f(s,a)": `f(s,a)/Σ_b f(s,b)`; undefined where a row of `f`
    /// has a negative entry or sums to 0.
    Proportional,
}

impl Default for PolicyForm {
    fn default() -> Self {
        PolicyForm::Softmax { temperature: 0.1 }
    }
}

/// The policy `form` induces from `f`; an error names the state where it is undefined.
pub fn policy_from(
    f: &[f64],
    n_states: usize,
    n_actions: usize,
    form: PolicyForm,
) -> Result<Policy<f64>> {
    let m = n_actions;
    let mut probs = vec![0.0; n_states * m];
    for s in 0..n_states {
        let row = &f[s * m..(s + 1) * m];
        let out = &mut probs[s * m..(s + 1) * m];
        match form {
            PolicyForm::Softmax { temperature } => {
                if !(temperature.is_finite() && temperature > 0.0) {
                    return Err(Error::Usage(format!(
                        "policy.temperature: {temperature} must be finite and > 0 (use `greedy` for τ → 0)"
                    )));
                }
                let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let mut z = 0.0;
                for a in 0..m {
                    out[a] = ((row[a] - mx) / temperature).exp();
                    z += out[a];
                }
                for p in out.iter_mut() {
                    *p /= z;
                }
            }
            PolicyForm::Greedy => {
                let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let k = row.iter().filter(|&&x| x == mx).count() as f64;
                for a in 0..m {
                    out[a] = if row[a] == mx { 1.0 / k } else { 0.0 };
                }
            }
            PolicyForm::Proportional => {
                if let Some(a) = (0..m).find(|&a| row[a] < 0.0) {
                    return Err(Error::Unsupported(format!(
                        "π ∝ f is undefined at state {s}: f({s},{a}) = {} < 0",
                        row[a]
                    )));
                }
                let z: f64 = row.iter().sum();
                if z <= 0.0 {
                    return Err(Error::Unsupported(format!(
                        "π ∝ f is undefined at state {s}: Σ_a f({s},a) = 0"
                    )));
                }
                for a in 0..m {
                    out[a] = row[a] / z;
                }
            }
        }
        if out.iter().any(|p| !p.is_finite()) {
            return Err(Error::Unsupported(format!(
                "the policy at state {s} is not finite (f = {row:?})"
            )));
        }
    }
    Ok(Policy {
        n_actions: m,
        probs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::q_str as q;

    #[test]
    fn exact_policy_evaluation_of_a_two_state_chain() {
        // s0 → s1 → s1, reward 1 at s0, 2 at s1, γ = 1/2: V(s1) = 4, V(s0) = 1 + 2 = 3.
        let mdp = TabularMdp::deterministic(
            vec!["s0".into(), "s1".into()],
            vec!["a".into()],
            q("1/2"),
            vec![1, 1],
            None,
        );
        let r = vec![q("1"), q("2")];
        let pol = Policy::deterministic(1, &[0, 0]);
        assert_eq!(
            policy_evaluation(&mdp, &r, &pol).unwrap(),
            vec![q("3"), q("4")]
        );
    }

    #[test]
    fn value_iteration_matches_policy_evaluation_of_the_greedy_policy() {
        let mdp = TabularMdp::deterministic(
            vec!["s0".into(), "s1".into()],
            vec!["stay".into(), "go".into()],
            0.9,
            vec![0, 1, 1, 0],
            None,
        );
        let r = vec![0.0, 1.0, 2.0, 0.0];
        let (qv, c) = value_iteration(&mdp, &r, 1e-12, 10_000);
        assert_eq!(c.status, Status::Converged);
        let greedy = policy_from(&qv, 2, 2, PolicyForm::Greedy).unwrap();
        let qe = policy_evaluation(&mdp, &r, &greedy).unwrap();
        for (a, b) in qv.iter().zip(&qe) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn value_iteration_reports_its_budget() {
        let mdp =
            TabularMdp::deterministic(vec!["s".into()], vec!["a".into()], 0.99, vec![0], None);
        let (_, c) = value_iteration(&mdp, &[1.0], 1e-12, 5);
        assert_eq!(c.status, Status::MaxIterations);
        assert_eq!(c.iterations, 5);
    }

    #[test]
    fn policy_forms() {
        let f = vec![1.0, 1.0, 0.0, 3.0, -1.0, 0.5];
        let g = policy_from(&f, 2, 3, PolicyForm::Greedy).unwrap();
        assert_eq!(g.probs, vec![0.5, 0.5, 0.0, 1.0, 0.0, 0.0]);
        let s = policy_from(&f, 2, 3, PolicyForm::Softmax { temperature: 1.0 }).unwrap();
        let z = 2.0 * 1f64.exp() + 1.0;
        assert!((s.probs[0] - 1f64.exp() / z).abs() < 1e-15);
        let e = policy_from(&f, 2, 3, PolicyForm::Proportional)
            .unwrap_err()
            .to_string();
        assert!(e.contains("undefined at state 1"), "{e}");
        let p = policy_from(&[1.0, 3.0], 1, 2, PolicyForm::Proportional).unwrap();
        assert_eq!(p.probs, vec![0.25, 0.75]);
        assert!(policy_from(&f, 2, 3, PolicyForm::Softmax { temperature: 0.0 }).is_err());
    }
}
