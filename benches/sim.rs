//! [feature `sim`] Environment stepping speed for HalfCheetah, Hopper and Walker2d, all in one
//! process and all on the same work: raw `mj_step` × frame skip in Rust (the physical limit of one
//! environment), luc's single environment, luc's batched rollouts ([`VecEnv::rollout`], many steps
//! per fork/join), the same batch on one thread, and a hardware control. Gymnasium's Python environments and raw
//! `mujoco.mj_step` in Python are timed beside it by `scripts/bench_gymnasium.py` (BENCHMARKS.md
//! has the figures and the commands).
//!
//! **The work.** `n` segments (`n` = [`batch_size`], 8 on 2 threads): segment `i` is environment
//! `i` of a [`VecEnv`] after `reset(0)`, run for 1000 steps, step `t` (counted from the segment's
//! start) applying action `a_t` (small periodic actions, inside the bounds), an episode that
//! terminates or truncates followed by a reset with `VecEnv`'s next seed (episode `k` of segment
//! `i` resets with seed `k·n + i`). Every variant below does exactly these `n × 1000` steps:
//!
//! - `luc/batch{n}`: one `VecEnv::rollout(1000, …)` call on the rayon pool (2 threads here).
//! - `luc/batch{n}-1thread`: the same call on a one-thread pool.
//! - `luc/single`: the `n` segments one after the other through one [`Env`] (`reset`, `step`),
//!   as a single-environment user would.
//! - `rust-raw/mj_step`: the `n` segments replayed on the same `MjModel` with its own `MjData`,
//!   through mujoco-rs and nothing of luc: restore the segment's initial state (`mj_resetData`,
//!   write `qpos`/`qvel`, `mj_forward`, as luc and Gymnasium reset), then per environment step
//!   write `ctrl = a_t` and call `mj_step` frame-skip times, and after each step where luc reset,
//!   restore the same reset state the same way. The reset steps and states are recorded from luc
//!   beforehand, and the bench checks that the replay ends every segment in luc's bit-identical
//!   `(qpos, qvel)`: the same physics, contacts and resets. What raw leaves out is exactly luc's
//!   environment layer (action checks and clipping, reward, health test, observation vector).
//!
//! - `2x-single` (a hardware control): two plain threads, each running the whole `luc/single`
//!   work on its own `Env` at the same time; `2x-single / single` is what the machine's two cores
//!   give on this work at that moment, the ceiling of any batching.
//!
//! **The interleaved pass** (printed first, and what BENCHMARKS.md reports): 15 rounds (after a
//! warm-up round), each timing the five back to back in a rotating order, so the slow drifts of
//! this shared VM (±20 % and more over minutes) hit all five alike; it prints median rates and the
//! median and quartiles of the per-round ratios. Then the criterion benches time each variant on its own, plus
//! `luc/step_batch{threads}`: `threads` environments with one [`step_batch`] call (one fork/join)
//! per step, to show what batching per step costs.
//!
//! Environment variables: `LUC_BENCH_PAIRED=0` skips the interleaved pass, `LUC_BENCH_PAIRED=only`
//! runs nothing else; `LUC_BENCH_BATCH=n` sets `n`, `LUC_BENCH_ROUNDS` the rounds (15) and
//! `LUC_BENCH_KINDS=hopper,walker2d` the environments.

use criterion::{Criterion, Throughput, criterion_group};
use luc::sim::{Env, Kind, VecEnv, step_batch};
use mujoco_rs::prelude::*;
use std::sync::Arc;

const STEPS: usize = 1000;

