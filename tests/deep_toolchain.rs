//! [feature `deep`] The libtorch toolchain: the build links libtorch 2.11.0 and the binaries run
//! with no library path set by hand (rpath from build.rs); the ensemble's batched matmul and
//! autograd agree with plain arithmetic; on a machine with CUDA, the GPU agrees with the CPU.

use std::process::Command;
use tch::{Device, Kind, Tensor};

/// Deterministic values in [-1, 1).
fn values(n: usize, seed: u64) -> Vec<f32> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 40) as f32 / (1u64 << 23) as f32) - 1.0
        })
        .collect()
}

/// One layer of a K-member ensemble as one batched matmul: y[k] = x[k] W[k] + b[k].
fn ensemble_layer(x: &Tensor, w: &Tensor, b: &Tensor) -> Tensor {
    b.unsqueeze(1).baddbmm(x, w, 1.0, 1.0)
}

#[test]
fn ensemble_matmul_matches_plain_arithmetic() {
    let (k, n, i, o) = (5usize, 7usize, 4usize, 3usize);
    let (xv, wv, bv) = (values(k * n * i, 1), values(k * i * o, 2), values(k * o, 3));
    let x = Tensor::from_slice(&xv).reshape([k as i64, n as i64, i as i64]);
    let w = Tensor::from_slice(&wv).reshape([k as i64, i as i64, o as i64]);
    let b = Tensor::from_slice(&bv).reshape([k as i64, o as i64]);
    let y = ensemble_layer(&x, &w, &b);
    assert_eq!(y.size(), vec![k as i64, n as i64, o as i64]);
    let got: Vec<f32> = Vec::try_from(y.flatten(0, -1)).unwrap();
    for m in 0..k {
        for r in 0..n {
            for c in 0..o {
                let mut want = bv[m * o + c] as f64;
                for j in 0..i {
                    want += xv[(m * n + r) * i + j] as f64 * wv[(m * i + j) * o + c] as f64;
                }
                let g = got[(m * n + r) * o + c] as f64;
                assert!(
                    (g - want).abs() < 1e-5,
                    "member {m} row {r} col {c}: {g} vs {want}"
                );
            }
        }
    }
}

#[test]
fn autograd_gradient() {
    let xv = values(16, 4);
    let x = Tensor::from_slice(&xv).set_requires_grad(true);
    let loss = (&x * &x).sum(Kind::Float) + x.sin().sum(Kind::Float);
    loss.backward();
    let g: Vec<f32> = Vec::try_from(x.grad()).unwrap();
    for (gi, xi) in g.iter().zip(&xv) {
        let want = 2.0 * xi + xi.cos();
        assert!((gi - want).abs() < 1e-5, "{gi} vs {want}");
    }
}

#[test]
fn cuda_agrees_with_cpu_when_present() {
    let info = luc::deep::info();
    if !info.cuda_available {
        eprintln!("no CUDA device here: the GPU path is checked on a machine with one");
        return;
    }
    let x = Tensor::from_slice(&values(5 * 64 * 32, 5)).reshape([5, 64, 32]);
    let w = Tensor::from_slice(&values(5 * 32 * 16, 6)).reshape([5, 32, 16]);
    let b = Tensor::from_slice(&values(5 * 16, 7)).reshape([5, 16]);
    let cpu = ensemble_layer(&x, &w, &b);
    let d = Device::Cuda(0);
    let gpu =
        ensemble_layer(&x.to_device(d), &w.to_device(d), &b.to_device(d)).to_device(Device::Cpu);
    let diff = (cpu - gpu).abs().max().double_value(&[]);
    assert!(diff < 1e-4, "max |cpu - gpu| = {diff}");
}

#[test]
fn binary_runs_without_a_library_path() {
    let out = Command::new(env!("CARGO_BIN_EXE_luc"))
        .args(["deep", "info", "--format", "json"])
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["libtorch"].as_str().unwrap().starts_with("2.11.0"), "{v}");
    assert!(v["cpu_threads"].as_i64().unwrap() >= 1, "{v}");
    // The pinned wheel is a CUDA build: its backend must load (from the rpath) even with no GPU.
    assert_eq!(v["cuda_backend"], true, "{v}");
}
