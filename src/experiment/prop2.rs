//! Proposition 2, decided on instances: "if π(a|s) ∝ f(s,a), the Lyapunov value estimation (Eq. 5)
//! induces a Lyapunov policy (Definition 3)".
//!
//! For each random offline problem ([`RandomProblem`]) the pipeline is the method's own:
//! 1. ζ = the bootstrapped Q-ensemble's standard deviation on D (Eq. 7, [`ensemble`]);
//! 2. the LUC estimation and the one-step-pessimistic baseline ([`luc::estimate`]) give `f` and
//!    the policy `π ∝ f` (softmax by default);
//! 3. Definition 3 and Definition 2 are decided for `π` on the true MDP, in two readings of ζ:
//!    * `ensemble`: the ζ the method penalises;
//!    * `bellman_gap`: ζ_f of Eq. 4, the exact gap `|T^π f − T̂^π f|` of the learned `f`, which is
//!      what Definitions 1–3 are stated for;
//!
//!    with the threshold `c` set by a [`ThresholdRule`] (default: the behaviour policy's worst
//!    uncertainty on D, `c = max_{s∈D} ζ(s, π̂_β)`, so that "no more uncertain than the data").
//!
//! Each policy that is not Lyapunov is classified by `def3.exists` ([`check_exists`]) on the same
//! MDP, ζ table and c: **genuine** when some policy is Lyapunov there (LUC's is not one of them),
//! **vacuous** when none is (the instance then says nothing about LUC).
//!
//! Comparisons are in f64 with an explicit tolerance; a verdict within it is counted as undecided.

use super::RandomProblem;
use crate::certificate::{OutputFormat, certify, render};
use crate::error::{Error, Result};
use crate::mdp::{
    DatasetStates, EmpiricalModel, Instance, Policy, Sample, TabularMdp, ZetaSource,
    dataset_states, zeta_pi,
};
use crate::num::{Rational, Scalar, Tri};
use crate::solve::Status;
use crate::solve::luc::{self, EstimationConfig, Method};
use crate::theory::Settings;
use crate::theory::lyapunov::check_lyapunov;
use crate::theory::lyapunov_exists::check_exists;
use crate::theory::region::reliable_region;
use crate::theory::reliable::check_reliable;
use crate::uncertainty::ensemble::{self, EnsembleConfig};
use crate::uncertainty::{self as unc, Backup, BellmanGap, RewardModel, Unvisited};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file in the output folder that lists the files of the last run.
pub const MANIFEST: &str = "prop2-manifest.json";

/// How the threshold c of Definition 1 is chosen per instance and reading.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum ThresholdRule {
    /// `c = max_{s∈D} ζ(s, π̂_β)`, π̂_β the empirical behaviour policy (the default).
    BehaviourMax,
    /// `c = max_{s∈D} ζ(s, π)` for the policy under test: condition (1) then holds by
    /// construction and only condition (2), the Lyapunov decrease, is tested.
    PolicyMax,
    /// A fixed value.
    Value { c: f64 },
}

/// Which ζ Definitions 1–3 are decided with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Reading {
    /// The ensemble's standard deviation, the quantity LUC penalises.
    Ensemble,
    /// The exact Bellman gap ζ_f of Eq. 4 of the learned f (true P against the empirical P̂).
    BellmanGap,
}

impl Reading {
    pub const ALL: [Reading; 2] = [Reading::Ensemble, Reading::BellmanGap];
    pub fn name(self) -> &'static str {
        match self {
            Reading::Ensemble => "ensemble",
            Reading::BellmanGap => "bellman_gap",
        }
    }
}

/// The experiment's configuration (one serde object, every default documented).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Prop2Config {
    /// Number of random problems. Default 1000.
    pub instances: usize,
    /// Problem i uses the seed `seed + i`. Default 0.
    pub seed: u64,
    pub problem: RandomProblem,
    pub ensemble: EnsembleConfig,
    /// The LUC estimation; the baseline is the same with `method: baseline`.
    pub estimation: EstimationConfig,
    pub threshold: ThresholdRule,
    /// f64 comparison tolerance (relative). Default 1e-9.
    pub tolerance: f64,
    /// How many failing instances per (method, reading, genuine or vacuous) to write as fixtures.
    /// Default 3.
    pub write_failures: usize,
    /// Shrink the written failing instances (delete dataset tuples and unreachable states while
    /// the refutation persists). Default true.
    pub shrink: bool,
}

