//! One function per claim of the exact certificate: each turns a checker's verdict into the
//! claim's statement, reading, status and evidence. [`super::certify`] runs the checkers and calls
//! these in the certificate's order; none of them decides anything the checkers did not.

use super::Claim;
use super::bounded::Cuts;
use crate::mdp::{DatasetStates, Instance, LoggedSupport, ZetaSource};
use crate::num::{Scalar, Scalars, Tri};
use crate::theory::Trajectory;
use crate::theory::lemma2::Lemma2Verdict;
use crate::theory::lyapunov::{Def3EmpiricalVerdict, Def3Verdict};
use crate::theory::lyapunov_exists::ExistsVerdict;
use crate::theory::prop1::Prop1Verdict;
use crate::theory::prop3::Prop3Verdict;
use crate::theory::region::Region;
use crate::theory::reliable::Def2Verdict;
use crate::theory::thm1::{LiteralVerdict, ReachableVerdict};
use serde_json::{Value, json};

/// The dataset states D as the claims quantified over D read them.
pub(super) struct OverD<'a> {
    /// D, sorted.
    pub d: &'a [usize],
    /// What "s ∈ D" meant (`s ∈ D: first`), the start of every such claim's reading.
    pub reading: String,
}

impl<'a> OverD<'a> {
    pub fn new(d: &'a [usize], dataset_states: DatasetStates) -> OverD<'a> {
        OverD {
            d,
            reading: format!("s ∈ D: {}", dataset_states.name()),
        }
    }

    /// A claim "∀ s ∈ D …": `vacuous` when D = ∅ (it says nothing), else as decided.
    fn quantified(&self, c: Claim) -> Claim {
        if self.d.is_empty() {
            c.status("vacuous")
        } else {
            c
        }
    }
}

/// `def1.region`: Def. 1 (Eq. 2), the reliable region `G_f(π) = { s : ζ_f(s,π) ≤ c }`. A
/// computation, so it holds unless some state is within the f64 tolerance of c.
pub(super) fn claim_def1_region<'a, S: Scalar>(g: &'a Region<S>, ev: &Cuts<'a>) -> Claim {
    Claim::new(
        "G_f(π) = { s : ζ_f(s,π) ≤ c }, ζ_f(s,π) = E_{a∼π(·|s)} ζ_f(s,a)",
        "Eq. 2",
        if g.undecided.is_empty() {
            Tri::True
        } else {
            Tri::Unknown
        },
        json!({
            "threshold": g.threshold.to_json(),
            "inside": ev.at("inside", &g.inside),
            "outside": ev.at("outside", &g.outside),
            "undecided": ev.at("undecided", &g.undecided),
            "zeta_pi": ev.own("zeta_pi", Scalars(&g.zeta_pi)),
        }),
    )
}

/// `def2.reliable`: Def. 2, π never leaves G from a start in `D ∩ G`, read over the supports of
/// π and P. Vacuous when `D ∩ G = ∅`.
pub(super) fn claim_def2_reliable<'a, S: Scalar>(
    def2: &'a Def2Verdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    let c = Claim::new(
        "∀ s ∈ D ∩ G_f(π), every s_t ∈ supp P(s_t | s₀ = s, π) lies in G_f(π)",
        format!("{}; reachability over the supports of π and P", on.reading),
        def2.holds,
        ev.at("", def2),
    );
    if def2.starts.is_empty() {
        // D ∩ G = ∅: the quantifier ranges over nothing.
        c.status("vacuous")
    } else {
        c
    }
}

/// `def2.strong`: a strengthening of Def. 2, `D ⊆ G` and every state reachable from D stays in
/// G (Def. 2 starts only from `D ∩ G`). Vacuous when D = ∅.
pub(super) fn claim_def2_strong<'a, S: Scalar>(
    inst: &'a Instance<S>,
    g: &'a Region<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    let (holds, exit) = strongly_reliable(inst, g, on.d);
    let outside: Vec<usize> =
        on.d.iter()
            .copied()
            .filter(|&s| g.member[s] != Tri::True)
            .collect();
    on.quantified(Claim::new(
        "D ⊆ G_f(π), and every s_t ∈ supp P(s_t | s₀ = s, π) for s ∈ D lies in G_f(π)",
        format!(
            "{}; stronger than Def. 2, which starts only from D ∩ G",
            on.reading
        ),
        holds,
        json!({
            "outside_g_in_d": ev.own("outside_g_in_d", outside),
            "exit": ev.own("exit", exit),
        }),
    ))
}

