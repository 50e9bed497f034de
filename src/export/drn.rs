//! Storm's explicit DRN format, both ways.
//!
//! * [`drn`] writes the Markov chain the PRISM export writes ([`super::prism`]: the chain induced
//!   by π, `P_π(s'|s) = Σ_a π(a|s) P(s'|s,a)`, with the same region, dataset states, initial
//!   states and sentinel for the same [`PrismOptions`]) in Storm's explicit format: a `DTMC`
//!   with `@value_type: rational` when the instance is exact and `double` otherwise, the labels
//!   `init` (`D ∩ G`), `reliable` (`G_f(π)` of Definition 1, Eq. 2) and `dataset` (D under the
//!   reading used), and one state reward model `zeta` holding `ζ(s,π)`, so that the file alone
//!   carries what Definitions 1 and 2 need. Definition 2 holds iff Storm's
//!   `P>=1 [ G "reliable" ]` holds in every initial state, as for the PRISM export.
//! * [`parse`] and [`load`] read a DRN `DTMC` or `MDP` (a model a Storm or PRISM user brings, or
//!   one [`drn`] wrote) into an [`Instance`], with ζ, π and the dataset from side tables
//!   ([`Tables`]) or from the file's reward models and labels, so that every claim of
//!   `luc check` runs on it. The tables and the reading are specified in `docs/formats.md`.
//!
//! The reader is one pass over the lines, without a `String` per line or per state (the state
//! names `s0, s1, …` are the instance's), and allocates nothing sized by the header before the
//! header is checked against the size of the file.

use super::prism::{ChainExport, PrismOptions, induced_row, prepare};
use crate::error::{Error, Result};
use crate::fixture::AnyInstance;
use crate::mdp::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use crate::num::{Num, Rational, Scalar, Tri, parse_rational};
use num_bigint::BigInt;
use std::fmt::Write as _;
use std::path::Path;

/// The comment line every DRN export starts with (the arithmetic follows it).
pub const HEADER: &str = "// luc-export drn/1";

/// The reward model holding ζ: state rewards `ζ(s,π)` in a chain, or action rewards `ζ(s,a)`
/// in an MDP (a state's reward is added to each of its actions', as in Storm's expected reward).
pub const ZETA_REWARD: &str = "zeta";

/// The reward model holding π in an MDP: action rewards `π(a|s)`.
pub const POLICY_REWARD: &str = "pi";

/// The label of the dataset states.
pub const DATASET_LABEL: &str = "dataset";

/// Writes the chain of [`super::prism()`] in Storm's explicit DRN format (see the module docs).
pub fn drn<S: Scalar>(inst: &Instance<S>, opts: &PrismOptions) -> Result<ChainExport> {
    let prep = prepare(inst, opts)?;
    let n = inst.mdp.n_states;
    let sentinel = prep.initial.is_empty().then_some(n);
    let n_states = n + usize::from(sentinel.is_some());
    let mut in_d = vec![false; n];
    for &s in &prep.dataset {
        in_d[s] = true;
    }
    let mut init = vec![false; n];
    for &s in &prep.initial {
        init[s] = true;
    }
    let zp = &prep.region.zeta_pi;

    // About 40 bytes per transition and state line.
    let mut t = String::with_capacity(64 * n_states + 2048);
    let w = &mut t;
    // `write!` to a String cannot fail.
    let _ = writeln!(w, "{HEADER} (arithmetic: {})", S::MODE);
    let _ = writeln!(
        w,
        "// The Markov chain induced by the policy pi of the fixture `{}` (the chain of the PRISM export):",
        super::prism::ascii(&inst.name)
    );
    let _ = writeln!(w, "//   P_pi(s'|s) = sum_a pi(a|s) P(s'|s,a)");
    let _ = writeln!(
        w,
        "// Label \"reliable\": G = {{ s : zeta(s,pi) <= c }} of Definition 1 (Eq. 2), c = {}; state reward \"{ZETA_REWARD}\": zeta(s,pi).",
        prep.threshold.show()
    );
    let _ = writeln!(
        w,
        "// Label \"init\": D cap G; label \"{DATASET_LABEL}\": D, \"s in D\" read as `{}`.",
        prep.reading.name()
    );
    let _ = writeln!(
        w,
        "// Definition 2 (pi is reliable) holds iff {} holds in every initial state.",
        super::prism::PROPERTY
    );
    if let Some(x) = sentinel {
        let _ = writeln!(
            w,
            "// D cap G is empty, so Definition 2 holds vacuously; Storm needs an initial state: the\n// sentinel state {x} (not a state of the MDP) is the only one, labelled \"reliable\", zeta 0, a self-loop."
        );
    }
    let _ = writeln!(w, "@type: DTMC");
    let _ = writeln!(
        w,
        "@value_type: {}",
        if S::EXACT { "rational" } else { "double" }
    );
    let _ = writeln!(w, "@parameters\n");
    let _ = writeln!(w, "@reward_models\n{ZETA_REWARD}");
    let _ = writeln!(w, "@nr_states\n{n_states}");
    let _ = writeln!(w, "@nr_choices\n{n_states}");
    let _ = writeln!(w, "@model");
    for s in 0..n {
        let row = induced_row(inst, s)?;
        let _ = write!(w, "state {s} [{}]", number(&zp[s]));
        if init[s] {
            w.push_str(" init");
        }
        if prep.region.member[s] == Tri::True {
            w.push_str(" reliable");
        }
        if in_d[s] {
            w.push_str(" dataset");
        }
        w.push_str("\n\taction 0\n");
        for (succ, p) in &row {
            let _ = writeln!(w, "\t\t{succ} : {}", number(p));
        }
    }
    if let Some(x) = sentinel {
        let _ = writeln!(w, "state {x} [0] init reliable\n\taction 0\n\t\t{x} : 1");
    }
    let mut region = prep.region.inside.clone();
    region.sort_unstable();
    Ok(ChainExport {
        text: t,
        n_states,
        exact: S::EXACT,
        reading: prep.reading,
        region,
        dataset: prep.dataset,
        initial: match sentinel {
            Some(x) => vec![x],
            None => prep.initial,
        },
        sentinel,
        warnings: prep.warnings,
    })
}

