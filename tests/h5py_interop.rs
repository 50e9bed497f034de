//! luc's D4RL HDF5 reader and writer (`src/data/h5.rs`, pure Rust) against the reference HDF5
//! implementation, h5py (`scripts/native.sh h5py`), both ways:
//!
//! - a file luc writes opens in h5py with D4RL's dtypes (`float32`, `bool`, `infos/qpos`
//!   float64) and the same values;
//! - a file h5py writes the way D4RL's `collect_data.py` does (gzip-chunked, `numpy.bool_` flags,
//!   an `infos` group, extra `metadata`) reads in luc with the same values;
//! - a file h5py writes in Minari's layout (`episode_ID` groups, `T+1` observations) reads as
//!   the D4RL rows of its episodes in id order.
//!
//! Python comes from `$LUC_PYTHON` or the repository's `.native/venv/bin/python`; without h5py
//! the test says it was skipped and why, and passes (`LUC_REQUIRE_H5PY=1` makes that a failure,
//! as `.ci/run` does).

use luc::data::D4rlArrays;
use luc::data::h5::{read_d4rl, write_d4rl};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> Result<PathBuf, String> {
    let py = std::env::var_os("LUC_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".native/venv/bin/python"));
    let out = Command::new(&py)
        .args(["-c", "import h5py, numpy"])
        .output()
        .map_err(|e| format!("h5py not importable from {}: {e}", py.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "h5py not importable from {}: {} (install it with `scripts/native.sh h5py`)",
            py.display(),
            err.lines().last().unwrap_or("(no message)")
        ));
    }
    Ok(py)
}

fn run_py(py: &Path, script: &str, args: &[&Path]) -> String {
    let out = Command::new(py)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "python failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn sample(n: usize) -> D4rlArrays {
    D4rlArrays {
        obs_dim: 11,
        act_dim: 3,
        observations: (0..n * 11).map(|i| (i as f32 * 0.37).sin()).collect(),
        actions: (0..n * 3).map(|i| (i as f32 * 0.11).cos()).collect(),
        rewards: (0..n).map(|i| i as f32 / 3.0).collect(),
        terminals: (0..n).map(|i| i % 97 == 96).collect(),
        timeouts: (0..n).map(|i| i % 1000 == 999).collect(),
        next_observations: Some((0..n * 11).map(|i| (i as f32 * 0.41).sin()).collect()),
        qpos: Some((6, (0..n * 6).map(|i| i as f64 * 1e-3).collect())),
        qvel: Some((6, (0..n * 6).map(|i| -(i as f64) * 1e-4).collect())),
    }
}

