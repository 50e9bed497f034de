//! Lemma 1, Lemma 3, Corollary 1, Lemma 4 and Lemma 5 of App. A.2, decided on random offline
//! problems (`luc experiment lemmas`; pages `theory/lemma1.md`, `theory/lemma3.md` (with
//! Corollary 1), `theory/lemma4.md`, `theory/lemma5.md`). The checkers, one per statement, are in
//! [`crate::theory`]: [`lemma1`](crate::theory::lemma1), [`lemma3`](crate::theory::lemma3),
//! [`cor1`](crate::theory::cor1), [`lemma4`](crate::theory::lemma4),
//! [`lemma5`](crate::theory::lemma5), with Definition 4 in
//! [`recoverability`](crate::theory::recoverability); here are the random cases each is checked
//! on (the kernel, the value tables), the counts per reading, the shrinking of the first
//! counterexample, Lemma 1 over fresh datasets, and the report.
//!
//! The setting is Theorem 2's ([`crate::theory::thm2`]): Π is every policy, so `T` is a Bellman
//! optimality operator `T f(s,a) = r(s,a) + γ Σ_{s'} P(s'|s,a) max_{a'} f(s',a')` of the true `P`
//! or of the empirical `P̂` ([`Kernel`]); `d(s,a) = N(s,a)/N`; no (1−γ) normalisation of values.
//! The checks run in f64 here (exact rationals in the properties).

use super::{Problem, RandomProblem, rollouts};
use crate::error::{Error, Result};
use crate::mdp::{DatasetStates, EmpiricalModel, Instance, Policy, Sample, TabularMdp, ZetaSource};
use crate::num::{Scalar, Tri};
use crate::stats;
use crate::theory::bellman::{greedy, max_values, optimal_q};
use crate::theory::cor1::corollary1;
use crate::theory::lemma1::{lemma1_bound, lemma1_instance, r_max};
use crate::theory::lemma3::lemma3;
use crate::theory::lemma4::{approximate_iterates, exact_iterates, lemma4};
use crate::theory::lemma5::lemma5;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The value functions Lemma 1 is checked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lemma1Reading {
    /// `f = Q*` in the harness's convention (no (1−γ) factor, `‖Q*‖_∞` up to `R_max/(1−γ)`):
    /// one `f` of the literal "for any f".
    QStar,
    /// `f = (1−γ)Q*`, `‖f‖_∞ ≤ R_max`: the bound the proof's Eq. 26 uses (the paper's
    /// normalised values).
    Normalised,
}

impl Lemma1Reading {
    pub const ALL: [Lemma1Reading; 2] = [Lemma1Reading::QStar, Lemma1Reading::Normalised];
    pub fn name(self) -> &'static str {
        match self {
            Lemma1Reading::QStar => "q_star",
            Lemma1Reading::Normalised => "normalised",
        }
    }
    /// The reading's `f` for an MDP with its `Q*`.
    pub fn f<S: Scalar>(self, q_star: &[S], gamma: &S) -> Vec<S> {
        match self {
            Lemma1Reading::QStar => q_star.to_vec(),
            Lemma1Reading::Normalised => q_star
                .iter()
                .map(|x| (S::one() - gamma.clone()) * x.clone())
                .collect(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The experiment

/// The experiment's configuration (one serde object, every default documented).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LemmasConfig {
    /// Number of random problems; each is drawn deterministic and stochastic. Default 200.
    pub instances: usize,
    /// Problem i uses the seed `seed + i`. Default 0.
    pub seed: u64,
    /// The problems' shape; `deterministic` is overridden (both are drawn). Default
    /// `RandomProblem::default()`.
    pub problem: RandomProblem,
    /// The `t` of Lemma 3 and Corollary 1. Default `[1, 2, 3]`.
    pub horizons: Vec<usize>,
    /// The `k` of Lemma 4 (exact iterates) and Lemma 5. Default `[1, 10, 100]`.
    pub iterations: Vec<usize>,
    /// The `k` of Lemma 4's approximate-iterate reading (`f₀ = f*`, one error table per step).
    /// Default `[1, 2, 5]`.
    pub approximate_iterations: Vec<usize>,
    /// Random `f` tables have entries `j/4`, `0 ≤ j ≤ 4·f_max`. Default 10 (`R_max/(1−γ)` of the
    /// default problems).
    pub f_max: f64,
    /// Lemma 4's approximate reading: each entry of an error table at a pair *without data* is
    /// nonzero with probability 1/2, uniform in `±{1/4, 1/2, 3/4, 1}·error_scale` (errors at data
    /// pairs only enlarge the d-weighted `ε_max`; these are the ones it cannot see). Default 1.
    pub error_scale: f64,
    /// The discounts Lemma 1 is checked at, on the stochastic problems (the same MDP and data
    /// for each). Default `[0.9, 0.99]`.
    pub lemma1_gammas: Vec<f64>,
    /// Lemma 1's δ. Default 0.1.
    pub delta: f64,
    /// Lemma 1: fresh datasets per stochastic problem. Default 100.
    pub resamples: usize,
    /// Confidence of the Clopper–Pearson intervals. Default 0.95.
    pub confidence: f64,
    /// Lemma 1's exact probability is enumerated for pairs with at most this many tuples.
    /// Default 200.
    pub max_count: u64,
    /// The largest `T` of Definition 4's infimum and of Lemma 5's supremum. Default 64.
    pub max_horizon: usize,
    /// Shrink the first counterexample of each (claim, reading). Default true.
    pub shrink: bool,
    /// f64 tolerance of every comparison. Default 1e-9.
    pub tolerance: f64,
}

impl Default for LemmasConfig {
    fn default() -> Self {
        LemmasConfig {
            instances: 200,
            seed: 0,
            problem: RandomProblem::default(),
            horizons: vec![1, 2, 3],
            iterations: vec![1, 10, 100],
            approximate_iterations: vec![1, 2, 5],
            f_max: 10.0,
            error_scale: 1.0,
            lemma1_gammas: vec![0.9, 0.99],
            delta: 0.1,
            resamples: 100,
            confidence: 0.95,
            max_count: 200,
            max_horizon: 64,
            shrink: true,
            tolerance: 1e-9,
        }
    }
}

/// The operator a lemma is checked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// `T^Π` of the true `P`.
    True,
    /// `T̂^Π` of the empirical `P̂`.
    Empirical,
}

/// How the value tables of Lemma 3 and Corollary 1 are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Draw {
    /// Every entry independent.
    Independent,
    /// `f₁ = f₂` (Corollary 1: `f₁ = f*`) at the pairs with data, independent elsewhere: the
    /// functions `‖·‖_d` cannot tell apart.
    AgreeOnData,
}

