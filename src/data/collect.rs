//! [feature `sim`] D4RL-style datasets collected from our environments (`luc dataset collect`).
//!
//! D4RL's generation (D4RL's `collect_data.py`, Farama-Foundation/D4RL@89141a689b03): episodes of at
//! most 1000 steps, one row per step with the observation and simulator state *before* the step,
//! `terminals` only when the environment ends the episode, `timeouts` at the time limit, until
//! `size` rows (the last episode is cut there, with neither flag). `random` uses uniform actions
//! (`action_space.sample()`); the policy-generated kinds need behaviour checkpoints.

use super::D4rlArrays;
use crate::error::{Error, Result};
use crate::sim::{Env, Kind, Step};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The D4RL dataset kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DatasetKind {
    Random,
    Medium,
    MediumReplay,
    Expert,
    MediumExpert,
}

impl DatasetKind {
    pub fn parse(s: &str) -> Option<DatasetKind> {
        Some(match s {
            "random" => DatasetKind::Random,
            "medium" => DatasetKind::Medium,
            "medium-replay" => DatasetKind::MediumReplay,
            "expert" => DatasetKind::Expert,
            "medium-expert" => DatasetKind::MediumExpert,
            _ => return None,
        })
    }
}

/// Rows of a collected dataset unless told otherwise: D4RL's one million.
pub const ROWS: usize = 1_000_000;

/// Collects `size` rows of uniformly random actions (`random`) on environment `env`, seeded:
/// episode `k` resets with seed `seed + k`, actions come from a ChaCha8 stream seeded by `seed`.
/// The policy-generated kinds are collected by `deep::behaviour` from behaviour checkpoints.
pub fn collect(
    env: Kind,
    kind: DatasetKind,
    size: usize,
    seed: u64,
    progress: bool,
) -> Result<D4rlArrays> {
    if kind != DatasetKind::Random {
        return Err(Error::Unsupported(format!(
            "--kind {kind:?}: policy-generated datasets come from behaviour checkpoints, which \
             need a build with --features sim,deep"
        )));
    }
    let e = Env::new(env)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    record(e, size, seed, progress, |e, _, _| {
        Ok(e.uniform_action(&mut rng))
    })
}