/// [`drn`] for a fixture in whichever arithmetic it was read in.
pub fn drn_any(inst: &AnyInstance, opts: &PrismOptions) -> Result<ChainExport> {
    match inst {
        AnyInstance::Exact(i) => drn(i, opts),
        AnyInstance::Float(i) => drn(i, opts),
    }
}

/// A value as DRN text: `p/q` exactly, or the shortest decimal that reads back as the same f64.
fn number<S: Scalar>(x: &S) -> String {
    if S::EXACT {
        x.show()
    } else {
        format!("{}", x.as_f64())
    }
}

// ---------------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------------

/// One side table: the file name errors give, and its text.
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

/// What a DRN file does not carry, from the command line (`luc check MODEL.drn --zeta …`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Tables<'a> {
    /// The discount factor γ (DRN has none): a number, `p/q` or decimal. Required.
    pub gamma: Option<&'a str>,
    /// ζ: CSV `state,action,zeta` (every pair once) or, for a chain, `state,zeta`. Default: the
    /// reward model `zeta` of the file.
    pub zeta: Option<Table<'a>>,
    /// π: CSV `state,action,prob` (pairs left out have probability 0). Default: the reward model
    /// `pi` of the file; in a chain (one action per state), the point mass.
    pub policy: Option<Table<'a>>,
    /// D: CSV `state,action,reward,next`, one dataset tuple a row. Default: the label `dataset`,
    /// read as every support transition of π at each labelled state.
    pub dataset: Option<Table<'a>>,
}

/// The value type a DRN header declares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ValueType {
    Double,
    Rational,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Dtmc,
    Mdp,
}

/// The header, checked.
struct Header {
    kind: Kind,
    value_type: ValueType,
    n_states: usize,
    n_choices: Option<usize>,
    reward_models: Vec<String>,
    /// Line number of `@model` (the body starts after it).
    model_line: usize,
}

/// Reads a DRN file and its side tables (files named in [`Tables`] are given as texts; see
/// [`load`] for paths). `name` is the instance's name.
pub fn parse(text: &str, file: &str, name: &str, tables: &Tables) -> Result<AnyInstance> {
    let mut lines = text.lines().enumerate();
    let header = parse_header(&mut lines, text.len(), file)?;
    match header.value_type {
        ValueType::Rational => {
            parse_body::<Rational>(lines, &header, file, name, tables).map(AnyInstance::Exact)
        }
        ValueType::Double => {
            parse_body::<f64>(lines, &header, file, name, tables).map(AnyInstance::Float)
        }
    }
}

/// Paths of the side tables of [`load`].
#[derive(Clone, Copy, Debug, Default)]
pub struct TablePaths<'a> {
    pub gamma: Option<&'a str>,
    pub zeta: Option<&'a Path>,
    pub policy: Option<&'a Path>,
    pub dataset: Option<&'a Path>,
}

/// Reads a DRN file and the side tables at `paths`.
pub fn load(path: &Path, paths: &TablePaths) -> Result<AnyInstance> {
    let text = crate::io::read_to_string_bounded(path)?;
    let read = |p: Option<&Path>| -> Result<Option<(String, String)>> {
        p.map(|p| crate::io::read_to_string_bounded(p).map(|t| (p.display().to_string(), t)))
            .transpose()
    };
    let (zeta, policy, dataset) = (read(paths.zeta)?, read(paths.policy)?, read(paths.dataset)?);
    fn table(x: &Option<(String, String)>) -> Option<Table<'_>> {
        x.as_ref().map(|(file, text)| Table {
            file: file.as_str(),
            text: text.as_str(),
        })
    }
    let tables = Tables {
        gamma: paths.gamma,
        zeta: table(&zeta),
        policy: table(&policy),
        dataset: table(&dataset),
    };
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("model");
    parse(&text, &path.display().to_string(), stem, &tables)
}

/// Whether `text` looks like a DRN file rather than JSON: its first non-blank line is a comment
/// or a header line.
pub fn looks_like_drn(text: &str) -> bool {
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .is_some_and(|l| l.starts_with("//") || l.starts_with('@'))
}

fn at(file: &str, line: usize, field: &str, msg: impl Into<String>) -> Error {
    Error::invalid(file, format!("line {line}, {field}"), msg)
}

