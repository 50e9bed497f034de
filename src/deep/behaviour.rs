//! [features `sim`, `deep`] Behaviour policies for D4RL-style datasets: online SAC trained with
//! our own networks (`luc sac train`), the small policy files it writes (`luc-policy/1`), and the
//! policy-generated dataset kinds (`luc dataset collect --kind medium|medium-replay|expert|
//! medium-expert|mixture`).
//!
//! Online SAC is the offline agent's SAC-N code path with K = 2 (the clipped double-Q target),
//! 2 × 256 networks as in D4RL's generating policies, no input normalisation, one update per
//! environment step after `update_after` steps, uniformly random actions for the first
//! `start_steps` (Spinning Up's defaults: 1000 and 10,000). Every `eval_every` steps the
//! deterministic policy is evaluated and the actor is written to `OUT/snapshots/`; at the end
//! `OUT/ENV-expert.safetensors` is the best snapshot and `OUT/ENV-medium.safetensors` the one
//! whose evaluation return is closest to a third of the best among those that move forward
//! (D4RL's "medium"; [`pick_policies`]), and
//! `OUT/replay.hdf5` is the whole replay buffer in the D4RL layout.
//!
//! D4RL rolls its behaviour policies out with **stochastic** actions; so do we: action `i` of a
//! collection is a sample of the tanh-Gaussian drawn with libtorch's generator seeded from
//! `(seed, i)`. `medium-replay` is the replay buffer up to the medium snapshot's step; since online
//! SAC draws everything from `(seed, t)`, `luc dataset collect --kind medium-replay` re-runs it to
//! that step and checks that the actor it reaches equals the committed medium policy bit for bit.

use super::agent::{Agent, Batch, copy_named, step_seed};
use super::checkpoint::{read_tensors, write_tensors};
use super::config::{Algo, Config};
use super::eval::{Evaluation, evaluate};
use super::nets::TanhGaussianPolicy;
use super::train::{batch_seed, eval_seed, say};
use crate::data::D4rlArrays;
use crate::data::collect::{Recorder, complete_episodes, concat, record, slice_rows};
use crate::error::{Error, Result};
use crate::sim::{Env, Kind as EnvKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use tch::{Device, Kind, Tensor, nn};

/// The policy file format's name.
pub const POLICY_FORMAT: &str = "luc-policy/1";

/// The header of a policy file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyMeta {
    pub format: String,
    pub env: String,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// The online SAC run that produced it (its configuration and options), so that the run can
    /// be repeated.
    pub sac: SacOptions,
    /// Environment steps (= updates after `update_after`) when the snapshot was taken.
    pub step: u64,
    /// The evaluation of the deterministic policy at that step.
    pub eval: Evaluation,
    /// libtorch's intra-op threads during the run (a re-run needs the same for equal bits).
    pub threads: i32,
    pub libtorch: String,
    /// The CPU of the run ([`super::cpu_signature`]; a re-run needs the same for equal bits).
    /// Absent in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
}

/// Online SAC's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacOptions {
    pub env: String,
    pub seed: u64,
    /// Environment steps.
    pub steps: u64,
    pub start_steps: u64,
    pub update_after: u64,
    pub eval_every: u64,
    pub eval_episodes: usize,
    /// The agent's configuration (algo `sac-n`, K = 2).
    pub config: Config,
}

impl SacOptions {
    /// Environment steps of a behaviour-policy run.
    pub const STEPS: u64 = 300_000;
    /// Uniformly random actions for this many first steps.
    pub const START_STEPS: u64 = 10_000;
    /// Steps between evaluations of the deterministic actor.
    pub const EVAL_EVERY: u64 = 5000;
    /// Episodes per evaluation.
    pub const EVAL_EPISODES: usize = 5;

