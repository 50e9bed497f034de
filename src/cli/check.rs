//! `luc check`: the exact certificate of a fixture (Definitions 1–3, Theorem 1, Lemma 2,
//! Propositions 1 and 3).

use super::{Format, Outcome, Reading, exit, load, write_atomic};
use luc::certificate::{Evidence, OutputFormat, Report, certify_with, render};
use luc::fixture::{self as fixture, AnyInstance, parse_cli_threshold};
use luc::mdp::Instance;
use luc::num::Scalar;
use luc::theory::Settings;
use luc::timing::Phases;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Check Definitions 1–3, Theorem 1, Lemma 2, Propositions 1 and 3 on a fixture and print the
/// certificate. Exit 0: the policy is reliable and Lyapunov; 1: a claim about it fails or is
/// undecided; 2: bad input.
#[derive(clap::Args)]
pub struct Args {
    /// A `luc-mdp/1` JSON file, or the name of a built-in example (`luc fixtures`). Default:
    /// the built-in `figure1-lyapunov`.
    fixture: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
    /// The threshold c of Definition 1 (overrides the fixture's), e.g. `1/2` or `0.5`.
    #[arg(long)]
    threshold: Option<String>,
    /// Tolerance of f64 comparisons (exact fixtures ignore it).
    #[arg(long, default_value_t = Settings::default().tolerance)]
    tolerance: f64,
    /// What "s ∈ D" means (overrides the fixture's `dataset_states`).
    #[arg(long, value_enum)]
    dataset_states: Option<Reading>,
    /// Trajectory length for Lemma 2 and Proposition 3 (overrides the fixture's; at most 64).
    #[arg(long)]
    horizon: Option<usize>,
    /// Write the certificate to this file (atomically) instead of standard output.
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// How much evidence the JSON certificate carries: `bounded` (counts for every set, the
    /// first --evidence-limit items of each list, counterexample trajectories whole) or `full`
    /// (every list).
    #[arg(long, value_enum, default_value = "bounded")]
    evidence: EvidenceArg,
    /// Items per list in bounded evidence.
    #[arg(long, default_value_t = luc::certificate::EVIDENCE_LIMIT)]
    evidence_limit: usize,
    /// Print where the time and memory went, phase by phase (read, parse, build, each claim,
    /// render, write), to standard error.
    #[arg(long)]
    timings: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum EvidenceArg {
    Bounded,
    Full,
}

pub fn run(a: Args) -> Outcome {
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        anyhow::bail!("--tolerance: {} must be a finite number ≥ 0", a.tolerance);
    }
    if let Some(h) = a.horizon
        && h > 64
    {
        anyhow::bail!("--horizon: {h} is larger than the maximum 64");
    }
    let mut phases = Phases::new();
    let inst = match a.fixture.as_deref().map(Path::new) {
        Some(p) if a.timings && p.exists() => load_phased(p, &mut phases)?,
        _ => phases.time("read, parse, build", || load(a.fixture.as_deref()))?,
    };
    match inst {
        AnyInstance::Exact(i) => check(i, &a, phases),
        AnyInstance::Float(i) => check(i, &a, phases),
    }
}

/// [`luc::fixture::load`] with each stage as its own phase.
fn load_phased(path: &Path, phases: &mut Phases) -> anyhow::Result<AnyInstance> {
    let text = luc::io::read_to_string_bounded(path)?;
    phases.mark("read");
    let file = path.display().to_string();
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("fixture");
    let raw = fixture::parse_raw(&text, &file)?;
    drop(text);
    phases.mark("parse");
    let inst = fixture::build_any(raw, &file, stem)?;
    phases.mark("build");
    Ok(inst)
}

fn check<S: Scalar>(mut inst: Instance<S>, a: &Args, mut phases: Phases) -> Outcome {
    if let Some(t) = &a.threshold {
        let c: S = parse_cli_threshold(t, "--threshold")?;
        inst.threshold = Some(c);
    }
    if let Some(d) = a.dataset_states {
        inst.dataset_states = d.into();
    }
    if let Some(h) = a.horizon {
        inst.horizon = Some(h);
    }
    let settings = Settings {
        tolerance: a.tolerance,
        ..Settings::default()
    };
    let evidence = match (a.evidence, a.evidence_limit) {
        (EvidenceArg::Full, _) => Evidence::Full,
        (EvidenceArg::Bounded, k) => Evidence::Bounded(k),
    };
    let report: Report<S> = certify_with(&inst, &settings, evidence, &mut phases)?;
    let text = render(
        &inst,
        &report,
        match a.format {
            Format::Json => OutputFormat::Json,
            Format::Md => OutputFormat::Markdown,
        },
    );
    phases.mark("render");
    match &a.output {
        Some(p) => {
            write_atomic(p, text.as_bytes())?;
            // Re-check what landed on disk: the same bytes, and (for JSON) a certificate again.
            let back = std::fs::read(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            if back != text.as_bytes() {
                anyhow::bail!(
                    "{}: the written certificate does not read back identically",
                    p.display()
                );
            }
            if matches!(a.format, Format::Json) {
                let v: serde_json::Value = serde_json::from_slice(&back)?;
                if v.get("format").and_then(|f| f.as_str()) != Some(luc::certificate::FORMAT) {
                    anyhow::bail!("{}: the written file is not a certificate", p.display());
                }
            }
        }
        None => {
            let mut out = std::io::stdout().lock();
            // A closed pipe (e.g. `| head`) is not an error of the check.
            let _ = out.write_all(text.as_bytes());
        }
    }
    phases.mark("write");
    if a.timings {
        eprint!("{}", phases.markdown());
    }
    exit(report.certificate.summary.exit_code as u8)
}
