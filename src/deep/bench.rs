//! [features `sim`, `deep`] The paper's robustness experiments as commands:
//!
//! * `luc bench ood` — Table 2 / Appendix B.3: agents evaluated under the Table 5 state
//!   perturbations of their environment ([`crate::sim::Perturbed::table5`]: uniform noise of a
//!   given scale added to the simulator's (qpos, qvel) every `interval` steps), and without;
//! * `luc bench attack` — Appendix B.1: RORL's observation attacks (`attackers/attacker.py`,
//!   YangRui2015/RORL@c6040438b037): each step the actor sees `o + δ` with
//!   `|δ_d| ≤ ε·σ_d` (σ the dataset's observation std, which the checkpoint's normaliser stores),
//!   while the environment and the reward use the true `o`:
//!   - `random`: δ ~ U[−εσ, εσ];
//!   - `action_diff` (zero order): 50 random δ, the one maximising Jeffrey's divergence between
//!     π(·|o) and π(·|o+δ) (the pre-tanh Gaussians);
//!   - `min_Q` (zero order): 50 random δ and δ = 0, the one minimising mean_j Q_j(o, π_det(o+δ))
//!     (the agent's own critics, at the **true** o).
//!
//! Every agent and condition runs the same episode seeds (episode k resets with seed + k), so the
//! comparison between agents is paired. Each table is printed in the paper's layout (one row
//! per condition, one column per agent, the mean D4RL normalised score ± its population std) and
//! written as CSV (one line per episode) and SVG. Its comparison section ([`Comparisons`]) adds,
//! at the table's confidence:
//! * each agent against the first, per condition: the mean of the episode-by-episode differences
//!   of the normalised score with Student's t interval ([`stats::paired_t_interval`]) — about
//!   these checkpoints, not the algorithm that trained them;
//! * with checkpoints named `GROUP-sSEED` (the default names are `ALGO-sSEED`), the training seed
//!   as the unit: each group's mean over its seeds of the checkpoint means, and the difference
//!   of each group from the first with Welch's interval over the seeds
//!   ([`stats::welch_interval`]);
//! * per agent, whether each episode ran to the time limit without the environment terminating
//!   (the robot did not fall), under each condition against the unperturbed one, paired by
//!   episode seed: the discordant counts and McNemar's exact p-value ([`stats::mcnemar_exact`]).

use super::agent::step_seed;
pub use super::attack::{Attack, CANDIDATES, attacked};
use super::eval::{Conditions, Evaluation, evaluate_under};
use super::policy::PolicyCritic;
use crate::error::{Error, Result};
use crate::sim::MAX_EPISODE_STEPS;
use crate::stats::{self, Interval};
use serde::Serialize;

/// The confidence of the comparison intervals unless told otherwise.
pub const CONFIDENCE: f64 = 0.95;

/// The rows of `luc bench ood` unless told otherwise: none, then the three Table 5 levels.
pub const OOD_LEVELS: [usize; 4] = [0, 1, 2, 3];

/// The rows of `luc bench ood`: each of `levels` (0 none, 1–3 the Table 5 levels of `env`, weakest
/// first), the perturbation noise of level l seeded from `(seed, l)`.
pub fn ood_rows(env: &str, levels: &[usize], seed: u64) -> Result<Vec<(String, Conditions)>> {
    let kind = crate::sim::Kind::parse(env)
        .ok_or_else(|| Error::Usage(format!("{env}: not an environment")))?;
    let t5 = crate::sim::Perturbed::table5(kind);
    levels
        .iter()
        .map(|&l| match l {
            0 => Ok(("none".to_string(), Conditions::default())),
            1..=3 => {
                let (sc, iv) = t5[l - 1];
                Ok((
                    format!("level {l}: {sc} every {iv} steps"),
                    Conditions {
                        perturbation: Some((sc, iv)),
                        perturb_seed: step_seed(seed, l as u64),
                        ..Conditions::default()
                    },
                ))
            }
            _ => Err(Error::Usage(format!(
                "--levels {l}: a Table 5 level is 1, 2 or 3 (0: none)"
            ))),
        })
        .collect()
}

/// The rows of `luc bench attack`: `attack` at each budget of `eps` (0: no attack), the noise of
/// row i seeded from `(seed, i)`.
pub fn attack_rows(attack: Attack, eps: &[f64], seed: u64) -> Result<Vec<(String, Conditions)>> {
    eps.iter()
        .enumerate()
        .map(|(i, &e)| {
            if !(e.is_finite() && e >= 0.0) {
                return Err(Error::Usage(format!("--eps {e}: must be finite and ≥ 0")));
            }
            Ok(if e == 0.0 {
                ("ε = 0 (no attack)".to_string(), Conditions::default())
            } else {
                (
                    format!("{} ε = {e}", attack.name()),
                    Conditions {
                        attack: Some((attack, e)),
                        attack_seed: step_seed(seed, i as u64),
                        ..Conditions::default()
                    },
                )
            })
        })
        .collect()
}

/// One benchmark: the evaluations of every agent under every condition.
#[derive(Clone, Debug, Serialize)]
pub struct BenchTable {
    /// `ood` or `attack`.
    pub bench: String,
    pub env: String,
    /// Row labels, one per condition.
    pub rows: Vec<String>,
    pub conditions: Vec<Conditions>,
    /// Column labels, one per agent.
    pub agents: Vec<String>,
    pub episodes: usize,
    pub seed: u64,
    /// The confidence of every interval and the level (1 − confidence) of every test in
    /// `comparisons`.
    pub confidence: f64,
    /// `cells[row][agent]`.
    pub cells: Vec<Vec<Evaluation>>,
    pub comparisons: Comparisons,
}

/// `--confidence`: the range every statistical option of `luc` accepts
/// ([`stats::check_confidence`]: [0.5, 1 − 1e-9]).
pub fn check_confidence(confidence: f64) -> Result<()> {
    stats::check_confidence(confidence, "--confidence").map(|_| ())
}

/// Runs `episodes` episodes of every agent under every condition, episode k reset with
/// `seed + k` everywhere (paired), the perturbation and attack noise of episode k seeded from
/// `seed` too.
pub fn run(
    bench: &str,
    agents: &[(String, &dyn PolicyCritic)],
    rows: &[(String, Conditions)],
    episodes: usize,
    seed: u64,
    confidence: f64,
) -> Result<BenchTable> {
    check_confidence(confidence)?;
    if agents.is_empty() {
        return Err(Error::Usage("give at least one checkpoint".into()));
    }
    if episodes == 0 {
        return Err(Error::Usage("--episodes must be at least 1".into()));
    }
    let env = agents[0].1.spec().env.clone();
    if let Some((name, a)) = agents.iter().find(|(_, a)| a.spec().env != env) {
        return Err(Error::Usage(format!(
            "{name}: trained on {}, the first checkpoint on {env}; a table compares agents of one environment",
            a.spec().env
        )));
    }
    let mut cells = Vec::new();
    for (_, cond) in rows {
        let mut row = Vec::new();
        for (_, agent) in agents {
            row.push(evaluate_under(
                *agent,
                episodes,
                |k| seed.wrapping_add(k),
                cond,
            )?);
        }
        cells.push(row);
    }
    Ok(BenchTable::new(
        bench,
        env,
        rows.iter().map(|r| (r.0.clone(), r.1.clone())).collect(),
        agents.iter().map(|a| a.0.clone()).collect(),
        (episodes, seed, confidence),
        cells,
    ))
}

