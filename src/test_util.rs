//! Helpers shared by the unit tests of several modules: exact numbers written briefly, dataset
//! tuples built in one call, and the fixture texts the crate ships.

use crate::mdp::Sample;
use crate::num::{Rational, Scalar, parse_rational};

/// The rational `p/d`.
pub(crate) fn q(p: i64, d: i64) -> Rational {
    Rational::new(p.into(), d.into())
}

/// The rational written `s` (`"p/q"` or a decimal), read as a fixture's numbers are.
pub(crate) fn q_str(s: &str) -> Rational {
    parse_rational(s).unwrap()
}

/// The dataset tuple `(s, a, r, s')`.
pub(crate) fn sample<S: Scalar>(s: usize, a: usize, r: S, next: usize) -> Sample<S> {
    Sample { s, a, r, next }
}

/// `(name, text)` of every built-in example, then of every `.json` file under `fixtures/{sub}`
/// (recursively, sorted by path).
pub(crate) fn fixture_texts(sub: &str) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = crate::examples::list()
        .into_iter()
        .map(|(n, _)| (n.to_string(), crate::examples::get(n).unwrap().to_string()))
        .collect();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(sub);
    let mut files = Vec::new();
    let mut stack = vec![root];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "json") {
                files.push(p);
            }
        }
    }
    files.sort();
    for p in files {
        let text = std::fs::read_to_string(&p).unwrap();
        out.push((p.display().to_string(), text));
    }
    out
}
