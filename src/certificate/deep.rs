//! [features `sim`, `deep`] The statistical certificate of a trained deep policy: the
//! claims that [`super::certify`] decides exactly on a finite MDP, estimated on a MuJoCo agent.
//!
//! * ζ is the ensemble's spread: ζ(s,a) = std_j Q_j(s,a) over the K critics (Eq. 7 with the
//!   standard deviation, unbiased as in the reference code), and ζ(s,π) = E_{a~π(·|s)} ζ(s,a)
//!   (the definition below Eq. 4) by `zeta_samples` Monte Carlo actions per state.
//! * The transition M(s,a) of Definition 3 is the simulator itself: the dataset row's
//!   `infos/qpos`, `infos/qvel` restored and stepped once ([`crate::sim::Env::transition`]).
//! * Every "for all s" becomes a violation rate over sampled states with an exact
//!   (Clopper–Pearson) interval, and a verdict against a tolerated rate p: `supported` when the
//!   interval's upper end is ≤ p, `refuted` when its lower end is > p, else `undecided`.
//!
//! | id | estimated |
//! |---|---|
//! | `def1.region` | Def. 1: the fraction of dataset states in G = {s : ζ(s,π) ≤ c} |
//! | `def3.cond1` | Def. 3 (1): the rate of dataset states with ζ(s,π) > c |
//! | `def3.cond2` | Def. 3 (2): the rate of dataset states s with max over m actions â ~ π(·\|s) of ζ(M(s,â),π) > ζ(s,π) |
//! | `def3.lyapunov` | the rate of dataset states violating (1) or (2) |
//! | `thm1.reachable` | the decrease of (2) at the states the policy's rollouts from D ∩ G reach (the hypothesis under which the exact harness proves Thm. 1) |
//! | `def2.reliable` | Def. 2: the rate of rollouts from D ∩ G that leave G within the horizon |
//! | `def2.recovery` | Fig. 3: the rate of excursions out of G that start at a perturbation and return to G |
//! | `lemma2.identity` | Lemma 2: the telescoped form of ζ_T/ζ_0 along each rollout, and the risk sup_T E[ζ_T/ζ_0] |
//! | `prop3.bound` | Prop. 3 (Eq. 78–81): the rate of rollouts whose telescoped sum exceeds (1−γ^T)/(1−γ)·max_{s∈D}(γE ζ(s',π) − ζ(s,π)) |
//!
//! All sampling is seeded from one seed: the dataset rows (ChaCha8), the policy's actions and
//! the Monte Carlo actions of ζ (libtorch's generator, reseeded per batch), the perturbations
//! (ChaCha8 per rollout). The ensemble and actor run in batches, never one state at a time.

use super::stats::{self, Decision, Interval, Sprt};
use crate::data::D4rlArrays;
use crate::deep::agent::{Agent, step_seed};
use crate::error::{Error, Result};
use crate::sim::{Env, Kind as EnvKind, MAX_EPISODE_STEPS, Perturbed};
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{Value, json};
use tch::{Device, Kind, Tensor};

pub const FORMAT: &str = "luc-deep-certificate/1";

/// The claims of a deep certificate, in the report's order (`def2.perturbed` only with a
/// perturbation).
pub const CLAIM_IDS: [&str; 10] = [
    "def1.region",
    "def3.cond1",
    "def3.cond2",
    "def3.lyapunov",
    "def2.reliable",
    "def2.perturbed",
    "def2.recovery",
    "thm1.reachable",
    "lemma2.identity",
    "prop3.bound",
];

/// How the threshold c of Definition 1 is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "value")]
pub enum Threshold {
    /// c given.
    Given(f64),
    /// c = this quantile of ζ(s,π) over a calibration sample of dataset states drawn apart from
    /// the states the claims are estimated on.
    Quantile(f64),
}

/// The actions of the rollouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RolloutActions {
    /// `tanh(mean)`: the deployed policy (`luc eval`'s).
    Mean,
    /// Samples of π(·|s): its support, as Definition 2 reads "reachable".
    Sample,
}

/// What a certificate samples and how it decides.
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    pub threshold: Threshold,
    /// Dataset states the Def. 1 and Def. 3 rates are estimated on (drawn with replacement).
    pub states: usize,
    /// Dataset states of the quantile threshold's calibration sample.
    pub calibration: usize,
    /// m: actions drawn from π(·|s) per state for Def. 3 (2).
    pub actions: usize,
    /// Monte Carlo actions per state in ζ(s,π).
    pub zeta_samples: usize,
    /// Rollouts from dataset states in G (Def. 2).
    pub rollouts: usize,
    /// Rollout horizon H (≤ the 1000-step time limit).
    pub horizon: usize,
    /// Visited states of the rollouts at which the closed-loop decrease is checked.
    pub closed_loop_states: usize,
    /// Table 5 perturbation of the rollouts: (scale, interval), or none.
    pub perturbation: Option<(f64, usize)>,
    pub rollout_actions: RolloutActions,
    /// 1 − δ of every interval.
    pub confidence: f64,
    /// p: the violation rate a "for all" claim tolerates.
    pub tolerated_rate: f64,
    pub seed: u64,
    /// Violations listed per claim (the worst first).
    pub worst: usize,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            threshold: Threshold::Quantile(0.9),
            states: 10_000,
            calibration: 2_000,
            actions: 10,
            zeta_samples: 10,
            rollouts: 100,
            horizon: 1000,
            closed_loop_states: 1000,
            perturbation: None,
            rollout_actions: RolloutActions::Mean,
            confidence: 0.95,
            tolerated_rate: 0.05,
            seed: 0,
            worst: 5,
        }
    }
}

impl Settings {
    /// Every field in range; the error names the option at fault.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Usage(m));
        match self.threshold {
            Threshold::Given(c) if !(c.is_finite() && c >= 0.0) => {
                return bad(format!("--threshold {c}: must be finite and ≥ 0"));
            }
            Threshold::Quantile(q) if !(q.is_finite() && 0.0 < q && q < 1.0) => {
                return bad(format!("--quantile {q}: must be in (0, 1)"));
            }
            _ => {}
        }
        for (name, v) in [
            ("--states", self.states),
            ("--actions", self.actions),
            ("--zeta-samples", self.zeta_samples),
            ("--horizon", self.horizon),
        ] {
            if v == 0 {
                return bad(format!("{name} {v}: must be at least 1"));
            }
        }
        if matches!(self.threshold, Threshold::Quantile(_)) && self.calibration == 0 {
            return bad("--calibration 0: a quantile threshold needs calibration states".into());
        }
        if self.horizon > MAX_EPISODE_STEPS {
            return bad(format!(
                "--horizon {}: at most the time limit, {MAX_EPISODE_STEPS}",
                self.horizon
            ));
        }
        if let Some((s, i)) = self.perturbation
            && !(s.is_finite() && s >= 0.0 && i >= 1)
        {
            return bad(format!(
                "--perturb {s}:{i}: the scale must be finite and ≥ 0, the interval ≥ 1"
            ));
        }
        if !(self.confidence > 0.5 && self.confidence < 1.0) {
            return bad(format!(
                "--confidence {}: must be in (0.5, 1) (Wald's test needs error rates below 1/2)",
                self.confidence
            ));
        }
        if !(self.tolerated_rate > 0.0 && self.tolerated_rate < 0.5) {
            return bad(format!(
                "--rate {}: must be in (0, 0.5)",
                self.tolerated_rate
            ));
        }
        Ok(())
    }
}

// Distinct streams of the one seed.
const ROWS: u64 = 0x524f_5753;
const CALIB: u64 = 0x4341_4c49;
const STARTS: u64 = 0x5354_4152;
const ZETA: u64 = 0x5a45_5441;
const ACTS: u64 = 0x4143_5453;
const PERTURB: u64 = 0x5045_5254;
const CLOSED: u64 = 0x434c_4f53;

/// States per ensemble batch (each repeated `zeta_samples` times).
const BATCH_ROWS: usize = 16_384;

fn to_f64(t: &Tensor) -> Result<Vec<f64>> {
    Vec::<f64>::try_from(t.to_kind(Kind::Double).to_device(Device::Cpu).reshape([-1]))
        .map_err(|e| Error::Unsupported(format!("reading a tensor back: {e}")))
}

fn to_f32(t: &Tensor) -> Result<Vec<f32>> {
    Vec::<f32>::try_from(t.to_kind(Kind::Float).to_device(Device::Cpu).reshape([-1]))
        .map_err(|e| Error::Unsupported(format!("reading a tensor back: {e}")))
}