/// Rolls `env` out for `size` rows as D4RL's generator does, asking `act(env, obs, row)` for each
/// action: one row per step with the observation and simulator state before the step,
/// `terminals` when the environment ends the episode, `timeouts` at the time limit, episode `k`
/// reset with seed `seed + k`, the last episode cut at `size` rows with neither flag.
pub fn record<F>(
    mut e: Env,
    size: usize,
    seed: u64,
    progress: bool,
    mut act: F,
) -> Result<D4rlArrays>
where
    F: FnMut(&Env, &[f64], usize) -> Result<Vec<f64>>,
{
    if size == 0 {
        return Err(Error::Usage("--size must be at least 1".into()));
    }
    let mut rec = Recorder::new(e.obs_dim(), e.act_dim());
    let bar = if progress {
        indicatif::ProgressBar::new(size as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} rows {elapsed} ({per_sec})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut episode = 0u64;
    let mut obs = e.reset(seed);
    while rec.len() < size {
        let a = act(&e, &obs, rec.len())?;
        let state = e.state();
        let st = e.step(&a)?;
        rec.push(&obs, &a, state, &st);
        bar.inc(1);
        if st.terminated || st.truncated {
            episode += 1;
            obs = e.reset(seed.wrapping_add(episode));
        } else {
            obs = st.obs;
        }
    }
    bar.finish_and_clear();
    Ok(rec.finish())
}

/// Rows recorded as D4RL's generator records them: the observation and the simulator state
/// before the step, the action, the reward, `terminals` when the environment ended the episode,
/// `timeouts` at the time limit (not both), and the step's observation as `next_observations`.
pub struct Recorder {
    d: D4rlArrays,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    nq: usize,
    nv: usize,
}

impl Recorder {
    pub fn new(obs_dim: usize, act_dim: usize) -> Recorder {
        Recorder {
            d: D4rlArrays {
                obs_dim,
                act_dim,
                next_observations: Some(Vec::new()),
                ..Default::default()
            },
            qpos: Vec::new(),
            qvel: Vec::new(),
            nq: 0,
            nv: 0,
        }
    }

    /// One row: `obs` and `state = (qpos, qvel)` before the step, `action`, and the step.
    pub fn push(&mut self, obs: &[f64], action: &[f64], state: (Vec<f64>, Vec<f64>), st: &Step) {
        let d = &mut self.d;
        d.observations.extend(obs.iter().map(|&x| x as f32));
        d.actions.extend(action.iter().map(|&x| x as f32));
        d.rewards.push(st.reward as f32);
        d.terminals.push(st.terminated);
        d.timeouts.push(st.truncated && !st.terminated);
        if let Some(n) = d.next_observations.as_mut() {
            n.extend(st.obs.iter().map(|&x| x as f32));
        }
        self.nq = state.0.len();
        self.nv = state.1.len();
        self.qpos.extend(state.0);
        self.qvel.extend(state.1);
    }

    /// Rows so far.
    pub fn len(&self) -> usize {
        self.d.len()
    }
    pub fn is_empty(&self) -> bool {
        self.d.is_empty()
    }

    /// The rows so far, without the simulator states (those are added by [`Recorder::finish`]).
    pub fn arrays(&self) -> &D4rlArrays {
        &self.d
    }

    /// The dataset, `infos/qpos` and `infos/qvel` included.
    pub fn finish(mut self) -> D4rlArrays {
        self.d.qpos = Some((self.nq, self.qpos));
        self.d.qvel = Some((self.nv, self.qvel));
        self.d
    }
}

/// The rows of `d` up to its last complete episode (one that ended in a terminal or a timeout),
/// as D4RL's `stitch_dataset.py` cuts the medium part of medium-expert.
pub fn complete_episodes(d: &D4rlArrays) -> D4rlArrays {
    let n = (0..d.len())
        .rev()
        .find(|&i| d.terminals[i] || d.timeouts[i])
        .map_or(0, |i| i + 1);
    slice_rows(d, 0, n)
}

/// Rows `from..to` of `d`.
pub fn slice_rows(d: &D4rlArrays, from: usize, to: usize) -> D4rlArrays {
    let (o, a) = (d.obs_dim, d.act_dim);
    D4rlArrays {
        obs_dim: o,
        act_dim: a,
        observations: d.observations[from * o..to * o].to_vec(),
        actions: d.actions[from * a..to * a].to_vec(),
        rewards: d.rewards[from..to].to_vec(),
        terminals: d.terminals[from..to].to_vec(),
        timeouts: d.timeouts[from..to].to_vec(),
        next_observations: d
            .next_observations
            .as_ref()
            .map(|x| x[from * o..to * o].to_vec()),
        qpos: d
            .qpos
            .as_ref()
            .map(|(w, x)| (*w, x[from * w..to * w].to_vec())),
        qvel: d
            .qvel
            .as_ref()
            .map(|(w, x)| (*w, x[from * w..to * w].to_vec())),
    }
}

/// `a` followed by `b` (the same widths; optional arrays kept only when both have them).
pub fn concat(a: &D4rlArrays, b: &D4rlArrays) -> D4rlArrays {
    let cat = |x: &[f32], y: &[f32]| [x, y].concat();
    let both = |x: &Option<(usize, Vec<f64>)>, y: &Option<(usize, Vec<f64>)>| match (x, y) {
        (Some((w, x)), Some((_, y))) => Some((*w, [&x[..], &y[..]].concat())),
        _ => None,
    };
    D4rlArrays {
        obs_dim: a.obs_dim,
        act_dim: a.act_dim,
        observations: cat(&a.observations, &b.observations),
        actions: cat(&a.actions, &b.actions),
        rewards: cat(&a.rewards, &b.rewards),
        terminals: [&a.terminals[..], &b.terminals[..]].concat(),
        timeouts: [&a.timeouts[..], &b.timeouts[..]].concat(),
        next_observations: match (&a.next_observations, &b.next_observations) {
            (Some(x), Some(y)) => Some(cat(x, y)),
            _ => None,
        },
        qpos: both(&a.qpos, &b.qpos),
        qvel: both(&a.qvel, &b.qvel),
    }
}
