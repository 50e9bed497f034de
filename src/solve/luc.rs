//! Offline value estimation on a tabular dataset: the LUC estimation of the paper's Eq. 5–8 and
//! the one-step-pessimistic baseline it is compared with, sharing everything but the penalty.
//!
//! Both iterate, from `f_0 = f₀` everywhere (`f0`, default 0), with `π_k` read off `f_k` by a
//! [`PolicyForm`] ("π ∝ f"):
//!
//! * at pairs `(s,a)` in D, a penalised empirical backup
//!   `f_{k+1}(s,a) = r̂(s,a) + γ E_{s'~P̂} E_{a'~π_k} f_k(s',a') − β̂ · pen_k(s,a)`, where
//!   - baseline (PBRL-style lower confidence bound): `pen(s,a) = ζ(s,a)`;
//!   - LUC, Eq. 8 (the ensemble form, the default):
//!     `pen(s,a) = E_{s'~P̂} E_{a'~π}[(1−β) ζ(s,a) + β γ ζ(s',a')] = (1−β) ζ(s,a) + β γ E_{s'} ζ(s',π)`;
//!   - LUC, Eq. 5: `pen(s,a) = E_{s'~P̂} E_{a'~π}[ζ(s,π) + β (ζ(s',a') − ζ(s,a))]
//!     = ζ(s,π) + β (E_{s'} ζ(s',π) − ζ(s,a))`.
//!
//!   Eq. 6 as printed only subtracts (`f ← f − β̂ E L`); the evident intent, implemented here, is
//!   the penalised Bellman backup (the paper, Sec. 4.2, Eq. 6 and the text around it);
//! * at pairs not in D, one of two readings ([`Unlogged`]):
//!   - `floor` (the default): at the pairs the policy takes (`π_k(a|s) > 0`), PBRL's OOD penalty
//!     `f_{k+1}(s,a) = max(f_k(s,a) − β_ood ζ(s,a), floor)`, the floor being a lower bound of
//!     every penalised return, `(min(0, min r̂) − β̂(1+β) max ζ)/(1−γ)` by default; other pairs
//!     keep their value;
//!   - `frozen`: the paper's model-free algorithm (Eq. 6 and Eq. 10 update only tuples sampled
//!     from D; Algorithm 1): a pair not in D is never updated and keeps `f₀` forever.
//!
//! The iteration stops when `‖f_{k+1} − f_k‖_∞ ≤ tolerance`, or after `max_iterations` (reported as
//! not converged: the softmax policy operator is not a contraction in general), or when a value
//! is not finite. ζ is a fixed table (from a fixture, the bootstrapped ensemble, or the elliptical
//! bonus), computed before the iteration.

use super::{Convergence, PolicyForm, Status, policy_from};
use crate::error::{Error, Result};
use crate::fixture::AnyInstance;
use crate::mdp::{EmpiricalModel, Instance, Policy, Sample, zeta_pi};
use crate::num::Scalar;
use serde::{Deserialize, Serialize};

/// Which value estimation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// LUC: the penalty of Eq. 8 (or Eq. 5, see [`LucPenalty`]).
    #[default]
    Luc,
    /// The one-step-pessimistic baseline: `f ← T̂f − β̂ ζ` on D.
    Baseline,
}

/// Which of the paper's two forms of the LUC penalty.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LucPenalty {
    /// Eq. 8: `(1−β) ζ(s,a) + β γ ζ(s',a')`.
    #[default]
    Eq8,
    /// Eq. 5: `E_{â~π(·|s)} ζ(s,â) + β (ζ(s',a') − ζ(s,a))`.
    Eq5,
}

/// What the estimation does at pairs `(s,a)` not in D (`N(s,a) = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Unlogged {
    /// PBRL's OOD penalty at the pairs the current policy takes, down to `ood_floor`.
    #[default]
    Floor,
    /// Never updated: the pair keeps its initial value `f0` (the paper's model-free algorithm,
    /// whose updates, Eq. 6 and Eq. 10, run on tuples of D only).
    Frozen,
}

/// Every hyperparameter of the estimation, with its default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimationConfig {
    pub method: Method,
    /// β̂, the weight of the penalty. Default 1.
    pub beta_hat: f64,
    /// β ∈ [0, 1] inside the LUC penalty (Eq. 5, Eq. 8). Default 0.5.
    pub beta: f64,
    pub penalty: LucPenalty,
    /// β_ood, the OOD penalty at policy actions outside D. Default 1.
    pub beta_ood: f64,
    /// The floor of the OOD penalty; default (`null`) `(min(0, min r̂) − β̂(1+β) max ζ)/(1−γ)`, a
    /// lower bound of every penalised return (PBRL's clip is `0`).
    pub ood_floor: Option<f64>,
    /// What happens at pairs not in D: `floor` (default) or `frozen`.
    pub unlogged: Unlogged,
    /// `f₀`, the initial value of every pair (and, with `frozen`, the value of every pair not in
    /// D). Default 0.
    pub f0: f64,
    /// π ∝ f: softmax with temperature τ (default τ = 0.1), greedy, or proportional.
    pub policy: PolicyForm,
    /// Default 1e-10.
    pub tolerance: f64,
    /// Default 10 000.
    pub max_iterations: usize,
}

impl Default for EstimationConfig {
    fn default() -> Self {
        EstimationConfig {
            method: Method::Luc,
            beta_hat: 1.0,
            beta: 0.5,
            penalty: LucPenalty::Eq8,
            beta_ood: 1.0,
            ood_floor: None,
            unlogged: Unlogged::Floor,
            f0: 0.0,
            policy: PolicyForm::default(),
            tolerance: 1e-10,
            max_iterations: 10_000,
        }
    }
}