/// Figure 2 (Section 5.2): agents trained on expert/random mixtures, one checkpoint per
/// (agent, randomness) cell, each evaluated without perturbation on the same episode seeds. Every
/// agent needs a checkpoint at every randomness given for any agent (the error names the gap).
pub fn noisy(
    cells: &[(String, f64, &dyn PolicyCritic)],
    episodes: usize,
    seed: u64,
    confidence: f64,
) -> Result<BenchTable> {
    check_confidence(confidence)?;
    if cells.is_empty() {
        return Err(Error::Usage(
            "give at least one NAME@RANDOMNESS=CHECKPOINT".into(),
        ));
    }
    if episodes == 0 {
        return Err(Error::Usage("--episodes must be at least 1".into()));
    }
    let mut names: Vec<String> = Vec::new();
    let mut levels: Vec<f64> = Vec::new();
    for (n, r, _) in cells {
        if !(0.0..=1.0).contains(r) {
            return Err(Error::Usage(format!(
                "{n}@{r}: the randomness must be in [0, 1]"
            )));
        }
        if !names.contains(n) {
            names.push(n.clone());
        }
        if !levels.contains(r) {
            levels.push(*r);
        }
    }
    levels.sort_by(f64::total_cmp);
    let env = cells[0].2.spec().env.clone();
    let mut out = Vec::new();
    for &r in &levels {
        let mut row = Vec::new();
        for n in &names {
            let found: Vec<&&dyn PolicyCritic> = cells
                .iter()
                .filter(|(m, q, _)| m == n && *q == r)
                .map(|(_, _, a)| a)
                .collect();
            let agent = match found.as_slice() {
                [a] => **a,
                [] => return Err(Error::Usage(format!("{n}@{r}: no checkpoint given"))),
                _ => return Err(Error::Usage(format!("{n}@{r}: given twice"))),
            };
            if agent.spec().env != env {
                return Err(Error::Usage(format!(
                    "{n}@{r}: trained on {}, the first checkpoint on {env}",
                    agent.spec().env
                )));
            }
            row.push(super::eval::evaluate(agent, episodes, |k| {
                seed.wrapping_add(k)
            })?);
        }
        out.push(row);
    }
    Ok(BenchTable::new(
        "noisy",
        env,
        levels
            .iter()
            .map(|r| (format!("randomness {r}"), Conditions::default()))
            .collect(),
        names,
        (episodes, seed, confidence),
        out,
    ))
}

/// What [`AgentComparisons`] is about, printed with it.
pub const AGENT_SCOPE: &str =
    "episodes paired by seed; about these checkpoints, not the training algorithm";

/// The binary outcome of [`SurvivalComparisons`].
pub const SURVIVAL_OUTCOME: &str = "the episode ran to the time limit without the environment \
     terminating (the robot did not fall)";

/// The comparison section of a [`BenchTable`]. Each interval and each test is at the table's
/// confidence on its own: nothing is corrected for the number of comparisons in one table.
#[derive(Clone, Debug, Serialize)]
pub struct Comparisons {
    pub agents: AgentComparisons,
    pub groups: GroupComparisons,
    pub survival: SurvivalComparisons,
}

/// Every agent after the first against the first, per condition, episode by episode.
#[derive(Clone, Debug, Serialize)]
pub struct AgentComparisons {
    /// [`AGENT_SCOPE`].
    pub scope: &'static str,
    /// The first agent, subtracted from every other.
    pub reference: String,
    pub rows: Vec<AgentDiff>,
}

/// One agent against the reference under one condition.
#[derive(Clone, Debug, Serialize)]
pub struct AgentDiff {
    pub condition: String,
    pub agent: String,
    pub reference: String,
    /// The mean over the episodes of (agent's normalised score − the reference's) on the same
    /// episode seed.
    pub mean_difference: f64,
    /// Student's t interval of that mean ([`stats::paired_t_interval`]); `None` with fewer than
    /// 2 episodes or a score that is not finite (`reading` says which).
    pub interval: Option<Interval>,
    /// Every episode's difference is exactly 0 (the two agents played the same episodes).
    pub identical: bool,
    pub reading: String,
}

