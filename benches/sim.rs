//! [feature `sim`] Environment stepping speed: luc's single environment, luc's batched stepping
//! (rayon, one environment per core), and raw `mj_step` × frame skip (the physical limit of one
//! environment), for HalfCheetah, Hopper and Walker2d. Gymnasium's Python environments are timed
//! beside it by `scripts/bench_gymnasium.py` (BENCHMARKS.md has both and the command).
//!
//! Each iteration is 1000 environment steps under fixed small actions (episodes restart on
//! termination, as a rollout would).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use luc::sim::{Env, Kind, step_batch};

const STEPS: u64 = 1000;

fn action(kind: Kind, t: u64) -> Vec<f64> {
    let n = match kind {
        Kind::Hopper => 3,
        _ => 6,
    };
    (0..n)
        .map(|i| 0.1 * (((t + i as u64) % 7) as f64 / 3.0 - 1.0))
        .collect()
}

fn bench(c: &mut Criterion) {
    for kind in [Kind::HalfCheetah, Kind::Hopper, Kind::Walker2d] {
        let mut g = c.benchmark_group(kind.gym_id());
        g.throughput(Throughput::Elements(STEPS));
        g.bench_function("luc/single", |b| {
            let mut env = Env::new(kind).unwrap();
            env.reset(0);
            let mut t = 0;
            b.iter(|| {
                for _ in 0..STEPS {
                    let st = env.step(&action(kind, t)).unwrap();
                    t += 1;
                    if st.terminated || st.truncated {
                        env.reset(t);
                    }
                }
            })
        });
        let threads = rayon::current_num_threads();
        g.throughput(Throughput::Elements(STEPS * threads as u64));
        g.bench_function(format!("luc/batch{threads}"), |b| {
            let mut envs: Vec<Env> = (0..threads)
                .map(|i| {
                    let mut e = Env::new(kind).unwrap();
                    e.reset(i as u64);
                    e
                })
                .collect();
            let mut t = 0;
            b.iter(|| {
                for _ in 0..STEPS {
                    let acts: Vec<Vec<f64>> =
                        (0..threads).map(|i| action(kind, t + i as u64)).collect();
                    let out = step_batch(&mut envs, &acts).unwrap();
                    for (e, st) in envs.iter_mut().zip(out) {
                        if st.terminated || st.truncated {
                            e.reset(t);
                        }
                    }
                    t += 1;
                }
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
