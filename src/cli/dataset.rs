//! `luc dataset info|collect`: offline datasets in the D4RL HDF5 layout.

use super::{Format, NextObsArg, Outcome, print_json, success};
use clap::{Subcommand, ValueEnum};
use luc::data::info::DatasetInfo;
use std::path::PathBuf;

/// Offline datasets in the D4RL HDF5 layout.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: DatasetCommand,
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// Read and validate a D4RL-layout HDF5 file (`observations`, `actions`, `rewards`,
    /// `terminals`, `timeouts`, optional `next_observations`, `infos/qpos`, `infos/qvel`) and print
    /// its size, episodes, returns (and D4RL normalised scores with `--env`) and the number of
    /// transitions `qlearning_dataset` keeps. Exit 0 valid, 2 invalid (naming the key and row).
    Info {
        file: PathBuf,
        /// halfcheetah, hopper or walker2d: check the widths and report normalised scores.
        #[arg(long)]
        env: Option<String>,
        /// Successors: `shift` (D4RL's qlearning_dataset: observations[i+1], timeouts dropped) or
        /// `file` (the file's next_observations).
        #[arg(long, value_enum, default_value = "shift")]
        next_obs: NextObsArg,
        #[arg(long, value_enum, default_value = "md")]
        format: Format,
    },
    /// Collect a D4RL-style dataset from our environment (needs `--features sim`; the
    /// policy-generated kinds `--features sim,deep`): rows of (observation, action, reward,
    /// terminal, timeout, next observation, qpos, qvel) as D4RL's generator writes them, written
    /// atomically as HDF5. `random`: uniform actions. `medium`, `expert`: stochastic actions of a
    /// behaviour policy (default `fixtures/policies/ENV-KIND.safetensors`). `medium-expert`: the
    /// medium rows cut at their last complete episode, then the expert's (SIZE rows each).
    /// `medium-replay`: re-runs the medium policy's SAC run and takes its replay buffer (SIZE is
    /// ignored). `mixture`: RANDOMNESS·SIZE random rows after the rest from the expert.
    Collect(CollectArgs),
}

