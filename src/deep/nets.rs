//! [feature `deep`] The networks of the agent, with the reference's shapes and initialisations
//! (YangRui2015/RORL@c6040438b037, `lifelong_rl/models/networks.py`):
//!
//! * [`EnsembleCritic`]: K Q-functions `(s, a) → 256 → 256 → 256 → 1` (ReLU, no LayerNorm
//!   unless `Config::critic_layer_norm`, which is not the reference's),
//!   evaluated as **one batched matmul per layer** over the K members (RORL's
//!   `ParallelizedEnsembleFlattenMLP`): weights `W[k] ∈ ℝ^{in×out}`, biases `b[k] ∈ ℝ^{1×out}`.
//!   Hidden weights `U(±1/sqrt(in))`, hidden biases 0.1, last layer weights and biases
//!   `U(±3e-3)`.
//! * [`TanhGaussianPolicy`]: `s → 256 → 256 → 256 → (mean, log_std)` with separate linear heads,
//!   `log_std` clamped to `[−5, 2]`, `a = tanh(z)`, `z ~ N(mean, exp(log_std))`,
//!   `log π(a|s) = Σ_d [log N(z_d) − log(1 − tanh(z_d)² + 1e-6)]`. Hidden weights
//!   `U(±1/sqrt(out))` (rlkit's `fanin_init` on PyTorch's `(out, in)` layout), biases 0.1, both
//!   heads `U(±1e-3)`. The evaluation action is `tanh(mean)`.
//!
//! Input normalisation `(s − μ)/(σ + 1e-6)` with the dataset's statistics is applied inside both
//! networks (the state part only), as in RORL.

use tch::nn::{Init, Path};
use tch::{Kind, Tensor};

/// `(s − μ)/(σ + 1e-6)`, with μ and σ stored as (non-trained) tensors.
#[derive(Debug)]
pub struct Normalizer {
    pub mean: Tensor,
    pub std: Tensor,
}

impl Normalizer {
    /// The identity (μ = 0, σ = 1 − 1e-6) when no statistics are given.
    pub fn new(p: &Path, obs_dim: i64, stats: Option<(&[f64], &[f64])>) -> Normalizer {
        let (m, s): (Vec<f32>, Vec<f32>) = match stats {
            Some((m, s)) => (
                m.iter().map(|&x| x as f32).collect(),
                s.iter().map(|&x| x as f32).collect(),
            ),
            None => (
                vec![0.0; obs_dim as usize],
                vec![1.0 - 1e-6; obs_dim as usize],
            ),
        };
        // Saved with the checkpoint, never trained (not seen by the optimisers).
        let mut mean = p.zeros_no_train("obs_mean", &[obs_dim]);
        let mut std = p.zeros_no_train("obs_std", &[obs_dim]);
        tch::no_grad(|| {
            mean.copy_(&Tensor::from_slice(&m));
            std.copy_(&Tensor::from_slice(&s));
        });
        Normalizer { mean, std }
    }
    pub fn apply(&self, obs: &Tensor) -> Tensor {
        (obs - &self.mean) / (&self.std + 1e-6)
    }
}

/// One layer of a K-member ensemble: `y[k] = x[k] W[k] + b[k]`, one batched matmul.
#[derive(Debug)]
pub struct EnsembleLinear {
    /// `[K, in, out]`.
    pub w: Tensor,
    /// `[K, 1, out]`.
    pub b: Tensor,
}

impl EnsembleLinear {
    pub fn new(p: &Path, k: i64, inp: i64, out: i64, w_init: Init, b_init: Init) -> Self {
        EnsembleLinear {
            w: p.var("w", &[k, inp, out], w_init),
            b: p.var("b", &[k, 1, out], b_init),
        }
    }
    /// `x`: `[K, B, in]` → `[K, B, out]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.b.baddbmm(x, &self.w, 1.0, 1.0)
    }
}

fn uniform(bound: f64) -> Init {
    Init::Uniform {
        lo: -bound,
        up: bound,
    }
}

