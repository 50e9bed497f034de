//! `luc verify`: re-checks an LP certificate of `luc lp` from the file alone, exactly.

use super::{Format, Outcome, exit, print_json};
use luc::solve::lp::{LpCertificate, VERIFY_TOLERANCE, verify};
use std::path::PathBuf;

/// Re-check an LP certificate of `luc lp` from the file alone, in exact arithmetic: the
/// structure (W, pairs, ρ₀), primal and dual feasibility, the duality gap, and a proved
/// interval for the optimum. Exit 0 accepted, 1 rejected, 2 unreadable.
#[derive(clap::Args)]
pub struct Args {
    certificate: PathBuf,
    /// Largest residual, gap and interval width accepted.
    #[arg(long, default_value_t = VERIFY_TOLERANCE)]
    tol: f64,
    #[arg(long, value_enum, default_value = "md")]
    format: Format,
}

pub fn run(a: Args) -> Outcome {
    let path = a.certificate.display();
    let text = luc::io::read_to_string_bounded(&a.certificate)?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let cert: LpCertificate = serde_path_to_error::deserialize(de)
        .map_err(|e| anyhow::anyhow!("{path}: {}: {}", e.path(), e.inner()))?;
    let report = verify(&cert, a.tol).map_err(|e| anyhow::anyhow!("{path}: {e}"))?;
    match a.format {
        Format::Json => print_json(&report)?,
        Format::Md => print!("{}", report.markdown()),
    }
    exit(if report.accepted { 0 } else { 1 })
}
