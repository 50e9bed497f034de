//! The `luc-mdp/1` JSON fixture format (documented in `fixtures/README.md`): parsing and validation.
//!
//! Parsing happens in two stages. serde (through `serde_path_to_error`) checks the shape and reports
//! the path of a field of the wrong type; [`build`] then checks the meaning (indices in range, rows of
//! the right length, probabilities, γ, ζ ≥ 0, the dataset against a deterministic `M`) and reports
//! the path and the offending values, e.g. `transitions[3][1]: probabilities sum to 7/10`.

use super::linear::{self, LinearMdp};
use super::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use crate::error::{Error, Result};
use crate::num::{Num, Rational, Scalar, parse_rational};
use crate::uncertainty;
use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};
use std::collections::HashMap;
use std::fmt;
use std::path::Path;

/// The format tag every fixture must carry.
pub const FORMAT: &str = "luc-mdp/1";

/// A number as written: a JSON integer or float, or a string `"p/q"` / `"0.25"` read exactly, or
/// what was wrong with it. 16 bytes: a fixture of 10⁶ states × 4 actions holds millions.
#[derive(Clone, Debug)]
pub enum RawNum {
    /// A JSON integer (exact).
    Int(i64),
    /// A JSON number with a fraction or exponent (makes the fixture `f64`).
    Float(f64),
    /// A string `"p/q"`, `"0.25"`, or an integer beyond `i64` (exact).
    Exact(Box<Rational>),
    /// Not a valid number: the message.
    Bad(Box<str>),
}

impl RawNum {
    pub fn is_float(&self) -> bool {
        matches!(self, RawNum::Float(_))
    }
    /// The number in the check's arithmetic, or the message saying why it is not one.
    pub fn to_scalar<S: Scalar>(&self) -> std::result::Result<S, &str> {
        Ok(match self {
            RawNum::Int(i) if S::EXACT => {
                S::from_num(&Num::Exact(Rational::from_integer((*i).into())))
            }
            RawNum::Int(i) => S::from_num(&Num::Float(*i as f64)),
            RawNum::Float(f) => S::from_num(&Num::Float(*f)),
            RawNum::Exact(r) if S::EXACT => S::from_num(&Num::Exact((**r).clone())),
            RawNum::Exact(r) => {
                let f = crate::num::rational_to_f64(r);
                if !f.is_finite() {
                    return Err(
                        "number too large for f64 (a float elsewhere in the fixture makes the check run in f64)",
                    );
                }
                S::from_num(&Num::Float(f))
            }
            RawNum::Bad(m) => return Err(m),
        })
    }
}

impl<'de> Deserialize<'de> for RawNum {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawNum;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a string \"p/q\"")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<RawNum, E> {
                Ok(match i64::try_from(v) {
                    Ok(i) => RawNum::Int(i),
                    Err(_) => RawNum::Exact(Box::new(Rational::from_integer(v.into()))),
                })
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<RawNum, E> {
                Ok(RawNum::Int(v))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<RawNum, E> {
                if v.is_finite() {
                    Ok(RawNum::Float(v))
                } else {
                    Ok(RawNum::Bad(format!("{v} is not a finite number").into()))
                }
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<RawNum, E> {
                let low = v.trim().to_ascii_lowercase();
                if ["nan", "inf", "+inf", "-inf", "infinity", "-infinity"].contains(&low.as_str()) {
                    let msg = format!("`{v}`: NaN and infinities are not allowed");
                    return Ok(RawNum::Bad(msg.into()));
                }
                Ok(match parse_rational(v) {
                    Ok(r) => RawNum::Exact(Box::new(r)),
                    Err(m) => RawNum::Bad(m.into()),
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A state or action: an index, or a name from `states` / `actions`.
#[derive(Clone, Debug)]
pub enum Ref {
    Index(u64),
    Name(Box<str>),
    Bad(Box<str>),
}

impl<'de> Deserialize<'de> for Ref {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Ref;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an index or a name")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Ref, E> {
                Ok(Ref::Index(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Ref, E> {
                Ok(Ref::Bad(format!("index {v} is negative").into()))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Ref, E> {
                Ok(Ref::Bad(format!("index {v} is not an integer").into()))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<Ref, E> {
                Ok(Ref::Name(v.into()))
            }
        }
        d.deserialize_any(V)
    }
}

/// `"states": 5` or `"states": ["s0", ...]`.
#[derive(Clone, Debug)]
pub enum Labels {
    Count(u64),
    Names(Vec<String>),
}

impl<'de> Deserialize<'de> for Labels {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Labels;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a count or a list of names")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Labels, E> {
                Ok(Labels::Count(v))
            }
            fn visit_seq<A: de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Labels, A::Error> {
                let mut names = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 16));
                while let Some(n) = seq.next_element::<String>()? {
                    names.push(n);
                }
                Ok(Labels::Names(names))
            }
        }
        d.deserialize_any(V)
    }
}

/// A table with one row per state (`[[...], [...]]`), stored flat: one allocation for the cells,
/// not one per row (a 10⁶-state fixture has 10⁶ rows in each of its tables).
#[derive(Clone, Debug)]
pub struct Rows<T> {
    pub cells: Vec<T>,
    /// Row `i` is `cells[ends[i-1]..ends[i]]` (`ends[-1] = 0`).
    pub ends: Vec<usize>,
}

impl<T> Default for Rows<T> {
    fn default() -> Self {
        Rows {
            cells: Vec::new(),
            ends: Vec::new(),
        }
    }
}

impl<T> Rows<T> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.ends.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }
    pub fn row(&self, i: usize) -> &[T] {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        &self.cells[start..self.ends[i]]
    }
    pub fn iter(&self) -> impl Iterator<Item = &[T]> + '_ {
        (0..self.len()).map(|i| self.row(i))
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Rows<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Outer<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for Outer<T> {
            type Value = Rows<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of rows")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Rows<T>, A::Error> {
                let mut rows = Rows::default();
                while seq.next_element_seed(Row(&mut rows.cells))?.is_some() {
                    rows.ends.push(rows.cells.len());
                }
                Ok(rows)
            }
        }
        /// One row, appended to the cells (serde_path_to_error still tracks `[i][j]`).
        struct Row<'a, T>(&'a mut Vec<T>);
        impl<'de, T: Deserialize<'de>> de::DeserializeSeed<'de> for Row<'_, T> {
            type Value = ();
            fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
                d.deserialize_seq(self)
            }
        }
        impl<'de, T: Deserialize<'de>> Visitor<'de> for Row<'_, T> {
            type Value = ();
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a row (an array)")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<(), A::Error> {
                while let Some(x) = seq.next_element::<T>()? {
                    self.0.push(x);
                }
                Ok(())
            }
        }
        d.deserialize_seq(Outer(std::marker::PhantomData))
    }
}

