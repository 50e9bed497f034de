//! Linear programs of a discounted MDP through clarabel, with certificates that a third party
//! re-checks in exact arithmetic (`luc lp`, `luc verify`; `theory/lp.md`).
//!
//! * **The primal LP (occupancy measures).** With the project's convention (no (1−γ)
//!   normalisation, `theory/conventions.md`) and a start distribution ρ₀:
//!   `max Σ r(s,a) x(s,a)` s.t. `Σ_a x(s',a) − γ Σ_{s,a} P(s'|s,a) x(s,a) = ρ₀(s')` for every
//!   state `s'`, `x ≥ 0`. Its optimum is `Σ ρ₀(s) V*(s)`, and its dual
//!   `min Σ ρ₀(s) v(s)` s.t. `v(s) ≥ r(s,a) + γ Σ P(s'|s,a) v(s')` has `v = V*` where `ρ₀ > 0`.
//! * **The price of reliability.** `W` is the largest set of states such that every `s ∈ W` has a
//!   non-empty set `B_W(s) = { a : supp P(·|s,a) ⊆ W }` with `min_{a∈B_W(s)} ζ(s,a) ≤ c`. A
//!   policy keeps every state it reaches from ρ₀'s support inside its own reliable region
//!   `G_f(π) = { s : ζ(s,π) ≤ c }` (Def. 1, Def. 2) iff it plays only actions of `B_W` and has
//!   `ζ(s,π) ≤ c` on the states it reaches, and those states lie in `W` (the reached set has
//!   the defining property, and `W` is the union of all sets that have it). So the best return of
//!   such a policy is the LP restricted to the pairs `(s, a ∈ B_W(s))` with the extra rows
//!   `Σ_a (ζ(s,a) − c) x(s,a) ≤ 0` (ζ(s,π) ≤ c times the occupancy of `s`); its dual is
//!   `min ρ₀ᵀv` s.t. `v(s) − γ Σ P v + μ(s)(ζ(s,a) − c) ≥ r(s,a)`, `μ ≥ 0`.
//!
//! Both share ρ₀: uniform on the start states `S₀` (the dataset states under the instance's
//! reading, or all states), intersected with `W` when the reliable LP is solved, so the two optima
//! are comparable. Data are exact rationals (a double is a dyadic rational); clarabel solves in
//! f64; [`verify`] re-derives `W`, the pairs and ρ₀ from the certificate's data and then checks
//! primal feasibility, dual feasibility and the duality gap exactly, and proves an interval
//! `[lower, upper]` for the optimum: `lower` bounds the value of the policy read off the primal
//! solution (repaired to satisfy the ζ rows exactly) from below, `rᵀx̃ − max|r|·‖e‖₁/(1−γ)` with
//! `e` the exact flow residual of its occupancy `x̃`; `upper` is the dual objective after an exact
//! shift `v + δ/(1−γ)` that makes the dual feasible. Both are linear in the size of the LP.

use crate::error::{Error, Result};
use crate::mdp::{DatasetStates, Instance, dataset_states};
use crate::num::{Rational, Scalar, fmt_rational, parse_rational, rational_to_f64};
use num_traits::{One, Signed, Zero};
use serde::{Deserialize, Serialize};
use serde_json::Value;

mod clarabel;
#[cfg(feature = "highs")]
mod highs;

/// The certificate format tag.
pub const FORMAT: &str = "luc-lp-certificate/1";

/// Where ρ₀ puts its mass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Starts {
    /// Uniform on the dataset states (the instance's reading of "s ∈ D"); the default.
    Dataset,
    /// Uniform on all states.
    All,
}

/// Solver settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LpSettings {
    pub starts: Starts,
    /// Solve the reliable LP too (needs the instance's threshold `c`). Default true.
    pub reliable: bool,
    /// The solver's gap and feasibility tolerances (clarabel's; HiGHS's primal and dual
    /// feasibility tolerances). Default 1e-10.
    pub tolerance: f64,
    /// clarabel's iteration limit. Default 200 (HiGHS keeps its own limits).
    pub max_iter: u32,
    /// Which solver (default: by size).
    pub solver: SolverChoice,
    /// HiGHS's method (the `highs` feature). Default: by size.
    pub highs_method: HighsMethod,
}

/// HiGHS's LP methods (its `solver` option).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HighsMethod {
    /// Interior point below [`PDLP_PAIRS`] variables, PDLP from there on (`BENCHMARKS.md`: IPX
    /// and crossover took 1.0 s at 1000 states but 282 s at 10⁴, PDLP 37.6 s at 10⁴).
    #[default]
    Auto,
    /// Dual simplex: a vertex, so `x`, `v` and `μ` are exact basic solutions up to rounding.
    Simplex,
    /// Interior point (IPX) followed by crossover to a vertex.
    Ipm,
    /// PDLP, a first-order method: matrix-vector products only, low accuracy.
    Pdlp,
}

/// From this many variables on, [`HighsMethod::Auto`] takes PDLP: the interior point method's
/// basis factorisations fill in on random transitions like clarabel's.
pub const PDLP_PAIRS: usize = 20_000;

impl HighsMethod {
    /// The value of HiGHS's `solver` option for an LP with `pairs` variables.
    pub fn option(self, pairs: usize) -> &'static str {
        match self {
            HighsMethod::Auto if pairs >= PDLP_PAIRS => "pdlp",
            HighsMethod::Auto => "ipm",
            HighsMethod::Simplex => "simplex",
            HighsMethod::Ipm => "ipm",
            HighsMethod::Pdlp => "pdlp",
        }
    }
}

impl Default for LpSettings {
    fn default() -> Self {
        LpSettings {
            starts: Starts::Dataset,
            reliable: true,
            tolerance: 1e-10,
            max_iter: 200,
            solver: SolverChoice::Auto,
            highs_method: HighsMethod::Auto,
        }
    }
}

/// The LP data, exact: everything [`verify`] needs, written into the certificate.
#[derive(Clone, Debug)]
pub struct LpData {
    pub name: String,
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub gamma: Rational,
    /// `r(s,a)`, row-major.
    pub reward: Vec<Rational>,
    /// `P(·|s,a)` per pair, row-major: `(successor, probability)`.
    pub trans: Vec<Vec<(usize, Rational)>>,
    /// `ζ(s,a)`, row-major.
    pub zeta: Vec<Rational>,
    pub threshold: Option<Rational>,
    /// The dataset states (sorted) under `reading`.
    pub dataset_states: Vec<usize>,
    pub reading: DatasetStates,
}

fn exact<S: Scalar>(x: &S, what: &str) -> Result<Rational> {
    x.to_rational()
        .ok_or_else(|| Error::Unsupported(format!("{what}: not a finite number")))
}

