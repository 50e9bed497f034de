//! The HiGHS backend of [`super::solve`] (the `highs` feature): the same primal LP as the
//! clarabel backend (`theory/lp.md`, "The primal LP" and "HiGHS"), passed column by column to
//! HiGHS and solved by its interior point method with crossover below
//! [`super::PDLP_PAIRS`] variables and by PDLP (first order, no factorisation) from there on,
//! or by the method asked for (`--highs-method`; dual simplex too).
//!
//! HiGHS takes `min costᵀx` s.t. `lower ≤ Ax ≤ upper`, `x ≥ 0`: the flow rows with
//! `lower = upper = ρ₀`, the ζ rows with `(−∞, 0]`. For a minimisation its row duals `y` satisfy
//! `cost − Aᵀy ≥ 0` on the columns at their lower bound (`y ≤ 0` on a `≤` row), so the duals of
//! the LP in the orientation of the module doc (maximise `rᵀx`, `cost = −r`) are `v = −y_flow`
//! and `μ = −y_ζ ≥ 0`: `A_flowᵀv + A_ζᵀμ ≥ r`.

use super::{FloatLp, LpData, LpKind, LpSettings, LpShape, LpSolution, Solver, kind_name};
use crate::error::{Error, Result};
use highs::{ColProblem, HighsModelStatus, Sense};

/// Solves one LP with HiGHS. A model status other than `Optimal` is an error naming it.
pub(super) fn solve(data: &LpData, shape: &LpShape, settings: &LpSettings) -> Result<LpSolution> {
    let lp = FloatLp::new(data, shape)?;
    let (nrow, nz) = (lp.nrow, lp.nz);
    let mut pb = ColProblem::new();
    let mut rows: Vec<highs::Row> = Vec::with_capacity(nrow + nz);
    for &b in &lp.rho0 {
        rows.push(pb.add_row(b..=b));
    }
    for _ in 0..nz {
        rows.push(pb.add_row(..=0.0));
    }
    for (col, &cost) in lp.cols.iter().zip(&lp.cost) {
        pb.add_column(cost, 0.0.., col.iter().map(|&(i, v)| (rows[i], v)));
    }
    let mut model = pb
        .try_optimise(Sense::Minimise)
        .map_err(|e| Error::Unsupported(format!("{}: HiGHS rejected the LP: {e:?}", data.name)))?;
    let method = settings.highs_method.option(lp.cols.len());
    let set = |model: &mut highs::Model, name: &str, value: f64| {
        model
            .try_set_option(name, value)
            .map_err(|_| Error::Usage(format!("LP settings: HiGHS rejected {name} = {value}")))
    };
    model
        .try_set_option("solver", method)
        .map_err(|_| Error::Usage(format!("LP settings: HiGHS rejected solver = {method}")))?;
    set(
        &mut model,
        "primal_feasibility_tolerance",
        settings.tolerance,
    )?;
    set(&mut model, "dual_feasibility_tolerance", settings.tolerance)?;
    // PDLP stops on a relative duality gap (default 1e-7: at 10⁵ states its gap, 1.2e-7 absolute,
    // failed `luc verify`'s 1e-7); the same tolerance as the feasibility ones, at least HiGHS's
    // minimum 1e-10.
    set(
        &mut model,
        "pdlp_optimality_tolerance",
        settings.tolerance.max(1e-10),
    )?;
    let solved = model.try_solve().map_err(|e| {
        Error::Unsupported(format!(
            "{}: the {} LP was not solved: HiGHS returned {e:?}",
            data.name,
            kind_name(shape.kind)
        ))
    })?;
    let status = solved.status();
    let iterations = solved.simplex_iteration_count()
        + solved.ipm_iteration_count()
        + solved.crossover_iteration_count()
        + solved.pdlp_iteration_count();
    if status != HighsModelStatus::Optimal {
        return Err(Error::Unsupported(format!(
            "{}: the {} LP was not solved: HiGHS status {status:?} after {iterations} iterations",
            data.name,
            kind_name(shape.kind),
        )));
    }
    let sol = solved.get_solution();
    let (x, y) = (sol.columns(), sol.dual_rows());
    let region = (shape.kind == LpKind::Reliable).then(|| shape.rows.clone());
    Ok(LpSolution {
        kind: shape.kind,
        solver: Solver::Highs,
        status: format!("{status:?} ({method})"),
        iterations: u32::try_from(iterations).unwrap_or(u32::MAX),
        value: -solved.objective_value(),
        region,
        starts: shape.starts.clone(),
        x: shape
            .pairs
            .iter()
            .zip(x)
            .map(|(&(s, a), &x)| (s, a, x))
            .collect(),
        v: shape
            .rows
            .iter()
            .zip(&y[..nrow])
            .map(|(&s, &y)| (s, -y))
            .collect(),
        mu: shape
            .zeta_rows
            .iter()
            .zip(&y[nrow..nrow + nz])
            .map(|(&s, &y)| (s, -y))
            .collect(),
    })
}
