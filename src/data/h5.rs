//! D4RL HDF5 files, read and written with `hdf5-pure` (pure Rust: no libhdf5).
//!
//! The layout (D4RL's `scripts/generation/` `collect_data.py`, Farama-Foundation/D4RL@89141a689b03): the datasets
//! `observations` `[N, obs_dim]` f32, `actions` `[N, act_dim]` f32, `rewards` `[N]` f32,
//! `terminals` and `timeouts` `[N]` bool, optionally `next_observations` `[N, obs_dim]` f32, and
//! the group `infos/` with `qpos` `[N, nq]` and `qvel` `[N, nv]` (f64). Booleans are written the
//! way h5py writes `numpy.bool_` — an HDF5 enum `{FALSE = 0, TRUE = 1}` over a signed byte — so
//! h5py reads them back as `bool`; on reading, that enum, plain 8-bit integers and wider types
//! are accepted, and any value other than 0 or 1 is an error naming the row.
//!
//! Minari's per-episode layout is read too (`episode_ID/observations` with `T+1` rows, …; see
//! [`read_d4rl_with`]) and turned into the same rows; luc writes only D4RL's.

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

/// Typed reads of one open file, with errors that name the file and the key.
struct Reader {
    f: hdf5_pure::File,
    file: String,
    /// The file's size in bytes.
    len: u64,
    /// What the datasets still to be read may declare, in bytes: [`DATA_PER_FILE_BYTE`] times
    /// the file's size in all, counted down as they are read.
    budget: std::cell::Cell<u64>,
}

/// The most data one byte of an HDF5 file can hold: deflate, the filter of D4RL's and Minari's
/// files, expands by at most 1032:1. A file whose datasets declare more in all (their raw bytes,
/// element count times element size, plus the values converted) is refused before they are read,
/// instead of allocating what a corrupt shape or datatype says.
const DATA_PER_FILE_BYTE: u64 = 1032;

impl Reader {
    fn new(f: hdf5_pure::File, file: String, len: u64) -> Reader {
        let budget = std::cell::Cell::new(len.max(4096).saturating_mul(DATA_PER_FILE_BYTE));
        Reader {
            f,
            file,
            len,
            budget,
        }
    }

    fn has(&self, key: &str) -> bool {
        self.f.dataset(key).is_ok()
    }

    fn open(&self, key: &str) -> Result<hdf5_pure::Dataset> {
        self.f
            .dataset(key)
            .map_err(|e| Error::invalid(&self.file, key, format!("missing or unreadable: {e}")))
    }

    /// `(rows, columns)` of a dataset about to be read, charged to the file's budget.
    fn shape(&self, key: &str, ds: &hdf5_pure::Dataset) -> Result<(usize, usize)> {
        let shape = ds.shape().map_err(|e| h5err(&self.file, key, e))?;
        let (n, d) = rows_cols(&self.file, key, &shape)?;
        // The raw bytes a read materialises (the element size is the file's to declare, and a
        // corrupt one is as large as a corrupt count) plus the converted values, 8 bytes at most.
        let elem = ds.element_size().map_err(|e| h5err(&self.file, key, e))?;
        let bytes = (n as u64)
            .checked_mul(d as u64)
            .and_then(|v| v.checked_mul(elem.checked_add(8)?));
        match bytes {
            Some(b) if b <= self.budget.get() => {
                self.budget.set(self.budget.get() - b);
                Ok((n, d))
            }
            _ => Err(Error::invalid(
                &self.file,
                key,
                format!(
                    "shape {shape:?} declares more data than a file of {} bytes can hold \
                     (at most {DATA_PER_FILE_BYTE} times its size in all): a corrupt header",
                    self.len
                ),
            )),
        }
    }

    /// `(rows, columns, values)` of a float dataset, as f32.
    fn f32s(&self, key: &str) -> Result<(usize, usize, Vec<f32>)> {
        let ds = self.open(key)?;
        let (n, d) = self.shape(key, &ds)?;
        let v = ds.read_f32().map_err(|e| h5err(&self.file, key, e))?;
        Ok((n, d, v))
    }

