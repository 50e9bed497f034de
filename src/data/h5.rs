//! D4RL HDF5 files, read and written with `hdf5-pure` (pure Rust: no libhdf5).
//!
//! The layout (`../shared/reference/rorl-pbrl.md` §4, D4RL's `collect_data.py`): the datasets
//! `observations` `[N, obs_dim]` f32, `actions` `[N, act_dim]` f32, `rewards` `[N]` f32,
//! `terminals` and `timeouts` `[N]` bool, optionally `next_observations` `[N, obs_dim]` f32, and
//! the group `infos/` with `qpos` `[N, nq]` and `qvel` `[N, nv]` (f64). Booleans are written the
//! way h5py writes `numpy.bool_` — an HDF5 enum `{FALSE = 0, TRUE = 1}` over a signed byte — so
//! h5py reads them back as `bool`; on reading, that enum, plain 8-bit integers and wider types
//! are accepted, and any value other than 0 or 1 is an error naming the row.

use super::D4rlArrays;
use crate::error::{Error, Result};
use std::path::Path;

fn h5err(file: &str, key: &str, e: impl std::fmt::Display) -> Error {
    Error::invalid(file, key, e.to_string())
}

/// A 1-D (`[N]`) or 2-D (`[N, d]`) dataset's shape as `(N, d)` (`d = 1` for 1-D).
fn rows_cols(file: &str, key: &str, shape: &[u64]) -> Result<(usize, usize)> {
    match shape {
        [n] => Ok((*n as usize, 1)),
        [n, d] => Ok((*n as usize, *d as usize)),
        _ => Err(Error::invalid(
            file,
            key,
            format!("shape {shape:?}: expected [N] or [N, d]"),
        )),
    }
}

/// Which optional arrays [`read_d4rl_with`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReadOptions {
    /// `next_observations`, when the file has it.
    pub next_observations: bool,
    /// `infos/qpos` and `infos/qvel`, when the file has them.
    pub infos: bool,
}

impl ReadOptions {
    /// Everything the file has.
    pub const ALL: ReadOptions = ReadOptions {
        next_observations: true,
        infos: true,
    };
}

/// Reads a D4RL-layout HDF5 file (every array it has). The result is not yet validated against
/// an environment: call [`D4rlArrays::validate`].
pub fn read_d4rl(path: &Path) -> Result<D4rlArrays> {
    read_d4rl_with(path, ReadOptions::ALL)
}

/// Reads a D4RL-layout HDF5 file, the optional arrays only as `opts` asks (training needs neither
/// the simulator states nor, under `qlearning_dataset`'s shift, the file's successors). The file
/// is read as a stream, chunk by chunk, so that memory holds the arrays and not also the file.
pub fn read_d4rl_with(path: &Path, opts: ReadOptions) -> Result<D4rlArrays> {
    let file = path.display().to_string();
    let f = hdf5_pure::File::open_streaming(path).map_err(|e| h5err(&file, "(file)", e))?;
    let has = |key: &str| f.dataset(key).is_ok();
    let open = |key: &str| {
        f.dataset(key)
            .map_err(|e| Error::invalid(&file, key, format!("missing or unreadable: {e}")))
    };
    let f32s = |key: &str| -> Result<(usize, usize, Vec<f32>)> {
        let ds = open(key)?;
        let (n, d) = rows_cols(&file, key, &ds.shape().map_err(|e| h5err(&file, key, e))?)?;
        let v = ds.read_f32().map_err(|e| h5err(&file, key, e))?;
        Ok((n, d, v))
    };
    let f64s = |key: &str| -> Result<(usize, usize, Vec<f64>)> {
        let ds = open(key)?;
        let (n, d) = rows_cols(&file, key, &ds.shape().map_err(|e| h5err(&file, key, e))?)?;
        let v = ds.read_f64().map_err(|e| h5err(&file, key, e))?;
        Ok((n, d, v))
    };
    let bools = |key: &str| -> Result<Vec<bool>> {
        let ds = open(key)?;
        let (_, d) = rows_cols(&file, key, &ds.shape().map_err(|e| h5err(&file, key, e))?)?;
        if d != 1 {
            return Err(Error::invalid(&file, key, "expected one flag per row"));
        }
        let v = ds.read_u8().map_err(|e| h5err(&file, key, e))?;
        v.iter()
            .enumerate()
            .map(|(i, &x)| match x {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(Error::invalid(
                    &file,
                    format!("{key}[{i}]"),
                    format!("{x} is not a boolean (0 or 1)"),
                )),
            })
            .collect()
    };
    let (n_obs, obs_dim, observations) = f32s("observations")?;
    let (_, act_dim, actions) = f32s("actions")?;
    let (_, r_cols, rewards) = f32s("rewards")?;
    if r_cols != 1 {
        return Err(Error::invalid(
            &file,
            "rewards",
            "expected one reward per row",
        ));
    }
    let next_observations = if opts.next_observations && has("next_observations") {
        let (_, d, v) = f32s("next_observations")?;
        if d != obs_dim {
            return Err(Error::invalid(
                &file,
                "next_observations",
                format!("width {d}, observations have {obs_dim}"),
            ));
        }
        Some(v)
    } else {
        None
    };
    let opt = |key: &str| -> Result<Option<(usize, Vec<f64>)>> {
        if opts.infos && has(key) {
            let (_, d, v) = f64s(key)?;
            Ok(Some((d, v)))
        } else {
            Ok(None)
        }
    };
    let data = D4rlArrays {
        obs_dim,
        act_dim,
        observations,
        actions,
        rewards,
        terminals: bools("terminals")?,
        timeouts: bools("timeouts")?,
        next_observations,
        qpos: opt("infos/qpos")?,
        qvel: opt("infos/qvel")?,
    };
    if n_obs != data.len() {
        return Err(Error::invalid(
            &file,
            "observations",
            format!("{n_obs} rows, rewards have {}", data.len()),
        ));
    }
    Ok(data)
}