/// One case of a claim: what is checked on a problem.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "claim", rename_all = "snake_case")]
pub enum CaseKind {
    /// On the stochastic problem with discount `gamma`.
    Lemma1 {
        reading: Lemma1Reading,
        gamma: f64,
    },
    Lemma3 {
        kernel: Kernel,
        t: usize,
        draw: Draw,
    },
    Cor1 {
        kernel: Kernel,
        t: usize,
        draw: Draw,
    },
    /// `approximate`: `f_{t+1} = T f_t + e_{t+1}`; otherwise exact iterates.
    Lemma4 {
        kernel: Kernel,
        k: usize,
        approximate: bool,
    },
    Lemma5 {
        k: Option<usize>,
    },
}

/// A problem reduced to what a check needs: the MDP (with rewards), D, and the per-pair tables
/// (`f₁, f₂` for Lemma 3, `f₁` for Corollary 1, `f₀, e₁, …` for Lemma 4).
#[derive(Clone, Debug)]
pub struct Case {
    pub mdp: TabularMdp<f64>,
    pub data: Vec<Sample<f64>>,
    pub tables: Vec<Vec<f64>>,
}

/// Which verdicts of a case: `(printed, other readings…)`, in the order of [`reading_names`].
fn verdicts(kind: &CaseKind, c: &Case, cfg: &LemmasConfig) -> Result<Vec<Tri>> {
    let (n, m) = (c.mdp.n_states, c.mdp.n_actions);
    let tol = cfg.tolerance;
    let reward = c
        .mdp
        .reward
        .clone()
        .ok_or_else(|| Error::Usage("the lemmas need a reward table".into()))?;
    let g = c.mdp.gamma;
    let model = EmpiricalModel::new(n, m, &c.data);
    let d = model.density();
    let rows = |k: &Kernel| match k {
        Kernel::True => c.mdp.rows(),
        Kernel::Empirical => model.rows(),
    };
    Ok(match kind {
        CaseKind::Lemma1 { reading, .. } => {
            let q = optimal_q(&c.mdp.rows(), &reward, &g, n, m)?;
            let f = reading.f(&q, &g);
            let pairs = lemma1_instance(&c.mdp, &c.data, &f, cfg.delta, cfg.max_count, tol)?;
            let v = pairs.iter().fold(Tri::True, |acc, p| acc.and(p.verdict));
            vec![v]
        }
        CaseKind::Lemma3 { kernel, t, .. } => {
            let r = rows(kernel);
            let x = lemma3(
                &r,
                &reward,
                &g,
                &d,
                &c.tables[0],
                &c.tables[1],
                m,
                *t,
                cfg.max_horizon,
                tol,
            );
            vec![x.printed, x.repaired]
        }
        CaseKind::Cor1 { kernel, t, .. } => {
            let r = rows(kernel);
            let fs = optimal_q(&r, &reward, &g, n, m)?;
            let x = corollary1(
                &r,
                &reward,
                &g,
                &d,
                &c.tables[0],
                &fs,
                m,
                *t,
                cfg.max_horizon,
                tol,
            );
            vec![x.printed, x.repaired]
        }
        CaseKind::Lemma4 {
            kernel,
            k,
            approximate,
        } => {
            let r = rows(kernel);
            let fs = optimal_q(&r, &reward, &g, n, m)?;
            let seq = if *approximate {
                approximate_iterates(&r, &reward, &g, &c.tables[0], &c.tables[1..], m)
            } else {
                exact_iterates(&r, &reward, &g, &c.tables[0], *k, m)
            };
            let x = lemma4(&r, &reward, &g, &d, &seq, &fs, m, cfg.max_horizon, tol);
            vec![x.printed, x.printed_d, x.repaired]
        }
        CaseKind::Lemma5 { k } => {
            let x = lemma5(&c.mdp, &c.data, *k, cfg.max_horizon.max(10_000), tol)?;
            vec![x.verdict]
        }
    })
}