    /// `(rows, columns, values)` of a float dataset, as f64.
    fn f64s(&self, key: &str) -> Result<(usize, usize, Vec<f64>)> {
        let ds = self.open(key)?;
        let (n, d) = self.shape(key, &ds)?;
        let v = ds.read_f64().map_err(|e| h5err(&self.file, key, e))?;
        Ok((n, d, v))
    }

    /// One flag per row: h5py's boolean enum or an integer type, each value 0 or 1.
    fn bools(&self, key: &str) -> Result<Vec<bool>> {
        let ds = self.open(key)?;
        let (_, d) = self.shape(key, &ds)?;
        if d != 1 {
            return Err(Error::invalid(&self.file, key, "expected one flag per row"));
        }
        let v = ds.read_u8().map_err(|e| h5err(&self.file, key, e))?;
        v.iter()
            .enumerate()
            .map(|(i, &x)| match x {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(Error::invalid(
                    &self.file,
                    format!("{key}[{i}]"),
                    format!("{x} is not a boolean (0 or 1)"),
                )),
            })
            .collect()
    }

    /// The ids of the root's `episode_ID` groups, in increasing id order (Minari's layout), or
    /// `None` when the root has none.
    fn minari_episodes(&self) -> Result<Option<Vec<u64>>> {
        let groups = self
            .f
            .root()
            .groups()
            .map_err(|e| h5err(&self.file, "(root)", e))?;
        let mut ids: Vec<u64> = groups
            .iter()
            .filter_map(|g| g.strip_prefix("episode_")?.parse().ok())
            .collect();
        ids.sort_unstable();
        Ok((!ids.is_empty()).then_some(ids))
    }
}

/// Reads an offline dataset (every array it has): a D4RL-layout HDF5 file or a Minari dataset
/// (its `data/main_data.hdf5`, or the dataset's directory holding it); see [`read_d4rl_with`].
/// The result is not yet validated against an environment: call [`D4rlArrays::validate`].
pub fn read_d4rl(path: &Path) -> Result<D4rlArrays> {
    read_d4rl_with(path, ReadOptions::ALL)
}

/// Reads an offline dataset, the optional arrays only as `opts` asks (training needs neither
/// the simulator states nor, under `qlearning_dataset`'s shift, the file's successors). The file
/// is read as a stream, chunk by chunk, so that memory holds the arrays and not also the file.
///
/// Two layouts are read, told apart by the file's root:
/// - D4RL's: root datasets `observations`, `actions`, `rewards`, `terminals`, `timeouts`, …;
/// - Minari's (`minari.farama.org`, "Dataset Standards"): one root group `episode_ID` per
///   episode, each with `observations` `[T+1, d]` (the reset observation and every step's),
///   `actions` `[T, a]`, `rewards` `[T]`, `terminations` `[T]`, `truncations` `[T]` and an
///   optional `infos` group whose arrays have `T+1` rows. Episodes are concatenated in id order
///   into D4RL's rows: row t holds `observations[t]`, `actions[t]`, `rewards[t]`,
///   `terminals = terminations[t]`, `timeouts = truncations[t]`, `next_observations =
///   observations[t+1]` (always exact, the episodes' last observations included) and, when the
///   episode's infos have `qpos`/`qvel`, their row t (the state that `observations[t]` shows).
///   A Dict or Tuple observation space (a group where the array should be) is refused.
pub fn read_d4rl_with(path: &Path, opts: ReadOptions) -> Result<D4rlArrays> {
    let path = if path.is_dir() {
        ["data/main_data.hdf5", "main_data.hdf5"]
            .iter()
            .map(|p| path.join(p))
            .find(|p| p.is_file())
            .ok_or_else(|| {
                Error::invalid(
                    &path.display().to_string(),
                    "(directory)",
                    "a directory is read as a Minari dataset, but it holds neither \
                     data/main_data.hdf5 nor main_data.hdf5",
                )
            })?
    } else {
        path.to_path_buf()
    };
    let file = path.display().to_string();
    let len = std::fs::metadata(&path).map_err(Error::io(&path))?.len();
    let f = hdf5_pure::File::open_streaming(&path).map_err(|e| h5err(&file, "(file)", e))?;
    read_file(Reader::new(f, file, len), opts)
}

