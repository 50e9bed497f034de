//! The certificate: one entry per claim with a stable id, rendered as JSON or Markdown.
//!
//! | id | statement |
//! |---|---|
//! | `def1.region` | Def. 1, the region `G_f(π)` (always "holds": it is a computation) |
//! | `def2.reliable` | Def. 2, π is reliable |
//! | `def2.strong` | the stronger property `D ⊆ G` and every state reachable from D stays in G |
//! | `def3.cond1`, `def3.cond2`, `def3.lyapunov` | Def. 3, its conditions and their conjunction |
//! | `def3.exists` | some policy (deterministic or not) satisfies Def. 3 on this MDP, ζ and c |
//! | `def3.empirical` | Def. 3 (2) under the empirical model `P̂` of D (App. C.1) |
//! | `thm1.literal` | Thm. 1 as printed; `holds: false` exactly on a counterexample |
//! | `thm1.reachable` | the proved variant (closed-loop Lyapunov decrease) |
//! | `lemma2.identity` | Lemma 2, for every T by induction (cross-checked on every prefix up to the horizon) |
//! | `prop3.bound` | Prop. 3's bound (Eq. 78–81) for every T, under the paper's hypothesis |
//! | `prop1.existence` | Prop. 1, coverage ⇒ a reliable policy exists |

pub mod claims;
pub mod markdown;

pub use claims::ClaimId;

use crate::error::{Error, Result};
use crate::mdp::{Instance, dataset_states};
use crate::num::{Scalar, Tri};
use crate::theory::lemma2::{Lemma2Verdict, check_lemma2};
use crate::theory::lyapunov::{
    Def3EmpiricalVerdict, Def3Verdict, check_cond2_empirical, check_lyapunov,
};
use crate::theory::prop1::{Prop1Verdict, check_prop1};
use crate::theory::prop3::{Prop3Verdict, check_prop3};
use crate::theory::region::{Region, reliable_region};
use crate::theory::reliable::{Def2Verdict, check_reliable};
use crate::theory::thm1::{LiteralVerdict, ReachableVerdict, literal, reachable};
use crate::theory::{Settings, Trajectory};
use indexmap::IndexMap;
use serde::Serialize;
use serde_json::{Value, json};

pub const FORMAT: &str = "luc-certificate/1";

/// One claim's entry.
#[derive(Clone, Debug, Serialize)]
pub struct Claim {
    /// The statement checked, in the paper's words (condensed).
    pub statement: String,
    /// How it was read where the paper is ambiguous.
    pub reading: String,
    /// `true` (decided: it holds) / `false` (decided: it fails), or `null` for every other
    /// status.
    pub holds: Option<bool>,
    /// `verified` (decided true, completely), `falsified` (decided false), `bounded` (no
    /// counterexample in the part covered, which the evidence states; not decided), `vacuous`
    /// (nothing to check: an empty domain or a false hypothesis), `undecided` (within the f64
    /// tolerance, or a case the checker cannot settle; the evidence says why) or
    /// `not_applicable`.
    pub status: &'static str,
    /// This instance refutes the statement.
    pub counterexample: bool,
    pub evidence: Value,
}