/// K Q-functions evaluated together.
#[derive(Debug)]
pub struct EnsembleCritic {
    pub k: i64,
    pub norm: Normalizer,
    pub layers: Vec<EnsembleLinear>,
    /// Normalise every hidden layer's pre-activation over its width, without a learned scale
    /// or shift (`Config::critic_layer_norm`; not in the reference, off unless set).
    pub layer_norm: bool,
}

impl EnsembleCritic {
    /// `hidden` layers of width `width` (the reference: 3 × 256), RORL's initialisation (hidden
    /// weights `U(±1/sqrt(in))`).
    pub fn new(
        p: &Path,
        k: i64,
        obs_dim: i64,
        act_dim: i64,
        width: i64,
        hidden: usize,
        stats: Option<(&[f64], &[f64])>,
    ) -> Self {
        Self::with_hidden_bound(p, k, obs_dim, act_dim, width, hidden, stats, |inp, _| {
            1.0 / (inp as f64).sqrt()
        })
    }

    /// As [`EnsembleCritic::new`] with hidden weights `U(±bound(in, out))`: PBRL's separate rlkit
    /// `FlattenMlp`s store `(out, in)` weights, so `fanin_init` gives them `1/sqrt(out)`.
    #[allow(clippy::too_many_arguments)]
    pub fn with_hidden_bound(
        p: &Path,
        k: i64,
        obs_dim: i64,
        act_dim: i64,
        width: i64,
        hidden: usize,
        stats: Option<(&[f64], &[f64])>,
        bound: impl Fn(i64, i64) -> f64,
    ) -> Self {
        let norm = Normalizer::new(&(p / "norm"), obs_dim, stats);
        let mut layers = Vec::new();
        let mut inp = obs_dim + act_dim;
        for i in 0..hidden {
            layers.push(EnsembleLinear::new(
                &(p / format!("h{i}")),
                k,
                inp,
                width,
                uniform(bound(inp, width)),
                Init::Const(0.1),
            ));
            inp = width;
        }
        layers.push(EnsembleLinear::new(
            &(p / "out"),
            k,
            inp,
            1,
            uniform(3e-3),
            uniform(3e-3),
        ));
        EnsembleCritic {
            k,
            norm,
            layers,
            layer_norm: false,
        }
    }

    /// The trained tensors, in a fixed order (the optimiser's state follows it).
    pub fn params(&self) -> Vec<Tensor> {
        self.layers
            .iter()
            .flat_map(|l| [l.w.shallow_clone(), l.b.shallow_clone()])
            .collect()
    }

    /// `Q_k(s, a)` for every member: `obs` `[B, obs_dim]`, `act` `[B, act_dim]` → `[K, B]`.
    pub fn forward(&self, obs: &Tensor, act: &Tensor) -> Tensor {
        let x = Tensor::cat(&[self.norm.apply(obs), act.shallow_clone()], 1);
        let (b, d) = (x.size()[0], x.size()[1]);
        let mut h = x.unsqueeze(0).expand([self.k, b, d], false);
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            h = l.forward(&h);
            if i < last {
                if self.layer_norm {
                    let w = h.size()[2];
                    h = h.layer_norm([w], None::<&Tensor>, None::<&Tensor>, 1e-5, false);
                }
                h = h.relu();
            }
        }
        h.squeeze_dim(-1)
    }
}

/// A plain linear layer `y = x W + b` with explicit inits (`W`: `[in, out]`).
#[derive(Debug)]
pub struct Linear {
    pub w: Tensor,
    pub b: Tensor,
}

impl Linear {
    pub fn new(p: &Path, inp: i64, out: i64, w_init: Init, b_init: Init) -> Self {
        Linear {
            w: p.var("w", &[inp, out], w_init),
            b: p.var("b", &[out], b_init),
        }
    }
    pub fn forward(&self, x: &Tensor) -> Tensor {
        x.matmul(&self.w) + &self.b
    }
}

/// The tanh-Gaussian actor.
#[derive(Debug)]
pub struct TanhGaussianPolicy {
    pub norm: Normalizer,
    pub hidden: Vec<Linear>,
    pub mean: Linear,
    pub log_std: Linear,
}