/// [`read_d4rl_with`] on a file's bytes already in memory (`file` names it in errors): the same
/// layouts and checks, for a caller that holds the bytes (the fuzz targets, a download).
pub fn read_d4rl_bytes(bytes: Vec<u8>, file: &str, opts: ReadOptions) -> Result<D4rlArrays> {
    let len = bytes.len() as u64;
    let f = hdf5_pure::File::from_bytes(bytes).map_err(|e| h5err(file, "(file)", e))?;
    read_file(Reader::new(f, file.to_string(), len), opts)
}

/// A D4RL file, or a Minari episode file when it has no `observations`.
fn read_file(r: Reader, opts: ReadOptions) -> Result<D4rlArrays> {
    if !r.has("observations")
        && let Some(ids) = r.minari_episodes()?
    {
        return read_minari(&r, &ids, opts);
    }
    read_d4rl_layout(&r, opts)
}

fn read_d4rl_layout(r: &Reader, opts: ReadOptions) -> Result<D4rlArrays> {
    let file = &r.file;
    let (n_obs, obs_dim, observations) = r.f32s("observations")?;
    let (_, act_dim, actions) = r.f32s("actions")?;
    let (_, r_cols, rewards) = r.f32s("rewards")?;
    if r_cols != 1 {
        return Err(Error::invalid(
            file,
            "rewards",
            "expected one reward per row",
        ));
    }
    let next_observations = if opts.next_observations && r.has("next_observations") {
        let (_, d, v) = r.f32s("next_observations")?;
        if d != obs_dim {
            return Err(Error::invalid(
                file,
                "next_observations",
                format!("width {d}, observations have {obs_dim}"),
            ));
        }
        Some(v)
    } else {
        None
    };
    let opt = |key: &str| -> Result<Option<(usize, Vec<f64>)>> {
        if opts.infos && r.has(key) {
            let (_, d, v) = r.f64s(key)?;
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
        terminals: r.bools("terminals")?,
        timeouts: r.bools("timeouts")?,
        next_observations,
        qpos: opt("infos/qpos")?,
        qvel: opt("infos/qvel")?,
    };
    if n_obs != data.len() {
        return Err(Error::invalid(
            file,
            "observations",
            format!("{n_obs} rows, rewards have {}", data.len()),
        ));
    }
    Ok(data)
}

/// Minari's per-episode layout (see [`read_d4rl_with`]), episodes `ids`.
fn read_minari(r: &Reader, ids: &[u64], opts: ReadOptions) -> Result<D4rlArrays> {
    let file = &r.file;
    let mut d = D4rlArrays {
        obs_dim: 0,
        act_dim: 0,
        observations: Vec::new(),
        actions: Vec::new(),
        rewards: Vec::new(),
        terminals: Vec::new(),
        timeouts: Vec::new(),
        next_observations: opts.next_observations.then(Vec::new),
        qpos: None,
        qvel: None,
    };
    // Whether the first episode had infos/qpos and infos/qvel: every episode must agree.
    let mut infos: Option<bool> = None;
    for (e, id) in ids.iter().enumerate() {
        let g = format!("episode_{id}");
        let key = |k: &str| format!("{g}/{k}");
        let obs_key = key("observations");
        if !r.has(&obs_key) && r.f.group(&obs_key).is_ok() {
            return Err(Error::invalid(
                file,
                &obs_key,
                "a group: Dict and Tuple observation spaces are not supported (an array \
                 [T+1, d] is expected)",
            ));
        }
        let (n_obs, obs_dim, obs) = r.f32s(&obs_key)?;
        let (t, act_dim, act) = r.f32s(&key("actions"))?;
        let (n_rew, r_cols, rew) = r.f32s(&key("rewards"))?;
        let term = r.bools(&key("terminations"))?;
        let trunc = r.bools(&key("truncations"))?;
        if e == 0 {
            d.obs_dim = obs_dim;
            d.act_dim = act_dim;
        }
        let width = |k: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(Error::invalid(
                    file,
                    key(k),
                    format!("width {got}, the first episode's is {want}"),
                ))
            }
        };
        width("observations", obs_dim, d.obs_dim)?;
        width("actions", act_dim, d.act_dim)?;
        if r_cols != 1 {
            return Err(Error::invalid(
                file,
                key("rewards"),
                "expected one reward per row",
            ));
        }
        if n_obs != t + 1 {
            return Err(Error::invalid(
                file,
                &obs_key,
                format!("{n_obs} rows for {t} actions: Minari stores T+1 observations"),
            ));
        }
        for (k, n) in [
            ("rewards", n_rew),
            ("terminations", term.len()),
            ("truncations", trunc.len()),
        ] {
            if n != t {
                return Err(Error::invalid(
                    file,
                    key(k),
                    format!("{n} rows, the episode has {t} actions"),
                ));
            }
        }
        d.observations.extend_from_slice(&obs[..t * obs_dim]);
        if let Some(x) = d.next_observations.as_mut() {
            x.extend_from_slice(&obs[obs_dim..]);
        }
        d.actions.extend_from_slice(&act);
        d.rewards.extend_from_slice(&rew);
        d.terminals.extend_from_slice(&term);
        d.timeouts.extend_from_slice(&trunc);
        if !opts.infos {
            continue;
        }
        let (qp, qv) = (key("infos/qpos"), key("infos/qvel"));
        let here = r.has(&qp) && r.has(&qv);
        if *infos.get_or_insert(here) != here {
            return Err(Error::invalid(
                file,
                if here { &qp } else { &g },
                "infos/qpos and infos/qvel must be in every episode or in none",
            ));
        }
        if !here {
            continue;
        }
        for (k, slot) in [(qp, &mut d.qpos), (qv, &mut d.qvel)] {
            let (n, w, v) = r.f64s(&k)?;
            if n != t + 1 {
                return Err(Error::invalid(
                    file,
                    &k,
                    format!("{n} rows for {t} steps: Minari stores T+1 infos"),
                ));
            }
            let (sw, sv) = slot.get_or_insert_with(|| (w, Vec::new()));
            if *sw != w {
                return Err(Error::invalid(
                    file,
                    &k,
                    format!("width {w}, the first episode's is {sw}"),
                ));
            }
            sv.extend_from_slice(&v[..t * w]);
        }
    }
    Ok(d)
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

    /// The fuzzer's findings: corrupt shapes and datatypes that declare gigabytes in a 77 KB file
    /// are refused on the declaration, naming the dataset, before anything is allocated for them.
    #[test]
    fn corrupt_declared_sizes_are_refused_before_reading() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions/hdf5");
        let mut refused = 0;
        for e in std::fs::read_dir(&dir).expect("fuzz/regressions/hdf5") {
            let path = e.expect("entry").path();
            let bytes = std::fs::read(&path).expect("read");
            if let Err(e) = read_d4rl_bytes(bytes, "f.hdf5", ReadOptions::ALL) {
                refused += e.to_string().contains("declares more data than a file of") as usize;
            }
        }
        assert!(
            refused >= 5,
            "only {refused} files refused on their declared size"
        );
    }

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

    /// A Minari file: episodes 0, 2 and 10 (read in id order, not name order), the first
    /// terminated, the last truncated, each with `infos/qpos`/`qvel` of `T+1` rows.
    fn minari_file(p: &Path, break_it: Option<&str>) {
        let mut b = hdf5_pure::FileBuilder::new();
        for (id, t) in [(10u64, 1usize), (0, 3), (2, 2)] {
            let mut g = b.create_group(&format!("episode_{id}"));
            let base = id as f32 * 100.0;
            let obs_rows = if break_it == Some("obs-rows") && id == 2 {
                t
            } else {
                t + 1
            };
            let obs: Vec<f32> = (0..obs_rows * 2).map(|i| base + i as f32).collect();
            g.create_dataset("observations")
                .with_f32_data(&obs)
                .with_shape(&[obs_rows as u64, 2]);
            let act: Vec<f32> = (0..t).map(|i| base - i as f32).collect();
            g.create_dataset("actions")
                .with_f32_data(&act)
                .with_shape(&[t as u64, 1]);
            let rew: Vec<f32> = (0..t).map(|i| base + 0.5 * i as f32).collect();
            g.create_dataset("rewards").with_f32_data(&rew);
            let last = |on: bool| -> Vec<u8> { (0..t).map(|i| (on && i + 1 == t) as u8).collect() };
            g.create_dataset("terminations")
                .with_u8_data(&last(id == 0));
            g.create_dataset("truncations")
                .with_u8_data(&last(id == 10));
            if !(break_it == Some("infos") && id == 2) {
                let mut inf = g.create_group("infos");
                let qpos: Vec<f64> = (0..(t + 1) * 2)
                    .map(|i| base as f64 + i as f64 * 1e-2)
                    .collect();
                inf.create_dataset("qpos")
                    .with_f64_data(&qpos)
                    .with_shape(&[t as u64 + 1, 2]);
                let qvel: Vec<f64> = (0..=t).map(|i| -(i as f64)).collect();
                inf.create_dataset("qvel")
                    .with_f64_data(&qvel)
                    .with_shape(&[t as u64 + 1, 1]);
                g.add_group(inf.finish());
            }
            b.add_group(g.finish());
        }
        b.write(p).unwrap();
    }

    #[test]
    fn minari_episodes_become_d4rl_rows() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("ds").join("data");
        std::fs::create_dir_all(&data).unwrap();
        let p = data.join("main_data.hdf5");
        minari_file(&p, None);
        // The file, and the Minari dataset directory holding it, read the same.
        let d = read_d4rl(&p).unwrap();
        assert_eq!(read_d4rl(&dir.path().join("ds")).unwrap(), d);
        assert_eq!((d.obs_dim, d.act_dim, d.len()), (2, 1, 6));
        // Episode 0 (3 steps), then 2 (2 steps), then 10 (1 step).
        assert_eq!(
            d.observations,
            [0., 1., 2., 3., 4., 5., 200., 201., 202., 203., 1000., 1001.]
        );
        assert_eq!(
            d.next_observations.as_deref().unwrap(),
            [2., 3., 4., 5., 6., 7., 202., 203., 204., 205., 1002., 1003.]
        );
        assert_eq!(d.actions, [0., -1., -2., 200., 199., 1000.]);
        assert_eq!(d.rewards, [0., 0.5, 1., 200., 200.5, 1000.]);
        assert_eq!(d.terminals, [false, false, true, false, false, false]);
        assert_eq!(d.timeouts, [false, false, false, false, false, true]);
        let (w, qpos) = d.qpos.clone().unwrap();
        assert_eq!(w, 2);
        assert_eq!(qpos.len(), 12);
        assert_eq!(&qpos[6..8], [200.0, 200.01]);
        assert_eq!(
            d.qvel.clone().unwrap(),
            (1, vec![0., -1., -2., 0., -1., 0.])
        );
        d.validate("main_data.hdf5", None).unwrap();
        // Without the optional arrays.
        let lean = read_d4rl_with(
            &p,
            ReadOptions {
                next_observations: false,
                infos: false,
            },
        )
        .unwrap();
        assert!(lean.next_observations.is_none() && lean.qpos.is_none());
        assert_eq!(lean.observations, d.observations);
    }

    #[test]
    fn bad_minari_files_name_the_episode() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.hdf5");
        minari_file(&p, Some("obs-rows"));
        let e = read_d4rl(&p).unwrap_err().to_string();
        assert!(
            e.contains("m.hdf5") && e.contains("episode_2/observations"),
            "{e}"
        );
        minari_file(&p, Some("infos"));
        let e = read_d4rl(&p).unwrap_err().to_string();
        assert!(
            e.contains("episode_2") && e.contains("every episode"),
            "{e}"
        );
        // Without infos asked for, the same file reads.
        let ok = read_d4rl_with(
            &p,
            ReadOptions {
                next_observations: true,
                infos: false,
            },
        );
        assert!(ok.is_ok());
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = read_d4rl(&empty).unwrap_err().to_string();
        assert!(e.contains("main_data.hdf5"), "{e}");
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