    /// The defaults for `env`: K = 2, 2 × 256, batch 256, lr 3e-4, γ 0.99, τ 5e-3, automatic
    /// entropy tuning.
    pub fn new(env: &str, steps: u64, seed: u64) -> Result<SacOptions> {
        let mut c = Config::preset(Algo::SacN, env, "medium", "benchmark", seed)?;
        c.task = "online".into();
        c.preset = "online-sac".into();
        c.num_qs = 2;
        c.hidden = 2;
        c.width = 256;
        c.norm_input = false;
        c.steps = steps;
        c.eval_every = 0;
        c.eval_episodes = 0;
        c.checkpoint_every = 1000;
        c.log_every = 1000;
        c.validate("sac")?;
        Ok(SacOptions {
            env: env.into(),
            seed,
            steps,
            start_steps: Self::START_STEPS,
            update_after: 1000,
            eval_every: Self::EVAL_EVERY,
            eval_episodes: Self::EVAL_EPISODES,
            config: c,
        })
    }
}

/// A policy file's recorded evaluation re-run ([`BehaviourPolicy::check_recorded`]).
#[derive(Clone, Debug, Serialize)]
pub struct Reproduction {
    pub recorded_mean_return: f64,
    pub mean_return: f64,
    /// The largest difference of an episode's return (infinite when the episode counts differ).
    pub largest_difference: f64,
    pub reproduced: bool,
}

/// A behaviour policy loaded from a policy file.
pub struct BehaviourPolicy {
    _vs: nn::VarStore,
    pub pi: TanhGaussianPolicy,
    pub meta: PolicyMeta,
    device: Device,
}

/// The actor's tensors under the names `pi.*` (as in an agent checkpoint).
fn actor_tensors(agent: &Agent) -> Vec<(String, Tensor)> {
    agent
        .named_tensors()
        .into_iter()
        .filter(|(n, _)| n.starts_with("pi."))
        .collect()
}

/// Writes `agent`'s actor with `meta` as a policy file.
fn save_policy(agent: &Agent, meta: &PolicyMeta, path: &Path) -> Result<()> {
    write_tensors(
        &actor_tensors(agent),
        serde_json::to_string(meta).expect("serialisable"),
        path,
    )
}

impl BehaviourPolicy {
    /// Loads a policy file.
    pub fn load(path: &Path, device: Device) -> Result<BehaviourPolicy> {
        let file = path.display().to_string();
        let (meta, saved) = read_tensors::<PolicyMeta>(path, Some(device))?;
        if meta.format != POLICY_FORMAT {
            return Err(Error::invalid(
                &file,
                "header.luc.format",
                format!("{}: expected {POLICY_FORMAT}", meta.format),
            ));
        }
        let c = &meta.sac.config;
        let vs = nn::VarStore::new(device);
        let pi = TanhGaussianPolicy::new(
            &(vs.root() / "pi"),
            meta.obs_dim as i64,
            meta.act_dim as i64,
            c.width,
            c.hidden,
            None,
        );
        let mut mine: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        mine.sort_by(|a, b| a.0.cmp(&b.0));
        copy_named(&mine, &saved, &file)?;
        Ok(BehaviourPolicy {
            _vs: vs,
            pi,
            meta,
            device,
        })
    }

    /// Re-runs the recorded evaluation with the run's thread count and compares the returns:
    /// a file reproduces when every episode's return is bit-identical (the header holds the
    /// returns as JSON numbers, which round-trip f64 exactly).
    pub fn check_recorded(&self) -> Result<Reproduction> {
        tch::set_num_threads(self.meta.threads);
        let now = self.evaluate_recorded()?;
        let was = &self.meta.eval;
        let largest_difference = if now.returns.len() == was.returns.len() {
            now.returns
                .iter()
                .zip(&was.returns)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        } else {
            f64::INFINITY
        };
        Ok(Reproduction {
            recorded_mean_return: was.mean_return,
            mean_return: now.mean_return,
            largest_difference,
            reproduced: largest_difference == 0.0,
        })
    }

