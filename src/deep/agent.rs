//! [feature `deep`] The offline agent: one update step of SAC-N, RORL, LUC, PBRL or behaviour
//! cloning on the networks of [`super::nets`], as the reference codes it
//! (YangRui2015/RORL@c6040438b037, `lifelong_rl/trainers/q_learning/sac.py`, `train_from_torch`;
//! its quirks are reproduced item by item, see [`Agent::update`] and `theory/deep-agent.md`).
//!
//! The optimiser is Adam written out here (PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8, the
//! bias-corrected update `p ← p − lr/(1−β₁ᵗ) · m / (√v/√(1−β₂ᵗ) + ε)`), because its state must be
//! saved in a checkpoint and restored for `--resume` to continue a run bit for bit, which
//! `tch::nn::Optimizer` does not expose. All randomness of update `t` is drawn from libtorch's
//! generator reseeded with `(seed, t)` ([`step_seed`]), so that a resumed run draws what the
//! uninterrupted one drew. That generator is global to the process: two agents updating at once in
//! one process would interleave their draws (the CLI trains one agent per process).

use super::config::{Algo, Config, LucSlot, PbrlConfig};
use super::nets::{EnsembleCritic, PolicySample, TanhGaussianPolicy};
use super::policy::{PolicyCritic, PolicySpec};
use crate::error::{Error, Result};
use serde::Serialize;
use tch::nn::{self, Init};
use tch::{Device, Kind, Tensor};

/// Adam with PyTorch's update rule, its moments kept per parameter.
#[derive(Debug)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Steps taken.
    pub t: i64,
    pub m: Vec<Tensor>,
    pub v: Vec<Tensor>,
}

impl Adam {
    pub fn new(params: &[Tensor], lr: f64) -> Adam {
        let zeros = || params.iter().map(|p| p.zeros_like()).collect();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: zeros(),
            v: zeros(),
        }
    }

    /// One step on `params` with `grads` (an undefined gradient leaves its parameter alone).
    pub fn step(&mut self, params: &[Tensor], grads: &[Tensor]) {
        self.t += 1;
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        tch::no_grad(|| {
            for (((p, g), m), v) in params
                .iter()
                .zip(grads)
                .zip(self.m.iter_mut())
                .zip(self.v.iter_mut())
            {
                if !g.defined() {
                    continue;
                }
                // In place, two temporaries: m ← lerp(m, g, 1−β₁), v ← lerp(v, g², 1−β₂),
                // p ← p + m / d with d = −(√v/√(1−β₂ᵗ) + ε)·(1−β₁ᵗ)/lr.
                let _ = m.lerp_(g, 1.0 - self.beta1);
                let _ = v.lerp_(&g.square(), 1.0 - self.beta2);
                let mut d = v.sqrt();
                let _ = d.g_div_scalar_(bc2.sqrt());
                let _ = d.g_add_scalar_(self.eps);
                let _ = d.g_div_scalar_(-self.lr / bc1);
                let mut p = p.shallow_clone();
                let _ = p.addcdiv_(m, &d);
            }
        });
    }
}

/// A minibatch on the agent's device: `obs` `[B, D]`, `act` `[B, A]`, `rew` `[B]`, `next_obs`
/// `[B, D]`, `done` `[B]` (1.0 for terminal rows).
#[derive(Debug)]
pub struct Batch {
    pub obs: Tensor,
    pub act: Tensor,
    pub rew: Tensor,
    pub next_obs: Tensor,
    pub done: Tensor,
}

/// What one update measured (means over the batch); a term that is off is 0.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Losses {
    /// The update's 0-based index.
    pub step: u64,
    pub q_loss: f64,
    pub td: f64,
    pub q_smooth: f64,
    pub ood: f64,
    pub policy_loss: f64,
    pub policy_smooth: f64,
    pub alpha: f64,
    pub alpha_loss: f64,
    /// Mean Q_j(s, a) on the batch.
    pub q_data: f64,
    /// Mean OOD uncertainty u (RORL's std_j Q_j(ŝ,â), or LUC's penalty P).
    pub ood_u: f64,
    /// Mean std_j Q_j(ŝ',â') of LUC's next-state term.
    pub luc_next_u: f64,
    /// Mean LUC penalty P (Eq. 8) on the noisy rows (in `ood-target` it is also `ood_u`).
    pub luc_p: f64,
    /// β_ood at this step.
    pub beta_ood: f64,
}

impl Losses {
    /// The loss names and values that must be finite.
    fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("q_loss", self.q_loss),
            ("td", self.td),
            ("q_smooth", self.q_smooth),
            ("ood", self.ood),
            ("policy_loss", self.policy_loss),
            ("policy_smooth", self.policy_smooth),
            ("alpha_loss", self.alpha_loss),
            ("alpha", self.alpha),
            ("q_data", self.q_data),
        ]
    }
}

/// The seed of update `t` of a run seeded `seed` (splitmix64 of the pair).
pub fn step_seed(seed: u64, t: u64) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(t)
        .wrapping_add(0x632B_E59B_D9B4_E019);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Jeffrey's divergence KL(p‖q) + KL(q‖p) between diagonal Gaussians (means, log stds), summed
/// over the last dimension. Per dimension it is (r − 1)²/(2r) + Δ²/2·(1/σp² + 1/σq²) with
/// r = σp²/σq², i.e. 2·sinh²(log σp − log σq) + …: the value of the sum of two
/// `kl_divergence(Normal, Normal)`, without their cancellation at p ≈ q.
pub(crate) fn jeffrey(mp: &Tensor, lp: &Tensor, mq: &Tensor, lq: &Tensor) -> Tensor {
    let d2 = (mp - mq).square();
    ((lp - lq).sinh().square() * 2.0 + d2 * ((lp * -2.0).exp() + (lq * -2.0).exp()) * 0.5)
        .sum_dim_intlist(-1, false, Kind::Float)
}

/// RORL's asymmetric square ρ_τ(Δ) = (1−τ)·max(Δ,0)² + τ·min(Δ,0)².
fn rho(delta: &Tensor, tau: f64) -> Tensor {
    delta.relu().square() * (1.0 - tau) + (-delta).relu().square() * tau
}