/// `"uncertainty": {"kind": "bellman_gap", "f": [[...]], ...}` (Eq. 4), or
/// `{"kind": "elliptical", "beta": β, "lambda": λ}` (PEVI's `β·‖φ‖_{Λ⁻¹}`, needs `features`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawUncertainty {
    pub kind: String,
    /// [`bellman_gap`] The value function `f(s,a)`, one row per state.
    pub f: Option<Rows<RawNum>>,
    /// [`elliptical`] The scale β (default 1).
    pub beta: Option<RawNum>,
    /// [`elliptical`] The ridge λ of `Λ = λI + Σ_D φφᵀ` (default 1).
    pub lambda: Option<RawNum>,
    /// `"policy"` (default): `V(s') = Σ π(a'|s') f(s',a')`; `"max"`: `V(s') = max_a f(s',a)`.
    pub backup: Option<String>,
    /// `"known"` (default): `T` and `T̂` share `r`; `"empirical"`: `T̂` uses the dataset's mean reward.
    pub reward: Option<String>,
    /// ζ at pairs absent from D: `"zero_model"` (default: `P̂ = 0`, `r̂ = 0`) or a number.
    pub unvisited: Option<RawUnvisited>,
}

#[derive(Clone, Debug)]
pub enum RawUnvisited {
    ZeroModel,
    Value(RawNum),
}

impl<'de> Deserialize<'de> for RawUnvisited {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        match &v {
            serde_json::Value::String(s) if s == "zero_model" => Ok(RawUnvisited::ZeroModel),
            _ => RawNum::deserialize(v)
                .map(RawUnvisited::Value)
                .map_err(de::Error::custom),
        }
    }
}

/// `P(·|s,a)` as written: `[[s', p], ...]`.
pub type Distribution = Vec<(Ref, RawNum)>;

/// The fixture as written, before validation.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFixture {
    pub format: String,
    pub name: Option<String>,
    pub description: Option<String>,
    pub gamma: RawNum,
    pub states: Labels,
    pub actions: Labels,
    pub next: Option<Rows<Ref>>,
    /// Per state, per action, a distribution `[[s', p], ...]`.
    pub transitions: Option<Rows<Distribution>>,
    pub reward: Option<Rows<RawNum>>,
    /// Linear MDPs: `φ(s,a) ∈ ℝ^d`, per state, per action.
    pub features: Option<Rows<Vec<RawNum>>>,
    /// Linear MDPs: `μ(s') ∈ ℝ^d` per state, giving `P(s'|s,a) = ⟨φ(s,a), μ(s')⟩`.
    pub mu: Option<Rows<RawNum>>,
    /// Linear MDPs: `θ ∈ ℝ^d`, giving `r(s,a) = ⟨φ(s,a), θ⟩`.
    pub theta: Option<Vec<RawNum>>,
    #[serde(default)]
    pub dataset: Vec<(Ref, Ref, RawNum, Ref)>,
    pub zeta: Option<Rows<RawNum>>,
    pub uncertainty: Option<RawUncertainty>,
    pub policy: Rows<RawNum>,
    pub threshold: Option<RawNum>,
    /// The trajectory length up to which Lemma 2 and Proposition 3 are checked.
    pub horizon: Option<u64>,
    /// `"first"` (default) or `"first_and_next"`: what "s ∈ D" means.
    pub dataset_states: Option<String>,
}

/// A validated fixture in the arithmetic its numbers call for.
#[derive(Clone, Debug)]
pub enum AnyInstance {
    Exact(Instance<Rational>),
    Float(Instance<f64>),
}

impl AnyInstance {
    /// Wraps an instance of either arithmetic.
    pub fn from_instance<S: Scalar>(inst: Instance<S>) -> AnyInstance {
        let b: Box<dyn std::any::Any> = Box::new(inst);
        match b.downcast::<Instance<Rational>>() {
            Ok(r) => AnyInstance::Exact(*r),
            Err(b) => match b.downcast::<Instance<f64>>() {
                Ok(f) => AnyInstance::Float(*f),
                // `Scalar` has exactly these two implementations.
                Err(_) => unreachable!("a Scalar other than Rational and f64"),
            },
        }
    }

