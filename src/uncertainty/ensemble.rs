//! The bootstrapped Q-ensemble quantifier of the paper's Eq. 7, on a tabular dataset:
//! `ζ_ens(s,a) = Std_i f^i(s,a)` over K members, each fitted by fitted-Q iteration on its own
//! bootstrap resample of D.
//!
//! **Eq. 7 as printed** is `β·sqrt((1/K) Σ_i (f^i(s,a) − f̄(s,a)))`: the deviations are not squared,
//! so the sum is identically 0 (Σ_i f^i − K·f̄ = 0) and the printed formula is ζ ≡ 0 for every
//! ensemble. The evident intent is the standard deviation. Its normalisation differs between the
//! paper (1/K, the population standard deviation) and the reference code (`torch.std`, unbiased:
//! 1/(K−1)); [`Normalisation`] makes it an option. The default is [`Normalisation::Sample`], the
//! reference code's, so that the tabular ensemble and the deep agent use the same ζ; the
//! two differ by the constant factor sqrt(K/(K−1)), which rescales ζ and the threshold c together
//! and changes no verdict of Definitions 1–3 when c is rescaled with it (`theory/ensemble.md`).
//!
//! **Why a random prior.** Fitted-Q iteration only changes pairs that occur in the data. If every
//! member started from the same table, the members would agree exactly at every pair the data never
//! visits and ζ would be 0 there: the opposite of an uncertainty. As with randomised prior functions
//! (Osband et al. 2018), member i starts from its own table `prior_scale · U(−1, 1)`, seeded; pairs
//! outside a member's resample keep their prior, so ζ at unvisited pairs is the spread of the prior.

use crate::error::{Error, Result};
use crate::mdp::{EmpiricalModel, Policy, Sample};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How the standard deviation over K members is normalised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// `sqrt((1/K) Σ (f^i − f̄)²)`: the paper's 1/K (with the square Eq. 7 omits).
    Population,
    /// `sqrt((1/(K−1)) Σ (f^i − f̄)²)`: `torch.std`, the reference code's.
    #[default]
    Sample,
}

/// The next-state value of each member's fitted-Q backup.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EnsembleBackup {
    /// `max_{a'} f^i(s',a')`: each member estimates Q*.
    #[default]
    Max,
    /// `Σ_{a'} π(a'|s') f^i(s',a')` for the policy given to [`fit`]: each member estimates Q^π.
    Policy,
}

/// The ensemble's hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnsembleConfig {
    /// K, the number of members (≥ 2). Default 10, the paper's (Table 8).
    pub members: usize,
    /// Half-width of each member's uniform random prior table. Default 1.
    pub prior_scale: f64,
    /// The seed of the bootstrap resamples and the priors (member i uses the stream `(seed, i)`).
    pub seed: u64,
    pub normalisation: Normalisation,
    pub backup: EnsembleBackup,
    /// Fitted-Q iteration stops when a sweep changes no entry by more than this. Default 1e-10.
    pub tolerance: f64,
    /// …or after this many sweeps (reported as not converged). Default 10 000.
    pub max_iterations: usize,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        EnsembleConfig {
            members: 10,
            prior_scale: 1.0,
            seed: 0,
            normalisation: Normalisation::Sample,
            backup: EnsembleBackup::Max,
            tolerance: 1e-10,
            max_iterations: 10_000,
        }
    }
}

/// A fitted ensemble: K tables `f^i(s,a)`, pair-major.
#[derive(Clone, Debug, Serialize)]
pub struct Ensemble {
    pub n_states: usize,
    pub n_actions: usize,
    pub members: Vec<Vec<f64>>,
    /// Sweeps each member took.
    pub iterations: Vec<usize>,
    /// Whether each member's fitted-Q iteration met the tolerance.
    pub converged: Vec<bool>,
    pub normalisation: Normalisation,
}

impl Ensemble {
    /// `f̄(s,a)`, the members' mean.
    pub fn mean(&self) -> Vec<f64> {
        let k = self.members.len() as f64;
        (0..self.n_states * self.n_actions)
            .map(|j| self.members.iter().map(|f| f[j]).sum::<f64>() / k)
            .collect()
    }