/// For per-state values `per` `[B, n]`: the row (into the state-major `[B·n]` layout) of each
/// state's maximum (the first one on a tie, as RORL's argmax-and-gather takes it), and the state
/// of each row.
fn max_rows(per: &Tensor) -> (Tensor, Tensor) {
    let (b, n) = (per.size()[0], per.size()[1]);
    let owner = Tensor::arange(b, (Kind::Int64, per.device()));
    let rows = per.argmax(1, false) + &owner * n;
    (rows, owner)
}

/// The critic's loss and its terms, as `update` reads them.
struct CriticLoss {
    /// L_Q, the sum the critic step differentiates.
    loss: Tensor,
    td: Tensor,
    q_smooth: Option<Tensor>,
    ood: Option<Tensor>,
    /// Q_j(s, a) on the batch, `[K, B]`.
    q_sa: Tensor,
}

/// The agent: online and target ensembles, actor, temperature and their optimisers.
pub struct Agent {
    pub cfg: Config,
    pub obs_dim: i64,
    pub act_dim: i64,
    pub device: Device,
    pub vs: nn::VarStore,
    pub q: EnsembleCritic,
    pub q_target: EnsembleCritic,
    pub pi: TanhGaussianPolicy,
    pub log_alpha: Tensor,
    q_params: Vec<Tensor>,
    q_target_params: Vec<Tensor>,
    pi_params: Vec<Tensor>,
    pub opt_q: Adam,
    pub opt_pi: Adam,
    pub opt_alpha: Adam,
    /// Updates done.
    pub step: u64,
    /// The perturbation unit per observation dimension: the dataset's σ with `norm_input`, else 1.
    noise_unit: Tensor,
    /// What `PolicyCritic::spec` reports of it (from `cfg` and the dimensions).
    pub(super) spec: PolicySpec,
}

impl Agent {
    /// A fresh agent; `stats` are the dataset's observation mean and population std (used when
    /// `cfg.norm_input`). The online ensemble, the target ensemble and the actor are initialised
    /// in that order from libtorch's generator seeded with `cfg.seed`; the target ensemble is an
    /// independent initialisation, not a copy (theory/references.md §8, item 1).
    pub fn new(
        cfg: Config,
        obs_dim: usize,
        act_dim: usize,
        stats: (&[f64], &[f64]),
        device: Device,
    ) -> Result<Agent> {
        cfg.validate("config")?;
        if stats.0.len() != obs_dim || stats.1.len() != obs_dim {
            return Err(Error::Usage(format!(
                "observation statistics have {} and {} entries for {obs_dim} dimensions",
                stats.0.len(),
                stats.1.len()
            )));
        }
        let (d, a) = (obs_dim as i64, act_dim as i64);
        tch::manual_seed(cfg.seed as i64);
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let norm = cfg.norm_input.then_some(stats);
        let k = cfg.num_qs;
        // PBRL's critics are rlkit FlattenMlps: hidden bound 1/sqrt(out); RORL's: 1/sqrt(in).
        let pbrl = cfg.pbrl.is_some();
        let bound = |inp: i64, out: i64| 1.0 / (if pbrl { out } else { inp } as f64).sqrt();
        let critic = |name: &str| {
            let mut c = EnsembleCritic::with_hidden_bound(
                &(&root / name),
                k,
                d,
                a,
                cfg.width,
                cfg.hidden,
                norm,
                bound,
            );
            c.layer_norm = cfg.critic_layer_norm;
            c
        };
        let q = critic("q");
        let q_target = critic("q_target");
        let pi = TanhGaussianPolicy::new(&(&root / "pi"), d, a, cfg.width, cfg.hidden, norm);
        let log_alpha = root.var("log_alpha", &[], Init::Const(cfg.log_alpha_init));
        let q_params = q.params();
        let q_target_params = q_target.params();
        for p in &q_target_params {
            let _ = p.shallow_clone().set_requires_grad(false);
        }
        let pi_params = pi.params();
        // The normalisation buffer itself, so that a loaded checkpoint's σ is used.
        let noise_unit = if cfg.norm_input {
            q.norm.std.shallow_clone()
        } else {
            Tensor::ones([d], (Kind::Float, device))
        };
        let spec = PolicySpec {
            env: cfg.env.clone(),
            gamma: cfg.gamma,
            obs_dim,
            act_dim,
            num_qs: cfg.num_qs.max(0) as usize,
            device,
        };
        Ok(Agent {
            opt_q: Adam::new(&q_params, cfg.q_lr),
            opt_pi: Adam::new(&pi_params, cfg.policy_lr),
            opt_alpha: Adam::new(std::slice::from_ref(&log_alpha), cfg.alpha_lr),
            cfg,
            obs_dim: d,
            act_dim: a,
            device,
            vs,
            q,
            q_target,
            pi,
            log_alpha,
            q_params,
            q_target_params,
            pi_params,
            step: 0,
            noise_unit,
            spec,
        })
    }

    /// RORL's `_get_noised_obs`: one set of `n` vectors `δ_k = 2ε·σ ⊙ (U[0,1)^D − 0.5)` shared by
    /// every state of the batch (theory/references.md §8, item 2), `ŝ_ik = s_i + δ_k`, state-major `[B·n, D]`.
    fn noised(&self, x: &Tensor, eps: f64) -> Tensor {
        let n = self.cfg.num_samples;
        let (b, d) = (x.size()[0], x.size()[1]);
        let u = Tensor::rand([n, d], (Kind::Float, self.device));
        let delta = (u - 0.5) * (2.0 * eps) * &self.noise_unit;
        (x.unsqueeze(1) + delta.unsqueeze(0)).reshape([b * n, d])
    }

    /// `x` `[B, …]` repeated `n` times per row, state-major `[B·n, …]`.
    fn repeat_rows(x: &Tensor, n: i64) -> Tensor {
        x.repeat_interleave_self_int(n, 0, None)
    }

    /// The LUC penalty of Eq. 8 on noisy copies, `(1−β)·u + β·γ·(1−d)·std_j Q_j(ŝ',â')`
    /// (the mask only with `mask_terminal`), `u` the current-state std already computed on
    /// `[B·n]` rows; returns the penalty and the mean next-state std. No gradient.
    fn luc_penalty(&self, u: &Tensor, b: &Batch) -> (Tensor, f64) {
        let l = self.cfg.luc.as_ref().expect("luc section");
        tch::no_grad(|| {
            let sn = self.noised(&b.next_obs, l.eps);
            let an = self.pi.sample(&sn).action;
            let un = self.q.forward(&sn, &an).std_dim(0, true, false);
            let mean_un = un.mean(Kind::Float).double_value(&[]);
            let un = if l.mask_terminal {
                un * (Self::repeat_rows(&b.done, self.cfg.num_samples) * -1.0 + 1.0)
            } else {
                un
            };
            (u * (1.0 - l.beta) + un * (l.beta * self.cfg.gamma), mean_un)
        })
    }

