//! The PRISM export: the Markov chain induced by π, for an independent check of Definition 2.
//!
//! For an instance (MDP, π, ζ, threshold `c`, dataset D) the export is a PRISM `dtmc` with one
//! variable `s : [0..n-1]` and one command per state,
//!
//! ```text
//! P_π(s'|s) = Σ_a π(a|s) P(s'|s,a)        (the chain of the paper's Sec. 3 setting under π)
//! ```
//!
//! the label `"reliable"` on `G_f(π) = { s : ζ_f(s,π) ≤ c }` (Definition 1, Eq. 2) and the
//! initial states `D ∩ G` (under the chosen reading of "s ∈ D"). Definition 2 (π is reliable:
//! every state reachable from `D ∩ G` under π lies in `G`) holds exactly when
//! `P>=1 [ G "reliable" ]` holds in every initial state: with positive probabilities on exactly
//! the support edges, "with probability 1 always in G" is "no path leaves G". The full encoding,
//! the empty cases and the f64 conventions are in `theory/export-prism.md`.
//!
//! The region, the threshold and the dataset states are computed as [`crate::certificate::certify`]
//! computes them ([`reliable_region`], [`dataset_states`]); [`reference`] reports the verdict of
//! [`check_reliable`] for the same options, which is what a model checker's answer is compared to.

use crate::error::{Error, Result};
use crate::fixture::AnyInstance;
use crate::mdp::{DatasetStates, Instance, dataset_states};
use crate::num::{Rational, Scalar, Tri};
use crate::theory::Settings;
use crate::theory::region::{Region, reliable_region};
use crate::theory::reliable::check_reliable;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The query: Definition 2 holds iff it holds in every initial state of the export.
pub const PROPERTY: &str = "P>=1 [ G \"reliable\" ]";

/// [`PROPERTY`] reduced over the initial states, for PRISM's or Storm's command line.
pub const PROPERTY_FILTERED: &str = "filter(forall, P>=1 [ G \"reliable\" ], \"init\")";

/// The header line every export starts with (the arithmetic follows it).
pub const HEADER: &str = "// luc-export prism/1";

/// Largest `|Σ_{s'} P_π(s'|s) − 1|` accepted for an f64 row (each of π(·|s) and P(·|s,a) is
/// validated to within 1e-9 of 1 when a fixture is read, so their mixture is within about 2e-9).
pub const F64_ROW_TOLERANCE: f64 = 1e-8;

/// What to do with states whose membership in `G` is undecided: `ζ(s,π)` within the f64
/// tolerance of `c` (never happens in exact arithmetic), where `luc check` reports `undecided`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Undecided {
    /// Refuse to export (an error naming the states).
    #[default]
    Refuse,
    /// Export them as members of `G` (a warning is recorded).
    Inside,
    /// Export them as non-members of `G` (a warning is recorded).
    Outside,
}

impl Undecided {
    /// `refuse`, `inside` or `outside`.
    pub fn parse(s: &str) -> Option<Undecided> {
        match s {
            "refuse" => Some(Undecided::Refuse),
            "inside" | "in" => Some(Undecided::Inside),
            "outside" | "out" => Some(Undecided::Outside),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Undecided::Refuse => "refuse",
            Undecided::Inside => "inside",
            Undecided::Outside => "outside",
        }
    }
}

/// Options of the export (and of [`reference`], which must be given the same ones).
#[derive(Clone, Debug)]
pub struct PrismOptions {
    /// What "s ∈ D" means; `None`: the instance's own reading (`dataset_states` of the fixture).
    pub reading: Option<DatasetStates>,
    /// The f64 comparison tolerance of `ζ(s,π) ≤ c` (ignored in exact arithmetic); the default
    /// is that of `luc check` ([`Settings::default`]).
    pub tolerance: f64,
    /// How states with undecided membership (f64 only) are exported.
    pub undecided: Undecided,
}

impl Default for PrismOptions {
    fn default() -> Self {
        PrismOptions {
            reading: None,
            tolerance: Settings::default().tolerance,
            undecided: Undecided::Refuse,
        }
    }
}