impl Default for Prop2Config {
    fn default() -> Self {
        Prop2Config {
            instances: 1000,
            seed: 0,
            problem: RandomProblem::default(),
            ensemble: EnsembleConfig::default(),
            estimation: EstimationConfig::default(),
            threshold: ThresholdRule::BehaviourMax,
            tolerance: 1e-9,
            write_failures: 3,
            shrink: true,
        }
    }
}

/// The verdicts for one (instance, method, reading).
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    pub method: Method,
    pub reading: Reading,
    pub status: Status,
    pub threshold: f64,
    pub cond1: Tri,
    pub cond2: Tri,
    pub lyapunov: Tri,
    pub reliable: Tri,
    /// The hypothesis step 1) of the paper's proof assumes "perfectly confirmed":
    /// `supp π(·|s) ⊆ supp π̂_β(·|s)` at every `s ∈ D`.
    pub support_in_data: bool,
    /// Some policy (any stationary one) is Lyapunov on this MDP, ζ and c (`def3.exists`).
    pub lyapunov_exists: Tri,
    /// Some deterministic policy is.
    pub lyapunov_exists_deterministic: Tri,
}

/// Counts over the instances for one (method, reading).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Row {
    pub method: String,
    pub reading: String,
    pub instances: usize,
    /// The estimation converged and its policy exists.
    pub converged: usize,
    /// It ran out of iterations (or diverged).
    pub not_converged: usize,
    /// The policy it asks for does not exist (`π ∝ f` with a negative or zero row of f).
    pub undefined: usize,
    pub cond1: [usize; 3],
    pub cond2: [usize; 3],
    pub lyapunov: [usize; 3],
    pub reliable: [usize; 3],
    /// Converged runs whose policy stays in the data's support on D (the proof's step 1).
    pub support_in_data: usize,
    /// Def. 3 among those.
    pub lyapunov_given_support: [usize; 3],
    /// Converged runs whose policy is not Lyapunov although some policy is (`def3.exists`):
    /// genuine failures of the claim.
    pub genuine: usize,
    /// Converged runs whose policy is not Lyapunov where no policy is: vacuous failures.
    pub vacuous: usize,
    /// Not Lyapunov, and whether any policy is was undecided (f64 tolerance).
    pub existence_undecided: usize,
    /// Among the genuine ones, where a deterministic Lyapunov policy exists too.
    pub genuine_deterministic: usize,
}

fn bump(c: &mut [usize; 3], t: Tri) {
    match t {
        Tri::True => c[0] += 1,
        Tri::False => c[1] += 1,
        Tri::Unknown => c[2] += 1,
    }
}

/// Whether a policy that is not Lyapunov fails where some policy is Lyapunov (`def3.exists`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// Some policy is Lyapunov on the same MDP, ζ and c: the method's is not one of them.
    Genuine,
    /// No policy is: the failure says nothing about the method.
    Vacuous,
    /// Existence undecided.
    Undecided,
}

impl FailureKind {
    pub fn of(exists: Tri) -> FailureKind {
        match exists {
            Tri::True => FailureKind::Genuine,
            Tri::False => FailureKind::Vacuous,
            Tri::Unknown => FailureKind::Undecided,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            FailureKind::Genuine => "genuine",
            FailureKind::Vacuous => "vacuous",
            FailureKind::Undecided => "undecided",
        }
    }
}

/// One instance whose induced policy is not Lyapunov.
#[derive(Clone, Debug, Serialize)]
pub struct Failure {
    pub seed: u64,
    pub method: Method,
    pub reading: Reading,
    pub kind: FailureKind,
    /// The fixture (luc-mdp/1) that reproduces the verdict with `luc check`.
    #[serde(skip)]
    pub instance: Instance<f64>,
}