    /// One gradient step on `b` (RORL's `train_from_torch`, theory/references.md §1.3; "item N" below are the
    /// quirks of its §8), in this order:
    /// 1. actor forward on s (reparameterised); α = exp(log α) *before* this step's α update
    ///    (item 7);
    /// 2. L_π = mean[α log π(ã|s) − min_j Q_j(s,ã)] + β_P·L_Psmooth (for the first
    ///    `policy_eval_start` steps −log π(a|s) of the batch's action in place of the minimum),
    ///    the smoothing term the max
    ///    over the n perturbed states of Jeffrey's divergence between the pre-tanh Gaussians,
    ///    gradients through both branches (items 3–4);
    /// 3. y = r + γ(1−d)(min_j Q̄_j(s',a') − α log π(a'|s')), a' ~ π(·|s') sampled, detached (PBRL:
    ///    per member `Q̄_j − β_in·std_k Q̄_k`; LUC `reward-shaping`: `− λ_LUC·mean_k P`);
    /// 4. L_TD = Σ_j mean_i (Q_j(s_i,a_i) − y_i)² (summed over members, item 6);
    /// 5. L_Qsmooth = mean_i max_k mean_j ρ_τ(Q_j(ŝ_ik,a_i) − Q_j(s_i,a_i)), Q(s,a) not detached;
    /// 6. L_OOD = mean (Q_j(ŝ,â) − sg[Q_j(ŝ,â) − β_ood·u])², â ~ π(·|ŝ) without gradient, u the
    ///    unbiased std over members (item 5), or LUC's penalty in the `ood-target` slot;
    ///    β_ood decays per step (item 8);
    /// 7. L_Q = L_TD + β_Q·L_Qsmooth + w_ood·L_OOD;
    /// 8. α step, actor step, critic step (each from the pre-step parameters; the actor loss's
    ///    gradient into Q is never formed), then the soft target update.
    ///
    /// PBRL runs in PBRL's own order instead: α step (its updated value used), critic step, then
    /// the actor's loss on the updated critic and the actor step.
    ///
    /// A loss that is not finite stops the step before any parameter changes (for PBRL: before
    /// the step of the loss at fault), naming the loss and the step.
    // `x = x + y` on purpose: tch's `+=` is an in-place add, which would write through the shallow
    // clones into the tensors the metrics read and into the autograd graph.
    #[allow(clippy::assign_op_pattern)]
    pub fn update(&mut self, b: &Batch) -> Result<Losses> {
        let t = self.step;
        tch::manual_seed(step_seed(self.cfg.seed, t) as i64);
        let mut out = Losses {
            step: t,
            ..Default::default()
        };
        if self.cfg.algo == Algo::Bc {
            return self.bc_step(b, out);
        }
        // PBRL's own order (pevi.py): α first, and the updated α used; then the critic; then the
        // actor's loss, built on the updated critic. The others follow RORL's (see above).
        let pbrl_order = self.cfg.pbrl.is_some();
        let ps = self.pi.sample(&b.obs);
        let alpha_loss = self.alpha_loss(&ps);
        if pbrl_order && let Some(al) = &alpha_loss {
            self.check(&Losses {
                step: t,
                alpha_loss: al.double_value(&[]),
                ..Default::default()
            })?;
            self.step_alpha(al);
        }
        let alpha = self.log_alpha.exp().detach();
        let actor = (!pbrl_order).then(|| self.actor_objective(b, &ps, &alpha, t));
        let y = self.td_target(b, &alpha, &mut out);
        let critic = self.critic_loss(b, &y, &mut out);
        self.read_losses(
            &mut out,
            &critic,
            actor.as_ref(),
            alpha_loss.as_ref(),
            &alpha,
        )?;
        if !pbrl_order && let Some(al) = &alpha_loss {
            self.step_alpha(al);
        }
        if let Some((pl, _)) = &actor {
            let g = Tensor::run_backward(&[pl], &self.pi_params, false, false);
            self.opt_pi.step(&self.pi_params, &g);
        }
        let g = Tensor::run_backward(&[&critic.loss], &self.q_params, false, false);
        self.opt_q.step(&self.q_params, &g);
        if pbrl_order {
            let pl = self.actor_loss(b, &ps, &alpha, t);
            out.policy_loss = pl.double_value(&[]);
            self.check(&out)?;
            let g = Tensor::run_backward(&[&pl], &self.pi_params, false, false);
            self.opt_pi.step(&self.pi_params, &g);
        }
        self.soft_update_targets();
        self.step += 1;
        Ok(out)
    }

    /// Behaviour cloning's step: mean ‖π_det(s) − a‖² and the actor step.
    fn bc_step(&mut self, b: &Batch, mut out: Losses) -> Result<Losses> {
        let loss = (self.pi.deterministic(&b.obs) - &b.act)
            .square()
            .mean(Kind::Float);
        out.policy_loss = loss.double_value(&[]);
        self.check(&out)?;
        let g = Tensor::run_backward(&[&loss], &self.pi_params, false, false);
        self.opt_pi.step(&self.pi_params, &g);
        self.step += 1;
        Ok(out)
    }

    /// SAC's temperature loss −mean[log α (log π(ã|s) + H̄)], when α is learned.
    fn alpha_loss(&self, ps: &PolicySample) -> Option<Tensor> {
        let c = &self.cfg;
        c.auto_alpha.then(|| {
            -(&self.log_alpha * (ps.log_prob.detach() + c.target_entropy(self.act_dim)))
                .mean(Kind::Float)
        })
    }

    /// The α step on `alpha_loss`.
    fn step_alpha(&mut self, alpha_loss: &Tensor) {
        let g = Tensor::run_backward(
            &[alpha_loss],
            std::slice::from_ref(&self.log_alpha),
            false,
            false,
        );
        self.opt_alpha
            .step(std::slice::from_ref(&self.log_alpha), &g);
    }