/// The training seed as the unit of replication: the agents grouped by their names
/// `GROUP-sSEED`.
#[derive(Clone, Debug, Serialize)]
pub struct GroupComparisons {
    /// `welch`: Welch's interval over the seeds, the groups taken as independent samples
    /// (seeds with the same number in two groups are not paired).
    pub method: &'static str,
    /// The groups in the order of their first checkpoint; empty when the agents are not
    /// grouped, and `note` says why.
    pub groups: Vec<Group>,
    pub note: Option<String>,
    /// One per condition (empty when not grouped).
    pub rows: Vec<GroupRow>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    pub name: String,
    /// Ascending.
    pub seeds: Vec<u64>,
    /// The checkpoints' names, in the order of `seeds`.
    pub agents: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct GroupRow {
    pub condition: String,
    /// One per group.
    pub means: Vec<GroupMean>,
    /// Each group after the first against the first.
    pub diffs: Vec<GroupDiff>,
}

#[derive(Clone, Debug, Serialize)]
pub struct GroupMean {
    pub group: String,
    /// The mean of `seed_means`.
    pub mean: f64,
    /// Each checkpoint's mean normalised score over its episodes, in the order of the group's
    /// seeds.
    pub seed_means: Vec<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct GroupDiff {
    pub group: String,
    pub reference: String,
    /// The group's mean less the reference group's.
    pub difference: f64,
    /// Welch's interval over the seeds ([`stats::welch_interval`]); `None` when a group has one
    /// seed (`reading` says so).
    pub interval: Option<Interval>,
    /// Its Welch–Satterthwaite degrees of freedom (`None` when both groups' seed means have zero
    /// variance: the interval is then a point).
    pub df: Option<f64>,
    pub reading: String,
}

/// Per agent, [`SURVIVAL_OUTCOME`] under each condition against the reference condition, the
/// episodes paired by seed.
#[derive(Clone, Debug, Serialize)]
pub struct SurvivalComparisons {
    /// [`SURVIVAL_OUTCOME`].
    pub outcome: &'static str,
    /// The unperturbed, unattacked row (the first one); `None` when the table has none, and
    /// `note` says why.
    pub reference: Option<String>,
    pub note: Option<String>,
    pub rows: Vec<SurvivalRow>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SurvivalRow {
    pub agent: String,
    pub condition: String,
    pub episodes: usize,
    /// Episodes that survived under the reference condition, and under this one.
    pub survived_reference: u64,
    pub survived_condition: u64,
    /// b: survived under the reference, fell under this condition.
    pub only_reference: u64,
    /// c: fell under the reference, survived under this condition.
    pub only_condition: u64,
    /// McNemar's exact two-sided p-value of b against c ([`stats::mcnemar_exact`]).
    pub p_value: f64,
    pub reading: String,
}

/// `GROUP-sSEED` → (GROUP, SEED): a non-empty group, `-s`, and decimal digits.
pub fn group_of(name: &str) -> Option<(&str, u64)> {
    let (g, s) = name.rsplit_once("-s")?;
    if g.is_empty() || s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((g, s.parse().ok()?))
}

/// A group's name and its members as (seed, column), ascending by seed.
type Members = (String, Vec<(u64, usize)>);

/// The groups of `agents` by [`group_of`], or why they are not grouped: a name not of the form
/// `GROUP-sSEED`, or one name given to two checkpoints.
fn grouping(agents: &[String]) -> std::result::Result<Vec<Members>, String> {
    let mut groups: Vec<Members> = Vec::new();
    for (j, name) in agents.iter().enumerate() {
        let Some((g, seed)) = group_of(name) else {
            return Err(format!(
                "not grouped: `{name}` is not named GROUP-sSEED (name the checkpoints \
                 GROUP-sSEED=PATH to compare training algorithms over seeds)"
            ));
        };
        match groups.iter_mut().find(|(h, _)| h == g) {
            Some((_, members)) => {
                if members.iter().any(|&(s, _)| s == seed) {
                    return Err(format!(
                        "not grouped: `{name}` names two checkpoints (one seed counted twice)"
                    ));
                }
                members.push((seed, j));
            }
            None => groups.push((g.to_string(), vec![(seed, j)])),
        }
    }
    for (_, members) in &mut groups {
        members.sort();
    }
    Ok(groups)
}

/// "no difference detected …" or the side the interval lies on, at `confidence`.
fn interval_reading(subject: &str, reference: &str, iv: &Interval, what: &str) -> String {
    let range = format!("{what} [{:.2}, {:.2}]", iv.lo, iv.hi);
    if iv.contains(0.0) {
        format!(
            "no difference detected at confidence {} ({range} contains 0)",
            iv.confidence
        )
    } else if iv.lo > 0.0 {
        format!(
            "{subject} higher than {reference} at confidence {} ({range} lies above 0)",
            iv.confidence
        )
    } else {
        format!(
            "{subject} lower than {reference} at confidence {} ({range} lies below 0)",
            iv.confidence
        )
    }
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// Whether episode k of `e` ran to the time limit without the environment terminating. An
/// evaluation read from a file written before termination was recorded falls back on its
/// length (an episode that reached the limit is taken as not fallen).
pub fn survived(e: &Evaluation, k: usize) -> bool {
    match e.terminated.get(k) {
        Some(&t) => !t,
        None => e.lengths.get(k).is_some_and(|&l| l >= MAX_EPISODE_STEPS),
    }
}

/// A CSV field in double quotes, inner quotes doubled (RFC 4180).
fn quoted(x: &str) -> String {
    format!("\"{}\"", x.replace('"', "\"\""))
}

/// A p-value to 4 decimals, or in scientific notation below 1e-4.
fn pval(p: f64) -> String {
    if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// The test level 1 − confidence, rounded to 12 decimals so that 1 − 0.95 prints as 0.05.
fn level(confidence: f64) -> f64 {
    ((1.0 - confidence) * 1e12).round() / 1e12
}

impl BenchTable {
    /// A table from its evaluations, with its comparison section.
    fn new(
        bench: &str,
        env: String,
        rows: Vec<(String, Conditions)>,
        agents: Vec<String>,
        (episodes, seed, confidence): (usize, u64, f64),
        cells: Vec<Vec<Evaluation>>,
    ) -> BenchTable {
        let mut t = BenchTable {
            bench: bench.into(),
            env,
            rows: rows.iter().map(|r| r.0.clone()).collect(),
            conditions: rows.into_iter().map(|r| r.1).collect(),
            agents,
            episodes,
            seed,
            confidence,
            cells,
            comparisons: Comparisons {
                agents: AgentComparisons {
                    scope: AGENT_SCOPE,
                    reference: String::new(),
                    rows: vec![],
                },
                groups: GroupComparisons {
                    method: "welch",
                    groups: vec![],
                    note: None,
                    rows: vec![],
                },
                survival: SurvivalComparisons {
                    outcome: SURVIVAL_OUTCOME,
                    reference: None,
                    note: None,
                    rows: vec![],
                },
            },
        };
        t.comparisons = Comparisons {
            agents: t.compare_agents(),
            groups: t.compare_groups(),
            survival: t.compare_survival(),
        };
        t
    }

    fn compare_agents(&self) -> AgentComparisons {
        let reference = self.agents.first().cloned().unwrap_or_default();
        let mut rows = Vec::new();
        for (label, row) in self.rows.iter().zip(&self.cells) {
            for (j, e) in row.iter().enumerate().skip(1) {
                let diffs: Vec<f64> = e
                    .normalized
                    .iter()
                    .zip(&row[0].normalized)
                    .map(|(a, b)| a - b)
                    .collect();
                let identical = diffs.iter().all(|&d| d == 0.0);
                let (interval, reading) = if diffs.len() < 2 {
                    (
                        None,
                        format!(
                            "no interval: {} episode (at least 2 are needed)",
                            diffs.len()
                        ),
                    )
                } else {
                    match stats::paired_t_interval(&diffs, self.confidence) {
                        Ok(iv) => {
                            let mut r =
                                interval_reading(&self.agents[j], &reference, &iv, "interval");
                            if identical {
                                r += "; every episode is identical";
                            }
                            (Some(iv), r)
                        }
                        Err(err) => (None, format!("no interval: {err}")),
                    }
                };
                rows.push(AgentDiff {
                    condition: label.clone(),
                    agent: self.agents[j].clone(),
                    reference: reference.clone(),
                    mean_difference: mean(&diffs),
                    interval,
                    identical,
                    reading,
                });
            }
        }
        AgentComparisons {
            scope: AGENT_SCOPE,
            reference,
            rows,
        }
    }

    fn compare_groups(&self) -> GroupComparisons {
        let mut out = GroupComparisons {
            method: "welch",
            groups: vec![],
            note: None,
            rows: vec![],
        };
        let groups = match grouping(&self.agents) {
            Ok(g) => g,
            Err(why) => {
                out.note = Some(why);
                return out;
            }
        };
        if groups.len() < 2 {
            out.note = Some(format!(
                "one group ({}): no other training algorithm to compare it with",
                groups.first().map_or("", |g| g.0.as_str())
            ));
        }
        out.groups = groups
            .iter()
            .map(|(name, members)| Group {
                name: name.clone(),
                seeds: members.iter().map(|m| m.0).collect(),
                agents: members.iter().map(|m| self.agents[m.1].clone()).collect(),
            })
            .collect();
        for (label, row) in self.rows.iter().zip(&self.cells) {
            let means: Vec<GroupMean> = groups
                .iter()
                .map(|(name, members)| {
                    let seed_means: Vec<f64> =
                        members.iter().map(|m| row[m.1].mean_normalized).collect();
                    GroupMean {
                        group: name.clone(),
                        mean: mean(&seed_means),
                        seed_means,
                    }
                })
                .collect();
            let reference = &means[0];
            let diffs = means
                .iter()
                .skip(1)
                .map(|g| {
                    let difference = g.mean - reference.mean;
                    let few = [g, reference].into_iter().find(|m| m.seed_means.len() < 2);
                    let (interval, df, reading) = if let Some(m) = few {
                        (
                            None,
                            None,
                            format!(
                                "no between-algorithm interval is possible: {} has one training \
                                 seed (the seed is the unit of replication; at least 2 per group \
                                 are needed)",
                                m.group
                            ),
                        )
                    } else {
                        match stats::welch_interval(
                            &g.seed_means,
                            &reference.seed_means,
                            self.confidence,
                        ) {
                            Ok(iv) => {
                                let df = stats::welch_df(&g.seed_means, &reference.seed_means);
                                let r =
                                    interval_reading(&g.group, &reference.group, &iv, "interval");
                                (Some(iv), df, r)
                            }
                            Err(err) => (None, None, format!("no interval: {err}")),
                        }
                    };
                    GroupDiff {
                        group: g.group.clone(),
                        reference: reference.group.clone(),
                        difference,
                        interval,
                        df,
                        reading,
                    }
                })
                .collect();
            out.rows.push(GroupRow {
                condition: label.clone(),
                means,
                diffs,
            });
        }
        out
    }

    fn compare_survival(&self) -> SurvivalComparisons {
        let mut out = SurvivalComparisons {
            outcome: SURVIVAL_OUTCOME,
            reference: None,
            note: None,
            rows: vec![],
        };
        if self.bench == "noisy" {
            out.note = Some(
                "each row of `luc bench noisy` is its own checkpoint (trained at its randomness): \
                 no unperturbed run of the same agent to pair with"
                    .into(),
            );
            return out;
        }
        let Some(r0) = self
            .conditions
            .iter()
            .position(|c| *c == Conditions::default())
        else {
            out.note = Some(
                "no unperturbed row to compare with (add level 0 or ε = 0 to the table)".into(),
            );
            return out;
        };
        out.reference = Some(self.rows[r0].clone());
        let alpha = level(self.confidence);
        for (j, agent) in self.agents.iter().enumerate() {
            let base = &self.cells[r0][j];
            for (i, label) in self.rows.iter().enumerate() {
                if i == r0 {
                    continue;
                }
                let e = &self.cells[i][j];
                let n = base.returns.len().min(e.returns.len());
                let (mut s0, mut s1, mut b, mut c) = (0u64, 0u64, 0u64, 0u64);
                for k in 0..n {
                    let (x, y) = (survived(base, k), survived(e, k));
                    s0 += x as u64;
                    s1 += y as u64;
                    b += (x && !y) as u64;
                    c += (!x && y) as u64;
                }
                let p = stats::mcnemar_exact(b, c);
                let reading = if b + c == 0 {
                    "no discordant episode: no difference detected".to_string()
                } else if p <= alpha {
                    format!(
                        "difference detected at level {alpha} (p = {}): {} under {label}",
                        pval(p),
                        if b > c { "more falls" } else { "fewer falls" }
                    )
                } else {
                    format!("no difference detected at level {alpha} (p = {})", pval(p))
                };
                out.rows.push(SurvivalRow {
                    agent: agent.clone(),
                    condition: label.clone(),
                    episodes: n,
                    survived_reference: s0,
                    survived_condition: s1,
                    only_reference: b,
                    only_condition: c,
                    p_value: p,
                    reading,
                });
            }
        }
        out
    }

    /// The paper's layout: one row per condition, one column per agent, mean ± std (population)
    /// of the D4RL normalised score over the episodes; then the comparison section.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# luc bench {} — {} ({} episodes per cell, seeds {}…{}; D4RL normalised score, mean ± \
             population std over the episodes: a spread, not a confidence interval)\n\n",
            self.bench,
            self.env,
            self.episodes,
            self.seed,
            self.seed.wrapping_add(self.episodes as u64 - 1)
        );
        s += &format!("| condition | {} |\n", self.agents.join(" | "));
        s += &format!("|---|{}\n", "---|".repeat(self.agents.len()));
        for (label, row) in self.rows.iter().zip(&self.cells) {
            let cells: Vec<String> = row
                .iter()
                .map(|e| format!("{:.1} ± {:.1}", e.mean_normalized, e.std_normalized))
                .collect();
            s += &format!("| {label} | {} |\n", cells.join(" | "));
        }
        s + &self.comparisons_markdown()
    }

