//! [feature `deep`] One serde configuration per training run, and the presets.
//!
//! A [`Config`] says everything a run does: the networks' shapes, the optimiser, which loss terms
//! are on and with which weights, the LUC penalty's reading, the budget and the seed. It is
//! printed at the start of `luc train`, stored in every checkpoint's header and in
//! `RUN/config.json`, and `luc train --config FILE` runs exactly what a file says.
//!
//! The algorithms share one code path and differ in the terms that are switched on, so that each
//! comparison differs in one thing only (YangRui2015/RORL@c6040438b037, `lifelong_rl/trainers/q_learning/sac.py`; `theory/deep-agent.md`):
//!
//! | algo | critic loss | actor loss |
//! |---|---|---|
//! | `sac-n` | SAC-N clipped target, Σ over members | `α log π − min_j Q_j` |
//! | `rorl` | `sac-n` + Q smoothing + OOD pseudo-target with `u = std_j Q_j(ŝ,â)` | + policy smoothing |
//! | `luc` | `rorl` with the LUC penalty (Eq. 8–10) in the slot [`LucSlot`] names | as `rorl` |
//! | `pbrl` | per-member LCB target + clean-state and next-state OOD pseudo-targets (§1.6) | as `sac-n` |
//! | `bc` | none | `‖tanh(mean(s)) − a‖²` |
//!
//! Presets: [`task`] gives RORL's per-task hyperparameters (the reference's §2 tables, `benchmark`
//! and `attack`), [`Config::preset`] builds a run for an algorithm from them, and `cpu-small`
//! shrinks the networks, the samples and the budget to what a 2-core CPU can train.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The algorithm (a label that also fixes which loss family runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    SacN,
    Rorl,
    Luc,
    Pbrl,
    Bc,
}

impl Algo {
    pub fn parse(s: &str) -> Option<Algo> {
        Some(match s {
            "sac-n" => Algo::SacN,
            "rorl" => Algo::Rorl,
            "luc" => Algo::Luc,
            "pbrl" => Algo::Pbrl,
            "bc" => Algo::Bc,
            _ => return None,
        })
    }
    pub fn name(self) -> &'static str {
        match self {
            Algo::SacN => "sac-n",
            Algo::Rorl => "rorl",
            Algo::Luc => "luc",
            Algo::Pbrl => "pbrl",
            Algo::Bc => "bc",
        }
    }
}

/// Where the LUC penalty `P = (1−β)·std_j Q_j(ŝ,â) + β·γ·std_j Q_j(ŝ',â')` (Eq. 8) enters. The
/// paper leaves it open (theory/references.md §3, ambiguity 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LucSlot {
    /// The reference's best reading (the default): RORL's OOD pseudo-target
    /// `sg[Q_j(ŝ,â) − β_ood·u]` with `u = P` in place of RORL's `u = std_j Q_j(ŝ,â)`, so that
    /// Eq. 10's `(1/K) Σ_i L_LUC(f^i, π)` is RORL's OOD loss with the LUC uncertainty; `w_ood` and
    /// the `β_ood` schedule weigh it. `β = 0` is RORL exactly.
    OodTarget,
    /// The paper's "λ_LUC is the weight of the reward shaping" (App. B.4): the TD target becomes
    /// `y = r − λ_LUC·mean_k P(ŝ_k, â_k, ŝ'_k) + γ(1−d)(…)`, `P` on noisy copies of the batch;
    /// RORL's OOD loss is kept as it is. `λ_LUC = 0` is RORL exactly.
    RewardShaping,
}

/// The LUC penalty's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LucConfig {
    pub slot: LucSlot,
    /// β of Eq. 8, in [0, 1): the weight of the one-step-ahead term `γ·std_j Q_j(ŝ',â')`. The
    /// paper gives no value.
    pub beta: f64,
    /// λ_LUC (Tables 6–7: 0.1 / 0.1 / 0.05), the reward-shaping weight; used by
    /// `reward-shaping` only (in `ood-target` the OOD weights `w_ood`, `β_ood` play its part).
    pub weight: f64,
    /// The half-width ε of the perturbation box for the noisy next states `ŝ' = s' + δ'` (and, in
    /// `reward-shaping`, for `ŝ` too), in units of the dataset's observation standard deviation,
    /// drawn as RORL draws its perturbations (one set of `num_samples` vectors per batch).
    pub eps: f64,
    /// Multiply the next-state term by `(1 − d)`: a terminal row's `s'` is the next episode's
    /// first observation under `qlearning_dataset` (theory/references.md §3, ambiguity 5).
    pub mask_terminal: bool,
}

