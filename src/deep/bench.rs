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
//! written as CSV (one line per episode) and SVG.

use super::agent::{Agent, jeffrey, step_seed};
use super::train::{Conditions, Evaluation, evaluate_under};
use crate::error::{Error, Result};
use serde::Serialize;
use tch::{Kind, Tensor};

/// RORL's observation attacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Attack {
    #[serde(rename = "random")]
    Random,
    #[serde(rename = "action_diff")]
    ActionDiff,
    #[serde(rename = "min_Q")]
    MinQ,
}

impl Attack {
    /// RORL's name of the attack.
    pub fn name(self) -> &'static str {
        match self {
            Attack::Random => "random",
            Attack::ActionDiff => "action_diff",
            Attack::MinQ => "min_Q",
        }
    }
}

/// Random candidates per state of the zero-order attacks (RORL's 50).
pub const CANDIDATES: i64 = 50;

/// The observations the actor sees under `attack` at budget ε, for true observations `obs`
/// `[B, D]`; row i's draws come from libtorch's generator seeded with `seeds[i]`, so a row's
/// attack does not depend on which other rows are in the batch (episodes that end early do not
/// shift the others' noise). No gradient.
pub fn attacked(
    agent: &Agent,
    obs: &Tensor,
    attack: Attack,
    eps: f64,
    seeds: &[u64],
) -> Result<Tensor> {
    if !agent.cfg.norm_input {
        return Err(Error::Usage(
            "the attack's budget is ε·σ with σ the dataset's observation std, which a checkpoint \
             trained with norm_input = false does not store"
                .into(),
        ));
    }
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(Error::Usage(format!("--eps {eps}: must be finite and ≥ 0")));
    }
    let sigma = agent.q.norm.std.shallow_clone();
    let (b, d) = (obs.size()[0], obs.size()[1]);
    if seeds.len() as i64 != b {
        return Err(Error::Usage(format!(
            "attack: {} seeds for {b} observations",
            seeds.len()
        )));
    }
    Ok(tch::no_grad(|| {
        let box_noise = |n: i64| {
            let rows: Vec<Tensor> = seeds
                .iter()
                .map(|&sd| {
                    tch::manual_seed(sd as i64);
                    Tensor::rand([1, n, d], (Kind::Float, obs.device()))
                })
                .collect();
            (Tensor::cat(&rows, 0) * 2.0 - 1.0) * eps * &sigma
        };
        match attack {
            Attack::Random => obs + box_noise(1).view([b, d]),
            Attack::ActionDiff => {
                let n = CANDIDATES;
                let cand = obs.unsqueeze(1) + box_noise(n);
                let (m0, l0) = agent.pi.trunk(obs);
                let (m, l) = agent.pi.trunk(&cand.view([b * n, d]));
                let a = m.size()[1];
                let div = jeffrey(
                    &m0.unsqueeze(1),
                    &l0.unsqueeze(1),
                    &m.view([b, n, a]),
                    &l.view([b, n, a]),
                );
                gather_rows(&cand, &div.argmax(1, false))
            }
            Attack::MinQ => {
                let n = CANDIDATES + 1;
                let noise = box_noise(CANDIDATES);
                let zero = Tensor::zeros([b, 1, d], (Kind::Float, obs.device()));
                let cand = obs.unsqueeze(1) + Tensor::cat(&[zero, noise], 1);
                let act = agent.pi.deterministic(&cand.view([b * n, d]));
                let truth = obs
                    .unsqueeze(1)
                    .expand([b, n, d], false)
                    .reshape([b * n, d]);
                let q = agent
                    .q
                    .forward(&truth, &act)
                    .mean_dim(0, false, Kind::Float);
                gather_rows(&cand, &q.view([b, n]).argmin(1, false))
            }
        }
    }))
}

/// `cand[i, idx[i], :]` for each i: `[B, n, D]`, `[B]` → `[B, D]`.
fn gather_rows(cand: &Tensor, idx: &Tensor) -> Tensor {
    let (b, d) = (cand.size()[0], cand.size()[2]);
    cand.gather(1, &idx.view([b, 1, 1]).expand([b, 1, d], false), false)
        .view([b, d])
}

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
    /// `cells[row][agent]`.
    pub cells: Vec<Vec<Evaluation>>,
}