/// ζ(s,π) = E_{a~π(·|s)} std_j Q_j(s,a) for the rows of `obs` (`[B·D]`, row-major), by `n`
/// actions per state, with **common random numbers**: the same n standard-normal vectors
/// ε₁…ε_n (drawn once from `seed`) give every state its actions a_k = tanh(μ(s) + σ(s)ε_k). So
/// the estimate is one deterministic function of the state: comparing ζ̂(s) with ζ̂(M(s,â))
/// (Def. 3 (2)) or with c along a rollout compares the function, not two independent Monte
/// Carlo draws (which, for a successor one step away, would "violate" the decrease with
/// probability about m/(m+1) whatever the policy). One batched ensemble pass per
/// [`BATCH_ROWS`] rows.
pub fn zeta_pi(agent: &Agent, obs: &[f32], n: usize, seed: u64) -> Result<Vec<f64>> {
    let d = agent.obs_dim as usize;
    let a = agent.act_dim;
    tch::manual_seed(seed as i64);
    let eps = Tensor::randn([1, n as i64, a], (Kind::Float, agent.device));
    let per = (BATCH_ROWS / n).max(1);
    let mut out = Vec::with_capacity(obs.len() / d);
    for chunk in obs.chunks(per * d) {
        let b = (chunk.len() / d) as i64;
        let z = tch::no_grad(|| {
            let s = Tensor::from_slice(chunk)
                .view([b, d as i64])
                .to_device(agent.device);
            let (mean, log_std) = agent.pi.trunk(&s);
            let act = (mean.unsqueeze(1) + log_std.exp().unsqueeze(1) * &eps)
                .tanh()
                .reshape([b * n as i64, a]);
            let sr = s.repeat_interleave_self_int(n as i64, 0, None);
            agent
                .q
                .forward(&sr, &act)
                .std_dim(0, true, false)
                .view([b, n as i64])
                .mean_dim(1, false, Kind::Float)
        });
        out.extend(to_f64(&z)?);
    }
    Ok(out)
}

/// `m` actions drawn from π(·|s) for each row of `obs`, state-major (`[B·m·A]`).
fn sample_actions(agent: &Agent, obs: &[f32], m: usize, seed: u64) -> Result<Vec<f32>> {
    let d = agent.obs_dim as usize;
    let b = (obs.len() / d) as i64;
    tch::manual_seed(seed as i64);
    let a = tch::no_grad(|| {
        let s = Tensor::from_slice(obs)
            .view([b, d as i64])
            .to_device(agent.device)
            .repeat_interleave_self_int(m as i64, 0, None);
        agent.pi.sample(&s).action
    });
    to_f32(&a)
}

/// A state at which Definition 3 (2) is checked: its observation and simulator state.
#[derive(Clone, Debug)]
pub struct SimState {
    pub obs: Vec<f32>,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// States per batch of [`successor_zeta`] (each with m successors).
const SUCC_STATES: usize = 2048;

/// The one-step decrease of Definition 3 (2) at `states`: for each, `m` actions â ~ π(·|s) (drawn
/// from `seed`), the successors M(s,â) by the simulator, and `(max_â ζ(M(s,â),π),
/// mean_â ζ(M(s,â),π), any successor terminal)`, ζ by [`zeta_pi`] with `zeta_seed` (the one ζ
/// function of the certificate). The simulator steps run in parallel (rayon), the networks in
/// batches of [`SUCC_STATES`] states.
pub fn successor_zeta(
    agent: &Agent,
    kind: EnvKind,
    states: &[SimState],
    m: usize,
    zeta_samples: usize,
    zeta_seed: u64,
    seed: u64,
) -> Result<Vec<(f64, f64, bool)>> {
    let (d, a) = (agent.obs_dim as usize, agent.act_dim as usize);
    let mut out = Vec::with_capacity(states.len());
    for (bi, batch) in states.chunks(SUCC_STATES).enumerate() {
        let obs: Vec<f32> = batch.iter().flat_map(|s| s.obs.iter().copied()).collect();
        let acts = sample_actions(agent, &obs, m, step_seed(seed, bi as u64))?;
        let chunk = batch.len().div_ceil(rayon::current_num_threads().max(1));
        let succ: Vec<(Vec<f32>, Vec<bool>)> = batch
            .par_chunks(chunk)
            .enumerate()
            .map(|(ci, part)| -> Result<(Vec<f32>, Vec<bool>)> {
                let mut env = Env::new(kind)?;
                let mut o = Vec::with_capacity(part.len() * m * d);
                let mut term = Vec::with_capacity(part.len() * m);
                for (k, s) in part.iter().enumerate() {
                    let i = ci * chunk + k;
                    for j in 0..m {
                        let off = (i * m + j) * a;
                        let act: Vec<f64> = acts[off..off + a].iter().map(|&x| x as f64).collect();
                        let st = env.transition(&s.qpos, &s.qvel, &act)?;
                        o.extend(st.obs.iter().map(|&x| x as f32));
                        term.push(st.terminated);
                    }
                }
                Ok((o, term))
            })
            .collect::<Result<_>>()?;
        let mut next = Vec::with_capacity(batch.len() * m * d);
        let mut term = Vec::with_capacity(batch.len() * m);
        for (o, t) in succ {
            next.extend(o);
            term.extend(t);
        }
        let z = zeta_pi(agent, &next, zeta_samples, zeta_seed)?;
        out.extend((0..batch.len()).map(|i| {
            let zs = &z[i * m..(i + 1) * m];
            let max = zs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mean = zs.iter().sum::<f64>() / m as f64;
            (max, mean, term[i * m..(i + 1) * m].iter().any(|&t| t))
        }));
    }
    Ok(out)
}

/// One rollout of Definition 2.
#[derive(Clone, Debug, Serialize)]
pub struct Rollout {
    /// The dataset row it starts from.
    pub start_row: usize,
    /// ζ(s_t,π) for t = 0 … T (T the steps taken).
    pub zeta: Vec<f64>,
    /// Steps t whose observation was perturbed (Table 5).
    pub events: Vec<usize>,
    /// The environment ended the episode (the robot fell) at step T.
    pub terminated: bool,
    /// The undiscounted return.
    pub ret: f64,
    /// `(qpos, qvel)` of every visited state, concatenated (not serialised).
    #[serde(skip)]
    pub states: Vec<f64>,
    /// The observation of every visited state, concatenated (not serialised).
    #[serde(skip)]
    pub obs: Vec<f32>,
}

impl Rollout {
    /// The first t with ζ(s_t,π) > c.
    pub fn first_exit(&self, c: f64) -> Option<usize> {
        self.zeta.iter().position(|&z| z > c)
    }
}

/// `n` rollouts from dataset rows `starts` (restored from `infos/qpos`, `infos/qvel`) for at
/// most `horizon` steps, all in lockstep: each step is one batched ζ evaluation, one batched
/// actor pass and one parallel simulator step for the live rollouts.
#[allow(clippy::too_many_arguments)]
pub fn rollouts(
    agent: &Agent,
    kind: EnvKind,
    data: &D4rlArrays,
    starts: &[usize],
    horizon: usize,
    perturbation: Option<(f64, usize)>,
    actions: RolloutActions,
    zeta_samples: usize,
    zeta_seed: u64,
    seed: u64,
) -> Result<Vec<Rollout>> {
    let (qp, qv) = sim_arrays(data, "the dataset")?;
    let (nq, nv) = (qp.0, qv.0);
    let d = agent.obs_dim as usize;
    let (scale, interval) = perturbation.unwrap_or((0.0, usize::MAX));
    let mut envs = Vec::with_capacity(starts.len());
    let mut recs = Vec::with_capacity(starts.len());
    let mut obs: Vec<Vec<f64>> = Vec::with_capacity(starts.len());
    for (i, &r) in starts.iter().enumerate() {
        let mut p = Perturbed::new(
            Env::new(kind)?,
            scale,
            interval,
            step_seed(seed ^ PERTURB, i as u64),
        )?;
        obs.push(p.restore(&qp.1[r * nq..(r + 1) * nq], &qv.1[r * nv..(r + 1) * nv])?);
        envs.push(p);
        recs.push(Rollout {
            start_row: r,
            zeta: Vec::new(),
            events: Vec::new(),
            terminated: false,
            ret: 0.0,
            states: Vec::new(),
            obs: Vec::new(),
        });
    }
    let mut ended = vec![false; starts.len()];
    for t in 0..=horizon {
        let live: Vec<usize> = (0..starts.len()).filter(|&i| !ended[i]).collect();
        if live.is_empty() {
            break;
        }
        let flat: Vec<f32> = live
            .iter()
            .flat_map(|&i| obs[i].iter().map(|&x| x as f32))
            .collect();
        let z = zeta_pi(agent, &flat, zeta_samples, zeta_seed)?;
        for (j, &i) in live.iter().enumerate() {
            let r = &mut recs[i];
            r.zeta.push(z[j]);
            let (q, v) = envs[i].env.state();
            r.states.extend(q);
            r.states.extend(v);
            r.obs.extend_from_slice(&flat[j * d..(j + 1) * d]);
            // A rollout whose last step ended the episode stops once its final state is scored.
            if r.terminated || t == horizon || r.zeta.len() > MAX_EPISODE_STEPS {
                ended[i] = true;
            }
        }
        // The rollouts that go on act on the observations just scored.
        let going: Vec<usize> = (0..live.len()).filter(|&j| !ended[live[j]]).collect();
        if going.is_empty() {
            break;
        }
        let flat: Vec<f32> = going
            .iter()
            .flat_map(|&j| flat[j * d..(j + 1) * d].iter().copied())
            .collect();
        let live: Vec<usize> = going.iter().map(|&j| live[j]).collect();
        let b = live.len() as i64;
        let acts = match actions {
            RolloutActions::Mean => to_f32(
                &agent.act(
                    &Tensor::from_slice(&flat)
                        .view([b, d as i64])
                        .to_device(agent.device),
                ),
            )?,
            RolloutActions::Sample => {
                sample_actions(agent, &flat, 1, step_seed(seed ^ ACTS, t as u64))?
            }
        };
        let a = agent.act_dim as usize;
        let mut live_envs: Vec<(usize, &mut Perturbed)> = envs
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| !ended[*i])
            .collect();
        let steps: Vec<(usize, crate::sim::Step)> = live_envs
            .par_iter_mut()
            .enumerate()
            .map(|(j, (i, p))| {
                let act: Vec<f64> = acts[j * a..(j + 1) * a].iter().map(|&x| x as f64).collect();
                p.step(&act).map(|s| (*i, s))
            })
            .collect::<Result<_>>()?;
        for (i, s) in steps {
            recs[i].ret += s.reward;
            recs[i].terminated = s.terminated;
            obs[i] = s.obs;
        }
    }
    for (r, p) in recs.iter_mut().zip(&envs) {
        r.events = p.events.clone();
    }
    Ok(recs)
}