/// The readings a [`CaseKind`]'s verdicts are for.
pub fn reading_names(kind: &CaseKind) -> &'static [&'static str] {
    match kind {
        CaseKind::Lemma1 { reading, .. } => match reading {
            Lemma1Reading::QStar => &["printed_q_star"],
            Lemma1Reading::Normalised => &["normalised"],
        },
        CaseKind::Lemma3 { .. } | CaseKind::Cor1 { .. } => &["printed", "repaired"],
        CaseKind::Lemma4 { approximate, .. } => {
            if *approximate {
                &[
                    "approximate",
                    "approximate_delta0_d",
                    "approximate_repaired",
                ]
            } else {
                &["printed", "delta0_d", "repaired"]
            }
        }
        CaseKind::Lemma5 { .. } => &["printed"],
    }
}

fn claim_of(kind: &CaseKind) -> &'static str {
    match kind {
        CaseKind::Lemma1 { .. } => "lemma1",
        CaseKind::Lemma3 { .. } => "lemma3",
        CaseKind::Cor1 { .. } => "cor1",
        CaseKind::Lemma4 { .. } => "lemma4",
        CaseKind::Lemma5 { .. } => "lemma5",
    }
}

fn draw_table(rng: &mut ChaCha8Rng, len: usize, f_max: f64) -> Vec<f64> {
    let top = (4.0 * f_max).round().max(0.0) as u32;
    (0..len)
        .map(|_| rng.random_range(0..=top) as f64 / 4.0)
        .collect()
}

fn draw_errors(rng: &mut ChaCha8Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len)
        .map(|_| {
            if rng.random_bool(0.5) {
                0.0
            } else {
                let x = rng.random_range(1..=4) as f64 / 4.0 * scale;
                if rng.random_bool(0.5) { x } else { -x }
            }
        })
        .collect()
}

/// The problem of `seed` with the given dynamics.
fn problem(cfg: &LemmasConfig, seed: u64, deterministic: bool) -> Problem {
    RandomProblem {
        deterministic,
        ..cfg.problem.clone()
    }
    .draw(seed)
}

/// The stochastic problem of `seed` with discount `gamma` (the same MDP and data for every γ: the
/// generator's draws do not depend on γ).
fn lemma1_problem(cfg: &LemmasConfig, seed: u64, gamma: f64) -> Problem {
    RandomProblem {
        deterministic: false,
        gamma,
        ..cfg.problem.clone()
    }
    .draw(seed)
}

/// Every case checked on one problem, with its tables (drawn from a generator seeded by the
/// problem's seed and dynamics, after the problem).
fn cases(cfg: &LemmasConfig, seed: u64, deterministic: bool) -> (Problem, Vec<(CaseKind, Case)>) {
    let p = problem(cfg, seed, deterministic);
    let np = p.mdp.n_states * p.mdp.n_actions;
    let mut rng = ChaCha8Rng::seed_from_u64(
        seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (deterministic as u64) ^ 0x4c45_4d4d,
    );
    let base = |tables: Vec<Vec<f64>>| Case {
        mdp: p.mdp.clone(),
        data: p.dataset.clone(),
        tables,
    };
    let mut out = Vec::new();
    if !deterministic {
        for &gamma in &cfg.lemma1_gammas {
            let q = lemma1_problem(cfg, seed, gamma);
            for reading in Lemma1Reading::ALL {
                out.push((
                    CaseKind::Lemma1 { reading, gamma },
                    Case {
                        mdp: q.mdp.clone(),
                        data: q.dataset.clone(),
                        tables: vec![],
                    },
                ));
            }
        }
    }
    let model = EmpiricalModel::new(p.mdp.n_states, p.mdp.n_actions, &p.dataset);
    let on_data = |k: usize| model.count[k] > 0;
    for kernel in [Kernel::True, Kernel::Empirical] {
        let rows = match kernel {
            Kernel::True => p.mdp.rows(),
            Kernel::Empirical => model.rows(),
        };
        let f_star = optimal_q(
            &rows,
            &p.reward,
            &p.mdp.gamma,
            p.mdp.n_states,
            p.mdp.n_actions,
        )
        .unwrap_or_else(|_| vec![0.0; np]);
        for &t in &cfg.horizons {
            for draw in [Draw::Independent, Draw::AgreeOnData] {
                let mut f1 = draw_table(&mut rng, np, cfg.f_max);
                let f2 = draw_table(&mut rng, np, cfg.f_max);
                let mut g1 = draw_table(&mut rng, np, cfg.f_max);
                if draw == Draw::AgreeOnData {
                    for k in (0..np).filter(|&k| on_data(k)) {
                        f1[k] = f2[k];
                        g1[k] = f_star[k];
                    }
                }
                out.push((CaseKind::Lemma3 { kernel, t, draw }, base(vec![f1, f2])));
                out.push((CaseKind::Cor1 { kernel, t, draw }, base(vec![g1])));
            }
        }
        for &k in &cfg.iterations {
            let f0 = draw_table(&mut rng, np, cfg.f_max);
            out.push((
                CaseKind::Lemma4 {
                    kernel,
                    k,
                    approximate: false,
                },
                base(vec![f0]),
            ));
        }
        for &k in &cfg.approximate_iterations {
            // f₀ = f*: Δ₀ = 0, so the whole error is the e's.
            let mut tables = vec![f_star.clone()];
            for _ in 0..k {
                let mut e = draw_errors(&mut rng, np, cfg.error_scale);
                for k in (0..np).filter(|&k| on_data(k)) {
                    e[k] = 0.0;
                }
                tables.push(e);
            }
            out.push((
                CaseKind::Lemma4 {
                    kernel,
                    k,
                    approximate: true,
                },
                base(tables),
            ));
        }
    }
    for k in cfg.iterations.iter().copied().map(Some).chain([None]) {
        out.push((CaseKind::Lemma5 { k }, base(vec![])));
    }
    (p, out)
}