    /// Re-runs the evaluation recorded in the header: the deterministic policy `tanh(mean)` on
    /// the SAC run's evaluation episodes at this snapshot's step (their reset seeds
    /// [`eval_seed`]`(seed, step / eval_every, k)`), as `luc sac train` ran it.
    pub fn evaluate_recorded(&self) -> Result<Evaluation> {
        let m = &self.meta;
        let s = &m.sac;
        if s.eval_every == 0 || !m.step.is_multiple_of(s.eval_every) {
            return Err(Error::Usage(format!(
                "step {} is not an evaluation step of the run (every {})",
                m.step, s.eval_every
            )));
        }
        let e_idx = m.step / s.eval_every;
        super::eval::rollouts(
            &m.env,
            (m.obs_dim as i64, m.act_dim as i64),
            self.device,
            s.eval_episodes,
            |k| eval_seed(s.seed, e_idx, k),
            &Default::default(),
            |x, _, _| Ok(tch::no_grad(|| self.pi.deterministic(x))),
        )
    }

    /// A stochastic action for `obs`, drawn with libtorch's generator seeded by `seed`.
    pub fn sample(&self, obs: &[f64], seed: u64) -> Result<Vec<f64>> {
        tch::manual_seed(seed as i64);
        let x = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
            .view([1, obs.len() as i64])
            .to_device(self.device);
        let a = tch::no_grad(|| self.pi.sample(&x).action);
        Vec::<f64>::try_from(a.to_kind(Kind::Double).to_device(Device::Cpu).view(-1))
            .map_err(|e| Error::Unsupported(format!("reading the action: {e}")))
    }
}

/// The seed of collection action `i`.
fn action_seed(seed: u64, i: usize) -> u64 {
    step_seed(seed ^ 0xAC71_0000_0000_0000, i as u64)
}

/// `size` rows of `policy` (stochastic actions), D4RL's generator's layout.
pub fn collect_policy(
    policy: &BehaviourPolicy,
    size: usize,
    seed: u64,
    progress: bool,
) -> Result<D4rlArrays> {
    let kind = env_kind(&policy.meta.env)?;
    record(Env::new(kind)?, size, seed, progress, |_, obs, i| {
        policy.sample(obs, action_seed(seed, i))
    })
}

fn env_kind(env: &str) -> Result<EnvKind> {
    EnvKind::parse(env).ok_or_else(|| {
        Error::Usage(format!(
            "{env}: unknown environment (halfcheetah, hopper, walker2d)"
        ))
    })
}

/// The Section 5.2 mixture: a fraction `randomness` of `size` rows from uniformly random actions
/// (seed `seed`) after `1 − randomness` from the expert (seed `seed + 1`), each part cut at its
/// last complete episode.
pub fn collect_mixture(
    expert: &BehaviourPolicy,
    randomness: f64,
    size: usize,
    seed: u64,
    progress: bool,
) -> Result<D4rlArrays> {
    if !(0.0..=1.0).contains(&randomness) {
        return Err(Error::Usage(format!(
            "--randomness {randomness}: must be in [0, 1]"
        )));
    }
    let kind = env_kind(&expert.meta.env)?;
    let n_random = (randomness * size as f64).round() as usize;
    let n_expert = size - n_random;
    let mut parts = Vec::new();
    if n_expert > 0 {
        parts.push(complete_episodes(&collect_policy(
            expert,
            n_expert,
            seed.wrapping_add(1),
            progress,
        )?));
    }
    if n_random > 0 {
        parts.push(complete_episodes(&crate::data::collect::collect(
            kind,
            crate::data::collect::DatasetKind::Random,
            n_random,
            seed,
            progress,
        )?));
    }
    Ok(match parts.as_slice() {
        [a] => a.clone(),
        [a, b] => concat(a, b),
        _ => unreachable!("size ≥ 1"),
    })
}

/// D4RL's medium-expert: the medium policy's rows (cut at the last complete episode) followed by
/// the expert's, `size` rows in each part (seeds `seed` and `seed + 1`).
pub fn collect_medium_expert(
    medium: &BehaviourPolicy,
    expert: &BehaviourPolicy,
    size: usize,
    seed: u64,
    progress: bool,
) -> Result<D4rlArrays> {
    if medium.meta.env != expert.meta.env {
        return Err(Error::Usage(format!(
            "the medium policy is for {}, the expert for {}",
            medium.meta.env, expert.meta.env
        )));
    }
    let m = complete_episodes(&collect_policy(medium, size, seed, progress)?);
    let e = collect_policy(expert, size, seed.wrapping_add(1), progress)?;
    Ok(concat(&m, &e))
}