    pub fn name(&self) -> &str {
        match self {
            AnyInstance::Exact(i) => &i.name,
            AnyInstance::Float(i) => &i.name,
        }
    }
}

/// Reads and validates a fixture file. `file` in errors is the path as given.
pub fn load(path: &Path) -> Result<AnyInstance> {
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("fixture")
        .to_string();
    let file = path.display().to_string();
    let raw = parse_raw(&text, &file)?;
    // The text is not needed to validate: free it before the tables are built.
    drop(text);
    build_any(raw, &file, &stem)
}

/// Parses and validates fixture text; `file` names it in errors, `default_name` is used when the
/// fixture has no `name`.
pub fn parse(text: &str, file: &str, default_name: &str) -> Result<AnyInstance> {
    let raw = parse_raw(text, file)?;
    build_any(raw, file, default_name)
}

/// Stage one: JSON shape.
pub fn parse_raw(text: &str, file: &str) -> Result<RawFixture> {
    // Fast path: plain serde_json. Tracking the path of every value costs a third of the time of
    // a large fixture, so it is done only to explain an error, by parsing again.
    let mut de = serde_json::Deserializer::from_str(text);
    if let Ok(raw) = RawFixture::deserialize(&mut de)
        && de.end().is_ok()
        && raw.format == FORMAT
    {
        return Ok(raw);
    }
    drop(de);
    // Check the format tag first, so a file of another format is named as such.
    let mut de = serde_json::Deserializer::from_str(text);
    match serde_path_to_error::deserialize::<_, RawFixture>(&mut de) {
        Ok(raw) => {
            de.end().map_err(|e| Error::Parse {
                file: file.into(),
                path: position(&e),
                msg: "trailing characters after the fixture's JSON value".into(),
            })?;
            if raw.format != FORMAT {
                return Err(Error::invalid(
                    file,
                    "format",
                    format!("unknown format `{}` (expected `{FORMAT}`)", raw.format),
                ));
            }
            Ok(raw)
        }
        Err(e) => {
            // A wrong format tag is the more useful message even if other fields are off.
            if let Ok(serde_json::Value::Object(map)) =
                serde_json::from_str::<serde_json::Value>(text)
            {
                match map.get("format") {
                    Some(serde_json::Value::String(f)) if f != FORMAT => {
                        return Err(Error::invalid(
                            file,
                            "format",
                            format!("unknown format `{f}` (expected `{FORMAT}`)"),
                        ));
                    }
                    None => {
                        return Err(Error::invalid(
                            file,
                            "format",
                            "missing field (expected `luc-mdp/1`)",
                        ));
                    }
                    _ => {}
                }
            }
            let path = e.path().to_string();
            let inner = e.into_inner();
            if inner.is_syntax() || inner.is_eof() {
                // Not a field's fault: name the position in the text.
                return Err(Error::Parse {
                    file: file.into(),
                    path: position(&inner),
                    msg: format!("invalid JSON: {}", strip_position(&inner)),
                });
            }
            Err(Error::Parse {
                file: file.into(),
                path: if path == "." { "(root)".into() } else { path },
                msg: inner.to_string(),
            })
        }
    }
}

/// `line L, column C` of a serde_json error.
fn position(e: &serde_json::Error) -> String {
    format!("line {}, column {}", e.line(), e.column())
}

/// A serde_json error's message without its trailing ` at line L column C`.
fn strip_position(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    full.strip_suffix(&suffix)
        .map(str::to_string)
        .unwrap_or(full)
}

/// Whether any number in the fixture is a float (then the check runs in `f64`).
fn has_float(raw: &RawFixture) -> bool {
    let f = |n: &RawNum| n.is_float();
    let rows = |m: &Option<Rows<RawNum>>| m.iter().any(|r| r.cells.iter().any(f));
    f(&raw.gamma)
        || raw
            .transitions
            .iter()
            .flat_map(|t| &t.cells)
            .flatten()
            .any(|(_, p)| f(p))
        || rows(&raw.reward)
        || raw.dataset.iter().any(|t| f(&t.2))
        || rows(&raw.zeta)
        || raw.uncertainty.as_ref().is_some_and(|u| {
            // The elliptical bonus has a square root: it is computed, and checked, in f64.
            u.kind == "elliptical"
                || u.f.iter().any(|t| t.cells.iter().any(f))
                || matches!(&u.unvisited, Some(RawUnvisited::Value(v)) if f(v))
        })
        || raw.features.iter().flat_map(|t| &t.cells).flatten().any(f)
        || rows(&raw.mu)
        || raw.theta.iter().flatten().any(f)
        || raw.policy.cells.iter().any(f)
        || raw.threshold.as_ref().is_some_and(f)
}

/// Stage two: meaning, in exact arithmetic when every number is exact.
pub fn build_any(raw: RawFixture, file: &str, default_name: &str) -> Result<AnyInstance> {
    if has_float(&raw) {
        build::<f64>(raw, file, default_name).map(AnyInstance::Float)
    } else {
        build::<Rational>(raw, file, default_name).map(AnyInstance::Exact)
    }
}

struct Ctx<'a> {
    file: &'a str,
}