impl LpData {
    /// The LP data of an instance: its MDP, `reward` (required), ζ and threshold, made exact.
    pub fn from_instance<S: Scalar>(inst: &Instance<S>) -> Result<LpData> {
        let mdp = &inst.mdp;
        let (n, m) = (mdp.n_states, mdp.n_actions);
        let Some(r) = &mdp.reward else {
            return Err(Error::Usage(format!(
                "{}: the LP needs `reward` in the fixture",
                inst.name
            )));
        };
        let reward = r
            .iter()
            .enumerate()
            .map(|(k, x)| exact(x, &format!("reward[{}][{}]", k / m, k % m)))
            .collect::<Result<Vec<_>>>()?;
        let zeta = inst
            .zeta
            .iter()
            .enumerate()
            .map(|(k, x)| exact(x, &format!("zeta[{}][{}]", k / m, k % m)))
            .collect::<Result<Vec<_>>>()?;
        let mut trans = Vec::with_capacity(n * m);
        for s in 0..n {
            for a in 0..m {
                let row = mdp
                    .transitions(s, a)
                    .into_iter()
                    .map(|(t, p)| Ok((t, exact(&p, &format!("P(·|{s},{a})"))?)))
                    .collect::<Result<Vec<_>>>()?;
                trans.push(row);
            }
        }
        let threshold = match &inst.threshold {
            Some(c) => Some(exact(c, "threshold")?),
            None => None,
        };
        Ok(LpData {
            name: inst.name.clone(),
            states: mdp.state_names.clone(),
            actions: mdp.action_names.clone(),
            gamma: exact(&mdp.gamma, "gamma")?,
            reward,
            trans,
            zeta,
            threshold,
            dataset_states: dataset_states(n, &inst.dataset, inst.dataset_states),
            reading: inst.dataset_states,
        })
    }

    pub fn n(&self) -> usize {
        self.states.len()
    }
    pub fn m(&self) -> usize {
        self.actions.len()
    }

    /// Checks the data a certificate carries (shape, γ ∈ [0,1), rows of P summing to 1).
    fn validate(&self) -> Result<()> {
        let (n, m) = (self.n(), self.m());
        let bad = |path: String, msg: &str| Err(Error::invalid("certificate", path, msg));
        if n == 0 || m == 0 {
            return bad("data".into(), "no states or no actions");
        }
        if self.gamma.is_negative() || self.gamma >= Rational::one() {
            return bad("data.gamma".into(), "γ must lie in [0, 1)");
        }
        for (field, len) in [
            ("reward", self.reward.len()),
            ("zeta", self.zeta.len()),
            ("transitions", self.trans.len()),
        ] {
            if len != n * m {
                return bad(format!("data.{field}"), "not |S| × |A| entries");
            }
        }
        for (k, row) in self.trans.iter().enumerate() {
            let mut sum = Rational::zero();
            for (t, p) in row {
                if *t >= n || !p.is_positive() {
                    return bad(
                        format!("data.transitions[{}][{}]", k / m, k % m),
                        "a successor out of range or a non-positive probability",
                    );
                }
                sum += p;
            }
            if sum != Rational::one() {
                return bad(
                    format!("data.transitions[{}][{}]", k / m, k % m),
                    "probabilities do not sum to 1",
                );
            }
        }
        if self.dataset_states.iter().any(|&s| s >= n) {
            return bad("data.dataset_states".into(), "a state out of range");
        }
        Ok(())
    }

    /// `W`, the largest set whose states all have an action that stays in it with `ζ ≤ c`: the
    /// greatest fixed point `νX. { s : ∃a, ζ(s,a) ≤ c ∧ supp P(·|s,a) ⊆ X }` of Proposition 1's
    /// checker ([`crate::theory::prop1::invariant_set`], reused, exact). `None` without a
    /// threshold. The data must be valid (shapes, indices): [`LpData::from_instance`] and the
    /// certificate reader ensure it.
    pub fn invariant_region(&self) -> Option<Vec<bool>> {
        let c = self.threshold.as_ref()?;
        let rows: Vec<Vec<(u32, Rational)>> = self
            .trans
            .iter()
            .map(|r| r.iter().map(|(t, p)| (*t as u32, p.clone())).collect())
            .collect();
        let mdp = crate::mdp::TabularMdp::stochastic(
            self.states.clone(),
            self.actions.clone(),
            self.gamma.clone(),
            rows,
            None,
        );
        Some(crate::theory::prop1::invariant_set(&mdp, &self.zeta, c, 0.0).0)
    }
}

/// A policy on the rows of an LP: per state, `(action, π(a|s))` for the actions it plays.
pub type PolicyRows = Vec<(usize, Vec<(usize, Rational)>)>;

/// [`PolicyRows`] rounded to f64, for reading.
pub type ShownPolicy = Vec<(usize, Vec<(usize, f64)>)>;

/// Which of the two LPs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LpKind {
    /// The unconstrained optimum.
    Optimal,
    /// The best policy that stays inside its reliable region (on `W`).
    Reliable,
}

/// One LP's structure: the variables (pairs), the flow rows (states), the ζ rows and ρ₀.
#[derive(Clone, Debug, PartialEq)]
pub struct LpShape {
    pub kind: LpKind,
    /// The states with a flow row (all states, or `W`).
    pub rows: Vec<usize>,
    /// The variables `x(s,a)`.
    pub pairs: Vec<(usize, usize)>,
    /// The states with a row `Σ_a (ζ(s,a) − c) x(s,a) ≤ 0`.
    pub zeta_rows: Vec<usize>,
    /// The start states (ρ₀ is uniform on them).
    pub starts: Vec<usize>,
}

impl LpShape {
    /// The LP of `kind` on `data` with starts `starts` (before intersecting with `W`).
    pub fn new(data: &LpData, kind: LpKind, starts: Starts) -> Result<LpShape> {
        let (n, m) = (data.n(), data.m());
        let base: Vec<usize> = match starts {
            Starts::Dataset => data.dataset_states.clone(),
            Starts::All => (0..n).collect(),
        };
        let w = match data.invariant_region() {
            Some(w) => w,
            None if kind == LpKind::Optimal => vec![true; n],
            None => {
                return Err(Error::Usage(format!(
                    "{}: the reliable LP needs a `threshold` c",
                    data.name
                )));
            }
        };
        // Both LPs start in S₀ ∩ W when a threshold is given, so their optima are comparable.
        let starts: Vec<usize> = base.into_iter().filter(|&s| w[s]).collect();
        if starts.is_empty() {
            return Err(Error::Unsupported(format!(
                "{}: no start state in W (the largest invariant subset of G): the reliable \
                 problem is empty",
                data.name
            )));
        }
        let mut shape = LpShape {
            kind,
            rows: Vec::new(),
            pairs: Vec::new(),
            zeta_rows: Vec::new(),
            starts,
        };
        let c = data.threshold.clone();
        for s in 0..n {
            if kind == LpKind::Reliable && !w[s] {
                continue;
            }
            shape.rows.push(s);
            let mut above = false;
            for a in 0..m {
                let k = s * m + a;
                if kind == LpKind::Reliable {
                    if !data.trans[k].iter().all(|&(t, _)| w[t]) {
                        continue;
                    }
                    above |= c.as_ref().is_some_and(|c| data.zeta[k] > *c);
                }
                shape.pairs.push((s, a));
            }
            if above {
                shape.zeta_rows.push(s);
            }
        }
        Ok(shape)
    }

    /// ρ₀ on the rows: `1/|starts|` on each start, 0 elsewhere.
    pub fn rho0(&self) -> Vec<Rational> {
        let w = Rational::new(1.into(), (self.starts.len() as u64).into());
        self.rows
            .iter()
            .map(|s| {
                if self.starts.binary_search(s).is_ok() {
                    w.clone()
                } else {
                    Rational::zero()
                }
            })
            .collect()
    }
}