    /// The actor's whole loss, L_π + β_P·L_Psmooth (step 2), with the smoothing term's value.
    fn actor_objective(
        &self,
        b: &Batch,
        ps: &PolicySample,
        alpha: &Tensor,
        t: u64,
    ) -> (Tensor, Option<Tensor>) {
        let pl = self.actor_loss(b, ps, alpha, t);
        match self.policy_smoothing(b, ps) {
            Some((l, value)) => (pl + l * self.cfg.policy_smooth_reg, Some(value)),
            None => (pl, None),
        }
    }

    /// RORL's policy smoothing: the max over the n perturbed states of Jeffrey's divergence
    /// between the pre-tanh Gaussians at s and at ŝ, with its value; none when it is off.
    fn policy_smoothing(&self, b: &Batch, ps: &PolicySample) -> Option<(Tensor, Tensor)> {
        let c = &self.cfg;
        if !(c.policy_smooth_reg > 0.0 && c.policy_smooth_eps > 0.0) {
            return None;
        }
        let (n, bsz, a) = (c.num_samples, b.obs.size()[0], self.act_dim);
        // The max over the n perturbed states is found without gradient, and only the
        // maximising rows are run again with gradient: the reference's argmax-and-gather sends
        // no gradient to the others, so this is its gradient at 1/n of the backward's cost.
        let sh = self.noised(&b.obs, c.policy_smooth_eps);
        let per = tch::no_grad(|| {
            let (mh, lh) = self.pi.trunk(&sh);
            jeffrey(
                &ps.mean.detach().unsqueeze(1),
                &ps.log_std.detach().unsqueeze(1),
                &mh.view([bsz, n, a]),
                &lh.view([bsz, n, a]),
            )
        });
        let value = per.amax(1, false).mean(Kind::Float);
        let (rows, owner) = max_rows(&per);
        let (mh, lh) = self.pi.trunk(&sh.index_select(0, &rows));
        let l = jeffrey(
            &ps.mean.index_select(0, &owner),
            &ps.log_std.index_select(0, &owner),
            &mh,
            &lh,
        )
        .mean(Kind::Float);
        Some((l, value))
    }

    /// The TD target y (step 3), detached: `[K, B]` for PBRL's per-member target, `[1, B]`
    /// otherwise; LUC's `reward-shaping` penalty is subtracted here (recorded in `out`).
    // `x = x - y` on purpose, as in `update`.
    #[allow(clippy::assign_op_pattern)]
    fn td_target(&self, b: &Batch, alpha: &Tensor, out: &mut Losses) -> Tensor {
        let c = &self.cfg;
        let (n, bsz) = (c.num_samples, b.obs.size()[0]);
        tch::no_grad(|| {
            let nx = self.pi.sample(&b.next_obs);
            let qt = self.q_target.forward(&b.next_obs, &nx.action);
            let not_done = &b.done * -1.0 + 1.0;
            let entropy = |v: Tensor| {
                if c.deterministic_backup {
                    v
                } else {
                    v - alpha * &nx.log_prob
                }
            };
            let mut y = match &c.pbrl {
                Some(p) => {
                    let lcb = &qt - qt.std_dim(0, true, true) * p.beta_in;
                    (entropy(lcb) * c.gamma * &not_done + &b.rew).shallow_clone()
                }
                None => (entropy(qt.amin(0, false)) * c.gamma * &not_done + &b.rew).unsqueeze(0),
            };
            if let Some(l) = &c.luc
                && l.slot == LucSlot::RewardShaping
                && l.weight > 0.0
            {
                let sh = self.noised(&b.obs, l.eps);
                let ah = self.pi.sample(&sh).action;
                let u = self.q.forward(&sh, &ah).std_dim(0, true, false);
                let (p, m) = self.luc_penalty(&u, b);
                out.luc_next_u = m;
                out.luc_p = p.mean(Kind::Float).double_value(&[]);
                y = y - p
                    .view([bsz, n])
                    .mean_dim(1, false, Kind::Float)
                    .unsqueeze(0)
                    * l.weight;
            }
            y
        })
    }

    /// The critic's loss L_Q = L_TD + β_Q·L_Qsmooth + w_ood·L_OOD (steps 4–7) against the target
    /// `y`, with its terms. Q smoothing's maximising rows (found without gradient, as for policy
    /// smoothing) and RORL's OOD rows go through the critic with gradient in one forward pass.
    // `x = x + y` on purpose, as in `update`.
    #[allow(clippy::assign_op_pattern)]
    fn critic_loss(&self, b: &Batch, y: &Tensor, out: &mut Losses) -> CriticLoss {
        let c = &self.cfg;
        let q_sa = self.q.forward(&b.obs, &b.act);
        let td = (&q_sa - y)
            .square()
            .mean_dim(1, false, Kind::Float)
            .sum(Kind::Float);
        let mut loss = td.shallow_clone();
        let smooth = self.q_smoothing_rows(b, &q_sa);
        let beta_ood = c.beta_ood(self.step);
        out.beta_ood = beta_ood;
        let mut ood = None;
        let mut ood_rows = None;
        if let Some(p) = &c.pbrl {
            let l = self.pbrl_ood_loss(b, p, beta_ood);
            loss = loss + &l;
            ood = Some(l);
        } else if c.q_ood_reg > 0.0 && beta_ood > 0.0 {
            let so = self.noised(&b.obs, c.q_ood_eps);
            let ao = tch::no_grad(|| self.pi.sample(&so).action);
            ood_rows = Some((so, ao));
        }
        let (q_sel, q_ood) = self.forward_rows(
            smooth.as_ref().map(|(_, s, a, _)| (s, a)),
            ood_rows.as_ref().map(|(s, a)| (s, a)),
        );
        let q_smooth = smooth.as_ref().map(|(value, ..)| value.shallow_clone());
        if let (Some(qs), Some((_, _, _, owner))) = (q_sel, &smooth) {
            // mean over members, then over the batch's maximising rows: mean_i max_k mean_j ρ.
            let l = rho(&(qs - q_sa.index_select(1, owner)), c.q_smooth_tau).mean(Kind::Float);
            loss = loss + l * c.q_smooth_reg;
        }
        if let Some(qo) = q_ood {
            let l = self.rorl_ood_loss(b, &qo, beta_ood, out);
            loss = loss + &l * c.q_ood_reg;
            ood = Some(l);
        }
        CriticLoss {
            loss,
            td,
            q_smooth,
            ood,
            q_sa,
        }
    }