/// Decides `def2.strong` by one search from all of D; the exit is a shortest path from D to a
/// state not surely in G.
fn strongly_reliable<S: Scalar>(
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

/// `def3.cond1`: Def. 3 (1), `ζ_f(s,π) ≤ c` on D. Vacuous when D = ∅.
pub(super) fn claim_def3_cond1<'a, S: Scalar>(
    def3: &'a Def3Verdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    on.quantified(Claim::new(
        "∀ s ∈ D: ζ_f(s,π) ≤ c",
        on.reading.clone(),
        def3.cond1,
        json!({ "violations": ev.at("violations", &def3.cond1_violations) }),
    ))
}

/// `def3.cond2`: Def. 3 (2), Eq. 3, the one-step Lyapunov decrease on D; M is the deterministic
/// transition or, in a stochastic MDP, every successor in the support. Vacuous when D = ∅.
pub(super) fn claim_def3_cond2<'a, S: Scalar>(
    def3: &'a Def3Verdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    on.quantified(Claim::new(
        "∀ s ∈ D: max_{â ∈ supp π(·|s)} ζ_f(M(s,â),π) ≤ ζ_f(s,π)",
        format!(
            "{}; M read as: {}",
            on.reading,
            if def3.reading == "support" {
                "every successor in supp P(·|s,â) (stochastic MDP)"
            } else {
                "the deterministic transition"
            }
        ),
        def3.cond2,
        json!({ "violations": ev.at("violations", &def3.cond2_violations) }),
    ))
}

/// `def3.lyapunov`: Def. 3, π is a Lyapunov policy, conditions (1) and (2). Vacuous when D = ∅.
pub(super) fn claim_def3_lyapunov<S: Scalar>(def3: &Def3Verdict<S>, on: &OverD) -> Claim {
    on.quantified(Claim::new(
        "π is a Lyapunov policy: Def. 3 (1) ∧ (2)",
        on.reading.clone(),
        def3.lyapunov,
        json!({ "cond1": def3.cond1, "cond2": def3.cond2 }),
    ))
}

/// `def3.exists`: some stationary policy satisfies Def. 3 on this MDP, ζ and c (ζ held at the
/// fixture's table). Vacuous when D = ∅.
pub(super) fn claim_def3_exists<'a, S: Scalar>(
    inst: &'a Instance<S>,
    exists: &'a ExistsVerdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    on.quantified(Claim::new(
        "∃ π: π is a Lyapunov policy (Def. 3 (1) ∧ (2)) for this f, D and c",
        format!(
            "{}; every stationary policy (two-action mixtures suffice; decided by a fixed point, witness replayed); ζ(s,a) held at the fixture's table{}",
            on.reading,
            match &inst.zeta_source {
                ZetaSource::BellmanGap { backup, .. } if backup == "policy" => {
                    " (the Bellman gap of the fixture's f under its own policy's backup: for another policy the gap itself would change)"
                }
                _ => "",
            }
        ),
        exists.exists,
        ev.at("", exists),
    ))
}