/// A sample of the policy: the action, its log-probability, and the Gaussian's mean.
#[derive(Debug)]
pub struct PolicySample {
    /// `[B, act_dim]`.
    pub action: Tensor,
    /// `[B]`.
    pub log_prob: Tensor,
    /// `[B, act_dim]`, before the tanh.
    pub mean: Tensor,
    /// `[B, act_dim]`, clamped to `[−5, 2]`.
    pub log_std: Tensor,
}

/// `log π(a|s) = Σ_d [log N(e_d) − log σ_d − log(1 − a_d² + 1e-6)]`, `e = (z − mean)/σ` the
/// standardised pre-tanh value of `a = tanh(z)`: the tanh-Gaussian's density, shared by
/// [`TanhGaussianPolicy::sample`] and [`TanhGaussianPolicy::log_prob_of`].
fn log_density(e: &Tensor, log_std: &Tensor, action: &Tensor) -> Tensor {
    let log_normal = -(e * e) * 0.5 - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln();
    (log_normal - (action.square() * -1.0 + (1.0 + 1e-6)).log()).sum_dim_intlist(
        -1,
        false,
        Kind::Float,
    )
}

impl TanhGaussianPolicy {
    pub fn new(
        p: &Path,
        obs_dim: i64,
        act_dim: i64,
        width: i64,
        hidden: usize,
        stats: Option<(&[f64], &[f64])>,
    ) -> Self {
        let norm = Normalizer::new(&(p / "norm"), obs_dim, stats);
        let mut layers = Vec::new();
        let mut inp = obs_dim;
        for i in 0..hidden {
            // fanin_init on PyTorch's (out, in) weight: the bound is 1/sqrt(out).
            layers.push(Linear::new(
                &(p / format!("h{i}")),
                inp,
                width,
                uniform(1.0 / (width as f64).sqrt()),
                Init::Const(0.1),
            ));
            inp = width;
        }
        TanhGaussianPolicy {
            norm,
            hidden: layers,
            mean: Linear::new(&(p / "mean"), inp, act_dim, uniform(1e-3), uniform(1e-3)),
            log_std: Linear::new(&(p / "log_std"), inp, act_dim, uniform(1e-3), uniform(1e-3)),
        }
    }

    /// The trained tensors, in a fixed order.
    pub fn params(&self) -> Vec<Tensor> {
        self.hidden
            .iter()
            .chain([&self.mean, &self.log_std])
            .flat_map(|l| [l.w.shallow_clone(), l.b.shallow_clone()])
            .collect()
    }

    /// The Gaussian's `(mean, log_std)` before the tanh, `log_std` clamped to `[−5, 2]`.
    pub fn trunk(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let mut h = self.norm.apply(obs);
        for l in &self.hidden {
            h = l.forward(&h).relu();
        }
        (
            self.mean.forward(&h),
            self.log_std.forward(&h).clamp(-5.0, 2.0),
        )
    }

    /// A reparameterised sample `a = tanh(mean + σ ε)`, `ε ~ N(0, I)` from libtorch's generator,
    /// with `log π(a|s) = Σ_d [log N(z_d; mean, σ) − log(1 − tanh(z_d)² + 1e-6)]`.
    pub fn sample(&self, obs: &Tensor) -> PolicySample {
        let (mean, log_std) = self.trunk(obs);
        let std = log_std.exp();
        let eps = mean.randn_like();
        let z = &mean + &std * &eps;
        let action = z.tanh();
        let log_prob = log_density(&eps, &log_std, &action);
        PolicySample {
            action,
            log_prob,
            mean,
            log_std,
        }
    }

    /// `log π(a|s)` of given actions `a` `[B, act_dim]` (the behaviour-cloning warm-up's
    /// likelihood, RORL's `get_log_probs`): z = atanh(a) with 1 ± a clamped to at least 1e-6
    /// (rlkit's `atanh`, so actions at ±1 stay finite), then the density of [`Self::sample`].
    pub fn log_prob_of(&self, obs: &Tensor, act: &Tensor) -> Tensor {
        let (mean, log_std) = self.trunk(obs);
        let z = ((act + 1.0).clamp_min(1e-6) / (act * -1.0 + 1.0).clamp_min(1e-6)).log() * 0.5;
        log_density(&((z - &mean) / log_std.exp()), &log_std, act)
    }

