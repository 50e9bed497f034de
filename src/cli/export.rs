//! `luc export`: the Markov chain a fixture's policy induces, for an independent model checker.

use super::{Outcome, Reading, load, success, write_atomic};
use clap::ValueEnum;
use luc::export::{PrismOptions, Undecided, drn_any, prism_any, properties_file};
use luc::fixture::{AnyInstance, parse_cli_threshold};
use std::path::PathBuf;

/// Export the Markov chain induced by the fixture's policy for an independent model checker:
/// a PRISM `dtmc` or Storm's explicit DRN format, with the label `reliable` on G and the
/// dataset states in G as initial states, so that Def. 2 is `P>=1 [ G "reliable" ]` in every
/// initial state (theory/export-prism.md). The DRN file also carries ζ(s,π) as the state
/// reward `zeta`, so `luc check FILE.drn --gamma γ --threshold c` reads it back.
#[derive(clap::Args)]
pub struct Args {
    /// A `luc-mdp/1` file or a built-in example.
    fixture: String,
    /// `prism` (the PRISM language) or `drn` (Storm's explicit format: exact rationals when
    /// the fixture is exact, doubles otherwise).
    #[arg(long, value_enum, default_value = "prism")]
    format: ExportFormat,
    /// The threshold c (overrides the fixture's).
    #[arg(long)]
    threshold: Option<String>,
    /// What "s ∈ D" means (overrides the fixture's).
    #[arg(long, value_enum)]
    dataset_states: Option<Reading>,
    /// f64 states whose membership in G is within the tolerance: refuse (default), inside,
    /// outside.
    #[arg(long, default_value = "refuse")]
    undecided: String,
    /// Write the model to this file (atomically) instead of standard output.
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// Also write the property file (`filter(forall, P>=1 [ G "reliable" ], "init")`) here.
    #[arg(long)]
    properties: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ExportFormat {
    Prism,
    Drn,
}

pub fn run(a: Args) -> Outcome {
    let undecided = Undecided::parse(&a.undecided).ok_or_else(|| {
        anyhow::anyhow!(
            "--undecided: `{}` is not refuse, inside or outside",
            a.undecided
        )
    })?;
    let mut inst = load(Some(&a.fixture))?;
    if let Some(t) = &a.threshold {
        match &mut inst {
            AnyInstance::Exact(i) => i.threshold = Some(parse_cli_threshold(t, "--threshold")?),
            AnyInstance::Float(i) => i.threshold = Some(parse_cli_threshold(t, "--threshold")?),
        }
    }
    let opts = PrismOptions {
        reading: a.dataset_states.map(Into::into),
        undecided,
        ..Default::default()
    };
    let model = match a.format {
        ExportFormat::Prism => prism_any(&inst, &opts)?,
        ExportFormat::Drn => drn_any(&inst, &opts)?,
    };
    for w in &model.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(s) = model.sentinel {
        eprintln!(
            "note: D ∩ G is empty (Def. 2 holds vacuously); the model's only initial \
             state is the sentinel s={s}"
        );
    }
    match &a.output {
        Some(p) => write_atomic(p, model.text.as_bytes())?,
        None => print!("{}", model.text),
    }
    if let Some(p) = &a.properties {
        write_atomic(p, properties_file().as_bytes())?;
    }
    success()
}