    /// The comparison section of [`BenchTable::markdown`].
    pub fn comparisons_markdown(&self) -> String {
        let c = &self.comparisons;
        let conf = self.confidence;
        let mut s = format!(
            "\n## Comparisons at confidence {conf}\n\nEach interval and each test below is at \
             confidence {conf} on its own: nothing is corrected for the number of comparisons in \
             the table. An interval that contains 0 says that no difference was detected, not \
             that there is none.\n"
        );
        // (a) Agent against agent.
        s += &format!(
            "\n### Each agent against {} ({})\n\n",
            c.agents.reference, c.agents.scope
        );
        if c.agents.rows.is_empty() {
            s += "One agent: nothing to compare.\n";
        } else {
            s += &format!(
                "Episode k of every agent resets with seed {} + k, so the difference of the \
                 normalised scores is taken episode by episode; the interval is Student's t on \
                 those {} differences (it assumes they are independent draws of one normal \
                 distribution). It is about these checkpoints on these episodes: another training \
                 seed of either algorithm can differ by more.\n\n",
                self.seed, self.episodes
            );
            s += &format!(
                "| condition | agent | mean difference (agent − {}) | reading |\n|---|---|---|---|\n",
                c.agents.reference
            );
            for r in &c.agents.rows {
                s += &format!(
                    "| {} | {} | {:.2} | {} |\n",
                    r.condition, r.agent, r.mean_difference, r.reading
                );
            }
        }
        // (b) Group against group.
        s += "\n### Training algorithm against training algorithm (the training seed is the unit)\n\n";
        let g = &c.groups;
        if g.groups.is_empty() {
            s += &format!("{}.\n", g.note.as_deref().unwrap_or("not grouped"));
        } else {
            let names: Vec<String> = g
                .groups
                .iter()
                .map(|gr| {
                    let seeds: Vec<String> = gr.seeds.iter().map(|x| x.to_string()).collect();
                    format!("{} (seeds {})", gr.name, seeds.join(", "))
                })
                .collect();
            s += &format!(
                "Groups from the names GROUP-sSEED: {}. A checkpoint's value is its mean \
                 normalised score over its {} episodes; a group's is the mean of its \
                 checkpoints' values (each seed's in parentheses, in seed order). The difference \
                 between two groups has Welch's t interval over the seeds: the groups are taken as \
                 independent samples of training runs, each with its own variance (seed k of one \
                 group is not paired with seed k of another). Every checkpoint ran one common set \
                 of episodes, so the interval is about training seeds on these episodes.\n\n",
                names.join(", "),
                self.episodes
            );
            if let Some(note) = &g.note {
                s += &format!("{note}.\n\n");
            }
            let reference = &g.groups[0].name;
            let mut head: Vec<String> = g.groups.iter().map(|gr| gr.name.clone()).collect();
            head.extend(
                g.groups
                    .iter()
                    .skip(1)
                    .map(|gr| format!("{} − {reference}", gr.name)),
            );
            s += &format!(
                "| condition | {} |\n|---|{}\n",
                head.join(" | "),
                "---|".repeat(head.len())
            );
            for r in &g.rows {
                let mut cells: Vec<String> = r
                    .means
                    .iter()
                    .map(|m| {
                        let xs: Vec<String> =
                            m.seed_means.iter().map(|x| format!("{x:.1}")).collect();
                        format!("{:.1} ({})", m.mean, xs.join(", "))
                    })
                    .collect();
                cells.extend(r.diffs.iter().map(|d| {
                    let df = d.df.map_or(String::new(), |v| format!(", ν = {v:.1}"));
                    format!("{:.2}: {}{df}", d.difference, d.reading)
                }));
                s += &format!("| {} | {} |\n", r.condition, cells.join(" | "));
            }
        }
        // (c) Falls.
        let v = &c.survival;
        match &v.reference {
            None => {
                s += &format!(
                    "\n### Falls\n\n{}.\n",
                    v.note.as_deref().unwrap_or("no comparison")
                );
            }
            Some(r0) => {
                s += &format!(
                    "\n### Falls: each condition against `{r0}`, agent by agent (episodes paired \
                     by seed)\n\nThe outcome of an episode, \"survived\": {}; the time limit \
                     is {MAX_EPISODE_STEPS} steps. Episode k under a condition and episode k under \
                     `{r0}` share the reset seed. b: episodes that survived under `{r0}` and fell \
                     under the condition; c: the reverse. p: McNemar's exact test (the binomial test of b in b + c at 1/2, \
                     two-sided), decided at level {}.\n\n",
                    v.outcome,
                    level(conf)
                );
                if v.rows.is_empty() {
                    s += "No other condition in the table.\n";
                } else {
                    s += &format!(
                        "| agent | condition | survived under `{r0}` | survived under the \
                         condition | b | c | p | reading |\n|---|---|---|---|---|---|---|---|\n"
                    );
                    for r in &v.rows {
                        s += &format!(
                            "| {} | {} | {}/{} | {}/{} | {} | {} | {} | {} |\n",
                            r.agent,
                            r.condition,
                            r.survived_reference,
                            r.episodes,
                            r.survived_condition,
                            r.episodes,
                            r.only_reference,
                            r.only_condition,
                            pval(r.p_value),
                            r.reading
                        );
                    }
                }
            }
        }
        s
    }