/// `def3.empirical`: Def. 3 (2) as the offline agent can check it (App. C.1), with M(s,â) read
/// as the successors D logged from (s,â) rather than the support of P. Vacuous when D = ∅ or no
/// support pair of π on D was logged.
pub(super) fn claim_def3_empirical<'a, S: Scalar>(
    inst: &'a Instance<S>,
    def3: &'a Def3Verdict<S>,
    emp: &'a Def3EmpiricalVerdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    let c = Claim::new(
        "∀ s ∈ D, â ∈ supp π(·|s), s' with N(s,â,s') > 0: ζ_f(s',π) ≤ ζ_f(s,π)",
        format!(
            "{}; Def. 3 (2) with M(s,â) read as supp P̂(·|s,â), the successors D logged \
             from (s,â): what an offline agent can check (App. C.1). At a support pair with \
             N(s,â) = 0, P̂ is undefined: read as no successor, so the condition is vacuous there \
             (listed in unlogged_support_pairs). unseen_successors: supp P successors of logged \
             support pairs that D never shows, checked by def3.cond2 and not here",
            on.reading
        ),
        emp.cond2,
        json!({
            "violations": ev.at("violations", &emp.violations),
            "logged_support_pairs": emp.logged_support_pairs,
            "unlogged_support_pairs": ev.at("unlogged_support_pairs", &emp.unlogged_support_pairs),
            "unseen_successors": ev.own("unseen_successors", unseen_successors(inst, on.d)),
            "lyapunov": def3.cond1.and(emp.cond2),
        }),
    );
    if on.d.is_empty() || emp.logged_support_pairs == 0 {
        // No logged support pair: nothing was checked.
        c.status("vacuous")
    } else {
        c
    }
}

/// The successors in `supp P(·|s,â)` of the logged support pairs (s ∈ D, â ∈ supp π(·|s)) that
/// D never shows: what the empirical reading of Def. 3 (2) cannot see.
fn unseen_successors<S: Scalar>(inst: &Instance<S>, d: &[usize]) -> Vec<Value> {
    let mdp = &inst.mdp;
    let logged = LoggedSupport::new(&inst.dataset);
    d.iter()
        .flat_map(|&s| inst.policy.support(s).map(move |a| (s, a)))
        .flat_map(|(s, a)| {
            // Only logged pairs: an unlogged one has no successor to miss.
            let seen: Vec<usize> = logged.successors(s, a).collect();
            let support = if seen.is_empty() {
                &[][..]
            } else {
                mdp.support(s, a)
            };
            support
                .iter()
                .map(|&t| t as usize)
                .filter(|t| seen.binary_search(t).is_err())
                .map(move |t| json!({ "state": s, "action": a, "successor": t }))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// `thm1.literal`: Thm. 1 as printed (proof in App. A.1, Eq. 13), a Lyapunov policy of a
/// deterministic MDP is reliable. Vacuous when π is not Lyapunov, not applicable to a stochastic
/// MDP; `holds: false` exactly on a counterexample.
pub(super) fn claim_thm1_literal<'a>(thm1: &'a LiteralVerdict, ev: &Cuts<'a>) -> Claim {
    let mut c = Claim::new(
        "In a deterministic MDP, a Lyapunov policy (Def. 3) is reliable (Def. 2)",
        "as printed; not applicable to stochastic MDPs",
        thm1.implication.holds,
        ev.at("", thm1),
    );
    c.counterexample = thm1.implication.counterexample;
    c = c.implication(thm1.implication.hypothesis);
    if !thm1.implication.applicable {
        c = c.status("not_applicable");
    }
    c
}

/// `thm1.reachable`: the variant of Thm. 1 that its proof (App. A.1, Eq. 13) does establish, the
/// Lyapunov decrease on every state reachable from `D ∩ G` (theory/thm1.md). Vacuous when
/// `D ∩ G = ∅`.
pub(super) fn claim_thm1_reachable<'a, S: Scalar>(
    thm1_r: &'a ReachableVerdict<S>,
    def2: &'a Def2Verdict<S>,
    ev: &Cuts<'a>,
) -> Claim {
    let mut c = Claim::new(
        "If ζ(s',π) ≤ ζ(s,π) for every s reachable from D ∩ G under π, â ∈ supp π(·|s), s' ∈ supp P(·|s,â), then π is reliable",
        "proved variant (theory/thm1.md); any MDP, Def. 3 (1) not needed",
        thm1_r.implication.holds,
        ev.at("", thm1_r),
    );
    c.counterexample = thm1_r.implication.counterexample;
    c = c.implication(thm1_r.implication.hypothesis);
    if def2.starts.is_empty() {
        c = c.status("vacuous");
    }
    c
}

/// `lemma2.identity`: Lemma 2 (Eq. 29–32), the telescoping identity of the risk, for every T by
/// induction and cross-checked on every prefix up to the horizon. Not applicable when every term
/// divides by `ζ₀γ^T = 0`.
pub(super) fn claim_lemma2_identity<'a, S: Scalar>(
    lemma2: &'a Lemma2Verdict<S>,
    ev: &Cuts<'a>,
) -> Claim {
    let mut c = Claim::new(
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
        ev.at("", lemma2),
    );
    c.counterexample = lemma2.holds.is_false();
    if lemma2.pairs_checked == 0 || lemma2.expectation_identities_checked == 0 {
        // Every term divides by ζ₀γ^T = 0 (or there is no pair): the lemma says nothing here.
        c = c.status("not_applicable");
    }
    c
}