/// PBRL's settings (theory/references.md §1.6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PbrlConfig {
    /// β_in of the per-member LCB target `Q̄_j(s',a') − β_in·std_k Q̄_k(s',a')`.
    pub beta_in: f64,
    /// The clean-state OOD weight β_ood, linear from `beta_ood_start` to `beta_ood_end` over
    /// `beta_ood_steps` updates, then constant.
    pub beta_ood_start: f64,
    pub beta_ood_end: f64,
    pub beta_ood_steps: u64,
    /// The next-state OOD weight (0.1 in PBRL).
    pub beta_next: f64,
    /// Policy actions per state for the OOD terms (10 in PBRL).
    pub num_ood_actions: i64,
}

/// One training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub algo: Algo,
    /// `halfcheetah`, `hopper` or `walker2d`.
    pub env: String,
    /// The dataset kind the task hyperparameters came from (`medium`, …): a label.
    pub task: String,
    /// The preset this configuration was built from (a label).
    pub preset: String,
    pub seed: u64,
    /// Gradient steps.
    pub steps: u64,
    pub batch_size: i64,
    /// Ensemble members K.
    pub num_qs: i64,
    /// Hidden width and number of hidden layers (both networks).
    pub width: i64,
    pub hidden: usize,
    pub gamma: f64,
    /// Soft target update rate, every step.
    pub tau: f64,
    pub policy_lr: f64,
    pub q_lr: f64,
    pub alpha_lr: f64,
    /// Automatic entropy tuning (log α starts at `log_alpha_init`); off: α = exp(log_alpha_init).
    pub auto_alpha: bool,
    pub log_alpha_init: f64,
    /// Default −dim(A).
    pub target_entropy: Option<f64>,
    /// RORL's `--norm_input`: (s − μ)/(σ + 1e-6) inside the networks, and perturbations in σ units.
    pub norm_input: bool,
    /// No entropy term in the TD target (PBRL's default).
    pub deterministic_backup: bool,
    /// n, the perturbed copies of each state (RORL `num_samples`).
    pub num_samples: i64,
    /// RORL's `policy_eval_start`: for the first this many steps the actor's loss is behaviour
    /// cloning, mean[α log π(ã|s) − log π(a|s)] with a the dataset's action, in place of
    /// mean[α log π(ã|s) − min_j Q_j(s,ã)] (the smoothing term, the critic and α train as
    /// always). The reference sets 0; configurations saved without the field read 0. Two
    /// differences from the reference: luc clones for exactly this many updates, where RORL's
    /// counter is raised before its check and so clones for one fewer; and the reference's
    /// `get_log_probs` skips `norm_input`'s normalisation, where luc's likelihood runs through
    /// the same normalised actor as every other pass.
    #[serde(default)]
    pub policy_eval_start: u64,
    /// LayerNorm (no learned scale or shift, ε 1e-5) on every hidden pre-activation of both
    /// critic ensembles, before the ReLU. Not in the reference (false there and in every
    /// preset); configurations saved without the field read false. It adds no parameters, so
    /// checkpoints keep their layout.
    #[serde(default)]
    pub critic_layer_norm: bool,
    /// ε_P, β_P: policy smoothing (Jeffrey's divergence, max over samples).
    pub policy_smooth_eps: f64,
    pub policy_smooth_reg: f64,
    /// ε_Q, β_Q, τ: Q smoothing.
    pub q_smooth_eps: f64,
    pub q_smooth_reg: f64,
    pub q_smooth_tau: f64,
    /// ε_ood, w_ood, β_ood0 → β_min by `q_ood_uncertainty_decay` per step.
    pub q_ood_eps: f64,
    pub q_ood_reg: f64,
    pub q_ood_uncertainty_reg: f64,
    pub q_ood_uncertainty_reg_min: f64,
    pub q_ood_uncertainty_decay: f64,
    /// The LUC penalty (algo `luc` only).
    pub luc: Option<LucConfig>,
    /// PBRL's terms (algo `pbrl` only).
    pub pbrl: Option<PbrlConfig>,
    /// Evaluate every this many steps (0: only at the end), with this many episodes.
    pub eval_every: u64,
    pub eval_episodes: usize,
    /// Checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
    /// Write a metrics line every this many steps.
    pub log_every: u64,
}