/// An export: the PRISM text and what it encodes.
#[derive(Clone, Debug)]
pub struct ChainExport {
    /// The PRISM model (ASCII, newline-terminated).
    pub text: String,
    /// Values of `s` in the model: the MDP's states, plus one when there is a sentinel.
    pub n_states: usize,
    /// Probabilities written as exact `p/q` rationals (`true`) or as f64 decimals.
    pub exact: bool,
    /// The reading of "s ∈ D" used.
    pub reading: DatasetStates,
    /// `G` as exported (the label `"reliable"`, without the sentinel), sorted.
    pub region: Vec<usize>,
    /// The dataset states under `reading` (the label `"dataset"`), sorted.
    pub dataset: Vec<usize>,
    /// The initial states: `D ∩ G`, or `[sentinel]` when `D ∩ G` is empty.
    pub initial: Vec<usize>,
    /// The extra state `s = n` added when `D ∩ G` is empty (Definition 2 then holds vacuously and
    /// PRISM needs at least one initial state): initial, labelled `"reliable"`, a self-loop.
    pub sentinel: Option<usize>,
    /// Things a user should know (undecided states exported one way; literals beyond PRISM's
    /// 32-bit integers).
    pub warnings: Vec<String>,
}

/// Our own Definition 2 verdict for the region and dataset states the export encodes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reference {
    /// [`check_reliable`]'s verdict (always decided: undecided states were resolved or refused).
    pub holds: bool,
    /// `D ∩ G`, sorted (empty: Definition 2 holds vacuously).
    pub initial: Vec<usize>,
    /// The states of `D ∩ G` from which a state outside `G` is reachable under π, sorted (the
    /// initial states where `P>=1 [ G "reliable" ]` fails). Empty iff `holds`.
    pub violating: Vec<usize>,
}

/// What the export and the reference share: the validated instance's region and D.
pub(super) struct Prepared<S: Scalar> {
    pub(super) reading: DatasetStates,
    pub(super) threshold: S,
    pub(super) region: Region<S>,
    /// The undecided states and how they were resolved (for comments).
    pub(super) undecided: Vec<usize>,
    pub(super) dataset: Vec<usize>,
    pub(super) initial: Vec<usize>,
    pub(super) warnings: Vec<String>,
}

fn bad(inst_name: &str, msg: impl std::fmt::Display) -> Error {
    Error::Unsupported(format!(
        "{inst_name}: cannot export the induced chain: {msg}"
    ))
}

/// Checks the shapes and numbers an export relies on (an [`Instance`] built by hand need not
/// have gone through fixture validation), so that a bad instance is an error, never a panic.
fn validate<S: Scalar>(inst: &Instance<S>) -> Result<()> {
    let name = inst.name.as_str();
    let mdp = &inst.mdp;
    let (n, m) = (mdp.n_states, mdp.n_actions);
    if n == 0 || m == 0 {
        return Err(bad(name, format!("{n} states and {m} actions")));
    }
    // PRISM integers are 32-bit; the sentinel takes one more value.
    if n >= i32::MAX as usize {
        return Err(bad(
            name,
            format!("{n} states do not fit PRISM's 32-bit integers"),
        ));
    }
    if mdp.state_names.len() != n {
        return Err(bad(
            name,
            format!("{} state names for {n} states", mdp.state_names.len()),
        ));
    }
    if inst.policy.n_actions != m || inst.policy.probs.len() != n * m {
        return Err(bad(
            name,
            format!(
                "the policy has {} entries over {} actions, expected {} over {m}",
                inst.policy.probs.len(),
                inst.policy.n_actions,
                n * m
            ),
        ));
    }
    if inst.zeta.len() != n * m {
        return Err(bad(
            name,
            format!("ζ has {} entries, expected {}", inst.zeta.len(), n * m),
        ));
    }
    let finite = |x: &S| S::EXACT || x.as_f64().is_finite();
    for s in 0..n {
        for a in 0..m {
            let p = inst.policy.prob(s, a);
            if !finite(p) || *p < S::zero() {
                return Err(bad(
                    name,
                    format!("π({a}|{s}) = {} is not a probability", p.show()),
                ));
            }
            let z = &inst.zeta[s * m + a];
            if !finite(z) {
                return Err(bad(
                    name,
                    format!("ζ({s},{a}) = {} is not finite", z.show()),
                ));
            }
            for (t, q) in mdp.transitions(s, a) {
                if t >= n {
                    return Err(bad(name, format!("P(·|{s},{a}) has successor {t} ≥ {n}")));
                }
                if !finite(&q) || q <= S::zero() || q > S::one() {
                    return Err(bad(
                        name,
                        format!(
                            "P({t}|{s},{a}) = {} is not a positive probability",
                            q.show()
                        ),
                    ));
                }
            }
        }
    }
    for (i, x) in inst.dataset.iter().enumerate() {
        if x.s >= n || x.next >= n || x.a >= m {
            return Err(bad(
                name,
                format!(
                    "dataset[{i}] = ({}, {}, ·, {}) is out of range",
                    x.s, x.a, x.next
                ),
            ));
        }
    }
    Ok(())
}