impl EstimationConfig {
    /// The same configuration for the baseline (everything else unchanged).
    pub fn baseline(&self) -> Self {
        EstimationConfig {
            method: Method::Baseline,
            ..self.clone()
        }
    }

    fn validate(&self) -> Result<()> {
        let finite_nonneg = |v: f64, name: &str| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::Usage(format!("{name}: {v} must be finite and ≥ 0")))
            }
        };
        finite_nonneg(self.beta_hat, "beta_hat")?;
        finite_nonneg(self.beta_ood, "beta_ood")?;
        finite_nonneg(self.tolerance, "tolerance")?;
        if !(0.0..=1.0).contains(&self.beta) {
            return Err(Error::Usage(format!(
                "beta: {} is outside [0, 1]",
                self.beta
            )));
        }
        if let Some(f) = self.ood_floor
            && !f.is_finite()
        {
            return Err(Error::Usage(format!("ood_floor: {f} must be finite")));
        }
        if !self.f0.is_finite() {
            return Err(Error::Usage(format!("f0: {} must be finite", self.f0)));
        }
        if self.max_iterations == 0 {
            return Err(Error::Usage("max_iterations: must be at least 1".into()));
        }
        Ok(())
    }
}

/// The estimate, its policy and how the iteration ended.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    /// `f(s,a)`, pair-major.
    pub f: Vec<f64>,
    /// The policy read off `f` (`None` when it is undefined).
    #[serde(skip)]
    pub policy: Option<Policy<f64>>,
    pub convergence: Convergence,
}

/// The default floor of the OOD penalty: a lower bound of every penalised return,
/// `(min(0, min r̂) − β̂ (1+β) max ζ)/(1−γ)` (every `pen(s,a)` is at most `(1+β) max ζ`), so that an
/// action outside D is never valued above the data's worst penalised value. (PBRL clips at 0,
/// `ood_floor: 0`, which is optimistic once the penalty exceeds the reward.)
fn default_floor(
    model: &EmpiricalModel<f64>,
    zeta: &[f64],
    gamma: f64,
    cfg: &EstimationConfig,
) -> f64 {
    let rmin = (0..model.count.len())
        .filter(|&k| model.count[k] > 0)
        .map(|k| model.reward[k])
        .fold(0.0, f64::min);
    let zmax = zeta.iter().copied().fold(0.0, f64::max);
    (rmin - cfg.beta_hat * (1.0 + cfg.beta) * zmax) / (1.0 - gamma)
}

/// The penalty `pen(s,a)` of the table in the module docs, from `ζ(s,a)`, `ζ(s,π)` and
/// `E_{s'~P̂(·|s,a)} ζ(s',π)`; generic so that its identities can be checked in exact arithmetic.
pub fn penalty<S: Scalar>(
    method: Method,
    form: LucPenalty,
    beta: &S,
    gamma: &S,
    zeta_sa: &S,
    zeta_pi_s: &S,
    next_zeta_pi: &S,
) -> S {
    match (method, form) {
        (Method::Baseline, _) => zeta_sa.clone(),
        (Method::Luc, LucPenalty::Eq8) => {
            (S::one() - beta.clone()) * zeta_sa.clone()
                + beta.clone() * gamma.clone() * next_zeta_pi.clone()
        }
        (Method::Luc, LucPenalty::Eq5) => {
            zeta_pi_s.clone() + beta.clone() * (next_zeta_pi.clone() - zeta_sa.clone())
        }
    }
}

fn uniform(n: usize, m: usize) -> Policy<f64> {
    Policy {
        n_actions: m,
        probs: vec![1.0 / m as f64; n * m],
    }
}

/// Runs the estimation of `cfg.method` on the dataset with the uncertainty `zeta` (pair-major).
pub fn estimate(
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    data: &[Sample<f64>],
    zeta: &[f64],
    cfg: &EstimationConfig,
) -> Result<Estimate> {
    iterate(n_states, n_actions, gamma, data, zeta, cfg, None)
}

/// The same iteration with the policy held fixed at `policy` (penalised policy evaluation): the
/// fixed point of `f ← T̂^π f − β̂ pen^π` on D, with the OOD penalty at π's actions outside D.
pub fn evaluate(
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    data: &[Sample<f64>],
    zeta: &[f64],
    policy: &Policy<f64>,
    cfg: &EstimationConfig,
) -> Result<Estimate> {
    if policy.n_actions != n_actions || policy.probs.len() != n_states * n_actions {
        return Err(Error::Usage(format!(
            "the policy is for {} pairs, expected {n_states} × {n_actions}",
            policy.probs.len()
        )));
    }
    iterate(n_states, n_actions, gamma, data, zeta, cfg, Some(policy))
}