/// RORL's per-task hyperparameters (theory/references.md §2): n, ε_P, β_P, ε_Q, β_Q, τ, ε_ood, w_ood,
/// β_ood0, β_min, decay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Task {
    pub n: i64,
    pub eps_p: f64,
    pub beta_p: f64,
    pub eps_q: f64,
    pub beta_q: f64,
    pub tau: f64,
    pub eps_ood: f64,
    pub w_ood: f64,
    pub beta_ood0: f64,
    pub beta_min: f64,
    pub decay: f64,
}

/// RORL's table for `env`-`kind` (`benchmark`) or the attack table (`attack`, three tasks only);
/// `None` where the reference has no row.
pub fn task(env: &str, kind: &str, attack: bool) -> Option<Task> {
    #[allow(clippy::type_complexity)]
    let row: (i64, f64, f64, f64, f64, f64, f64, f64, f64, f64) = match (attack, env, kind) {
        (false, "halfcheetah", "random") => (20, 0.001, 0.1, 0.001, 1e-4, 0.0, 0.0, 0.0, 0.0, 0.0),
        (false, "halfcheetah", "medium" | "medium-expert" | "medium-replay") => {
            (10, 0.001, 0.1, 0.001, 1e-4, 0.0, 0.0, 0.0, 0.0, 0.0)
        }
        (false, "halfcheetah", "expert") => (10, 0.005, 0.1, 0.005, 1e-4, 0.0, 0.0, 0.0, 0.0, 0.0),
        (false, "hopper", "random") => (20, 0.005, 0.1, 0.005, 1e-4, 0.01, 0.5, 1.0, 0.5, 1e-6),
        (false, "hopper", "medium") => (20, 0.005, 0.1, 0.005, 1e-4, 0.01, 0.5, 2.0, 0.1, 1e-6),
        (false, "hopper", "medium-expert") => {
            (20, 0.005, 0.1, 0.005, 1e-4, 0.01, 0.5, 3.0, 1.0, 1e-6)
        }
        (false, "hopper", "medium-replay") => {
            (20, 0.005, 0.1, 0.005, 1e-4, 0.01, 0.5, 0.1, 0.0, 1e-6)
        }
        (false, "hopper", "expert") => (20, 0.005, 0.1, 0.005, 1e-4, 0.01, 0.5, 4.0, 1.0, 1e-6),
        (false, "walker2d", "random") => (20, 0.005, 1.0, 0.005, 1e-4, 0.01, 0.5, 5.0, 0.5, 1e-5),
        (false, "walker2d", "medium") => (20, 0.01, 1.0, 0.01, 1e-4, 0.01, 0.1, 1.0, 0.1, 5e-7),
        (false, "walker2d", "medium-expert" | "medium-replay") => {
            (20, 0.01, 1.0, 0.01, 1e-4, 0.01, 0.1, 0.1, 0.1, 0.0)
        }
        (false, "walker2d", "expert") => (20, 0.005, 1.0, 0.005, 1e-4, 0.01, 0.5, 1.0, 0.5, 1e-6),
        (true, "halfcheetah", "medium") => (20, 0.05, 1.0, 0.03, 1e-4, 0.0, 0.0, 0.0, 0.0, 0.0),
        (true, "walker2d", "medium") => (20, 0.07, 0.5, 0.03, 1e-4, 0.03, 0.5, 1.0, 0.1, 1e-6),
        (true, "hopper", "medium") => (20, 0.005, 0.1, 0.005, 1e-4, 0.02, 0.5, 2.0, 0.1, 1e-6),
        _ => return None,
    };
    let (n, eps_p, beta_p, eps_q, beta_q, eps_ood, w_ood, beta_ood0, beta_min, decay) = row;
    Some(Task {
        n,
        eps_p,
        beta_p,
        eps_q,
        beta_q,
        tau: 0.2,
        eps_ood,
        w_ood,
        beta_ood0,
        beta_min,
        decay,
    })
}

/// λ_LUC of the paper's Tables 6 (standard) and 7 (attack).
pub fn luc_weight(env: &str, attack: bool) -> f64 {
    match (env, attack) {
        ("walker2d", false) => 0.05,
        _ => 0.1,
    }
}

/// The presets `luc train --preset` accepts.
pub const PRESETS: [&str; 3] = ["benchmark", "attack", "cpu-small"];