/// Paths are formatted only on an error: a 10⁶-state fixture has 10⁷ cells.
impl Ctx<'_> {
    fn err(&self, path: impl Into<String>, msg: impl Into<String>) -> Error {
        Error::invalid(self.file, path, msg)
    }
    fn num<S: Scalar>(&self, n: &RawNum, path: impl FnOnce() -> String) -> Result<S> {
        n.to_scalar().map_err(|m| self.err(path(), m))
    }
    fn nonneg<S: Scalar>(
        &self,
        n: &RawNum,
        path: impl FnOnce() -> String,
        what: &str,
    ) -> Result<S> {
        // The path is needed by at most one of the two errors.
        let mut path = Some(path);
        let mut take = || path.take().map_or_else(String::new, |p| p());
        let v: S = self.num(n, &mut take)?;
        if v < S::zero() {
            return Err(self.err(take(), format!("{what} {} is negative", v.show())));
        }
        Ok(v)
    }
    fn resolve(
        &self,
        r: &Ref,
        names: &Names,
        path: impl FnOnce() -> String,
        what: &str,
    ) -> Result<usize> {
        match r {
            Ref::Index(i) => {
                if (*i as usize) < names.len() && *i <= u32::MAX as u64 {
                    Ok(*i as usize)
                } else {
                    Err(self.err(
                        path(),
                        format!("{what} index {i} out of range (there are {})", names.len()),
                    ))
                }
            }
            Ref::Name(n) => names
                .find(n)
                .ok_or_else(|| self.err(path(), format!("unknown {what} `{n}`"))),
            Ref::Bad(m) => Err(self.err(path(), format!("{what}: {m}"))),
        }
    }
}

/// FNV-1a: the name table hashes 10⁶ short strings; SipHash's resistance to adversarial keys buys
/// nothing for a local file (a collision attack only slows the lookup down).
#[derive(Default)]
struct Fnv(u64);

impl std::hash::Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        let mut h = if self.0 == 0 {
            0xcbf2_9ce4_8422_2325
        } else {
            self.0
        };
        for &b in bytes {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
        self.0 = h;
    }
}

type NameMap<'r> = HashMap<&'r str, usize, std::hash::BuildHasherDefault<Fnv>>;

/// State or action labels, with a constant-time lookup by name (a fixture of 10⁶ named states
/// makes 10⁶ lookups; a linear search would be quadratic).
struct Names<'r> {
    list: Vec<String>,
    /// Explicit names: name → index. `None` for a count, whose names are `{prefix}{i}`.
    index: Option<NameMap<'r>>,
    prefix: &'static str,
}

impl Names<'_> {
    fn len(&self) -> usize {
        self.list.len()
    }
    fn find(&self, name: &str) -> Option<usize> {
        match &self.index {
            Some(m) => m.get(name).copied(),
            None => {
                let i: usize = name.strip_prefix(self.prefix)?.parse().ok()?;
                (i < self.list.len() && self.list[i] == name).then_some(i)
            }
        }
    }
}

fn labels<'r>(l: &'r Labels, prefix: &'static str, ctx: &Ctx, field: &str) -> Result<Names<'r>> {
    let (list, index) = match l {
        Labels::Count(n) => {
            if *n > u32::MAX as u64 {
                return Err(ctx.err(field, format!("{n} is too many")));
            }
            (
                (0..*n).map(|i| format!("{prefix}{i}")).collect::<Vec<_>>(),
                None,
            )
        }
        Labels::Names(v) => {
            let mut seen = NameMap::with_capacity_and_hasher(v.len(), Default::default());
            for (i, n) in v.iter().enumerate() {
                if n.is_empty() || n.chars().any(|c| c.is_control()) {
                    return Err(ctx.err(
                        format!("{field}[{i}]"),
                        format!("name {n:?} is empty or has a control character"),
                    ));
                }
                if let Some(j) = seen.insert(n.as_str(), i) {
                    return Err(ctx.err(
                        format!("{field}[{i}]"),
                        format!("duplicate name `{n}` (also at {field}[{j}])"),
                    ));
                }
            }
            (v.clone(), Some(seen))
        }
    };
    if list.is_empty() {
        return Err(ctx.err(field, "must not be empty"));
    }
    Ok(Names {
        list,
        index,
        prefix,
    })
}

/// `has 3 entries, expected 2 (one entry per action)`.
fn len_msg(len: usize, expected: u64, what: &str) -> String {
    let noun = if len == 1 { "entry" } else { "entries" };
    format!("has {len} {noun}, expected {expected} ({what})")
}

fn check_len(
    len: usize,
    n: usize,
    path: impl FnOnce() -> String,
    what: &str,
    ctx: &Ctx,
) -> Result<()> {
    if len != n {
        return Err(ctx.err(path(), len_msg(len, n as u64, what)));
    }
    Ok(())
}

/// Reads an `n × m` table of numbers.
fn table<S: Scalar>(
    rows: &Rows<RawNum>,
    n: usize,
    m: usize,
    field: &str,
    ctx: &Ctx,
    nonneg: Option<&str>,
) -> Result<Vec<S>> {
    check_len(rows.len(), n, || field.into(), "one row per state", ctx)?;
    let mut out = Vec::with_capacity(n * m);
    for (s, row) in rows.iter().enumerate() {
        check_len(
            row.len(),
            m,
            || format!("{field}[{s}]"),
            "one entry per action",
            ctx,
        )?;
        for (a, x) in row.iter().enumerate() {
            let q = || format!("{field}[{s}][{a}]");
            out.push(match nonneg {
                Some(w) => ctx.nonneg(x, q, w)?,
                None => ctx.num(x, q)?,
            });
        }
    }
    Ok(out)
}