type SimArray<'a> = (usize, &'a [f64]);

/// `infos/qpos` and `infos/qvel` of a dataset, or an error naming the missing key.
fn sim_arrays<'a>(data: &'a D4rlArrays, file: &str) -> Result<(SimArray<'a>, SimArray<'a>)> {
    let qp = data.qpos.as_ref().ok_or_else(|| {
        Error::invalid(
            file,
            "infos/qpos",
            "missing: the certificate restores the simulator from it",
        )
    })?;
    let qv = data.qvel.as_ref().ok_or_else(|| {
        Error::invalid(
            file,
            "infos/qvel",
            "missing: the certificate restores the simulator from it",
        )
    })?;
    Ok(((qp.0, &qp.1[..]), (qv.0, &qv.1[..])))
}

/// One claim's entry: an estimate with its interval instead of a proof.
#[derive(Clone, Debug, Serialize)]
pub struct DeepClaim {
    pub statement: String,
    pub reading: String,
    /// The point estimate (a rate, a fraction or a ratio; see `reading`).
    pub estimate: Option<f64>,
    pub interval: Option<Interval>,
    /// `true` supported, `false` refuted, `null` undecided, estimated only or not applicable.
    pub holds: Option<bool>,
    /// `supported`, `refuted`, `undecided`, `estimated` or `not_applicable`.
    pub status: &'static str,
    /// What the interval assumes.
    pub assumptions: Option<&'static str>,
    pub evidence: Value,
}

/// A "for all" claim read as "the violation rate is at most p": `k` violations in `n` trials,
/// the two-sided Clopper–Pearson interval of the rate, and Wald's sequential test run over the
/// trials in their sampled order (`order`: true = violation).
fn rate_claim(
    statement: &str,
    reading: String,
    order: &[bool],
    s: &Settings,
    evidence: Value,
) -> Result<DeepClaim> {
    let n = order.len() as u64;
    if n == 0 {
        return Ok(DeepClaim {
            statement: statement.into(),
            reading,
            estimate: None,
            interval: None,
            holds: None,
            status: "not_applicable",
            assumptions: None,
            evidence,
        });
    }
    let k = order.iter().filter(|&&v| v).count() as u64;
    let iv = stats::clopper_pearson(k, n, s.confidence)?;
    let p = s.tolerated_rate;
    let (holds, status) = if iv.hi <= p {
        (Some(true), "supported")
    } else if iv.lo > p {
        (Some(false), "refuted")
    } else {
        (None, "undecided")
    };
    // 1 − confidence without its rounding noise (0.05, not 0.050000000000000044).
    let alpha = ((1.0 - s.confidence) * 1e12).round() / 1e12;
    let mut sprt = Sprt::new(p / 2.0, p, alpha, alpha, n)?;
    let (mut decision, mut used) = (Decision::Continue, n);
    for (i, &v) in order.iter().enumerate() {
        decision = sprt.observe(v);
        if decision != Decision::Continue {
            used = i as u64 + 1;
            break;
        }
    }
    let mut ev = evidence;
    ev["violations"] = json!(k);
    ev["trials"] = json!(n);
    ev["sprt"] = json!({
        "h0": format!("rate ≤ {}", p / 2.0),
        "h1": format!("rate ≥ {p}"),
        "alpha": alpha,
        "beta": alpha,
        "decision": format!("{decision:?}"),
        "trials_used": used,
    });
    Ok(DeepClaim {
        statement: statement.into(),
        reading,
        estimate: Some(iv.estimate),
        assumptions: Some(iv.assumptions()),
        interval: Some(iv),
        holds,
        status,
        evidence: ev,
    })
}

/// The worst `k` entries of `(id, values…, margin)` by margin, largest first, as JSON.
fn worst(mut v: Vec<Value>, k: usize) -> Value {
    v.sort_by(|a, b| {
        let m = |x: &Value| x["margin"].as_f64().unwrap_or(f64::NEG_INFINITY);
        m(b).total_cmp(&m(a))
    });
    v.truncate(k);
    Value::Array(v)
}

/// Fig. 3's events: for every excursion out of G (a maximal run of steps with ζ(s_t,π) > c) that
/// starts at a perturbed step, whether it returns to G (ζ ≤ c) before its rollout ends; an
/// excursion that starts at a rollout's last state has no follow-up and is only counted (the
/// second value, "censored").
pub fn perturbation_excursions(rs: &[Rollout], c: f64) -> (Vec<bool>, usize) {
    let (mut out, mut censored) = (Vec::new(), 0);
    for r in rs {
        let mut t = 0;
        while t < r.zeta.len() {
            if r.zeta[t] > c {
                let back = r.zeta[t..].iter().position(|&z| z <= c);
                if r.events.contains(&t) {
                    if t + 1 == r.zeta.len() {
                        censored += 1;
                    } else {
                        out.push(back.is_some());
                    }
                }
                t += back.unwrap_or(r.zeta.len() - t);
            } else {
                t += 1;
            }
        }
    }
    (out, censored)
}

/// Definition 2 on one set of rollouts: the rate that leave G, with the first-exit times.
fn def2_claim(
    rs: &[Rollout],
    c: f64,
    s: &Settings,
    perturbation: Option<(f64, usize)>,
) -> Result<DeepClaim> {
    let left: Vec<bool> = rs.iter().map(|r| r.first_exit(c).is_some()).collect();
    let mut exits: Vec<usize> = rs.iter().filter_map(|r| r.first_exit(c)).collect();
    exits.sort_unstable();
    let lengths: Vec<usize> = rs.iter().map(|r| r.zeta.len() - 1).collect();
    let worst_r = rs
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            r.first_exit(c).map(|t| {
                let peak = r.zeta.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                json!({"rollout": i, "start_row": r.start_row, "first_exit": t, "zeta_at_exit": r.zeta[t], "max_zeta": peak, "perturbed_at_exit": r.events.contains(&t), "margin": peak - c})
            })
        })
        .collect();
    let pct = |q: f64| -> Value {
        if exits.is_empty() {
            Value::Null
        } else {
            let x: Vec<f64> = exits.iter().map(|&t| t as f64).collect();
            json!(quantile(&x, q))
        }
    };
    let terminated_inside = rs
        .iter()
        .filter(|r| r.terminated && r.first_exit(c).is_none())
        .count();
    rate_claim(
        "Def. 2: ∀ s ∈ D ∩ G: every state reachable from s under π stays in G",
        format!(
            "the rate of {} rollouts of at most {} steps from dataset states in G (restored from infos/qpos, infos/qvel) that leave G; actions {}; {}; a rollout the environment ends (the robot falls) is checked up to its final state, and those that fell without leaving G are counted apart",
            rs.len(),
            s.horizon,
            match s.rollout_actions {
                RolloutActions::Mean => "tanh(mean) (the deployed policy)",
                RolloutActions::Sample => "sampled from π",
            },
            match perturbation {
                None => "no perturbation".to_string(),
                Some((sc, iv)) => format!(
                    "uniform noise of scale {sc} added to (qpos, qvel) every {iv} steps (the Table 5 protocol)"
                ),
            }
        ),
        &left,
        s,
        json!({
            "rollouts": rs.len(),
            "terminated": rs.iter().filter(|r| r.terminated).count(),
            "terminated_inside_g": terminated_inside,
            "mean_length": lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64,
            "mean_return": rs.iter().map(|r| r.ret).sum::<f64>() / rs.len().max(1) as f64,
            "first_exit_times": {"count": exits.len(), "min": pct(0.0), "median": pct(0.5), "max": pct(1.0)},
            "worst": worst(worst_r, s.worst),
        }),
    )
}