/// The solver that produced a solution, recorded in the certificate ([`verify`] checks every
/// solution the same way, whatever produced it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// clarabel's interior point method (pure Rust, the default build); a certificate without a
    /// `solver` field came from it.
    #[default]
    Clarabel,
    /// HiGHS (the `highs` feature): interior point or PDLP by size, or as asked.
    Highs,
}

impl Solver {
    pub fn name(self) -> &'static str {
        match self {
            Solver::Clarabel => "clarabel",
            Solver::Highs => "highs",
        }
    }
}

/// Which solver `luc lp` uses (`--solver`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverChoice {
    /// clarabel below [`AUTO_HIGHS_PAIRS`] variables, HiGHS from there on when the `highs`
    /// feature is built in (clarabel always without it).
    #[default]
    Auto,
    Clarabel,
    Highs,
}

/// From this many variables `x(s,a)` on, `--solver auto` uses HiGHS (when built in): clarabel's
/// direct factorisation fills in on random transitions and grows roughly cubically, and at 1000
/// states × 4 actions both take about the same time (`BENCHMARKS.md`).
pub const AUTO_HIGHS_PAIRS: usize = 4000;

/// Whether this build has the HiGHS backend (the `highs` feature).
pub const HIGHS_BUILT_IN: bool = cfg!(feature = "highs");

/// The error of asking for HiGHS in a build without it.
fn no_highs() -> Error {
    Error::Usage(
        "--solver highs: this luc was built without the `highs` feature \
         (scripts/native.sh cmake libclang; cargo build --release --features highs)"
            .into(),
    )
}

impl SolverChoice {
    /// The solver for an LP with `pairs` variables; `--solver highs` without the feature is a
    /// usage error naming it.
    pub fn pick(self, pairs: usize) -> Result<Solver> {
        match self {
            SolverChoice::Clarabel => Ok(Solver::Clarabel),
            SolverChoice::Highs if HIGHS_BUILT_IN => Ok(Solver::Highs),
            SolverChoice::Highs => Err(no_highs()),
            SolverChoice::Auto if HIGHS_BUILT_IN && pairs >= AUTO_HIGHS_PAIRS => Ok(Solver::Highs),
            SolverChoice::Auto => Ok(Solver::Clarabel),
        }
    }
}

/// One LP's solution as a solver returned it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LpSolution {
    pub kind: LpKind,
    /// Which solver produced it.
    #[serde(default)]
    pub solver: Solver,
    /// The solver's status (only `Solved` from clarabel and `Optimal` from HiGHS reach a
    /// certificate).
    pub status: String,
    /// clarabel's interior-point iterations; HiGHS's simplex (plus interior-point) iterations.
    pub iterations: u32,
    /// `Σ r x`, the optimum as solved.
    pub value: f64,
    /// The region `W` (reliable LP only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<Vec<usize>>,
    pub starts: Vec<usize>,
    /// `[s, a, x(s,a)]` for every variable.
    pub x: Vec<(usize, usize, f64)>,
    /// `[s, v(s)]`: the dual of each flow row.
    pub v: Vec<(usize, f64)>,
    /// `[s, μ(s)]`: the dual of each ζ row.
    pub mu: Vec<(usize, f64)>,
}

/// One LP in f64, as both backends take it, in the orientation of the primal LP of the module
/// doc: minimise `cost·x` (`cost = −r`) subject to the flow rows `A_flow x = ρ₀` (rows
/// `[0, nrow)`, one per state of `shape.rows`), the ζ rows `A_ζ x ≤ 0` (rows
/// `[nrow, nrow + nz)`, one per state of `shape.zeta_rows`) and `x ≥ 0`.
pub(crate) struct FloatLp {
    pub nrow: usize,
    pub nz: usize,
    /// Per variable (the order of `shape.pairs`): its column, `(row, coefficient)` sorted by row
    /// with repeated rows merged (a self-loop `s → s` gives `1 − γP(s|s,a)`).
    pub cols: Vec<Vec<(usize, f64)>>,
    /// `−r(s,a)` per variable.
    pub cost: Vec<f64>,
    /// ρ₀ on the flow rows.
    pub rho0: Vec<f64>,
}

impl FloatLp {
    pub(crate) fn new(data: &LpData, shape: &LpShape) -> Result<FloatLp> {
        let m = data.m();
        let nrow = shape.rows.len();
        let row_of = |s: usize| shape.rows.binary_search(&s).ok();
        let zrow_of = |s: usize| shape.zeta_rows.binary_search(&s).ok();
        let gamma = rational_to_f64(&data.gamma);
        let c = data.threshold.as_ref().map(rational_to_f64).unwrap_or(0.0);
        let mut cols = Vec::with_capacity(shape.pairs.len());
        let mut cost = Vec::with_capacity(shape.pairs.len());
        for &(s, a) in &shape.pairs {
            let k = s * m + a;
            let mut col: Vec<(usize, f64)> = Vec::with_capacity(data.trans[k].len() + 2);
            if let Some(i) = row_of(s) {
                col.push((i, 1.0));
            }
            for (t, p) in &data.trans[k] {
                let i = row_of(*t).ok_or_else(|| {
                    Error::Unsupported("internal: a pair of the LP leaves its rows".into())
                })?;
                col.push((i, -gamma * rational_to_f64(p)));
            }
            if let Some(i) = zrow_of(s) {
                col.push((nrow + i, rational_to_f64(&data.zeta[k]) - c));
            }
            col.sort_by_key(|e| e.0);
            let mut merged: Vec<(usize, f64)> = Vec::with_capacity(col.len());
            for (i, v) in col {
                match merged.last_mut() {
                    Some(last) if last.0 == i => last.1 += v,
                    _ => merged.push((i, v)),
                }
            }
            cols.push(merged);
            cost.push(-rational_to_f64(&data.reward[k]));
        }
        Ok(FloatLp {
            nrow,
            nz: shape.zeta_rows.len(),
            cols,
            cost,
            rho0: shape.rho0().iter().map(rational_to_f64).collect(),
        })
    }
}

/// The LP's name in messages.
fn kind_name(kind: LpKind) -> &'static str {
    match kind {
        LpKind::Optimal => "optimal",
        LpKind::Reliable => "reliable",
    }
}

/// Solves one LP with `solver`. A status other than optimal is an error naming it.
pub fn solve_with(
    solver: Solver,
    data: &LpData,
    shape: &LpShape,
    settings: &LpSettings,
) -> Result<LpSolution> {
    match solver {
        Solver::Clarabel => clarabel::solve(data, shape, settings),
        #[cfg(feature = "highs")]
        Solver::Highs => highs::solve(data, shape, settings),
        #[cfg(not(feature = "highs"))]
        Solver::Highs => Err(no_highs()),
    }
}

/// Solves one LP with the solver `settings.solver` picks for its size.
pub fn solve(data: &LpData, shape: &LpShape, settings: &LpSettings) -> Result<LpSolution> {
    solve_with(
        settings.solver.pick(shape.pairs.len())?,
        data,
        shape,
        settings,
    )
}