    /// `Std_i f^i(s,a)` under the ensemble's normalisation: ζ_ens of Eq. 7 with β = 1.
    pub fn std(&self) -> Vec<f64> {
        std_of(&self.members, self.normalisation)
    }
}

/// The standard deviation of each column of K equally long tables (two-pass, for accuracy).
pub fn std_of(members: &[Vec<f64>], norm: Normalisation) -> Vec<f64> {
    let k = members.len();
    let len = members.first().map_or(0, Vec::len);
    let denom = match norm {
        Normalisation::Population => k as f64,
        Normalisation::Sample => (k.max(2) - 1) as f64,
    };
    (0..len)
        .map(|j| {
            let mean = members.iter().map(|f| f[j]).sum::<f64>() / k as f64;
            let ss: f64 = members.iter().map(|f| (f[j] - mean).powi(2)).sum();
            (ss / denom).sqrt()
        })
        .collect()
}

/// Eq. 7 exactly as printed, without β: `sqrt((1/K) Σ_i (f^i − f̄))`. Returns the value inside the
/// root, `(1/K) Σ_i (f^i − f̄)`, which is 0 up to rounding for every ensemble — kept so that a test
/// can show it.
pub fn eq7_as_printed_radicand(values: &[f64]) -> f64 {
    let k = values.len() as f64;
    let mean = values.iter().sum::<f64>() / k;
    values.iter().map(|v| v - mean).sum::<f64>() / k
}