impl Claim {
    fn new(statement: &str, reading: impl Into<String>, holds: Tri, evidence: Value) -> Claim {
        Claim {
            statement: statement.into(),
            reading: reading.into(),
            holds: holds.to_option(),
            status: match holds {
                Tri::True => "verified",
                Tri::False => "falsified",
                Tri::Unknown => "undecided",
            },
            counterexample: false,
            evidence,
        }
    }
    fn status(mut self, s: &'static str) -> Claim {
        self.status = s;
        self.holds = None;
        self
    }
    /// An implication "hypothesis ⇒ conclusion" on this instance: `vacuous` when the hypothesis
    /// is false (the instance does not exercise the statement), else as `holds`.
    fn implication(mut self, hypothesis: Tri) -> Claim {
        if hypothesis.is_false() {
            self = self.status("vacuous");
        }
        self
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct ModelInfo {
    pub states: usize,
    pub actions: usize,
    pub transitions: usize,
    pub deterministic: bool,
    pub gamma: Value,
    pub threshold: Value,
    pub dataset_size: usize,
    /// What "s ∈ D" meant: `first` or `first_and_next`.
    pub dataset_states: &'static str,
    pub d_states: Vec<usize>,
    pub zeta_source: crate::mdp::ZetaSource,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Def. 2 as decided (`null` when undecided or vacuous).
    pub reliable: Option<bool>,
    /// Def. 3 as decided (`null` when undecided or vacuous).
    pub lyapunov: Option<bool>,
    /// `D ∩ G = ∅`: Def. 2 holds of nothing, so nothing about the policy was certified.
    pub vacuous: bool,
    /// Ids of the claims this instance refutes.
    pub counterexamples: Vec<ClaimId>,
    /// `0` reliable and Lyapunov, both decided and not vacuous; `1` otherwise.
    pub exit_code: i32,
}

/// The serialisable certificate.
#[derive(Clone, Debug, Serialize)]
pub struct Certificate {
    pub format: &'static str,
    pub fixture: String,
    pub description: String,
    /// `exact` (rational arithmetic) or `f64`.
    pub mode: &'static str,
    /// The comparison tolerance (`null` in exact mode).
    pub tolerance: Option<f64>,
    pub settings: Settings,
    pub model: ModelInfo,
    pub summary: Summary,
    pub claims: IndexMap<ClaimId, Claim>,
}

impl Certificate {
    /// The entry of a claim. Panics on the two ids only the statistical certificate reports
    /// (`def2.perturbed`, `def2.recovery`).
    pub fn claim(&self, id: ClaimId) -> &Claim {
        &self.claims[&id]
    }
}

/// The typed verdicts behind a certificate (for renderers and tests).
#[derive(Clone, Debug)]
pub struct Report<S: Scalar> {
    pub region: Region<S>,
    pub def2: Def2Verdict<S>,
    pub def3: Def3Verdict<S>,
    pub def3_exists: crate::theory::lyapunov_exists::ExistsVerdict<S>,
    pub def3_empirical: Def3EmpiricalVerdict<S>,
    pub thm1: LiteralVerdict,
    pub thm1_reachable: ReachableVerdict<S>,
    pub lemma2: Lemma2Verdict<S>,
    pub prop3: Prop3Verdict<S>,
    pub prop1: Prop1Verdict<S>,
    pub certificate: Certificate,
}

fn to_value<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// Replays a Def. 2 counterexample: it must start in `D ∩ G`, follow the support of π and P, and
/// end outside `G`. A certificate never reports a trajectory that fails this.
pub fn replay_exit<S: Scalar>(
    inst: &Instance<S>,
    g: &Region<S>,
    d: &[usize],
    t: &Trajectory<S>,
) -> bool {
    let (Some(&first), Some(&last)) = (t.states.first(), t.states.last()) else {
        return false;
    };
    if d.binary_search(&first).is_err() || !g.surely_in(first) || g.member[last] != Tri::False {
        return false;
    }
    t.actions.len() + 1 == t.states.len()
        && t.states.windows(2).zip(&t.actions).all(|(w, &a)| {
            inst.policy.in_support(w[0], a) && inst.mdp.support(w[0], a).contains(&(w[1] as u32))
        })
}

/// The stronger property `D ⊆ G` with every state reachable from D in G: decided by one
/// search from all of D; the exit is a shortest path from D to a state not surely in G.
fn def2_strong<S: Scalar>(
    inst: &Instance<S>,
    g: &Region<S>,
    d: &[usize],
) -> (Tri, Option<Trajectory<S>>) {
    let (order, parent, _) = crate::theory::bfs(&inst.mdp, &inst.policy, d);
    let mut verdict = Tri::True;
    let mut exit = None;
    for &s in &order {
        let m = g.member[s];
        if m == Tri::False {
            return (
                Tri::False,
                Some(crate::theory::path_to(&parent, s, &g.zeta_pi)),
            );
        }
        if m == Tri::Unknown && exit.is_none() {
            verdict = Tri::Unknown;
            exit = Some(crate::theory::path_to(&parent, s, &g.zeta_pi));
        }
    }
    (verdict, exit)
}

/// Runs every checker on an instance and assembles the certificate.
pub fn certify<S: Scalar>(inst: &Instance<S>, settings: &Settings) -> Result<Report<S>> {
    let Some(c) = inst.threshold.clone() else {
        return Err(Error::Usage(format!(
            "{}: no threshold: give `threshold` in the fixture or --threshold",
            inst.name
        )));
    };
    let tol = settings.tolerance;
    let mdp = &inst.mdp;
    let d = dataset_states(mdp.n_states, &inst.dataset, inst.dataset_states);
    let zp = inst.zeta_pi();
    let g = reliable_region(zp.clone(), c.clone(), tol);
    let def2 = check_reliable(mdp, &inst.policy, &g, &d, settings.per_start_limit);
    if let Some(t) = &def2.exit
        && !replay_exit(inst, &g, &d, t)
    {
        return Err(Error::Unsupported(
            "internal: a Def. 2 counterexample failed its replay".into(),
        ));
    }
    let def3 = check_lyapunov(mdp, &inst.policy, &zp, &c, &d, tol);
    let def3_exists = crate::theory::lyapunov_exists::check_exists(mdp, &inst.zeta, &c, &d, tol);
    if S::EXACT && def3_exists.witness.is_some() && !def3_exists.witness_lyapunov.is_true() {
        return Err(Error::Unsupported(
            "internal: a def3.exists witness failed its replay".into(),
        ));
    }
    let def3_emp = check_cond2_empirical(mdp.n_states, &inst.policy, &zp, &inst.dataset, &d, tol);
    let thm1 = literal(mdp, &def3, &def2, &d);
    let thm1_r = reachable(mdp, &inst.policy, &zp, &def2, &d, tol);
    let horizon = inst.horizon.unwrap_or(settings.horizon);
    let lemma2 = check_lemma2(
        mdp,
        &inst.policy,
        &inst.zeta,
        &d,
        horizon,
        settings.path_budget,
        tol,
    );
    let mut weights = std::collections::BTreeMap::new();
    for x in &inst.dataset {
        *weights.entry(x.s).or_insert(0u64) += 1;
    }
    let weights: Vec<(usize, u64)> = weights.into_iter().collect();
    let prop3 = check_prop3(
        mdp,
        &inst.policy,
        &zp,
        &c,
        &d,
        &weights,
        settings.max_steps,
        settings.work_budget,
        tol,
    );
    let prop1 = check_prop1(mdp, &inst.zeta, &c, &inst.dataset, &d, tol);

    let mut claims: IndexMap<ClaimId, Claim> = IndexMap::new();
    let reading_d = format!("s ∈ D: {}", inst.dataset_states.name());
    claims.insert(
        ClaimId::Def1Region,
        Claim::new(
            "G_f(π) = { s : ζ_f(s,π) ≤ c }, ζ_f(s,π) = E_{a∼π(·|s)} ζ_f(s,a)",
            "Eq. 2",
            if g.undecided.is_empty() {
                Tri::True
            } else {
                Tri::Unknown
            },
            json!({
                "threshold": c.to_json(),
                "inside": g.inside, "outside": g.outside, "undecided": g.undecided,
                "zeta_pi": zp.iter().map(|z| z.to_json()).collect::<Vec<_>>(),
            }),
        ),
    );
    let mut d2 = Claim::new(
        "∀ s ∈ D ∩ G_f(π), every s_t ∈ supp P(s_t | s₀ = s, π) lies in G_f(π)",
        format!("{reading_d}; reachability over the supports of π and P"),
        def2.holds,
        to_value(&def2),
    );
    if def2.starts.is_empty() {
        // D ∩ G = ∅: the quantifier ranges over nothing.
        d2 = d2.status("vacuous");
    }
    claims.insert(ClaimId::Def2Reliable, d2);
    // D ⊆ G, and everything reachable from D stays in G.
    let (strong_holds, strong_exit) = def2_strong(inst, &g, &d);
    let mut d2s = Claim::new(
        "D ⊆ G_f(π), and every s_t ∈ supp P(s_t | s₀ = s, π) for s ∈ D lies in G_f(π)",
        format!("{reading_d}; stronger than Def. 2, which starts only from D ∩ G"),
        strong_holds,
        json!({ "outside_g_in_d": d.iter().copied().filter(|&s| g.member[s] != Tri::True).collect::<Vec<_>>(), "exit": to_value(&strong_exit) }),
    );
    if d.is_empty() {
        d2s = d2s.status("vacuous");
    }
    claims.insert(ClaimId::Def2Strong, d2s);
    // Def. 3 quantifies over D: with D = ∅ it says nothing.
    let def3_claim = |c: Claim| if d.is_empty() { c.status("vacuous") } else { c };
    claims.insert(
        ClaimId::Def3Cond1,
        def3_claim(Claim::new(
            "∀ s ∈ D: ζ_f(s,π) ≤ c",
            reading_d.clone(),
            def3.cond1,
            json!({ "violations": to_value(&def3.cond1_violations) }),
        )),
    );
    claims.insert(
        ClaimId::Def3Cond2,
        def3_claim(Claim::new(
            "∀ s ∈ D: max_{â ∈ supp π(·|s)} ζ_f(M(s,â),π) ≤ ζ_f(s,π)",
            format!(
                "{reading_d}; M read as: {}",
                if def3.reading == "support" {
                    "every successor in supp P(·|s,â) (stochastic MDP)"
                } else {
                    "the deterministic transition"
                }
            ),
            def3.cond2,
            json!({ "violations": to_value(&def3.cond2_violations) }),
        )),
    );
    claims.insert(
        ClaimId::Def3Lyapunov,
        def3_claim(Claim::new(
            "π is a Lyapunov policy: Def. 3 (1) ∧ (2)",
            reading_d.clone(),
            def3.lyapunov,
            json!({ "cond1": def3.cond1, "cond2": def3.cond2 }),
        )),
    );
    claims.insert(
        ClaimId::Def3Exists,
        def3_claim(Claim::new(
            "∃ π: π is a Lyapunov policy (Def. 3 (1) ∧ (2)) for this f, D and c",
            format!(
                "{reading_d}; every stationary policy (two-action mixtures suffice; decided by a fixed point, witness replayed); ζ(s,a) held at the fixture's table{}",
                match &inst.zeta_source {
                    crate::mdp::ZetaSource::BellmanGap { backup, .. } if backup == "policy" => {
                        " (the Bellman gap of the fixture's f under its own policy's backup: for another policy the gap itself would change)"
                    }
                    _ => "",
                }
            ),
            def3_exists.exists,
            to_value(&def3_exists),
        )),
    );
    // Def. 3 (2) as the offline agent can check it: successors from D's tuples, not from P.
    let model = crate::mdp::EmpiricalModel::new(mdp.n_states, mdp.n_actions, &inst.dataset);
    let unseen: Vec<Value> = d
        .iter()
        .flat_map(|&s| inst.policy.support(s).map(move |a| (s, a)))
        .filter(|&(s, a)| model.visited(s, a))
        .flat_map(|(s, a)| {
            let logged = &model.next[s * mdp.n_actions + a];
            mdp.support(s, a)
                .iter()
                .map(|&t| t as usize)
                .filter(|t| !logged.iter().any(|e| e.0 == *t))
                .map(move |t| json!({ "state": s, "action": a, "successor": t }))
                .collect::<Vec<_>>()
        })
        .collect();
    let mut emp = Claim::new(
        "∀ s ∈ D, â ∈ supp π(·|s), s' with N(s,â,s') > 0: ζ_f(s',π) ≤ ζ_f(s,π)",
        format!(
            "{reading_d}; Def. 3 (2) with M(s,â) read as supp P̂(·|s,â), the successors D logged \
             from (s,â): what an offline agent can check (App. C.1). At a support pair with \
             N(s,â) = 0, P̂ is undefined: read as no successor, so the condition is vacuous there \
             (listed in unlogged_support_pairs). unseen_successors: supp P successors of logged \
             support pairs that D never shows, checked by def3.cond2 and not here"
        ),
        def3_emp.cond2,
        json!({
            "violations": to_value(&def3_emp.violations),
            "logged_support_pairs": def3_emp.logged_support_pairs,
            "unlogged_support_pairs": to_value(&def3_emp.unlogged_support_pairs),
            "unseen_successors": unseen,
            "lyapunov": def3.cond1.and(def3_emp.cond2),
        }),
    );
    if d.is_empty() || def3_emp.logged_support_pairs == 0 {
        // No logged support pair: nothing was checked.
        emp = emp.status("vacuous");
    }
    claims.insert(ClaimId::Def3Empirical, emp);
    let mut lit = Claim::new(
        "In a deterministic MDP, a Lyapunov policy (Def. 3) is reliable (Def. 2)",
        "as printed; not applicable to stochastic MDPs",
        thm1.implication.holds,
        to_value(&thm1),
    );
    lit.counterexample = thm1.implication.counterexample;
    lit = lit.implication(thm1.implication.hypothesis);
    if !thm1.implication.applicable {
        lit = lit.status("not_applicable");
    }
    claims.insert(ClaimId::Thm1Literal, lit);
    let mut var = Claim::new(
        "If ζ(s',π) ≤ ζ(s,π) for every s reachable from D ∩ G under π, â ∈ supp π(·|s), s' ∈ supp P(·|s,â), then π is reliable",
        "proved variant (theory/thm1.md); any MDP, Def. 3 (1) not needed",
        thm1_r.implication.holds,
        to_value(&thm1_r),
    );
    var.counterexample = thm1_r.implication.counterexample;
    var = var.implication(thm1_r.implication.hypothesis);
    if def2.starts.is_empty() {
        var = var.status("vacuous");
    }
    claims.insert(ClaimId::Thm1Reachable, var);
    let mut l2 = Claim::new(
        "Risk(π)|_{s₀,a₀} = sup_T E[ζ_T/ζ₀] = sup_T E[(Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] + ζ₀)/(ζ₀γ^T)]",
        format!(
            "every T ≥ 0 by induction (Σ_{{t<T}}[γ^{{t+1}}ζ_{{t+1}} − γ^tζ_t] + ζ₀ = γ^Tζ_T on every path; theory/lemma2.md); \
             the arithmetic cross-checked on every prefix of length ≤ {} from {} (s₀ ∈ D, a₀){}; ζ_t = ζ(s_t,a_t); terms with ζ₀ = 0 or γ^T = 0 are undefined",
            lemma2.horizon_checked,
            if lemma2.complete {
                "every pair"
            } else {
                "the first pairs"
            },
            if lemma2.complete {
                ""
            } else {
                " (stopped at the path budget)"
            }
        ),
        lemma2.holds,
        to_value(&lemma2),
    );
    l2.counterexample = lemma2.holds.is_false();
    if lemma2.pairs_checked == 0 || lemma2.expectation_identities_checked == 0 {
        // Every term divides by ζ₀γ^T = 0 (or there is no pair): the lemma says nothing here.
        l2 = l2.status("not_applicable");
    }
    claims.insert(ClaimId::Lemma2Identity, l2);
    let p3_holds = prop3.hypothesis.implies(prop3.bound);
    let p3_cover = if let Some(f) = prop3.failures.first() {
        format!(
            "decided: it fails at T = {} from state {}",
            f.length, f.state
        )
    } else if let Some((s0, t)) = prop3.first_fails_by {
        format!(
            "decided: it fails at T = {t} from state {s0}, past the step cap, by the geometric lower bound of the sum (theory/prop3.md)"
        )
    } else if prop3.complete && prop3.bound == Tri::Unknown {
        format!(
            "every T ≥ 1 covered (T checked one by one up to {} from some start), but some comparisons are within the f64 tolerance",
            prop3.longest_checked
        )
    } else if prop3.complete {
        format!(
            "decided for every T ≥ 1: T checked one by one up to {} from some start, every later T settled by the limit margin, a supermartingale, a repeating distribution or the sign of the bound (theory/prop3.md)",
            prop3.longest_checked
        )
    } else {
        format!(
            "covered T ≤ {} only ({})",
            prop3.covered_length.unwrap_or(0),
            prop3.undecided_reason.clone().unwrap_or_default()
        )
    };
    let mut p3c = Claim::new(
        "If E_{d(s₀)} ζ(s₀,π) ≤ c then ∀ s ∈ D, T ≥ 1: E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ)·max_{s∈D}(γ E ζ(s',π) − ζ(s,π))",
        format!("Eq. 78–81 for the given π (Π = {{π}}); {p3_cover}; ζ_t = ζ(s_t,π); {reading_d}"),
        p3_holds,
        to_value(&prop3),
    );
    p3c.counterexample = prop3.hypothesis.is_true() && prop3.bound.is_false();
    p3c = p3c.implication(prop3.hypothesis);
    // Bounded: undecided only because some starts reached the step cap with every comparison
    // covered true (not a tight limit, not an f64 comparison).
    let only_budget =
        prop3.capped_starts > 0 && prop3.tight_starts == 0 && prop3.tolerance_starts == 0;
    if d.is_empty() {
        p3c = p3c.status("vacuous");
    } else if p3c.status == "undecided" && only_budget {
        p3c = p3c.status("bounded");
    }
    claims.insert(ClaimId::Prop3Bound, p3c);
    let mut p1 = Claim::new(
        "If sup π*(a|s)/π_β(a|s) ≤ C* (coverage of the optimal policy) then a reliable policy exists",
        "coverage read on the dataset states; existence decided via the greatest invariant set W",
        prop1.implication.holds,
        to_value(&prop1),
    );
    p1.counterexample = prop1.implication.counterexample;
    p1 = p1.implication(prop1.implication.hypothesis);
    if !prop1.coverage.computed && !prop1.implication.conclusion.is_true() {
        // Without π* the hypothesis cannot be evaluated; the evidence still says whether a
        // reliable policy exists.
        p1 = p1.status("not_applicable");
    }
    claims.insert(ClaimId::Prop1Existence, p1);

    let counterexamples: Vec<ClaimId> = claims
        .iter()
        .filter(|(_, c)| c.counterexample)
        .map(|(&id, _)| id)
        .collect();
    // Nothing was certified when Def. 2's domain D ∩ G is empty.
    let vacuous = def2.starts.is_empty();
    let exit_code = if def2.holds.is_true() && def3.lyapunov.is_true() && !vacuous {
        0
    } else {
        1
    };
    let certificate = Certificate {
        format: FORMAT,
        fixture: inst.name.clone(),
        description: inst.description.clone(),
        mode: S::MODE,
        tolerance: if S::EXACT { None } else { Some(tol) },
        settings: Settings {
            horizon,
            ..settings.clone()
        },
        model: ModelInfo {
            states: mdp.n_states,
            actions: mdp.n_actions,
            transitions: mdp.n_transitions(),
            deterministic: mdp.is_deterministic(),
            gamma: mdp.gamma.to_json(),
            threshold: c.to_json(),
            dataset_size: inst.dataset.len(),
            dataset_states: inst.dataset_states.name(),
            d_states: d.clone(),
            zeta_source: inst.zeta_source.clone(),
            state_names: mdp.state_names.clone(),
            action_names: mdp.action_names.clone(),
        },
        summary: Summary {
            reliable: claims[&ClaimId::Def2Reliable].holds,
            lyapunov: claims[&ClaimId::Def3Lyapunov].holds,
            vacuous,
            counterexamples,
            exit_code,
        },
        claims,
    };
    Ok(Report {
        region: g,
        def2,
        def3,
        def3_exists,
        def3_empirical: def3_emp,
        thm1,
        thm1_reachable: thm1_r,
        lemma2,
        prop3,
        prop1,
        certificate,
    })
}

/// Output formats of a certificate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    Markdown,
    Json,
}

/// Renders a report in a format (JSON is pretty-printed, with a final newline).
pub fn render<S: Scalar>(inst: &Instance<S>, report: &Report<S>, format: OutputFormat) -> String {
    match format {
        OutputFormat::Markdown => markdown::render(inst, report),
        OutputFormat::Json => {
            serde_json::to_string_pretty(&report.certificate)
                .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
                + "\n"
        }
    }
}

/// Certifies a fixture in whichever arithmetic it was read in; returns the rendered text and the
/// exit code (`0` reliable and Lyapunov, `1` otherwise).
pub fn certify_any(
    inst: &crate::fixture::AnyInstance,
    settings: &Settings,
    format: OutputFormat,
) -> Result<(String, i32)> {
    use crate::fixture::AnyInstance;
    match inst {
        AnyInstance::Exact(i) => {
            certify(i, settings).map(|r| (render(i, &r, format), r.certificate.summary.exit_code))
        }
        AnyInstance::Float(i) => {
            certify(i, settings).map(|r| (render(i, &r, format), r.certificate.summary.exit_code))
        }
    }
}