/// What the certificate was computed from.
#[derive(Clone, Debug, Serialize)]
pub struct Source {
    pub checkpoint: String,
    /// FNV-1a of the checkpoint file's bytes.
    pub checkpoint_hash: String,
    pub algo: String,
    pub env: String,
    pub task: String,
    pub preset: String,
    pub train_seed: u64,
    pub updates: u64,
    pub num_qs: i64,
    pub dataset: String,
    pub dataset_rows: usize,
    /// The dataset fingerprint of [`crate::deep::train::fingerprint`] (equal to the checkpoint's
    /// when it is the training set).
    pub dataset_fingerprint: String,
    pub trained_on_this_dataset: bool,
}

/// The statistical certificate.
#[derive(Clone, Debug, Serialize)]
pub struct DeepCertificate {
    pub format: &'static str,
    pub source: Source,
    pub settings: Settings,
    /// c, and how it was chosen.
    pub threshold: Value,
    pub gamma: f64,
    pub summary: Value,
    pub claims: IndexMap<String, DeepClaim>,
    /// Seconds per phase (not part of the result; absent from snapshots).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings: Option<IndexMap<String, f64>>,
    /// What the plots draw (not serialised: the rollouts' ζ series are long).
    #[serde(skip)]
    pub plot: PlotData,
}

/// The series behind the report's SVG plots.
#[derive(Clone, Debug, Default)]
pub struct PlotData {
    pub c: f64,
    /// ζ(s,π) of the sampled dataset states.
    pub dataset_zeta: Vec<f64>,
    /// ζ(s_t,π) along each rollout, with its perturbed steps.
    pub rollouts: Vec<(Vec<f64>, Vec<usize>)>,
    pub horizon: usize,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    // The smallest value with at least a fraction q of the sample at or below it.
    let i = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[i]
}