fn parse_header<'t>(
    lines: &mut impl Iterator<Item = (usize, &'t str)>,
    len: usize,
    file: &str,
) -> Result<Header> {
    let mut kind = None;
    let mut value_type = None;
    let mut n_states = None;
    let mut n_choices = None;
    let mut reward_models = Vec::new();
    // A state needs at least `state N` and one transition `T : P`: more than 8 bytes.
    let max_states = len / 8;
    let next_line = |lines: &mut dyn Iterator<Item = (usize, &'t str)>, after: usize, what| {
        lines
            .next()
            .map(|(i, l)| (i + 1, l.trim()))
            .ok_or_else(|| at(file, after, what, "the file ends here"))
    };
    while let Some((i, raw)) = lines.next() {
        let ln = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with("//") {
            continue;
        }
        if let Some(t) = line.strip_prefix("@type:") {
            if kind.is_some() {
                return Err(at(file, ln, "@type", "declared twice"));
            }
            kind = Some(match t.trim().to_ascii_lowercase().as_str() {
                "dtmc" => Kind::Dtmc,
                "mdp" => Kind::Mdp,
                other => {
                    return Err(at(
                        file,
                        ln,
                        "@type",
                        format!(
                            "`{other}` is not supported: luc reads DTMC (a chain) and MDP models"
                        ),
                    ));
                }
            });
        } else if let Some(t) = line.strip_prefix("@value_type:") {
            if value_type.is_some() {
                return Err(at(file, ln, "@value_type", "declared twice"));
            }
            value_type = Some(match t.trim() {
                "double" => ValueType::Double,
                "rational" => ValueType::Rational,
                other => {
                    return Err(at(
                        file,
                        ln,
                        "@value_type",
                        format!(
                            "`{other}` is not supported: luc reads `rational` (exact) and `double` models"
                        ),
                    ));
                }
            });
        } else if line == "@parameters" {
            let (l2, p) = next_line(lines, ln, "@parameters")?;
            if !p.is_empty() {
                return Err(at(
                    file,
                    l2,
                    "@parameters",
                    format!("parametric models are not supported (parameters `{p}`)"),
                ));
            }
        } else if line == "@placeholders" {
            return Err(at(
                file,
                ln,
                "@placeholders",
                "placeholders are not supported: write the values in the transitions",
            ));
        } else if line == "@reward_models" {
            let (_, names) = next_line(lines, ln, "@reward_models")?;
            reward_models = names.split_whitespace().map(str::to_string).collect();
        } else if line == "@nr_states" || line == "@nr_choices" {
            let what = &line[1..];
            let (l2, v) = next_line(lines, ln, what)?;
            let k: usize = v.parse().map_err(|_| {
                at(
                    file,
                    l2,
                    what,
                    format!("`{v}` is not a non-negative integer"),
                )
            })?;
            if k > max_states * if line == "@nr_states" { 1 } else { 4 } || k > u32::MAX as usize {
                return Err(at(
                    file,
                    l2,
                    what,
                    format!(
                        "{k} is more than a file of {len} bytes can describe (at most {max_states} states)"
                    ),
                ));
            }
            let slot = if line == "@nr_states" {
                &mut n_states
            } else {
                &mut n_choices
            };
            if slot.is_some() {
                return Err(at(file, ln, what, "declared twice"));
            }
            *slot = Some(k);
        } else if line == "@model" {
            let kind = kind.ok_or_else(|| at(file, ln, "@type", "missing before @model"))?;
            let n_states =
                n_states.ok_or_else(|| at(file, ln, "@nr_states", "missing before @model"))?;
            if n_states == 0 {
                return Err(at(file, ln, "@nr_states", "the model has no state"));
            }
            return Ok(Header {
                kind,
                // Storm's parser guesses from the numbers when the header says nothing; luc
                // reads such a file in f64, where every Storm value type can be read.
                value_type: value_type.unwrap_or(ValueType::Double),
                n_states,
                n_choices,
                reward_models,
                model_line: ln,
            });
        } else {
            return Err(at(
                file,
                ln,
                "header",
                format!("`{}` is not a DRN header line", clip(line)),
            ));
        }
    }
    Err(Error::invalid(
        file,
        "@model",
        "the file ends before `@model` (not a DRN file?)",
    ))
}

/// A line shortened for an error message.
fn clip(line: &str) -> String {
    let mut s: String = line.chars().take(60).collect();
    if s.len() < line.len() {
        s.push('…');
    }
    s
}

/// Parses a DRN value in the model's arithmetic: an integer, a decimal, `p/q`, or in f64 also an
/// exponent.
fn value<S: Scalar>(tok: &str) -> std::result::Result<S, String> {
    if S::EXACT {
        // The common `p/q` with 64-bit parts without the general parser.
        if let Some((p, q)) = tok.split_once('/')
            && let (Ok(p), Ok(q)) = (p.trim().parse::<i64>(), q.trim().parse::<i64>())
        {
            if q == 0 {
                return Err(format!("`{tok}` has a zero denominator"));
            }
            return Ok(S::from_num(&Num::Exact(Rational::new(
                BigInt::from(p),
                BigInt::from(q),
            ))));
        }
        if let Ok(k) = tok.parse::<i64>() {
            return Ok(S::from_num(&Num::Exact(Rational::from_integer(
                BigInt::from(k),
            ))));
        }
        parse_rational(tok).map(|r| S::from_num(&Num::Exact(r)))
    } else {
        let x = match tok.parse::<f64>() {
            Ok(x) => x,
            Err(_) => crate::num::rational_to_f64(&parse_rational(tok)?),
        };
        if !x.is_finite() {
            return Err(format!("`{tok}` is not a finite number"));
        }
        Ok(S::from_num(&Num::Float(x)))
    }
}

/// Reward values `[r0, r1, …]` at the start of `rest`: returns the values of the reward models at
/// `wanted` (indices into the header's list) and the rest of the line.
fn rewards<'l, S: Scalar>(
    rest: &'l str,
    wanted: &[Option<usize>; 2],
    file: &str,
    ln: usize,
) -> Result<([Option<S>; 2], &'l str)> {
    let mut out = [None, None];
    let Some(inner) = rest.strip_prefix('[') else {
        return Ok((out, rest));
    };
    let Some(end) = inner.find(']') else {
        return Err(at(file, ln, "rewards", "`[` without `]`"));
    };
    if wanted.iter().any(Option::is_some) {
        for (k, tok) in inner[..end].split(',').enumerate() {
            for (slot, w) in out.iter_mut().zip(wanted) {
                if *w == Some(k) {
                    let v = value::<S>(tok.trim())
                        .map_err(|e| at(file, ln, &format!("reward {k}"), e))?;
                    *slot = Some(v);
                }
            }
        }
    }
    Ok((out, inner[end + 1..].trim_start()))
}

