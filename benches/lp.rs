//! The LPs of `src/solve/lp.rs` (`luc lp`, `luc verify`) against their peer, value iteration, on
//! random MDPs: `n` states × 4 actions, each pair going to 2 uniformly random successors with
//! probability 1/2 each (1 when they coincide), rewards and ζ on a grid of quarters in [0, 1],
//! c = 3/4, γ = 9/10, every third state a dataset state (seeded, the same instance every run).
//!
//! Groups (`cargo bench --bench lp -- GROUP`):
//! - `solve`: the optimal LP alone (`certify_lp` with `reliable: false`, ρ₀ on all states).
//! - `peer/value_iteration`: `Q*` by value iteration to `‖Q_k − Q_{k−1}‖_∞ ≤ 1e-10`, the same
//!   optimum the LP finds (the property suite checks they agree to 1e-7).
//! - `certify`: both LPs (optimal and reliable), as `luc lp` runs them.
//! - `verify`: the exact re-check of that certificate (`luc verify`).
//! - `highs/solve`, `highs/certify`, `highs/verify` (feature `highs`): the same three runs with
//!   `--solver highs`, at the same sizes.
//!
//! The instance as a fixture file for `luc lp` end to end (and, through `luc lp --mps`, for
//! `scripts/bench_lp_highspy.py`): `LUC_LP_WRITE=N:FILE cargo bench --bench lp` writes the
//! instance of size N to FILE and runs nothing else.

#[path = "lp_instance.rs"]
mod lp_instance;

use criterion::{BenchmarkId, Criterion};
use luc::mdp::Instance;
use luc::solve::lp::{LpSettings, SolverChoice, Starts, certify_lp, verify};
use luc::solve::value_iteration;
use std::hint::black_box;
use std::time::Duration;

const SIZES: [usize; 3] = [100, 300, 1000];

/// The benchmark's instance of size `n` (seeded by `n`).
fn instance(n: usize) -> Instance<f64> {
    lp_instance::random_lp_instance(n, n as u64)
}

fn bench(c: &mut Criterion) {
    for n in SIZES {
        let inst = instance(n);
        // clarabel for the groups that predate HiGHS (auto would switch at 1000 states).
        let plain = LpSettings {
            starts: Starts::All,
            reliable: false,
            solver: SolverChoice::Clarabel,
            ..Default::default()
        };
        let both = LpSettings {
            solver: SolverChoice::Clarabel,
            ..Default::default()
        };
        let plain_highs = LpSettings {
            solver: SolverChoice::Highs,
            ..plain.clone()
        };
        let both_highs = LpSettings {
            solver: SolverChoice::Highs,
            ..both.clone()
        };
        let mut g = c.benchmark_group("lp");
        g.sample_size(10).measurement_time(Duration::from_secs(5));
        g.bench_with_input(BenchmarkId::new("solve", n), &n, |b, _| {
            b.iter(|| black_box(certify_lp(&inst, &plain).unwrap()))
        });
        let r = inst.mdp.reward.clone().unwrap();
        g.bench_with_input(BenchmarkId::new("peer/value_iteration", n), &n, |b, _| {
            b.iter(|| black_box(value_iteration(&inst.mdp, &r, 1e-10, 1_000_000)))
        });
        g.bench_with_input(BenchmarkId::new("certify", n), &n, |b, _| {
            b.iter(|| black_box(certify_lp(&inst, &both).unwrap()))
        });
        let cert = certify_lp(&inst, &both).unwrap();
        assert!(verify(&cert, 1e-7).unwrap().accepted, "n = {n}");
        g.bench_with_input(BenchmarkId::new("verify", n), &n, |b, _| {
            b.iter(|| black_box(verify(&cert, 1e-7).unwrap()))
        });
        if cfg!(feature = "highs") {
            g.bench_with_input(BenchmarkId::new("highs/solve", n), &n, |b, _| {
                b.iter(|| black_box(certify_lp(&inst, &plain_highs).unwrap()))
            });
            g.bench_with_input(BenchmarkId::new("highs/certify", n), &n, |b, _| {
                b.iter(|| black_box(certify_lp(&inst, &both_highs).unwrap()))
            });
            let cert = certify_lp(&inst, &both_highs).unwrap();
            assert!(verify(&cert, 1e-7).unwrap().accepted, "HiGHS, n = {n}");
            g.bench_with_input(BenchmarkId::new("highs/verify", n), &n, |b, _| {
                b.iter(|| black_box(verify(&cert, 1e-7).unwrap()))
            });
        }
        g.finish();
    }
}

criterion::criterion_group!(benches, bench);

fn main() {
    if let Ok(spec) = std::env::var("LUC_LP_WRITE") {
        let (n, path) = spec.split_once(':').expect("LUC_LP_WRITE=N:FILE");
        let n: usize = n
            .parse()
            .expect("LUC_LP_WRITE=N:FILE: N a number of states");
        let json = serde_json::to_string(&luc::fixture::to_json(&instance(n))).unwrap();
        std::fs::write(path, &json).expect("write fixture");
        println!("wrote {path}: {:.1} MiB", json.len() as f64 / 1048576.0);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