/// What `luc sac train` reports.
#[derive(Clone, Debug, Serialize)]
pub struct SacSummary {
    pub out: PathBuf,
    /// `(step, mean return, mean normalised score)` of every evaluation.
    pub evals: Vec<(u64, f64, f64)>,
    pub best_step: u64,
    pub medium_step: u64,
    pub seconds: f64,
}

/// The agent, the replay buffer and the evaluations `(step, evaluation)` of an online SAC run.
pub type SacRun = (Agent, D4rlArrays, Vec<(u64, Evaluation)>);

/// Runs online SAC. With `out`, writes the snapshots, the two chosen policies, `metrics.jsonl`
/// and `replay.hdf5` there; `stop_at` ends the run after that many steps and returns the agent
/// and the replay so far (used to re-create medium-replay).
pub fn sac_run(
    o: &SacOptions,
    out: Option<&Path>,
    stop_at: Option<u64>,
    progress: bool,
) -> Result<SacRun> {
    let kind = env_kind(&o.env)?;
    let mut env = Env::new(kind)?;
    let (d, a) = (env.obs_dim(), env.act_dim());
    let ones = vec![1.0; d];
    let zeros = vec![0.0; d];
    let mut agent = Agent::new(o.config.clone(), d, a, (&zeros, &ones), Device::Cpu)?;
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut rec = Recorder::new(d, a);
    let mut episode = 0u64;
    let mut obs = env.reset(o.seed);
    let steps = stop_at.unwrap_or(o.steps).min(o.steps);
    let mut metrics = match out {
        Some(dir) => {
            std::fs::create_dir_all(dir.join("snapshots")).map_err(Error::io(dir))?;
            let p = dir.join("metrics.jsonl");
            Some((std::fs::File::create(&p).map_err(Error::io(&p))?, p))
        }
        None => None,
    };
    let bar = if progress {
        indicatif::ProgressBar::new(steps)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps {per_sec} eta {eta} {msg}",
        )
        .expect("valid template"),
    );
    let mut evals = Vec::new();
    let mut ep_return = 0.0;
    for t in 0..steps {
        let act = if t < o.start_steps {
            env.uniform_action(&mut rng)
        } else {
            tch::manual_seed(action_seed(o.seed, t as usize) as i64);
            let x = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
                .view([1, d as i64]);
            let s = tch::no_grad(|| agent.pi.sample(&x).action);
            Vec::<f64>::try_from(s.to_kind(Kind::Double).view(-1))
                .map_err(|e| Error::Unsupported(format!("reading the action: {e}")))?
        };
        let state = env.state();
        let st = env.step(&act)?;
        rec.push(&obs, &act, state, &st);
        ep_return += st.reward;
        if st.terminated || st.truncated {
            episode += 1;
            bar.set_message(format!("last episode return {ep_return:.1}"));
            ep_return = 0.0;
            obs = env.reset(o.seed.wrapping_add(episode));
        } else {
            obs = st.obs;
        }
        if t + 1 >= o.update_after {
            let b = host_batch(
                rec.arrays(),
                o.config.batch_size as usize,
                batch_seed(o.seed, agent.step),
            );
            agent.update(&b)?;
        }
        bar.inc(1);
        if o.eval_every > 0 && (t + 1) % o.eval_every == 0 {
            let e_idx = (t + 1) / o.eval_every;
            let seed = o.seed;
            let e = evaluate(&agent, o.eval_episodes, |k| eval_seed(seed, e_idx, k))?;
            say(
                &bar,
                format!(
                    "step {}: return {:.1} (normalised {:.1})",
                    t + 1,
                    e.mean_return,
                    e.mean_normalized
                ),
            );
            if let (Some(dir), Some((f, p))) = (out, metrics.as_mut()) {
                let meta = policy_meta(o, &agent, t + 1, e.clone());
                save_policy(&agent, &meta, &snapshot_path(dir, t + 1))?;
                let mut v = serde_json::to_value(&e).expect("serialisable");
                v["kind"] = "eval".into();
                v["step"] = (t + 1).into();
                writeln!(f, "{v}").map_err(Error::io(p))?;
            }
            evals.push((t + 1, e));
        }
    }
    bar.finish_and_clear();
    Ok((agent, rec.finish(), evals))
}

