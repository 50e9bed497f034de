//! The `luc-mdp/1` JSON fixture format (documented in `fixtures/README.md`): parsing and validation.
//!
//! Parsing happens in two stages. serde (through `serde_path_to_error`) checks the shape and reports
//! the path of a field of the wrong type; [`build`] then checks the meaning (indices in range, rows of
//! the right length, probabilities, γ, ζ ≥ 0, the dataset against a deterministic `M`) and reports
//! the path and the offending values, e.g. `transitions[3][1]: probabilities sum to 7/10`.

use super::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use crate::error::{Error, Result};
use crate::num::{Num, Rational, Scalar, fmt_rational, parse_rational};
use crate::uncertainty;
use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};
use std::fmt;
use std::path::Path;

/// The format tag every fixture must carry.
pub const FORMAT: &str = "luc-mdp/1";

/// A number: a JSON number, or a string `"p/q"` / `"0.25"` read exactly.
#[derive(Clone, Debug)]
pub struct RawNum(pub std::result::Result<Num, String>);

impl<'de> Deserialize<'de> for RawNum {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawNum;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a string \"p/q\"")
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<RawNum, E> {
                Ok(RawNum(Ok(Num::Exact(Rational::from_integer(v.into())))))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<RawNum, E> {
                Ok(RawNum(Ok(Num::Exact(Rational::from_integer(v.into())))))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<RawNum, E> {
                if v.is_finite() {
                    Ok(RawNum(Ok(Num::Float(v))))
                } else {
                    Ok(RawNum(Err(format!("{v} is not a finite number"))))
                }
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<RawNum, E> {
                let low = v.trim().to_ascii_lowercase();
                if ["nan", "inf", "+inf", "-inf", "infinity", "-infinity"].contains(&low.as_str()) {
                    return Ok(RawNum(Err(format!(
                        "`{v}`: NaN and infinities are not allowed"
                    ))));
                }
                Ok(RawNum(Num::parse_str(v)))
            }
        }
        d.deserialize_any(V)
    }
}