/// Certifies `agent` (trained or not on `data`) against the claims of the module doc.
pub fn certify(
    agent: &Agent,
    source: Source,
    data: &D4rlArrays,
    file: &str,
    s: &Settings,
    timed: bool,
) -> Result<DeepCertificate> {
    s.validate()?;
    if agent.cfg.num_qs < 2 {
        return Err(Error::Usage(format!(
            "the checkpoint's critic has {} member(s): ζ, the ensemble's spread, needs at least 2",
            agent.cfg.num_qs
        )));
    }
    let kind = EnvKind::parse(&agent.cfg.env).ok_or_else(|| {
        Error::Usage(format!(
            "the checkpoint's env `{}` is unknown",
            agent.cfg.env
        ))
    })?;
    data.validate(file, crate::data::dims(&agent.cfg.env))?;
    let (qp, qv) = sim_arrays(data, file)?;
    if data.is_empty() {
        return Err(Error::invalid(file, "observations", "no rows"));
    }
    let gamma = agent.cfg.gamma;
    let mut times = IndexMap::new();
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &str, times: &mut IndexMap<String, f64>| {
        times.insert(name.to_string(), clock.elapsed().as_secs_f64());
        clock = std::time::Instant::now();
    };
    let n_rows = data.len();
    let draw = |stream: u64, k: usize| -> Vec<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(step_seed(s.seed ^ stream, 0));
        (0..k).map(|_| rng.random_range(0..n_rows)).collect()
    };
    let d = data.obs_dim;
    let rows_obs = |rows: &[usize]| -> Vec<f32> {
        rows.iter()
            .flat_map(|&r| data.observations[r * d..(r + 1) * d].iter().copied())
            .collect()
    };

    // One ζ estimator for the whole certificate (common random numbers, see `zeta_pi`).
    let zseed = step_seed(s.seed ^ ZETA, 0);
    // The threshold.
    let (c, threshold) = match s.threshold {
        Threshold::Given(c) => (c, json!({"c": c, "chosen": "given"})),
        Threshold::Quantile(q) => {
            let rows = draw(CALIB, s.calibration);
            let z = zeta_pi(agent, &rows_obs(&rows), s.zeta_samples, zseed)?;
            let c = quantile(&z, q);
            (
                c,
                json!({"c": c, "chosen": format!("the {q} quantile of ζ(s,π) over {} calibration rows of the dataset, drawn with replacement independently of the rows the claims are estimated on", s.calibration)}),
            )
        }
    };
    lap("threshold", &mut times);

    // Def. 1 and Def. 3 (1) on the dataset sample.
    let rows = draw(ROWS, s.states);
    let z = zeta_pi(agent, &rows_obs(&rows), s.zeta_samples, zseed)?;
    lap("zeta_dataset", &mut times);
    let inside: Vec<bool> = z.iter().map(|&x| x <= c).collect();
    let k_in = inside.iter().filter(|&&b| b).count() as u64;
    let mut claims = IndexMap::new();
    let (zm, zv) = stats::mean_variance(&z);
    let region_iv = stats::clopper_pearson(k_in, rows.len() as u64, s.confidence)?;
    claims.insert(
        "def1.region".to_string(),
        DeepClaim {
            statement: "Def. 1: G_f(π) = { s : ζ_f(s,π) ≤ c }".into(),
            reading: format!(
                "the fraction of dataset states in G, over {} states drawn uniformly with replacement from the file's rows",
                rows.len()
            ),
            estimate: Some(region_iv.estimate),
            assumptions: Some(region_iv.assumptions()),
            interval: Some(region_iv),
            holds: None,
            status: "estimated",
            evidence: json!({
                "zeta_mean": zm,
                "zeta_std": zv.sqrt(),
                "zeta_quantiles": {
                    "0.1": quantile(&z, 0.1), "0.5": quantile(&z, 0.5),
                    "0.9": quantile(&z, 0.9), "0.99": quantile(&z, 0.99),
                    "max": quantile(&z, 1.0),
                },
            }),
        },
    );
    let cond1: Vec<bool> = inside.iter().map(|&b| !b).collect();
    let worst1 = rows
        .iter()
        .zip(&z)
        .filter(|(_, x)| **x > c)
        .map(|(&r, &x)| json!({"row": r, "zeta": x, "c": c, "margin": x - c}))
        .collect();
    let mut cond1_claim = rate_claim(
        "Def. 3 (1): ∀ s ∈ D: ζ_f(s,π) ≤ c",
        format!(
            "the rate of dataset states with ζ(s,π) > c; supported when its {} upper bound is ≤ p = {}",
            s.confidence, s.tolerated_rate
        ),
        &cond1,
        s,
        json!({"worst": worst(worst1, s.worst)}),
    )?;
    let by_construction = matches!(s.threshold, Threshold::Quantile(_));
    if let Threshold::Quantile(q) = s.threshold {
        // c was chosen so that a fraction q of ζ(s,π) lies below it: the rate is 1 − q by
        // construction, not a property of the policy.
        cond1_claim.holds = None;
        cond1_claim.status = "by_construction";
        cond1_claim.reading = format!(
            "{}; with c the {q} quantile of ζ(s,π) on the dataset the rate is 1 − {q} by construction, so it is not a verdict (give --threshold c to test (1))",
            cond1_claim.reading
        );
    }
    claims.insert("def3.cond1".to_string(), cond1_claim);

    // Def. 3 (2), open loop: m actions at each sampled dataset state, one simulator step each.
    let (nq, nv) = (qp.0, qv.0);
    let sim_state = |r: usize| SimState {
        obs: data.observations[r * d..(r + 1) * d].to_vec(),
        qpos: qp.1[r * nq..(r + 1) * nq].to_vec(),
        qvel: qv.1[r * nv..(r + 1) * nv].to_vec(),
    };
    let states: Vec<SimState> = rows.iter().map(|&r| sim_state(r)).collect();
    // The row's observation must be its simulator state's: Def. 3 compares ζ at the one with ζ
    // at the successors of the other.
    let mut check_env = Env::new(kind)?;
    let mut restore_error = 0.0f64;
    for (st, &r) in states.iter().zip(&rows) {
        let o = check_env.observe_state(&st.qpos, &st.qvel)?;
        for (j, (&x, &y)) in st.obs.iter().zip(&o).enumerate() {
            let e = (x as f64 - y).abs();
            if e > 1e-4 * (1.0 + y.abs()) {
                return Err(Error::invalid(
                    file,
                    "infos/qpos",
                    format!(
                        "row {r}: the observation of its infos/qpos, infos/qvel differs from observations[{r}][{j}] by {e:.3e} ({y} against {x}): the simulator state does not match the row"
                    ),
                ));
            }
            restore_error = restore_error.max(e);
        }
    }
    let succ = successor_zeta(
        agent,
        kind,
        &states,
        s.actions,
        s.zeta_samples,
        zseed,
        step_seed(s.seed ^ ACTS, 0),
    )?;
    lap("def3_successors", &mut times);
    let cond2: Vec<bool> = succ.iter().zip(&z).map(|(x, &zs)| x.0 > zs).collect();
    let drift: Vec<f64> = succ
        .iter()
        .zip(&z)
        .map(|(x, &zs)| gamma * x.1 - zs)
        .collect();
    let worst2 = rows
        .iter()
        .zip(&z)
        .zip(&succ)
        .filter(|((_, zs), x)| x.0 > **zs)
        .map(|((&r, &zs), x)| {
            json!({"row": r, "zeta": zs, "max_successor_zeta": x.0, "terminal_successor": x.2, "margin": x.0 - zs})
        })
        .collect();
    let terminal_succ = succ.iter().filter(|x| x.2).count();
    claims.insert(
        "def3.cond2".to_string(),
        rate_claim(
            "Def. 3 (2): ∀ s ∈ D: max_{â∈π} ζ_f(M(s,â),π) ≤ ζ_f(s,π), M deterministic",
            format!(
                "the rate of dataset states where the max over {} actions â ~ π(·|s) of ζ(M(s,â),π) exceeds ζ(s,π); M(s,â) is the simulator restored from the row's infos/qpos, infos/qvel and stepped once",
                s.actions
            ),
            &cond2,
            s,
            json!({"states_with_a_terminal_successor": terminal_succ, "max_observation_restore_error": restore_error, "worst": worst(worst2, s.worst)}),
        )?,
    );
    let lyap: Vec<bool> = cond1
        .iter()
        .zip(&cond2)
        .map(|(a, b)| (*a && !by_construction) || *b)
        .collect();
    claims.insert(
        "def3.lyapunov".to_string(),
        rate_claim(
            "Def. 3: π is a Lyapunov policy ((1) and (2))",
            if by_construction {
                "the rate of dataset states violating (2): (1) holds at the rate the quantile threshold fixes".into()
            } else {
                "the rate of dataset states violating (1) or (2)".into()
            },
            &lyap,
            s,
            json!({}),
        )?,
    );

    // Def. 2: rollouts from dataset states in G, without and (with --perturb) with the state
    // perturbations, from the same start states.
    let pool: Vec<(usize, f64)> = rows
        .iter()
        .zip(&z)
        .filter(|(_, x)| **x <= c)
        .map(|(&r, &x)| (r, x))
        .collect();
    let starts: Vec<(usize, f64)> = if pool.is_empty() || s.rollouts == 0 {
        Vec::new()
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(step_seed(s.seed ^ STARTS, 0));
        (0..s.rollouts)
            .map(|_| pool[rng.random_range(0..pool.len())])
            .collect()
    };
    let start_rows: Vec<usize> = starts.iter().map(|x| x.0).collect();
    let run = |perturbation: Option<(f64, usize)>, stream: u64| -> Result<Vec<Rollout>> {
        let mut rs = rollouts(
            agent,
            kind,
            data,
            &start_rows,
            s.horizon,
            perturbation,
            s.rollout_actions,
            s.zeta_samples,
            zseed,
            step_seed(s.seed ^ PERTURB, stream),
        )?;
        // ζ₀ is the value the start was selected with (the restored observation is the row's,
        // checked above, so this changes nothing but the last bit of a float at most).
        for (r, &(_, z0)) in rs.iter_mut().zip(&starts) {
            r.zeta[0] = z0;
        }
        Ok(rs)
    };
    let rs = run(None, 0)?;
    lap("rollouts", &mut times);
    claims.insert("def2.reliable".to_string(), def2_claim(&rs, c, s, None)?);
    let rec_statement = "Fig. 3: after a perturbation pushes the agent out of G, it returns to G (the paper's claim for LUC)";
    let rec_reading = "the fraction of excursions out of G (maximal runs of steps with ζ > c) that start at a perturbed step and return to G before the rollout ends; excursions starting at a rollout's last state have no follow-up and are left out (counted as censored); several excursions of one rollout are not independent trials, so the interval is optimistic when rollouts have many";
    let mut perturbed_rollouts = None;
    if let Some(p) = s.perturbation {
        let rp = run(Some(p), 1)?;
        lap("rollouts_perturbed", &mut times);
        claims.insert(
            "def2.perturbed".to_string(),
            def2_claim(&rp, c, s, Some(p))?,
        );
        perturbed_rollouts = Some(rp);
    }
    let (recovered, censored) = match &perturbed_rollouts {
        Some(rp) => perturbation_excursions(rp, c),
        None => (Vec::new(), 0),
    };
    let rec_claim = if recovered.is_empty() {
        DeepClaim {
            statement: rec_statement.into(),
            reading: rec_reading.into(),
            estimate: None,
            interval: None,
            holds: None,
            status: "not_applicable",
            assumptions: None,
            evidence: json!({"excursions": 0, "censored": censored, "why": if s.perturbation.is_none() { "no perturbation (give --perturb)" } else { "no perturbation pushed a rollout out of G" }}),
        }
    } else {
        let k = recovered.iter().filter(|&&b| b).count() as u64;
        let iv = stats::clopper_pearson(k, recovered.len() as u64, s.confidence)?;
        DeepClaim {
            statement: rec_statement.into(),
            reading: rec_reading.into(),
            estimate: Some(iv.estimate),
            assumptions: Some(iv.assumptions()),
            interval: Some(iv),
            holds: None,
            status: "estimated",
            evidence: json!({"excursions": recovered.len(), "returned": k, "censored": censored}),
        }
    };
    claims.insert("def2.recovery".to_string(), rec_claim);

    // Closed loop: the decrease at states the rollouts reach.
    let visited: Vec<(usize, usize)> = rs
        .iter()
        .enumerate()
        .flat_map(|(i, r)| (0..r.zeta.len().saturating_sub(1)).map(move |t| (i, t)))
        .collect();
    let picked: Vec<(usize, usize)> = if visited.is_empty() {
        Vec::new()
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(step_seed(s.seed ^ CLOSED, 0));
        (0..s.closed_loop_states.min(visited.len()))
            .map(|_| visited[rng.random_range(0..visited.len())])
            .collect()
    };
    let w = nq + nv;
    let cl_states: Vec<SimState> = picked
        .iter()
        .map(|&(i, t)| {
            let r = &rs[i];
            SimState {
                obs: r.obs[t * d..(t + 1) * d].to_vec(),
                qpos: r.states[t * w..t * w + nq].to_vec(),
                qvel: r.states[t * w + nq..(t + 1) * w].to_vec(),
            }
        })
        .collect();
    let cl = successor_zeta(
        agent,
        kind,
        &cl_states,
        s.actions,
        s.zeta_samples,
        zseed,
        step_seed(s.seed ^ CLOSED, 1),
    )?;
    lap("closed_loop", &mut times);
    let cl_viol: Vec<bool> = picked
        .iter()
        .zip(&cl)
        .map(|(&(i, t), x)| x.0 > rs[i].zeta[t])
        .collect();
    // Along the realised trajectories, skipping steps into a perturbed state (not the
    // policy's transitions).
    let realised: Vec<bool> = rs
        .iter()
        .flat_map(|r| {
            r.zeta
                .windows(2)
                .enumerate()
                .filter(|(t, _)| !r.events.contains(&(t + 1)))
                .map(|(_, p)| p[1] > p[0])
        })
        .collect();
    let worst_cl = picked
        .iter()
        .zip(&cl)
        .filter(|((i, t), x)| x.0 > rs[*i].zeta[*t])
        .map(|(&(i, t), x)| json!({"rollout": i, "step": t, "zeta": rs[i].zeta[t], "max_successor_zeta": x.0, "margin": x.0 - rs[i].zeta[t]}))
        .collect();
    claims.insert(
        "thm1.reachable".to_string(),
        rate_claim(
            "Thm. 1 (proved variant): the Lyapunov decrease on every state reachable from D ∩ G implies reliability",
            format!(
                "the rate of states visited by the Def. 2 rollouts (up to {} drawn uniformly from all visited non-final states) where the max over {} actions â ~ π(·|s) of ζ(M(s,â),π) exceeds ζ(s,π); compare with def2.reliable",
                s.closed_loop_states, s.actions
            ),
            &cl_viol,
            s,
            json!({
                "realised_successor_increase_rate": if realised.is_empty() { Value::Null } else { json!(realised.iter().filter(|&&b| b).count() as f64 / realised.len() as f64) },
                "realised_steps": realised.len(),
                "worst": worst(worst_cl, s.worst),
            }),
        )?,
    );

    // A mean over the rollouts still running at T needs this many of them.
    let min_at_t = 10.min(rs.len()).max(1);
    // Lemma 2 along each rollout (ζ₀ > 0): the telescoped form equals ζ_T/ζ₀. Its rounding
    // error grows like T·ε/γ^T, so the tolerance does too.
    let mut max_dev = 0.0f64;
    let mut tol_used = 0.0f64;
    let mut ratio_sum: Vec<(f64, usize)> = Vec::new();
    let mut lemma_ok = true;
    for r in &rs {
        let z0 = r.zeta[0];
        if z0 <= 0.0 {
            continue;
        }
        let mut sum = 0.0;
        for tt in 0..r.zeta.len() {
            if tt > 0 {
                let t = tt - 1;
                sum += gamma.powi(tt as i32) * r.zeta[tt] - gamma.powi(t as i32) * r.zeta[t];
            }
            let g = gamma.powi(tt as i32);
            let lhs = (sum + z0) / (z0 * g);
            let rhs = r.zeta[tt] / z0;
            let dev = (lhs - rhs).abs() / rhs.abs().max(1.0);
            let tol = 1e-12 * (tt as f64 + 1.0) / g.max(f64::MIN_POSITIVE);
            lemma_ok &= dev <= tol;
            max_dev = max_dev.max(dev);
            tol_used = tol_used.max(tol);
            if ratio_sum.len() <= tt {
                ratio_sum.resize(tt + 1, (0.0, 0));
            }
            ratio_sum[tt].0 += rhs;
            ratio_sum[tt].1 += 1;
        }
    }
    let risk = ratio_sum
        .iter()
        .enumerate()
        .filter(|(_, (_, n))| *n >= min_at_t)
        .map(|(t, (s, n))| (t, s / *n as f64, *n))
        .fold(None, |a: Option<(usize, f64, usize)>, b| match a {
            Some(x) if x.1 >= b.1 => Some(x),
            _ => Some(b),
        });
    claims.insert(
        "lemma2.identity".to_string(),
        DeepClaim {
            statement: "Lemma 2: Risk(π) = sup_T E[(Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀)/(ζ₀γ^T)] = sup_T E[ζ_T/ζ₀]".into(),
            reading: format!(
                "along every unperturbed rollout with ζ₀ > 0 and every T up to its length, the telescoped form against ζ_T/ζ₀ (ζ_t = ζ(s_t,π)), within a tolerance of 1e-12·(T+1)/γ^T: an algebraic identity, so this checks the arithmetic; the estimate is the risk, sup over T of the mean of ζ_T/ζ₀ over the rollouts still running at T (at least {min_at_t} of them; pooled over start states, and biased towards the rollouts that run longest)"
            ),
            estimate: risk.map(|r| r.1),
            interval: None,
            holds: (!ratio_sum.is_empty()).then_some(lemma_ok),
            status: if ratio_sum.is_empty() { "not_applicable" } else if lemma_ok { "supported" } else { "refuted" },
            assumptions: None,
            evidence: json!({
                "max_relative_deviation": max_dev,
                "largest_tolerance": tol_used,
                "risk_at_T": risk.map(|r| r.0),
                "rollouts_at_risk_T": risk.map(|r| r.2),
                "rollouts": rs.len(),
            }),
        },
    );

    // Prop. 3: the bound is on the expectation over trajectories, so the mean telescoped sum
    // over the rollouts still running at T is compared with it, at every T.
    let max_drift = drift.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let tmax = rs.iter().map(|r| r.zeta.len()).max().unwrap_or(0);
    let mut excess: Option<(usize, f64, f64, usize)> = None;
    for tt in 1..tmax {
        let sums: Vec<f64> = rs
            .iter()
            .filter(|r| r.zeta.len() > tt)
            .map(|r| gamma.powi(tt as i32) * r.zeta[tt] - r.zeta[0])
            .collect();
        if sums.len() < min_at_t {
            continue;
        }
        let mean = sums.iter().sum::<f64>() / sums.len() as f64;
        let bound = (1.0 - gamma.powi(tt as i32)) / (1.0 - gamma) * max_drift;
        if excess.is_none_or(|e| mean - bound > e.1 - e.2) {
            excess = Some((tt, mean, bound, sums.len()));
        }
    }
    let individual = rs
        .iter()
        .filter(|r| {
            (1..r.zeta.len()).any(|tt| {
                gamma.powi(tt as i32) * r.zeta[tt] - r.zeta[0]
                    > (1.0 - gamma.powi(tt as i32)) / (1.0 - gamma) * max_drift
            })
        })
        .count();
    claims.insert(
        "prop3.bound".to_string(),
        DeepClaim {
            statement: "Prop. 3 (Eq. 78–81): E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ) · max_{s∈D}(γ E_{s'} ζ(s',π) − ζ(s,π))".into(),
            reading: format!(
                "the largest excess, over T, of the mean telescoped sum (unperturbed rollouts still running at T, at least {min_at_t}) over the bound; the max over D is the max over the {} sampled dataset states of γ·(mean over the m successors under sampled actions) − ζ(s,π): a sample max of estimates, neither a lower nor an upper bound of the true max, and the rollouts act by --rollout-actions while the drift uses sampled actions; an estimate, not a verdict",
                rows.len()
            ),
            estimate: excess.map(|e| e.1 - e.2),
            interval: None,
            holds: None,
            status: if excess.is_some() { "estimated" } else { "not_applicable" },
            assumptions: None,
            evidence: json!({
                "max_drift": max_drift,
                "at_T": excess.map(|e| e.0),
                "mean_sum_at_T": excess.map(|e| e.1),
                "bound_at_T": excess.map(|e| e.2),
                "rollouts_at_T": excess.map(|e| e.3),
                "rollouts_exceeding_the_bound_somewhere": individual,
                "hypothesis_mean_zeta_le_c": zm <= c,
                "dataset_mean_zeta": zm,
            }),
        },
    );

    let verdict = |id: &str| claims.get(id).and_then(|c| c.holds);
    let reliable = verdict("def2.reliable");
    let lyapunov = verdict("def3.lyapunov");
    let exit_code = if reliable == Some(true) && lyapunov == Some(true) {
        0
    } else {
        1
    };
    let summary = json!({
        "reliable": reliable,
        "lyapunov": lyapunov,
        "exit_code": exit_code,
        "refuted": claims.iter().filter(|(_, c)| c.status == "refuted").map(|(k, _)| k.clone()).collect::<Vec<_>>(),
    });
    Ok(DeepCertificate {
        format: FORMAT,
        source,
        settings: s.clone(),
        threshold,
        gamma,
        summary,
        claims,
        timings: timed.then_some(times),
        plot: PlotData {
            c,
            dataset_zeta: z,
            rollouts: rs.into_iter().map(|r| (r.zeta, r.events)).collect(),
            horizon: s.horizon,
        },
    })
}

