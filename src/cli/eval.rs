//! `luc eval`: episode returns of a checkpoint's deterministic policy.

use super::{Format, Outcome, TorchArgs};
use std::path::PathBuf;

/// Evaluate a checkpoint (needs `--features sim,deep`): episode returns and D4RL normalised
/// scores of the deterministic policy tanh(mean).
#[derive(clap::Args)]
#[cfg_attr(not(all(feature = "sim", feature = "deep")), allow(dead_code))]
pub struct Args {
    checkpoint: PathBuf,
    #[arg(long)]
    #[cfg_attr(all(feature = "sim", feature = "deep"), arg(default_value = luc::deep::eval::EPISODES.to_string()))]
    episodes: Option<usize>,
    /// Episode k resets with seed SEED + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    torch: TorchArgs,
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
}

#[cfg(not(all(feature = "sim", feature = "deep")))]
pub fn run(_: Args) -> Outcome {
    super::Feature::SimDeep.missing()
}

#[cfg(all(feature = "sim", feature = "deep"))]
pub fn run(a: Args) -> Outcome {
    use luc::deep::{checkpoint, eval};
    luc::deep::tune_allocator();
    let (episodes, seed) = (a.episodes.unwrap_or(eval::EPISODES), a.seed);
    if episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let dev = a.torch.device()?;
    let (agent, meta) = checkpoint::load_checkpoint(&a.checkpoint, dev)?;
    let e = eval::evaluate(&agent, episodes, |k| seed.wrapping_add(k))?;
    match a.format {
        Format::Json => {
            let v = serde_json::json!({
                "checkpoint": a.checkpoint.display().to_string(),
                "config": meta.config,
                "step": meta.step,
                "evaluation": e,
            });
            super::print_json(&v)?;
        }
        Format::Md => {
            let c = &meta.config;
            println!(
                "# {} — {} on {}-{} ({} preset, seed {}), {} updates",
                a.checkpoint.display(),
                c.algo.name(),
                c.env,
                c.task,
                c.preset,
                c.seed,
                meta.step
            );
            if let Some(l) = &c.luc {
                println!(
                    "\nLUC penalty slot: {:?} (β = {}, λ_LUC = {})",
                    l.slot, l.beta, l.weight
                );
            }
            println!("\n| episode | seed | length | return | normalised score |");
            println!("|---|---|---|---|---|");
            for k in 0..episodes {
                println!(
                    "| {k} | {} | {} | {:.2} | {:.2} |",
                    seed.wrapping_add(k as u64),
                    e.lengths[k],
                    e.returns[k],
                    e.normalized[k]
                );
            }
            println!(
                "\nmean return {:.2}; normalised score {:.2} ± {:.2} (population std)",
                e.mean_return, e.mean_normalized, e.std_normalized
            );
        }
    }
    super::success()
}