    /// Q smoothing's perturbed rows: the value of L_Qsmooth, and the maximising ŝ, a and their
    /// owners in the batch; none when it is off.
    fn q_smoothing_rows(
        &self,
        b: &Batch,
        q_sa: &Tensor,
    ) -> Option<(Tensor, Tensor, Tensor, Tensor)> {
        let c = &self.cfg;
        if !(c.q_smooth_reg > 0.0 && c.q_smooth_eps > 0.0) {
            return None;
        }
        let (n, bsz) = (c.num_samples, b.obs.size()[0]);
        let sh = self.noised(&b.obs, c.q_smooth_eps);
        let ar = Self::repeat_rows(&b.act, n);
        let q0 = q_sa.detach();
        let per = tch::no_grad(|| {
            let qh = self.q.forward(&sh, &ar).view([c.num_qs, bsz, n]);
            rho(&(qh - q0.unsqueeze(2)), c.q_smooth_tau).mean_dim(0, false, Kind::Float)
        });
        let value = per.amax(1, false).mean(Kind::Float);
        let (rows, owner) = max_rows(&per);
        Some((
            value,
            sh.index_select(0, &rows),
            ar.index_select(0, &rows),
            owner,
        ))
    }

    /// The critic at Q smoothing's rows and at the OOD rows, in one forward pass when both are
    /// there.
    fn forward_rows(
        &self,
        smooth: Option<(&Tensor, &Tensor)>,
        ood: Option<(&Tensor, &Tensor)>,
    ) -> (Option<Tensor>, Option<Tensor>) {
        match (smooth, ood) {
            (Some((s1, a1)), Some((s2, a2))) => {
                let m = s1.size()[0];
                let all = self
                    .q
                    .forward(&Tensor::cat(&[s1, s2], 0), &Tensor::cat(&[a1, a2], 0));
                let total = all.size()[1];
                (Some(all.narrow(1, 0, m)), Some(all.narrow(1, m, total - m)))
            }
            (Some((s1, a1)), None) => (Some(self.q.forward(s1, a1)), None),
            (None, Some((s2, a2))) => (None, Some(self.q.forward(s2, a2))),
            (None, None) => (None, None),
        }
    }

    /// PBRL's OOD pseudo-targets at the states the actions were drawn for (§1.6): one mean over
    /// the concatenated clean-state and next-state rows, as PBRL's `qf_criterion(cat([curr,
    /// next]), …)`: half the sum of the two means.
    fn pbrl_ood_loss(&self, b: &Batch, p: &PbrlConfig, beta_ood: f64) -> Tensor {
        let m = p.num_ood_actions;
        let term = |s: &Tensor, beta: f64| {
            let sr = Self::repeat_rows(s, m);
            let ar = tch::no_grad(|| self.pi.sample(&sr).action);
            let qo = self.q.forward(&sr, &ar);
            let target = tch::no_grad(|| (&qo - qo.std_dim(0, true, true) * beta).clamp_min(0.0));
            (qo - target)
                .square()
                .mean_dim(1, false, Kind::Float)
                .sum(Kind::Float)
        };
        (term(&b.obs, beta_ood) + term(&b.next_obs, p.beta_next)) * 0.5
    }

    /// RORL's OOD loss at the critic's values `qo` of the OOD rows: mean (Q_j − sg[Q_j −
    /// β_ood·u])², u the members' unbiased std, or LUC's penalty in the `ood-target` slot
    /// (recorded in `out`).
    fn rorl_ood_loss(&self, b: &Batch, qo: &Tensor, beta_ood: f64, out: &mut Losses) -> Tensor {
        let mut u = qo.detach().std_dim(0, true, false);
        if let Some(l) = &self.cfg.luc
            && l.slot == LucSlot::OodTarget
            && l.beta > 0.0
        {
            let (p, m) = self.luc_penalty(&u, b);
            u = p;
            out.luc_next_u = m;
            out.luc_p = u.mean(Kind::Float).double_value(&[]);
        }
        out.ood_u = u.mean(Kind::Float).double_value(&[]);
        let target = (qo - &u * beta_ood).detach();
        (qo - target).square().mean(Kind::Float)
    }

    /// Every loss value in one transfer into `out`, checked before any parameter changes.
    fn read_losses(
        &self,
        out: &mut Losses,
        critic: &CriticLoss,
        actor: Option<&(Tensor, Option<Tensor>)>,
        alpha_loss: Option<&Tensor>,
        alpha: &Tensor,
    ) -> Result<()> {
        let zero = Tensor::zeros([], (Kind::Float, self.device));
        let pick = |x: Option<&Tensor>| x.map_or(zero.shallow_clone(), |t| t.detach());
        let vals = Vec::<f64>::try_from(
            Tensor::stack(
                &[
                    critic.loss.detach(),
                    critic.td.detach(),
                    pick(critic.q_smooth.as_ref()),
                    pick(critic.ood.as_ref()),
                    pick(actor.map(|(pl, _)| pl)),
                    pick(actor.and_then(|(_, smooth)| smooth.as_ref())),
                    pick(alpha_loss),
                    alpha.shallow_clone(),
                    critic.q_sa.detach().mean(Kind::Float),
                ],
                0,
            )
            .to_kind(Kind::Double)
            .to_device(Device::Cpu),
        )
        .map_err(|e| Error::Unsupported(format!("reading the losses: {e}")))?;
        out.q_loss = vals[0];
        out.td = vals[1];
        out.q_smooth = vals[2];
        out.ood = vals[3];
        out.policy_loss = vals[4];
        out.policy_smooth = vals[5];
        out.alpha_loss = vals[6];
        out.alpha = vals[7];
        out.q_data = vals[8];
        self.check(out)
    }

    /// The soft target update Q̄ ← (1 − τ)Q̄ + τQ.
    fn soft_update_targets(&mut self) {
        let tau = self.cfg.tau;
        tch::no_grad(|| {
            for (tp, p) in self.q_target_params.iter().zip(&self.q_params) {
                let mut tp = tp.shallow_clone();
                let _ = tp.g_mul_scalar_(1.0 - tau);
                let _ = tp.g_add_(&(p * tau));
            }
        });
    }