/// The experiment's result.
#[derive(Clone, Debug, Serialize)]
pub struct Prop2Report {
    pub config: Prop2Config,
    pub rows: Vec<Row>,
    /// Instances where LUC's policy is Lyapunov and the baseline's is not, and the reverse
    /// (ensemble reading, both converged).
    pub luc_only: usize,
    pub baseline_only: usize,
    #[serde(skip)]
    pub failures: Vec<Failure>,
}

/// Everything computed for one problem.
struct Run {
    seed: u64,
    outcomes: Vec<Outcome>,
    instances: Vec<(Method, Reading, FailureKind, Instance<f64>)>,
}

fn threshold(
    rule: ThresholdRule,
    zeta: &[f64],
    pi: &Policy<f64>,
    beh: &Policy<f64>,
    d: &[usize],
    n: usize,
) -> f64 {
    let max_on = |p: &Policy<f64>| {
        let zp = zeta_pi(p, zeta, n);
        d.iter().map(|&s| zp[s]).fold(0.0, f64::max)
    };
    match rule {
        ThresholdRule::BehaviourMax => max_on(beh),
        ThresholdRule::PolicyMax => max_on(pi),
        ThresholdRule::Value { c } => c,
    }
}

/// The ensemble seed used for problem `seed`.
pub fn ensemble_seed(cfg: &Prop2Config, seed: u64) -> u64 {
    cfg.ensemble.seed ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// Runs random problem `seed` through both methods and both readings.
fn run_one(cfg: &Prop2Config, seed: u64) -> Result<Run> {
    let p = cfg.problem.draw(seed);
    decide(cfg, &p.mdp, &p.dataset, ensemble_seed(cfg, seed), seed)
}

/// The pipeline on one offline problem (an MDP and a dataset), with the ensemble seeded by
/// `ens_seed`; `seed` labels the instances it produces.
fn decide(
    cfg: &Prop2Config,
    mdp: &TabularMdp<f64>,
    dataset: &[Sample<f64>],
    ens_seed: u64,
    seed: u64,
) -> Result<Run> {
    let (n, m, g) = (mdp.n_states, mdp.n_actions, mdp.gamma);
    let ens = ensemble::fit(
        n,
        m,
        g,
        dataset,
        None,
        &EnsembleConfig {
            seed: ens_seed,
            ..cfg.ensemble.clone()
        },
    )?;
    let z_ens = ens.std();
    let d = dataset_states(n, dataset, DatasetStates::First);
    let beh = EmpiricalModel::new(n, m, dataset).behaviour_policy();
    let mut outcomes = Vec::new();
    let mut instances = Vec::new();
    for method in [Method::Luc, Method::Baseline] {
        let ecfg = EstimationConfig {
            method,
            ..cfg.estimation.clone()
        };
        let est = luc::estimate(n, m, g, dataset, &z_ens, &ecfg)?;
        for reading in Reading::ALL {
            let (status, pi) = match (&est.policy, est.convergence.status) {
                (Some(pi), Status::Converged) => (Status::Converged, pi.clone()),
                (_, st) => {
                    outcomes.push(Outcome {
                        method,
                        reading,
                        status: if st == Status::Converged {
                            Status::Undefined
                        } else {
                            st
                        },
                        threshold: f64::NAN,
                        cond1: Tri::Unknown,
                        cond2: Tri::Unknown,
                        lyapunov: Tri::Unknown,
                        reliable: Tri::Unknown,
                        support_in_data: false,
                        lyapunov_exists: Tri::Unknown,
                        lyapunov_exists_deterministic: Tri::Unknown,
                    });
                    continue;
                }
            };
            let (zeta, source) = match reading {
                Reading::Ensemble => (z_ens.clone(), ZetaSource::Explicit),
                Reading::BellmanGap => exact_gap(mdp, dataset, &pi, &est.f),
            };
            let c = threshold(cfg.threshold, &zeta, &pi, &beh, &d, n);
            let zp = zeta_pi(&pi, &zeta, n);
            let def3 = check_lyapunov(mdp, &pi, &zp, &c, &d, cfg.tolerance);
            let region = reliable_region(zp, c, cfg.tolerance);
            let def2 = check_reliable(mdp, &pi, &region, &d, 0);
            let exists = check_exists(mdp, &zeta, &c, &d, cfg.tolerance);
            outcomes.push(Outcome {
                method,
                reading,
                status,
                threshold: c,
                cond1: def3.cond1,
                cond2: def3.cond2,
                lyapunov: def3.lyapunov,
                reliable: def2.holds,
                support_in_data: d
                    .iter()
                    .all(|&s| (0..m).all(|a| !pi.in_support(s, a) || beh.in_support(s, a))),
                lyapunov_exists: exists.exists,
                lyapunov_exists_deterministic: exists.exists_deterministic,
            });
            if def3.lyapunov == Tri::False {
                let kind = FailureKind::of(exists.exists);
                instances.push((
                    method,
                    reading,
                    kind,
                    fixture_instance(
                        mdp, dataset, pi, zeta, source, c, seed, ens_seed, method, reading, kind,
                    ),
                ));
            }
        }
    }
    Ok(Run {
        seed,
        outcomes,
        instances,
    })
}

/// ζ_f of Eq. 4 for the learned `f` and policy `π`, computed in exact arithmetic from the f64
/// numbers as they are (every double is a rational), then rounded once: the gap at a pair the data
/// saw exactly (a deterministic pair) is then exactly 0, not rounding noise.
fn exact_gap(
    mdp: &TabularMdp<f64>,
    data: &[Sample<f64>],
    pi: &Policy<f64>,
    f: &[f64],
) -> (Vec<f64>, ZetaSource) {
    let q = |x: f64| Rational::from_float(x).unwrap_or_else(|| Rational::from_integer(0.into()));
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let rows: Vec<Vec<(u32, Rational)>> = (0..n * m)
        .map(|k| {
            mdp.transitions(k / m, k % m)
                .into_iter()
                .map(|(t, p)| (t as u32, q(p)))
                .collect()
        })
        .collect();
    let mq = TabularMdp::stochastic(
        mdp.state_names.clone(),
        mdp.action_names.clone(),
        q(mdp.gamma),
        rows,
        None,
    );
    let dq: Vec<Sample<Rational>> = data
        .iter()
        .map(|x| Sample {
            s: x.s,
            a: x.a,
            r: q(x.r),
            next: x.next,
        })
        .collect();
    let pq = Policy {
        n_actions: m,
        probs: pi.probs.iter().map(|&p| q(p)).collect(),
    };
    let spec = BellmanGap {
        f: f.iter().map(|&x| q(x)).collect(),
        backup: Backup::Policy,
        reward: RewardModel::Known,
        unvisited: Unvisited::ZeroModel,
    };
    let z = unc::bellman_gap(&mq, &dq, &pq, &spec);
    (z.iter().map(Scalar::as_f64).collect(), spec.source())
}

#[allow(clippy::too_many_arguments)]
fn fixture_instance(
    mdp: &TabularMdp<f64>,
    data: &[Sample<f64>],
    policy: Policy<f64>,
    zeta: Vec<f64>,
    source: ZetaSource,
    c: f64,
    seed: u64,
    ens_seed: u64,
    method: Method,
    reading: Reading,
    kind: FailureKind,
) -> Instance<f64> {
    let method_name = match method {
        Method::Luc => "luc",
        Method::Baseline => "baseline",
    };
    Instance {
        name: format!(
            "prop2-{method_name}-{}-{}-seed{seed}",
            reading.name(),
            kind.name()
        ),
        description: format!(
            "Proposition 2 search (luc experiment prop2): the policy π ∝ f of the {method_name} \
             estimation on (a shrunk form of) random problem {seed}, with ζ read as `{}`; \
             Definition 3 does not hold. {} The ensemble's seed is {ens_seed}.",
            reading.name(),
            match kind {
                FailureKind::Genuine =>
                    "A genuine failure: some policy is Lyapunov on this MDP, ζ and c (def3.exists).",
                FailureKind::Vacuous =>
                    "A vacuous failure: no policy is Lyapunov on this MDP, ζ and c (def3.exists).",
                FailureKind::Undecided => "Whether any policy is Lyapunov here is undecided.",
            }
        ),
        mdp: mdp.clone(),
        dataset: data.to_vec(),
        policy,
        zeta,
        zeta_source: source,
        threshold: Some(c),
        horizon: None,
        dataset_states: DatasetStates::First,
        linear: None,
    }
}

/// Runs the pipeline for `(method, reading)` on a problem; returns the failure's kind and the
/// instance (MDP, D, the method's policy, ζ, c) if its policy is refuted (Def. 3 false), only of
/// `kind` when one is given. A committed counterexample is reproduced from its MDP and dataset
/// with this.
#[allow(clippy::too_many_arguments)]
pub fn refuted_as(
    cfg: &Prop2Config,
    mdp: &TabularMdp<f64>,
    data: &[Sample<f64>],
    ens_seed: u64,
    seed: u64,
    method: Method,
    reading: Reading,
    kind: Option<FailureKind>,
) -> Option<(FailureKind, Instance<f64>)> {
    let run = decide(cfg, mdp, data, ens_seed, seed).ok()?;
    let o = run
        .outcomes
        .iter()
        .find(|o| o.method == method && o.reading == reading)?;
    if o.lyapunov != Tri::False {
        return None;
    }
    run.instances
        .into_iter()
        .find(|(m, r, k, _)| *m == method && *r == reading && kind.is_none_or(|x| x == *k))
        .map(|x| (x.2, x.3))
}

/// The MDP restricted to the states reachable (under any action) from the dataset's states,
/// renumbered, with the dataset mapped along.
pub fn restrict(
    mdp: &TabularMdp<f64>,
    data: &[Sample<f64>],
) -> (TabularMdp<f64>, Vec<Sample<f64>>) {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let mut keep = vec![false; n];
    let mut stack: Vec<usize> = data.iter().map(|x| x.s).collect();
    while let Some(s) = stack.pop() {
        if std::mem::replace(&mut keep[s], true) {
            continue;
        }
        for a in 0..m {
            for &t in mdp.support(s, a) {
                if !keep[t as usize] {
                    stack.push(t as usize);
                }
            }
        }
    }
    let mut index = vec![usize::MAX; n];
    let kept: Vec<usize> = (0..n).filter(|&s| keep[s]).collect();
    for (i, &s) in kept.iter().enumerate() {
        index[s] = i;
    }
    let rows: Vec<Vec<(u32, f64)>> = kept
        .iter()
        .flat_map(|&s| (0..m).map(move |a| (s, a)))
        .map(|(s, a)| {
            mdp.transitions(s, a)
                .into_iter()
                .map(|(t, p)| (index[t] as u32, p))
                .collect()
        })
        .collect();
    let reward = mdp.reward.as_ref().map(|r| {
        kept.iter()
            .flat_map(|&s| (0..m).map(move |a| r[s * m + a]))
            .collect()
    });
    let names: Vec<String> = (0..kept.len()).map(|i| format!("s{i}")).collect();
    let out = TabularMdp::stochastic(names, mdp.action_names.clone(), mdp.gamma, rows, reward);
    let data = data
        .iter()
        .map(|x| Sample {
            s: index[x.s],
            a: x.a,
            r: x.r,
            next: index[x.next],
        })
        .collect();
    (out, data)
}

/// Shrinks a refuting problem: deletes dataset tuples one at a time (keeping each deletion after
/// which the refutation persists, with the same ensemble seed) and drops the states the rest of
/// the data cannot reach, until nothing more can go. Returns the shrunk refuting instance, or
/// `None` if random problem `seed` does not refute `(method, reading)`.
pub fn shrink(
    cfg: &Prop2Config,
    seed: u64,
    method: Method,
    reading: Reading,
) -> Option<Instance<f64>> {
    let p = cfg.problem.draw(seed);
    let es = ensemble_seed(cfg, seed);
    let (mut mdp, mut data) = restrict(&p.mdp, &p.dataset);
    // Every step keeps the failure's kind: a genuine failure stays genuine.
    let (kind, mut best) = refuted_as(cfg, &mdp, &data, es, seed, method, reading, None)?;
    loop {
        let mut changed = false;
        let mut i = 0;
        while i < data.len() && data.len() > 1 {
            let mut d2 = data.clone();
            d2.remove(i);
            let (m2, d2) = restrict(&mdp, &d2);
            if let Some((_, inst)) =
                refuted_as(cfg, &m2, &d2, es, seed, method, reading, Some(kind))
            {
                (mdp, data, best) = (m2, d2, inst);
                changed = true;
            } else {
                i += 1;
            }
        }
        if !changed {
            return Some(best);
        }
    }
}

/// Runs the experiment (in parallel over problems; the result does not depend on the threads).
pub fn run(cfg: &Prop2Config, progress: &indicatif::ProgressBar) -> Result<Prop2Report> {
    super::check_run(cfg.instances, cfg.tolerance)?;
    let runs: Vec<Result<Run>> = (0..cfg.instances as u64)
        .into_par_iter()
        .map(|i| {
            let r = run_one(cfg, cfg.seed.wrapping_add(i));
            progress.inc(1);
            r
        })
        .collect();
    let mut rows: Vec<Row> = Vec::new();
    let mut failures = Vec::new();
    let (mut luc_only, mut baseline_only) = (0, 0);
    for r in runs {
        let r = r?;
        let lyap = |m: Method| {
            r.outcomes
                .iter()
                .find(|o| o.method == m && o.reading == Reading::Ensemble)
                .map(|o| o.lyapunov)
        };
        match (lyap(Method::Luc), lyap(Method::Baseline)) {
            (Some(Tri::True), Some(Tri::False)) => luc_only += 1,
            (Some(Tri::False), Some(Tri::True)) => baseline_only += 1,
            _ => {}
        }
        for o in &r.outcomes {
            let method = format!("{:?}", o.method).to_lowercase();
            let idx = match rows
                .iter()
                .position(|x| x.method == method && x.reading == o.reading.name())
            {
                Some(i) => i,
                None => {
                    rows.push(Row {
                        method: method.clone(),
                        reading: o.reading.name().into(),
                        ..Default::default()
                    });
                    rows.len() - 1
                }
            };
            let row = &mut rows[idx];
            row.instances += 1;
            match o.status {
                Status::Undefined => row.undefined += 1,
                Status::MaxIterations | Status::Diverged => row.not_converged += 1,
                Status::Converged => {}
            }
            if o.status == Status::Converged {
                row.converged += 1;
                bump(&mut row.cond1, o.cond1);
                bump(&mut row.cond2, o.cond2);
                bump(&mut row.lyapunov, o.lyapunov);
                bump(&mut row.reliable, o.reliable);
                if o.support_in_data {
                    row.support_in_data += 1;
                    bump(&mut row.lyapunov_given_support, o.lyapunov);
                }
                if o.lyapunov == Tri::False {
                    match o.lyapunov_exists {
                        Tri::True => {
                            row.genuine += 1;
                            if o.lyapunov_exists_deterministic == Tri::True {
                                row.genuine_deterministic += 1;
                            }
                        }
                        Tri::False => row.vacuous += 1,
                        Tri::Unknown => row.existence_undecided += 1,
                    }
                }
            }
        }
        for (method, reading, kind, inst) in r.instances {
            let kept = failures
                .iter()
                .filter(|f: &&Failure| f.method == method && f.reading == reading && f.kind == kind)
                .count();
            if kept < cfg.write_failures {
                let instance = if cfg.shrink {
                    shrink(cfg, r.seed, method, reading).unwrap_or(inst)
                } else {
                    inst
                };
                failures.push(Failure {
                    seed: r.seed,
                    method,
                    reading,
                    kind,
                    instance,
                });
            }
        }
    }
    Ok(Prop2Report {
        config: cfg.clone(),
        rows,
        luc_only,
        baseline_only,
        failures,
    })
}

impl Prop2Report {
    /// Proposition 2 is refuted on these instances: some LUC policy is not Lyapunov.
    pub fn refuted(&self) -> bool {
        self.rows
            .iter()
            .any(|r| r.method == "luc" && r.lyapunov[1] > 0)
    }

    /// The table: for each (method, reading), how many induced policies satisfy each condition
    /// (holds / fails / undecided).
    pub fn table(&self) -> String {
        let t = |c: &[usize; 3]| format!("{} / {} / {}", c[0], c[1], c[2]);
        let mut out = String::new();
        out.push_str(
            "| method | ζ read as | instances | converged / not / undefined | Def. 3 (1) | Def. 3 (2) | Lyapunov | not Lyapunov: genuine / vacuous / undecided | reliable (Def. 2) | supp π ⊆ supp π̂_β | Lyapunov, given supp |\n",
        );
        out.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        for r in &self.rows {
            let runs = format!("{} / {} / {}", r.converged, r.not_converged, r.undefined);
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} / {} / {} | {} | {} | {} |\n",
                r.method,
                r.reading,
                r.instances,
                runs,
                t(&r.cond1),
                t(&r.cond2),
                t(&r.lyapunov),
                r.genuine,
                r.vacuous,
                r.existence_undecided,
                t(&r.reliable),
                r.support_in_data,
                t(&r.lyapunov_given_support)
            ));
        }
        out.push_str(&format!(
            "\nCells are holds / fails / undecided (f64, tolerance {}), over the converged runs ({:?} \
             policies). A policy that is not Lyapunov is a *genuine* failure when some policy is \
             Lyapunov on the same MDP, ζ and c (`def3.exists`, every stationary policy), and a \
             *vacuous* one when none is. With ζ read as `ensemble`, LUC's policy is Lyapunov where \
             the baseline's is not on {} instances, and the reverse on {}.\n",
            self.config.tolerance,
            self.config.estimation.policy,
            self.luc_only,
            self.baseline_only
        ));
        out
    }

    /// Writes each kept failing instance as a `luc-mdp/1` fixture and its JSON certificate into
    /// `dir` (each file atomically); returns the paths written. The files of the previous run in
    /// `dir`, listed in its `prop2-manifest.json`, are removed first, so the folder holds one run;
    /// no other file is touched.
    pub fn write_failures(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
        let manifest = dir.join(MANIFEST);
        if manifest.exists() {
            let text = crate::io::read_to_string_bounded(&manifest)?;
            let old: Vec<String> = serde_json::from_str(&text).map_err(|e| Error::Parse {
                file: manifest.display().to_string(),
                path: "(root)".into(),
                msg: format!("not a list of file names: {e}"),
            })?;
            for name in old {
                // Only plain names of our own files: never a path out of `dir`.
                if name.starts_with("prop2-") && !name.contains(['/', '\\']) {
                    let p = dir.join(&name);
                    if p.exists() {
                        std::fs::remove_file(&p).map_err(Error::io(&p))?;
                    }
                }
            }
        }
        let mut out = Vec::new();
        for f in &self.failures {
            let name = &f.instance.name;
            let fx = dir.join(format!("{name}.json"));
            let text = serde_json::to_string_pretty(&crate::fixture::to_json(&f.instance))
                .map_err(|e| Error::Unsupported(e.to_string()))?;
            crate::io::write_atomic(&fx, format!("{text}\n").as_bytes())?;
            let settings = Settings {
                tolerance: self.config.tolerance,
                ..Settings::default()
            };
            let rep = certify(&f.instance, &settings)?;
            let cert = dir.join(format!("{name}.cert.json"));
            crate::io::write_atomic(
                &cert,
                render(&f.instance, &rep, OutputFormat::Json).as_bytes(),
            )?;
            out.push(fx);
            out.push(cert);
        }
        let names: Vec<String> = out
            .iter()
            .filter_map(|p| p.file_name().and_then(|n| n.to_str()).map(String::from))
            .collect();
        let text =
            serde_json::to_string_pretty(&names).map_err(|e| Error::Unsupported(e.to_string()))?;
        crate::io::write_atomic(&manifest, format!("{text}\n").as_bytes())?;
        Ok(out)
    }
}
