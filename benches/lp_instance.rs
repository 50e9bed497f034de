//! The random MDP of the LP benchmark (`benches/lp.rs`) and of the solver-agreement property
//! (`properties/lp.rs`), one generator for both: `n` states × 4 actions, each pair going to 2
//! uniformly random successors with probability 1/2 each (1 when they coincide), rewards and ζ on a
//! grid of quarters in [0, 1], c = 3/4, γ = 9/10, every third state a dataset state.

use luc::mdp::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Actions per state.
const M: usize = 4;

/// The instance with `n` states drawn from `seed` (the same instance every run).
pub fn random_lp_instance(n: usize, seed: u64) -> Instance<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let q = |rng: &mut ChaCha8Rng| rng.random_range(0..=4) as f64 / 4.0;
    let reward: Vec<f64> = (0..n * M).map(|_| q(&mut rng)).collect();
    let zeta: Vec<f64> = (0..n * M).map(|_| q(&mut rng)).collect();
    let rows: Vec<Vec<(u32, f64)>> = (0..n * M)
        .map(|_| {
            let (a, b) = (rng.random_range(0..n) as u32, rng.random_range(0..n) as u32);
            if a == b {
                vec![(a, 1.0)]
            } else {
                vec![(a.min(b), 0.5), (a.max(b), 0.5)]
            }
        })
        .collect();
    let names = |p: &str, k: usize| (0..k).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
    let mdp = TabularMdp::stochastic(names("s", n), names("a", M), 0.9, rows, Some(reward));
    let dataset = (0..n)
        .step_by(3)
        .map(|s| Sample {
            s,
            a: 0,
            r: mdp.reward.as_ref().unwrap()[s * M],
            next: mdp.transitions(s, 0)[0].0,
        })
        .collect();
    Instance {
        name: format!("random-{n}-{seed}"),
        description: String::new(),
        policy: Policy::deterministic(M, &vec![0; n]),
        mdp,
        dataset,
        zeta,
        zeta_source: ZetaSource::Explicit,
        threshold: Some(0.75),
        horizon: None,
        dataset_states: DatasetStates::First,
        linear: None,
    }
}