/// Lemma 1 measured on fresh datasets from the true model: the pair `(s,a)` with the most tuples
/// in the problem's own D is fixed first ("given (s,a)"); then `resamples` datasets are drawn
/// by the behaviour policy (the generator's rollouts, independent seeds) and the bound is
/// decided at that pair on each.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Resampled {
    pub trials: u64,
    /// The bound decided true (a dataset without the pair counts: `d = 0`).
    pub holds: u64,
    pub undecided: u64,
    /// Datasets in which the pair does not occur.
    pub pair_absent: u64,
}

fn resample(
    cfg: &LemmasConfig,
    p: &Problem,
    seed: u64,
    reading: Lemma1Reading,
) -> Result<Resampled> {
    let (n, m) = (p.mdp.n_states, p.mdp.n_actions);
    let model = EmpiricalModel::new(n, m, &p.dataset);
    let k = (0..n * m).fold(0, |b, k| {
        if model.count[k] > model.count[b] {
            k
        } else {
            b
        }
    });
    let q = optimal_q(&p.mdp.rows(), &p.reward, &p.mdp.gamma, n, m)?;
    let v = max_values(&reading.f(&q, &p.mdp.gamma), m);
    let bound = lemma1_bound(p.mdp.gamma, r_max(&p.reward), n, m, cfg.delta);
    let row = p.mdp.transitions(k / m, k % m);
    let mean: f64 = row.iter().map(|(t, pr)| pr * v[*t]).sum();
    let mut out = Resampled::default();
    let target = (cfg.problem.samples_per_state * n).max(1);
    for j in 0..cfg.resamples as u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(
            seed.wrapping_mul(0xd129_0b6d_1a4f_5c33) ^ j.wrapping_mul(0x2545_f491_4f6c_dd1d),
        );
        let data = rollouts(
            &p.mdp,
            &p.reward,
            &p.behaviour,
            target,
            cfg.problem.episode_length,
            &mut rng,
        );
        let fresh = EmpiricalModel::new(n, m, &data);
        out.trials += 1;
        let c = fresh.count[k];
        if c == 0 {
            out.pair_absent += 1;
            out.holds += 1;
            continue;
        }
        let z = p.mdp.gamma * (mean - fresh.expect(k, &v)).abs();
        match (c as f64 * z * z).leq(&bound, cfg.tolerance) {
            Tri::True => out.holds += 1,
            Tri::Unknown => out.undecided += 1,
            Tri::False => {}
        }
    }
    Ok(out)
}

/// Counts of one reading of one claim.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ReadingCounts {
    pub reading: String,
    pub checked: usize,
    pub holds: usize,
    pub refuted: usize,
    pub undecided: usize,
    /// The first refuting case (seed order), shrunk.
    pub first_counterexample: Option<serde_json::Value>,
}

/// Lemma 1's measurement over fresh datasets, per reading.
#[derive(Clone, Debug, Serialize)]
pub struct Lemma1Measured {
    pub reading: String,
    pub gamma: f64,
    pub problems: usize,
    pub totals: Resampled,
    /// Clopper–Pearson interval of the pooled frequency (trials are independent given the problems;
    /// their probabilities differ by problem, so this is an interval for the average, exact only
    /// under one common probability).
    pub pooled: stats::Interval,
    /// Problems whose own Clopper–Pearson upper end is below `1 − δ` (their pair's probability is
    /// then below `1 − δ` at the stated confidence, each problem separately).
    pub problems_below: usize,
    /// The lowest per-problem frequency and its seed.
    pub worst: Option<(u64, f64)>,
}