fn check_sums_to_one<S: Scalar>(
    sum: &S,
    path: impl FnOnce() -> String,
    ctx: &Ctx,
    what: &str,
) -> Result<()> {
    let ok = if S::EXACT {
        *sum == S::one()
    } else {
        (sum.as_f64() - 1.0).abs() <= 1e-9
    };
    if !ok {
        return Err(ctx.err(
            path(),
            if S::EXACT {
                format!("{what} sum to {}", sum.show())
            } else {
                // `show` rounds to 7 digits, which can print a sum that is off by 1e-7 as 1.
                format!("{what} sum to {} (more than 1e-9 from 1)", sum.as_f64())
            },
        ));
    }
    Ok(())
}

/// Validates a raw fixture and builds the instance.
pub fn build<S: Scalar>(
    mut raw: RawFixture,
    file: &str,
    default_name: &str,
) -> Result<Instance<S>> {
    let ctx = Ctx { file };
    let gamma: S = ctx.num(&raw.gamma, || "gamma".into())?;
    if gamma < S::zero() || gamma >= S::one() {
        return Err(ctx.err("gamma", format!("γ = {} is outside [0, 1)", gamma.show())));
    }
    // A count allocates one name per state (action): check it against `policy`, which must have
    // one row per state and one entry per action, first, so `"states": 1000000000` fails at once.
    if let Labels::Count(k) = raw.states
        && k <= u32::MAX as u64
        && k as usize > raw.policy.len()
    {
        let msg = len_msg(raw.policy.len(), k, "one row per state");
        return Err(ctx.err("policy", msg));
    }
    let states = labels(&raw.states, "s", &ctx, "states")?;
    if let Labels::Count(k) = raw.actions
        && k <= u32::MAX as u64
    {
        let rows = raw.policy.len();
        check_len(
            rows,
            states.len(),
            || "policy".into(),
            "one row per state",
            &ctx,
        )?;
        if let Some((s, row)) = raw
            .policy
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() < k as usize)
        {
            let msg = len_msg(row.len(), k, "one entry per action");
            return Err(ctx.err(format!("policy[{s}]"), msg));
        }
    }
    let actions = labels(&raw.actions, "a", &ctx, "actions")?;
    let (n, m) = (states.len(), actions.len());
    if n.checked_mul(m).is_none_or(|k| k > u32::MAX as usize) {
        return Err(ctx.err("states", "the state-action table is too large"));
    }

    let linear = linear_parts::<S>(
        (raw.features.take(), raw.mu.take(), raw.theta.take()),
        n,
        m,
        &ctx,
    )?;
    let reward = match (&raw.reward, linear.as_ref().and_then(|l| l.rewards())) {
        (Some(_), Some(_)) => {
            return Err(ctx.err("theta", "give either `reward` or `theta`, not both"));
        }
        (Some(r), None) => Some(table(r, n, m, "reward", &ctx, None)?),
        (None, r) => r,
    };
    raw.reward = None;

    // Each raw table is taken out of `raw` and dropped once converted, to bound the peak memory.
    let (next, transitions) = (raw.next.take(), raw.transitions.take());
    let from_mu = linear.as_ref().is_some_and(|l| l.mu.is_some());
    let given = [next.is_some(), transitions.is_some(), from_mu];
    if given.iter().filter(|&&g| g).count() > 1 {
        let field = if from_mu { "mu" } else { "transitions" };
        return Err(ctx.err(
            field,
            "give one of `next` (deterministic), `transitions` or `mu` (linear), not several",
        ));
    }
    let mdp = match (&next, &transitions) {
        (Some(_), Some(_)) => unreachable!("rejected above"),
        (None, None) if from_mu => {
            let l = linear.as_ref().expect("from_mu");
            let rows = l.kernel(1e-9).map_err(|e| match e {
                linear::KernelError::Negative { s, a, next, p } => ctx.err(
                    format!("mu[{next}]"),
                    format!(
                        "P({}|{},{}) = ⟨φ({},{}), μ({})⟩ = {} is negative",
                        states.list[next],
                        states.list[s],
                        actions.list[a],
                        states.list[s],
                        actions.list[a],
                        states.list[next],
                        p.show()
                    ),
                ),
                linear::KernelError::Sum { s, a, sum } => {
                    let (sn, an) = (&states.list[s], &actions.list[a]);
                    ctx.err(
                        format!("features[{s}][{a}]"),
                        if S::EXACT {
                            format!("P(·|{sn},{an}) = ⟨φ({sn},{an}), μ(·)⟩ sums to {}", sum.show())
                        } else {
                            format!(
                                "P(·|{sn},{an}) = ⟨φ({sn},{an}), μ(·)⟩ sums to {} (more than 1e-9 from 1)",
                                sum.as_f64()
                            )
                        },
                    )
                }
            })?;
            TabularMdp::stochastic(
                states.list.clone(),
                actions.list.clone(),
                gamma.clone(),
                rows,
                reward,
            )
        }
        (None, None) => {
            return Err(ctx.err(
                "next",
                "missing: give `next` (deterministic M), `transitions` or `mu` (linear)",
            ));
        }
        (Some(next), None) => {
            check_len(next.len(), n, || "next".into(), "one row per state", &ctx)?;
            let mut tab = Vec::with_capacity(n * m);
            for (s, row) in next.iter().enumerate() {
                let p = || format!("next[{s}]");
                check_len(row.len(), m, p, "one successor per action", &ctx)?;
                for (a, r) in row.iter().enumerate() {
                    let p = || format!("next[{s}][{a}]");
                    tab.push(ctx.resolve(r, &states, p, "state")? as u32);
                }
            }
            TabularMdp::deterministic(
                states.list.clone(),
                actions.list.clone(),
                gamma.clone(),
                tab,
                reward,
            )
        }
        (None, Some(tr)) => {
            check_len(
                tr.len(),
                n,
                || "transitions".into(),
                "one row per state",
                &ctx,
            )?;
            let mut rows = Vec::with_capacity(n * m);
            for (s, row) in tr.iter().enumerate() {
                check_len(
                    row.len(),
                    m,
                    || format!("transitions[{s}]"),
                    "one distribution per action",
                    &ctx,
                )?;
                for (a, dist) in row.iter().enumerate() {
                    let p = || format!("transitions[{s}][{a}]");
                    if dist.is_empty() {
                        return Err(ctx.err(p(), "empty distribution"));
                    }
                    let mut acc: Vec<(u32, S)> = Vec::with_capacity(dist.len());
                    let mut sum = S::zero();
                    for (k, (t, pr)) in dist.iter().enumerate() {
                        let t = ctx.resolve(t, &states, || format!("{}[{k}][0]", p()), "state")?;
                        let pr: S = ctx.nonneg(pr, || format!("{}[{k}][1]", p()), "probability")?;
                        sum += &pr;
                        if pr > S::zero() {
                            acc.push((t as u32, pr));
                        }
                    }
                    check_sums_to_one(&sum, p, &ctx, "probabilities")?;
                    // Merge repeated successors (sort, then sum runs: no quadratic search).
                    acc.sort_by_key(|e| e.0);
                    let mut merged: Vec<(u32, S)> = Vec::with_capacity(acc.len());
                    for (t, pr) in acc {
                        match merged.last_mut() {
                            Some(e) if e.0 == t => e.1 += &pr,
                            _ => merged.push((t, pr)),
                        }
                    }
                    rows.push(merged);
                }
            }
            TabularMdp::stochastic(
                states.list.clone(),
                actions.list.clone(),
                gamma.clone(),
                rows,
                reward,
            )
        }
    };

    drop((next, transitions));

    let mut dataset = Vec::with_capacity(raw.dataset.len());
    for (i, (s, a, r, s2)) in raw.dataset.iter().enumerate() {
        let s = ctx.resolve(s, &states, || format!("dataset[{i}][0]"), "state")?;
        let a = ctx.resolve(a, &actions, || format!("dataset[{i}][1]"), "action")?;
        let r: S = ctx.num(r, || format!("dataset[{i}][2]"))?;
        let s2 = ctx.resolve(s2, &states, || format!("dataset[{i}][3]"), "state")?;
        if let Some(t) = mdp.next(s, a) {
            if t != s2 {
                return Err(ctx.err(
                    format!("dataset[{i}][3]"),
                    format!(
                        "successor `{}` contradicts the deterministic M({}, {}) = `{}`",
                        states.list[s2], states.list[s], actions.list[a], states.list[t]
                    ),
                ));
            }
        } else if !mdp.support(s, a).contains(&(s2 as u32)) {
            return Err(ctx.err(
                format!("dataset[{i}][3]"),
                format!(
                    "successor `{}` has probability 0 under P(·|{}, {})",
                    states.list[s2], states.list[s], actions.list[a]
                ),
            ));
        }
        // The tuple's reward is r(s,a) itself when the fixture gives the reward table.
        if let Some(table) = &mdp.reward
            && r.identity_eq(&table[s * m + a], 1e-9) != crate::num::Tri::True
        {
            return Err(ctx.err(
                format!("dataset[{i}][2]"),
                format!(
                    "reward {} contradicts the fixture's reward r({}, {}) = {}",
                    r.show(),
                    states.list[s],
                    actions.list[a],
                    table[s * m + a].show()
                ),
            ));
        }
        dataset.push(Sample { s, a, r, next: s2 });
    }

    raw.dataset = Vec::new();
    let probs = table::<S>(&raw.policy, n, m, "policy", &ctx, Some("probability"))?;
    raw.policy = Rows::default();
    for s in 0..n {
        let mut sum = S::zero();
        for a in 0..m {
            sum += &probs[s * m + a];
        }
        check_sums_to_one(&sum, || format!("policy[{s}]"), &ctx, "probabilities")?;
    }
    let policy = Policy {
        n_actions: m,
        probs,
    };

    let threshold = match &raw.threshold {
        Some(t) => {
            let c = ctx.num::<S>(t, || "threshold".into())?;
            if c < S::zero() {
                return Err(ctx.err(
                    "threshold",
                    format!(
                        "c = {} is negative (ζ ≥ 0, so G would be empty for every policy)",
                        c.show()
                    ),
                ));
            }
            Some(c)
        }
        None => None,
    };
    let dataset_states = match &raw.dataset_states {
        None => DatasetStates::First,
        Some(d) => DatasetStates::parse(d).ok_or_else(|| {
            ctx.err(
                "dataset_states",
                format!("unknown reading `{d}` (expected `first` or `first_and_next`)"),
            )
        })?,
    };
    let horizon = match raw.horizon {
        Some(h) if h > 64 => {
            return Err(ctx.err("horizon", format!("{h} is larger than the maximum 64")));
        }
        h => h.map(|h| h as usize),
    };

    let zeta_raw = raw.zeta.take();
    let (zeta, zeta_source) = match (&zeta_raw, &raw.uncertainty) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                "uncertainty",
                "give either `zeta` or `uncertainty`, not both",
            ));
        }
        (None, None) => {
            return Err(ctx.err("zeta", "missing: give `zeta` (a table) or `uncertainty`"));
        }
        (Some(z), None) => (
            table::<S>(z, n, m, "zeta", &ctx, Some("ζ"))?,
            ZetaSource::Explicit,
        ),
        (None, Some(u)) if u.kind == "elliptical" => {
            for (field, given) in [
                ("f", u.f.is_some()),
                ("backup", u.backup.is_some()),
                ("reward", u.reward.is_some()),
                ("unvisited", u.unvisited.is_some()),
            ] {
                if given {
                    return Err(ctx.err(
                        format!("uncertainty.{field}"),
                        "not a parameter of the `elliptical` kind (it takes `beta` and `lambda`)",
                    ));
                }
            }
            let Some(l) = &linear else {
                return Err(ctx.err(
                    "uncertainty.kind",
                    "`elliptical` needs the `features` φ(s,a) of a linear MDP",
                ));
            };
            let param = |v: &Option<RawNum>, name: &str| -> Result<f64> {
                match v {
                    None => Ok(1.0),
                    Some(x) => Ok(ctx.nonneg::<f64>(x, || format!("uncertainty.{name}"), name)?),
                }
            };
            let (beta, lambda) = (param(&u.beta, "beta")?, param(&u.lambda, "lambda")?);
            let g = l
                .elliptical_bonus(&dataset, beta, lambda)
                .map_err(|e| ctx.err("uncertainty.lambda", e.to_string()))?;
            (
                g.into_iter().map(|x| S::from_num(&Num::Float(x))).collect(),
                ZetaSource::Elliptical { beta, lambda },
            )
        }
        (None, Some(u)) => {
            if u.kind != "bellman_gap" {
                return Err(ctx.err(
                    "uncertainty.kind",
                    format!(
                        "unknown kind `{}` (expected `bellman_gap` or `elliptical`)",
                        u.kind
                    ),
                ));
            }
            for (field, given) in [("beta", u.beta.is_some()), ("lambda", u.lambda.is_some())] {
                if given {
                    return Err(ctx.err(
                        format!("uncertainty.{field}"),
                        "not a parameter of the `bellman_gap` kind",
                    ));
                }
            }
            let Some(fr) = &u.f else {
                return Err(ctx.err(
                    "uncertainty.f",
                    "missing: `bellman_gap` needs the value function f(s,a) of Eq. 4",
                ));
            };
            let f = table::<S>(fr, n, m, "uncertainty.f", &ctx, None)?;
            let backup = match u.backup.as_deref().unwrap_or("policy") {
                "policy" => uncertainty::Backup::Policy,
                "max" => uncertainty::Backup::Max,
                other => {
                    return Err(ctx.err(
                        "uncertainty.backup",
                        format!("unknown backup `{other}` (expected `policy` or `max`)"),
                    ));
                }
            };
            let reward = match u.reward.as_deref().unwrap_or("known") {
                "known" => uncertainty::RewardModel::Known,
                "empirical" => {
                    if mdp.reward.is_none() {
                        return Err(ctx.err(
                            "uncertainty.reward",
                            "`empirical` needs the true `reward` table",
                        ));
                    }
                    uncertainty::RewardModel::Empirical
                }
                other => {
                    return Err(ctx.err(
                        "uncertainty.reward",
                        format!("unknown reward model `{other}` (expected `known` or `empirical`)"),
                    ));
                }
            };
            let unvisited =
                match &u.unvisited {
                    None | Some(RawUnvisited::ZeroModel) => uncertainty::Unvisited::ZeroModel,
                    Some(RawUnvisited::Value(v)) => uncertainty::Unvisited::Value(
                        ctx.nonneg::<S>(v, || "uncertainty.unvisited".into(), "ζ")?,
                    ),
                };
            let spec = uncertainty::BellmanGap {
                f,
                backup,
                reward,
                unvisited,
            };
            let z = uncertainty::bellman_gap(&mdp, &dataset, &policy, &spec);
            (z, spec.source())
        }
    };
    drop(zeta_raw);

    Ok(Instance {
        name: raw.name.clone().unwrap_or_else(|| default_name.to_string()),
        description: raw.description.clone().unwrap_or_default(),
        mdp,
        dataset,
        policy,
        zeta,
        zeta_source,
        threshold,
        horizon,
        dataset_states,
        linear,
    })
}