/// Runs `episodes` episodes of every agent under every condition, episode k reset with
/// `seed + k` everywhere (paired), the perturbation and attack noise of episode k seeded from
/// `seed` too.
pub fn run(
    bench: &str,
    agents: &[(String, &Agent)],
    rows: &[(String, Conditions)],
    episodes: usize,
    seed: u64,
) -> Result<BenchTable> {
    if agents.is_empty() {
        return Err(Error::Usage("give at least one checkpoint".into()));
    }
    if episodes == 0 {
        return Err(Error::Usage("--episodes must be at least 1".into()));
    }
    let env = agents[0].1.cfg.env.clone();
    if let Some((name, a)) = agents.iter().find(|(_, a)| a.cfg.env != env) {
        return Err(Error::Usage(format!(
            "{name}: trained on {}, the first checkpoint on {env}; a table compares agents of one environment",
            a.cfg.env
        )));
    }
    let mut cells = Vec::new();
    for (_, cond) in rows {
        let mut row = Vec::new();
        for (_, agent) in agents {
            row.push(evaluate_under(
                agent,
                episodes,
                |k| seed.wrapping_add(k),
                cond,
            )?);
        }
        cells.push(row);
    }
    Ok(BenchTable {
        bench: bench.into(),
        env,
        rows: rows.iter().map(|r| r.0.clone()).collect(),
        conditions: rows.iter().map(|r| r.1.clone()).collect(),
        agents: agents.iter().map(|a| a.0.clone()).collect(),
        episodes,
        seed,
        cells,
    })
}

/// Figure 2 (Section 5.2): agents trained on expert/random mixtures, one checkpoint per
/// (agent, randomness) cell, each evaluated without perturbation on the same episode seeds. Every
/// agent needs a checkpoint at every randomness given for any agent (the error names the gap).
pub fn noisy(cells: &[(String, f64, &Agent)], episodes: usize, seed: u64) -> Result<BenchTable> {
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
    let env = cells[0].2.cfg.env.clone();
    let mut out = Vec::new();
    for &r in &levels {
        let mut row = Vec::new();
        for n in &names {
            let found: Vec<&&Agent> = cells
                .iter()
                .filter(|(m, q, _)| m == n && *q == r)
                .map(|(_, _, a)| a)
                .collect();
            let agent = match found.as_slice() {
                [a] => **a,
                [] => return Err(Error::Usage(format!("{n}@{r}: no checkpoint given"))),
                _ => return Err(Error::Usage(format!("{n}@{r}: given twice"))),
            };
            if agent.cfg.env != env {
                return Err(Error::Usage(format!(
                    "{n}@{r}: trained on {}, the first checkpoint on {env}",
                    agent.cfg.env
                )));
            }
            row.push(super::train::evaluate(agent, episodes, |k| {
                seed.wrapping_add(k)
            })?);
        }
        out.push(row);
    }
    Ok(BenchTable {
        bench: "noisy".into(),
        env,
        rows: levels.iter().map(|r| format!("randomness {r}")).collect(),
        conditions: vec![Conditions::default(); levels.len()],
        agents: names,
        episodes,
        seed,
        cells: out,
    })
}

impl BenchTable {
    /// The paper's layout: one row per condition, one column per agent, mean ± std (population)
    /// of the D4RL normalised score over the episodes.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "# luc bench {} — {} ({} episodes per cell, seeds {}…{}; D4RL normalised score, mean ± std)\n\n",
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
        s
    }

    /// One line per episode: `condition,agent,episode,seed,return,length,normalized`.
    pub fn csv(&self) -> String {
        let mut s = String::from("condition,agent,episode,seed,return,length,normalized\n");
        for (label, row) in self.rows.iter().zip(&self.cells) {
            for (agent, e) in self.agents.iter().zip(row) {
                for k in 0..e.returns.len() {
                    s += &format!(
                        "\"{label}\",\"{agent}\",{k},{},{},{},{}\n",
                        self.seed.wrapping_add(k as u64),
                        e.returns[k],
                        e.lengths[k],
                        e.normalized[k]
                    );
                }
            }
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
    use crate::deep::config::{Algo, Config};
    use crate::deep::tests::torch_rng_lock as lock;
    use tch::Device;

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
        let t = run("ood", &[("a".into(), &ag), ("b".into(), &ag)], &rows, 3, 7).unwrap();
        // The same agent under the same condition and seeds gives the same episodes.
        for row in &t.cells {
            assert_eq!(row[0], row[1]);
        }
        // No condition is `evaluate` itself; the others change the episodes.
        let plain = crate::deep::train::evaluate(&ag, 3, |k| 7 + k).unwrap();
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
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("w: trained on walker2d"), "{e}");
        assert!(run("ood", &[("a".into(), &ag)], &rows, 0, 0).is_err());
    }
}