    /// The actor's loss before smoothing: mean[α log π(ã|s) − min_j Q_j(s,ã)], or during RORL's
    /// behaviour-cloning warm-up (step `t` below `policy_eval_start`) mean[α log π(ã|s) −
    /// log π(a|s)] with a the batch's action (RORL's `train_from_torch`).
    fn actor_loss(&self, b: &Batch, ps: &PolicySample, alpha: &Tensor, t: u64) -> Tensor {
        let fit = if t < self.cfg.policy_eval_start {
            self.pi.log_prob_of(&b.obs, &b.act)
        } else {
            self.q.forward(&b.obs, &ps.action).amin(0, false)
        };
        (alpha * &ps.log_prob - fit).mean(Kind::Float)
    }

    fn check(&self, l: &Losses) -> Result<()> {
        for (name, v) in l.named() {
            if !v.is_finite() {
                return Err(Error::Unsupported(format!(
                    "step {}: the loss `{name}` is {v}; the run stops here (its last checkpoint \
                     is intact)",
                    l.step
                )));
            }
        }
        Ok(())
    }

    /// The evaluation actions `tanh(mean(s))` for `obs` `[B, D]` (no gradient).
    pub fn act(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| self.pi.deterministic(obs))
    }

    /// Every tensor of the agent by name: the networks' variables (`q.*`, `q_target.*`, `pi.*`,
    /// `log_alpha`, the normalisation buffers) and the optimisers' moments (`opt.{q,pi,alpha}.{m,v}.i`).
    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        for (name, opt) in [
            ("q", &self.opt_q),
            ("pi", &self.opt_pi),
            ("alpha", &self.opt_alpha),
        ] {
            for (i, (m, s)) in opt.m.iter().zip(&opt.v).enumerate() {
                v.push((format!("opt.{name}.m.{i}"), m.shallow_clone()));
                v.push((format!("opt.{name}.v.{i}"), s.shallow_clone()));
            }
        }
        v
    }

    /// Copies saved tensors into the agent (see [`copy_named`]).
    pub fn load_tensors(&mut self, saved: &[(String, Tensor)], file: &str) -> Result<()> {
        copy_named(&self.named_tensors(), saved, file)
    }
}

/// Copies `saved` into `mine` by name: every tensor of `mine` must be in `saved` with its shape,
/// and `saved` may hold nothing else; `file` names the source in errors.
pub fn copy_named(mine: &[(String, Tensor)], saved: &[(String, Tensor)], file: &str) -> Result<()> {
    let map: std::collections::HashMap<&str, &Tensor> =
        saved.iter().map(|(n, t)| (n.as_str(), t)).collect();
    for (name, t) in mine {
        let s = map
            .get(name.as_str())
            .ok_or_else(|| Error::invalid(file, name.clone(), "missing"))?;
        if s.size() != t.size() {
            return Err(Error::invalid(
                file,
                name.clone(),
                format!(
                    "shape {:?} in the file, {:?} in this configuration",
                    s.size(),
                    t.size()
                ),
            ));
        }
        tch::no_grad(|| t.shallow_clone().copy_(s));
    }
    let known: std::collections::HashSet<&str> = mine.iter().map(|(n, _)| n.as_str()).collect();
    if let Some((extra, _)) = saved.iter().find(|(n, _)| !known.contains(n.as_str())) {
        return Err(Error::invalid(
            file,
            extra.clone(),
            "not a tensor of this configuration",
        ));
    }
    Ok(())
}