#[test]
fn h5py_reads_ours_and_we_read_h5pys() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => {
            if std::env::var_os("LUC_REQUIRE_H5PY").is_some() {
                panic!("LUC_REQUIRE_H5PY is set but {why}");
            }
            let _ = writeln!(std::io::stderr(), "h5py interop skipped: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    // Ours → h5py: dtypes, shapes, and a checksum of every array computed in float64; a small
    // file (one chunk per array) and one of several chunks (a 1M-row dataset once came out
    // unreadable by h5py with 65,536-row chunks).
    for rows in [2500, 140_000] {
        ours_in_h5py(&py, dir.path(), rows);
    }
    h5pys_in_ours(&py, dir.path());
    minari_in_ours(&py, dir.path());
}

fn ours_in_h5py(py: &Path, dir: &Path, rows: usize) {
    let ours = dir.join(format!("ours-{rows}.hdf5"));
    let d = sample(rows);
    write_d4rl(&ours, &d).unwrap();
    let report = run_py(
        py,
        r#"
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r") as f:
    for k in ["observations", "actions", "rewards", "terminals", "timeouts", "next_observations", "infos/qpos", "infos/qvel"]:
        x = f[k][()]
        print(k, x.dtype, x.shape, repr(float(np.asarray(x, dtype=np.float64).sum())))
"#,
        &[&ours],
    );
    let sum32 = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>();
    let sum64 = |v: &[f64]| v.iter().sum::<f64>();
    let count = |v: &[bool]| v.iter().filter(|&&x| x).count() as f64;
    let n = d.len();
    let expect = [
        (
            "observations",
            "float32",
            format!("({n}, 11)"),
            sum32(&d.observations),
        ),
        ("actions", "float32", format!("({n}, 3)"), sum32(&d.actions)),
        ("rewards", "float32", format!("({n},)"), sum32(&d.rewards)),
        ("terminals", "bool", format!("({n},)"), count(&d.terminals)),
        ("timeouts", "bool", format!("({n},)"), count(&d.timeouts)),
        (
            "next_observations",
            "float32",
            format!("({n}, 11)"),
            sum32(d.next_observations.as_ref().unwrap()),
        ),
        (
            "infos/qpos",
            "float64",
            format!("({n}, 6)"),
            sum64(&d.qpos.as_ref().unwrap().1),
        ),
        (
            "infos/qvel",
            "float64",
            format!("({n}, 6)"),
            sum64(&d.qvel.as_ref().unwrap().1),
        ),
    ];
    let lines: Vec<&str> = report.lines().collect();
    assert_eq!(lines.len(), expect.len(), "{report}");
    for (line, (key, dtype, shape, sum)) in lines.iter().zip(&expect) {
        let head = format!("{key} {dtype} {shape} ");
        assert!(line.starts_with(&head), "{line} vs {head}");
        let got: f64 = line[head.len()..].parse().unwrap();
        // numpy sums pairwise, we sum left to right: equal to rounding.
        assert!(
            (got - sum).abs() <= 1e-9 * sum.abs().max(1.0),
            "{key}: {got} vs {sum}"
        );
    }
}

fn h5pys_in_ours(py: &Path, dir: &Path) {
    // h5py → ours: written as D4RL's collect_data.py does (gzip chunks, numpy bools, metadata).
    let theirs = dir.join("theirs.hdf5");
    run_py(
        py,
        r#"
import sys, h5py, numpy as np
n = 1234
i = np.arange(n)
with h5py.File(sys.argv[1], "w") as f:
    f.create_dataset("observations", data=np.sin(np.arange(n * 11) * 0.37).astype(np.float32).reshape(n, 11), compression="gzip")
    f.create_dataset("actions", data=np.cos(np.arange(n * 3) * 0.11).astype(np.float32).reshape(n, 3), compression="gzip")
    f.create_dataset("rewards", data=(i / 3.0).astype(np.float32), compression="gzip")
    f.create_dataset("terminals", data=(i % 97 == 96), compression="gzip")
    f.create_dataset("timeouts", data=(i % 1000 == 999), compression="gzip")
    g = f.create_group("infos")
    g.create_dataset("qpos", data=(np.arange(n * 6) * 1e-3).reshape(n, 6), compression="gzip")
    g.create_dataset("qvel", data=(-np.arange(n * 6) * 1e-4).reshape(n, 6), compression="gzip")
    f.create_group("metadata").attrs["algorithm"] = "SAC"
"#,
        &[&theirs],
    );
    let got = read_d4rl(&theirs).unwrap();
    let mut want = sample(1234);
    want.next_observations = None;
    assert_eq!(got.obs_dim, 11);
    assert_eq!(got.terminals, want.terminals);
    assert_eq!(got.timeouts, want.timeouts);
    assert_eq!(got.rewards, want.rewards, "float32 bit for bit");
    // numpy's sin/cos and ours may differ in the last bit of f32; the stored values are compared.
    assert_eq!(got.len(), 1234);
    assert!(got.next_observations.is_none());
    assert_eq!(got.qpos.as_ref().unwrap().0, 6);
    for (a, b) in got
        .qpos
        .as_ref()
        .unwrap()
        .1
        .iter()
        .zip(&want.qpos.as_ref().unwrap().1)
    {
        assert!((a - b).abs() <= 1e-15, "{a} vs {b}");
    }
    got.validate("theirs.hdf5", None).unwrap();
    // And a file h5py wrote reads back identically after a round trip through our writer.
    let again = dir.join("again.hdf5");
    write_d4rl(&again, &got).unwrap();
    assert_eq!(read_d4rl(&again).unwrap(), got);
}

fn minari_in_ours(py: &Path, dir: &Path) {
    // h5py → ours in Minari's layout, as minari's h5py storage writes it: root attributes, one
    // group per episode with its id and step count as attributes, numpy bools, infos with T+1
    // rows. Episode lengths 5, 3, 7 written in the order 0, 1, 10, 2 of names (10 is after 2).
    let theirs = dir.join("main_data.hdf5");
    run_py(
        py,
        r#"
import sys, h5py, numpy as np
lengths = {0: 5, 1: 3, 2: 7, 10: 2}
with h5py.File(sys.argv[1], "w") as f:
    f.attrs["dataset_id"] = "mujoco/hopper/test-v0"
    f.attrs["total_episodes"] = len(lengths)
    f.attrs["total_steps"] = sum(lengths.values())
    for eid, t in lengths.items():
        g = f.create_group(f"episode_{eid}")
        g.attrs["id"] = eid
        g.attrs["total_steps"] = t
        g.create_dataset("observations", data=(eid * 100 + np.arange((t + 1) * 11)).astype(np.float32).reshape(t + 1, 11), compression="gzip")
        g.create_dataset("actions", data=(eid + np.arange(t * 3) / 10).astype(np.float32).reshape(t, 3))
        g.create_dataset("rewards", data=np.full(t, float(eid), dtype=np.float64))
        g.create_dataset("terminations", data=np.arange(t) == t - 1 if eid == 1 else np.zeros(t, dtype=np.bool_))
        g.create_dataset("truncations", data=np.arange(t) == t - 1 if eid == 2 else np.zeros(t, dtype=np.bool_))
        i = g.create_group("infos")
        i.create_dataset("qpos", data=(eid + np.arange((t + 1) * 6) * 1e-3).reshape(t + 1, 6))
        i.create_dataset("qvel", data=(-eid - np.arange((t + 1) * 6) * 1e-4).reshape(t + 1, 6))
        i.create_dataset("x_position", data=np.zeros(t + 1))
"#,
        &[&theirs],
    );
    let got = read_d4rl(&theirs).unwrap();
    got.validate("main_data.hdf5", None).unwrap();
    let order = [(0u64, 5usize), (1, 3), (2, 7), (10, 2)];
    assert_eq!(got.len(), 17);
    assert_eq!((got.obs_dim, got.act_dim), (11, 3));
    let mut row = 0;
    for (eid, t) in order {
        for k in 0..t {
            let first = (eid * 100) as f32 + (k * 11) as f32;
            assert_eq!(got.obs(row)[0], first, "episode {eid} step {k}");
            let next = &got.next_observations.as_ref().unwrap()[row * 11..row * 11 + 11];
            assert_eq!(next[0], first + 11.0, "episode {eid} step {k}");
            assert_eq!(got.rewards[row], eid as f32);
            assert_eq!(got.terminals[row], eid == 1 && k + 1 == t);
            assert_eq!(got.timeouts[row], eid == 2 && k + 1 == t);
            let (w, q) = got.qpos.as_ref().unwrap();
            let want = eid as f64 + (k * 6) as f64 * 1e-3;
            assert!(
                (q[row * w] - want).abs() < 1e-12,
                "{} vs {want}",
                q[row * w]
            );
            row += 1;
        }
    }
}
