//! `luc lp`: the occupancy-measure LPs of a fixture through clarabel or HiGHS, as a certificate.

use super::{Format, Outcome, load, success, write_all, write_atomic};
use clap::ValueEnum;
use luc::fixture::AnyInstance;
use luc::solve::lp::{HighsMethod, LpSettings, SolverChoice, Starts, certify_lp, lp_mps};
use std::path::PathBuf;

/// The LPs of a fixture's MDP through clarabel or HiGHS: the optimal return (occupancy-measure LP)
/// and the best return of a policy that never leaves its reliable region (on W, the largest
/// invariant subset of G), their difference (the price of reliability), with primal and
/// dual solutions in a certificate for `luc verify`. Exit 0 solved, 2 bad input or a solver
/// failure (named).
#[derive(clap::Args)]
pub struct Args {
    /// A `luc-mdp/1` file or a built-in example (needs `reward`; the reliable LP needs
    /// `threshold`).
    fixture: String,
    /// ρ₀: uniform on the dataset states (default) or on all states (intersected with W).
    #[arg(long, value_enum, default_value = "dataset")]
    starts: StartsArg,
    /// Skip the reliable LP.
    #[arg(long)]
    no_reliable: bool,
    /// clarabel's iteration limit.
    #[arg(long, default_value_t = LpSettings::default().max_iter)]
    max_iter: u32,
    /// The solver: clarabel (interior point, pure Rust), highs (HiGHS; needs the `highs`
    /// feature), or auto: HiGHS from 4000 variables x(s,a) on when built in, clarabel otherwise.
    #[arg(long, value_enum, default_value = "auto")]
    solver: SolverArg,
    /// HiGHS's method: auto (ipm below 20000 variables, pdlp from there on), simplex (dual
    /// simplex), ipm (interior point, then crossover to a vertex) or pdlp (first order: no
    /// factorisation, so it scales, at a lower accuracy).
    #[arg(long, value_enum, default_value = "auto")]
    highs_method: HighsMethodArg,
    /// Write each LP as the solvers get it (minimise −rᵀx, f64) in free MPS format to
    /// DIR/optimal.mps and DIR/reliable.mps (atomically), for other solvers to read, and stop
    /// there: nothing is solved.
    #[arg(long, value_name = "DIR")]
    mps: Option<PathBuf>,
    /// md: a summary; json: the certificate.
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
    /// Write the certificate (JSON) to this file (atomically); the summary still prints.
    #[arg(long, short)]
    output: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum StartsArg {
    Dataset,
    All,
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    Auto,
    Clarabel,
    Highs,
}

#[derive(Clone, Copy, ValueEnum)]
enum HighsMethodArg {
    Auto,
    Simplex,
    Ipm,
    Pdlp,
}

pub fn run(a: Args) -> Outcome {
    let settings = LpSettings {
        starts: match a.starts {
            StartsArg::Dataset => Starts::Dataset,
            StartsArg::All => Starts::All,
        },
        reliable: !a.no_reliable,
        max_iter: a.max_iter,
        solver: match a.solver {
            SolverArg::Auto => SolverChoice::Auto,
            SolverArg::Clarabel => SolverChoice::Clarabel,
            SolverArg::Highs => SolverChoice::Highs,
        },
        highs_method: match a.highs_method {
            HighsMethodArg::Auto => HighsMethod::Auto,
            HighsMethodArg::Simplex => HighsMethod::Simplex,
            HighsMethodArg::Ipm => HighsMethod::Ipm,
            HighsMethodArg::Pdlp => HighsMethod::Pdlp,
        },
        ..Default::default()
    };
    let inst = load(Some(&a.fixture))?;
    if let Some(dir) = &a.mps {
        let files = match &inst {
            AnyInstance::Exact(i) => lp_mps(i, &settings)?,
            AnyInstance::Float(i) => lp_mps(i, &settings)?,
        };
        let files: Vec<(&str, &[u8])> = files
            .iter()
            .map(|(name, text)| (*name, text.as_bytes()))
            .collect();
        write_all(dir, "--mps", &files)?;
        for (name, _) in &files {
            println!("wrote {}", dir.join(name).display());
        }
        return success();
    }
    let cert = match &inst {
        AnyInstance::Exact(i) => certify_lp(i, &settings)?,
        AnyInstance::Float(i) => certify_lp(i, &settings)?,
    };
    let json = serde_json::to_string_pretty(&cert)? + "\n";
    if let Some(p) = &a.output {
        write_atomic(p, json.as_bytes())?;
    }
    match a.format {
        Format::Json if a.output.is_none() => print!("{json}"),
        _ => print!("{}", cert.markdown()),
    }
    success()
}