fn iterate(
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    data: &[Sample<f64>],
    zeta: &[f64],
    cfg: &EstimationConfig,
    fixed: Option<&Policy<f64>>,
) -> Result<Estimate> {
    cfg.validate()?;
    let (n, m) = (n_states, n_actions);
    if zeta.len() != n * m {
        return Err(Error::Usage(format!(
            "ζ has {} entries, expected {n} × {m}",
            zeta.len()
        )));
    }
    if let Some(k) = zeta.iter().position(|z| !(z.is_finite() && *z >= 0.0)) {
        return Err(Error::Usage(format!(
            "ζ({}, {}) = {} must be finite and ≥ 0",
            k / m,
            k % m,
            zeta[k]
        )));
    }
    if !(0.0..1.0).contains(&gamma) {
        return Err(Error::Usage(format!("γ = {gamma} is outside [0, 1)")));
    }
    let model = EmpiricalModel::new(n, m, data);
    let floor = cfg
        .ood_floor
        .unwrap_or_else(|| default_floor(&model, zeta, gamma, cfg));
    let mut f = vec![cfg.f0; n * m];
    let mut next = vec![0.0; n * m];
    let mut v = vec![0.0; n];
    let mut residual = f64::INFINITY;
    let undefined = |f: Vec<f64>, it: usize, residual: f64, e: Error| Estimate {
        f,
        policy: None,
        convergence: Convergence {
            status: Status::Undefined,
            iterations: it,
            residual,
            reason: Some(e.to_string()),
        },
    };
    for it in 1..=cfg.max_iterations {
        // π_0 is uniform for every form: f_0 is the constant f₀, which every form maps to the
        // uniform policy ("π ∝ f" is undefined at a constant ≤ 0; uniform by convention there).
        let pi = match if let Some(p) = fixed {
            Ok(p.clone())
        } else if it == 1 {
            Ok(uniform(n, m))
        } else {
            policy_from(&f, n, m, cfg.policy)
        } {
            Ok(p) => p,
            Err(e @ Error::Usage(_)) => return Err(e),
            Err(e) => return Ok(undefined(f, it - 1, residual, e)),
        };
        let zpi = zeta_pi(&pi, zeta, n);
        for s in 0..n {
            v[s] = (0..m).map(|a| pi.prob(s, a) * f[s * m + a]).sum();
        }
        for s in 0..n {
            for a in 0..m {
                let k = s * m + a;
                next[k] = if model.count[k] > 0 {
                    let backup = model.reward[k] + gamma * model.expect(k, &v);
                    let pen = penalty(
                        cfg.method,
                        cfg.penalty,
                        &cfg.beta,
                        &gamma,
                        &zeta[k],
                        &zpi[s],
                        &model.expect(k, &zpi),
                    );
                    backup - cfg.beta_hat * pen
                } else if cfg.unlogged == Unlogged::Floor && *pi.prob(s, a) > 0.0 {
                    (f[k] - cfg.beta_ood * zeta[k]).max(floor.min(f[k]))
                } else {
                    // Not taken (floor), or never updated (frozen: still f₀).
                    f[k]
                };
            }
        }
        residual = next
            .iter()
            .zip(&f)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        std::mem::swap(&mut f, &mut next);
        if !residual.is_finite() {
            return Ok(Estimate {
                f,
                policy: None,
                convergence: Convergence {
                    status: Status::Diverged,
                    iterations: it,
                    residual,
                    reason: Some("a value became infinite or NaN".into()),
                },
            });
        }
        if residual <= cfg.tolerance {
            let last = match fixed {
                Some(p) => Ok(p.clone()),
                None => policy_from(&f, n, m, cfg.policy),
            };
            return Ok(match last {
                Ok(p) => Estimate {
                    f,
                    policy: Some(p),
                    convergence: Convergence {
                        status: Status::Converged,
                        iterations: it,
                        residual,
                        reason: None,
                    },
                },
                Err(e) => undefined(f, it, residual, e),
            });
        }
    }
    let policy = match fixed {
        Some(p) => Some(p.clone()),
        None => policy_from(&f, n, m, cfg.policy).ok(),
    };
    Ok(Estimate {
        f,
        policy,
        convergence: Convergence {
            status: Status::MaxIterations,
            iterations: cfg.max_iterations,
            residual,
            reason: None,
        },
    })
}

/// Runs the estimation of `cfg` on a fixture's MDP, dataset and ζ (in f64).
pub fn estimate_instance<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
) -> Result<Estimate> {
    let f64_inst = inst.to_f64();
    estimate(
        inst.mdp.n_states,
        inst.mdp.n_actions,
        f64_inst.mdp.gamma,
        &f64_inst.dataset,
        &f64_inst.zeta,
        cfg,
    )
}

/// The error for an estimation that ended without a converged policy: its status, sweeps and
/// residual (and the reason, when the policy is undefined).
pub fn not_converged(name: &str, est: &Estimate, cfg: &EstimationConfig) -> Error {
    let c = &est.convergence;
    Error::Unsupported(format!(
        "{name}: the estimation did not converge: {:?} after {} sweeps, residual {:.3e} (tolerance {:.1e}){}: no policy",
        c.status,
        c.iterations,
        c.residual,
        cfg.tolerance,
        c.reason
            .as_ref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default()
    ))
}

/// Runs the estimation on a fixture's MDP, dataset and ζ and returns the fixture with its policy
/// replaced by the induced one (and a description saying so), ready for `luc check`; an
/// estimation that did not converge is an error ([`not_converged`]), never a policy. A greedy
/// policy keeps the fixture's arithmetic (its probabilities are exactly `1/k` over the `k` tied
/// maximisers, so an exact fixture stays exact); a softmax or proportional policy makes it an f64
/// instance.
pub fn induced_instance<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
) -> Result<(Estimate, AnyInstance)> {
    let est = estimate_instance(inst, cfg)?;
    let induced = induce(inst, cfg, &est)?;
    Ok((est, induced))
}