/// The certificate of `luc lp`: the data, both solutions and the price of reliability.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LpCertificate {
    pub format: String,
    pub starts: Starts,
    /// The exact data (numbers as `"p/q"` strings, or JSON numbers read as doubles).
    pub data: Value,
    pub optimal: LpSolution,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reliable: Option<LpSolution>,
    /// Why the reliable LP was not solved, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reliable_skipped: Option<String>,
    /// `optimal.value − reliable.value`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub price_of_reliability: Option<f64>,
    /// The policy of the reliable LP: per state of `W`, `[action, π(a|s)]` (the policy
    /// [`verify`] evaluates for its lower bound, rounded to f64 for reading).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reliable_policy: Option<ShownPolicy>,
}

fn q_json(r: &Rational) -> Value {
    Value::String(fmt_rational(r))
}

fn data_json(d: &LpData) -> Value {
    let m = d.m();
    let rows = |v: &[Rational]| -> Value {
        Value::Array(
            v.chunks(m)
                .map(|row| Value::Array(row.iter().map(q_json).collect()))
                .collect(),
        )
    };
    serde_json::json!({
        "name": d.name,
        "states": d.states,
        "actions": d.actions,
        "gamma": q_json(&d.gamma),
        "reward": rows(&d.reward),
        "transitions": d.trans.chunks(m).map(|row| row.iter().map(|tr| {
            tr.iter().map(|(t, p)| serde_json::json!([t, q_json(p)])).collect::<Vec<_>>()
        }).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "zeta": rows(&d.zeta),
        "threshold": d.threshold.as_ref().map(q_json),
        "dataset_states": d.dataset_states,
        "reading": d.reading.name(),
    })
}

fn num_of(v: &Value, path: &str) -> Result<Rational> {
    let bad = |msg: &str| Error::invalid("certificate", path, msg);
    match v {
        Value::String(s) => parse_rational(s).map_err(|e| bad(&e)),
        Value::Number(x) => x
            .as_f64()
            .and_then(Rational::from_float)
            .ok_or_else(|| bad("not a finite number")),
        _ => Err(bad("expected a number or a \"p/q\" string")),
    }
}

fn data_of(v: &Value) -> Result<LpData> {
    let get = |k: &str| {
        v.get(k)
            .ok_or_else(|| Error::invalid("certificate", format!("data.{k}"), "missing"))
    };
    let strings = |k: &str| -> Result<Vec<String>> {
        serde_json::from_value(get(k)?.clone())
            .map_err(|e| Error::invalid("certificate", format!("data.{k}"), e.to_string()))
    };
    let states = strings("states")?;
    let actions = strings("actions")?;
    let (n, m) = (states.len(), actions.len());
    let table = |k: &str| -> Result<Vec<Rational>> {
        let rows = get(k)?
            .as_array()
            .ok_or_else(|| Error::invalid("certificate", format!("data.{k}"), "not an array"))?;
        let mut out = Vec::new();
        for (s, row) in rows.iter().enumerate() {
            let row = row.as_array().ok_or_else(|| {
                Error::invalid("certificate", format!("data.{k}[{s}]"), "not an array")
            })?;
            if row.len() != m {
                return Err(Error::invalid(
                    "certificate",
                    format!("data.{k}[{s}]"),
                    "not one entry per action",
                ));
            }
            for (a, x) in row.iter().enumerate() {
                out.push(num_of(x, &format!("data.{k}[{s}][{a}]"))?);
            }
        }
        Ok(out)
    };
    let reward = table("reward")?;
    let zeta = table("zeta")?;
    let tr = get("transitions")?
        .as_array()
        .ok_or_else(|| Error::invalid("certificate", "data.transitions", "not an array"))?;
    let mut trans = Vec::new();
    for (s, row) in tr.iter().enumerate() {
        let row = row.as_array().ok_or_else(|| {
            Error::invalid(
                "certificate",
                format!("data.transitions[{s}]"),
                "not an array",
            )
        })?;
        for (a, list) in row.iter().enumerate() {
            let path = format!("data.transitions[{s}][{a}]");
            let list = list
                .as_array()
                .ok_or_else(|| Error::invalid("certificate", &path, "not an array"))?;
            let mut out = Vec::new();
            for (i, e) in list.iter().enumerate() {
                let p = format!("{path}[{i}]");
                let (t, pr) = match e.as_array().map(|e| e.as_slice()) {
                    Some([t, pr]) => (t, pr),
                    _ => return Err(Error::invalid("certificate", &p, "not [state, prob]")),
                };
                let t = t
                    .as_u64()
                    .ok_or_else(|| Error::invalid("certificate", &p, "state not an index"))?;
                out.push((t as usize, num_of(pr, &p)?));
            }
            trans.push(out);
        }
    }
    let threshold = match v.get("threshold") {
        None | Some(Value::Null) => None,
        Some(x) => Some(num_of(x, "data.threshold")?),
    };
    let dataset_states: Vec<usize> = serde_json::from_value(get("dataset_states")?.clone())
        .map_err(|e| Error::invalid("certificate", "data.dataset_states", e.to_string()))?;
    let reading = get("reading")?
        .as_str()
        .and_then(DatasetStates::parse)
        .ok_or_else(|| Error::invalid("certificate", "data.reading", "unknown reading"))?;
    let d = LpData {
        name: v
            .get("name")
            .and_then(|x| x.as_str())
            .unwrap_or("certificate")
            .to_string(),
        states,
        actions,
        gamma: num_of(get("gamma")?, "data.gamma")?,
        reward,
        trans,
        zeta,
        threshold,
        dataset_states,
        reading,
    };
    if d.trans.len() != n * m {
        return Err(Error::invalid(
            "certificate",
            "data.transitions",
            "not |S| × |A| entries",
        ));
    }
    d.validate()?;
    Ok(d)
}

/// The two LPs' shapes: the optimal LP's, and the reliable LP's or why it is not solved. With a
/// reliable LP both start in S₀ ∩ W; without one the optimal LP starts in S₀ itself.
fn shapes(
    data: &LpData,
    settings: &LpSettings,
) -> Result<(LpShape, std::result::Result<LpShape, String>)> {
    let reliable_shape = match (settings.reliable, &data.threshold) {
        (false, _) => Err("not asked for (--no-reliable)".to_string()),
        (true, None) => Err("the instance has no threshold c".to_string()),
        (true, Some(_)) => {
            LpShape::new(data, LpKind::Reliable, settings.starts).map_err(|e| e.to_string())
        }
    };
    let optimal_shape = if reliable_shape.is_ok() {
        LpShape::new(data, LpKind::Optimal, settings.starts)?
    } else {
        let mut plain = data.clone();
        plain.threshold = None;
        LpShape::new(&plain, LpKind::Optimal, settings.starts)?
    };
    Ok((optimal_shape, reliable_shape))
}

/// The LPs `luc lp` solves, as the f64 problems the solvers get ([`FloatLp`]: minimise `−rᵀx`),
/// in free MPS format: `("optimal.mps", …)` and, when it is solved, `("reliable.mps", …)`.
/// Rows `f<s>` (flow, `= ρ₀(s)`) and `z<s>` (ζ, `≤ 0`), columns `x<s>_<a>`, `x ≥ 0`; each
/// number is written as the shortest decimal that reads back as the same double.
pub fn lp_mps<S: Scalar>(
    inst: &Instance<S>,
    settings: &LpSettings,
) -> Result<Vec<(&'static str, String)>> {
    use std::fmt::Write;
    let data = LpData::from_instance(inst)?;
    let (optimal, reliable) = shapes(&data, settings)?;
    let mut out = Vec::new();
    for (file, shape) in [
        ("optimal.mps", Some(optimal)),
        ("reliable.mps", reliable.ok()),
    ] {
        let Some(shape) = shape else { continue };
        let lp = FloatLp::new(&data, &shape)?;
        let row_name = |i: usize| {
            if i < lp.nrow {
                format!("f{}", shape.rows[i])
            } else {
                format!("z{}", shape.zeta_rows[i - lp.nrow])
            }
        };
        let mut t = String::new();
        let _ = writeln!(t, "NAME {}\nROWS\n N obj", kind_name(shape.kind));
        for &s in &shape.rows {
            let _ = writeln!(t, " E f{s}");
        }
        for &s in &shape.zeta_rows {
            let _ = writeln!(t, " L z{s}");
        }
        t.push_str("COLUMNS\n");
        for ((&(s, a), col), &cost) in shape.pairs.iter().zip(&lp.cols).zip(&lp.cost) {
            if cost != 0.0 {
                let _ = writeln!(t, " x{s}_{a} obj {cost:?}");
            }
            for &(i, v) in col {
                let _ = writeln!(t, " x{s}_{a} {} {v:?}", row_name(i));
            }
        }
        t.push_str("RHS\n");
        for (i, &b) in lp.rho0.iter().enumerate() {
            if b != 0.0 {
                let _ = writeln!(t, " rhs {} {b:?}", row_name(i));
            }
        }
        t.push_str("ENDATA\n");
        out.push((file, t));
    }
    Ok(out)
}

/// Solves the optimal LP and (when asked and possible) the reliable LP of an instance, and
/// assembles the certificate.
pub fn certify_lp<S: Scalar>(inst: &Instance<S>, settings: &LpSettings) -> Result<LpCertificate> {
    let data = LpData::from_instance(inst)?;
    let (optimal_shape, reliable_shape) = shapes(&data, settings)?;
    // One solver for both LPs, picked by the size of the larger (the optimal LP has every pair).
    let solver = settings.solver.pick(optimal_shape.pairs.len())?;
    let optimal = solve_with(solver, &data, &optimal_shape, settings)?;
    let (reliable, reliable_policy, skipped) = match reliable_shape {
        Ok(shape) => {
            let sol = solve_with(solver, &data, &shape, settings)?;
            let shown = read_policy(&data, &sol)?
                .iter()
                .map(|(s, row)| {
                    (
                        *s,
                        row.iter().map(|(a, p)| (*a, rational_to_f64(p))).collect(),
                    )
                })
                .collect();
            (Some(sol), Some(shown), None)
        }
        Err(why) => (None, None, Some(why)),
    };
    let price = reliable.as_ref().map(|r| optimal.value - r.value);
    Ok(LpCertificate {
        format: FORMAT.into(),
        starts: settings.starts,
        data: data_json(&data),
        optimal,
        reliable,
        reliable_skipped: skipped,
        price_of_reliability: price,
        reliable_policy,
    })
}

/// The policy of an LP solution, exact: `π(a|s) = x(s,a)⁺ / Σ_b x(s,b)⁺` (the doubles read as
/// exact rationals); at a state with no occupancy the allowed action of least ζ; then, where
/// the ζ row `Σ_a π(a|s)(ζ(s,a) − c) ≤ 0` fails (by rounding), the actions with ζ > c are scaled
/// down just enough, exactly, and their mass moves to that action.
pub fn read_policy(data: &LpData, sol: &LpSolution) -> Result<PolicyRows> {
    let m = data.m();
    let mut out: PolicyRows = Vec::new();
    // The variables of each state, grouped in one pass over x.
    let mut by_state: Vec<Vec<(usize, usize, f64)>> = vec![Vec::new(); data.n()];
    for (j, &e) in sol.x.iter().enumerate() {
        by_state
            .get_mut(e.0)
            .ok_or_else(|| {
                Error::invalid("certificate", format!("x[{j}]"), "a state out of range")
            })?
            .push(e);
    }
    for &(s, _) in &sol.v {
        let mut row: Vec<(usize, Rational)> = Vec::new();
        let pairs = by_state.get(s).map(Vec::as_slice).unwrap_or(&[]);
        if pairs.is_empty() {
            return Err(Error::invalid(
                "certificate",
                format!("x: state {s}"),
                "a state with a flow row has no variable",
            ));
        }
        let mut total = Rational::zero();
        for &(_, a, x) in pairs {
            let x = Rational::from_float(x.max(0.0)).unwrap_or_else(Rational::zero);
            total += &x;
            row.push((a, x));
        }
        // The allowed action of least ζ (lowest index on ties).
        let best = pairs
            .iter()
            .map(|e| e.1)
            .min_by(|&a, &b| {
                data.zeta[s * m + a]
                    .cmp(&data.zeta[s * m + b])
                    .then(a.cmp(&b))
            })
            .unwrap_or(0);
        if total.is_zero() {
            row = vec![(best, Rational::one())];
        } else {
            for e in row.iter_mut() {
                e.1 = e.1.clone() / total.clone();
            }
            row.retain(|e| !e.1.is_zero());
        }
        if sol.kind == LpKind::Reliable
            && let Some(c) = &data.threshold
        {
            let excess: Rational = row
                .iter()
                .map(|(a, p)| p.clone() * (data.zeta[s * m + a].clone() - c.clone()))
                .fold(Rational::zero(), |acc, x| acc + x);
            if excess.is_positive() {
                // Scale the actions with ζ > c (H) by λ and give the freed mass to the allowed
                // action b of least ζ: λA + L + (1−λ)·H_m·z_b = 0, with A = Σ_H π(ζ−c) > 0,
                // L = Σ_{not H} π(ζ−c) ≤ 0, H_m = Σ_H π, z_b = ζ_b − c ≤ 0. Then
                // λ = (−L − H_m z_b)/(A − H_m z_b) ∈ [0, 1), and the mass moved,
                // H_m·excess/(A − H_m z_b), is as small as the violation (also when ζ_b = c).
                let gap = |a: usize| data.zeta[s * m + a].clone() - c.clone();
                let (mut big_a, mut low, mut h_m) =
                    (Rational::zero(), Rational::zero(), Rational::zero());
                for (a, p) in &row {
                    let g = gap(*a);
                    if g.is_positive() {
                        big_a += p.clone() * g;
                        h_m += p;
                    } else {
                        low += p.clone() * g;
                    }
                }
                let zb = gap(best);
                let denom = big_a - h_m.clone() * zb.clone();
                let lambda = (-low - h_m.clone() * zb) / denom;
                let moved = h_m * (Rational::one() - lambda.clone());
                for e in row.iter_mut() {
                    if gap(e.0).is_positive() {
                        e.1 = e.1.clone() * lambda.clone();
                    }
                }
                match row.iter_mut().find(|e| e.0 == best) {
                    Some(e) => e.1 += &moved,
                    None => row.push((best, moved)),
                }
                row.retain(|e| !e.1.is_zero());
                row.sort_by_key(|e| e.0);
            }
        }
        out.push((s, row));
    }
    Ok(out)
}

/// What [`verify`] found for one LP (every number computed exactly, shown as f64).
#[derive(Clone, Debug, Serialize)]
pub struct LpCheck {
    pub kind: LpKind,
    /// The solver the certificate says produced the solution (checked the same way).
    pub solver: Solver,
    /// `W`, the pairs, the ζ rows and ρ₀ re-derived from the data match the certificate.
    pub structure: bool,
    /// Why the structure does not match, when it does not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub structure_error: Option<String>,
    /// `max |Σ_a x(s',a) − γ Σ P(s'|s,a) x(s,a) − ρ₀(s')|`.
    pub primal_flow_residual: f64,
    /// `max(0, −min x)`.
    pub primal_negativity: f64,
    /// `max(0, max_s Σ_a (ζ(s,a) − c) x(s,a))`.
    pub primal_zeta_residual: f64,
    /// `max(0, −min μ)`.
    pub dual_negativity: f64,
    /// `δ = max(0, max_{(s,a)} r(s,a) − [v(s) − γ Σ P v + μ(s)(ζ(s,a) − c)])`.
    pub dual_residual: f64,
    /// `|ρ₀ᵀv − rᵀx|`.
    pub duality_gap: f64,
    /// `rᵀx̃ − max|r|·‖e‖₁/(1−γ)` for the policy read off `x` ([`read_policy`]), `x̃` its
    /// occupancy built from `x`, `e` the exact flow residual of `x̃`: a proved lower bound.
    pub lower: f64,
    /// `ρ₀ᵀ(v + δ/(1−γ))` with `μ⁺`: a proved upper bound.
    pub upper: f64,
    /// The certificate's `value` lies in `[lower − tol, upper + tol]`.
    pub value_in_bounds: bool,
    pub accepted: bool,
}

/// The verdict of [`verify`].
#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    pub name: String,
    pub tolerance: f64,
    pub checks: Vec<LpCheck>,
    /// `optimal.value − reliable.value` matches the stated price within `tol`.
    pub price_consistent: bool,
    pub accepted: bool,
}

