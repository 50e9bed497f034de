//! [feature `deep`] Updates per second of the offline agent (`src/deep/agent.rs`) against the
//! same update in PyTorch eager (`scripts/bench_update_torch.py`), interleaved round by round on
//! the same machine with the same thread count: SAC-N, RORL and LUC at the reference's shapes
//! (K = 10, 3 × 256, batch 256, n = 20, hopper-medium's weights; `benchmark` preset).
//!
//! luc's process runs with [`luc::deep::tune_allocator`] (glibc keeps freed memory instead of
//! unmapping it), as `luc train` does. The peer runs twice per round: as a user runs it (glibc's
//! defaults) and, as a control, with the same two allocator settings given through glibc's
//! environment variables (`MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=2147483647`), so the report
//! separates what the allocator buys from what the update's code buys.
//!
//! Not criterion: the peer is another process that times its own loop, and the ratio is only
//! fair if both are measured in the same minutes, so each round runs both sides of each
//! algorithm back to back (rotating which goes first) and the report gives the median of the
//! per-round ratios with its quartiles.
//!
//! `cargo bench --features deep --bench deep` (env: `LUC_BENCH_ROUNDS`, default 5;
//! `LUC_BENCH_THREADS`, default 2; `LUC_PYTHON`, default `.native/venv/bin/python`;
//! `LUC_BENCH_RUST_ONLY=1` skips the peer; `LUC_BENCH_ALGOS=sac-n,rorl` runs only those).

use luc::deep::agent::{Agent, Batch};
use luc::deep::config::{Algo, Config};
use std::process::Command;
use std::time::Instant;
use tch::{Device, Kind, Tensor};

fn batch() -> Batch {
    tch::manual_seed(0);
    let f = (Kind::Float, Device::Cpu);
    Batch {
        obs: Tensor::randn([256, 11], f),
        act: Tensor::rand([256, 3], f) * 1.8 - 0.9,
        rew: Tensor::randn([256], f),
        next_obs: Tensor::randn([256, 11], f),
        done: Tensor::rand([256], f).lt(0.05).to_kind(Kind::Float),
    }
}

fn agent(algo: Algo) -> Agent {
    let c = Config::preset(algo, "hopper", "medium", "benchmark", 0).expect("preset");
    let (m, s) = (vec![0.1; 11], vec![1.5; 11]);
    Agent::new(c, 11, 3, (&m, &s), Device::Cpu).expect("agent")
}

fn rust_rate(a: &mut Agent, b: &Batch, updates: usize) -> f64 {
    let t = Instant::now();
    for _ in 0..updates {
        a.update(b).expect("finite");
    }
    updates as f64 / t.elapsed().as_secs_f64()
}

fn torch_rate(python: &str, algo: &str, updates: usize, threads: i32, tuned: bool) -> f64 {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/bench_update_torch.py");
    let mut cmd = Command::new(python);
    cmd.env_remove("MALLOC_MMAP_MAX_")
        .env_remove("MALLOC_TRIM_THRESHOLD_");
    if tuned {
        cmd.env("MALLOC_MMAP_MAX_", "0")
            .env("MALLOC_TRIM_THRESHOLD_", "2147483647");
    }
    let out = cmd
        .args([
            script,
            "--algo",
            algo,
            "--updates",
            &updates.to_string(),
            "--warmup",
            "2",
            "--threads",
            &threads.to_string(),
        ])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    v["updates_per_s"].as_f64().expect("rate")
}

fn quartiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x - x.floor());
        v[i] + f * (v[(i + 1).min(v.len() - 1)] - v[i])
    };
    (q(0.25), q(0.5), q(0.75))
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let rounds: usize = std::env::var("LUC_BENCH_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let threads: i32 = std::env::var("LUC_BENCH_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let python = std::env::var("LUC_PYTHON").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/.native/venv/bin/python").to_string()
    });
    // LUC_BENCH_RUST_ONLY=1: luc's side only (for quick before/after measurements of a change).
    let rust_only = std::env::var("LUC_BENCH_RUST_ONLY").is_ok_and(|v| v == "1");
    tch::set_num_threads(threads);
    assert!(
        luc::deep::tune_allocator(),
        "glibc refused the allocator settings"
    );
    let b = batch();
    let only = std::env::var("LUC_BENCH_ALGOS").ok();
    let algos: Vec<(Algo, &str, usize)> = [
        (Algo::SacN, "sac-n", 20),
        (Algo::Rorl, "rorl", 4),
        (Algo::Luc, "luc", 4),
    ]
    .into_iter()
    .filter(|(_, name, _)| {
        only.as_ref()
            .is_none_or(|o| o.split(',').any(|x| x == *name))
    })
    .collect();
    let mut agents: Vec<Agent> = algos.iter().map(|(a, _, _)| agent(*a)).collect();
    for ag in agents.iter_mut() {
        rust_rate(ag, &b, 2); // warm-up, as the peer's
    }
    // Per algorithm: luc, PyTorch (defaults), PyTorch (tuned allocator).
    let mut rows: Vec<[Vec<f64>; 3]> = vec![Default::default(); algos.len()];
    for r in 0..rounds {
        for (i, (_, name, n)) in algos.iter().enumerate() {
            // Rotate which side goes first.
            let mut got = [0.0; 3];
            for j in 0..3 {
                let side = (j + r) % 3;
                got[side] = match side {
                    0 => rust_rate(&mut agents[i], &b, *n),
                    _ if rust_only => f64::NAN,
                    1 => torch_rate(&python, name, *n, threads, false),
                    _ => torch_rate(&python, name, *n, threads, true),
                };
            }
            eprintln!(
                "round {r} {name}: luc {:.3}/s, PyTorch {:.3}/s, PyTorch with the allocator settings {:.3}/s",
                got[0], got[1], got[2]
            );
            for k in 0..3 {
                rows[i][k].push(got[k]);
            }
        }
    }
    println!(
        "| update | luc updates/s | PyTorch eager updates/s | luc/PyTorch | PyTorch, same allocator settings | luc/that |"
    );
    println!("|---|---|---|---|---|---|");
    for (i, (_, name, _)) in algos.iter().enumerate() {
        let [ru, to, tt] = &rows[i];
        let ratio = |x: &Vec<f64>| {
            let (q1, m, q3) = quartiles(ru.iter().zip(x).map(|(a, b)| a / b).collect());
            format!("**{m:.2}** [{q1:.2}–{q3:.2}]")
        };
        println!(
            "| {name} | {:.3} | {:.3} | {} | {:.3} | {} |",
            quartiles(ru.clone()).1,
            quartiles(to.clone()).1,
            ratio(to),
            quartiles(tt.clone()).1,
            ratio(tt)
        );
    }
    println!("\n(medians of {rounds} rounds; ratios: median [quartiles] of the per-round ratios)");
}