/// One claim's verdict in the report.
#[derive(Clone, Debug, Serialize)]
pub struct ClaimReport {
    /// The claim as printed: `false` when refuted on some instance, `true` when it held on every
    /// checked instance *and* the page proves it, `null` otherwise (an O(·) claim, or a
    /// probability only estimated).
    pub holds: Option<bool>,
    /// Instances refuting the claim as printed.
    pub counterexamples: usize,
    /// The first of them, shrunk (a `luc-mdp/1` instance with the parameters of the case).
    pub first_counterexample: Option<serde_json::Value>,
    /// Which reading "as printed" is, and what the verdict covers.
    pub note: String,
    pub readings: Vec<ReadingCounts>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measured: Option<Vec<Lemma1Measured>>,
}

/// The experiment's result.
#[derive(Clone, Debug, Serialize)]
pub struct LemmasReport {
    pub config: LemmasConfig,
    pub claims: std::collections::BTreeMap<String, ClaimReport>,
    pub seconds: f64,
}

struct ProblemRun {
    seed: u64,
    outcomes: Vec<(CaseKind, bool, Vec<Tri>)>,
    resampled: Vec<(Lemma1Reading, f64, Resampled)>,
}

fn run_problem(cfg: &LemmasConfig, seed: u64) -> Result<ProblemRun> {
    let mut outcomes = Vec::new();
    let mut resampled = Vec::new();
    for deterministic in [true, false] {
        let (_, cs) = cases(cfg, seed, deterministic);
        for (kind, c) in cs {
            let v = verdicts(&kind, &c, cfg)?;
            outcomes.push((kind, deterministic, v));
        }
        if !deterministic && cfg.resamples > 0 {
            for &gamma in &cfg.lemma1_gammas {
                let q = lemma1_problem(cfg, seed, gamma);
                for r in Lemma1Reading::ALL {
                    resampled.push((r, gamma, resample(cfg, &q, seed, r)?));
                }
            }
        }
    }
    Ok(ProblemRun {
        seed,
        outcomes,
        resampled,
    })
}

/// The states reachable (under any action) from the dataset's states, renumbered, with the data
/// and the tables mapped along.
fn restrict_case(c: &Case) -> Case {
    let (mdp, data) = super::prop2::restrict(&c.mdp, &c.data);
    let (n, m) = (c.mdp.n_states, c.mdp.n_actions);
    let mut keep = vec![false; n];
    let mut stack: Vec<usize> = c.data.iter().map(|x| x.s).collect();
    while let Some(s) = stack.pop() {
        if std::mem::replace(&mut keep[s], true) {
            continue;
        }
        for a in 0..m {
            stack.extend(c.mdp.support(s, a).iter().map(|&t| t as usize));
        }
    }
    let kept: Vec<usize> = (0..n).filter(|&s| keep[s]).collect();
    let tables = c
        .tables
        .iter()
        .map(|t| {
            kept.iter()
                .flat_map(|&s| t[s * m..(s + 1) * m].to_vec())
                .collect()
        })
        .collect();
    Case { mdp, data, tables }
}