pub(super) fn prepare<S: Scalar>(inst: &Instance<S>, opts: &PrismOptions) -> Result<Prepared<S>> {
    validate(inst)?;
    let name = inst.name.as_str();
    // As in `certify`: the fixture's (or the command line's) threshold c.
    let Some(c) = inst.threshold.clone() else {
        return Err(Error::Usage(format!(
            "{name}: no threshold: give `threshold` in the fixture or --threshold"
        )));
    };
    if !S::EXACT && !c.as_f64().is_finite() {
        return Err(bad(name, "the threshold is not finite"));
    }
    let n = inst.mdp.n_states;
    let reading = opts.reading.unwrap_or(inst.dataset_states);
    let mut warnings = Vec::new();
    // Definition 1 (Eq. 2), computed exactly as `certify` does.
    let mut region = reliable_region(inst.zeta_pi(), c.clone(), opts.tolerance);
    let undecided = std::mem::take(&mut region.undecided);
    if !undecided.is_empty() {
        let list = state_list(inst, &undecided);
        match opts.undecided {
            Undecided::Refuse => {
                return Err(Error::Unsupported(format!(
                    "{name}: cannot export the induced chain: the membership in G of {list} is undecided \
                     (ζ(s,π) within the tolerance {} of c = {}; `luc check` reports `undecided`); \
                     export them as inside or outside G explicitly",
                    opts.tolerance,
                    c.show()
                )));
            }
            Undecided::Inside | Undecided::Outside => {
                let inside = opts.undecided == Undecided::Inside;
                for &s in &undecided {
                    region.member[s] = Tri::from_bool(inside);
                }
                region.inside = (0..n).filter(|&s| region.member[s] == Tri::True).collect();
                region.outside = (0..n).filter(|&s| region.member[s] == Tri::False).collect();
                warnings.push(format!(
                    "membership in G of {list} is undecided (ζ(s,π) within the tolerance {} of c = {}): exported as {} G",
                    opts.tolerance,
                    c.show(),
                    if inside { "inside" } else { "outside" }
                ));
            }
        }
    }
    let dataset = dataset_states(n, &inst.dataset, reading);
    let initial: Vec<usize> = dataset
        .iter()
        .copied()
        .filter(|&s| region.surely_in(s))
        .collect();
    Ok(Prepared {
        reading,
        threshold: c,
        region,
        undecided,
        dataset,
        initial,
        warnings,
    })
}

/// `s0 (\`a\`), s1 (\`b\`)`, shortened after 10.
fn state_list<S: Scalar>(inst: &Instance<S>, states: &[usize]) -> String {
    let mut out: Vec<String> = states
        .iter()
        .take(10)
        .map(|&s| format!("s={s} ({})", ascii(&inst.mdp.state_names[s])))
        .collect();
    if states.len() > 10 {
        out.push(format!("and {} more", states.len() - 10));
    }
    out.join(", ")
}

/// A name as ASCII for a PRISM comment: control and non-ASCII characters escaped.
pub(super) fn ascii(name: &str) -> String {
    name.chars().flat_map(char::escape_default).collect()
}

/// A PRISM Boolean expression over `s` true exactly on `states` (sorted, distinct): `false` when
/// empty, otherwise a disjunction of `s=a` and of `(s>=a & s<=b)` for runs of three or more.
pub fn state_set_expr(states: &[usize]) -> String {
    if states.is_empty() {
        return "false".into();
    }
    let mut parts = Vec::new();
    let mut i = 0;
    while i < states.len() {
        let mut j = i;
        while j + 1 < states.len() && states[j + 1] == states[j] + 1 {
            j += 1;
        }
        if j - i >= 2 {
            parts.push(format!("(s>={} & s<={})", states[i], states[j]));
        } else {
            for k in i..=j {
                parts.push(format!("s={}", states[k]));
            }
        }
        i = j + 1;
    }
    parts.join(" | ")
}

/// A probability as a PRISM literal: `p/q` (or `p`) for exact rationals, the shortest decimal
/// that reads back as the same f64 (never an exponent) otherwise.
fn literal<S: Scalar>(
    p: &S,
    warnings: &mut Vec<String>,
    what: &dyn Fn() -> String,
) -> Result<String> {
    if let Some(r) = (p as &dyn std::any::Any).downcast_ref::<Rational>() {
        let bits = r.numer().bits().max(r.denom().bits());
        if bits > 63 {
            return Err(Error::Unsupported(format!(
                "cannot export to PRISM: {} = {} has a numerator or denominator beyond 64-bit integers (Storm's and PRISM's literals)",
                what(),
                p.show()
            )));
        }
        if bits > 31 && !warnings.iter().any(|w| w.contains("32-bit")) {
            warnings.push(format!(
                "{} = {} (and maybe others) has a numerator or denominator beyond 32-bit integers: Storm reads it exactly, PRISM's integers are 32-bit",
                what(),
                p.show()
            ));
        }
        return Ok(p.show());
    }
    let x = p.as_f64();
    Ok(format!("{x}"))
}