/// Dataset kinds with a task row.
pub const TASKS: [&str; 5] = [
    "random",
    "medium",
    "medium-replay",
    "expert",
    "medium-expert",
];

/// The task row of `--dataset` (a kind, or a file whose name contains one), longest match first;
/// `kind` overrides it.
pub fn dataset_kind(dataset: &str, kind: Option<&str>) -> Result<String> {
    if let Some(k) = kind {
        return Ok(k.to_string());
    }
    if TASKS.contains(&dataset) {
        return Ok(dataset.to_string());
    }
    let stem = std::path::Path::new(dataset)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("");
    let mut found: Vec<&str> = TASKS.iter().copied().filter(|t| stem.contains(t)).collect();
    found.sort_by_key(|t| std::cmp::Reverse(t.len()));
    found.first().map(|t| t.to_string()).ok_or_else(|| {
        Error::Usage(format!(
            "--dataset {dataset}: say which task row of the hyperparameter tables it is with \
             --kind ({})",
            TASKS.join(", ")
        ))
    })
}

/// `--dataset`: a file, or a kind meaning `datasets/ENV-KIND.hdf5`.
pub fn resolve_dataset(env: &str, dataset: &str) -> Result<std::path::PathBuf> {
    let p = std::path::PathBuf::from(dataset);
    if p.exists() {
        return Ok(p);
    }
    if TASKS.contains(&dataset) {
        let f = std::path::PathBuf::from(format!("datasets/{env}-{dataset}.hdf5"));
        if !f.exists() {
            return Err(Error::Usage(format!(
                "--dataset {dataset}: {} does not exist; make it with `luc dataset collect --env \
                 {env} --kind {dataset} -o {}`",
                f.display(),
                f.display()
            )));
        }
        return Ok(f);
    }
    Err(Error::Usage(format!(
        "--dataset {dataset}: no such file (nor a dataset kind: {})",
        TASKS.join(", ")
    )))
}

impl Config {
    /// The run directory of `luc train` without `--out`: `runs/ENV-KIND-ALGO-PRESET-sSEED`.
    pub fn default_run_dir(&self) -> std::path::PathBuf {
        std::path::PathBuf::from(format!(
            "runs/{}-{}-{}-{}-s{}",
            self.env,
            self.task,
            self.algo.name(),
            self.preset,
            self.seed
        ))
    }