/// A state or action: an index, or a name from `states` / `actions`.
#[derive(Clone, Debug)]
pub enum Ref {
    Index(u64),
    Name(String),
    Bad(String),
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
                Ok(Ref::Bad(format!("index {v} is negative")))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Ref, E> {
                Ok(Ref::Bad(format!("index {v} is not an integer")))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<Ref, E> {
                Ok(Ref::Name(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

/// `"states": 5` or `"states": ["s0", ...]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Labels {
    Count(u64),
    Names(Vec<String>),
}

/// `"uncertainty": {"kind": "bellman_gap", "f": [[...]], ...}` (Eq. 4).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawUncertainty {
    pub kind: String,
    /// The value function `f(s,a)`, one row per state.
    pub f: Vec<Vec<RawNum>>,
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
    pub next: Option<Vec<Vec<Ref>>>,
    pub transitions: Option<Vec<Vec<Vec<(Ref, RawNum)>>>>,
    pub reward: Option<Vec<Vec<RawNum>>>,
    #[serde(default)]
    pub dataset: Vec<(Ref, Ref, RawNum, Ref)>,
    pub zeta: Option<Vec<Vec<RawNum>>>,
    pub uncertainty: Option<RawUncertainty>,
    pub policy: Vec<Vec<RawNum>>,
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
    pub fn name(&self) -> &str {
        match self {
            AnyInstance::Exact(i) => &i.name,
            AnyInstance::Float(i) => &i.name,
        }
    }
}

/// Reads and validates a fixture file. `file` in errors is the path as given.
pub fn load(path: &Path) -> Result<AnyInstance> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("fixture")
        .to_string();
    parse(&text, &path.display().to_string(), &stem)
}

/// Parses and validates fixture text; `file` names it in errors, `default_name` is used when the
/// fixture has no `name`.
pub fn parse(text: &str, file: &str, default_name: &str) -> Result<AnyInstance> {
    let raw = parse_raw(text, file)?;
    build_any(raw, file, default_name)
}

/// Stage one: JSON shape.
pub fn parse_raw(text: &str, file: &str) -> Result<RawFixture> {
    // Check the format tag first, so a file of another format is named as such.
    let mut de = serde_json::Deserializer::from_str(text);
    match serde_path_to_error::deserialize::<_, RawFixture>(&mut de) {
        Ok(raw) => {
            de.end().map_err(|e| Error::Parse {
                file: file.into(),
                path: "(end)".into(),
                msg: e.to_string(),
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
            Err(Error::Parse {
                file: file.into(),
                path: if path == "." { "(root)".into() } else { path },
                msg: inner.to_string(),
            })
        }
    }
}

/// Whether any number in the fixture is a float (then the check runs in `f64`).
fn has_float(raw: &RawFixture) -> bool {
    let f = |n: &RawNum| matches!(n.0, Ok(Num::Float(_)));
    let rows = |m: &Option<Vec<Vec<RawNum>>>| m.iter().flatten().flatten().any(f);
    f(&raw.gamma)
        || raw
            .transitions
            .iter()
            .flatten()
            .flatten()
            .flatten()
            .any(|(_, p)| f(p))
        || rows(&raw.reward)
        || raw.dataset.iter().any(|t| f(&t.2))
        || rows(&raw.zeta)
        || raw.uncertainty.as_ref().is_some_and(|u| {
            u.f.iter().flatten().any(f)
                || matches!(&u.unvisited, Some(RawUnvisited::Value(v)) if f(v))
        })
        || raw.policy.iter().flatten().any(f)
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

impl Ctx<'_> {
    fn err(&self, path: impl Into<String>, msg: impl Into<String>) -> Error {
        Error::invalid(self.file, path, msg)
    }
    fn num<S: Scalar>(&self, n: &RawNum, path: &str) -> Result<S> {
        match &n.0 {
            Ok(v) => Ok(S::from_num(v)),
            Err(m) => Err(self.err(path, m.clone())),
        }
    }
    fn nonneg<S: Scalar>(&self, n: &RawNum, path: &str, what: &str) -> Result<S> {
        let v: S = self.num(n, path)?;
        if v < S::zero() {
            return Err(self.err(path, format!("{what} {} is negative", v.show())));
        }
        Ok(v)
    }
    fn resolve(&self, r: &Ref, names: &[String], path: &str, what: &str) -> Result<usize> {
        match r {
            Ref::Index(i) => {
                if (*i as usize) < names.len() && *i <= u32::MAX as u64 {
                    Ok(*i as usize)
                } else {
                    Err(self.err(
                        path,
                        format!("{what} index {i} out of range (there are {})", names.len()),
                    ))
                }
            }
            Ref::Name(n) => names
                .iter()
                .position(|x| x == n)
                .ok_or_else(|| self.err(path, format!("unknown {what} `{n}`"))),
            Ref::Bad(m) => Err(self.err(path, format!("{what}: {m}"))),
        }
    }
}

fn labels(l: &Labels, prefix: &str, ctx: &Ctx, field: &str) -> Result<Vec<String>> {
    let names = match l {
        Labels::Count(n) => {
            if *n > u32::MAX as u64 {
                return Err(ctx.err(field, format!("{n} is too many")));
            }
            (0..*n).map(|i| format!("{prefix}{i}")).collect::<Vec<_>>()
        }
        Labels::Names(v) => v.clone(),
    };
    if names.is_empty() {
        return Err(ctx.err(field, "must not be empty"));
    }
    if let Labels::Names(v) = l {
        let mut seen = std::collections::HashMap::new();
        for (i, n) in v.iter().enumerate() {
            if let Some(j) = seen.insert(n.as_str(), i) {
                return Err(ctx.err(
                    format!("{field}[{i}]"),
                    format!("duplicate name `{n}` (also at {field}[{j}])"),
                ));
            }
        }
    }
    Ok(names)
}

fn check_len<T>(v: &[T], n: usize, path: &str, what: &str, ctx: &Ctx) -> Result<()> {
    if v.len() != n {
        return Err(ctx.err(
            path,
            format!("has {} entries, expected {n} ({what})", v.len()),
        ));
    }
    Ok(())
}

/// Reads an `n × m` table of numbers.
fn table<S: Scalar>(
    rows: &[Vec<RawNum>],
    n: usize,
    m: usize,
    field: &str,
    ctx: &Ctx,
    nonneg: Option<&str>,
) -> Result<Vec<S>> {
    check_len(rows, n, field, "one row per state", ctx)?;
    let mut out = Vec::with_capacity(n * m);
    for (s, row) in rows.iter().enumerate() {
        let p = format!("{field}[{s}]");
        check_len(row, m, &p, "one entry per action", ctx)?;
        for (a, x) in row.iter().enumerate() {
            let q = format!("{field}[{s}][{a}]");
            out.push(match nonneg {
                Some(w) => ctx.nonneg(x, &q, w)?,
                None => ctx.num(x, &q)?,
            });
        }
    }
    Ok(out)
}

fn check_sums_to_one<S: Scalar>(sum: &S, path: &str, ctx: &Ctx, what: &str) -> Result<()> {
    let ok = if S::EXACT {
        *sum == S::one()
    } else {
        (sum.as_f64() - 1.0).abs() <= 1e-9
    };
    if !ok {
        return Err(ctx.err(path, format!("{what} sum to {}", sum.show())));
    }
    Ok(())
}

/// Validates a raw fixture and builds the instance.
pub fn build<S: Scalar>(raw: RawFixture, file: &str, default_name: &str) -> Result<Instance<S>> {
    let ctx = Ctx { file };
    let gamma: S = ctx.num(&raw.gamma, "gamma")?;
    if gamma < S::zero() || gamma >= S::one() {
        return Err(ctx.err("gamma", format!("γ = {} is outside [0, 1)", gamma.show())));
    }
    let states = labels(&raw.states, "s", &ctx, "states")?;
    let actions = labels(&raw.actions, "a", &ctx, "actions")?;
    let (n, m) = (states.len(), actions.len());
    if n.checked_mul(m).is_none_or(|k| k > u32::MAX as usize) {
        return Err(ctx.err("states", "the state-action table is too large"));
    }

    let mdp = match (&raw.next, &raw.transitions) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                "transitions",
                "give either `next` (deterministic) or `transitions`, not both",
            ));
        }
        (None, None) => {
            return Err(ctx.err(
                "next",
                "missing: give `next` (deterministic M) or `transitions`",
            ));
        }
        (Some(next), None) => {
            check_len(next, n, "next", "one row per state", &ctx)?;
            let mut tab = Vec::with_capacity(n * m);
            for (s, row) in next.iter().enumerate() {
                let p = format!("next[{s}]");
                check_len(row, m, &p, "one successor per action", &ctx)?;
                for (a, r) in row.iter().enumerate() {
                    tab.push(ctx.resolve(r, &states, &format!("next[{s}][{a}]"), "state")? as u32);
                }
            }
            let reward = raw
                .reward
                .as_ref()
                .map(|r| table(r, n, m, "reward", &ctx, None))
                .transpose()?;
            TabularMdp::deterministic(states.clone(), actions.clone(), gamma.clone(), tab, reward)
        }
        (None, Some(tr)) => {
            check_len(tr, n, "transitions", "one row per state", &ctx)?;
            let mut rows = Vec::with_capacity(n * m);
            for (s, row) in tr.iter().enumerate() {
                check_len(
                    row,
                    m,
                    &format!("transitions[{s}]"),
                    "one distribution per action",
                    &ctx,
                )?;
                for (a, dist) in row.iter().enumerate() {
                    let p = format!("transitions[{s}][{a}]");
                    if dist.is_empty() {
                        return Err(ctx.err(&p, "empty distribution"));
                    }
                    let mut acc: Vec<(u32, S)> = Vec::with_capacity(dist.len());
                    let mut sum = S::zero();
                    for (k, (t, pr)) in dist.iter().enumerate() {
                        let t = ctx.resolve(t, &states, &format!("{p}[{k}][0]"), "state")? as u32;
                        let pr: S = ctx.nonneg(pr, &format!("{p}[{k}][1]"), "probability")?;
                        sum += &pr;
                        if pr > S::zero() {
                            if let Some(e) = acc.iter_mut().find(|e| e.0 == t) {
                                e.1 += &pr;
                            } else {
                                acc.push((t, pr));
                            }
                        }
                    }
                    check_sums_to_one(&sum, &p, &ctx, "probabilities")?;
                    acc.sort_by_key(|e| e.0);
                    rows.push(acc);
                }
            }
            let reward = raw
                .reward
                .as_ref()
                .map(|r| table(r, n, m, "reward", &ctx, None))
                .transpose()?;
            TabularMdp::stochastic(states.clone(), actions.clone(), gamma.clone(), rows, reward)
        }
    };