fn fabs(r: &Rational) -> f64 {
    rational_to_f64(&r.abs())
}

/// The largest residual, duality gap and interval width [`verify`] accepts unless told otherwise.
pub const VERIFY_TOLERANCE: f64 = 1e-7;

/// Re-checks an LP certificate from the file alone, exactly.
pub fn verify(cert: &LpCertificate, tol: f64) -> Result<VerifyReport> {
    if cert.format != FORMAT {
        return Err(Error::invalid(
            "certificate",
            "format",
            format!("expected {FORMAT:?}"),
        ));
    }
    let data = data_of(&cert.data)?;
    let mut checks = vec![check_one(&data, cert, &cert.optimal, tol)?];
    if let Some(r) = &cert.reliable {
        if r.kind != LpKind::Reliable {
            return Err(Error::invalid(
                "certificate",
                "reliable.kind",
                "not \"reliable\"",
            ));
        }
        checks.push(check_one(&data, cert, r, tol)?);
    }
    if cert.optimal.kind != LpKind::Optimal {
        return Err(Error::invalid(
            "certificate",
            "optimal.kind",
            "not \"optimal\"",
        ));
    }
    let price_consistent = match (&cert.reliable, cert.price_of_reliability) {
        (Some(r), Some(p)) => (cert.optimal.value - r.value - p).abs() <= tol,
        (None, None) => true,
        _ => false,
    };
    let accepted = price_consistent && checks.iter().all(|c| c.accepted);
    Ok(VerifyReport {
        name: data.name.clone(),
        tolerance: tol,
        checks,
        price_consistent,
        accepted,
    })
}