/// Writes a dataset in the D4RL layout, atomically (the whole file is built in memory, then
/// written to a temporary file and renamed). Chunked and deflate-compressed (level 4), as h5py
/// datasets with `compression="gzip"`.
pub fn write_d4rl(path: &Path, data: &D4rlArrays) -> Result<()> {
    let file = path.display().to_string();
    data.validate(&file, None)?;
    let n = data.len() as u64;
    // Rows per chunk: at most 32,768. With 65,536-row chunks hdf5-pure 0.47 writes a chunk
    // dimension that h5py refuses ("stored chunk dimension encoding length does not match");
    // tests/h5py_interop.rs reads a multi-chunk file back through h5py.
    let chunk = n.clamp(1, 32_768);
    let mut b = hdf5_pure::FileBuilder::new();
    let bool_type = hdf5_pure::EnumTypeBuilder::with_base(hdf5_pure::make_i8_type())
        .value("FALSE", 0)
        .value("TRUE", 1)
        .build()
        .map_err(|e| h5err(&file, "terminals", e))?;
    let f32_2d = |b: &mut hdf5_pure::FileBuilder, key: &str, v: &[f32], d: usize| {
        b.create_dataset(key)
            .with_f32_data(v)
            .with_shape(&[n, d as u64])
            .with_chunks(&[chunk, d as u64])
            .with_deflate(4);
    };
    f32_2d(&mut b, "observations", &data.observations, data.obs_dim);
    f32_2d(&mut b, "actions", &data.actions, data.act_dim);
    if let Some(x) = &data.next_observations {
        f32_2d(&mut b, "next_observations", x, data.obs_dim);
    }
    b.create_dataset("rewards")
        .with_f32_data(&data.rewards)
        .with_shape(&[n])
        .with_chunks(&[chunk])
        .with_deflate(4);
    for (key, flags) in [("terminals", &data.terminals), ("timeouts", &data.timeouts)] {
        let bytes: Vec<u8> = flags.iter().map(|&x| x as u8).collect();
        b.create_dataset(key)
            .with_enum_u8_data(bool_type.clone(), &bytes)
            .with_shape(&[n])
            .with_chunks(&[chunk])
            .with_deflate(4);
    }
    if data.qpos.is_some() || data.qvel.is_some() {
        let mut g = b.create_group("infos");
        for (key, q) in [("qpos", &data.qpos), ("qvel", &data.qvel)] {
            if let Some((d, v)) = q {
                g.create_dataset(key)
                    .with_f64_data(v)
                    .with_shape(&[n, *d as u64])
                    .with_chunks(&[chunk, *d as u64])
                    .with_deflate(4);
            }
        }
        b.add_group(g.finish());
    }
    let bytes = b.finish().map_err(|e| h5err(&file, "(file)", e))?;
    crate::io::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> D4rlArrays {
        let n = 7;
        D4rlArrays {
            obs_dim: 3,
            act_dim: 2,
            observations: (0..n * 3).map(|i| i as f32 * 0.5).collect(),
            actions: (0..n * 2).map(|i| (i as f32 - 5.0) / 7.0).collect(),
            rewards: (0..n).map(|i| i as f32).collect(),
            terminals: vec![false, false, true, false, false, false, false],
            timeouts: vec![false, false, false, false, false, false, true],
            next_observations: Some((0..n * 3).map(|i| i as f32 + 0.25).collect()),
            qpos: Some((2, (0..n * 2).map(|i| i as f64 * 1e-3).collect())),
            qvel: Some((1, (0..n).map(|i| -(i as f64)).collect())),
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.hdf5");
        let d = sample();
        write_d4rl(&p, &d).unwrap();
        assert_eq!(read_d4rl(&p).unwrap(), d);
        let mut e = sample();
        e.next_observations = None;
        e.qpos = None;
        e.qvel = None;
        write_d4rl(&p, &e).unwrap();
        assert_eq!(read_d4rl(&p).unwrap(), e);
    }

    #[test]
    fn bad_files_name_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.hdf5");
        let mut b = hdf5_pure::FileBuilder::new();
        b.create_dataset("observations")
            .with_f32_data(&[0.0; 6])
            .with_shape(&[3, 2]);
        b.create_dataset("actions").with_f32_data(&[0.0; 3]);
        b.create_dataset("rewards").with_f32_data(&[0.0; 3]);
        b.create_dataset("terminals").with_u8_data(&[0, 2, 0]);
        b.write(&p).unwrap();
        let e = read_d4rl(&p).unwrap_err().to_string();
        assert!(e.contains("bad.hdf5") && e.contains("terminals[1]"), "{e}");
        let p2 = dir.path().join("none.hdf5");
        std::fs::write(&p2, b"not hdf5").unwrap();
        let e = read_d4rl(&p2).unwrap_err().to_string();
        assert!(e.contains("none.hdf5"), "{e}");
    }
}