fn fmt_num(x: Option<f64>) -> String {
    match x {
        None => "—".into(),
        Some(v) if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-3) => format!("{v:.3e}"),
        Some(v) => format!("{v:.4}"),
    }
}

/// The certificate for a person: verdicts first, then each claim's reading and worst cases.
pub fn markdown(cert: &DeepCertificate) -> String {
    use std::fmt::Write;
    let src = &cert.source;
    let st = &cert.settings;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Statistical certificate — {} on {}-{} ({}, {} updates)\n",
        src.algo, src.env, src.task, src.preset, src.updates
    );
    let _ = writeln!(
        o,
        "checkpoint `{}` (FNV-1a {}), dataset `{}` ({} rows, fingerprint {}{}).\n",
        src.checkpoint,
        src.checkpoint_hash,
        src.dataset,
        src.dataset_rows,
        src.dataset_fingerprint,
        if src.trained_on_this_dataset {
            ", the training set"
        } else {
            ", not the training set"
        }
    );
    let _ = writeln!(
        o,
        "c = {} ({}); seed {}, {} dataset states, m = {}, {} Monte Carlo actions per ζ(s,π), N = {} rollouts, H = {}, confidence {}, tolerated violation rate p = {}.\n",
        fmt_num(cert.threshold["c"].as_f64()),
        cert.threshold["chosen"].as_str().unwrap_or(""),
        st.seed,
        st.states,
        st.actions,
        st.zeta_samples,
        st.rollouts,
        st.horizon,
        st.confidence,
        st.tolerated_rate
    );
    let _ = writeln!(
        o,
        "| claim | estimate | interval | verdict |\n|---|---|---|---|"
    );
    for (id, c) in &cert.claims {
        let iv = c
            .interval
            .as_ref()
            .map(|i| format!("[{}, {}]", fmt_num(Some(i.lo)), fmt_num(Some(i.hi))))
            .unwrap_or_else(|| "—".into());
        let _ = writeln!(
            o,
            "| `{id}` | {} | {iv} | {} |",
            fmt_num(c.estimate),
            c.status
        );
    }
    let _ = writeln!(
        o,
        "\nExit code {} (0: reliable and Lyapunov both supported).\n",
        cert.summary["exit_code"]
    );
    for (id, c) in &cert.claims {
        let _ = writeln!(
            o,
            "## `{id}` — {}\n\n{}\n\n{}.",
            c.status, c.statement, c.reading
        );
        if let Some(a) = c.assumptions {
            let _ = writeln!(o, "\nThe interval assumes {a}.");
        }
        if let Some(w) = c.evidence.get("worst").and_then(|w| w.as_array())
            && !w.is_empty()
        {
            let _ = writeln!(o, "\nWorst cases:\n");
            for x in w {
                let _ = writeln!(o, "- {}", x);
            }
        }
        let mut rest = c.evidence.clone();
        if let Some(m) = rest.as_object_mut() {
            m.remove("worst");
            if !m.is_empty() {
                let _ = writeln!(o, "\nEvidence: `{}`", Value::Object(m.clone()));
            }
        }
        let _ = writeln!(o);
    }
    if let Some(t) = &cert.timings {
        let _ = writeln!(
            o,
            "Timings (s): {}",
            serde_json::to_string(t).unwrap_or_default()
        );
    }
    o
}

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Unsupported(format!("plot: {e}"))
}