/// Writes the Markov chain induced by `inst.policy` as a PRISM `dtmc` for the cross-check of
/// Definition 2 (see the module documentation and `theory/export-prism.md`).
///
/// Errors ([`Error::Usage`] without a threshold, [`Error::Unsupported`] otherwise): a malformed
/// instance, a row of the chain that does not sum to 1 (exactly, or within
/// [`F64_ROW_TOLERANCE`] in f64), an f64 product `π(a|s)·P(s'|s,a)` that underflows to 0, a
/// rational beyond 64-bit literals, and undecided f64 membership under [`Undecided::Refuse`].
pub fn prism<S: Scalar>(inst: &Instance<S>, opts: &PrismOptions) -> Result<ChainExport> {
    let prep = prepare(inst, opts)?;
    let name = inst.name.as_str();
    let mdp = &inst.mdp;
    let n = mdp.n_states;
    let mut warnings = prep.warnings.clone();
    let sentinel = if prep.initial.is_empty() {
        Some(n)
    } else {
        None
    };
    let n_states = n + usize::from(sentinel.is_some());
    let zp = &prep.region.zeta_pi;
    let in_d = {
        let mut v = vec![false; n];
        for &s in &prep.dataset {
            v[s] = true;
        }
        v
    };

    let mut t = String::new();
    let w = &mut t;
    // `write!` to a String cannot fail.
    let _ = writeln!(w, "{HEADER} (arithmetic: {})", S::MODE);
    let _ = writeln!(
        w,
        "// The Markov chain induced by the policy pi of the fixture `{}`:",
        ascii(name)
    );
    let _ = writeln!(w, "//   P_pi(s'|s) = sum_a pi(a|s) P(s'|s,a)");
    if S::EXACT {
        let _ = writeln!(w, "// (exact rationals p/q: every row sums to exactly 1).");
    } else {
        let _ = writeln!(
            w,
            "// (f64 products written as shortest round-trip decimals: a row may differ from 1 by rounding,\n// at most {F64_ROW_TOLERANCE:e}; Definition 2 depends only on which probabilities are positive)."
        );
    }
    let _ = writeln!(
        w,
        "// Label \"reliable\": the region G = {{ s : zeta(s,pi) <= c }} of Definition 1 (Eq. 2), c = {}.",
        prep.threshold.show()
    );
    let _ = writeln!(
        w,
        "// Initial states: the dataset states in G (D cap G), \"s in D\" read as `{}`.",
        prep.reading.name()
    );
    let _ = writeln!(
        w,
        "// Definition 2 (pi is reliable) holds iff {PROPERTY} holds in every initial state:"
    );
    let _ = writeln!(w, "//   {PROPERTY_FILTERED}");
    if let Some(x) = sentinel {
        let _ = writeln!(
            w,
            "// D cap G is empty, so Definition 2 holds vacuously; PRISM needs an initial state: the\n// sentinel s={x} (not a state of the MDP) is the only one, labelled \"reliable\", with a self-loop."
        );
    }
    let _ = writeln!(w, "dtmc");
    let _ = writeln!(w);
    let _ = writeln!(w, "module induced");
    let _ = writeln!(w, "  s : [0..{}];", n_states - 1);
    for s in 0..n {
        let row = induced_row(inst, s)?;
        let status = match prep.region.member[s] {
            Tri::True => "in G",
            _ => "not in G",
        };
        let undecided = if prep.undecided.binary_search(&s).is_ok() {
            " (undecided within the tolerance, exported so)"
        } else {
            ""
        };
        let _ = writeln!(
            w,
            "  // s={s} `{}`: zeta(s,pi) = {}, {status}{undecided}{}",
            ascii(&mdp.state_names[s]),
            zp[s].show(),
            if in_d[s] { ", in D" } else { "" }
        );
        let mut updates = Vec::with_capacity(row.len());
        for (succ, p) in &row {
            let lit = literal(p, &mut warnings, &|| format!("P_pi({succ}|{s})"))?;
            updates.push(format!("{lit}:(s'={succ})"));
        }
        let _ = writeln!(w, "  [] s={s} -> {};", updates.join(" + "));
    }
    if let Some(x) = sentinel {
        let _ = writeln!(
            w,
            "  // s={x}: sentinel (not a state of the MDP), see the header"
        );
        let _ = writeln!(w, "  [] s={x} -> 1:(s'={x});");
    }
    let _ = writeln!(w, "endmodule");
    let _ = writeln!(w);
    let initial = match sentinel {
        Some(x) => vec![x],
        None => prep.initial.clone(),
    };
    let _ = writeln!(w, "init {} endinit", state_set_expr(&initial));
    let _ = writeln!(w);
    let mut reliable = prep.region.inside.clone();
    reliable.extend(sentinel);
    let _ = writeln!(w, "label \"reliable\" = {};", state_set_expr(&reliable));
    let _ = writeln!(w, "label \"dataset\" = {};", state_set_expr(&prep.dataset));

    Ok(ChainExport {
        text: t,
        n_states,
        exact: S::EXACT,
        reading: prep.reading,
        region: prep.region.inside.clone(),
        dataset: prep.dataset,
        initial,
        sentinel,
        warnings,
    })
}