/// Reads `features`, `mu` and `theta` (a linear MDP), checking their shapes.
type RawLinear = (
    Option<Rows<Vec<RawNum>>>,
    Option<Rows<RawNum>>,
    Option<Vec<RawNum>>,
);

fn linear_parts<S: Scalar>(
    (features, raw_mu, raw_theta): RawLinear,
    n: usize,
    m: usize,
    ctx: &Ctx,
) -> Result<Option<LinearMdp<S>>> {
    let Some(feat) = features else {
        for (field, given) in [("mu", raw_mu.is_some()), ("theta", raw_theta.is_some())] {
            if given {
                return Err(ctx.err(field, "needs the `features` φ(s,a) of a linear MDP"));
            }
        }
        return Ok(None);
    };
    check_len(
        feat.len(),
        n,
        || "features".into(),
        "one row per state",
        ctx,
    )?;
    let mut d = None;
    let mut phi = Vec::new();
    for (s, row) in feat.iter().enumerate() {
        check_len(
            row.len(),
            m,
            || format!("features[{s}]"),
            "one feature vector per action",
            ctx,
        )?;
        for (a, v) in row.iter().enumerate() {
            let dim = *d.get_or_insert(v.len());
            if dim == 0 {
                return Err(ctx.err("features[0][0]", "a feature vector must not be empty"));
            }
            check_len(
                v.len(),
                dim,
                || format!("features[{s}][{a}]"),
                "the dimension d of features[0][0]",
                ctx,
            )?;
            if phi.is_empty() {
                phi.reserve(n * m * dim);
            }
            for (i, x) in v.iter().enumerate() {
                phi.push(ctx.num::<S>(x, || format!("features[{s}][{a}][{i}]"))?);
            }
        }
    }
    let d = d.unwrap_or(0);
    let mu = match raw_mu {
        None => None,
        Some(rows) => {
            check_len(rows.len(), n, || "mu".into(), "one row per state", ctx)?;
            let mut mu = Vec::with_capacity(n * d);
            for (t, row) in rows.iter().enumerate() {
                check_len(
                    row.len(),
                    d,
                    || format!("mu[{t}]"),
                    "the feature dimension d",
                    ctx,
                )?;
                for (i, x) in row.iter().enumerate() {
                    mu.push(ctx.num::<S>(x, || format!("mu[{t}][{i}]"))?);
                }
            }
            Some(mu)
        }
    };
    let theta = match raw_theta {
        None => None,
        Some(v) => {
            check_len(
                v.len(),
                d,
                || "theta".into(),
                "the feature dimension d",
                ctx,
            )?;
            let mut th = Vec::with_capacity(d);
            for (i, x) in v.iter().enumerate() {
                th.push(ctx.num::<S>(x, || format!("theta[{i}]"))?);
            }
            Some(th)
        }
    };
    Ok(Some(LinearMdp {
        n_states: n,
        n_actions: m,
        dim: d,
        phi,
        mu,
        theta,
    }))
}