/// Rounds of the interleaved pass: `$LUC_BENCH_ROUNDS`, else 15.
fn rounds() -> usize {
    std::env::var("LUC_BENCH_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(15)
}

/// The environments to bench: `$LUC_BENCH_KINDS` (comma-separated names), else all three.
fn kinds() -> Vec<Kind> {
    match std::env::var("LUC_BENCH_KINDS") {
        Ok(s) => s
            .split(',')
            .map(|k| Kind::parse(k.trim()).unwrap_or_else(|| panic!("LUC_BENCH_KINDS: {k}?")))
            .collect(),
        Err(_) => vec![Kind::HalfCheetah, Kind::Hopper, Kind::Walker2d],
    }
}

fn action(kind: Kind, t: usize) -> Vec<f64> {
    let n = match kind {
        Kind::Hopper => 3,
        _ => 6,
    };
    (0..n)
        .map(|i| 0.1 * (((t + i) % 7) as f64 / 3.0 - 1.0))
        .collect()
}

/// Segments per batch: `$LUC_BENCH_BATCH`, else 4 per rayon thread.
fn batch_size() -> usize {
    std::env::var("LUC_BENCH_BATCH")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(4 * rayon::current_num_threads())
}

/// A state `(qpos, qvel)`.
type State = (Vec<f64>, Vec<f64>);

/// Segment `i` of `n` through one environment; calls `on_reset(t, env)` after each reset that
/// follows step `t`.
fn segment(
    env: &mut Env,
    acts: &[Vec<f64>],
    i: usize,
    n: usize,
    mut on_reset: impl FnMut(usize, &Env),
) {
    env.reset(i as u64);
    let mut episode = 0;
    for (t, a) in acts.iter().enumerate() {
        let st = env.step(a).unwrap();
        if st.terminated || st.truncated {
            episode += 1;
            env.reset((episode * n + i) as u64);
            on_reset(t, env);
        }
    }
}

/// `luc/single`: the `n` segments one after the other.
fn luc_single(env: &mut Env, acts: &[Vec<f64>], n: usize) {
    for i in 0..n {
        segment(env, acts, i, n, |_, _| {});
    }
}

/// What raw needs to replay a segment: the initial state and `(step, state)` of every reset.
struct Schedule {
    init: State,
    resets: Vec<(usize, State)>,
    end: State,
}

fn record(env: &mut Env, acts: &[Vec<f64>], i: usize, n: usize) -> Schedule {
    env.reset(i as u64);
    let init = env.state();
    let mut resets = Vec::new();
    segment(env, acts, i, n, |t, e| resets.push((t, e.state())));
    Schedule {
        init,
        resets,
        end: env.state(),
    }
}

fn restore(d: &mut MjData<Arc<MjModel>>, (q, v): &State) {
    d.reset();
    d.qpos_mut().copy_from_slice(q);
    d.qvel_mut().copy_from_slice(v);
    d.forward();
}

/// Raw `mj_step` replay of one segment.
fn raw_segment(d: &mut MjData<Arc<MjModel>>, s: &Schedule, acts: &[Vec<f64>], frame_skip: usize) {
    restore(d, &s.init);
    let mut next = s.resets.iter().peekable();
    for (t, a) in acts.iter().enumerate() {
        d.ctrl_mut().copy_from_slice(a);
        for _ in 0..frame_skip {
            d.step();
        }
        if let Some((_, st)) = next.next_if(|(r, _)| *r == t) {
            restore(d, st);
        }
    }
}

/// `rust-raw/mj_step`: the `n` segments replayed.
fn raw_all(d: &mut MjData<Arc<MjModel>>, ss: &[Schedule], acts: &[Vec<f64>], frame_skip: usize) {
    for s in ss {
        raw_segment(d, s, acts, frame_skip);
    }
}

/// Everything one environment kind's benches need.
struct Setup {
    n: usize,
    acts: Vec<Vec<f64>>,
    env: Env,
    schedules: Vec<Schedule>,
    frame_skip: usize,
    raw: MjData<Arc<MjModel>>,
    venv: VecEnv,
    one: rayon::ThreadPool,
    /// One environment per thread of the hardware control.
    pair: Vec<Env>,
}

impl Setup {
    fn new(kind: Kind) -> Setup {
        let n = batch_size();
        let acts: Vec<Vec<f64>> = (0..STEPS).map(|t| action(kind, t)).collect();
        let mut env = Env::new(kind).unwrap();
        let schedules: Vec<Schedule> = (0..n).map(|i| record(&mut env, &acts, i, n)).collect();
        let frame_skip = env.frame_skip();
        let mut raw = MjData::new(env.model().clone());
        for (i, s) in schedules.iter().enumerate() {
            raw_segment(&mut raw, s, &acts, frame_skip);
            assert!(
                raw.qpos() == s.end.0.as_slice() && raw.qvel() == s.end.1.as_slice(),
                "{} segment {i}: the raw replay must end in luc's state",
                kind.gym_id()
            );
        }
        let mut venv = VecEnv::new(kind, n, 0).unwrap();
        venv.rollout(STEPS, |_, t, _, a| a.copy_from_slice(&acts[t as usize]))
            .unwrap();
        for (i, s) in schedules.iter().enumerate() {
            assert!(
                venv.env(i).state() == s.end,
                "{} segment {i}: the batch must do the same work",
                kind.gym_id()
            );
        }
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let pair = (0..2).map(|_| Env::new(kind).unwrap()).collect();
        Setup {
            pair,
            n,
            acts,
            env,
            schedules,
            frame_skip,
            raw,
            venv,
            one,
        }
    }

    fn resets(&self) -> usize {
        self.schedules.iter().map(|s| s.resets.len()).sum()
    }
    fn raw(&mut self) {
        raw_all(&mut self.raw, &self.schedules, &self.acts, self.frame_skip);
    }
    fn single(&mut self) {
        luc_single(&mut self.env, &self.acts, self.n);
    }
    fn batch(&mut self) {
        let acts = &self.acts;
        self.venv.reset(0);
        self.venv
            .rollout(STEPS, |_, t, _, a| a.copy_from_slice(&acts[t as usize]))
            .unwrap();
    }
    /// The hardware control: two plain threads, each running the whole `luc/single` work on its
    /// own environment at the same time (no rayon, identical work, so nothing to balance).
    fn two_singles(&mut self) {
        let (acts, n) = (&self.acts, self.n);
        std::thread::scope(|sc| {
            for env in self.pair.iter_mut() {
                sc.spawn(move || luc_single(env, acts, n));
            }
        });
    }
    fn batch_one_thread(&mut self) {
        let one = &self.one;
        let (venv, acts) = (&mut self.venv, &self.acts);
        one.install(|| {
            venv.reset(0);
            venv.rollout(STEPS, |_, t, _, a| a.copy_from_slice(&acts[t as usize]))
                .unwrap();
        });
    }
}

/// The interleaved pass for one environment kind.
fn paired(kind: Kind) {
    let mut s = Setup::new(kind);
    let work = (STEPS * s.n) as f64;
    const V: usize = 5;
    let time = |s: &mut Setup, k: usize| {
        let t0 = std::time::Instant::now();
        match k {
            0 => s.raw(),
            1 => s.single(),
            2 => s.batch(),
            3 => s.batch_one_thread(),
            _ => s.two_singles(),
        }
        let steps = if k == 4 { 2.0 * work } else { work };
        steps / t0.elapsed().as_secs_f64()
    };
    // rates[k][round]: env steps per second of raw, single, batch, batch on one thread, and two
    // singles at once; the order rotates from round to round.
    let mut rates: [Vec<f64>; V] = Default::default();
    for round in 0..=rounds() {
        let mut r = [0.0; V];
        for j in 0..V {
            let k = (round + j) % V;
            r[k] = time(&mut s, k);
        }
        if round > 0 {
            // round 0 is a warm-up
            for (v, x) in rates.iter_mut().zip(r) {
                v.push(x);
            }
        }
    }
    // (lower quartile, median, upper quartile)
    let quartiles = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (v.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x.fract());
            v[i] + f * (v[(i + 1).min(v.len() - 1)] - v[i])
        };
        (q(0.25), q(0.5), q(0.75))
    };
    let median = |v: &Vec<f64>| quartiles(v.clone()).1;
    let ratio = |a: usize, b: usize| {
        let (lo, m, hi) = quartiles(rates[a].iter().zip(&rates[b]).map(|(x, y)| x / y).collect());
        format!("{m:.3} [{lo:.2}–{hi:.2}]")
    };
    let n = s.n;
    println!(
        "{:<15} raw {:>6.0}  single {:>6.0}  batch{n} {:>6.0}  batch{n}-1thread {:>6.0}  \
         2x-single {:>6.0}  single/raw {}  batch/single {}  batch/batch-1thread {}  \
         2x-single/single {}  ({} resets)",
        kind.gym_id(),
        median(&rates[0]),
        median(&rates[1]),
        median(&rates[2]),
        median(&rates[3]),
        median(&rates[4]),
        ratio(1, 0),
        ratio(2, 1),
        ratio(2, 3),
        ratio(4, 1),
        s.resets(),
    );
}