/// The fixture with its policy replaced by a converged estimate's (see [`induced_instance`]).
pub fn induce<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
    est: &Estimate,
) -> Result<AnyInstance> {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let (Some(pi), Status::Converged) = (&est.policy, est.convergence.status) else {
        return Err(not_converged(&inst.name, est, cfg));
    };
    let method = match cfg.method {
        Method::Luc => "LUC",
        Method::Baseline => "baseline",
    };
    // The unlogged reading and f₀ are named only when they are not the defaults, so that the
    // default description is unchanged.
    let unlogged = if cfg.unlogged == Unlogged::Floor && cfg.f0 == 0.0 {
        String::new()
    } else {
        format!(", unlogged {:?}, f₀ = {}", cfg.unlogged, cfg.f0)
    };
    let describe = |d: &str| {
        format!(
            "{d} [Policy induced by the {method} estimation ({:?} after {} sweeps, residual {:.1e}); \
             β̂ = {}, β = {}, penalty {:?}, policy {:?}{unlogged}.]",
            est.convergence.status,
            est.convergence.iterations,
            est.convergence.residual,
            cfg.beta_hat,
            cfg.beta,
            cfg.penalty,
            cfg.policy
        )
    };
    Ok(if cfg.policy == PolicyForm::Greedy {
        let mut i = inst.clone();
        for s in 0..n {
            let k = (0..m).filter(|&a| pi.in_support(s, a)).count() as u64;
            for a in 0..m {
                i.policy.probs[s * m + a] = if pi.in_support(s, a) {
                    S::one() / S::from_u64(k)
                } else {
                    S::zero()
                };
            }
        }
        i.description = describe(&i.description);
        AnyInstance::from_instance(i)
    } else {
        let mut i = inst.to_f64();
        i.policy = pi.clone();
        i.description = describe(&i.description);
        AnyInstance::Float(i)
    })
}