/// Writes an instance back as a fixture (used to commit counterexamples found by search): exact
/// numbers as `"p/q"` strings, f64 numbers as JSON numbers. ζ is written as a table.
pub fn to_json<S: Scalar>(inst: &Instance<S>) -> serde_json::Value {
    use serde_json::{Value, json};
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let q = |r: &S| r.to_json();
    let rows = |v: &[S]| -> Value {
        Value::Array(
            (0..n)
                .map(|s| Value::Array((0..m).map(|a| q(&v[s * m + a])).collect()))
                .collect(),
        )
    };
    let mut o = serde_json::Map::new();
    o.insert("format".into(), json!(FORMAT));
    o.insert("name".into(), json!(inst.name));
    o.insert("description".into(), json!(inst.description));
    o.insert("gamma".into(), q(&inst.mdp.gamma));
    o.insert("states".into(), json!(inst.mdp.state_names));
    o.insert("actions".into(), json!(inst.mdp.action_names));
    if inst.mdp.is_deterministic() {
        let next: Vec<Vec<usize>> = (0..n)
            .map(|s| (0..m).map(|a| inst.mdp.next(s, a).unwrap_or(0)).collect())
            .collect();
        o.insert("next".into(), json!(next));
    } else {
        let tr: Vec<Vec<Value>> = (0..n)
            .map(|s| {
                (0..m)
                    .map(|a| {
                        Value::Array(
                            inst.mdp
                                .transitions(s, a)
                                .iter()
                                .map(|(t, p)| json!([t, q(p)]))
                                .collect(),
                        )
                    })
                    .collect()
            })
            .collect();
        o.insert("transitions".into(), json!(tr));
    }
    if let Some(r) = &inst.mdp.reward {
        o.insert("reward".into(), rows(r));
    }
    o.insert(
        "dataset".into(),
        Value::Array(
            inst.dataset
                .iter()
                .map(|x| json!([x.s, x.a, q(&x.r), x.next]))
                .collect(),
        ),
    );
    o.insert("zeta".into(), rows(&inst.zeta));
    o.insert("policy".into(), rows(&inst.policy.probs));
    if let Some(c) = &inst.threshold {
        o.insert("threshold".into(), q(c));
    }
    if let Some(h) = inst.horizon {
        o.insert("horizon".into(), json!(h));
    }
    if inst.dataset_states != DatasetStates::First {
        o.insert("dataset_states".into(), json!(inst.dataset_states.name()));
    }
    Value::Object(o)
}

/// Parses a CLI number (`"3/4"`, `"0.5"`, `"2"`) into the instance's arithmetic.
/// A threshold c from the command line (`what` names the option): a number ≥ 0 (ζ is never
/// negative, so a negative c leaves every region empty).
pub fn parse_cli_threshold<S: Scalar>(s: &str, what: &str) -> Result<S> {
    let c: S = parse_cli_number(s, what)?;
    if c < S::zero() {
        return Err(Error::Usage(format!(
            "{what}: c = {} is negative (ζ ≥ 0, so G would be empty for every policy)",
            c.show()
        )));
    }
    Ok(c)
}

pub fn parse_cli_number<S: Scalar>(s: &str, what: &str) -> Result<S> {
    if S::EXACT {
        parse_rational(s)
            .map(|r| S::from_num(&Num::Exact(r)))
            .map_err(|e| Error::Usage(format!("{what}: {e}")))
    } else {
        let v: f64 = match parse_rational(s) {
            Ok(r) => crate::num::rational_to_f64(&r),
            Err(e) => return Err(Error::Usage(format!("{what}: {e}"))),
        };
        Ok(S::from_num(&Num::Float(v)))
    }
}