#[derive(clap::Args)]
#[cfg_attr(not(feature = "sim"), allow(dead_code))]
struct CollectArgs {
    #[arg(long)]
    env: String,
    #[arg(long, value_enum)]
    kind: DatasetKindArg,
    /// Number of rows.
    #[arg(long)]
    #[cfg_attr(feature = "sim", arg(default_value = luc::data::collect::ROWS.to_string()))]
    size: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The behaviour policy (medium, expert, medium-replay: the medium policy).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// The expert policy of medium-expert and mixture.
    #[arg(long)]
    expert_policy: Option<PathBuf>,
    /// The random fraction of a mixture (the paper's 0.1 … 0.9).
    #[arg(long)]
    randomness: Option<f64>,
    /// medium-replay: when the re-run does not reproduce the medium policy (another CPU's
    /// kernels), write the re-run's replay buffer anyway, with a warning. It is then a
    /// replay buffer of the same SAC settings to the same step, not the one behind the file.
    #[arg(long)]
    accept_rerun: bool,
    #[arg(long, short)]
    output: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
#[cfg_attr(not(feature = "sim"), allow(dead_code))]
enum DatasetKindArg {
    Random,
    Medium,
    MediumReplay,
    Expert,
    MediumExpert,
    Mixture,
}

pub fn run(a: Args) -> Outcome {
    match a.command {
        DatasetCommand::Info {
            file,
            env,
            next_obs,
            format,
        } => {
            let info = DatasetInfo::read(&file, env.as_deref(), next_obs.into())?;
            match format {
                Format::Json => print_json(&info)?,
                Format::Md => print!("{}", info.markdown()),
            }
            success()
        }
        DatasetCommand::Collect(c) => collect(c),
    }
}

#[cfg(not(feature = "sim"))]
fn collect(_: CollectArgs) -> Outcome {
    super::Feature::Sim.missing()
}

#[cfg(feature = "sim")]
fn collect(c: CollectArgs) -> Outcome {
    use luc::data::collect::{DatasetKind, collect};
    let k = luc::sim::Kind::parse(&c.env).ok_or_else(|| {
        anyhow::anyhow!(
            "--env: unknown environment `{}` (halfcheetah, hopper, walker2d)",
            c.env
        )
    })?;
    if c.randomness.is_some() && !matches!(c.kind, DatasetKindArg::Mixture) {
        anyhow::bail!("--randomness is for --kind mixture only");
    }
    if c.accept_rerun && !matches!(c.kind, DatasetKindArg::MediumReplay) {
        anyhow::bail!("--accept-rerun is for --kind medium-replay only");
    }
    let d = match c.kind {
        DatasetKindArg::Random => collect(k, DatasetKind::Random, c.size(), c.seed, true)?,
        _ => policy_collect(&c)?,
    };
    luc::data::h5::write_d4rl(&c.output, &d)?;
    let rets = d.episode_returns();
    eprintln!(
        "{}: {} rows, {} episodes, mean return {:.3}",
        c.output.display(),
        d.len(),
        rets.len(),
        rets.iter().sum::<f64>() / rets.len().max(1) as f64
    );
    success()
}

#[cfg(feature = "sim")]
impl CollectArgs {
    fn size(&self) -> usize {
        self.size.unwrap_or(luc::data::collect::ROWS)
    }
}

#[cfg(all(feature = "sim", not(feature = "deep")))]
fn policy_collect(_: &CollectArgs) -> anyhow::Result<luc::data::D4rlArrays> {
    anyhow::bail!(
        "policy-generated datasets need the behaviour policies' networks: build with --features sim,deep"
    )
}

#[cfg(all(feature = "sim", feature = "deep"))]
fn policy_collect(c: &CollectArgs) -> anyhow::Result<luc::data::D4rlArrays> {
    use luc::deep::behaviour::{self, BehaviourPolicy};
    let env = c.env.as_str();
    let default = |k: &str| PathBuf::from(format!("fixtures/policies/{env}-{k}.safetensors"));
    let load = |p: PathBuf, role: &str| -> anyhow::Result<BehaviourPolicy> {
        if !p.exists() {
            anyhow::bail!(
                "the {role} policy {} does not exist (train one with `luc sac train --env {env}`, \
                 or pass its file)",
                p.display()
            );
        }
        let b = BehaviourPolicy::load(&p, tch::Device::Cpu)?;
        if b.meta.env != env {
            anyhow::bail!("{}: a policy for {}, not {env}", p.display(), b.meta.env);
        }
        Ok(b)
    };
    if c.size() == 0 {
        anyhow::bail!("--size must be at least 1");
    }
    // One observation per forward pass: libtorch's thread pool only adds synchronisation (its
    // OpenMP threads spin-waited 96 % of the time with two collections on two cores).
    // medium-replay sets the SAC run's own count.
    tch::set_num_threads(1);
    let (size, seed) = (c.size(), c.seed);
    Ok(match c.kind {
        DatasetKindArg::Medium | DatasetKindArg::Expert => {
            let name = if matches!(c.kind, DatasetKindArg::Medium) {
                "medium"
            } else {
                "expert"
            };
            let p = load(c.policy.clone().unwrap_or_else(|| default(name)), name)?;
            behaviour::collect_policy(&p, size, seed, true)?
        }
        DatasetKindArg::MediumExpert => {
            let m = load(
                c.policy.clone().unwrap_or_else(|| default("medium")),
                "medium",
            )?;
            let e = load(
                c.expert_policy.clone().unwrap_or_else(|| default("expert")),
                "expert",
            )?;
            behaviour::collect_medium_expert(&m, &e, size, seed, true)?
        }
        DatasetKindArg::MediumReplay => {
            let m = load(
                c.policy.clone().unwrap_or_else(|| default("medium")),
                "medium",
            )?;
            behaviour::medium_replay(&m, c.accept_rerun, true)?
        }
        DatasetKindArg::Mixture => {
            let r = c
                .randomness
                .ok_or_else(|| anyhow::anyhow!("--kind mixture needs --randomness"))?;
            let e = load(
                c.expert_policy
                    .clone()
                    .or(c.policy.clone())
                    .unwrap_or_else(|| default("expert")),
                "expert",
            )?;
            behaviour::collect_mixture(&e, r, size, seed, true)?
        }
        DatasetKindArg::Random => unreachable!("handled by the caller"),
    })
}