fn snapshot_path(dir: &Path, step: u64) -> PathBuf {
    dir.join("snapshots")
        .join(format!("step-{step:08}.safetensors"))
}

fn policy_meta(o: &SacOptions, agent: &Agent, step: u64, eval: Evaluation) -> PolicyMeta {
    PolicyMeta {
        format: POLICY_FORMAT.into(),
        env: o.env.clone(),
        obs_dim: agent.obs_dim as usize,
        act_dim: agent.act_dim as usize,
        sac: o.clone(),
        step,
        eval,
        threads: tch::get_num_threads(),
        libtorch: super::LIBTORCH_VERSION.into(),
        cpu: Some(super::cpu_signature()),
    }
}

/// A uniform minibatch of the replay so far (true successors, terminal masks), gathered on the
/// host.
fn host_batch(data: &D4rlArrays, size: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (d, a, n) = (data.obs_dim, data.act_dim, data.len());
    let next = data.next_observations.as_ref().expect("online replay");
    let (mut o, mut ac, mut r, mut no, mut dn) = (
        Vec::with_capacity(size * d),
        Vec::with_capacity(size * a),
        Vec::with_capacity(size),
        Vec::with_capacity(size * d),
        Vec::with_capacity(size),
    );
    for _ in 0..size {
        let i = rng.random_range(0..n);
        o.extend_from_slice(&data.observations[i * d..(i + 1) * d]);
        ac.extend_from_slice(&data.actions[i * a..(i + 1) * a]);
        r.push(data.rewards[i]);
        no.extend_from_slice(&next[i * d..(i + 1) * d]);
        dn.push(data.terminals[i] as u8 as f32);
    }
    let (b, di, ai) = (size as i64, d as i64, a as i64);
    Batch {
        obs: Tensor::from_slice(&o).view([b, di]),
        act: Tensor::from_slice(&ac).view([b, ai]),
        rew: Tensor::from_slice(&r),
        next_obs: Tensor::from_slice(&no).view([b, di]),
        done: Tensor::from_slice(&dn),
    }
}