    /// One line per episode: `condition,agent,episode,seed,return,length,terminated,normalized`.
    pub fn csv(&self) -> String {
        let mut s =
            String::from("condition,agent,episode,seed,return,length,terminated,normalized\n");
        for (label, row) in self.rows.iter().zip(&self.cells) {
            for (agent, e) in self.agents.iter().zip(row) {
                for k in 0..e.returns.len() {
                    s += &format!(
                        "{},{},{k},{},{},{},{},{}\n",
                        quoted(label),
                        quoted(agent),
                        self.seed.wrapping_add(k as u64),
                        e.returns[k],
                        e.lengths[k],
                        !survived(e, k),
                        e.normalized[k]
                    );
                }
            }
        }
        s
    }

    /// The comparison section as CSV, one line per comparison: `section` is `agents`, `groups`
    /// or `survival`; `subject − reference` is the difference compared (agents, groups, or for
    /// `survival` a condition against the reference condition of the same `agent`).
    pub fn comparisons_csv(&self) -> String {
        let mut s = String::from(
            "section,condition,agent,subject,reference,n,estimate,lo,hi,confidence,method,df,\
             survived_reference,survived_subject,b,c,p_value,reading\n",
        );
        let num = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
        let c = &self.comparisons;
        for r in &c.agents.rows {
            let iv = r.interval.as_ref();
            s += &format!(
                "agents,{},{},{},{},{},{},{},{},{},{},,,,,,,{}\n",
                quoted(&r.condition),
                quoted(&r.agent),
                quoted(&r.agent),
                quoted(&r.reference),
                self.episodes,
                r.mean_difference,
                num(iv.map(|i| i.lo)),
                num(iv.map(|i| i.hi)),
                self.confidence,
                iv.map_or("", |i| i.method),
                quoted(&r.reading)
            );
        }
        for row in &c.groups.rows {
            for d in &row.diffs {
                let iv = d.interval.as_ref();
                s += &format!(
                    "groups,{},,{},{},{},{},{},{},{},{},{},,,,,,{}\n",
                    quoted(&row.condition),
                    quoted(&d.group),
                    quoted(&d.reference),
                    iv.map_or(String::new(), |i| i.n.to_string()),
                    d.difference,
                    num(iv.map(|i| i.lo)),
                    num(iv.map(|i| i.hi)),
                    self.confidence,
                    iv.map_or("", |i| i.method),
                    num(d.df),
                    quoted(&d.reading)
                );
            }
        }
        let r0 = c.survival.reference.clone().unwrap_or_default();
        for r in &c.survival.rows {
            s += &format!(
                "survival,{},{},{},{},{},,,,{},mcnemar-exact,,{},{},{},{},{},{}\n",
                quoted(&r.condition),
                quoted(&r.agent),
                quoted(&r.condition),
                quoted(&r0),
                r.episodes,
                self.confidence,
                r.survived_reference,
                r.survived_condition,
                r.only_reference,
                r.only_condition,
                r.p_value,
                quoted(&r.reading)
            );
        }
        s
    }