/// One LP of a certificate re-checked exactly: the structure, then primal and dual feasibility,
/// the duality gap and the proved interval `[lower, upper]` for the optimum.
fn check_one(data: &LpData, cert: &LpCertificate, sol: &LpSolution, tol: f64) -> Result<LpCheck> {
    let mut check = unchecked(sol.kind, sol.solver);
    let shape = match rederived_shape(data, cert, sol) {
        Ok(shape) => shape,
        Err(why) => {
            check.structure = false;
            check.structure_error = Some(why);
            return Ok(check);
        }
    };
    let exact = ExactSolution::read(data, sol)?;
    let c = data.threshold.clone().unwrap_or_else(Rational::zero);
    let rho0 = shape.rho0();
    let primal = primal_residuals(data, &shape, &exact.x, &rho0, &c);
    let dual = dual_bound(data, &shape, &exact, &rho0, &c);
    let lower = policy_lower_bound(data, sol, &shape, &exact.x, &rho0)?;
    conclude(
        &mut check,
        &primal,
        &dual,
        &exact.dual_neg,
        &lower,
        sol.value,
        tol,
    );
    Ok(check)
}

/// The check before anything is verified: every residual infinite, nothing accepted.
fn unchecked(kind: LpKind, solver: Solver) -> LpCheck {
    LpCheck {
        kind,
        solver,
        structure: true,
        structure_error: None,
        primal_flow_residual: f64::INFINITY,
        primal_negativity: f64::INFINITY,
        primal_zeta_residual: f64::INFINITY,
        dual_negativity: f64::INFINITY,
        dual_residual: f64::INFINITY,
        duality_gap: f64::INFINITY,
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        value_in_bounds: false,
        accepted: false,
    }
}

/// The LP's structure re-derived from the data (`W`, the pairs, the ζ rows, ρ₀'s support), or
/// why the solution's does not match it. The optimal LP of a certificate without a reliable
/// part starts in S₀ itself (no W).
fn rederived_shape(
    data: &LpData,
    cert: &LpCertificate,
    sol: &LpSolution,
) -> std::result::Result<LpShape, String> {
    let mut d2 = data.clone();
    if sol.kind == LpKind::Optimal && cert.reliable.is_none() {
        d2.threshold = None;
    }
    let shape = LpShape::new(&d2, sol.kind, cert.starts).map_err(|e| e.to_string())?;
    let pairs: Vec<(usize, usize)> = sol.x.iter().map(|e| (e.0, e.1)).collect();
    let rows: Vec<usize> = sol.v.iter().map(|e| e.0).collect();
    let zrows: Vec<usize> = sol.mu.iter().map(|e| e.0).collect();
    let region_ok = match sol.kind {
        LpKind::Reliable => sol.region.as_ref() == Some(&shape.rows),
        LpKind::Optimal => sol.region.is_none(),
    };
    let mismatch = if pairs != shape.pairs {
        Some("the variables x(s,a) are not the LP's pairs")
    } else if rows != shape.rows {
        Some("the dual v is not one value per flow row")
    } else if zrows != shape.zeta_rows {
        Some("the dual μ is not one value per ζ row")
    } else if sol.starts != shape.starts {
        Some("the start states are not S₀ ∩ W")
    } else if !region_ok {
        Some("the region W is not the largest invariant subset of G")
    } else {
        None
    };
    match mismatch {
        Some(msg) => Err(format!("{:?} LP: {msg}", sol.kind)),
        None => Ok(shape),
    }
}

/// A solution's doubles as the exact rationals they are, indexed by pair and by state.
struct ExactSolution {
    /// `x(s,a)` at `s·m + a`, `None` off the LP's pairs.
    x: Vec<Option<Rational>>,
    /// `v(s)`, 0 off the flow rows.
    v: Vec<Rational>,
    /// `μ⁺(s)`, 0 off the ζ rows.
    mu_plus: Vec<Rational>,
    /// `max(0, −min μ)`.
    dual_neg: Rational,
}

