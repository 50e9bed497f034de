//! `luc experiment prop2|thm2|lemmas|beta-sweep`: the paper's claims about the method decided on
//! many random instances.

use super::{
    Format, Outcome, PolicyArg, exit, load, policy_form, print_config, print_json, read_config,
    write_all,
};
use clap::Subcommand;
use luc::fixture::AnyInstance;
use std::path::{Path, PathBuf};

/// Experiments that decide the paper's claims about the method on many instances.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: ExperimentCommand,
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// Proposition 2: does the LUC value estimation induce a Lyapunov policy? Runs LUC and the
    /// baseline on random offline problems, decides Definitions 3 and 2 for their policies, prints
    /// the counts and writes failing instances as fixtures with certificates. Exit 1 if some LUC
    /// policy is not Lyapunov (a counterexample), 0 if none is, 2 on bad input.
    Prop2(Prop2Args),
    /// Theorem 2 (Eq. 12), measured: ‖f̂_k − f*‖_d against both terms of its right-hand side
    /// (the O(·) constant set to 1) on random problems; prints the slack distribution
    /// (theory/thm2.md). Exit 1 if some instance has RHS = 0 < LHS (a refutation whatever the
    /// constant), 0 otherwise.
    Thm2(RandomRunArgs),
    /// Lemma 1, Lemma 3, Corollary 1, Lemma 4 and Lemma 5 (App. A.2), decided on random problems
    /// (theory/lemma1.md, lemma3.md, lemma4.md, lemma5.md); Lemma 1's probability exactly and
    /// over fresh datasets. Exit 1 if some claim as printed is refuted, 0 otherwise, 2 on bad
    /// input.
    Lemmas(RandomRunArgs),
    /// The Figure-1 story over a grid of β̂ and β: where LUC's policy is reliable and the
    /// baseline's is not. Prints the table and writes `sweep.md`, `sweep.json` and `sweep.svg`.
    BetaSweep(BetaSweepArgs),
}

#[derive(clap::Args)]
struct Prop2Args {
    #[command(flatten)]
    run: RandomRunArgs,
    /// How π is read off f (overrides the config's): softmax (with --temperature), greedy
    /// (τ → 0) or proportional (the literal "π ∝ f").
    #[arg(long, value_enum)]
    policy: Option<PolicyArg>,
    /// The softmax temperature τ (with --policy softmax; default 0.1).
    #[arg(long)]
    temperature: Option<f64>,
    /// The threshold c: `behaviour-max` (max over D of ζ(s, π̂_β)), `policy-max` (max over D
    /// of ζ(s, π): only condition (2) is then tested) or a number.
    #[arg(long)]
    threshold: Option<String>,
    /// Where failing instances are written (fixture + certificate each).
    #[arg(long, default_value = "target/luc-experiments/prop2")]
    out: PathBuf,
}

/// The options every run on random instances has.
#[derive(clap::Args)]
struct RandomRunArgs {
    /// Number of random problems (overrides the config's).
    #[arg(long)]
    instances: Option<usize>,
    /// Problem i uses seed S + i (overrides the config's).
    #[arg(long)]
    seed: Option<u64>,
    /// A JSON file with the configuration (missing fields default; `--print-config` shows them).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the configuration that would be used, as JSON, and exit.
    #[arg(long)]
    print_config: bool,
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
}

#[derive(clap::Args)]
struct BetaSweepArgs {
    /// A fixture or built-in example (default `figure1-offline`).
    fixture: Option<String>,
    /// The β̂ grid as `from:to:steps` (overrides the config's; default 0:1.5:60).
    #[arg(long)]
    beta_hat: Option<String>,
    /// The β values, comma-separated (overrides the config's; default 0.25,0.5,0.75,1).
    #[arg(long)]
    beta: Option<String>,
    /// A JSON file with the sweep's configuration (`SweepConfig`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// How π is read off f (default greedy).
    #[arg(long, value_enum)]
    policy: Option<PolicyArg>,
    #[arg(long)]
    temperature: Option<f64>,
    #[arg(long)]
    print_config: bool,
    #[arg(long, default_value = "target/luc-experiments/beta-sweep")]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
}

pub fn run(a: Args) -> Outcome {
    match a.command {
        ExperimentCommand::Prop2(a) => prop2(a),
        ExperimentCommand::Thm2(a) => thm2(a),
        ExperimentCommand::Lemmas(a) => lemmas(a),
        ExperimentCommand::BetaSweep(a) => beta_sweep(a),
    }
}

/// Proposition 2 on random problems: counts, failing instances written to `--out`.
fn prop2(a: Prop2Args) -> Outcome {
    let Prop2Args {
        run:
            RandomRunArgs {
                instances,
                seed,
                config,
                print_config: print,
                format,
            },
        policy,
        temperature,
        threshold,
        out,
    } = a;
    use luc::experiment::prop2::{self, Prop2Config, ThresholdRule};
    let mut cfg = run_config(config.as_deref(), instances, seed, |c: &mut Prop2Config| {
        (&mut c.instances, &mut c.seed)
    })?;
    cfg.estimation.policy = policy_form(policy, temperature, cfg.estimation.policy)?;
    if let Some(t) = threshold {
        cfg.threshold = match t.as_str() {
            "behaviour-max" | "behavior-max" => ThresholdRule::BehaviourMax,
            "policy-max" => ThresholdRule::PolicyMax,
            v => match v.parse::<f64>() {
                Ok(c) if c.is_finite() && c >= 0.0 => ThresholdRule::Value { c },
                _ => anyhow::bail!(
                    "--threshold: `{t}` is not `behaviour-max`, `policy-max` or a number ≥ 0"
                ),
            },
        };
    }
    if print {
        return print_config(&cfg);
    }
    let bar = indicatif::ProgressBar::new(cfg.instances as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} problems {elapsed} ({per_sec})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let t0 = std::time::Instant::now();
    let report = prop2::run(&cfg, &bar)?;
    bar.finish_and_clear();
    let written = report.write_failures(&out)?;
    match format {
        Format::Md => {
            println!(
                "# Proposition 2 on {} random problems (seed {})\n",
                cfg.instances, cfg.seed
            );
            print!("{}", report.table());
            println!(
                "\n{} files of failing instances (fixture + certificate) in {} ({:.1} s).",
                written.len(),
                out.display(),
                t0.elapsed().as_secs_f64()
            );
        }
        Format::Json => print_json(&report)?,
    }
    exit(if report.refuted() { 1 } else { 0 })
}