/// Fits the ensemble on D. `gamma` is the discount, `policy` is needed for
/// [`EnsembleBackup::Policy`].
pub fn fit(
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    data: &[Sample<f64>],
    policy: Option<&Policy<f64>>,
    cfg: &EnsembleConfig,
) -> Result<Ensemble> {
    if cfg.members < 2 {
        return Err(Error::Usage(format!(
            "ensemble.members: {} (a standard deviation needs at least 2 members)",
            cfg.members
        )));
    }
    if !(cfg.prior_scale.is_finite() && cfg.prior_scale >= 0.0) {
        return Err(Error::Usage(format!(
            "ensemble.prior_scale: {} must be finite and ≥ 0",
            cfg.prior_scale
        )));
    }
    if !(0.0..1.0).contains(&gamma) {
        return Err(Error::Usage(format!("γ = {gamma} is outside [0, 1)")));
    }
    if cfg.backup == EnsembleBackup::Policy && policy.is_none() {
        return Err(Error::Usage(
            "ensemble.backup: `policy` needs a policy to evaluate".into(),
        ));
    }
    let (n, m) = (n_states, n_actions);
    if let Some((i, x)) = data
        .iter()
        .enumerate()
        .find(|(_, x)| x.s >= n || x.a >= m || x.next >= n)
    {
        return Err(Error::Usage(format!(
            "dataset[{i}]: ({}, {}, ·, {}) is outside {n} states × {m} actions",
            x.s, x.a, x.next
        )));
    }
    let mut members = Vec::with_capacity(cfg.members);
    let mut iterations = Vec::with_capacity(cfg.members);
    let mut converged = Vec::with_capacity(cfg.members);
    for i in 0..cfg.members {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(i as u64);
        let mut f: Vec<f64> = (0..n * m)
            .map(|_| cfg.prior_scale * rng.random_range(-1.0..=1.0))
            .collect();
        // The bootstrap resample: |D| draws with replacement.
        let resample: Vec<Sample<f64>> = (0..data.len())
            .map(|_| data[rng.random_range(0..data.len())].clone())
            .collect();
        let model = EmpiricalModel::new(n, m, &resample);
        drop(resample);
        let visited = model.pairs_with_data();
        let (mut it, mut ok) = (0, visited.is_empty());
        let mut v = vec![0.0; n];
        while !ok && it < cfg.max_iterations {
            it += 1;
            for s in 0..n {
                let row = &f[s * m..(s + 1) * m];
                v[s] = match (cfg.backup, policy) {
                    (EnsembleBackup::Policy, Some(p)) => {
                        (0..m).map(|a| p.prob(s, a) * row[a]).sum::<f64>()
                    }
                    _ => row.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                };
            }
            let mut delta: f64 = 0.0;
            for &k in &visited {
                let nk = model.count[k] as f64;
                // Summed in the order the successors occur in the resample.
                let ev: f64 = model
                    .next_in_data_order(k)
                    .map(|(t, c)| c as f64 * v[t])
                    .sum::<f64>()
                    / nk;
                let new = model.reward[k] + gamma * ev;
                delta = delta.max((new - f[k]).abs());
                f[k] = new;
            }
            if !delta.is_finite() {
                return Err(Error::Unsupported(format!(
                    "ensemble member {i}: fitted-Q iteration diverged (non-finite values at sweep {it})"
                )));
            }
            ok = delta <= cfg.tolerance;
        }
        members.push(f);
        iterations.push(it);
        converged.push(ok);
    }
    Ok(Ensemble {
        n_states: n,
        n_actions: m,
        members,
        iterations,
        converged,
        normalisation: cfg.normalisation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::sample;

    #[test]
    fn normalisations_against_a_hand_computation() {
        // Values 1, 2, 3, 6: mean 3, squared deviations 4 + 1 + 0 + 9 = 14.
        let members: Vec<Vec<f64>> = [1.0, 2.0, 3.0, 6.0].iter().map(|&x| vec![x]).collect();
        let pop = std_of(&members, Normalisation::Population)[0];
        let smp = std_of(&members, Normalisation::Sample)[0];
        assert!((pop - (14.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert!((smp - (14.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((smp / pop - (4.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn eq7_as_printed_is_identically_zero() {
        for v in [
            vec![1.0, 2.0, 3.0, 6.0],
            vec![-5.0, 0.25, 7.5],
            vec![3.0, 3.0],
        ] {
            assert!(eq7_as_printed_radicand(&v).abs() < 1e-15, "{v:?}");
        }
    }

    #[test]
    fn fit_is_seeded_and_converges() {
        // A 3-state chain 0 → 1 → 2 → 2 under action 0; action 1 never seen.
        let data = vec![
            sample(0, 0, 1.0, 1),
            sample(1, 0, 0.0, 2),
            sample(2, 0, 0.5, 2),
            sample(2, 0, 0.5, 2),
        ];
        let cfg = EnsembleConfig::default();
        let a = fit(3, 2, 0.9, &data, None, &cfg).unwrap();
        let b = fit(3, 2, 0.9, &data, None, &cfg).unwrap();
        assert_eq!(a.members, b.members, "same seed, same ensemble");
        assert!(a.converged.iter().all(|&c| c), "{:?}", a.iterations);
        let c = fit(3, 2, 0.9, &data, None, &EnsembleConfig { seed: 1, ..cfg }).unwrap();
        assert_ne!(a.members, c.members);
        let z = a.std();
        // Unvisited pairs keep their priors: spread of order prior_scale.
        for k in [1, 3, 5] {
            assert!(z[k] > 0.1, "pair {k}: ζ = {}", z[k]);
        }
    }

    #[test]
    fn a_member_that_sees_every_pair_forgets_its_prior() {
        // One state, one action, reward 1: every resample holds the pair, Q = 1/(1−γ) for all.
        let data = vec![sample(0, 0, 1.0, 0); 5];
        let e = fit(1, 1, 0.5, &data, None, &EnsembleConfig::default()).unwrap();
        for f in &e.members {
            assert!((f[0] - 2.0).abs() < 1e-9, "{}", f[0]);
        }
        assert!(e.std()[0] < 1e-9);
    }

    #[test]
    fn bad_configs_are_errors() {
        let data = vec![sample(0, 0, 1.0, 0)];
        let one = EnsembleConfig {
            members: 1,
            ..Default::default()
        };
        assert!(
            fit(1, 1, 0.5, &data, None, &one)
                .unwrap_err()
                .to_string()
                .contains("at least 2")
        );
        let pol = EnsembleConfig {
            backup: EnsembleBackup::Policy,
            ..Default::default()
        };
        assert!(fit(1, 1, 0.5, &data, None, &pol).is_err());
        let bad = vec![sample(0, 3, 1.0, 0)];
        let e = fit(1, 1, 0.5, &bad, None, &EnsembleConfig::default()).unwrap_err();
        assert!(e.to_string().starts_with("dataset[0]"), "{e}");
    }
}
