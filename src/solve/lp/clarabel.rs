//! The clarabel backend of [`super::solve`]: the primal LP of the module doc as a conic program
//! (`theory/lp.md`, "The primal LP"), solved by clarabel's interior point method.
//!
//! clarabel takes `min qᵀx` s.t. `Ax + s = b`, `s ∈ K`: the flow rows in the zero cone, the ζ
//! rows and `−x ≤ 0` in the non-negative cone. Its duals `z` are the LP's `v` (flow rows) and
//! `μ` (ζ rows) with the signs of the dual LP: `A_flowᵀv + A_ζᵀμ ≥ r`, `μ ≥ 0`.

use super::{FloatLp, LpData, LpKind, LpSettings, LpShape, LpSolution, Solver, kind_name};
use crate::error::{Error, Result};

/// Solves one LP with clarabel. A status other than `Solved` is an error naming it.
pub(super) fn solve(data: &LpData, shape: &LpShape, settings: &LpSettings) -> Result<LpSolution> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
    };
    let lp = FloatLp::new(data, shape)?;
    let (nrow, nz, nv) = (lp.nrow, lp.nz, lp.cols.len());
    // Columns of A: flow rows [0, nrow), ζ rows [nrow, nrow+nz), x ≥ 0 rows after.
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for (j, col) in lp.cols.iter().enumerate() {
        for &(i, v) in col {
            rowval.push(i);
            nzval.push(v);
        }
        rowval.push(nrow + nz + j);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let mtot = nrow + nz + nv;
    let a_mat = CscMatrix::new(mtot, nv, colptr, rowval, nzval);
    let p_mat = CscMatrix::<f64>::zeros((nv, nv));
    let mut b = lp.rho0.clone();
    b.resize(mtot, 0.0);
    let mut cones = vec![ZeroConeT(nrow)];
    if nz + nv > 0 {
        cones.push(NonnegativeConeT(nz + nv));
    }
    let tol = settings.tolerance;
    let st = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(settings.max_iter)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .build()
        .map_err(|e| Error::Usage(format!("LP settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p_mat, &lp.cost, &a_mat, &b, &cones, st)
        .map_err(|e| Error::Unsupported(format!("{}: clarabel rejected the LP: {e}", data.name)))?;
    solver.solve();
    let sol = &solver.solution;
    let status = format!("{:?}", sol.status);
    if sol.status != SolverStatus::Solved {
        return Err(Error::Unsupported(format!(
            "{}: the {} LP was not solved: clarabel status {status} after {} iterations",
            data.name,
            kind_name(shape.kind),
            sol.iterations
        )));
    }
    let region = (shape.kind == LpKind::Reliable).then(|| shape.rows.clone());
    Ok(LpSolution {
        kind: shape.kind,
        solver: Solver::Clarabel,
        status,
        iterations: sol.iterations,
        value: -sol.obj_val,
        region,
        starts: shape.starts.clone(),
        x: shape
            .pairs
            .iter()
            .zip(&sol.x)
            .map(|(&(s, a), &x)| (s, a, x))
            .collect(),
        v: shape
            .rows
            .iter()
            .zip(&sol.z)
            .map(|(&s, &z)| (s, z))
            .collect(),
        mu: shape
            .zeta_rows
            .iter()
            .zip(&sol.z[nrow..nrow + nz])
            .map(|(&s, &z)| (s, z))
            .collect(),
    })
}