impl ExactSolution {
    /// Reads `x`, `v` and `μ`; a number that is not finite is an error naming its entry.
    fn read(data: &LpData, sol: &LpSolution) -> Result<ExactSolution> {
        let exact_of = |x: f64, what: &str| {
            Rational::from_float(x).ok_or_else(|| {
                Error::invalid("certificate", what.to_string(), "not a finite number")
            })
        };
        let (n, m) = (data.n(), data.m());
        let mut x_at = vec![None; n * m];
        for (j, &(s, a, x)) in sol.x.iter().enumerate() {
            x_at[s * m + a] = Some(exact_of(x, &format!("{:?}.x[{j}]", sol.kind))?);
        }
        let mut v_at = vec![Rational::zero(); n];
        for (i, &(s, v)) in sol.v.iter().enumerate() {
            v_at[s] = exact_of(v, &format!("{:?}.v[{i}]", sol.kind))?;
        }
        let mut mu_at = vec![Rational::zero(); n];
        let mut dual_neg = Rational::zero();
        for (i, &(s, mu)) in sol.mu.iter().enumerate() {
            let mu = exact_of(mu, &format!("{:?}.mu[{i}]", sol.kind))?;
            if mu.is_negative() && -mu.clone() > dual_neg {
                dual_neg = -mu.clone();
            }
            mu_at[s] = if mu.is_negative() {
                Rational::zero()
            } else {
                mu
            };
        }
        Ok(ExactSolution {
            x: x_at,
            v: v_at,
            mu_plus: mu_at,
            dual_neg,
        })
    }
}

/// Primal feasibility of `x`, exactly, and its objective.
struct PrimalResiduals {
    /// `max_{s'} |Σ_a x(s',a) − γ Σ P(s'|s,a) x(s,a) − ρ₀(s')|` over the flow rows.
    flow: Rational,
    /// `max(0, −min x)`.
    negativity: Rational,
    /// `max(0, max_s Σ_a (ζ(s,a) − c) x(s,a))` over the ζ rows.
    zeta: Rational,
    /// `rᵀx`.
    objective: Rational,
}

/// The flow rows, `x ≥ 0` and the ζ rows of the primal LP at `x`, and `rᵀx`.
fn primal_residuals(
    data: &LpData,
    shape: &LpShape,
    x_at: &[Option<Rational>],
    rho0: &[Rational],
    c: &Rational,
) -> PrimalResiduals {
    let (n, m) = (data.n(), data.m());
    let gamma = data.gamma.clone();
    let mut flow = vec![Rational::zero(); n];
    let mut neg = Rational::zero();
    let mut zres = vec![Rational::zero(); n];
    let mut obj = Rational::zero();
    for &(s, a) in &shape.pairs {
        let k = s * m + a;
        let x = x_at[k].clone().unwrap_or_else(Rational::zero);
        if x.is_negative() && -x.clone() > neg {
            neg = -x.clone();
        }
        flow[s] += &x;
        for (t, p) in &data.trans[k] {
            flow[*t] -= gamma.clone() * p.clone() * x.clone();
        }
        zres[s] += (data.zeta[k].clone() - c.clone()) * x.clone();
        obj += data.reward[k].clone() * x;
    }
    let mut flow_res = Rational::zero();
    for (i, &s) in shape.rows.iter().enumerate() {
        let r = (flow[s].clone() - rho0[i].clone()).abs();
        if r > flow_res {
            flow_res = r;
        }
    }
    let mut zeta_res = Rational::zero();
    for &s in &shape.zeta_rows {
        if zres[s] > zeta_res {
            zeta_res = zres[s].clone();
        }
    }
    PrimalResiduals {
        flow: flow_res,
        negativity: neg,
        zeta: zeta_res,
        objective: obj,
    }
}

/// Dual feasibility of `(v, μ⁺)`, exactly, and the proved upper bound.
struct DualBound {
    /// `δ = max(0, max_{(s,a)} r(s,a) − [v(s) − γ Σ P v + μ(s)(ζ(s,a) − c)])`.
    residual: Rational,
    /// `ρ₀ᵀv`.
    objective: Rational,
    /// `ρ₀ᵀ(v + δ/(1−γ))`: the shifted `v` is dual feasible, so this bounds the optimum.
    upper: Rational,
}

/// The dual constraints at every pair, their largest violation δ, and the dual objective after
/// the exact shift `v + δ/(1−γ)`.
fn dual_bound(
    data: &LpData,
    shape: &LpShape,
    exact: &ExactSolution,
    rho0: &[Rational],
    c: &Rational,
) -> DualBound {
    let m = data.m();
    let gamma = data.gamma.clone();
    let (v_at, mu_at) = (&exact.v, &exact.mu_plus);
    let mut delta = Rational::zero();
    for &(s, a) in &shape.pairs {
        let k = s * m + a;
        let mut lhs = v_at[s].clone();
        for (t, p) in &data.trans[k] {
            lhs -= gamma.clone() * p.clone() * v_at[*t].clone();
        }
        if shape.zeta_rows.binary_search(&s).is_ok() {
            lhs += mu_at[s].clone() * (data.zeta[k].clone() - c.clone());
        }
        let viol = data.reward[k].clone() - lhs;
        if viol > delta {
            delta = viol;
        }
    }
    let mut dual_obj = Rational::zero();
    let mut mass = Rational::zero();
    for (i, &s) in shape.rows.iter().enumerate() {
        dual_obj += rho0[i].clone() * v_at[s].clone();
        mass += &rho0[i];
    }
    let upper = dual_obj.clone() + delta.clone() / (Rational::one() - gamma.clone()) * mass;
    DualBound {
        residual: delta,
        objective: dual_obj,
        upper,
    }
}

/// The lower bound on the value of the policy π read off x (exactly feasible by construction):
/// with x̃(s,a) = π(a|s)·Σ_b x⁺(s,b) and e its exact flow residual,
/// ρ₀ᵀV^π = rᵀx̃ − r_πᵀ(I − γP_πᵀ)⁻¹e ≥ rᵀx̃ − max|r|·‖e‖₁/(1−γ), since P_πᵀ is
/// column-stochastic. Only sums and products: linear in the size of the LP.
fn policy_lower_bound(
    data: &LpData,
    sol: &LpSolution,
    shape: &LpShape,
    x_at: &[Option<Rational>],
    rho0: &[Rational],
) -> Result<Rational> {
    let (n, m) = (data.n(), data.m());
    let gamma = data.gamma.clone();
    let policy = read_policy(data, sol)?;
    let occ = state_occupancy(data, shape, x_at);
    let mut flow2 = vec![Rational::zero(); n];
    let mut obj2 = Rational::zero();
    let r_max = max_abs_reward(data, shape);
    for (s, row) in &policy {
        for (a, p) in row {
            let k = s * m + a;
            let x = p.clone() * occ[*s].clone();
            if x.is_zero() {
                continue;
            }
            flow2[*s] += &x;
            for (t, pt) in &data.trans[k] {
                flow2[*t] -= gamma.clone() * pt.clone() * x.clone();
            }
            obj2 += data.reward[k].clone() * x;
        }
    }
    let mut e1 = Rational::zero();
    for (i, &s) in shape.rows.iter().enumerate() {
        e1 += (flow2[s].clone() - rho0[i].clone()).abs();
    }
    Ok(obj2 - r_max * e1 / (Rational::one() - gamma.clone()))
}