/// Shrinks a refuting case: restricts to the states the data reach, then deletes tuples one at a
/// time while verdict `which` stays false, then sets table entries to 0 one at a time likewise.
fn shrink(kind: &CaseKind, c: &Case, which: usize, cfg: &LemmasConfig) -> Case {
    let refutes = |x: &Case| {
        verdicts(kind, x, cfg)
            .map(|v| v[which] == Tri::False)
            .unwrap_or(false)
    };
    let mut cur = restrict_case(c);
    if !refutes(&cur) {
        cur = c.clone();
    }
    loop {
        let mut changed = false;
        let mut i = 0;
        while i < cur.data.len() && cur.data.len() > 1 {
            let mut next = cur.clone();
            next.data.remove(i);
            let next = restrict_case(&next);
            if refutes(&next) {
                cur = next;
                changed = true;
            } else {
                i += 1;
            }
        }
        for t in 0..cur.tables.len() {
            for k in 0..cur.tables[t].len() {
                if cur.tables[t][k] != 0.0 {
                    let mut next = cur.clone();
                    next.tables[t][k] = 0.0;
                    if refutes(&next) {
                        cur = next;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            return cur;
        }
    }
}

/// A case as JSON: the parameters, the tables (per state, per action) and the `luc-mdp/1`
/// instance (its ζ field is all 0, its policy the greedy policy of the first table or action 0,
/// its threshold 0: those fields are only for `luc check`).
pub fn case_json(kind: &CaseKind, seed: u64, deterministic: bool, c: &Case) -> serde_json::Value {
    let (n, m) = (c.mdp.n_states, c.mdp.n_actions);
    let sigma = c
        .tables
        .first()
        .map(|f| greedy(f, m))
        .unwrap_or_else(|| vec![0; n]);
    let inst = Instance {
        name: format!("{}-seed{seed}", claim_of(kind)),
        description: format!(
            "{} counterexample from `luc experiment lemmas`, problem seed {seed} ({}), shrunk",
            claim_of(kind),
            if deterministic {
                "deterministic"
            } else {
                "stochastic"
            }
        ),
        mdp: c.mdp.clone(),
        dataset: c.data.clone(),
        policy: Policy::deterministic(m, &sigma),
        zeta: vec![0.0; n * m],
        zeta_source: ZetaSource::Explicit,
        threshold: Some(0.0),
        horizon: None,
        dataset_states: DatasetStates::First,
        linear: None,
    };
    let tables: Vec<Vec<Vec<f64>>> = c
        .tables
        .iter()
        .map(|t| t.chunks(m).map(|r| r.to_vec()).collect())
        .collect();
    serde_json::json!({
        "seed": seed,
        "deterministic": deterministic,
        "case": kind,
        "tables": tables,
        "instance": crate::fixture::to_json(&inst),
    })
}

fn validate(cfg: &LemmasConfig) -> Result<()> {
    super::check_run(cfg.instances, cfg.tolerance)?;
    if cfg.lemma1_gammas.iter().any(|g| !(0.0..1.0).contains(g)) {
        return Err(Error::Usage("lemma1_gammas: each must be in [0, 1)".into()));
    }
    if !(cfg.delta > 0.0 && cfg.delta < 1.0) {
        return Err(Error::Usage(format!(
            "delta: {} is not in (0, 1)",
            cfg.delta
        )));
    }
    if !(0.0..1.0).contains(&cfg.problem.gamma) {
        return Err(Error::Usage(format!(
            "problem.gamma: {} is outside [0, 1)",
            cfg.problem.gamma
        )));
    }
    if cfg.problem.states.0 > cfg.problem.states.1 || cfg.problem.actions.0 > cfg.problem.actions.1
    {
        return Err(Error::Usage(
            "problem.states / problem.actions: empty range".into(),
        ));
    }
    if !(cfg.f_max.is_finite() && cfg.f_max >= 0.0 && cfg.error_scale.is_finite()) {
        return Err(Error::Usage(
            "f_max / error_scale: must be finite, f_max ≥ 0".into(),
        ));
    }
    // The interval's own validation of the confidence.
    stats::clopper_pearson(0, 1, cfg.confidence)?;
    Ok(())
}

fn note(claim: &str) -> &'static str {
    match claim {
        "lemma1" => {
            "as printed f is unrestricted; checked for f = Q* (no (1−γ) factor), exactly in the \
             fixed-design reading (N(s,a) = n given, successors i.i.d.), at every pair of D of the \
             stochastic problems, at each γ of lemma1_gammas; `normalised` is f = (1−γ)Q*, ‖f‖∞ ≤ R_max (a theorem there: \
             Weissman et al.'s L1 bound with a union bound); `measured` is over fresh datasets"
        }
        "lemma3" => {
            "as printed: π̂ the pessimistic greedy policy, R of Definition 4 under T's kernel, \
             sup over d > 0; refuted only where the right-hand side is finite and decided; \
             `repaired`: γ^t C_t ‖f1 − f2‖_d (a theorem; checked, not refuted)"
        }
        "cor1" => {
            "as printed: the sum over pairs with d > 0 of γ^t/R(π1), f* the fixed point of T; \
             `repaired`: γ^t C_t ‖f1 − f*‖_d"
        }
        "lemma4" => {
            "as printed: exact iterates f_k = T f_{k−1}, Δ0 = ‖f0 − f*‖∞ (then ε_max = 0 and the \
             bound follows from the sup-norm contraction, since R(π0) ≥ 1: proved on the page, \
             so `holds: true` means proved and never refuted); `delta0_d` reads ‖Δ0‖_d as \
             ‖f0 − f*‖_d; `approximate*`: f_{t+1} = T f_t + e_{t+1}"
        }
        "lemma5" => {
            "as printed, O(·) constant unknown: refuted only by RHS = 0 < LHS; ζ = ζ of f̂_k, \
             f̂_0 = 0, k finite and ∞ (at k = ∞ the LHS is 0)"
        }
        _ => "",
    }
}

/// Runs the experiment: problems `seed … seed+instances−1` in parallel (the result does not depend
/// on the threads), each drawn deterministic and stochastic; the first refuting case of each
/// (claim, reading) is shrunk.
pub fn run(cfg: &LemmasConfig) -> Result<LemmasReport> {
    validate(cfg)?;
    let start = std::time::Instant::now();
    let runs: Vec<Result<ProblemRun>> = (0..cfg.instances as u64)
        .into_par_iter()
        .map(|i| run_problem(cfg, cfg.seed.wrapping_add(i)))
        .collect();
    let runs: Vec<ProblemRun> = runs.into_iter().collect::<Result<_>>()?;
    let mut claims = std::collections::BTreeMap::new();
    for claim in ["lemma1", "lemma3", "cor1", "lemma4", "lemma5"] {
        let mut rows: Vec<ReadingCounts> = Vec::new();
        for r in &runs {
            for (kind, det, v) in &r.outcomes {
                if claim_of(kind) != claim {
                    continue;
                }
                for (i, name) in reading_names(kind).iter().enumerate() {
                    let row = match rows.iter().position(|x| x.reading == *name) {
                        Some(j) => &mut rows[j],
                        None => {
                            rows.push(ReadingCounts {
                                reading: name.to_string(),
                                ..Default::default()
                            });
                            rows.last_mut().expect("pushed")
                        }
                    };
                    row.checked += 1;
                    match v[i] {
                        Tri::True => row.holds += 1,
                        Tri::False => {
                            row.refuted += 1;
                            if row.first_counterexample.is_none() {
                                let (_, cs) = cases(cfg, r.seed, *det);
                                let c = cs
                                    .into_iter()
                                    .find(|(k, _)| k == kind)
                                    .map(|x| x.1)
                                    .expect("the case is redrawn");
                                let c = if cfg.shrink {
                                    shrink(kind, &c, i, cfg)
                                } else {
                                    c
                                };
                                row.first_counterexample = Some(case_json(kind, r.seed, *det, &c));
                            }
                        }
                        Tri::Unknown => row.undecided += 1,
                    }
                }
            }
        }
        let printed = &rows[0];
        let counterexamples = printed.refuted;
        let holds = if counterexamples > 0 {
            Some(false)
        } else if claim == "lemma4" && printed.undecided == 0 && printed.checked > 0 {
            Some(true)
        } else {
            None
        };
        let measured = if claim == "lemma1" && cfg.resamples > 0 {
            let mut out = Vec::new();
            for (gamma, reading) in cfg
                .lemma1_gammas
                .iter()
                .flat_map(|&g| Lemma1Reading::ALL.map(|r| (g, r)))
            {
                let per: Vec<(u64, &Resampled)> = runs
                    .iter()
                    .flat_map(|r| {
                        r.resampled
                            .iter()
                            .filter(move |x| x.0 == reading && x.1 == gamma)
                            .map(move |x| (r.seed, &x.2))
                    })
                    .collect();
                let mut totals = Resampled::default();
                let mut below = 0;
                let mut worst: Option<(u64, f64)> = None;
                for (seed, x) in &per {
                    totals.trials += x.trials;
                    totals.holds += x.holds;
                    totals.undecided += x.undecided;
                    totals.pair_absent += x.pair_absent;
                    let ci =
                        stats::clopper_pearson(x.holds + x.undecided, x.trials, cfg.confidence)?;
                    if ci.hi < 1.0 - cfg.delta {
                        below += 1;
                    }
                    let fr = x.holds as f64 / x.trials as f64;
                    if worst.is_none_or(|w| fr < w.1) {
                        worst = Some((*seed, fr));
                    }
                }
                out.push(Lemma1Measured {
                    reading: reading.name().into(),
                    gamma,
                    problems: per.len(),
                    pooled: stats::clopper_pearson(totals.holds, totals.trials, cfg.confidence)?,
                    totals,
                    problems_below: below,
                    worst,
                });
            }
            Some(out)
        } else {
            None
        };
        claims.insert(
            claim.to_string(),
            ClaimReport {
                holds,
                counterexamples,
                first_counterexample: rows[0].first_counterexample.clone(),
                note: note(claim).into(),
                readings: rows,
                measured,
            },
        );
    }
    Ok(LemmasReport {
        config: cfg.clone(),
        claims,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Whether some claim as printed was refuted (the CLI's exit 1).
pub fn refuted(report: &LemmasReport) -> bool {
    report.claims.values().any(|c| c.counterexamples > 0)
}

/// The Markdown tables of a report.
pub fn markdown(report: &LemmasReport) -> String {
    let c = &report.config;
    let mut out = format!(
        "Lemmas 1, 3, 4, 5 and Corollary 1 (App. A.2): {} random problems (seeds {}…), each drawn \
         deterministic and stochastic, γ = {}, t ∈ {:?}, k ∈ {:?} (approximate: {:?}), δ = {}.\n\n",
        c.instances,
        c.seed,
        c.problem.gamma,
        c.horizons,
        c.iterations,
        c.approximate_iterations,
        c.delta
    );
    out.push_str("| claim | holds (as printed) | counterexamples | reading | checked | holds | refuted | undecided |\n");
    out.push_str("|---|---|---|---|---|---|---|---|\n");
    for (name, cl) in &report.claims {
        for (i, r) in cl.readings.iter().enumerate() {
            let (h, n) = if i == 0 {
                (
                    match cl.holds {
                        Some(true) => "true".to_string(),
                        Some(false) => "**false**".to_string(),
                        None => "undecided".to_string(),
                    },
                    cl.counterexamples.to_string(),
                )
            } else {
                (String::new(), String::new())
            };
            out.push_str(&format!(
                "| {} | {h} | {n} | {} | {} | {} | {} | {} |\n",
                if i == 0 { name.as_str() } else { "" },
                r.reading,
                r.checked,
                r.holds,
                r.refuted,
                r.undecided
            ));
        }
    }
    if let Some(ms) = report
        .claims
        .get("lemma1")
        .and_then(|c| c.measured.as_ref())
    {
        out.push_str(&format!(
            "\nLemma 1 over {} fresh datasets per stochastic problem (the pair with the most \
             tuples fixed first):\n\n| f | γ | problems | trials | bound holds | undecided | pair \
             absent | pooled frequency ({:.0}% Clopper–Pearson) | problems with upper end < 1 − δ \
             | worst problem (seed: frequency) |\n|---|---|---|---|---|---|---|---|---|---|\n",
            c.resamples,
            100.0 * c.confidence
        ));
        for m in ms {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.4} [{:.4}, {:.4}] | {} | {} |\n",
                m.reading,
                m.gamma,
                m.problems,
                m.totals.trials,
                m.totals.holds,
                m.totals.undecided,
                m.totals.pair_absent,
                m.pooled.estimate,
                m.pooled.lo,
                m.pooled.hi,
                m.problems_below,
                m.worst.map_or("—".into(), |(s, f)| format!("{s}: {f:.3}"))
            ));
        }
    }
    out.push_str("\nNotes (what each verdict covers):\n\n");
    for (name, cl) in &report.claims {
        out.push_str(&format!("* {name}: {}\n", cl.note));
    }
    out.push_str(&format!(
        "\nf64, tolerance {}; {:.2} s.\n",
        c.tolerance, report.seconds
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::thm2;
    use crate::test_util::{q, sample};
    use crate::theory::lemma1::lemma1_probability;

    #[test]
    fn lemma1_fails_for_unnormalised_q_star_and_holds_normalised() {
        // s0 → s1 or s2 (1/2 each), s1 absorbing with reward 1, s2 absorbing with reward 0,
        // γ = 9/10; one tuple at (s0, a0).
        let mdp = TabularMdp::stochastic(
            vec!["s0".into(), "s1".into(), "s2".into()],
            vec!["a0".into()],
            q(9, 10),
            vec![
                vec![(1, q(1, 2)), (2, q(1, 2))],
                vec![(1, q(1, 1))],
                vec![(2, q(1, 1))],
            ],
            Some(vec![q(0, 1), q(1, 1), q(0, 1)]),
        );
        let data = vec![sample(0, 0, q(0, 1), 1)];
        let rows = mdp.rows();
        let qs = optimal_q(&rows, mdp.reward.as_ref().unwrap(), &mdp.gamma, 3, 1).unwrap();
        let lit = lemma1_instance(
            &mdp,
            &data,
            &Lemma1Reading::QStar.f(&qs, &mdp.gamma),
            0.1,
            200,
            1e-9,
        )
        .unwrap();
        assert_eq!(lit.len(), 1);
        assert_eq!((lit[0].prob_lo, lit[0].prob_hi), (0.0, 0.0));
        assert_eq!(lit[0].verdict, Tri::False);
        let nor = lemma1_instance(
            &mdp,
            &data,
            &Lemma1Reading::Normalised.f(&qs, &mdp.gamma),
            0.1,
            200,
            1e-9,
        )
        .unwrap();
        assert_eq!(nor[0].verdict, Tri::True);
        // The probabilities of the enumeration sum to 1.
        let v = max_values(&qs, 1);
        let (lo, hi) = lemma1_probability(&rows[0], &v, &mdp.gamma, 7, 1e300, 1e-9);
        assert!((lo - 1.0).abs() < 1e-12 && (hi - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lemma5_refuted_at_finite_k_by_an_exact_model() {
        let i = thm2::finite_k_counterexample();
        let x = lemma5(&i.mdp, &i.dataset, Some(1), 10_000, 0.0).unwrap();
        assert_eq!(x.lhs, q(1, 1));
        assert_eq!(x.rhs.value, q(0, 1));
        assert_eq!(x.verdict, Tri::False);
        let fp = lemma5(&i.mdp, &i.dataset, None, 10_000, 0.0).unwrap();
        assert_eq!(fp.verdict, Tri::True);
    }

    #[test]
    fn small_run_is_deterministic_and_counts_add_up() {
        let cfg = LemmasConfig {
            instances: 6,
            resamples: 10,
            ..Default::default()
        };
        let a = run(&cfg).unwrap();
        let b = run(&cfg).unwrap();
        assert_eq!(
            serde_json::to_value(&a.claims).unwrap(),
            serde_json::to_value(&b.claims).unwrap()
        );
        for (name, c) in &a.claims {
            for r in &c.readings {
                assert_eq!(r.checked, r.holds + r.refuted + r.undecided, "{name}");
                assert_eq!(r.refuted > 0, r.first_counterexample.is_some(), "{name}");
            }
            assert_eq!(c.counterexamples, c.readings[0].refuted);
            // Repaired statements are theorems: never refuted.
            for r in c
                .readings
                .iter()
                .filter(|r| r.reading.contains("repaired") || r.reading == "normalised")
            {
                assert_eq!(r.refuted, 0, "{name} {}", r.reading);
            }
        }
        assert_eq!(a.claims["lemma4"].readings[0].refuted, 0);
        assert!(markdown(&a).contains("| lemma3 |"));
        assert!(
            run(&LemmasConfig {
                delta: 1.5,
                ..Default::default()
            })
            .is_err()
        );
        assert!(
            run(&LemmasConfig {
                instances: 0,
                ..Default::default()
            })
            .is_err()
        );
    }
}