/// The body, in the arithmetic of `S`, and the instance built from it and the tables.
fn parse_body<'t, S: Scalar>(
    lines: impl Iterator<Item = (usize, &'t str)>,
    h: &Header,
    file: &str,
    name: &str,
    tables: &Tables,
) -> Result<Instance<S>> {
    let n = h.n_states;
    let index = |want: &str| h.reward_models.iter().position(|r| r == want);
    // [ζ, π]
    let wanted = [index(ZETA_REWARD), index(POLICY_REWARD)];
    let want_policy = wanted[1].is_some() && tables.policy.is_none();
    let want_zeta = wanted[0].is_some() && tables.zeta.is_none();
    let wanted = [
        wanted[0].filter(|_| want_zeta),
        wanted[1].filter(|_| want_policy),
    ];

    // The transition table, pair-major (CSR): choice k owns succ[offsets[k]..offsets[k+1]].
    let mut offsets: Vec<usize> = Vec::with_capacity(n + 1);
    let mut succ: Vec<u32> = Vec::with_capacity(n);
    let mut prob: Vec<S> = Vec::with_capacity(n);
    let mut state_zeta: Vec<S> = if want_zeta {
        vec![S::zero(); n]
    } else {
        Vec::new()
    };
    let mut choice_zeta: Vec<S> = Vec::new();
    let mut choice_pi: Vec<S> = Vec::new();
    let mut labelled: Vec<usize> = Vec::new();
    let mut action_names: Vec<String> = Vec::new();
    // Choices per state (all equal), the current state, its choices, the row being read.
    let mut m: Option<usize> = None;
    let mut state: Option<usize> = None;
    let mut choices = 0usize;
    let mut row_sorted = true;
    let mut last_ln = h.model_line;

    // Closes the choice being read: at least one transition, sorted, distinct, summing to 1.
    let close_choice = |offsets: &[usize],
                        succ: &mut [u32],
                        prob: &mut [S],
                        sorted: bool,
                        s: usize,
                        ln: usize|
     -> Result<()> {
        let start = *offsets.last().unwrap_or(&0);
        let (ts, ps) = (&mut succ[start..], &mut prob[start..]);
        if ts.is_empty() {
            return Err(at(
                file,
                ln,
                &format!("state {s}"),
                "a choice without transitions (a deadlock: give it a self-loop)",
            ));
        }
        if !sorted {
            let mut pairs: Vec<(u32, S)> = ts.iter().copied().zip(ps.iter().cloned()).collect();
            pairs.sort_by_key(|x| x.0);
            for (k, (t, p)) in pairs.into_iter().enumerate() {
                ts[k] = t;
                ps[k] = p;
            }
            if let Some(w) = ts.windows(2).find(|w| w[0] == w[1]) {
                return Err(at(
                    file,
                    ln,
                    &format!("state {s}"),
                    format!("target {} appears twice in one choice", w[0]),
                ));
            }
        }
        let mut sum = S::zero();
        for p in ps.iter() {
            sum += p;
        }
        let ok = if S::EXACT {
            sum == S::one()
        } else {
            (sum.as_f64() - 1.0).abs() <= 1e-9
        };
        if !ok {
            return Err(at(
                file,
                ln,
                &format!("state {s}"),
                format!(
                    "the probabilities of a choice sum to {}, not 1",
                    if S::EXACT {
                        sum.show()
                    } else {
                        format!("{}", sum.as_f64())
                    }
                ),
            ));
        }
        Ok(())
    };

    for (i, raw) in lines {
        let ln = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with("//") {
            continue;
        }
        if let Some(rest) = line.strip_prefix("state ") {
            // Close the previous state.
            if let Some(s) = state {
                if choices > 0 {
                    close_choice(&offsets, &mut succ, &mut prob, row_sorted, s, last_ln)?;
                    offsets.push(succ.len());
                }
                end_state(h.kind, s, choices, &mut m, file, last_ln)?;
            }
            let rest = rest.trim_start();
            let (id, rest) = rest.split_once(char::is_whitespace).unwrap_or((rest, ""));
            let expected = state.map_or(0, |s| s + 1);
            let id: usize = id.parse().map_err(|_| {
                at(
                    file,
                    ln,
                    "state id",
                    format!("`{id}` is not a state number"),
                )
            })?;
            if id != expected {
                return Err(at(
                    file,
                    ln,
                    "state id",
                    format!(
                        "expected state {expected} (states are numbered 0, 1, … in order), found {id}"
                    ),
                ));
            }
            if id >= n {
                return Err(at(
                    file,
                    ln,
                    "state id",
                    format!("state {id}, but @nr_states declares {n}"),
                ));
            }
            let rest = rest.trim_start();
            if rest.starts_with('{') || rest.starts_with('!') {
                return Err(at(
                    file,
                    ln,
                    "state",
                    "observations and exit rates are not part of a DTMC or MDP",
                ));
            }
            let ([z, _], rest) = rewards::<S>(rest, &[wanted[0], None], file, ln)?;
            if let Some(z) = z {
                state_zeta[id] = z;
            }
            if rest
                .split_whitespace()
                .any(|l| l == DATASET_LABEL || l == "\"dataset\"")
            {
                labelled.push(id);
            }
            state = Some(id);
            choices = 0;
            last_ln = ln;
        } else if let Some(rest) = line.strip_prefix("action ") {
            let Some(s) = state else {
                return Err(at(file, ln, "action", "an action before the first state"));
            };
            if choices > 0 {
                close_choice(&offsets, &mut succ, &mut prob, row_sorted, s, last_ln)?;
                offsets.push(succ.len());
            } else if offsets.is_empty() {
                offsets.push(0);
            }
            let rest = rest.trim_start();
            let (label, rest) = rest.split_once(char::is_whitespace).unwrap_or((rest, ""));
            if s == 0 {
                action_names.push(if label.parse::<u64>().is_ok() || label.is_empty() {
                    format!("a{}", action_names.len())
                } else {
                    label.to_string()
                });
            }
            let ([z, p], _) = rewards::<S>(rest.trim_start(), &wanted, file, ln)?;
            if want_zeta {
                choice_zeta.push(z.unwrap_or_else(S::zero));
            }
            if want_policy {
                choice_pi.push(p.unwrap_or_else(S::zero));
            }
            choices += 1;
            row_sorted = true;
            last_ln = ln;
        } else {
            let Some(s) = state else {
                return Err(at(
                    file,
                    ln,
                    "transition",
                    format!("`{}` before the first state", clip(line)),
                ));
            };
            if choices == 0 {
                // A DTMC may leave out the `action` line of its one choice.
                if h.kind == Kind::Mdp {
                    return Err(at(
                        file,
                        ln,
                        "transition",
                        "a transition before the state's first `action` line",
                    ));
                }
                if offsets.is_empty() {
                    offsets.push(0);
                }
                if s == 0 {
                    action_names.push("a0".into());
                }
                if want_zeta {
                    choice_zeta.push(S::zero());
                }
                if want_policy {
                    choice_pi.push(S::zero());
                }
                choices = 1;
                row_sorted = true;
            }
            let Some((t, p)) = line.split_once(':') else {
                return Err(at(
                    file,
                    ln,
                    "transition",
                    format!("`{}` is not `target : probability`", clip(line)),
                ));
            };
            let t = t.trim();
            let target: usize = t.parse().map_err(|_| {
                at(
                    file,
                    ln,
                    "transition target",
                    format!("`{t}` is not a state number"),
                )
            })?;
            if target >= n {
                return Err(at(
                    file,
                    ln,
                    "transition target",
                    format!("state {target}, but @nr_states declares {n}"),
                ));
            }
            let p = p.trim();
            let v: S = value(p).map_err(|e| at(file, ln, "transition probability", e))?;
            if v < S::zero() || v > S::one() {
                return Err(at(
                    file,
                    ln,
                    "transition probability",
                    format!("{p} is not a probability"),
                ));
            }
            if v == S::zero() {
                // Not a transition of the support.
                continue;
            }
            let start = *offsets.last().unwrap_or(&0);
            if succ.len() > start && succ[succ.len() - 1] >= target as u32 {
                row_sorted = false;
            }
            succ.push(target as u32);
            prob.push(v);
            last_ln = ln;
        }
    }
    let Some(s) = state else {
        return Err(at(file, last_ln, "@model", "the model has no state"));
    };
    if choices > 0 {
        close_choice(&offsets, &mut succ, &mut prob, row_sorted, s, last_ln)?;
        offsets.push(succ.len());
    }
    end_state(h.kind, s, choices, &mut m, file, last_ln)?;
    if s + 1 != n {
        return Err(at(
            file,
            last_ln,
            "@nr_states",
            format!("@nr_states declares {n} states, the file has {}", s + 1),
        ));
    }
    let m = m.unwrap_or(1);
    if let Some(k) = h.n_choices
        && k != n * m
    {
        return Err(Error::invalid(
            file,
            "@nr_choices",
            format!("declares {k} choices, the file has {}", n * m),
        ));
    }
    let gamma = match tables.gamma {
        Some(g) => {
            let g: S = value(g.trim()).map_err(|e| Error::Usage(format!("--gamma: {e}")))?;
            if g < S::zero() || g >= S::one() {
                return Err(Error::Usage(format!(
                    "--gamma: γ = {} is not in [0, 1)",
                    g.show()
                )));
            }
            g
        }
        None => {
            return Err(Error::Usage(format!(
                "{file}: a DRN model carries no discount factor: give --gamma"
            )));
        }
    };
    let state_names: Vec<String> = (0..n).map(|s| format!("s{s}")).collect();
    let mdp = TabularMdp::from_csr(state_names, action_names, gamma, offsets, succ, prob, None);

    // π
    let (policy, pi_from) = match (tables.policy, want_policy) {
        (Some(t), _) => (policy_table::<S>(t, &mdp)?, format!("π from {}", t.file)),
        (None, true) => (
            Policy {
                n_actions: m,
                probs: choice_pi,
            },
            format!("π from the reward model `{POLICY_REWARD}`"),
        ),
        (None, false) if m == 1 => (
            Policy {
                n_actions: 1,
                probs: vec![S::one(); n],
            },
            "π the chain's one action".to_string(),
        ),
        (None, false) => {
            return Err(Error::Usage(format!(
                "{file}: an MDP with {m} actions per state needs π: give --policy or a reward model `{POLICY_REWARD}`"
            )));
        }
    };
    check_policy(&policy, n, file, &pi_from)?;

    // ζ
    let (zeta, zeta_from) = match (tables.zeta, want_zeta) {
        (Some(t), _) => (zeta_table::<S>(t, &mdp)?, format!("ζ from {}", t.file)),
        (None, true) => {
            let z: Vec<S> = (0..n * m)
                .map(|k| state_zeta[k / m].clone() + choice_zeta[k].clone())
                .collect();
            if let Some(k) = z.iter().position(|x| *x < S::zero()) {
                return Err(Error::invalid(
                    file,
                    format!("reward model `{ZETA_REWARD}`"),
                    format!("ζ(s{}, {}) = {} is negative", k / m, k % m, z[k].show()),
                ));
            }
            (z, format!("ζ from the reward model `{ZETA_REWARD}`"))
        }
        (None, false) => {
            return Err(Error::Usage(format!(
                "{file}: no ζ: give --zeta (CSV state,action,zeta) or a reward model `{ZETA_REWARD}`"
            )));
        }
    };

    // D
    let (dataset, d_from) = match tables.dataset {
        Some(t) => (dataset_table::<S>(t, &mdp)?, format!("D from {}", t.file)),
        None => {
            let mut data = Vec::new();
            for &s in &labelled {
                for a in policy.support(s) {
                    for &t in mdp.support(s, a) {
                        data.push(Sample {
                            s,
                            a,
                            r: S::zero(),
                            next: t as usize,
                        });
                    }
                }
            }
            (
                data,
                format!(
                    "D the {} states labelled `{DATASET_LABEL}`, each with every support transition of π",
                    labelled.len()
                ),
            )
        }
    };
    Ok(Instance {
        name: name.to_string(),
        description: format!(
            "DRN model {file} ({} states, {m} actions); {zeta_from}; {pi_from}; {d_from}",
            n
        ),
        mdp,
        dataset,
        policy,
        zeta,
        zeta_source: ZetaSource::Explicit,
        threshold: None,
        horizon: None,
        dataset_states: DatasetStates::First,
        linear: None,
    })
}