/// Figure 3's plot: ζ(s_t,π) along the first `max_lines` rollouts, the perturbed steps marked
/// (circles), c drawn (red).
pub fn svg_rollouts(p: &PlotData, max_lines: usize) -> Result<String> {
    use plotters::prelude::*;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (900, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let lines: Vec<&(Vec<f64>, Vec<usize>)> = p.rollouts.iter().take(max_lines).collect();
        let ymax = lines
            .iter()
            .flat_map(|(z, _)| z.iter().copied())
            .chain([p.c])
            .fold(0.0f64, f64::max)
            .max(1e-9)
            * 1.05;
        let tmax = lines.iter().map(|(z, _)| z.len()).max().unwrap_or(1).max(2) - 1;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "ζ(s_t, π) along {} rollouts (circles: perturbed steps; red: c = {:.4})",
                    lines.len(),
                    p.c
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..tmax as f64, 0f64..ymax)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("step t")
            .y_desc("ζ(s_t, π)")
            .draw()
            .map_err(plot_err)?;
        for (i, (z, ev)) in lines.iter().enumerate() {
            let col = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    z.iter().enumerate().map(|(t, &v)| (t as f64, v)),
                    col.stroke_width(1),
                ))
                .map_err(plot_err)?;
            chart
                .draw_series(
                    ev.iter()
                        .filter(|&&t| t < z.len())
                        .map(|&t| Circle::new((t as f64, z[t]), 4, col.stroke_width(2))),
                )
                .map_err(plot_err)?;
        }
        chart
            .draw_series(LineSeries::new(
                [(0.0, p.c), (tmax as f64, p.c)],
                RED.stroke_width(2),
            ))
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(out)
}

/// A histogram of `values` in `bins` equal bins, with a vertical red line at `mark`.
fn svg_histogram(
    values: &[f64],
    bins: usize,
    mark: Option<f64>,
    caption: &str,
    x_desc: &str,
) -> Result<String> {
    use plotters::prelude::*;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (900, 380)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let lo = values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .min(mark.unwrap_or(f64::INFINITY));
        let hi = values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(mark.unwrap_or(f64::NEG_INFINITY));
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
            (lo, hi)
        } else if lo.is_finite() {
            (lo - 0.5, lo + 0.5)
        } else {
            (0.0, 1.0)
        };
        let w = (hi - lo) / bins as f64;
        let mut counts = vec![0usize; bins];
        for &v in values {
            counts[(((v - lo) / w) as usize).min(bins - 1)] += 1;
        }
        let cmax = counts.iter().copied().max().unwrap_or(0).max(1) as f64 * 1.05;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(lo..hi, 0f64..cmax)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("count")
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(counts.iter().enumerate().map(|(i, &n)| {
                let x0 = lo + i as f64 * w;
                Rectangle::new(
                    [(x0, 0.0), (x0 + w, n as f64)],
                    RGBColor(70, 110, 200).filled(),
                )
            }))
            .map_err(plot_err)?;
        if let Some(m) = mark {
            chart
                .draw_series(LineSeries::new([(m, 0.0), (m, cmax)], RED.stroke_width(2)))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(out)
}