    /// The configuration of `algo` on `env`-`kind` under `preset`:
    /// * `benchmark`: the reference's full setting (K = 10, 3 × 256, batch 256, 3M steps, RORL's
    ///   per-task table, λ_LUC from Table 6);
    /// * `attack`: the same with RORL's attack table and Table 7 (hopper, walker2d, halfcheetah
    ///   medium only);
    /// * `cpu-small`: the benchmark's task row with networks, samples and budget cut to what
    ///   a 2-core CPU trains in minutes (K = 5, 2 × 128, batch 256, n = 4, 20,000 steps);
    ///   RORL and LUC get the OOD loss on every task (w_ood 0.5) with a constant β_ood = 10.
    ///
    /// LUC's slot is `ood-target` except on halfcheetah, where RORL has no OOD loss (w_ood = 0,
    /// so the default slot would be RORL itself): there the preset uses `reward-shaping`.
    pub fn preset(algo: Algo, env: &str, kind: &str, preset: &str, seed: u64) -> Result<Config> {
        if crate::data::dims(env).is_none() {
            return Err(Error::Usage(format!(
                "--env {env}: expected halfcheetah, hopper or walker2d"
            )));
        }
        if !PRESETS.contains(&preset) {
            return Err(Error::Usage(format!(
                "--preset {preset}: expected one of {}",
                PRESETS.join(", ")
            )));
        }
        let attack = preset == "attack";
        let t = task(env, kind, attack).ok_or_else(|| {
            Error::Usage(if attack {
                format!(
                    "--preset attack: RORL's attack table has only halfcheetah, hopper and \
                     walker2d medium, not {env}-{kind}"
                )
            } else {
                format!(
                    "--dataset kind {kind}: expected one of {}",
                    TASKS.join(", ")
                )
            })
        })?;
        let mut c = Config {
            algo,
            env: env.into(),
            task: kind.into(),
            preset: preset.into(),
            seed,
            steps: 3_000_000,
            batch_size: 256,
            num_qs: 10,
            width: 256,
            hidden: 3,
            gamma: 0.99,
            tau: 5e-3,
            policy_lr: 3e-4,
            q_lr: 3e-4,
            alpha_lr: 3e-4,
            auto_alpha: true,
            log_alpha_init: 0.0,
            target_entropy: None,
            norm_input: true,
            deterministic_backup: false,
            policy_eval_start: 0,
            critic_layer_norm: false,
            num_samples: t.n,
            policy_smooth_eps: t.eps_p,
            policy_smooth_reg: t.beta_p,
            q_smooth_eps: t.eps_q,
            q_smooth_reg: t.beta_q,
            q_smooth_tau: t.tau,
            q_ood_eps: t.eps_ood,
            q_ood_reg: t.w_ood,
            q_ood_uncertainty_reg: t.beta_ood0,
            q_ood_uncertainty_reg_min: t.beta_min,
            q_ood_uncertainty_decay: t.decay,
            luc: None,
            pbrl: None,
            eval_every: 10_000,
            eval_episodes: 10,
            checkpoint_every: 100_000,
            log_every: 1000,
        };
        match algo {
            Algo::Rorl => {}
            Algo::Luc => {
                let ood = t.w_ood > 0.0;
                c.luc = Some(LucConfig {
                    slot: if ood {
                        LucSlot::OodTarget
                    } else {
                        LucSlot::RewardShaping
                    },
                    beta: 0.5,
                    weight: luc_weight(env, attack),
                    eps: if ood { t.eps_ood } else { t.eps_q },
                    mask_terminal: true,
                });
            }
            Algo::SacN | Algo::Pbrl | Algo::Bc => {
                c.policy_smooth_reg = 0.0;
                c.q_smooth_reg = 0.0;
                c.q_ood_reg = 0.0;
                c.q_ood_uncertainty_reg = 0.0;
                c.q_ood_uncertainty_reg_min = 0.0;
                c.q_ood_uncertainty_decay = 0.0;
                c.policy_smooth_eps = 0.0;
                c.q_smooth_eps = 0.0;
                c.q_ood_eps = 0.0;
            }
        }
        if algo == Algo::Pbrl {
            // PBRL's own settings (§1.6): lr 1e-4 for the actor and α, deterministic backup, no
            // input normalisation, 1M steps, β_ood 5 → 1 over 50k (expert: 2 constant).
            let expert = kind == "expert";
            c.policy_lr = 1e-4;
            c.alpha_lr = 1e-4;
            c.deterministic_backup = true;
            c.norm_input = false;
            c.steps = 1_000_000;
            c.pbrl = Some(PbrlConfig {
                beta_in: 0.01,
                beta_ood_start: if expert { 2.0 } else { 5.0 },
                beta_ood_end: if expert { 2.0 } else { 1.0 },
                beta_ood_steps: 50_000,
                beta_next: 0.1,
                num_ood_actions: 10,
            });
        }
        if preset == "cpu-small" {
            c.num_qs = 5;
            c.width = 128;
            c.hidden = 2;
            c.num_samples = c.num_samples.min(4);
            if let Some(p) = c.pbrl.as_mut() {
                p.num_ood_actions = 4;
                p.beta_ood_steps = 5_000;
            }
            c.steps = 20_000;
            c.eval_every = 5_000;
            c.eval_episodes = 5;
            c.checkpoint_every = 5_000;
            c.log_every = 500;
            // RORL and LUC: the OOD loss on every task, weight 0.5 (ε_ood the task's, or
            // hopper's 0.01 where the table has none), with a constant β_ood = 10. Five 2 × 128
            // critics disagree far less than the reference's ten 3 × 256 ones, and at the
            // table's weights neither task learned in 20k updates: hopper's RORL (β_ood 2,
            // decaying per step) scored 1.8 and so did an independent PyTorch implementation
            // of the same run (scripts/torch_peer.py), halfcheetah's (no OOD loss, only the
            // ensemble minimum) −1.1 with Q several times what the rewards support. With
            // β_ood = 10 they scored 17.8 and 23.9 (seed 0). (Scaling the reference's β_ood
            // decay to the budget, tried first, took hopper's β_ood to its 0.1 floor by update
            // 12.7k, and the critic diverged: mean Q on the data 600 → 4·10⁵ by 37.5k.)
            if matches!(algo, Algo::Rorl | Algo::Luc) {
                c.q_ood_reg = 0.5;
                if c.q_ood_eps == 0.0 {
                    c.q_ood_eps = 0.01;
                }
                c.q_ood_uncertainty_reg = 10.0;
                c.q_ood_uncertainty_reg_min = 10.0;
                c.q_ood_uncertainty_decay = 0.0;
                if let Some(l) = c.luc.as_mut() {
                    l.slot = LucSlot::OodTarget;
                    l.eps = c.q_ood_eps;
                }
            }
        }
        c.validate("preset")?;
        Ok(c)
    }

