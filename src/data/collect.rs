//! [feature `sim`] D4RL-style datasets collected from our environments (`luc dataset collect`).
//!
//! D4RL's generation (`../shared/reference/rorl-pbrl.md` §4, `collect_data.py`): episodes of at
//! most 1000 steps, one row per step with the observation and simulator state *before* the step,
//! `terminals` only when the environment ends the episode, `timeouts` at the time limit, until
//! `size` rows (the last episode is cut there, with neither flag). `random` uses uniform actions
//! (`action_space.sample()`); the policy-generated kinds need behaviour checkpoints.

use super::D4rlArrays;
use crate::error::{Error, Result};
use crate::sim::{Env, Kind};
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

/// Collects `size` rows of `kind` on environment `env`, seeded: episode `k` resets with seed
/// `seed + k`, actions come from a ChaCha8 stream seeded by `seed`. Only `random` exists so far.
pub fn collect(
    env: Kind,
    kind: DatasetKind,
    size: usize,
    seed: u64,
    progress: bool,
) -> Result<D4rlArrays> {
    if kind != DatasetKind::Random {
        return Err(Error::Unsupported(format!(
            "--kind {kind:?}: policy-generated datasets need behaviour checkpoints from `luc sac \
             train`, which is not built yet (issue 5); only `random` can be collected today"
        )));
    }
    if size == 0 {
        return Err(Error::Usage("--size must be at least 1".into()));
    }
    let mut e = Env::new(env)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (obs_dim, act_dim) = (e.obs_dim(), e.act_dim());
    let mut d = D4rlArrays {
        obs_dim,
        act_dim,
        next_observations: Some(Vec::with_capacity(size * obs_dim)),
        ..Default::default()
    };
    let (mut qpos, mut qvel) = (Vec::new(), Vec::new());
    let (mut nq, mut nv) = (0, 0);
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
    while d.len() < size {
        let (p, v) = e.state();
        nq = p.len();
        nv = v.len();
        let a = e.uniform_action(&mut rng);
        let st = e.step(&a)?;
        d.observations.extend(obs.iter().map(|&x| x as f32));
        d.actions.extend(a.iter().map(|&x| x as f32));
        d.rewards.push(st.reward as f32);
        d.terminals.push(st.terminated);
        d.timeouts.push(st.truncated && !st.terminated);
        if let Some(n) = d.next_observations.as_mut() {
            n.extend(st.obs.iter().map(|&x| x as f32));
        }
        qpos.extend(p);
        qvel.extend(v);
        bar.inc(1);
        if st.terminated || st.truncated {
            episode += 1;
            obs = e.reset(seed.wrapping_add(episode));
        } else {
            obs = st.obs;
        }
    }
    bar.finish_and_clear();
    d.qpos = Some((nq, qpos));
    d.qvel = Some((nv, qvel));
    Ok(d)
}