    /// The mean normalised score per condition, one line per agent, with ± std bars.
    pub fn svg(&self) -> Result<String> {
        use plotters::prelude::*;
        let err = |e: String| Error::Unsupported(format!("plot: {e}"));
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, (900, 420)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            let ys = self.cells.iter().flatten().flat_map(|e| {
                [
                    e.mean_normalized - e.std_normalized,
                    e.mean_normalized + e.std_normalized,
                ]
            });
            let (lo, hi) = ys.fold((0.0f64, 1.0f64), |(a, b), y| (a.min(y), b.max(y)));
            let n = self.rows.len();
            let labels = self.rows.clone();
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "luc bench {} — {}: normalised score (mean ± std)",
                        self.bench, self.env
                    ),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo - 5.0)..(hi + 5.0))
                .map_err(|e| err(e.to_string()))?;
            chart
                .configure_mesh()
                .x_labels(n.max(1))
                .x_label_formatter(&|x| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                        labels[i as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .y_desc("D4RL normalised score")
                .draw()
                .map_err(|e| err(e.to_string()))?;
            for (j, name) in self.agents.iter().enumerate() {
                let col = Palette99::pick(j).to_rgba();
                let pts: Vec<(f64, f64)> = self
                    .cells
                    .iter()
                    .enumerate()
                    .map(|(i, row)| (i as f64, row[j].mean_normalized))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                    .map_err(|e| err(e.to_string()))?
                    .label(name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(self.cells.iter().enumerate().map(|(i, row)| {
                        let e = &row[j];
                        PathElement::new(
                            vec![
                                (i as f64, e.mean_normalized - e.std_normalized),
                                (i as f64, e.mean_normalized + e.std_normalized),
                            ],
                            col.stroke_width(1),
                        )
                    }))
                    .map_err(|e| err(e.to_string()))?;
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))
                    .map_err(|e| err(e.to_string()))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deep::agent::{Agent, jeffrey};
    use crate::deep::config::{Algo, Config};
    use crate::deep::tests::torch_rng_lock as lock;
    use tch::Device;
    use tch::{Kind, Tensor};

    const SEEDS: [u64; 6] = [5, 6, 7, 8, 9, 10];

    fn agent(env: &str, d: usize, a: usize) -> Agent {
        let mut c = Config::preset(Algo::Rorl, env, "medium", "cpu-small", 3).unwrap();
        c.num_qs = 3;
        c.width = 16;
        let (m, s) = (
            vec![0.1; d],
            (0..d).map(|i| 0.5 + i as f64 * 0.1).collect::<Vec<_>>(),
        );
        Agent::new(c, d, a, (&m, &s), Device::Cpu).unwrap()
    }

    fn within_box(ag: &Agent, o: &Tensor, x: &Tensor, eps: f64) -> bool {
        let bound = &ag.q.norm.std * eps * (1.0 + 1e-5) + 1e-7;
        (x - o)
            .abs()
            .le_tensor(&bound.unsqueeze(0))
            .all()
            .int64_value(&[])
            == 1
    }

    #[test]
    fn attacks_stay_in_the_box_and_do_what_they_say() {
        let _g = lock();
        let ag = agent("hopper", 11, 3);
        tch::manual_seed(1);
        let o = Tensor::randn([6, 11], (Kind::Float, Device::Cpu));
        for attack in [Attack::Random, Attack::ActionDiff, Attack::MinQ] {
            let x = attacked(&ag, &o, attack, 0.1, &SEEDS).unwrap();
            assert!(within_box(&ag, &o, &x, 0.1), "{attack:?}");
            assert!(!x.equal(&o) || attack == Attack::MinQ, "{attack:?}");
            // Seeded.
            assert!(x.equal(&attacked(&ag, &o, attack, 0.1, &SEEDS).unwrap()));
            // ε = 0 leaves the observation alone.
            assert!(attacked(&ag, &o, attack, 0.0, &SEEDS).unwrap().equal(&o));
        }
        // min_Q: δ = 0 is a candidate, so the chosen δ never raises mean_j Q_j(o, π_det(o+δ)).
        let q = |x: &Tensor| {
            tch::no_grad(|| {
                ag.q.forward(&o, &ag.pi.deterministic(x))
                    .mean_dim(0, false, Kind::Float)
            })
        };
        let x = attacked(&ag, &o, Attack::MinQ, 0.3, &SEEDS).unwrap();
        assert!((q(&x) - q(&o)).max().double_value(&[]) <= 1e-6);
        // action_diff: the chosen δ is the candidate of largest divergence (candidates redrawn
        // with the same seed).
        let x = attacked(&ag, &o, Attack::ActionDiff, 0.3, &SEEDS).unwrap();
        let noise: Vec<Tensor> = SEEDS
            .iter()
            .map(|&sd| {
                tch::manual_seed(sd as i64);
                Tensor::rand([1, CANDIDATES, 11], (Kind::Float, Device::Cpu))
            })
            .collect();
        let cand = o.unsqueeze(1) + (Tensor::cat(&noise, 0) * 2.0 - 1.0) * 0.3 * &ag.q.norm.std;
        // A row's attack does not depend on the other rows of the batch.
        let head = attacked(
            &ag,
            &o.narrow(0, 0, 3),
            Attack::ActionDiff,
            0.3,
            &SEEDS[..3],
        )
        .unwrap();
        assert!(head.equal(&x.narrow(0, 0, 3)));
        let div = |x: &Tensor, n: i64| {
            tch::no_grad(|| {
                let (m0, l0) = ag.pi.trunk(&o);
                let (m, l) = ag.pi.trunk(&x.reshape([6 * n, 11]));
                jeffrey(
                    &m0.unsqueeze(1),
                    &l0.unsqueeze(1),
                    &m.view([6, n, 3]),
                    &l.view([6, n, 3]),
                )
            })
        };
        let best = div(&cand, CANDIDATES).amax(1, false);
        let got = div(&x.unsqueeze(1), 1).squeeze_dim(1);
        assert!((best - got).abs().max().double_value(&[]) < 1e-6);
        // An agent without the dataset's σ cannot be attacked.
        let mut c = ag.cfg.clone();
        c.norm_input = false;
        let plain = Agent::new(c, 11, 3, (&[0.0; 11], &[1.0; 11]), Device::Cpu).unwrap();
        let e = attacked(&plain, &o, Attack::Random, 0.1, &SEEDS)
            .unwrap_err()
            .to_string();
        assert!(e.contains("norm_input"), "{e}");
    }

    #[test]
    fn the_table_is_paired_seeded_and_checks_its_agents() {
        let _g = lock();
        let ag = agent("hopper", 11, 3);
        let rows = vec![
            ("none".to_string(), Conditions::default()),
            (
                "level 3".to_string(),
                Conditions {
                    perturbation: Some((0.05, 5)),
                    perturb_seed: 4,
                    ..Conditions::default()
                },
            ),
            (
                "random".to_string(),
                Conditions {
                    attack: Some((Attack::Random, 0.2)),
                    attack_seed: 4,
                    ..Conditions::default()
                },
            ),
        ];
        let t = run(
            "ood",
            &[("a".into(), &ag), ("b".into(), &ag)],
            &rows,
            3,
            7,
            0.95,
        )
        .unwrap();
        // The same agent under the same condition and seeds gives the same episodes.
        for row in &t.cells {
            assert_eq!(row[0], row[1]);
        }
        // No condition is `evaluate` itself; the others change the episodes.
        let plain = crate::deep::eval::evaluate(&ag, 3, |k| 7 + k).unwrap();
        assert_eq!(t.cells[0][0], plain);
        assert_ne!(t.cells[1][0].returns, plain.returns);
        assert_ne!(t.cells[2][0].returns, plain.returns);
        assert!(t.markdown().contains("| level 3 |"));
        assert_eq!(t.csv().lines().count(), 1 + 3 * 2 * 3);
        assert!(t.svg().unwrap().starts_with("<svg"));
        let other = agent("walker2d", 17, 6);
        let e = run(
            "ood",
            &[("a".into(), &ag), ("w".into(), &other)],
            &rows,
            2,
            0,
            0.95,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("w: trained on walker2d"), "{e}");
        assert!(run("ood", &[("a".into(), &ag)], &rows, 0, 0, 0.95).is_err());
    }

    fn agent_seeded(seed: u64) -> Agent {
        let mut c = Config::preset(Algo::Rorl, "hopper", "medium", "cpu-small", seed).unwrap();
        c.num_qs = 3;
        c.width = 16;
        let s: Vec<f64> = (0..11).map(|i| 0.5 + i as f64 * 0.1).collect();
        Agent::new(c, 11, 3, (&[0.1; 11], &s), Device::Cpu).unwrap()
    }

    /// The comparison section recomputed by hand from the table's own episodes: the paired
    /// differences and their t interval (t_{0.975, 2} = 4.302653 from the printed tables), the
    /// fall counts and McNemar's p, and the Markdown's wording.
    #[test]
    fn comparisons_are_the_hand_computation_on_the_tables_own_episodes() {
        let _g = lock();
        let (a, b) = (agent_seeded(3), agent_seeded(4));
        let rows = vec![
            ("none".to_string(), Conditions::default()),
            (
                "level 3".to_string(),
                Conditions {
                    perturbation: Some((0.05, 5)),
                    perturb_seed: 4,
                    ..Conditions::default()
                },
            ),
        ];
        let t = run(
            "ood",
            &[("a".into(), &a), ("b".into(), &b)],
            &rows,
            3,
            7,
            0.95,
        )
        .unwrap();
        let c = &t.comparisons;
        assert_eq!(c.agents.reference, "a");
        assert_eq!(c.agents.rows.len(), 2);
        for (i, r) in c.agents.rows.iter().enumerate() {
            let (x, y) = (&t.cells[i][1].normalized, &t.cells[i][0].normalized);
            let d: Vec<f64> = (0..3).map(|k| x[k] - y[k]).collect();
            let m = (d[0] + d[1] + d[2]) / 3.0;
            let sd = (d.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / 2.0).sqrt();
            let half = 4.302653 * sd / 3f64.sqrt();
            let iv = r.interval.as_ref().unwrap();
            assert_eq!(
                (r.condition.as_str(), r.agent.as_str()),
                (rows[i].0.as_str(), "b")
            );
            assert!((r.mean_difference - m).abs() < 1e-9);
            assert!((iv.lo - (m - half)).abs() < 1e-5 * (1.0 + half), "{iv:?}");
            assert!((iv.hi - (m + half)).abs() < 1e-5 * (1.0 + half), "{iv:?}");
            assert!(!r.identical, "two differently seeded agents");
            let side = if iv.contains(0.0) {
                "no difference detected at confidence 0.95"
            } else if iv.lo > 0.0 {
                "b higher than a"
            } else {
                "b lower than a"
            };
            assert!(r.reading.starts_with(side), "{}", r.reading);
        }
        // Falls, counted by hand: an episode ended either by terminating or at the time limit.
        let v = &c.survival;
        assert_eq!(v.reference.as_deref(), Some("none"));
        assert_eq!(v.rows.len(), 2);
        for r in &v.rows {
            let j = if r.agent == "a" { 0 } else { 1 };
            let (e0, e1) = (&t.cells[0][j], &t.cells[1][j]);
            for e in [e0, e1] {
                for k in 0..3 {
                    assert!(e.terminated[k] || e.lengths[k] == MAX_EPISODE_STEPS);
                }
            }
            let up = |e: &Evaluation, k: usize| !e.terminated[k];
            let b = (0..3).filter(|&k| up(e0, k) && !up(e1, k)).count() as u64;
            let cc = (0..3).filter(|&k| !up(e0, k) && up(e1, k)).count() as u64;
            assert_eq!((r.only_reference, r.only_condition), (b, cc));
            assert_eq!(r.p_value, stats::mcnemar_exact(b, cc));
            assert_eq!(r.condition, "level 3");
        }
        // Not grouped: the names are not GROUP-sSEED.
        assert!(c.groups.groups.is_empty());
        assert!(
            c.groups
                .note
                .as_deref()
                .unwrap()
                .contains("`a` is not named GROUP-sSEED")
        );
        let md = t.markdown().to_lowercase();
        assert!(md.contains(
            "episodes paired by seed; about these checkpoints, not the training algorithm"
        ));
        assert!(!md.contains("equal") && !md.contains("the same"), "{md}");
        // A bad confidence is refused before any episode runs.
        for bad in [0.0, 0.4, 1.0, 1.5, f64::NAN] {
            let e = run("ood", &[("a".into(), &a)], &rows, 3, 7, bad).unwrap_err();
            assert!(e.to_string().starts_with("--confidence"), "{e}");
        }
    }

    /// An evaluation with these normalised scores and falls (a fall at step 10).
    fn synthetic(scores: &[f64], fell: &[bool]) -> Evaluation {
        let n = scores.len() as f64;
        let m = scores.iter().sum::<f64>() / n;
        Evaluation {
            returns: scores.to_vec(),
            lengths: fell
                .iter()
                .map(|&f| if f { 10 } else { MAX_EPISODE_STEPS })
                .collect(),
            terminated: fell.to_vec(),
            normalized: scores.to_vec(),
            mean_return: m,
            mean_normalized: m,
            std_normalized: (scores.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt(),
        }
    }

    fn table(bench: &str, agents: &[&str], cells: Vec<Vec<Evaluation>>) -> BenchTable {
        let conds = [
            ("none".to_string(), Conditions::default()),
            (
                "level 1".to_string(),
                Conditions {
                    perturbation: Some((0.01, 100)),
                    ..Conditions::default()
                },
            ),
        ];
        BenchTable::new(
            bench,
            "hopper".into(),
            conds[..cells.len()].to_vec(),
            agents.iter().map(|a| a.to_string()).collect(),
            (cells[0][0].returns.len(), 0, 0.95),
            cells,
        )
    }

    #[test]
    fn group_names_are_group_dash_s_seed() {
        assert_eq!(group_of("rorl-s12"), Some(("rorl", 12)));
        assert_eq!(group_of("my-algo-s3"), Some(("my-algo", 3)));
        assert_eq!(group_of("a-s1-s2"), Some(("a-s1", 2)));
        for bad in [
            "luc-s",
            "-s1",
            "a-sx",
            "a-s1x",
            "tiny",
            "a-s-1",
            "a-s99999999999999999999999",
        ] {
            assert_eq!(group_of(bad), None, "{bad}");
        }
    }

    /// The training seed as the unit, by hand: a-s0, a-s1 score 10 and 14 (variance 8), b-s0…s2
    /// score 20 each (variance 0), so b − a = 8 with standard error sqrt(8/2) = 2 and
    /// Welch–Satterthwaite ν = 4²/(4²/1) = 1: the interval is 8 ± t_{0.975,1}·2, t_{0.975,1} =
    /// tan(0.475π) = 12.706205. One seed in a group gives no interval; names that do not group
    /// give none. Falls: every episode of b-s0 survives unperturbed and 8 of 10 fall at level 1
    /// (b = 8, c = 0, p = 2/2⁸); a-s0 falls in episode 0 only without perturbation and survives
    /// all at level 1 (b = 0, c = 1, p = 1).
    #[test]
    fn groups_over_seeds_and_falls_by_hand() {
        let ok = [false; 10];
        let flat = |x: f64| synthetic(&[x; 10], &ok);
        let mut first_falls = ok;
        first_falls[0] = true;
        let mut eight = [true; 10];
        eight[8] = false;
        eight[9] = false;
        let names = ["a-s1", "b-s0", "a-s0", "b-s2", "b-s1"];
        let t = table(
            "ood",
            &names,
            vec![
                vec![
                    flat(14.0),
                    flat(20.0),
                    synthetic(&[10.0; 10], &first_falls),
                    flat(20.0),
                    flat(20.0),
                ],
                vec![
                    flat(14.0),
                    synthetic(&[20.0; 10], &eight),
                    flat(10.0),
                    flat(20.0),
                    flat(20.0),
                ],
            ],
        );
        let g = &t.comparisons.groups;
        assert_eq!(g.note, None);
        assert_eq!(
            g.groups,
            vec![
                Group {
                    name: "a".into(),
                    seeds: vec![0, 1],
                    agents: vec!["a-s0".into(), "a-s1".into()],
                },
                Group {
                    name: "b".into(),
                    seeds: vec![0, 1, 2],
                    agents: vec!["b-s0".into(), "b-s1".into(), "b-s2".into()],
                },
            ]
        );
        let r = &g.rows[0];
        assert_eq!(r.means[0].seed_means, vec![10.0, 14.0]);
        assert_eq!(r.means[0].mean, 12.0);
        assert_eq!(r.means[1].mean, 20.0);
        let d = &r.diffs[0];
        assert_eq!((d.group.as_str(), d.reference.as_str()), ("b", "a"));
        assert_eq!(d.difference, 8.0);
        assert!((d.df.unwrap() - 1.0).abs() < 1e-12);
        let iv = d.interval.as_ref().unwrap();
        assert_eq!(iv.method, "welch");
        assert!((iv.lo - (8.0 - 2.0 * 12.706205)).abs() < 1e-5, "{iv:?}");
        assert!((iv.hi - (8.0 + 2.0 * 12.706205)).abs() < 1e-5, "{iv:?}");
        assert!(
            d.reading
                .starts_with("no difference detected at confidence 0.95")
        );
        // Falls.
        let v = &t.comparisons.survival;
        let row = |agent: &str| v.rows.iter().find(|r| r.agent == agent).unwrap();
        let b0 = row("b-s0");
        assert_eq!((b0.survived_reference, b0.survived_condition), (10, 2));
        assert_eq!((b0.only_reference, b0.only_condition), (8, 0));
        assert!((b0.p_value - 2.0 / 256.0).abs() < 1e-13);
        assert!(
            b0.reading
                .starts_with("difference detected at level 0.05 (p = 0.0078)"),
            "{}",
            b0.reading
        );
        assert!(
            b0.reading.contains("more falls under level 1"),
            "{}",
            b0.reading
        );
        let a0 = row("a-s0");
        assert_eq!(
            (a0.only_reference, a0.only_condition, a0.p_value),
            (0, 1, 1.0)
        );
        assert!(
            a0.reading
                .starts_with("no difference detected at level 0.05")
        );
        let a1 = row("a-s1");
        assert_eq!(
            (a1.only_reference, a1.only_condition, a1.p_value),
            (0, 0, 1.0)
        );
        let csv = t.comparisons_csv();
        assert_eq!(csv.lines().count(), 1 + 4 * 2 + 2 + 5);
        assert!(csv.contains("survival,\"level 1\",\"b-s0\",\"level 1\",\"none\",10,"));
        // One seed in a group: no interval, and the Markdown says so.
        let t = table(
            "ood",
            &["a-s0", "b-s0", "b-s1"],
            vec![vec![flat(1.0), flat(2.0), flat(3.0)]],
        );
        let d = &t.comparisons.groups.rows[0].diffs[0];
        assert!(d.interval.is_none());
        assert!(
            d.reading
                .starts_with("no between-algorithm interval is possible: a has one")
        );
        assert!(
            t.markdown()
                .contains("no between-algorithm interval is possible")
        );
        // Names that do not group.
        for (names, why) in [
            (["a-s0", "tiny"], "`tiny` is not named GROUP-sSEED"),
            (["a-s0", "a-s0"], "`a-s0` names two checkpoints"),
        ] {
            let t = table("ood", &names, vec![vec![flat(1.0), flat(2.0)]]);
            let g = &t.comparisons.groups;
            assert!(g.groups.is_empty() && g.rows.is_empty());
            assert!(g.note.as_deref().unwrap().contains(why), "{:?}", g.note);
        }
        // One group: its means, nothing to compare.
        let t = table("ood", &["a-s0", "a-s1"], vec![vec![flat(1.0), flat(2.0)]]);
        assert_eq!(t.comparisons.groups.rows[0].means[0].mean, 1.5);
        assert!(t.comparisons.groups.rows[0].diffs.is_empty());
        // One episode: no paired interval.
        let one = |x: f64| synthetic(&[x], &[false]);
        let t = table("ood", &["a", "b"], vec![vec![one(1.0), one(2.0)]]);
        let r = &t.comparisons.agents.rows[0];
        assert!(r.interval.is_none() && r.reading.contains("1 episode"));
        // noisy: no unperturbed run of the same agent; a table without an unperturbed row.
        let t = table("noisy", &["a", "b"], vec![vec![flat(1.0), flat(2.0)]]);
        assert!(t.comparisons.survival.rows.is_empty());
        assert!(
            t.comparisons
                .survival
                .note
                .as_deref()
                .unwrap()
                .contains("own checkpoint")
        );
        let mut t = table("ood", &["a"], vec![vec![flat(1.0)], vec![flat(2.0)]]);
        t.conditions[0].perturbation = Some((0.1, 10));
        assert!(
            t.compare_survival()
                .note
                .unwrap()
                .contains("no unperturbed row")
        );
    }
}