/// Checks the number of choices of state `s` when its block ends.
fn end_state(
    kind: Kind,
    s: usize,
    choices: usize,
    m: &mut Option<usize>,
    file: &str,
    ln: usize,
) -> Result<()> {
    if choices == 0 {
        return Err(at(
            file,
            ln,
            &format!("state {s}"),
            "no transitions (a deadlock: give it a self-loop)",
        ));
    }
    if kind == Kind::Dtmc && choices > 1 {
        return Err(at(
            file,
            ln,
            &format!("state {s}"),
            format!("{choices} actions in a DTMC (one per state; use @type: MDP)"),
        ));
    }
    match *m {
        None => *m = Some(choices),
        Some(k) if k != choices => {
            return Err(at(
                file,
                ln,
                &format!("state {s}"),
                format!(
                    "{choices} actions, state 0 has {k}: luc needs the same actions in every state"
                ),
            ));
        }
        Some(_) => {}
    }
    Ok(())
}

/// π sums to 1 at every state, with no negative entry.
fn check_policy<S: Scalar>(p: &Policy<S>, n: usize, file: &str, from: &str) -> Result<()> {
    let m = p.n_actions;
    for s in 0..n {
        let mut sum = S::zero();
        for a in 0..m {
            let x = p.prob(s, a);
            if *x < S::zero() {
                return Err(Error::invalid(
                    file,
                    format!("π(·|s{s})"),
                    format!("{from}: π({a}|s{s}) = {} is negative", x.show()),
                ));
            }
            sum += x;
        }
        let ok = if S::EXACT {
            sum == S::one()
        } else {
            (sum.as_f64() - 1.0).abs() <= 1e-9
        };
        if !ok {
            return Err(Error::invalid(
                file,
                format!("π(·|s{s})"),
                format!("{from}: π(·|s{s}) sums to {}, not 1", sum.show()),
            ));
        }
    }
    Ok(())
}