/// The row `P_π(·|s) = Σ_a π(a|s) P(·|s,a)` of the induced chain, successors merged and sorted:
/// the model both exports write. An error if a product underflows to 0 in f64 (it would drop a
/// transition of the support, which Definition 2 depends on) or if the row does not sum to 1
/// (exactly, or within [`F64_ROW_TOLERANCE`]).
pub(super) fn induced_row<S: Scalar>(inst: &Instance<S>, s: usize) -> Result<BTreeMap<usize, S>> {
    let name = inst.name.as_str();
    let mdp = &inst.mdp;
    let m = mdp.n_actions;
    let mut row: BTreeMap<usize, S> = BTreeMap::new();
    for a in 0..m {
        let pa = inst.policy.prob(s, a);
        if *pa <= S::zero() {
            continue;
        }
        for (succ, p) in mdp.transitions(s, a) {
            let term = pa.clone() * p.clone();
            if term <= S::zero() {
                return Err(bad(
                    name,
                    format!(
                        "π({a}|{s})·P({succ}|{s},{a}) = {}·{} underflows to 0 in f64, which would drop a transition of the support",
                        pa.show(),
                        p.show()
                    ),
                ));
            }
            *row.entry(succ).or_insert_with(S::zero) += &term;
        }
    }
    let mut sum = S::zero();
    for p in row.values() {
        sum += p;
    }
    let ok = if S::EXACT {
        sum == S::one()
    } else {
        (sum.as_f64() - 1.0).abs() <= F64_ROW_TOLERANCE
    };
    if !ok {
        return Err(bad(
            name,
            format!(
                "the induced row P_pi(·|{s}) sums to {}, not 1 (π(·|{s}) or P(·|{s},a) is not a distribution)",
                if S::EXACT {
                    sum.show()
                } else {
                    format!("{}", sum.as_f64())
                }
            ),
        ));
    }
    Ok(row)
}

/// [`prism`] for a fixture in whichever arithmetic it was read in.
pub fn prism_any(inst: &AnyInstance, opts: &PrismOptions) -> Result<ChainExport> {
    match inst {
        AnyInstance::Exact(i) => prism(i, opts),
        AnyInstance::Float(i) => prism(i, opts),
    }
}

/// Our Definition 2 verdict for exactly what [`prism`] exports with the same options: the
/// checker [`check_reliable`] on the same `G` and `D`, and, computed separately by a backward
/// search over the support graph of π, the initial states from which `G` can be left. The two
/// must agree (`holds` iff no violating start); a disagreement is an internal error.
pub fn reference<S: Scalar>(inst: &Instance<S>, opts: &PrismOptions) -> Result<Reference> {
    let prep = prepare(inst, opts)?;
    let mdp = &inst.mdp;
    let n = mdp.n_states;
    let verdict = check_reliable(mdp, &inst.policy, &prep.region, &prep.dataset, 0);
    // States that can reach a state outside G (themselves included), by a backward search.
    let mut rev: Vec<Vec<usize>> = vec![Vec::new(); n];
    for s in 0..n {
        for a in inst.policy.support(s) {
            for &t in mdp.support(s, a) {
                rev[t as usize].push(s);
            }
        }
    }
    let mut exits = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&s| !prep.region.surely_in(s)).collect();
    for &s in &stack {
        exits[s] = true;
    }
    while let Some(t) = stack.pop() {
        for &s in &rev[t] {
            if !exits[s] {
                exits[s] = true;
                stack.push(s);
            }
        }
    }
    let violating: Vec<usize> = prep.initial.iter().copied().filter(|&s| exits[s]).collect();
    let holds = match verdict.holds {
        Tri::True => true,
        Tri::False => false,
        Tri::Unknown => {
            return Err(Error::Unsupported(format!(
                "{}: internal: Def. 2 undecided on a resolved region",
                inst.name
            )));
        }
    };
    if holds != violating.is_empty() {
        return Err(Error::Unsupported(format!(
            "{}: internal: check_reliable says {holds}, the backward search finds violating starts {violating:?}",
            inst.name
        )));
    }
    Ok(Reference {
        holds,
        initial: prep.initial,
        violating,
    })
}