    /// −dim(A) unless set.
    pub fn target_entropy(&self, act_dim: i64) -> f64 {
        self.target_entropy.unwrap_or(-(act_dim as f64))
    }

    /// Checks every field's range and that the terms switched on fit the algorithm; `file` names
    /// the source in the error.
    pub fn validate(&self, file: &str) -> Result<()> {
        let bad = |field: &str, msg: String| Err(Error::invalid(file, field, msg));
        if crate::data::dims(&self.env).is_none() {
            return bad(
                "env",
                format!("{}: expected halfcheetah, hopper or walker2d", self.env),
            );
        }
        for (name, v) in [
            ("batch_size", self.batch_size),
            ("num_qs", self.num_qs),
            ("width", self.width),
            ("num_samples", self.num_samples),
        ] {
            if v < 1 {
                return bad(name, format!("{v}: must be at least 1"));
            }
        }
        if self.num_qs < 2 && self.algo != Algo::Bc {
            return bad(
                "num_qs",
                "an ensemble needs at least 2 members (its std divides by K − 1)".into(),
            );
        }
        if self.hidden < 1 {
            return bad("hidden", "must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return bad("gamma", format!("{}: must be in [0, 1)", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad("tau", format!("{}: must be in [0, 1]", self.tau));
        }
        for (name, v) in [
            ("policy_lr", self.policy_lr),
            ("q_lr", self.q_lr),
            ("alpha_lr", self.alpha_lr),
            ("policy_smooth_eps", self.policy_smooth_eps),
            ("policy_smooth_reg", self.policy_smooth_reg),
            ("q_smooth_eps", self.q_smooth_eps),
            ("q_smooth_reg", self.q_smooth_reg),
            ("q_ood_eps", self.q_ood_eps),
            ("q_ood_reg", self.q_ood_reg),
            ("q_ood_uncertainty_reg", self.q_ood_uncertainty_reg),
            ("q_ood_uncertainty_reg_min", self.q_ood_uncertainty_reg_min),
            ("q_ood_uncertainty_decay", self.q_ood_uncertainty_decay),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("{v}: must be finite and ≥ 0"));
            }
        }
        if !(0.0..=1.0).contains(&self.q_smooth_tau) {
            return bad(
                "q_smooth_tau",
                format!("{}: must be in [0, 1]", self.q_smooth_tau),
            );
        }
        if !self.log_alpha_init.is_finite() {
            return bad("log_alpha_init", "must be finite".into());
        }
        if self.log_every == 0 || self.checkpoint_every == 0 {
            return bad(
                if self.log_every == 0 {
                    "log_every"
                } else {
                    "checkpoint_every"
                },
                "must be at least 1".into(),
            );
        }
        if !self.checkpoint_every.is_multiple_of(self.log_every) {
            return bad(
                "checkpoint_every",
                format!(
                    "{} is not a multiple of log_every = {} (a resumed run must start a fresh \
                     metrics window)",
                    self.checkpoint_every, self.log_every
                ),
            );
        }
        let smoothing_or_ood = self.policy_smooth_reg > 0.0
            || self.q_smooth_reg > 0.0
            || (self.q_ood_reg > 0.0 && self.q_ood_uncertainty_reg > 0.0);
        match (self.algo, &self.luc, &self.pbrl) {
            (Algo::Luc, None, _) => return bad("luc", "algo luc needs a `luc` section".into()),
            (a, Some(_), _) if a != Algo::Luc => {
                return bad(
                    "luc",
                    format!("only algo luc takes a `luc` section, not {}", a.name()),
                );
            }
            (Algo::Pbrl, _, None) => return bad("pbrl", "algo pbrl needs a `pbrl` section".into()),
            (a, _, Some(_)) if a != Algo::Pbrl => {
                return bad(
                    "pbrl",
                    format!("only algo pbrl takes a `pbrl` section, not {}", a.name()),
                );
            }
            (Algo::SacN | Algo::Pbrl | Algo::Bc, _, _) if smoothing_or_ood => {
                return bad(
                    "policy_smooth_reg",
                    format!(
                        "algo {} has no smoothing or RORL OOD terms: set policy_smooth_reg, \
                         q_smooth_reg and q_ood_reg to 0 (or use rorl)",
                        self.algo.name()
                    ),
                );
            }
            _ => {}
        }
        if self.algo == Algo::Bc && self.policy_eval_start > 0 {
            return bad(
                "policy_eval_start",
                "algo bc is behaviour cloning throughout: the warm-up is for an actor that \
                 follows a critic (set 0)"
                    .into(),
            );
        }
        if self.algo == Algo::Bc && self.critic_layer_norm {
            return bad(
                "critic_layer_norm",
                "algo bc trains no critic (set false)".into(),
            );
        }
        if let Some(l) = &self.luc {
            if !(0.0..1.0).contains(&l.beta) {
                return bad("luc.beta", format!("{}: must be in [0, 1)", l.beta));
            }
            for (name, v) in [("luc.weight", l.weight), ("luc.eps", l.eps)] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(name, format!("{v}: must be finite and ≥ 0"));
                }
            }
            if l.slot == LucSlot::OodTarget && l.beta > 0.0 && self.q_ood_reg == 0.0 {
                return bad(
                    "luc.slot",
                    "ood-target with q_ood_reg = 0 has no OOD loss to put the penalty in (use \
                     reward-shaping, or set q_ood_reg)"
                        .into(),
                );
            }
        }
        if let Some(p) = &self.pbrl {
            for (name, v) in [
                ("pbrl.beta_in", p.beta_in),
                ("pbrl.beta_ood_start", p.beta_ood_start),
                ("pbrl.beta_ood_end", p.beta_ood_end),
                ("pbrl.beta_next", p.beta_next),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(name, format!("{v}: must be finite and ≥ 0"));
                }
            }
            if p.num_ood_actions < 1 {
                return bad("pbrl.num_ood_actions", "must be at least 1".into());
            }
        }
        Ok(())
    }

    /// Reads and validates a configuration file (JSON), naming the field at fault.
    pub fn read(path: &std::path::Path) -> Result<Config> {
        let file = path.display().to_string();
        let text = crate::io::read_to_string_bounded(path)?;
        let c = Config::from_json(&text, &file)?;
        Ok(c)
    }

    /// Parses and validates a configuration (JSON text), `file` naming it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Config> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let c: Config = serde_path_to_error::deserialize(de).map_err(|e| Error::Parse {
            file: file.to_string(),
            path: e.path().to_string(),
            msg: e.inner().to_string(),
        })?;
        c.validate(file)?;
        Ok(c)
    }

    /// The β_ood weight at gradient step `t` (0-based): RORL's linear per-step decay to its
    /// floor, or PBRL's linear schedule.
    pub fn beta_ood(&self, t: u64) -> f64 {
        if let Some(p) = &self.pbrl {
            if t >= p.beta_ood_steps || p.beta_ood_steps == 0 {
                return p.beta_ood_end;
            }
            let f = t as f64 / p.beta_ood_steps as f64;
            return p.beta_ood_start + f * (p.beta_ood_end - p.beta_ood_start);
        }
        (self.q_ood_uncertainty_reg - self.q_ood_uncertainty_decay * t as f64)
            .max(self.q_ood_uncertainty_reg_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_follow_the_reference_tables() {
        let c = Config::preset(Algo::Rorl, "hopper", "medium", "benchmark", 0).unwrap();
        assert_eq!((c.num_samples, c.q_ood_reg), (20, 0.5));
        assert_eq!(c.beta_ood(0), 2.0);
        assert!((c.beta_ood(1_000_000) - 1.0).abs() < 1e-12);
        assert_eq!(c.beta_ood(2_500_000), 0.1);
        let l = Config::preset(Algo::Luc, "hopper", "medium", "benchmark", 0).unwrap();
        assert_eq!(l.luc.as_ref().unwrap().slot, LucSlot::OodTarget);
        // LUC differs from RORL in the luc section only.
        assert_eq!(
            Config {
                algo: Algo::Rorl,
                luc: None,
                ..l.clone()
            },
            c
        );
        let h = Config::preset(Algo::Luc, "halfcheetah", "medium", "benchmark", 0).unwrap();
        assert_eq!(h.luc.unwrap().slot, LucSlot::RewardShaping);
        let w = Config::preset(Algo::Luc, "walker2d", "medium", "benchmark", 0).unwrap();
        assert_eq!(w.luc.unwrap().weight, 0.05);
        let s = Config::preset(Algo::SacN, "walker2d", "medium", "cpu-small", 0).unwrap();
        assert_eq!((s.policy_smooth_reg, s.q_ood_reg), (0.0, 0.0));
        // cpu-small: the OOD loss everywhere with a constant β_ood = 10, LUC in its slot.
        for env in ["halfcheetah", "hopper", "walker2d"] {
            let r = Config::preset(Algo::Rorl, env, "medium", "cpu-small", 0).unwrap();
            assert_eq!(
                (r.q_ood_reg, r.beta_ood(0), r.beta_ood(20_000)),
                (0.5, 10.0, 10.0)
            );
            assert!(r.q_ood_eps > 0.0);
            let l = Config::preset(Algo::Luc, env, "medium", "cpu-small", 0).unwrap();
            assert_eq!(l.luc.as_ref().unwrap().slot, LucSlot::OodTarget);
            assert_eq!(
                Config {
                    algo: Algo::Rorl,
                    luc: None,
                    ..l
                },
                r
            );
        }
        // RORL's behaviour-cloning warm-up and the critics' LayerNorm are off in every
        // preset, as in the reference.
        for algo in [Algo::SacN, Algo::Rorl, Algo::Luc, Algo::Pbrl, Algo::Bc] {
            for preset in ["benchmark", "cpu-small"] {
                let c = Config::preset(algo, "hopper", "medium", preset, 0).unwrap();
                assert_eq!(c.policy_eval_start, 0, "{algo:?} {preset}");
                assert!(!c.critic_layer_norm, "{algo:?} {preset}");
            }
        }
        assert!(Config::preset(Algo::Rorl, "hopper", "expert", "attack", 0).is_err());
        assert!(Config::preset(Algo::Rorl, "ant", "medium", "benchmark", 0).is_err());
    }

    #[test]
    fn configs_round_trip_and_bad_fields_are_named() {
        let c = Config::preset(Algo::Pbrl, "hopper", "medium", "cpu-small", 3).unwrap();
        let text = serde_json::to_string_pretty(&c).unwrap();
        assert_eq!(Config::from_json(&text, "c.json").unwrap(), c);
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["gamma"] = 1.0.into();
        let e = Config::from_json(&v.to_string(), "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.json") && e.contains("gamma"), "{e}");
        v["gamma"] = 0.99.into();
        v["pbrl"]["beta_in"] = "x".into();
        let e = Config::from_json(&v.to_string(), "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("pbrl.beta_in"), "{e}");
        v["pbrl"] = serde_json::Value::Null;
        let e = Config::from_json(&v.to_string(), "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs a `pbrl` section"), "{e}");
        // A configuration saved before `policy_eval_start` and `critic_layer_norm` existed
        // reads them as 0 (no warm-up) and false.
        let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
        old.as_object_mut().unwrap().remove("policy_eval_start");
        old.as_object_mut().unwrap().remove("critic_layer_norm");
        let read = Config::from_json(&old.to_string(), "old.json").unwrap();
        assert_eq!(read.policy_eval_start, 0);
        assert!(!read.critic_layer_norm);
        assert_eq!(
            Config {
                policy_eval_start: c.policy_eval_start,
                critic_layer_norm: c.critic_layer_norm,
                ..read
            },
            c
        );
        let mut bc = Config::preset(Algo::Bc, "hopper", "medium", "cpu-small", 3).unwrap();
        bc.policy_eval_start = 10;
        let e = bc.validate("bc.json").unwrap_err().to_string();
        assert!(
            e.contains("bc.json") && e.contains("policy_eval_start"),
            "{e}"
        );
        bc.policy_eval_start = 0;
        bc.critic_layer_norm = true;
        let e = bc.validate("bc.json").unwrap_err().to_string();
        assert!(
            e.contains("bc.json") && e.contains("critic_layer_norm"),
            "{e}"
        );
        let mut r = Config::preset(Algo::SacN, "hopper", "medium", "cpu-small", 3).unwrap();
        r.q_smooth_reg = 1.0;
        assert!(
            r.validate("x")
                .unwrap_err()
                .to_string()
                .contains("no smoothing")
        );
    }
}