/// The error for an estimation that did not converge ([`not_converged`]), with, for a greedy
/// policy on an MDP small enough to enumerate (`|A|^|S| ≤ 2¹⁶`), whether any deterministic policy
/// can be a fixed point of the greedy step at all ([`greedy_fixed_points`]).
pub fn explain_not_converged<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
    est: &Estimate,
) -> Result<Error> {
    let mut msg = not_converged(&inst.name, est, cfg).to_string();
    if cfg.policy == PolicyForm::Greedy {
        let fp = greedy_fixed_points(inst, cfg, 1 << 16)?;
        if fp.enumerated {
            let names = |pi: &Vec<usize>| {
                pi.iter()
                    .enumerate()
                    .map(|(s, &a)| {
                        format!("{} ↦ {}", inst.mdp.state_names[s], inst.mdp.action_names[a])
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            msg += &match fp.fixed_points.as_slice() {
                [] => format!(
                    "; no deterministic policy can be a fixed point of the greedy step (all {} checked: \
                     the penalised evaluation of each is maximised elsewhere, even with every pair outside D \
                     it does not take at the least value the iteration can leave there), so the greedy \
                     iteration has no deterministic policy to converge to",
                    fp.policies_checked
                ),
                fps => format!(
                    "; {} of the {} deterministic policies can be fixed points of the greedy step (first: {})",
                    fps.len(),
                    fp.policies_checked,
                    names(&fps[0])
                ),
            };
        }
    }
    Ok(Error::Unsupported(msg))
}

/// Which deterministic policies are fixed points of the greedy estimation.
#[derive(Clone, Debug, Serialize)]
pub struct GreedyFixedPoints {
    /// Every deterministic policy was tried (`false`: `|A|^|S|` is past the limit; nothing is
    /// decided).
    pub enumerated: bool,
    pub policies_checked: usize,
    /// The deterministic policies π (an action per state) that can be fixed points: π strictly
    /// maximises its penalised evaluation `f_π` at every state once every pair outside D that π
    /// does not take is given the least value the iteration can leave there (`min(f₀, floor)`
    /// under `floor`, `f₀` under `frozen`). Only these can be limits of the greedy iteration.
    pub fixed_points: Vec<Vec<usize>>,
}

/// Decides, by enumeration when `|A|^|S| ≤ limit`, which deterministic policies can be fixed
/// points of the greedy estimation of `cfg` (policy evaluation with [`evaluate`], then the greedy
/// step). A pair outside D that π does not take keeps whatever value the iteration left it at,
/// somewhere between `min(f₀, floor)` and `f₀`; it is given the least of these, the most
/// favourable to π, so that "none can be" is sound: a greedy iteration that does not converge on
/// such an instance has no deterministic policy to converge to, a finding about the instance.
pub fn greedy_fixed_points<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
    limit: usize,
) -> Result<GreedyFixedPoints> {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let total = (0..n).try_fold(1usize, |acc, _| acc.checked_mul(m).filter(|&t| t <= limit));
    let Some(total) = total else {
        return Ok(GreedyFixedPoints {
            enumerated: false,
            policies_checked: 0,
            fixed_points: Vec::new(),
        });
    };
    let f64_inst = inst.to_f64();
    let model = EmpiricalModel::new(n, m, &f64_inst.dataset);
    // The least value the iteration can leave at a pair outside D.
    let lowest = match cfg.unlogged {
        Unlogged::Frozen => cfg.f0,
        Unlogged::Floor => {
            let floor = cfg
                .ood_floor
                .unwrap_or_else(|| default_floor(&model, &f64_inst.zeta, f64_inst.mdp.gamma, cfg));
            cfg.f0.min(floor)
        }
    };
    let mut fixed_points = Vec::new();
    let mut actions = vec![0usize; n];
    for _ in 0..total {
        let pi = Policy::deterministic(m, &actions);
        let e = evaluate(
            n,
            m,
            f64_inst.mdp.gamma,
            &f64_inst.dataset,
            &f64_inst.zeta,
            &pi,
            cfg,
        )?;
        if e.convergence.status == Status::Converged {
            let mut f = e.f;
            for k in 0..n * m {
                if model.count[k] == 0 && !pi.in_support(k / m, k % m) {
                    f[k] = lowest;
                }
            }
            if policy_from(&f, n, m, PolicyForm::Greedy)?.probs == pi.probs {
                fixed_points.push(actions.clone());
            }
        }
        // The next policy in mixed-radix order.
        for a in actions.iter_mut() {
            *a += 1;
            if *a < m {
                break;
            }
            *a = 0;
        }
    }
    Ok(GreedyFixedPoints {
        enumerated: true,
        policies_checked: total,
        fixed_points,
    })
}

/// The fixed point of the penalised policy evaluation of [`evaluate`] at β̂ = `beta_hat` for a
/// fixed policy, solved as one linear system in the instance's arithmetic (exact for rationals,
/// with [`linear_solve`](crate::num::linear_solve)) instead of iterated:
///
/// * at a pair of D: `f(s,a) = r̂(s,a) + γ E_{s'~P̂} E_{a'~π} f(s',a') − β̂ pen(s,a)`;
/// * at a pair not in D, the value the iteration from `f₀` reaches and keeps: `frozen`, `f₀`;
///   `floor`, `min(f₀, floor)` if π takes the pair and `β_ood ζ(s,a) > 0` (it is pushed down by
///   `β_ood ζ` a sweep until the floor), else `f₀`.
///
/// `cfg`'s f64 hyperparameters are read as the dyadic rationals they are. `None` when the
/// system is singular (it is not for γ < 1).
pub fn evaluate_exact<S: Scalar>(
    inst: &Instance<S>,
    policy: &Policy<S>,
    cfg: &EstimationConfig,
    beta_hat: &S,
) -> Result<Option<Vec<S>>> {
    cfg.validate()?;
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    if policy.n_actions != m || policy.probs.len() != n * m {
        return Err(Error::Usage(format!(
            "the policy is for {} pairs, expected {n} × {m}",
            policy.probs.len()
        )));
    }
    let x = |v: f64| S::from_num(&crate::num::Num::Float(v));
    let gamma = inst.mdp.gamma.clone();
    let beta = x(cfg.beta);
    let model = EmpiricalModel::new(n, m, &inst.dataset);
    let floor = match cfg.ood_floor {
        Some(v) => x(v),
        None => {
            let mut rmin = S::zero();
            for k in (0..n * m).filter(|&k| model.count[k] > 0) {
                let r = model.reward[k].clone();
                if r < rmin {
                    rmin = r;
                }
            }
            let zmax = inst.zeta.iter().cloned().fold(S::zero(), S::max_of);
            (rmin - beta_hat.clone() * (S::one() + beta.clone()) * zmax)
                / (S::one() - gamma.clone())
        }
    };
    let f0 = x(cfg.f0);
    let zpi = zeta_pi(policy, &inst.zeta, n);
    let mut a_mat = vec![vec![S::zero(); n * m]; n * m];
    let mut b = vec![S::zero(); n * m];
    for s in 0..n {
        for a in 0..m {
            let k = s * m + a;
            a_mat[k][k] = S::one();
            if model.count[k] > 0 {
                for &(t, c) in &model.next[k] {
                    let p = S::from_u64(c) / S::from_u64(model.count[k]);
                    for a2 in policy.support(t) {
                        let j = t * m + a2;
                        a_mat[k][j] = a_mat[k][j].clone()
                            - gamma.clone() * p.clone() * policy.prob(t, a2).clone();
                    }
                }
                let pen = penalty(
                    cfg.method,
                    cfg.penalty,
                    &beta,
                    &gamma,
                    &inst.zeta[k],
                    &zpi[s],
                    &model.expect(k, &zpi),
                );
                b[k] = model.reward[k].clone() - beta_hat.clone() * pen;
            } else {
                let pushed = cfg.unlogged == Unlogged::Floor
                    && policy.in_support(s, a)
                    && x(cfg.beta_ood) * inst.zeta[k].clone() > S::zero();
                b[k] = if pushed && floor < f0 {
                    floor.clone()
                } else {
                    f0.clone()
                };
            }
        }
    }
    Ok(crate::num::linear_solve(a_mat, b))
}

/// Where one deterministic policy is a strict greedy fixed point, as a function of β̂ ≥ 0 (the
/// other hyperparameters of the configuration fixed).
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct FixedPointInterval<S: Scalar> {
    /// An action per state.
    pub policy: Vec<usize>,
    /// One per state and alternative action: the greedy preference of π over it.
    pub margins: Vec<Margin<S>>,
    /// The β̂ ≥ 0 at which every margin is positive (π is the strict argmax of `f_π` at every
    /// state); `None` when there are none.
    pub interval: Option<BetaHatInterval<S>>,
}

/// `f_π(s,π(s)) − f_π(s,a) = at_zero + β̂ · slope`, exact; `root` is where it is 0 (`None` when
/// the slope is 0).
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Margin<S: Scalar> {
    pub state: usize,
    /// The alternative `a ≠ π(s)`.
    pub action: usize,
    #[serde(serialize_with = "crate::num::ser")]
    pub at_zero: S,
    #[serde(serialize_with = "crate::num::ser")]
    pub slope: S,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub root: Option<S>,
}

impl<S: Scalar> FixedPointInterval<S> {
    /// The margin of π at `state` over `action`.
    pub fn margin(&self, state: usize, action: usize) -> Option<&Margin<S>> {
        self.margins
            .iter()
            .find(|x| x.state == state && x.action == action)
    }
}

/// An interval of β̂ (see [`FixedPointInterval`]).
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct BetaHatInterval<S: Scalar> {
    #[serde(serialize_with = "crate::num::ser")]
    pub lo: S,
    pub lo_included: bool,
    #[serde(serialize_with = "crate::num::ser_opt")]
    pub hi: Option<S>,
}

/// For every deterministic policy π (`|A|^|S| ≤ limit`), the β̂ ≥ 0 at which π is a strict
/// greedy fixed point of the estimation of `cfg`: `f_π(s,π(s)) > f_π(s,a)` for every state and
/// `a ≠ π(s)`, with `f_π` the penalised evaluation of [`evaluate_exact`].
///
/// `f_π` is affine in β̂: the backup's right-hand side `r̂ − β̂ pen` is, and so is the value at a
/// pair not in D whenever it is `f₀`, a given `ood_floor`, or the default floor (affine in β̂)
/// for every β̂ ≥ 0, i.e. when `frozen`, `ood_floor` is given, `β_ood = 0`, or
/// `f₀ ≥ min(0, min r̂)/(1−γ)` (the default floor at β̂ = 0, the largest it gets). Otherwise
/// `min(f₀, floor)` has a kink and this is refused. So each difference `f_π(s,π(s)) − f_π(s,a)`
/// is affine, found exactly from the evaluations at β̂ = 0 and β̂ = 1 (checked against β̂ = 2),
/// and each inequality gives a half-line with an exact end, `−d(0)/(d(1) − d(0))`.
///
/// With `floor`, a pair not in D that π does not take is valued at `f₀` here (as
/// [`greedy_fixed_points`] does); the iteration may have pushed it lower while an earlier
/// policy took it, so a policy can be a limit of the iteration outside its interval (never the
/// other way round at the pairs of D). With `frozen` that history does not exist.
pub fn greedy_fixed_point_intervals<S: Scalar>(
    inst: &Instance<S>,
    cfg: &EstimationConfig,
    limit: usize,
) -> Result<Vec<FixedPointInterval<S>>> {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let gamma = inst.mdp.gamma.as_f64();
    // r̂ in f64 from the rewards rounded to f64, as the iteration reads them.
    let model = EmpiricalModel::new(n, m, &inst.to_f64().dataset);
    let rmin = (0..n * m)
        .filter(|&k| model.count[k] > 0)
        .map(|k| model.reward[k])
        .fold(0.0, f64::min);
    let affine = cfg.unlogged == Unlogged::Frozen
        || cfg.ood_floor.is_some()
        || cfg.beta_ood == 0.0
        || cfg.f0 >= rmin / (1.0 - gamma);
    if !affine {
        return Err(Error::Unsupported(format!(
            "f₀ = {} is below the default floor at β̂ = 0: the value at the policy's pairs outside D, \
             min(f₀, floor), is not affine in β̂",
            cfg.f0
        )));
    }
    let Some(total) = (0..n).try_fold(1usize, |acc, _| acc.checked_mul(m).filter(|&t| t <= limit))
    else {
        return Err(Error::Unsupported(format!(
            "|A|^|S| = {m}^{n} deterministic policies is past the limit {limit}"
        )));
    };
    let singular = || Error::Unsupported("the penalised evaluation is singular".into());
    let two = S::one() + S::one();
    let mut out = Vec::with_capacity(total);
    let mut actions = vec![0usize; n];
    for _ in 0..total {
        let pi = Policy::<S>::deterministic(m, &actions);
        let f_at =
            |bh: &S| -> Result<Vec<S>> { evaluate_exact(inst, &pi, cfg, bh)?.ok_or_else(singular) };
        let f0 = f_at(&S::zero())?;
        let f1 = f_at(&S::one())?;
        let f2 = f_at(&two)?;
        let slope: Vec<S> = f1
            .iter()
            .zip(&f0)
            .map(|(a, b)| a.clone() - b.clone())
            .collect();
        for k in 0..n * m {
            let line = f0[k].clone() + two.clone() * slope[k].clone();
            if line.identity_eq(&f2[k], 1e-9) != crate::num::Tri::True {
                return Err(Error::Unsupported(format!(
                    "internal: f_π at pair {k} is not affine in β̂ ({} at β̂ = 2, the line gives {})",
                    f2[k].show(),
                    line.show()
                )));
            }
        }
        let (mut lo, mut lo_included, mut hi): (S, bool, Option<S>) = (S::zero(), true, None);
        let mut empty = false;
        let mut margins = Vec::new();
        for s in 0..n {
            let p = s * m + actions[s];
            for a in (0..m).filter(|&a| a != actions[s]) {
                let k = s * m + a;
                let d0 = f0[p].clone() - f0[k].clone();
                let dd = slope[p].clone() - slope[k].clone();
                let root = if dd == S::zero() {
                    empty |= d0 <= S::zero();
                    None
                } else {
                    let root = -d0.clone() / dd.clone();
                    if dd > S::zero() {
                        // d > 0 ⇔ β̂ > root.
                        if root > lo || (root == lo && lo_included) {
                            lo = root.clone();
                            lo_included = false;
                        }
                    } else if hi.as_ref().is_none_or(|h| root < *h) {
                        // d > 0 ⇔ β̂ < root.
                        hi = Some(root.clone());
                    }
                    Some(root)
                };
                margins.push(Margin {
                    state: s,
                    action: a,
                    at_zero: d0,
                    slope: dd,
                    root,
                });
            }
        }
        if let Some(h) = &hi {
            empty |= *h <= lo;
        }
        out.push(FixedPointInterval {
            policy: actions.clone(),
            margins,
            interval: (!empty).then_some(BetaHatInterval {
                lo,
                lo_included,
                hi,
            }),
        });
        for a in actions.iter_mut() {
            *a += 1;
            if *a < m {
                break;
            }
            *a = 0;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::sample;

    /// One state, one action, reward 1, ζ = z: the fixed points are closed forms.
    #[test]
    fn fixed_points_of_a_single_pair() {
        let data = vec![sample(0, 0, 1.0, 0)];
        let (g, z) = (0.5, 0.2);
        let greedy = EstimationConfig {
            policy: PolicyForm::Greedy,
            ..Default::default()
        };
        // Baseline: f = 1 + γ f − β̂ z  ⇒  f = (1 − z)/(1 − γ).
        let b = estimate(1, 1, g, &data, &[z], &greedy.baseline()).unwrap();
        assert_eq!(b.convergence.status, Status::Converged);
        assert!((b.f[0] - (1.0 - z) / (1.0 - g)).abs() < 1e-9);
        // LUC Eq. 8: pen = (1−β) z + β γ z.
        let l = estimate(1, 1, g, &data, &[z], &greedy).unwrap();
        let pen = 0.5 * z + 0.5 * g * z;
        assert!((l.f[0] - (1.0 - pen) / (1.0 - g)).abs() < 1e-9);
        // LUC Eq. 5: pen = z + β (z − z) = z.
        let e5 = EstimationConfig {
            penalty: LucPenalty::Eq5,
            ..greedy.clone()
        };
        let l5 = estimate(1, 1, g, &data, &[z], &e5).unwrap();
        assert!((l5.f[0] - (1.0 - z) / (1.0 - g)).abs() < 1e-9);
    }

    /// With β̂ = 0 the two methods are the same estimation.
    #[test]
    fn without_penalty_luc_is_the_baseline() {
        let data = vec![
            sample(0, 0, 1.0, 1),
            sample(1, 1, 0.0, 0),
            sample(1, 0, 0.5, 1),
        ];
        let zeta = [0.1, 0.7, 0.3, 0.2];
        let cfg = EstimationConfig {
            beta_hat: 0.0,
            ..Default::default()
        };
        let a = estimate(2, 2, 0.9, &data, &zeta, &cfg).unwrap();
        let b = estimate(2, 2, 0.9, &data, &zeta, &cfg.baseline()).unwrap();
        assert_eq!(a.f, b.f);
    }

    /// An OOD pair the policy takes is pushed down to the floor; one it does not take is kept.
    #[test]
    fn ood_penalty_at_policy_actions() {
        // State 0: action 0 in D (reward 1, self-loop); action 1 never seen.
        let data = vec![sample(0, 0, 1.0, 0)];
        let zeta = [0.0, 1.0];
        let soft = EstimationConfig::default();
        let e = estimate(1, 2, 0.5, &data, &zeta, &soft).unwrap();
        assert_eq!(e.convergence.status, Status::Converged);
        // Default floor: (0 − 1·1.5·1)/(1 − 1/2) = −3.
        assert!((e.f[1] + 3.0).abs() < 1e-12, "{}", e.f[1]);
        let floor = EstimationConfig {
            ood_floor: Some(0.0),
            ..soft
        };
        let e = estimate(1, 2, 0.5, &data, &zeta, &floor).unwrap();
        assert_eq!(e.f[1], 0.0, "PBRL's clip at 0");
        // Greedy: π_0 is uniform, so the OOD action is pushed down once (to −1), then the data
        // action (value 2) is the argmax and the OOD action stays where it is.
        let greedy = EstimationConfig {
            policy: PolicyForm::Greedy,
            ood_floor: Some(-3.0),
            ..Default::default()
        };
        let e = estimate(1, 2, 0.5, &data, &zeta, &greedy).unwrap();
        assert!((e.f[1] + 1.0).abs() < 1e-12, "{}", e.f[1]);
    }

    /// `frozen`: a pair not in D is never updated, whatever the policy does, and keeps `f₀`;
    /// the pairs of D reach the same fixed point from any `f₀`.
    #[test]
    fn frozen_pairs_keep_f0() {
        let data = vec![sample(0, 0, 1.0, 0)];
        let zeta = [0.0, 1.0];
        for f0 in [0.0, -2.5, 7.0] {
            let cfg = EstimationConfig {
                unlogged: Unlogged::Frozen,
                f0,
                ..Default::default()
            };
            let e = estimate(1, 2, 0.5, &data, &zeta, &cfg).unwrap();
            assert_eq!(e.convergence.status, Status::Converged);
            assert_eq!(e.f[1], f0, "the unlogged pair");
            // f(0,0) = 1 + γ E_π f − β̂ pen, with π the greedy-ish softmax over (f(0,0), f0).
            let pi = e.policy.unwrap();
            let v = pi.probs[0] * e.f[0] + pi.probs[1] * f0;
            let zpi = pi.probs[1] * 1.0;
            let pen = 0.5 * 0.0 + 0.5 * 0.5 * zpi;
            assert!(
                (e.f[0] - (1.0 + 0.5 * v - pen)).abs() < 1e-8,
                "{f0}: {:?}",
                e.f
            );
        }
        let bad = EstimationConfig {
            f0: f64::NAN,
            ..Default::default()
        };
        let err = estimate(1, 2, 0.5, &data, &zeta, &bad)
            .unwrap_err()
            .to_string();
        assert!(err.contains("f0"), "{err}");
    }

    /// The exact penalised evaluation is the f64 iteration's fixed point (both readings).
    #[test]
    fn exact_evaluation_matches_the_iteration() {
        use crate::fixture::{AnyInstance, parse};
        let text = crate::examples::get("figure1-offline").unwrap();
        let AnyInstance::Exact(inst) = parse(text, "f", "f").unwrap() else {
            panic!("exact")
        };
        let pi = Policy::<crate::num::Rational>::deterministic(2, &[1, 0, 1, 0]);
        let pf = Policy::<f64>::deterministic(2, &[1, 0, 1, 0]);
        let fi = inst.to_f64();
        for (unlogged, f0) in [(Unlogged::Floor, 0.0), (Unlogged::Frozen, 3.0)] {
            let cfg = EstimationConfig {
                beta_hat: 0.75,
                unlogged,
                f0,
                ..Default::default()
            };
            let bh = crate::num::Rational::new(3.into(), 4.into());
            let exact = evaluate_exact(&inst, &pi, &cfg, &bh).unwrap().unwrap();
            let it = evaluate(4, 2, 0.9, &fi.dataset, &fi.zeta, &pf, &cfg).unwrap();
            assert_eq!(it.convergence.status, Status::Converged);
            for (a, b) in exact.iter().zip(&it.f) {
                assert!((a.as_f64() - b).abs() < 1e-8, "{unlogged:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn budget_and_bad_input_are_reported() {
        let data = vec![sample(0, 0, 1.0, 0)];
        let cfg = EstimationConfig {
            max_iterations: 3,
            ..Default::default()
        };
        let e = estimate(1, 1, 0.99, &data, &[0.0], &cfg).unwrap();
        assert_eq!(e.convergence.status, Status::MaxIterations);
        assert_eq!(e.convergence.iterations, 3);
        assert!(estimate(1, 1, 0.9, &data, &[-1.0], &EstimationConfig::default()).is_err());
        assert!(estimate(1, 1, 0.9, &data, &[0.0, 0.0], &EstimationConfig::default()).is_err());
        let bad = EstimationConfig {
            beta: 2.0,
            ..Default::default()
        };
        assert!(estimate(1, 1, 0.9, &data, &[0.0], &bad).is_err());
    }

    #[test]
    fn proportional_policy_undefined_is_reported_not_a_panic() {
        // Reward −1: f becomes negative, so π ∝ f is undefined.
        let data = vec![sample(0, 0, -1.0, 0), sample(0, 1, -2.0, 0)];
        let cfg = EstimationConfig {
            policy: PolicyForm::Proportional,
            ..Default::default()
        };
        let e = estimate(1, 2, 0.5, &data, &[0.0, 0.0], &cfg).unwrap();
        // π_0 is uniform; after one sweep f = (−1, −2) and π ∝ f is undefined.
        assert_eq!(e.convergence.status, Status::Undefined);
        assert_eq!(e.convergence.iterations, 1);
        assert!(e.convergence.reason.unwrap().contains("state 0"));
    }

    /// `greedy_fixed_points` is a necessary condition: on the Figure-1 problem over a grid of
    /// β̂ and both readings of pairs outside D, every deterministic policy the greedy iteration
    /// converges to is among its candidates.
    #[test]
    fn every_converged_greedy_policy_is_a_fixed_point_candidate() {
        let text = crate::examples::get("figure1-offline").unwrap();
        let inst = match crate::fixture::parse(text, "f1", "f1").unwrap() {
            AnyInstance::Exact(i) => i,
            _ => unreachable!(),
        };
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        let mut converged = 0;
        for unlogged in [Unlogged::Floor, Unlogged::Frozen] {
            for k in 0..=30 {
                let cfg = EstimationConfig {
                    beta_hat: k as f64 * 0.05,
                    beta: 1.0,
                    policy: PolicyForm::Greedy,
                    unlogged,
                    ..Default::default()
                };
                let est = estimate_instance(&inst, &cfg).unwrap();
                let Some(pi) = est
                    .policy
                    .filter(|_| est.convergence.status == Status::Converged)
                else {
                    continue;
                };
                // Deterministic limits only (a tie is not a deterministic policy).
                let acts: Option<Vec<usize>> = (0..n)
                    .map(|s| {
                        let sup: Vec<usize> = (0..m).filter(|&a| pi.in_support(s, a)).collect();
                        (sup.len() == 1).then(|| sup[0])
                    })
                    .collect();
                let Some(acts) = acts else { continue };
                converged += 1;
                let fp = greedy_fixed_points(&inst, &cfg, 1 << 10).unwrap();
                assert!(fp.enumerated);
                assert!(
                    fp.fixed_points.contains(&acts),
                    "{unlogged:?} β̂ = {}: converged to {acts:?}, candidates {:?}",
                    cfg.beta_hat,
                    fp.fixed_points
                );
            }
        }
        assert!(
            converged > 10,
            "only {converged} converged deterministic runs"
        );
    }
}