/// The report's three plots by file name: ζ along rollouts (Fig. 3), the histogram of ζ(s,π) on
/// the dataset with c, and the first-exit times of the rollouts that left G.
pub fn svgs(cert: &DeepCertificate) -> Result<Vec<(&'static str, String)>> {
    let p = &cert.plot;
    let exits: Vec<f64> = p
        .rollouts
        .iter()
        .filter_map(|(z, _)| z.iter().position(|&v| v > p.c).map(|t| t as f64))
        .collect();
    Ok(vec![
        ("zeta-rollouts.svg", svg_rollouts(p, 10)?),
        (
            "zeta-dataset.svg",
            svg_histogram(
                &p.dataset_zeta,
                40,
                Some(p.c),
                &format!(
                    "ζ(s, π) on {} dataset states (red: c = {:.4})",
                    p.dataset_zeta.len(),
                    p.c
                ),
                "ζ(s, π)",
            )?,
        ),
        (
            "first-exit.svg",
            svg_histogram(
                &exits,
                40.min(p.horizon.max(1)),
                None,
                &format!(
                    "first step outside G: {} of {} rollouts left G",
                    exits.len(),
                    p.rollouts.len()
                ),
                "first exit step t",
            )?,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::collect::{DatasetKind, collect};
    use crate::deep::config::{Algo, Config};
    use crate::deep::tests::torch_rng_lock as lock;

    fn agent() -> Agent {
        let mut c = Config::preset(Algo::Rorl, "hopper", "random", "cpu-small", 3).unwrap();
        c.num_qs = 4;
        c.width = 16;
        let (m, s) = (vec![0.0; 11], vec![1.0; 11]);
        Agent::new(c, 11, 3, (&m, &s), Device::Cpu).unwrap()
    }

    fn data() -> D4rlArrays {
        collect(EnvKind::Hopper, DatasetKind::Random, 400, 5, false).unwrap()
    }

    fn small(c: Threshold) -> Settings {
        Settings {
            threshold: c,
            states: 60,
            calibration: 40,
            actions: 3,
            zeta_samples: 4,
            rollouts: 12,
            horizon: 30,
            closed_loop_states: 20,
            perturbation: Some((0.05, 5)),
            ..Settings::default()
        }
    }

    fn source() -> Source {
        Source {
            checkpoint: "mem".into(),
            checkpoint_hash: "0".into(),
            algo: "rorl".into(),
            env: "hopper".into(),
            task: "random".into(),
            preset: "cpu-small".into(),
            train_seed: 3,
            updates: 0,
            num_qs: 4,
            dataset: "mem".into(),
            dataset_rows: 400,
            dataset_fingerprint: "0".into(),
            trained_on_this_dataset: false,
        }
    }

    /// ζ(s,π) against the definition computed member by member in f64 from the same draws.
    #[test]
    fn zeta_pi_is_the_mean_over_sampled_actions_of_the_members_std() {
        let _g = lock();
        let ag = agent();
        let d = data();
        let obs: Vec<f32> = d.observations[..3 * 11].to_vec();
        let n = 5;
        let z = zeta_pi(&ag, &obs, n, 42).unwrap();
        // The same n standard-normal vectors for every state (common random numbers).
        tch::manual_seed(42);
        let eps = Tensor::randn([n as i64, 3], (Kind::Float, Device::Cpu));
        let s3 = Tensor::from_slice(&obs).view([3, 11]);
        let (mean, log_std) = tch::no_grad(|| ag.pi.trunk(&s3));
        let a = (mean.unsqueeze(1) + log_std.exp().unsqueeze(1) * eps.unsqueeze(0))
            .tanh()
            .reshape([3 * n as i64, 3]);
        let s = s3.repeat_interleave_self_int(n as i64, 0, None);
        let q = tch::no_grad(|| ag.q.forward(&s, &a));
        let q = to_f64(&q).unwrap(); // [K, 3·n], member-major
        let k = ag.cfg.num_qs as usize;
        for (i, &zi) in z.iter().enumerate() {
            let mut acc = 0.0;
            for j in 0..n {
                let col = i * n + j;
                let v: Vec<f64> = (0..k).map(|m| q[m * 3 * n + col]).collect();
                let mean = v.iter().sum::<f64>() / k as f64;
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
                acc += var.sqrt();
            }
            let want = acc / n as f64;
            assert!((zi - want).abs() <= 1e-5 * want.max(1e-3), "{zi} vs {want}");
        }
        // Seeded: the same call gives the same values; another seed other values.
        assert_eq!(z, zeta_pi(&ag, &obs, n, 42).unwrap());
        assert_ne!(z, zeta_pi(&ag, &obs, n, 43).unwrap());
        // One function of the state: the same state anywhere in a batch gets the same value,
        // so the null control "M(s,â) = s" can never violate the decrease.
        let mut again = obs[11..22].to_vec();
        again.extend_from_slice(&obs);
        let z2 = zeta_pi(&ag, &again, n, 42).unwrap();
        assert_eq!(z2[0], z[1]);
        assert_eq!(&z2[1..], &z[..]);
    }

    /// The successors are the simulator's M(s,â) for the actions π drew.
    #[test]
    fn successors_are_the_simulators_transitions() {
        let _g = lock();
        let ag = agent();
        let d = data();
        let (nq, nv) = (6, 6);
        let qp = &d.qpos.as_ref().unwrap().1;
        let qv = &d.qvel.as_ref().unwrap().1;
        let states: Vec<SimState> = [7usize, 100]
            .iter()
            .map(|&r| SimState {
                obs: d.observations[r * 11..(r + 1) * 11].to_vec(),
                qpos: qp[r * nq..(r + 1) * nq].to_vec(),
                qvel: qv[r * nv..(r + 1) * nv].to_vec(),
            })
            .collect();
        let (m, zs) = (3, 4);
        let got = successor_zeta(&ag, EnvKind::Hopper, &states, m, zs, 9, 10).unwrap();
        let obs: Vec<f32> = states.iter().flat_map(|s| s.obs.clone()).collect();
        let acts = sample_actions(&ag, &obs, m, step_seed(10, 0)).unwrap();
        let mut env = Env::new(EnvKind::Hopper).unwrap();
        let mut next = Vec::new();
        for (i, s) in states.iter().enumerate() {
            for j in 0..m {
                let a: Vec<f64> = acts[(i * m + j) * 3..(i * m + j + 1) * 3]
                    .iter()
                    .map(|&x| x as f64)
                    .collect();
                let st = env.transition(&s.qpos, &s.qvel, &a).unwrap();
                next.extend(st.obs.iter().map(|&x| x as f32));
            }
        }
        let z = zeta_pi(&ag, &next, zs, 9).unwrap();
        for (i, g) in got.iter().enumerate() {
            let w = &z[i * m..(i + 1) * m];
            assert_eq!(g.0, w.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            assert!((g.1 - w.iter().sum::<f64>() / m as f64).abs() < 1e-12);
        }
    }

    #[test]
    fn the_certificate_is_seeded_and_follows_its_threshold() {
        let _g = lock();
        let ag = agent();
        let d = data();
        let s = small(Threshold::Quantile(0.8));
        let a = certify(&ag, source(), &d, "mem", &s, false).unwrap();
        let b = certify(&ag, source(), &d, "mem", &s, false).unwrap();
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        let ids: Vec<&str> = a.claims.keys().map(|k| k.as_str()).collect();
        assert_eq!(ids, CLAIM_IDS);
        assert_eq!(a.claims["lemma2.identity"].status, "supported");
        // Under a quantile threshold (1) holds at a rate fixed by construction: no verdict.
        assert_eq!(a.claims["def3.cond1"].status, "by_construction");
        assert_eq!(a.claims["def3.cond1"].holds, None);
        // The Def. 3 (1) violations are the complement of the region.
        let r = a.claims["def1.region"].estimate.unwrap();
        let v = a.claims["def3.cond1"].estimate.unwrap();
        assert!((r + v - 1.0).abs() < 1e-12);
        // Another seed draws other states.
        let mut s2 = s.clone();
        s2.seed = 1;
        let c = certify(&ag, source(), &d, "mem", &s2, false).unwrap();
        assert_ne!(a.threshold["c"], c.threshold["c"]);
        // c above every ζ: everything is in G and no rollout leaves it.
        let given = |c: f64| certify(&ag, source(), &d, "mem", &small(Threshold::Given(c)), false);
        let hi = given(1e9).unwrap();
        assert_eq!(hi.claims["def1.region"].estimate, Some(1.0));
        assert_eq!(hi.claims["def3.cond1"].evidence["violations"], 0);
        assert_eq!(hi.claims["def2.reliable"].evidence["violations"], 0);
        assert_eq!(hi.claims["def2.reliable"].evidence["trials"], 12);
        assert_eq!(hi.claims["def2.perturbed"].evidence["violations"], 0);
        assert_ne!(hi.claims["def3.cond1"].status, "by_construction");
        // c = 0: nothing is in G, so Def. 2 has no start state.
        let lo = given(0.0).unwrap();
        assert_eq!(lo.claims["def1.region"].estimate, Some(0.0));
        assert_eq!(lo.claims["def2.reliable"].status, "not_applicable");
        assert_eq!(lo.summary["exit_code"], 1);
    }

    #[test]
    fn rate_verdicts_follow_the_interval() {
        let s = Settings::default();
        let v = |k: usize, n: usize| {
            let order: Vec<bool> = (0..n).map(|i| i < k).collect();
            rate_claim("x", "y".into(), &order, &s, json!({})).unwrap()
        };
        // 0 in 100: the 95 % upper bound 0.036 ≤ 0.05.
        assert_eq!(v(0, 100).status, "supported");
        assert_eq!(v(0, 100).holds, Some(true));
        assert_eq!(v(50, 100).status, "refuted");
        assert_eq!(v(5, 100).status, "undecided");
        // 0 in 50: the upper bound 0.071 > 0.05, not enough trials.
        assert_eq!(v(0, 50).status, "undecided");
        assert_eq!(v(0, 0).status, "not_applicable");
        // The sequential test stops early on a clear refutation.
        let c = v(50, 100);
        assert_eq!(c.evidence["sprt"]["decision"], "NotBelow");
        assert!(c.evidence["sprt"]["trials_used"].as_u64().unwrap() < 10);
    }

    #[test]
    fn excursions_are_counted_from_perturbed_steps() {
        let r = |zeta: Vec<f64>, events: Vec<usize>| Rollout {
            start_row: 0,
            zeta,
            events,
            terminated: false,
            ret: 0.0,
            states: Vec::new(),
            obs: Vec::new(),
        };
        let rs = [
            // pushed out at 2, back at 4; out again at 6 without a perturbation.
            r(vec![0.1, 0.2, 2.0, 3.0, 0.5, 0.4, 5.0], vec![2]),
            // pushed out at 1, never back.
            r(vec![0.1, 2.0, 2.0], vec![1]),
            // a perturbation inside G, and one in the middle of an excursion: neither starts one.
            r(vec![0.1, 0.1, 3.0, 3.0], vec![1, 3]),
        ];
        assert_eq!(perturbation_excursions(&rs, 1.0), (vec![true, false], 0));
        // Pushed out at the last state: no follow-up, censored.
        let last = [r(vec![0.1, 0.1, 3.0], vec![2])];
        assert_eq!(perturbation_excursions(&last, 1.0), (vec![], 1));
    }

    #[test]
    fn bad_input_is_named() {
        let _g = lock();
        let ag = agent();
        let mut d = data();
        d.qpos = None;
        let e = certify(
            &ag,
            source(),
            &d,
            "f.hdf5",
            &small(Threshold::Given(1.0)),
            false,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("f.hdf5") && e.contains("infos/qpos"), "{e}");
        for (edit, name) in [
            (
                (|s: &mut Settings| s.states = 0) as fn(&mut Settings),
                "--states",
            ),
            (|s| s.horizon = 1001, "--horizon"),
            (|s| s.threshold = Threshold::Quantile(1.0), "--quantile"),
            (|s| s.threshold = Threshold::Given(f64::NAN), "--threshold"),
            (|s| s.confidence = 1.0, "--confidence"),
            (|s| s.confidence = 0.5, "--confidence"),
            (|s| s.tolerated_rate = 0.0, "--rate"),
            (|s| s.perturbation = Some((-1.0, 3)), "--perturb"),
        ] {
            let mut s = small(Threshold::Given(1.0));
            edit(&mut s);
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
    }
}