/// Theorem 2's bound measured on random problems.
fn thm2(a: RandomRunArgs) -> Outcome {
    let RandomRunArgs {
        instances,
        seed,
        config,
        print_config: print,
        format,
    } = a;
    use luc::experiment::thm2::{self, Thm2Config};
    let cfg = run_config(config.as_deref(), instances, seed, |c: &mut Thm2Config| {
        (&mut c.instances, &mut c.seed)
    })?;
    if print {
        return print_config(&cfg);
    }
    let t0 = std::time::Instant::now();
    let report = thm2::run(&cfg)?;
    match format {
        Format::Md => {
            print!("{}", thm2::markdown(&report));
            println!("\n({:.1} s)", t0.elapsed().as_secs_f64());
        }
        Format::Json => print_json(&report)?,
    }
    exit(if thm2::refuted(&report) { 1 } else { 0 })
}

/// The appendix lemmas decided on random problems.
fn lemmas(a: RandomRunArgs) -> Outcome {
    let RandomRunArgs {
        instances,
        seed,
        config,
        print_config: print,
        format,
    } = a;
    use luc::experiment::lemmas::{self, LemmasConfig};
    let cfg = run_config(
        config.as_deref(),
        instances,
        seed,
        |c: &mut LemmasConfig| (&mut c.instances, &mut c.seed),
    )?;
    if print {
        return print_config(&cfg);
    }
    let report = lemmas::run(&cfg)?;
    // One write of the whole report.
    let text = match format {
        Format::Md => lemmas::markdown(&report),
        Format::Json => serde_json::to_string_pretty(&report)? + "\n",
    };
    print!("{text}");
    exit(if lemmas::refuted(&report) { 1 } else { 0 })
}

/// The β̂ × β sweep on one fixture, written to `--out`.
fn beta_sweep(a: BetaSweepArgs) -> Outcome {
    let BetaSweepArgs {
        fixture,
        beta_hat,
        beta,
        config,
        policy,
        temperature,
        print_config: print,
        out,
        format,
    } = a;
    use luc::experiment::beta_sweep::{self, SweepConfig};
    let mut cfg: SweepConfig = read_config(config.as_deref())?;
    if let Some(g) = beta_hat {
        let parts: Vec<&str> = g.split(':').collect();
        let bad = || anyhow::anyhow!("--beta-hat: `{g}` is not `from:to:steps`");
        let [a, b, n] = parts.as_slice() else {
            return Err(bad());
        };
        cfg.beta_hat = (
            a.parse().map_err(|_| bad())?,
            b.parse().map_err(|_| bad())?,
            n.parse().map_err(|_| bad())?,
        );
    }
    if let Some(b) = beta {
        cfg.beta = b
            .split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .map_err(|_| anyhow::anyhow!("--beta: `{x}` is not a number"))
            })
            .collect::<anyhow::Result<_>>()?;
    }
    cfg.estimation.policy = policy_form(policy, temperature, cfg.estimation.policy)?;
    if print {
        return print_config(&cfg);
    }
    let name = fixture.as_deref().unwrap_or("figure1-offline");
    let report = match load(Some(name))? {
        AnyInstance::Exact(i) => beta_sweep::run(&i, &cfg)?,
        AnyInstance::Float(i) => beta_sweep::run(&i, &cfg)?,
    };
    let md = report.markdown();
    let json = serde_json::to_string_pretty(&report)? + "\n";
    let svg = report.svg()?;
    write_all(
        &out,
        "--out",
        &[
            ("sweep.md", md.as_bytes()),
            ("sweep.json", json.as_bytes()),
            ("sweep.svg", svg.as_bytes()),
        ],
    )?;
    match format {
        Format::Md => {
            print!("{md}");
            println!(
                "\nWritten: sweep.md, sweep.json, sweep.svg in {}",
                out.display()
            );
        }
        Format::Json => print!("{json}"),
    }
    super::success()
}

/// The configuration of a random-instance run: the file (if any) onto the defaults, then
/// `--instances` and `--seed` over the fields `fields` names.
fn run_config<T: serde::de::DeserializeOwned + serde::Serialize + Default>(
    config: Option<&Path>,
    instances: Option<usize>,
    seed: Option<u64>,
    fields: fn(&mut T) -> (&mut usize, &mut u64),
) -> anyhow::Result<T> {
    let mut cfg: T = read_config(config)?;
    let (n, s) = fields(&mut cfg);
    if let Some(v) = instances {
        *n = v;
    }
    if let Some(v) = seed {
        *s = v;
    }
    Ok(cfg)
}