    /// The evaluation action `tanh(mean)`.
    pub fn deterministic(&self, obs: &Tensor) -> Tensor {
        self.trunk(obs).0.tanh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deep::tests::torch_rng_lock;
    use tch::{Device, nn};

    fn max_abs(t: &Tensor) -> f64 {
        t.abs().max().double_value(&[])
    }

    /// Member `j` of `q` on the already normalised input `x`, written out layer by layer:
    /// `h W_j + b_j`, then (with `layer_norm`) `(h − mean(h)) / sqrt(var(h) + 1e-5)` over the
    /// width, then ReLU; the last layer linear.
    fn member_by_hand(q: &EnsembleCritic, x: &Tensor, j: i64) -> Tensor {
        let mut h = x.shallow_clone();
        for (i, l) in q.layers.iter().enumerate() {
            h = h.matmul(&l.w.get(j)) + l.b.get(j);
            if i + 1 < q.layers.len() {
                if q.layer_norm {
                    let m = h.mean_dim(-1, true, Kind::Float);
                    let v = (&h - &m).square().mean_dim(-1, true, Kind::Float);
                    h = (&h - m) / (v + 1e-5).sqrt();
                }
                h = h.relu();
            }
        }
        h.squeeze_dim(-1)
    }

    #[test]
    fn the_batched_ensemble_equals_k_separate_networks() {
        let _g = torch_rng_lock();
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        let (k, obs_dim, act_dim, width) = (5, 4, 2, 16);
        let mean = [0.5, -1.0, 2.0, 0.0];
        let std = [1.0, 2.0, 0.5, 3.0];
        let q = EnsembleCritic::new(
            &vs.root(),
            k,
            obs_dim,
            act_dim,
            width,
            3,
            Some((&mean, &std)),
        );
        let obs = Tensor::randn([7, obs_dim], (Kind::Float, Device::Cpu));
        let act = Tensor::rand([7, act_dim], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
        let all = q.forward(&obs, &act);
        assert_eq!(all.size(), vec![k, 7]);
        // The normalisation statistics are stored but not trained.
        assert_eq!(vs.trainable_variables().len(), 2 * 4);
        // Member j by hand: normalise, then layer by layer.
        let m = Tensor::from_slice(&mean.map(|x| x as f32));
        let s = Tensor::from_slice(&std.map(|x| x as f32));
        let x = Tensor::cat(&[(&obs - &m) / (&s + 1e-6), act.shallow_clone()], 1);
        for j in 0..k {
            let d = max_abs(&(member_by_hand(&q, &x, j) - all.get(j)));
            assert!(d < 1e-5, "member {j}: {d}");
        }
        // Members differ (independent initialisations).
        assert!(max_abs(&(all.get(0) - all.get(1))) > 1e-6);
    }

    #[test]
    fn the_layer_norm_critic_normalises_each_hidden_pre_activation() {
        let _g = torch_rng_lock();
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let (k, obs_dim, act_dim, width) = (3, 4, 2, 16);
        let mut q = EnsembleCritic::new(&vs.root(), k, obs_dim, act_dim, width, 2, None);
        let obs = Tensor::randn([9, obs_dim], (Kind::Float, Device::Cpu));
        let act = Tensor::rand([9, act_dim], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
        let plain = q.forward(&obs, &act);
        q.layer_norm = true;
        let normed = q.forward(&obs, &act);
        // No parameters are added: the layout of a checkpoint stays the same.
        assert_eq!(vs.trainable_variables().len(), 2 * 3);
        assert!(max_abs(&(&plain - &normed)) > 1e-4);
        // Member j by hand, each hidden pre-activation normalised over the width.
        let x = Tensor::cat(&[q.norm.apply(&obs), act.shallow_clone()], 1);
        for j in 0..k {
            let d = max_abs(&(member_by_hand(&q, &x, j) - normed.get(j)));
            assert!(d < 1e-5, "member {j}: {d}");
        }
        // So Q is invariant to scaling a hidden layer's weights and bias by c > 0 (up to the
        // ε in the variance), which the plain critic is not.
        tch::no_grad(|| {
            let _ = q.layers[1].w.g_mul_scalar_(8.0);
            let _ = q.layers[1].b.g_mul_scalar_(8.0);
        });
        assert!(max_abs(&(q.forward(&obs, &act) - &normed)) < 1e-4);
        q.layer_norm = false;
        assert!(max_abs(&(q.forward(&obs, &act) - &plain)) > 1e-3);
    }

    #[test]
    fn initialisations_follow_the_reference() {
        let _g = torch_rng_lock();
        tch::manual_seed(1);
        let vs = nn::VarStore::new(Device::Cpu);
        let q = EnsembleCritic::new(&vs.root(), 10, 11, 3, 256, 3, None);
        let bound0 = 1.0 / (14f64).sqrt();
        assert!(max_abs(&q.layers[0].w) <= bound0 && max_abs(&q.layers[0].w) > 0.9 * bound0);
        assert!(max_abs(&(&q.layers[0].b - 0.1)) < 1e-7);
        assert!(max_abs(&q.layers[1].w) <= 1.0 / 16.0);
        assert!(max_abs(&q.layers[3].w) <= 3e-3 && max_abs(&q.layers[3].b) <= 3e-3);
        let p = TanhGaussianPolicy::new(&(vs.root() / "pi"), 11, 3, 256, 3, None);
        // fanin_init on (out, in): 1/sqrt(256) for every hidden layer, the first included.
        assert!(max_abs(&p.hidden[0].w) <= 1.0 / 16.0 && max_abs(&p.hidden[0].w) > 0.9 / 16.0);
        assert!(max_abs(&p.mean.w) <= 1e-3 && max_abs(&p.log_std.b) <= 1e-3);
    }

    #[test]
    fn tanh_gaussian_log_prob_matches_the_density() {
        let _g = torch_rng_lock();
        tch::manual_seed(2);
        let vs = nn::VarStore::new(Device::Cpu);
        let p = TanhGaussianPolicy::new(&vs.root(), 3, 2, 32, 2, None);
        let obs = Tensor::randn([64, 3], (Kind::Float, Device::Cpu));
        let s = p.sample(&obs);
        assert_eq!(s.action.size(), vec![64, 2]);
        assert_eq!(s.log_prob.size(), vec![64]);
        assert!(max_abs(&s.action) < 1.0);
        // Recompute log π from the action: z = atanh(a), σ from the trunk.
        let (mean, log_std) = p.trunk(&obs);
        let a = s.action.clamp(-1.0 + 1e-6, 1.0 - 1e-6);
        let z = ((&a + 1.0) / (a.neg() + 1.0)).log() * 0.5;
        let e = (&z - &mean) / log_std.exp();
        let lp = (-(&e * &e) * 0.5
            - &log_std
            - 0.5 * (2.0 * std::f64::consts::PI).ln()
            - (a.square() * -1.0 + (1.0 + 1e-6)).log())
        .sum_dim_intlist(-1, false, Kind::Float);
        assert!(max_abs(&(lp - &s.log_prob)) < 1e-3);
        let det = p.deterministic(&obs);
        assert!(max_abs(&(det - mean.tanh())) < 1e-7);
        // The likelihood of given actions (the warm-up's) agrees with the sample's own, and
        // stays finite at the bounds.
        assert!(max_abs(&(p.log_prob_of(&obs, &s.action) - &s.log_prob)) < 1e-3);
        let edge = Tensor::from_slice(&[1f32, -1.]).repeat([64, 1]);
        let lp = p.log_prob_of(&obs, &edge);
        assert!(lp.isfinite().all().int64_value(&[]) == 1, "{lp}");
    }
}