/// The rows of a CSV side table after its header, which must be one of `headers`: yields the
/// header's index and, per row, its line number and cells.
struct Csv<'a> {
    file: &'a str,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    width: usize,
}

impl<'a> Csv<'a> {
    fn open(t: Table<'a>, headers: &[&[&str]]) -> Result<(Csv<'a>, usize)> {
        let mut lines = t.text.lines().enumerate();
        for (i, raw) in lines.by_ref() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(str::trim).collect();
            let Some(k) = headers.iter().position(|h| *h == cols.as_slice()) else {
                let want: Vec<String> = headers.iter().map(|h| h.join(",")).collect();
                return Err(at(
                    t.file,
                    i + 1,
                    "header",
                    format!("`{}`: expected {}", clip(line), want.join(" or ")),
                ));
            };
            return Ok((
                Csv {
                    file: t.file,
                    lines,
                    width: cols.len(),
                },
                k,
            ));
        }
        Err(Error::invalid(
            t.file,
            "header",
            format!(
                "empty table (expected the header `{}`)",
                headers[0].join(",")
            ),
        ))
    }

    /// The next row: its line number and its cells (exactly `width` of them).
    fn row(&mut self, cells: &mut Vec<&'a str>) -> Result<Option<usize>> {
        for (i, raw) in self.lines.by_ref() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            cells.clear();
            cells.extend(line.split(',').map(str::trim));
            if cells.len() != self.width {
                return Err(at(
                    self.file,
                    i + 1,
                    "row",
                    format!("{} cells, the header has {}", cells.len(), self.width),
                ));
            }
            return Ok(Some(i + 1));
        }
        Ok(None)
    }

    fn state(&self, cell: &str, n: usize, ln: usize, field: &str) -> Result<usize> {
        let s = cell.strip_prefix('s').unwrap_or(cell);
        match s.parse::<usize>() {
            Ok(s) if s < n => Ok(s),
            _ => Err(at(
                self.file,
                ln,
                field,
                format!("`{cell}` is not a state 0..{} (or s0..s{})", n - 1, n - 1),
            )),
        }
    }

    fn action(&self, cell: &str, names: &[String], ln: usize) -> Result<usize> {
        if let Some(a) = names.iter().position(|x| x == cell) {
            return Ok(a);
        }
        match cell.parse::<usize>() {
            Ok(a) if a < names.len() => Ok(a),
            _ => Err(at(
                self.file,
                ln,
                "action",
                format!(
                    "`{cell}` is not an action 0..{} (or a name of state 0's choices)",
                    names.len() - 1
                ),
            )),
        }
    }

    fn number<S: Scalar>(&self, cell: &str, ln: usize, field: &str) -> Result<S> {
        value(cell).map_err(|e| at(self.file, ln, field, e))
    }
}