    let mut dataset = Vec::with_capacity(raw.dataset.len());
    for (i, (s, a, r, s2)) in raw.dataset.iter().enumerate() {
        let s = ctx.resolve(s, &states, &format!("dataset[{i}][0]"), "state")?;
        let a = ctx.resolve(a, &actions, &format!("dataset[{i}][1]"), "action")?;
        let r: S = ctx.num(r, &format!("dataset[{i}][2]"))?;
        let s2 = ctx.resolve(s2, &states, &format!("dataset[{i}][3]"), "state")?;
        if let Some(t) = mdp.next(s, a) {
            if t != s2 {
                return Err(ctx.err(
                    format!("dataset[{i}][3]"),
                    format!(
                        "successor `{}` contradicts the deterministic M({}, {}) = `{}`",
                        states[s2], states[s], actions[a], states[t]
                    ),
                ));
            }
        } else if !mdp.support(s, a).contains(&(s2 as u32)) {
            return Err(ctx.err(
                format!("dataset[{i}][3]"),
                format!(
                    "successor `{}` has probability 0 under P(·|{}, {})",
                    states[s2], states[s], actions[a]
                ),
            ));
        }
        dataset.push(Sample { s, a, r, next: s2 });
    }

    let probs = table::<S>(&raw.policy, n, m, "policy", &ctx, Some("probability"))?;
    for s in 0..n {
        let mut sum = S::zero();
        for a in 0..m {
            sum += &probs[s * m + a];
        }
        check_sums_to_one(&sum, &format!("policy[{s}]"), &ctx, "probabilities")?;
    }
    let policy = Policy {
        n_actions: m,
        probs,
    };

    let threshold = match &raw.threshold {
        Some(t) => Some(ctx.num::<S>(t, "threshold")?),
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

    let (zeta, zeta_source) = match (&raw.zeta, &raw.uncertainty) {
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
        (None, Some(u)) => {
            if u.kind != "bellman_gap" {
                return Err(ctx.err(
                    "uncertainty.kind",
                    format!("unknown kind `{}` (expected `bellman_gap`)", u.kind),
                ));
            }
            let f = table::<S>(&u.f, n, m, "uncertainty.f", &ctx, None)?;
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
                        ctx.nonneg::<S>(v, "uncertainty.unvisited", "ζ")?,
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
    })
}

/// Writes a rational instance back as a fixture (used to commit counterexamples found by search).
pub fn to_json(inst: &Instance<Rational>) -> serde_json::Value {
    use serde_json::{Value, json};
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let q = |r: &Rational| Value::String(fmt_rational(r));
    let rows = |v: &[Rational]| -> Value {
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
