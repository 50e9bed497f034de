//! [features `sim`, `deep`] Evaluation episodes of an agent's deterministic policy, plain or
//! under a perturbation or an observation attack (`luc eval`, `luc bench`, the periodic
//! evaluations of `luc train`).

#[cfg(feature = "sim")]
use super::agent::step_seed;
use super::policy::PolicyCritic;
#[cfg(feature = "sim")]
use crate::data;
#[cfg(feature = "sim")]
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
#[cfg(feature = "sim")]
use tch::{Device, Kind, Tensor};

/// Evaluation results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub returns: Vec<f64>,
    pub lengths: Vec<usize>,
    /// Whether episode k ended by the environment terminating (hopper, walker2d: the robot left
    /// its healthy range, i.e. fell) rather than at the time limit. Empty in files written before
    /// it was recorded.
    #[serde(default)]
    pub terminated: Vec<bool>,
    /// D4RL normalised scores of the returns.
    pub normalized: Vec<f64>,
    pub mean_return: f64,
    pub mean_normalized: f64,
    pub std_normalized: f64,
}

/// Episodes per evaluation of a policy (per condition in `luc bench`) unless told otherwise.
pub const EPISODES: usize = 10;

/// Runs `episodes` episodes with the deterministic policy `tanh(mean)` (clipped to the action
/// bounds by the environment), all episodes in lockstep so that the actor runs once per step on
/// the live episodes; episode `k` resets with `seeds(k)`.
#[cfg(feature = "sim")]
pub fn evaluate(
    policy: &dyn PolicyCritic,
    episodes: usize,
    seeds: impl Fn(u64) -> u64,
) -> Result<Evaluation> {
    evaluate_under(policy, episodes, seeds, &Conditions::default())
}

/// The conditions of an evaluation: the paper's robustness experiments.
#[cfg(feature = "sim")]
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Conditions {
    /// Table 5: uniform noise of this scale added to (qpos, qvel) every this many steps
    /// ([`crate::sim::Perturbed`]), the noise of episode k seeded by `perturb_seed + k`.
    pub perturbation: Option<(f64, usize)>,
    pub perturb_seed: u64,
    /// RORL's observation attack ([`super::attack::Attack`]) with its ε, seeded by `attack_seed`.
    pub attack: Option<(super::attack::Attack, f64)>,
    pub attack_seed: u64,
}

/// [`evaluate`] under `cond`: the environment (and the reward) see the true state; the actor sees
/// the attacked observation.
#[cfg(feature = "sim")]
pub fn evaluate_under(
    policy: &dyn PolicyCritic,
    episodes: usize,
    seeds: impl Fn(u64) -> u64,
    cond: &Conditions,
) -> Result<Evaluation> {
    let spec = policy.spec();
    let dims = (spec.obs_dim as i64, spec.act_dim as i64);
    rollouts(
        &spec.env,
        dims,
        spec.device,
        episodes,
        seeds,
        cond,
        |x, idx, t| {
            let mut x = x.shallow_clone();
            if let Some((attack, eps)) = cond.attack {
                let seeds: Vec<u64> = idx
                    .iter()
                    .map(|&k| step_seed(step_seed(cond.attack_seed, k as u64), t))
                    .collect();
                x = super::attack::attacked(policy, &x, attack, eps, &seeds)?;
            }
            policy.act(&x)
        },
    )
}

/// The evaluation loop of [`evaluate_under`] for any deterministic actor: `act(x, live, t)` maps
/// the live episodes' observations `x` `[live.len(), obs_dim]` at step `t` (0-based) to their
/// actions; `cond`'s perturbation is applied here, its attack is `act`'s to apply.
#[cfg(feature = "sim")]
pub(crate) fn rollouts(
    env: &str,
    (d, a): (i64, i64),
    device: Device,
    episodes: usize,
    seeds: impl Fn(u64) -> u64,
    cond: &Conditions,
    act: impl Fn(&Tensor, &[usize], u64) -> Result<Tensor>,
) -> Result<Evaluation> {
    use crate::sim::{Env, Kind as EnvKind, Perturbed};
    let kind =
        EnvKind::parse(env).ok_or_else(|| Error::Usage(format!("{env}: not an environment")))?;
    // No perturbation: a scale of 0 that never fires (the steps are the environment's own).
    let (scale, interval) = cond.perturbation.unwrap_or((0.0, usize::MAX));
    let mut envs = (0..episodes)
        .map(|k| {
            Perturbed::new(
                Env::new(kind)?,
                scale,
                interval,
                cond.perturb_seed.wrapping_add(k as u64),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let mut obs: Vec<Vec<f64>> = envs
        .iter_mut()
        .enumerate()
        .map(|(k, e)| e.reset(seeds(k as u64)))
        .collect();
    let mut live: Vec<bool> = vec![true; episodes];
    let mut returns = vec![0.0; episodes];
    let mut lengths = vec![0usize; episodes];
    let mut terminated = vec![false; episodes];
    let mut t = 0u64;
    while live.iter().any(|&l| l) {
        let idx: Vec<usize> = (0..episodes).filter(|&k| live[k]).collect();
        let flat: Vec<f32> = idx
            .iter()
            .flat_map(|&k| obs[k].iter().map(|&x| x as f32))
            .collect();
        let x = Tensor::from_slice(&flat)
            .view([idx.len() as i64, d])
            .to_device(device);
        let acts = act(&x, &idx, t)?;
        t += 1;
        let acts = acts.to_device(Device::Cpu).to_kind(Kind::Double);
        let acts = Vec::<f64>::try_from(acts.view(-1))
            .map_err(|e| Error::Unsupported(format!("reading actions: {e}")))?;
        let a = a as usize;
        for (j, &k) in idx.iter().enumerate() {
            let st = envs[k].step(&acts[j * a..(j + 1) * a])?;
            returns[k] += st.reward;
            lengths[k] += 1;
            terminated[k] = st.terminated;
            if st.terminated || st.truncated {
                live[k] = false;
            }
            obs[k] = st.obs;
        }
    }
    let normalized: Vec<f64> = returns
        .iter()
        .map(|&r| data::normalized_score(env, r).unwrap_or(f64::NAN))
        .collect();
    let n = episodes.max(1) as f64;
    let mean_normalized = normalized.iter().sum::<f64>() / n;
    let var = normalized
        .iter()
        .map(|x| (x - mean_normalized).powi(2))
        .sum::<f64>()
        / n;
    Ok(Evaluation {
        mean_return: returns.iter().sum::<f64>() / n,
        returns,
        lengths,
        terminated,
        normalized,
        mean_normalized,
        std_normalized: var.sqrt(),
    })
}