/// ζ: `state,action,zeta` (every pair exactly once) or, for one action, `state,zeta`.
fn zeta_table<S: Scalar>(t: Table, mdp: &TabularMdp<S>) -> Result<Vec<S>> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let (mut csv, form) = Csv::open(t, &[&["state", "action", "zeta"], &["state", "zeta"]])?;
    if form == 1 && m != 1 {
        return Err(Error::invalid(
            t.file,
            "header",
            format!(
                "`state,zeta` gives ζ(s,π) and fits a chain; this model has {m} actions: use state,action,zeta"
            ),
        ));
    }
    let names = &mdp.action_names;
    let mut zeta: Vec<Option<S>> = vec![None; n * m];
    let mut cells = Vec::new();
    while let Some(ln) = csv.row(&mut cells)? {
        let s = csv.state(cells[0], n, ln, "state")?;
        let a = if form == 0 {
            csv.action(cells[1], names, ln)?
        } else {
            0
        };
        let z: S = csv.number(cells[cells.len() - 1], ln, "zeta")?;
        if z < S::zero() {
            return Err(at(
                t.file,
                ln,
                "zeta",
                format!("ζ = {} is negative", z.show()),
            ));
        }
        let slot = &mut zeta[s * m + a];
        if slot.is_some() {
            return Err(at(t.file, ln, "state", format!("ζ(s{s},{a}) given twice")));
        }
        *slot = Some(z);
    }
    let mut out = Vec::with_capacity(n * m);
    for (k, z) in zeta.into_iter().enumerate() {
        match z {
            Some(z) => out.push(z),
            None => {
                return Err(Error::invalid(
                    t.file,
                    "rows",
                    format!(
                        "ζ(s{},{}) is missing (every pair needs a row)",
                        k / m,
                        k % m
                    ),
                ));
            }
        }
    }
    Ok(out)
}

/// π: `state,action,prob`; pairs left out have probability 0.
fn policy_table<S: Scalar>(t: Table, mdp: &TabularMdp<S>) -> Result<Policy<S>> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let (mut csv, _) = Csv::open(t, &[&["state", "action", "prob"]])?;
    let mut probs = vec![S::zero(); n * m];
    let mut seen = vec![false; n * m];
    let mut cells = Vec::new();
    while let Some(ln) = csv.row(&mut cells)? {
        let s = csv.state(cells[0], n, ln, "state")?;
        let a = csv.action(cells[1], &mdp.action_names, ln)?;
        let p: S = csv.number(cells[2], ln, "prob")?;
        if seen[s * m + a] {
            return Err(at(t.file, ln, "state", format!("π({a}|s{s}) given twice")));
        }
        seen[s * m + a] = true;
        probs[s * m + a] = p;
    }
    Ok(Policy {
        n_actions: m,
        probs,
    })
}