/// [`reference`] for a fixture in whichever arithmetic it was read in.
pub fn reference_any(inst: &AnyInstance, opts: &PrismOptions) -> Result<Reference> {
    match inst {
        AnyInstance::Exact(i) => reference(i, opts),
        AnyInstance::Float(i) => reference(i, opts),
    }
}

/// A PRISM/Storm properties file for the export: the query of Definition 2, reduced over the
/// initial states.
pub fn properties_file() -> String {
    format!(
        "// Definition 2 (reliable policy) holds iff this is true: {PROPERTY} in every initial state.\n{PROPERTY_FILTERED}\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture;
    use crate::mdp::{Policy, Sample, TabularMdp, ZetaSource};
    use crate::test_util::q_str as q;

    fn exact(name: &str) -> Instance<Rational> {
        match fixture::parse(crate::examples::get(name).unwrap(), name, name).unwrap() {
            AnyInstance::Exact(i) => i,
            AnyInstance::Float(_) => panic!("{name} is not exact"),
        }
    }

    /// A 3-state stochastic instance: s0 mixes two actions, s2 is outside G.
    fn small() -> Instance<Rational> {
        let names = |p: &str, k: usize| (0..k).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
        let rows = vec![
            vec![(1, q("1/3")), (2, q("2/3"))],
            vec![(1, q("1"))],
            vec![(0, q("1/2")), (1, q("1/2"))],
            vec![(2, q("1"))],
            vec![(2, q("1"))],
            vec![(2, q("1"))],
        ];
        let mdp = TabularMdp::stochastic(names("s", 3), names("a", 2), q("9/10"), rows, None);
        Instance {
            name: "small".into(),
            description: String::new(),
            mdp,
            dataset: vec![
                Sample {
                    s: 0,
                    a: 0,
                    r: q("0"),
                    next: 1,
                },
                Sample {
                    s: 2,
                    a: 0,
                    r: q("0"),
                    next: 0,
                },
            ],
            policy: Policy {
                n_actions: 2,
                probs: vec![q("1/2"), q("1/2"), q("1"), q("0"), q("0"), q("1")],
            },
            zeta: vec![q("0"), q("1/2"), q("1/4"), q("1"), q("1"), q("1")],
            zeta_source: ZetaSource::Explicit,
            threshold: Some(q("1/2")),
            horizon: None,
            dataset_states: DatasetStates::First,
            linear: None,
        }
    }

    #[test]
    fn exact_text_of_a_small_instance() {
        let model = prism(&small(), &PrismOptions::default()).unwrap();
        let expected = r#"// luc-export prism/1 (arithmetic: exact)
// The Markov chain induced by the policy pi of the fixture `small`:
//   P_pi(s'|s) = sum_a pi(a|s) P(s'|s,a)
// (exact rationals p/q: every row sums to exactly 1).
// Label "reliable": the region G = { s : zeta(s,pi) <= c } of Definition 1 (Eq. 2), c = 1/2.
// Initial states: the dataset states in G (D cap G), "s in D" read as `first`.
// Definition 2 (pi is reliable) holds iff P>=1 [ G "reliable" ] holds in every initial state:
//   filter(forall, P>=1 [ G "reliable" ], "init")
dtmc

module induced
  s : [0..2];
  // s=0 `s0`: zeta(s,pi) = 1/4, in G, in D
  [] s=0 -> 2/3:(s'=1) + 1/3:(s'=2);
  // s=1 `s1`: zeta(s,pi) = 1/4, in G
  [] s=1 -> 1/2:(s'=0) + 1/2:(s'=1);
  // s=2 `s2`: zeta(s,pi) = 1, not in G, in D
  [] s=2 -> 1:(s'=2);
endmodule

init s=0 endinit

label "reliable" = s=0 | s=1;
label "dataset" = s=0 | s=2;
"#;
        assert_eq!(model.text, expected);
        assert_eq!(model.initial, vec![0]);
        assert_eq!(model.region, vec![0, 1]);
        assert_eq!(model.sentinel, None);
        assert!(model.warnings.is_empty());
        let r = reference(&small(), &PrismOptions::default()).unwrap();
        assert_eq!(
            r,
            Reference {
                holds: false,
                initial: vec![0],
                violating: vec![0]
            }
        );
    }

    /// Parses the commands back: every row's probabilities sum to exactly 1, every state has one
    /// command, and the successors are in range.
    fn assert_rows_sum_to_one(model: &ChainExport) {
        let mut seen = vec![false; model.n_states];
        for line in model.text.lines() {
            let Some(rest) = line.trim().strip_prefix("[] s=") else {
                continue;
            };
            let (s, rhs) = rest.split_once(" -> ").unwrap();
            let s: usize = s.parse().unwrap();
            assert!(!seen[s], "two commands for s={s}");
            seen[s] = true;
            let rhs = rhs.strip_suffix(';').unwrap();
            let mut sum = Rational::from_integer(0.into());
            let mut succs = Vec::new();
            for u in rhs.split(" + ") {
                let (p, t) = u.split_once(":(s'=").unwrap();
                let t: usize = t.strip_suffix(')').unwrap().parse().unwrap();
                assert!(t < model.n_states);
                succs.push(t);
                let p = q(p);
                assert!(p > Rational::from_integer(0.into()));
                sum += p;
            }
            let mut sorted = succs.clone();
            sorted.dedup();
            assert_eq!(sorted, succs, "successors merged and sorted");
            assert_eq!(sum, Rational::from_integer(1.into()), "row of s={s}");
        }
        assert!(seen.iter().all(|&x| x), "a command per state");
    }

    #[test]
    fn every_teaching_fixture_exports_rows_summing_to_one() {
        for (name, text) in crate::examples::TEACH {
            let inst = fixture::parse(text, name, name).unwrap();
            for reading in [DatasetStates::First, DatasetStates::FirstAndNext] {
                let opts = PrismOptions {
                    reading: Some(reading),
                    ..Default::default()
                };
                let model = match prism_any(&inst, &opts) {
                    Ok(m) => m,
                    // f64 fixtures may have undecided membership; refusing is the contract.
                    Err(e) => {
                        assert!(
                            matches!(inst, AnyInstance::Float(_))
                                && e.to_string().contains("undecided"),
                            "{name}: {e}"
                        );
                        continue;
                    }
                };
                assert!(model.text.is_ascii(), "{name}");
                assert!(model.text.starts_with(HEADER));
                if model.exact {
                    assert_rows_sum_to_one(&model);
                }
                let r = reference_any(&inst, &opts).unwrap();
                assert_eq!(r.initial.is_empty(), model.sentinel.is_some());
            }
        }
    }

    #[test]
    fn empty_d_cap_g_gets_a_sentinel() {
        // vacuous-region: the policy makes the only dataset state uncertain.
        let inst = exact("vacuous-region");
        let model = prism(&inst, &PrismOptions::default()).unwrap();
        assert_eq!(model.sentinel, Some(2));
        assert_eq!(model.initial, vec![2]);
        assert!(model.text.contains("  s : [0..2];\n"));
        assert!(model.text.contains("  [] s=2 -> 1:(s'=2);\n"));
        assert!(model.text.contains("init s=2 endinit\n"));
        assert!(model.text.contains("label \"reliable\" = s=2;\n"));
        assert!(model.text.contains("label \"dataset\" = s=0;\n"));
        assert_rows_sum_to_one(&model);
        let r = reference(&inst, &PrismOptions::default()).unwrap();
        assert!(r.holds && r.initial.is_empty() && r.violating.is_empty());
    }

    #[test]
    fn empty_region_and_empty_dataset() {
        // G empty: every ζ above c.
        let mut inst = small();
        inst.threshold = Some(q("-1"));
        let model = prism(&inst, &PrismOptions::default()).unwrap();
        assert!(model.region.is_empty());
        assert!(model.text.contains("label \"reliable\" = s=3;\n"));
        assert!(reference(&inst, &PrismOptions::default()).unwrap().holds);
        // D empty: the label "dataset" is `false`.
        let mut inst = small();
        inst.dataset.clear();
        let model = prism(&inst, &PrismOptions::default()).unwrap();
        assert!(model.text.contains("label \"dataset\" = false;\n"));
        assert_eq!(model.sentinel, Some(3));
    }

    #[test]
    fn state_sets_compress_runs() {
        assert_eq!(state_set_expr(&[]), "false");
        assert_eq!(state_set_expr(&[4]), "s=4");
        assert_eq!(state_set_expr(&[0, 1]), "s=0 | s=1");
        assert_eq!(
            state_set_expr(&[0, 1, 2, 5, 7, 8, 9, 10]),
            "(s>=0 & s<=2) | s=5 | (s>=7 & s<=10)"
        );
    }

    #[test]
    fn readings_change_the_initial_states() {
        let inst = small();
        let first = prism(&inst, &PrismOptions::default()).unwrap();
        let opts = PrismOptions {
            reading: Some(DatasetStates::FirstAndNext),
            ..Default::default()
        };
        let both = prism(&inst, &opts).unwrap();
        assert_eq!(first.initial, vec![0]);
        assert_eq!(both.initial, vec![0, 1]);
        assert_eq!(both.reading, DatasetStates::FirstAndNext);
        let r = reference(&inst, &opts).unwrap();
        assert_eq!(r.violating, vec![0, 1]);
    }

    #[test]
    fn f64_undecided_membership_is_refused_or_resolved() {
        let mut inst = small().to_f64();
        // ζ(s1,π) = 0.25; c within the tolerance of it.
        inst.threshold = Some(0.25 + 1e-12);
        inst.zeta[2] = 0.25 + 2e-12;
        let err = prism(&inst, &PrismOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("undecided") && err.contains("s=1"), "{err}");
        assert!(reference(&inst, &PrismOptions::default()).is_err());
        for (u, in_g) in [(Undecided::Inside, true), (Undecided::Outside, false)] {
            let opts = PrismOptions {
                undecided: u,
                ..Default::default()
            };
            let m = prism(&inst, &opts).unwrap();
            assert_eq!(m.region.contains(&1), in_g);
            assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
            assert!(
                m.text
                    .contains("(undecided within the tolerance, exported so)")
            );
            assert!(!m.exact);
            assert!(
                m.text
                    .contains("[] s=0 -> 0.6666666666666666:(s'=1) + 0.3333333333333333:(s'=2);"),
                "{}",
                m.text
            );
        }
    }

    #[test]
    fn bad_instances_are_errors() {
        let mut inst = small();
        inst.threshold = None;
        assert!(matches!(
            prism(&inst, &PrismOptions::default()),
            Err(Error::Usage(_))
        ));
        let mut inst = small();
        inst.policy.probs[0] = q("1/4"); // π(·|s0) sums to 3/4
        let e = prism(&inst, &PrismOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("sums to 3/4"), "{e}");
        let mut inst = small();
        inst.policy.probs[1] = q("-1/2");
        assert!(prism(&inst, &PrismOptions::default()).is_err());
        let mut inst = small();
        inst.dataset[0].next = 7;
        let e = prism(&inst, &PrismOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("dataset[0]"), "{e}");
        let mut inst = small();
        inst.zeta.pop();
        assert!(prism(&inst, &PrismOptions::default()).is_err());
        assert!(reference(&inst, &PrismOptions::default()).is_err());
        let mut inst = small();
        inst.policy.probs.pop();
        assert!(prism(&inst, &PrismOptions::default()).is_err());
        let mut inst = small().to_f64();
        inst.zeta[0] = f64::NAN;
        assert!(prism(&inst, &PrismOptions::default()).is_err());
        let mut inst = small().to_f64();
        inst.policy.probs[0] = 1e-200;
        inst.policy.probs[1] = 1.0 - 1e-200;
        inst.mdp = TabularMdp::stochastic(
            inst.mdp.state_names.clone(),
            inst.mdp.action_names.clone(),
            0.9,
            vec![
                vec![(1, 1e-200), (2, 1.0)],
                vec![(1, 1.0)],
                vec![(0, 0.5), (1, 0.5)],
                vec![(2, 1.0)],
                vec![(2, 1.0)],
                vec![(2, 1.0)],
            ],
            None,
        );
        let e = prism(&inst, &PrismOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("underflows"), "{e}");
    }

    #[test]
    fn huge_rationals_are_refused_and_wide_ones_warned() {
        let mut inst = small();
        let big = q("1/36893488147419103232"); // 2^-65
        let one_minus = Rational::from_integer(1.into()) - big.clone();
        inst.policy.probs[0] = big;
        inst.policy.probs[1] = one_minus;
        let e = prism(&inst, &PrismOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("64-bit"), "{e}");
        let mut inst = small();
        let wide = q("1/4294967296"); // 2^-32
        inst.policy.probs[1] = Rational::from_integer(1.into()) - wide.clone();
        inst.policy.probs[0] = wide;
        let m = prism(&inst, &PrismOptions::default()).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        assert!(m.warnings[0].contains("32-bit"));
    }

    #[test]
    fn names_are_escaped_to_ascii() {
        let mut inst = small();
        inst.mdp.state_names[0] = "ζ-state\n".into();
        let m = prism(&inst, &PrismOptions::default()).unwrap();
        assert!(m.text.is_ascii());
        assert!(m.text.contains("`\\u{3b6}-state\\n`"), "{}", m.text);
    }
}
