//! `luc sac train|check`: online SAC for the behaviour policies, and their reproduction check.

use super::Outcome;
use clap::Subcommand;
#[cfg(all(feature = "sim", feature = "deep"))]
use luc::deep::behaviour::SacOptions;
use std::path::PathBuf;

/// Online SAC for behaviour policies (needs `--features sim,deep`).
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: SacCommand,
}

#[derive(Subcommand)]
#[cfg_attr(not(all(feature = "sim", feature = "deep")), allow(dead_code))]
enum SacCommand {
    /// Train online SAC (K = 2, 2 × 256, one update per step) and write: evaluation snapshots of
    /// the actor (`OUT/snapshots/`), `OUT/ENV-expert.safetensors` (the best) and
    /// `OUT/ENV-medium.safetensors` (closest to a third of the best return among the snapshots that
    /// move forward: not standing still), `OUT/metrics.jsonl`
    /// and the replay buffer `OUT/replay.hdf5` (D4RL layout).
    Train {
        #[arg(long)]
        env: String,
        /// Environment steps.
        #[arg(long)]
        #[cfg_attr(all(feature = "sim", feature = "deep"), arg(default_value = SacOptions::STEPS.to_string()))]
        steps: Option<u64>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Uniformly random actions for this many first steps.
        #[arg(long)]
        #[cfg_attr(all(feature = "sim", feature = "deep"), arg(default_value = SacOptions::START_STEPS.to_string()))]
        start_steps: Option<u64>,
        #[arg(long)]
        #[cfg_attr(all(feature = "sim", feature = "deep"), arg(default_value = SacOptions::EVAL_EVERY.to_string()))]
        eval_every: Option<u64>,
        #[arg(long)]
        #[cfg_attr(all(feature = "sim", feature = "deep"), arg(default_value = SacOptions::EVAL_EPISODES.to_string()))]
        eval_episodes: Option<usize>,
        /// libtorch's intra-op threads (recorded: re-creating medium-replay uses the same).
        #[arg(long)]
        threads: Option<i32>,
        /// Default `runs/sac-ENV-sSEED`.
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
    /// Re-run the evaluation each policy file's header records (the deterministic policy on the
    /// SAC run's evaluation episodes at the snapshot's step, with the run's thread count) and
    /// compare the returns. Exit 0 when every file reproduces its returns, 1 when one does not
    /// (the environment or the policy's arithmetic differs from the run's), 2 on bad input.
    Check {
        /// Policy files (`luc-policy/1`), e.g. fixtures/policies/*.safetensors.
        #[arg(required = true)]
        policies: Vec<PathBuf>,
    },
}

#[cfg(not(all(feature = "sim", feature = "deep")))]
pub fn run(_: Args) -> Outcome {
    super::Feature::SimDeep.missing()
}

#[cfg(all(feature = "sim", feature = "deep"))]
pub fn run(a: Args) -> Outcome {
    use luc::deep::behaviour::{BehaviourPolicy, sac_train};
    luc::deep::tune_allocator();
    match a.command {
        SacCommand::Train {
            env,
            steps,
            seed,
            start_steps,
            eval_every,
            eval_episodes,
            threads,
            out,
        } => {
            super::set_threads(threads)?;
            if eval_every == Some(0) || eval_episodes == Some(0) {
                anyhow::bail!("--eval-every and --eval-episodes must be at least 1");
            }
            let steps = steps.unwrap_or(SacOptions::STEPS);
            let mut o = SacOptions::new(&env, steps, seed)?;
            o.start_steps = start_steps.unwrap_or(o.start_steps);
            o.eval_every = eval_every.unwrap_or(o.eval_every);
            o.eval_episodes = eval_episodes.unwrap_or(o.eval_episodes);
            let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/sac-{env}-s{seed}")));
            let s = sac_train(&o, &out, true)?;
            println!("| step | mean return | normalised score |");
            println!("|---|---|---|");
            for (st, r, n) in &s.evals {
                let mark = if *st == s.best_step {
                    " (expert)"
                } else if *st == s.medium_step {
                    " (medium)"
                } else {
                    ""
                };
                println!("| {st}{mark} | {r:.1} | {n:.1} |");
            }
            println!(
                "\n{}: {steps} steps in {:.0} s; expert = step {}, medium = step {}",
                out.display(),
                s.seconds,
                s.best_step,
                s.medium_step
            );
            super::success()
        }
        SacCommand::Check { policies } => {
            println!(
                "| policy | env | step | recorded mean return | now | largest difference | the run's CPU |"
            );
            println!("|---|---|---|---|---|---|---|");
            let mut all = true;
            for p in &policies {
                let pol = BehaviourPolicy::load(p, tch::Device::Cpu)?;
                let r = pol.check_recorded()?;
                all &= r.reproduced;
                println!(
                    "| {} | {} | {} | {:.3} | {:.3} | {}{} | {} |",
                    p.display(),
                    pol.meta.env,
                    pol.meta.step,
                    r.recorded_mean_return,
                    r.mean_return,
                    r.largest_difference,
                    if r.reproduced { "" } else { " (differs)" },
                    pol.meta.cpu.as_deref().unwrap_or("not recorded")
                );
            }
            println!(
                "\nthis CPU: {}; libtorch {}",
                luc::deep::cpu_signature(),
                luc::deep::LIBTORCH_VERSION
            );
            super::exit(if all { 0 } else { 1 })
        }
    }
}