/// `Σ_b x⁺(s,b)` per state: the occupancy of each state that the policy read off `x` spreads
/// over its actions.
fn state_occupancy(data: &LpData, shape: &LpShape, x_at: &[Option<Rational>]) -> Vec<Rational> {
    let m = data.m();
    let mut occ = vec![Rational::zero(); data.n()];
    for &(s, a) in &shape.pairs {
        if let Some(x) = &x_at[s * m + a]
            && x.is_positive()
        {
            occ[s] += x;
        }
    }
    occ
}

/// `max |r(s,a)|` over the LP's pairs.
fn max_abs_reward(data: &LpData, shape: &LpShape) -> Rational {
    let m = data.m();
    let mut r_max = Rational::zero();
    for &(s, a) in &shape.pairs {
        let r = data.reward[s * m + a].abs();
        if r > r_max {
            r_max = r;
        }
    }
    r_max
}

/// Writes the exact findings into `check` (as f64) and decides it: every residual, the
/// negativities, the width `upper − lower` and the duality gap within `tol`, and the
/// certificate's `value` in `[lower − tol, upper + tol]`.
fn conclude(
    check: &mut LpCheck,
    primal: &PrimalResiduals,
    dual: &DualBound,
    dual_neg: &Rational,
    lower: &Rational,
    value: f64,
    tol: f64,
) {
    let t = Rational::from_float(tol).unwrap_or_else(Rational::zero);
    let value = Rational::from_float(value).unwrap_or_else(Rational::zero);
    let upper = &dual.upper;
    check.primal_flow_residual = rational_to_f64(&primal.flow);
    check.primal_negativity = rational_to_f64(&primal.negativity);
    check.primal_zeta_residual = rational_to_f64(&primal.zeta);
    check.dual_negativity = rational_to_f64(dual_neg);
    check.dual_residual = rational_to_f64(&dual.residual);
    check.duality_gap = fabs(&(dual.objective.clone() - primal.objective.clone()));
    check.lower = rational_to_f64(lower);
    check.upper = rational_to_f64(upper);
    check.value_in_bounds =
        lower.clone() - t.clone() <= value && value <= upper.clone() + t.clone();
    check.accepted = primal.flow <= t
        && primal.negativity <= t
        && primal.zeta <= t
        && *dual_neg <= t
        && dual.residual <= t
        && (upper.clone() - lower.clone()).abs() <= t
        && check.duality_gap <= tol
        && check.value_in_bounds;
}

impl LpCertificate {
    /// The summary `luc lp` prints: both LPs' values, W, the price of reliability and the
    /// reliable policy.
    pub fn markdown(&self) -> String {
        let c = self;
        let name = c.data.get("name").and_then(|v| v.as_str()).unwrap_or("?");
        let mut s = format!(
            "# LPs of {name} (ρ₀ uniform on {} start states)\n\n",
            c.optimal.starts.len()
        );
        s.push_str(
            "| LP | value | solver | status | iterations | variables |\n|---|---|---|---|---|---|\n",
        );
        let mut row = |label: &str, x: &LpSolution| {
            s.push_str(&format!(
                "| {label} | {:.9} | {} | {} | {} | {} |\n",
                x.value,
                x.solver.name(),
                x.status,
                x.iterations,
                x.x.len()
            ));
        };
        row("optimal (all policies)", &c.optimal);
        if let Some(r) = &c.reliable {
            row("reliable (stays in its G)", r);
        }
        match (&c.reliable, &c.reliable_skipped) {
            (Some(r), _) => {
                let w = r.region.as_deref().unwrap_or(&[]);
                s.push_str(&format!(
                    "\nW (largest invariant subset of G): {w:?}\nprice of reliability: {:.9}\n",
                    c.price_of_reliability.unwrap_or(f64::NAN)
                ));
                if let Some(p) = &c.reliable_policy {
                    s.push_str("\nReliable policy (state: action π(a|s)):\n");
                    for (st, row) in p {
                        // Weights below 1e-9 (interior-point residue) are left out of the display.
                        let parts: Vec<String> = row
                            .iter()
                            .filter(|(_, q)| *q >= 1e-9)
                            .map(|(a, q)| format!("{a} {q:.6}"))
                            .collect();
                        s.push_str(&format!("- {st}: {}\n", parts.join(", ")));
                    }
                }
            }
            (None, Some(why)) => s.push_str(&format!("\nReliable LP not solved: {why}\n")),
            (None, None) => {}
        }
        s
    }
}

impl VerifyReport {
    /// The table `luc verify` prints: each LP's checks and the verdict.
    pub fn markdown(&self) -> String {
        let r = self;
        let mut s = format!(
            "# Verification of the LP certificate of {} (tolerance {:e}, exact arithmetic)\n\n",
            r.name, r.tolerance
        );
        s.push_str(
            "| LP | structure | flow residual | x ≥ 0 | ζ rows | μ ≥ 0 | dual residual δ | gap | lower | upper | accepted |\n\
             |---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for c in &r.checks {
            s.push_str(&format!(
                "| {:?} ({}) | {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.12} | {:.12} | {} |\n",
                c.kind,
                c.solver.name(),
                if c.structure { "ok" } else { "MISMATCH" },
                c.primal_flow_residual,
                c.primal_negativity,
                c.primal_zeta_residual,
                c.dual_negativity,
                c.dual_residual,
                c.duality_gap,
                c.lower,
                c.upper,
                if c.accepted { "yes" } else { "**no**" }
            ));
            if let Some(e) = &c.structure_error {
                s.push_str(&format!("\n{e}\n"));
            }
        }
        s.push_str(&format!(
            "\nprice of reliability consistent: {}\nverdict: {}\n",
            r.price_consistent,
            if r.accepted { "ACCEPTED" } else { "REJECTED" }
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `auto` takes HiGHS from [`AUTO_HIGHS_PAIRS`] variables on, when built in; `highs` without
    /// the feature is a usage error naming it.
    #[test]
    fn the_solver_is_picked_by_size_and_feature() {
        assert_eq!(
            SolverChoice::Clarabel.pick(1 << 20).unwrap(),
            Solver::Clarabel
        );
        assert_eq!(
            SolverChoice::Auto.pick(AUTO_HIGHS_PAIRS - 1).unwrap(),
            Solver::Clarabel
        );
        let big = SolverChoice::Auto.pick(AUTO_HIGHS_PAIRS).unwrap();
        let forced = SolverChoice::Highs.pick(1);
        if HIGHS_BUILT_IN {
            assert_eq!(big, Solver::Highs);
            assert_eq!(forced.unwrap(), Solver::Highs);
        } else {
            assert_eq!(big, Solver::Clarabel);
            let e = forced.unwrap_err();
            assert!(matches!(e, Error::Usage(_)), "{e}");
            assert!(e.to_string().contains("`highs` feature"), "{e}");
        }
    }

    /// A solution without a `solver` field (certificates written before HiGHS) reads as clarabel's.
    #[test]
    fn a_solution_without_a_solver_is_clarabels() {
        let sol: LpSolution = serde_json::from_value(serde_json::json!({
            "kind": "optimal", "status": "Solved", "iterations": 3, "value": 1.0,
            "starts": [0], "x": [], "v": [], "mu": []
        }))
        .unwrap();
        assert_eq!(sol.solver, Solver::Clarabel);
    }
}