/// `prop3.bound`: Prop. 3 (Eq. 72–81), its bound (Eq. 78–81) for every T under the paper's
/// hypothesis, for the given π. Vacuous when D = ∅ or the hypothesis fails; `bounded` when only
/// the step cap left it undecided.
pub(super) fn claim_prop3_bound<'a, S: Scalar>(
    prop3: &'a Prop3Verdict<S>,
    on: &OverD,
    ev: &Cuts<'a>,
) -> Claim {
    let mut c = Claim::new(
        "If E_{d(s₀)} ζ(s₀,π) ≤ c then ∀ s ∈ D, T ≥ 1: E Σ_{t<T}[γ^{t+1}ζ_{t+1} − γ^tζ_t] ≤ (1−γ^T)/(1−γ)·max_{s∈D}(γ E ζ(s',π) − ζ(s,π))",
        format!(
            "Eq. 78–81 for the given π (Π = {{π}}); {}; ζ_t = ζ(s_t,π); {}",
            prop3_coverage(prop3),
            on.reading
        ),
        prop3.hypothesis.implies(prop3.bound),
        ev.at("", prop3),
    );
    c.counterexample = prop3.hypothesis.is_true() && prop3.bound.is_false();
    c = c.implication(prop3.hypothesis);
    // Bounded: undecided only because some starts reached the step cap with every comparison
    // covered true (not a tight limit, not an f64 comparison).
    let only_budget =
        prop3.capped_starts > 0 && prop3.tight_starts == 0 && prop3.tolerance_starts == 0;
    if on.d.is_empty() {
        c = c.status("vacuous");
    } else if c.status == "undecided" && only_budget {
        c = c.status("bounded");
    }
    c
}

/// Which lengths T Prop. 3's check covered and how it decided them, for the claim's reading.
fn prop3_coverage<S: Scalar>(prop3: &Prop3Verdict<S>) -> String {
    if let Some(f) = prop3.failures.first() {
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
    }
}

/// `prop1.existence`: Prop. 1, coverage of the optimal policy implies that a reliable policy
/// exists (existence decided via the greatest invariant set W). Not applicable when π* is unknown
/// and no reliable policy was found.
pub(super) fn claim_prop1_existence<'a, S: Scalar>(
    prop1: &'a Prop1Verdict<S>,
    ev: &Cuts<'a>,
) -> Claim {
    let mut c = Claim::new(
        "If sup π*(a|s)/π_β(a|s) ≤ C* (coverage of the optimal policy) then a reliable policy exists",
        "coverage read on the dataset states; existence decided via the greatest invariant set W",
        prop1.implication.holds,
        ev.at("", prop1),
    );
    c.counterexample = prop1.implication.counterexample;
    c = c.implication(prop1.implication.hypothesis);
    if !prop1.coverage.computed && !prop1.implication.conclusion.is_true() {
        // Without π* the hypothesis cannot be evaluated; the evidence still says whether a
        // reliable policy exists.
        c = c.status("not_applicable");
    }
    c
}