/// `luc sac train`: the whole run, its outputs in `out`.
pub fn sac_train(o: &SacOptions, out: &Path, progress: bool) -> Result<SacSummary> {
    let started = std::time::Instant::now();
    if out.join("metrics.jsonl").exists() {
        return Err(Error::Usage(format!(
            "{} already holds a SAC run: choose another --out",
            out.display()
        )));
    }
    let (_, data, evals) = sac_run(o, Some(out), None, progress)?;
    crate::data::h5::write_d4rl(&out.join("replay.hdf5"), &data)?;
    if evals.is_empty() {
        return Err(Error::Usage(format!(
            "--steps {} < --eval-every {}: no evaluation, so no policy to choose",
            o.steps, o.eval_every
        )));
    }
    let (best, medium) = pick_policies(&evals, env_kind(&o.env)?.healthy_reward());
    let (best, medium) = (&evals[best], &evals[medium]);
    for (name, step) in [("expert", best.0), ("medium", medium.0)] {
        let src = snapshot_path(out, step);
        let dst = out.join(format!("{}-{name}.safetensors", o.env));
        let bytes = std::fs::read(&src).map_err(Error::io(&src))?;
        crate::io::write_atomic(&dst, &bytes)?;
    }
    Ok(SacSummary {
        out: out.to_path_buf(),
        evals: evals
            .iter()
            .map(|(s, e)| (*s, e.mean_return, e.mean_normalized))
            .collect(),
        best_step: best.0,
        medium_step: medium.0,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The forward reward per step of an evaluation: all its episodes' return over all their steps,
/// less `healthy_reward`, the reward per step for staying upright (for the `-v4` tasks, the
/// forward velocity less the control cost, on average). A Hopper or Walker2d that stands still
/// scores about −0.02; `None` for an evaluation without steps.
pub fn forward_rate(e: &Evaluation, healthy_reward: f64) -> Option<f64> {
    let steps: usize = e.lengths.iter().sum();
    (steps > 0).then(|| e.returns.iter().sum::<f64>() / steps as f64 - healthy_reward)
}

/// The fraction of the expert's [`forward_rate`] that a medium policy must exceed.
pub const MEDIUM_MIN_FORWARD: f64 = 0.1;

/// The behaviour policies of an online SAC run, as indices into `evals` (non-empty):
/// `(expert, medium)`.
/// * expert: the evaluation with the best mean return (the first on a tie);
/// * medium: D4RL's "about one third of the expert" that moves: among the evaluations whose
///   [`forward_rate`] is above [`MEDIUM_MIN_FORWARD`] times the expert's (and above 0), the one
///   whose mean return is closest to a third of the best (the first on a tie); if there is
///   none, among all of them. Hopper's and Walker2d's SAC runs pass through policies that stand
///   still for the whole episode and earn the healthy reward (about 1000 over 1000 steps), which
///   for Hopper is near a third of the best; D4RL's medium policies move, so those are skipped.
pub fn pick_policies(evals: &[(u64, Evaluation)], healthy_reward: f64) -> (usize, usize) {
    let mut best = 0;
    for (i, e) in evals.iter().enumerate() {
        if e.1.mean_return > evals[best].1.mean_return {
            best = i;
        }
    }
    let third = evals[best].1.mean_return / 3.0;
    let floor = forward_rate(&evals[best].1, healthy_reward)
        .map_or(0.0, |r| (MEDIUM_MIN_FORWARD * r).max(0.0));
    let moving: Vec<usize> = (0..evals.len())
        .filter(|&i| forward_rate(&evals[i].1, healthy_reward).is_some_and(|r| r > floor))
        .collect();
    let pool = if moving.is_empty() {
        (0..evals.len()).collect()
    } else {
        moving
    };
    let gap = |i: usize| (evals[i].1.mean_return - third).abs();
    let mut medium = pool[0];
    for &i in &pool[1..] {
        if gap(i) < gap(medium) {
            medium = i;
        }
    }
    (best, medium)
}

/// medium-replay: re-runs the medium policy's SAC run to its step (same seed, options and thread
/// count), checks that the actor reached is the medium policy bit for bit, and returns the replay
/// buffer up to that step. When it is not (libtorch's kernels differ between CPUs), that is an
/// error, unless `accept_rerun`: then the re-run's buffer is returned with a warning on standard
/// error.
pub fn medium_replay(
    medium: &BehaviourPolicy,
    accept_rerun: bool,
    progress: bool,
) -> Result<D4rlArrays> {
    let m = &medium.meta;
    tch::set_num_threads(m.threads);
    let (agent, data, _) = sac_run(&m.sac, None, Some(m.step), progress)?;
    let mine = actor_tensors(&agent);
    let theirs: Vec<(String, Tensor)> = {
        let mut v: Vec<(String, Tensor)> = medium._vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let same = mine.len() == theirs.len()
        && mine.iter().zip(&theirs).all(|((a, x), (b, y))| {
            a == b && x.to_device(Device::Cpu).equal(&y.to_device(Device::Cpu))
        });
    if !same && accept_rerun {
        let diff = mine
            .iter()
            .zip(&theirs)
            .map(|((_, x), (_, y))| {
                // Shapes that differ (a forged file) are an infinite difference, not a panic.
                x.to_device(Device::Cpu)
                    .f_sub(&y.to_device(Device::Cpu))
                    .map_or(f64::INFINITY, |d| d.abs().max().double_value(&[]))
            })
            .fold(0.0, f64::max);
        eprintln!(
            "warning: the re-run's actor differs from the medium policy by up to {diff:.3e} \
             per weight (made on CPU {}; this is {}): writing the re-run's replay buffer, which \
             is not the one behind the policy file (--accept-rerun)",
            m.cpu.as_deref().unwrap_or("unrecorded"),
            super::cpu_signature()
        );
    } else if !same {
        return Err(Error::Unsupported(format!(
            "re-running the SAC run (seed {}, {} steps, {} threads) did not reproduce the medium \
             policy (it was made with libtorch {} on CPU {}; this is libtorch {} on {}): the \
             replay buffer would not be the one behind it. libtorch's kernels differ between \
             CPUs, so this kind reproduces only on a CPU like the run's (`luc sac check` tells \
             whether this one reproduces the file's recorded evaluation; --accept-rerun writes \
             the re-run's buffer instead)",
            m.sac.seed,
            m.step,
            m.threads,
            m.libtorch,
            m.cpu.as_deref().unwrap_or("unrecorded"),
            super::LIBTORCH_VERSION,
            super::cpu_signature()
        )));
    }
    Ok(slice_rows(&data, 0, data.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(episodes: &[(f64, usize)]) -> Evaluation {
        let returns: Vec<f64> = episodes.iter().map(|e| e.0).collect();
        let mean_return = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        Evaluation {
            lengths: episodes.iter().map(|e| e.1).collect(),
            terminated: episodes.iter().map(|e| e.1 < 1000).collect(),
            normalized: vec![0.0; returns.len()],
            returns,
            mean_return,
            mean_normalized: 0.0,
            std_normalized: 0.0,
        }
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn forward_rate_is_reward_per_step_less_the_healthy_reward() {
        // Hopper standing for 1000 steps: the healthy reward less its control cost.
        assert!(close(forward_rate(&eval(&[(978.0, 1000); 5]), 1.0), -0.022));
        // Hopping and falling after 250 steps: 4 per step, 3 of them forward.
        assert!(close(forward_rate(&eval(&[(1000.0, 250); 5]), 1.0), 3.0));
        // Over all steps, not a mean of the episodes' rates: 2900 over 2300 steps.
        let mixed = eval(&[
            (1000.0, 1000),
            (1000.0, 1000),
            (300.0, 100),
            (300.0, 100),
            (300.0, 100),
        ]);
        assert!(close(forward_rate(&mixed, 1.0), 2900.0 / 2300.0 - 1.0));
        // HalfCheetah has no healthy reward.
        assert!(close(forward_rate(&eval(&[(-5.0, 1000)]), 0.0), -0.005));
        assert_eq!(forward_rate(&eval(&[]), 0.0), None);
    }

    #[test]
    fn medium_skips_standing_policies_and_expert_is_the_best() {
        // Seed 0's hopper run (fixtures/policies/README.md): best 2920 (forward 1.92 per step,
        // so the floor is 0.192), a third is 973. The standing 978 is the closest but is
        // skipped, and so is 1095 over 1000 steps (0.095 per step: barely moving).
        let evals = vec![
            (5_000, eval(&[(58.0, 36)])),
            (80_000, eval(&[(978.0, 1000)])),
            (85_000, eval(&[(1095.0, 1000)])),
            (145_000, eval(&[(1023.0, 285)])),
            (155_000, eval(&[(951.0, 286)])),
            (175_000, eval(&[(2920.0, 1000)])),
            (185_000, eval(&[(824.0, 285)])),
        ];
        assert_eq!(pick_policies(&evals, 1.0), (5, 4));
        // With no healthy reward to subtract, standing is 0.978 per step forward and is kept.
        assert_eq!(pick_policies(&evals, 0.0), (5, 1));
        // If nothing moves forward (the expert stands too), every evaluation is a candidate.
        let still = vec![
            (1, eval(&[(300.0, 1000)])),
            (2, eval(&[(900.0, 1000)])),
            (3, eval(&[(990.0, 1000)])),
        ];
        assert_eq!(pick_policies(&still, 1.0), (2, 0));
        // Ties: the first evaluation.
        let tie = vec![(1, eval(&[(90.0, 10)])), (2, eval(&[(90.0, 10)]))];
        assert_eq!(pick_policies(&tie, 1.0), (0, 0));
    }
}