/// D: `state,action,reward,next`, each `next` in the support of `P(·|state,action)`.
fn dataset_table<S: Scalar>(t: Table, mdp: &TabularMdp<S>) -> Result<Vec<Sample<S>>> {
    let n = mdp.n_states;
    let (mut csv, _) = Csv::open(t, &[&["state", "action", "reward", "next"]])?;
    let mut out = Vec::new();
    let mut cells = Vec::new();
    while let Some(ln) = csv.row(&mut cells)? {
        let s = csv.state(cells[0], n, ln, "state")?;
        let a = csv.action(cells[1], &mdp.action_names, ln)?;
        let r: S = csv.number(cells[2], ln, "reward")?;
        let next = csv.state(cells[3], n, ln, "next")?;
        if !mdp.support(s, a).contains(&(next as u32)) {
            return Err(at(
                t.file,
                ln,
                "next",
                format!("s{next} is not a successor of (s{s}, {a}) in the model"),
            ));
        }
        out.push(Sample { s, a, r, next });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MDP: &str = "// an MDP a Storm user brings\n@type: MDP\n@value_type: rational\n@reward_models\nzeta pi\n@nr_states\n2\n@nr_choices\n4\n@model\nstate 0 init dataset\n\taction go [1/2, 1]\n\t\t1 : 1\n\taction stay [0, 0]\n\t\t0 : 1\nstate 1\n\taction go [1, 1/2]\n\t\t0 : 1/2\n\t\t1 : 1/2\n\taction stay [1, 1/2]\n\t\t1 : 1\n";

    fn tables() -> Tables<'static> {
        Tables {
            gamma: Some("9/10"),
            ..Default::default()
        }
    }

    fn err(text: &str, t: &Tables) -> String {
        match parse(text, "m.drn", "m", t) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn an_mdp_with_reward_models_reads_into_an_instance() {
        let AnyInstance::Exact(i) = parse(MDP, "m.drn", "m", &tables()).unwrap() else {
            panic!("not exact")
        };
        assert_eq!((i.mdp.n_states, i.mdp.n_actions), (2, 2));
        assert_eq!(i.mdp.action_names, vec!["go", "stay"]);
        assert_eq!(i.policy.probs[0], Rational::from_integer(1.into()));
        assert_eq!(i.policy.probs[2], Rational::new(1.into(), 2.into()));
        assert_eq!(i.zeta[0], Rational::new(1.into(), 2.into()));
        assert_eq!(i.mdp.support(1, 0), &[0, 1]);
        // D: the labelled state 0 with π's one support transition (go → 1).
        assert_eq!(i.dataset.len(), 1);
        assert_eq!(
            (i.dataset[0].s, i.dataset[0].a, i.dataset[0].next),
            (0, 0, 1)
        );
    }

    #[test]
    fn side_tables_override_the_reward_models() {
        let zeta = "state,action,zeta\n0,go,0\n0,1,1\ns1,0,1/4\n1,stay,2\n";
        let policy = "state,action,prob\n0,stay,1\n1,go,1\n";
        let data = "state,action,reward,next\n1,0,1/2,0\n";
        let t = Tables {
            gamma: Some("0.9"),
            zeta: Some(Table {
                file: "z.csv",
                text: zeta,
            }),
            policy: Some(Table {
                file: "p.csv",
                text: policy,
            }),
            dataset: Some(Table {
                file: "d.csv",
                text: data,
            }),
        };
        let AnyInstance::Exact(i) = parse(MDP, "m.drn", "m", &t).unwrap() else {
            panic!("not exact")
        };
        assert_eq!(i.zeta[2], Rational::new(1.into(), 4.into()));
        assert_eq!(i.policy.probs[1], Rational::from_integer(1.into()));
        assert_eq!(i.dataset.len(), 1);
        assert_eq!(i.dataset[0].r, Rational::new(1.into(), 2.into()));
    }

    #[test]
    fn bad_inputs_are_errors_naming_file_line_and_field() {
        let t = tables();
        let cases: &[(&str, &str)] = &[
            (
                "@type: MDP\n@nr_states\n1000000000000\n@model\n",
                "line 3, nr_states",
            ),
            ("@type: CTMC\n", "line 1, @type"),
            ("@type: DTMC\n@value_type: parametric\n", "@value_type"),
            ("@type: DTMC\n@model\n", "@nr_states"),
            (
                "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\t\t3 : 1\n",
                "line 6, transition target",
            ),
            (
                "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\t\t0 : 1/2\n",
                "sum to 0.5",
            ),
            (
                "@type: DTMC\n@nr_states\n2\n@model\nstate 0\n\t\t0 : 1\n",
                "declares 2 states",
            ),
            (
                "@type: DTMC\n@nr_states\n2\n@model\nstate 1\n\t\t0 : 1\n",
                "line 5, state id",
            ),
            (
                "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\t\t0 : x\n",
                "line 6, transition probability",
            ),
            (
                "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\t\t0 1\n",
                "target : probability",
            ),
            ("@type: DTMC\n@nr_states\n1\n@model\nstate 0\n", "deadlock"),
            (
                "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\t\t0 : 1\n",
                "no ζ",
            ),
            ("@bogus\n", "line 1, header"),
            ("", "@model"),
        ];
        for (text, want) in cases {
            let e = err(text, &t);
            assert!(e.starts_with("m.drn") || e.contains("m.drn"), "{e}");
            assert!(e.contains(want), "{want:?} not in {e:?}");
        }
        let e = err(MDP, &Tables::default());
        assert!(e.contains("--gamma"), "{e}");
        let bad = Tables {
            zeta: Some(Table {
                file: "z.csv",
                text: "state,action,zeta\n0,0,1\n",
            }),
            ..tables()
        };
        let e = err(MDP, &bad);
        assert!(e.contains("z.csv") && e.contains("missing"), "{e}");
        let bad = Tables {
            zeta: Some(Table {
                file: "z.csv",
                text: "state,action,zeta\n0,7,1\n",
            }),
            ..tables()
        };
        let e = err(MDP, &bad);
        assert!(e.contains("z.csv: line 2, action"), "{e}");
        let mdp_uneven = MDP.replace("\taction stay [1, 1/2]\n\t\t1 : 1\n", "");
        assert!(err(&mdp_uneven, &tables()).contains("same actions in every state"));
    }

    #[test]
    fn garbage_never_panics() {
        let t = tables();
        let mut seed = 7u64;
        let bytes: Vec<char> = "@state action 01:/[], \n\t-.".chars().collect();
        for len in 0..400 {
            let mut s = String::from("@type: DTMC\n@nr_states\n3\n@reward_models\nzeta\n@model\n");
            for _ in 0..len {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                s.push(bytes[(seed >> 33) as usize % bytes.len()]);
            }
            let _ = parse(&s, "g.drn", "g", &t);
            let _ = parse(&MDP[..len.min(MDP.len())], "g.drn", "g", &t);
        }
    }

    #[test]
    fn export_reads_back_on_every_teaching_fixture() {
        for (name, text) in crate::examples::TEACH {
            let inst = crate::fixture::parse(text, name, name).unwrap();
            let Ok(model) = drn_any(&inst, &PrismOptions::default()) else {
                continue;
            };
            assert!(model.text.starts_with(HEADER) && model.text.is_ascii());
            let back = parse(&model.text, name, name, &tables()).unwrap();
            assert_eq!(matches!(back, AnyInstance::Exact(_)), model.exact, "{name}");
        }
    }
}