fn bench(c: &mut Criterion) {
    let threads = rayon::current_num_threads();
    for kind in kinds() {
        let mut s = Setup::new(kind);
        let n = s.n;
        let mut g = c.benchmark_group(kind.gym_id());
        g.throughput(Throughput::Elements((STEPS * n) as u64));
        g.bench_function("rust-raw/mj_step", |b| b.iter(|| s.raw()));
        g.bench_function("luc/single", |b| b.iter(|| s.single()));
        g.bench_function(format!("luc/batch{n}"), |b| b.iter(|| s.batch()));
        g.bench_function(format!("luc/batch{n}-1thread"), |b| {
            b.iter(|| s.batch_one_thread())
        });

        g.throughput(Throughput::Elements((STEPS * threads) as u64));
        g.bench_function(format!("luc/step_batch{threads}"), |b| {
            let mut envs: Vec<Env> = (0..threads).map(|_| Env::new(kind).unwrap()).collect();
            b.iter(|| {
                for (i, e) in envs.iter_mut().enumerate() {
                    e.reset(i as u64);
                }
                for (t, a) in s.acts.iter().enumerate() {
                    let acts_t = vec![a.clone(); threads];
                    let out = step_batch(&mut envs, &acts_t).unwrap();
                    for (e, st) in envs.iter_mut().zip(out) {
                        if st.terminated || st.truncated {
                            e.reset(t as u64 + 1);
                        }
                    }
                }
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not and gets only criterion's
    // quick test mode.
    let args: Vec<String> = std::env::args().collect();
    let paired_env = std::env::var("LUC_BENCH_PAIRED");
    if args.iter().any(|a| a == "--bench") && paired_env.as_deref() != Ok("0") {
        println!(
            "interleaved pass: {} rounds, each {} segments of {STEPS} steps per variant \
             (median env steps/s; per-round ratios: median [quartiles]), {} rayon threads",
            rounds(),
            batch_size(),
            rayon::current_num_threads()
        );
        for kind in kinds() {
            paired(kind);
        }
    }
    if paired_env.as_deref() == Ok("only") {
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