/// The agent as the certificate, `luc eval` and `luc bench` read it.
impl PolicyCritic for Agent {
    fn spec(&self) -> &PolicySpec {
        &self.spec
    }
    fn pi_params(&self, obs: &Tensor) -> Result<(Tensor, Tensor)> {
        Ok(self.pi.trunk(obs))
    }
    fn q_all(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        Ok(self.q.forward(obs, act))
    }
    fn obs_std(&self) -> Option<Tensor> {
        self.cfg.norm_input.then(|| self.q.norm.std.shallow_clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::deep::tests::torch_rng_lock as lock;

    fn small(algo: Algo) -> Config {
        let mut c = Config::preset(algo, "hopper", "medium", "cpu-small", 7).unwrap();
        c.num_qs = 3;
        c.width = 16;
        c.num_samples = 3;
        c.batch_size = 8;
        c
    }

    fn batch(seed: i64, d: i64, a: i64, b: i64) -> Batch {
        tch::manual_seed(seed);
        let f = (Kind::Float, Device::Cpu);
        let done = Tensor::from_slice(&[0f32, 0., 1., 0., 0., 0., 0., 1.]).narrow(0, 0, b);
        Batch {
            obs: Tensor::randn([b, d], f),
            act: Tensor::rand([b, a], f) * 1.8 - 0.9,
            rew: Tensor::randn([b], f),
            next_obs: Tensor::randn([b, d], f),
            done,
        }
    }

    fn agent(c: Config) -> Agent {
        let (m, s) = (vec![0.1; 11], vec![1.5; 11]);
        Agent::new(c, 11, 3, (&m, &s), Device::Cpu).unwrap()
    }

    fn train(c: Config, steps: u64) -> (Agent, Vec<Losses>) {
        let mut ag = agent(c);
        let mut ls = Vec::new();
        for t in 0..steps {
            let b = batch(100 + t as i64, 11, 3, 8);
            ls.push(ag.update(&b).unwrap());
        }
        (ag, ls)
    }

    /// Whether the two agents' tensors whose names `keep` accepts are equal (names and values).
    fn same_tensors(a: &Agent, b: &Agent, keep: impl Fn(&str) -> bool) -> bool {
        a.named_tensors()
            .iter()
            .zip(b.named_tensors())
            .filter(|((n, _), _)| keep(n))
            .all(|((n1, x), (n2, y))| n1 == &n2 && x.equal(&y))
    }

    fn same_params(a: &Agent, b: &Agent) -> bool {
        same_tensors(a, b, |_| true)
    }

    /// Trains `c` for `steps` with its critic's weights scaled by `scale` at the start.
    fn train_scaled_critic(c: Config, steps: u64, scale: f64) -> Agent {
        let mut ag = agent(c);
        tch::no_grad(|| {
            for (n, t) in ag.named_tensors() {
                // The weights only: the normalisation buffers also scale the perturbations.
                if n.starts_with("q.") && !n.contains("norm") {
                    let _ = t.shallow_clone().g_mul_scalar_(scale);
                }
            }
        });
        for t in 0..steps {
            ag.update(&batch(100 + t as i64, 11, 3, 8)).unwrap();
        }
        ag
    }

    fn same_actor(a: &Agent, b: &Agent) -> bool {
        same_tensors(a, b, |n| n.starts_with("pi.") || n.starts_with("opt.pi"))
    }

    #[test]
    fn the_warm_up_fits_the_actor_to_the_data_without_the_critic() {
        let _g = lock();
        // During RORL's `policy_eval_start` the actor's loss has no critic in it: a different
        // critic leaves the actor as it is. After it, and without it, the critic steers the actor.
        // Exactly `policy_eval_start` updates clone: the third is the last, the fourth follows
        // the critic. Both update orders (RORL's and PBRL's).
        for algo in [Algo::Rorl, Algo::Pbrl] {
            let mut warm = small(algo);
            warm.policy_eval_start = 3;
            let a = train_scaled_critic(warm.clone(), 3, 1.0);
            let b = train_scaled_critic(warm.clone(), 3, 1.5);
            assert!(same_actor(&a, &b), "{algo:?}");
            let a = train_scaled_critic(warm.clone(), 4, 1.0);
            let b = train_scaled_critic(warm, 4, 1.5);
            assert!(!same_actor(&a, &b), "{algo:?}");
            let a = train_scaled_critic(small(algo), 3, 1.0);
            let b = train_scaled_critic(small(algo), 3, 1.5);
            assert!(!same_actor(&a, &b), "{algo:?}");
        }
        // The warm-up raises the likelihood of the batch's actions.
        let mut c = small(Algo::Rorl);
        c.policy_eval_start = 200;
        let mut ag = agent(c);
        let b = batch(5, 11, 3, 8);
        let ll = |ag: &Agent| {
            tch::no_grad(|| ag.pi.log_prob_of(&b.obs, &b.act).mean(Kind::Float)).double_value(&[])
        };
        let first = ll(&ag);
        for _ in 0..150 {
            ag.update(&b).unwrap();
        }
        let last = ll(&ag);
        assert!(last > first + 0.5, "{first} → {last}");
    }

    #[test]
    fn critic_layer_norm_reaches_both_critics_and_changes_the_update() {
        let _g = lock();
        let mut c = small(Algo::Rorl);
        c.critic_layer_norm = true;
        let (ln, ls) = train(c, 6);
        assert!(ln.q.layer_norm && ln.q_target.layer_norm);
        assert!(
            ls.iter()
                .all(|l| l.q_loss.is_finite() && l.policy_loss.is_finite()),
            "{ls:?}"
        );
        // The same seed and batches, the same tensors at the start: only the critics' forward
        // pass differs, and after six updates the critics and the actor differ with it.
        let (plain, _) = train(small(Algo::Rorl), 6);
        assert!(!plain.q.layer_norm);
        assert_eq!(ln.named_tensors().len(), plain.named_tensors().len());
        assert!(!same_tensors(&ln, &plain, |n| n.starts_with("q.")));
        assert!(!same_actor(&ln, &plain));
    }

    #[test]
    fn luc_with_its_term_off_is_rorl_exactly() {
        let _g = lock();
        let (rorl, lr) = train(small(Algo::Rorl), 6);
        assert!(
            lr.iter().all(|l| l.ood > 0.0 && l.policy_smooth > 0.0),
            "{lr:?}"
        );
        for slot in [LucSlot::OodTarget, LucSlot::RewardShaping] {
            let mut c = small(Algo::Luc);
            let l = c.luc.as_mut().unwrap();
            l.slot = slot;
            // Off: β = 0 in the OOD slot, λ_LUC = 0 in the reward-shaping slot.
            match slot {
                LucSlot::OodTarget => l.beta = 0.0,
                LucSlot::RewardShaping => l.weight = 0.0,
            }
            let (off, lo) = train(c.clone(), 6);
            assert!(same_params(&rorl, &off), "{slot:?} off differs from RORL");
            assert_eq!(lo, lr);
            // On, it changes the run.
            let l = c.luc.as_mut().unwrap();
            (l.beta, l.weight) = (0.5, 0.1);
            let (on, lon) = train(c, 6);
            assert!(!same_params(&rorl, &on), "{slot:?} on equals RORL");
            assert!(lon.iter().all(|l| l.luc_next_u > 0.0));
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_run_and_another_seed_another() {
        let _g = lock();
        let (a, _) = train(small(Algo::Luc), 3);
        let (b, _) = train(small(Algo::Luc), 3);
        assert!(same_params(&a, &b));
        let mut c = small(Algo::Luc);
        c.seed = 8;
        let (d, _) = train(c, 3);
        assert!(!same_params(&a, &d));
    }

    /// The first step's losses against the formulas computed here from the same draws.
    #[test]
    fn first_step_losses_match_the_formulas() {
        let _g = lock();
        let mut c = small(Algo::SacN);
        c.auto_alpha = true;
        let mut ag = agent(c.clone());
        let b = batch(5, 11, 3, 8);
        // Recompute with the generator in the state update() will put it in.
        tch::manual_seed(step_seed(c.seed, 0) as i64);
        let ps = ag.pi.sample(&b.obs);
        let q_pi = ag.q.forward(&b.obs, &ps.action).amin(0, false);
        let pl = (ps.log_prob.shallow_clone() - q_pi)
            .mean(Kind::Float)
            .double_value(&[]);
        let nx = ag.pi.sample(&b.next_obs);
        let qt = ag.q_target.forward(&b.next_obs, &nx.action).amin(0, false);
        let y = &b.rew + (qt - &nx.log_prob) * 0.99 * (&b.done * -1.0 + 1.0);
        let qsa = ag.q.forward(&b.obs, &b.act);
        let mut td = 0.0;
        for j in 0..c.num_qs {
            td += (qsa.get(j) - &y)
                .square()
                .mean(Kind::Float)
                .double_value(&[]);
        }
        let l = ag.update(&b).unwrap();
        assert!(
            (l.policy_loss - pl).abs() < 1e-4,
            "{} vs {pl}",
            l.policy_loss
        );
        assert!(
            (l.td - td).abs() < 1e-4 * td.abs().max(1.0),
            "{} vs {td}",
            l.td
        );
        // log α = 0 at the start, so the α loss is 0.
        assert_eq!(l.alpha_loss, 0.0);
        assert_eq!(l.alpha, 1.0);
        // After one α step with lr 3e-4, log α moved by ±lr (Adam's first step is sign·lr).
        let la = ag.log_alpha.double_value(&[]);
        assert!((la.abs() - 3e-4).abs() < 1e-6, "{la}");
    }

    #[test]
    fn max_rows_takes_the_first_maximum_of_each_state() {
        let per = Tensor::from_slice(&[1f32, 1., 0., 0., 2., 1.]).view([2, 3]);
        let (rows, owner) = max_rows(&per);
        assert_eq!(Vec::<i64>::try_from(rows).unwrap(), vec![0, 4]);
        assert_eq!(Vec::<i64>::try_from(owner).unwrap(), vec![0, 1]);
    }

    /// The smoothing losses' gradients (max rows re-run with gradient) equal the reference's
    /// (every perturbed row through autograd, then the max; no ties with continuous noise).
    #[test]
    fn smoothing_gradients_equal_the_full_backward() {
        let _g = lock();
        let ag = agent(small(Algo::Rorl));
        let b = batch(11, 11, 3, 8);
        let n = ag.cfg.num_samples;
        let (bsz, a) = (8, 3);
        let grads = |l: &Tensor, ps: &[Tensor]| Tensor::run_backward(&[l], ps, false, false);
        // Equal up to float rounding, relative to the largest gradient entry.
        let close = |x: &[Tensor], y: &[Tensor]| {
            let s = y
                .iter()
                .map(|v| v.abs().max().double_value(&[]))
                .fold(0.0, f64::max);
            assert!(s > 0.0);
            for (u, v) in x.iter().zip(y) {
                let d = (u - v).abs().max().double_value(&[]);
                assert!(d <= 1e-4 * s, "{d} vs scale {s}");
            }
        };
        // Q smoothing.
        let sh = ag.noised(&b.obs, 0.3);
        let ar = Agent::repeat_rows(&b.act, n);
        let q_sa = ag.q.forward(&b.obs, &b.act);
        let full = rho(
            &(ag.q.forward(&sh, &ar).view([ag.cfg.num_qs, bsz, n]) - q_sa.unsqueeze(2)),
            0.2,
        )
        .mean_dim(0, false, Kind::Float)
        .amax(1, false)
        .mean(Kind::Float);
        let per = tch::no_grad(|| {
            rho(
                &(ag.q.forward(&sh, &ar).view([ag.cfg.num_qs, bsz, n])
                    - q_sa.detach().unsqueeze(2)),
                0.2,
            )
            .mean_dim(0, false, Kind::Float)
        });
        let (rows, owner) = max_rows(&per);
        let q_sa2 = ag.q.forward(&b.obs, &b.act);
        let qs =
            ag.q.forward(&sh.index_select(0, &rows), &ar.index_select(0, &rows));
        let mine = rho(&(qs - q_sa2.index_select(1, &owner)), 0.2).mean(Kind::Float);
        assert!((full.double_value(&[]) - mine.double_value(&[])).abs() < 1e-6);
        close(&grads(&mine, &ag.q_params), &grads(&full, &ag.q_params));
        // Policy smoothing.
        let sh = ag.noised(&b.obs, 0.3);
        let (m0, l0) = ag.pi.trunk(&b.obs);
        let (mh, lh) = ag.pi.trunk(&sh);
        let full = jeffrey(
            &m0.unsqueeze(1),
            &l0.unsqueeze(1),
            &mh.view([bsz, n, a]),
            &lh.view([bsz, n, a]),
        )
        .amax(1, false)
        .mean(Kind::Float);
        let per = tch::no_grad(|| {
            jeffrey(
                &m0.detach().unsqueeze(1),
                &l0.detach().unsqueeze(1),
                &mh.detach().view([bsz, n, a]),
                &lh.detach().view([bsz, n, a]),
            )
        });
        let (rows, owner) = max_rows(&per);
        let (m1, l1) = ag.pi.trunk(&b.obs);
        let (ms, ls) = ag.pi.trunk(&sh.index_select(0, &rows));
        let mine = jeffrey(
            &m1.index_select(0, &owner),
            &l1.index_select(0, &owner),
            &ms,
            &ls,
        )
        .mean(Kind::Float);
        assert!(full.double_value(&[]) > 0.0);
        close(&grads(&mine, &ag.pi_params), &grads(&full, &ag.pi_params));
    }

    #[test]
    fn adam_matches_pytorch_on_a_quadratic() {
        // torch.optim.Adam([p], lr=0.1) on f(p) = p², p0 = 1, three steps: PyTorch 2.11 gives
        // 0.7015863060951233 (`torch.optim.Adam` run in the venv of scripts/native.sh).
        let p = Tensor::from_slice(&[1.0f32]).set_requires_grad(true);
        let mut opt = Adam::new(std::slice::from_ref(&p), 0.1);
        for _ in 0..3 {
            let g = Tensor::run_backward(&[&p.square().sum(Kind::Float)], &[&p], false, false);
            opt.step(std::slice::from_ref(&p), &g);
        }
        let v = p.double_value(&[0]);
        assert!((v - 0.7015863060951233).abs() < 1e-6, "{v}");
    }

    #[test]
    fn pbrl_and_bc_run_and_a_nan_stops_with_the_loss_named() {
        let _g = lock();
        let (_, l) = train(small(Algo::Pbrl), 3);
        assert!(l.iter().all(|l| l.ood > 0.0 && l.policy_smooth == 0.0));
        assert_eq!(l[0].beta_ood, 5.0);
        let (_, l) = train(small(Algo::Bc), 3);
        assert!(l.iter().all(|l| l.td == 0.0 && l.policy_loss > 0.0));
        let mut ag = agent(small(Algo::Rorl));
        let mut b = batch(1, 11, 3, 8);
        b.rew = Tensor::from_slice(&[f32::NAN; 8]);
        let before = ag.named_tensors();
        let e = ag.update(&b).unwrap_err().to_string();
        assert!(e.contains("step 0") && e.contains("`q_loss`"), "{e}");
        // Nothing changed.
        assert!(
            before
                .iter()
                .zip(ag.named_tensors())
                .all(|((_, x), (_, y))| x.equal(&y))
        );
    }
}
