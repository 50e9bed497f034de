//! The fuzz corpora and every input the fuzzer ever found (`fuzz/corpus/TARGET/`,
//! `fuzz/regressions/TARGET/`), replayed through the fuzz targets' own code
//! (`fuzz/src/targets.rs`) under the same live-heap bound (`fuzz/src/bound.rs`), without AFL: a
//! regression that panics, aborts on the bound or hangs fails the README's test command.
//! `docs/fuzzing.md` says how to fuzz further and how a finding becomes a file here.

#[path = "../fuzz/src/bound.rs"]
mod bound;
#[path = "../fuzz/src/targets.rs"]
mod targets;

#[global_allocator]
static ALLOC: bound::Bounded = bound::Bounded;

use std::path::{Path, PathBuf};

/// The files of `fuzz/{corpus,regressions}/target/`, sorted; the corpus must not be empty.
fn inputs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut out = Vec::new();
    for kind in ["corpus", "regressions"] {
        let dir = root.join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries {
            let p = e.expect("directory entry").path();
            if p.is_file() && p.file_name().is_some_and(|n| n != "README.md") {
                out.push(p);
            }
        }
    }
    out.sort();
    assert!(
        out.iter().any(|p| p.starts_with(root.join("corpus"))),
        "fuzz/corpus/{target}/ is empty"
    );
    out
}

/// Runs `body` on every input of `target`; a panic names the file.
fn replay(target: &str, body: fn(&[u8])) {
    for p in inputs(target) {
        let bytes = std::fs::read(&p).expect("read a corpus file");
        let r = std::panic::catch_unwind(|| body(&bytes));
        assert!(r.is_ok(), "{target}: {} panicked", p.display());
    }
}

#[test]
fn fixture_corpus() {
    replay("fixture", targets::fixture);
}

#[test]
fn drn_corpus() {
    replay("drn", targets::drn);
}

#[test]
fn lp_certificate_corpus() {
    replay("lp_certificate", targets::lp_certificate);
}

#[test]
fn hdf5_corpus() {
    replay("hdf5", targets::hdf5);
}

#[cfg(feature = "deep")]
#[test]
fn safetensors_corpus() {
    replay("safetensors", targets::safetensors);
}
