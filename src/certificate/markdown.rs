//! The Markdown certificate, for a person: the verdicts first, then each counterexample as a
//! readable trajectory with the numbers that break it.

use super::{ClaimId, Report};
use crate::mdp::Instance;
use crate::num::{Scalar, Tri};
use crate::theory::Trajectory;
use std::fmt::Write;

const LIST_MAX: usize = 20;

fn list(names: &[String], v: &[usize]) -> String {
    if v.is_empty() {
        return "∅".into();
    }
    let mut s: Vec<String> = v
        .iter()
        .take(LIST_MAX)
        .map(|&i| format!("`{}`", names[i]))
        .collect();
    if v.len() > LIST_MAX {
        s.push(format!("… and {} more", v.len() - LIST_MAX));
    }
    format!("{{{}}}", s.join(", "))
}

/// Names as they may appear inside Markdown tables and code spans (`|` would end a cell, a
/// backtick the span; control characters are rejected when the fixture is read).
fn escape_all(names: &[String]) -> Vec<String> {
    names
        .iter()
        .map(|n| n.replace('|', "\\|").replace('`', "'"))
        .collect()
}

fn verdict(holds: Option<bool>, status: &str) -> &'static str {
    match (holds, status) {
        (Some(true), _) => "✅ holds",
        (Some(false), _) => "❌ fails",
        (None, "not_applicable") => "— not applicable",
        (None, "vacuous") => "⚪ vacuous (nothing to check)",
        (None, "bounded") => "⏳ bounded (no counterexample where covered; not decided)",
        _ => "❔ undecided",
    }
}

fn tri(t: Tri) -> &'static str {
    match t {
        Tri::True => "true",
        Tri::False => "false",
        Tri::Unknown => "undecided",
    }
}

/// `s0 --a--> s1 …` with ζ(s,π) under each state.
fn trajectory<S: Scalar>(sn: &[String], an: &[String], t: &Trajectory<S>, c: &S) -> String {
    let mut out = String::new();
    for (i, &s) in t.states.iter().enumerate() {
        if i > 0 {
            let _ = write!(out, " --{}--> ", an[t.actions[i - 1]]);
        }
        let _ = write!(out, "{}", sn[s]);
    }
    let _ = writeln!(out);
    out.push('\n');
    let _ = writeln!(out, "| t | state | ζ(s_t,π) | in G (≤ c = {}) |", c.show());
    let _ = writeln!(out, "|---|---|---|---|");
    for (i, (&s, z)) in t.states.iter().zip(&t.zeta_pi).enumerate() {
        let _ = writeln!(
            out,
            "| {i} | `{}` | {} | {} |",
            sn[s],
            z.show(),
            tri(z.leq(c, 0.0))
        );
    }
    out
}

/// The violations of Def. 3 (2) as a table under `header` (the first `LIST_MAX`, then a count).
fn cond2_table<S: Scalar>(
    o: &mut String,
    sn: &[String],
    an: &[String],
    violations: &[crate::theory::lyapunov::Cond2Violation<S>],
    header: &str,
) {
    if violations.is_empty() {
        return;
    }
    let _ = writeln!(o, "\n{header}\n|---|---|---|---|---|---|");
    for v in violations.iter().take(LIST_MAX) {
        let _ = writeln!(
            o,
            "| `{}` | `{}` | `{}` | {} | {} | {} |",
            sn[v.state],
            an[v.action],
            sn[v.successor],
            v.zeta_next.show(),
            v.zeta_here.show(),
            v.margin.show()
        );
    }
    if violations.len() > LIST_MAX {
        let _ = writeln!(o, "\n… and {} more.", violations.len() - LIST_MAX);
    }
}

/// What every section reads: the instance, the report, the escaped names and the threshold c.
struct Page<'a, S: Scalar> {
    inst: &'a Instance<S>,
    r: &'a Report<S>,
    sn: Vec<String>,
    an: Vec<String>,
    c: S,
    /// D, whole (the certificate's `model.d_states` may be cut to the evidence limit).
    d: Vec<usize>,
}

/// Renders the report as Markdown: the header and the verdicts, then one section per claim.
pub fn render<S: Scalar>(inst: &Instance<S>, r: &Report<S>) -> String {
    // Names and D come from the instance: the certificate's lists may be cut to the evidence
    // limit, and this page bounds its own lists.
    let p = Page {
        inst,
        r,
        sn: escape_all(&inst.mdp.state_names),
        an: escape_all(&inst.mdp.action_names),
        c: inst.threshold.clone().unwrap_or_else(S::zero),
        d: crate::mdp::dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states),
    };
    let mut o = String::new();
    header(&mut o, &p);
    verdicts(&mut o, &p);
    let _ = writeln!(o, "\n## Details\n");
    for section in [
        def1_region,
        def2_reliable,
        def3_lyapunov,
        def3_exists,
        def3_empirical,
        thm1_literal,
        thm1_reachable,
        lemma2_identity,
        prop3_bound,
        prop1_existence,
    ] {
        section(&mut o, &p);
    }
    o
}

/// The title, the instance (model, γ, c, D, arithmetic) and the verdict on the policy.
fn header<S: Scalar>(o: &mut String, p: &Page<S>) {
    let cert = &p.r.certificate;
    let m = &cert.model;
    let sn = &p.sn[..];
    let c = &p.c;
    let inst = p.inst;
    let _ = writeln!(o, "# Certificate: {}\n", cert.fixture);
    if cert.summary.vacuous {
        let _ = writeln!(
            o,
            "> **Vacuous: D ∩ G is empty, so Def. 2 quantifies over nothing and nothing about the policy is certified.**\n"
        );
    }
    if !cert.description.is_empty() {
        let _ = writeln!(o, "{}\n", cert.description);
    }
    let _ = writeln!(
        o,
        "{} states, {} actions, {} transitions ({}), γ = {}, c = {}, |D| = {} tuples; s ∈ D read as `{}`: {}.",
        m.states,
        m.actions,
        m.transitions,
        if m.deterministic {
            "deterministic"
        } else {
            "stochastic"
        },
        inst.mdp.gamma.show(),
        c.show(),
        m.dataset_size,
        m.dataset_states,
        list(sn, &p.d)
    );
    let _ = writeln!(
        o,
        "Arithmetic: {}.\n",
        match cert.tolerance {
            None => "exact (rationals)".to_string(),
            Some(t) => format!("f64, comparisons within tolerance {t:e} are undecided"),
        }
    );
    let def2 = cert.claim(ClaimId::Def2Reliable);
    let def3 = cert.claim(ClaimId::Def3Lyapunov);
    let _ = writeln!(
        o,
        "**Policy: {}, {}.**",
        match (cert.summary.reliable, def2.status) {
            (Some(true), _) => "reliable",
            (Some(false), _) => "NOT reliable",
            (None, "vacuous") => "reliable only vacuously (D ∩ G = ∅)",
            (None, _) => "reliability undecided",
        },
        match (cert.summary.lyapunov, def3.status) {
            (Some(true), _) => "Lyapunov",
            (Some(false), _) => "NOT Lyapunov",
            (None, "vacuous") => "Lyapunov only vacuously (D = ∅)",
            (None, _) => "Lyapunov property undecided",
        }
    );
    if !cert.summary.counterexamples.is_empty() {
        let _ = writeln!(
            o,
            "\n**This instance is a counterexample to: {}.**",
            cert.summary
                .counterexamples
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

/// The table of every claim's verdict.
fn verdicts<S: Scalar>(o: &mut String, p: &Page<S>) {
    let cert = &p.r.certificate;
    let _ = writeln!(o, "\n## Verdicts\n");
    let _ = writeln!(o, "| claim | verdict | counterexample | statement |");
    let _ = writeln!(o, "|---|---|---|---|");
    for (id, cl) in &cert.claims {
        let _ = writeln!(
            o,
            "| `{id}` | {} | {} | {} |",
            verdict(cl.holds, cl.status),
            if cl.counterexample { "**yes**" } else { "" },
            cl.statement.replace('|', "\\|")
        );
    }
}

/// `def1.region`: Def. 1 (Eq. 2), the reliable region G and ζ(s,π) per state.
fn def1_region<S: Scalar>(o: &mut String, p: &Page<S>) {
    let m = &p.r.certificate.model;
    let sn = &p.sn[..];
    let r = p.r;
    let _ = writeln!(o, "### Def. 1 — reliable region\n");
    let _ = writeln!(o, "G = {}", list(sn, &r.region.inside));
    if !r.region.undecided.is_empty() {
        let _ = writeln!(
            o,
            "\nWithin tolerance of c (undecided): {}",
            list(sn, &r.region.undecided)
        );
    }
    if m.states <= LIST_MAX {
        let _ = writeln!(o, "\n| state | ζ(s,π) | in G |\n|---|---|---|");
        for s in 0..m.states {
            let _ = writeln!(
                o,
                "| `{}` | {} | {} |",
                sn[s],
                r.region.zeta_pi[s].show(),
                tri(r.region.member[s])
            );
        }
    }
}

/// `def2.reliable`: Def. 2, the starts D ∩ G, their reach, and a shortest exit from G.
fn def2_reliable<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let an = &p.an[..];
    let c = &p.c;
    let r = p.r;
    let _ = writeln!(o, "\n### Def. 2 — reliable policy: {}\n", tri(r.def2.holds));
    let _ = writeln!(
        o,
        "Starts D ∩ G{} = {}; reachable from them: {}.",
        if r.region.undecided.is_empty() {
            ""
        } else {
            " (with the states of D within tolerance of c)"
        },
        list(sn, &r.def2.starts),
        list(sn, &r.def2.reachable)
    );
    if let Some(t) = &r.def2.exit {
        let _ = writeln!(o, "\nA shortest trajectory from D ∩ G out of G:\n");
        o.push_str(&trajectory(sn, an, t, c));
    } else if let Some(t) = &r.def2.undecided_exit {
        let _ = writeln!(
            o,
            "\nA shortest trajectory to a state within tolerance of c:\n"
        );
        o.push_str(&trajectory(sn, an, t, c));
    }
}

/// `def3.lyapunov`: Def. 3 (Eq. 3), conditions (1) and (2) and their violations.
fn def3_lyapunov<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let _ = writeln!(
        o,
        "\n### Def. 3 — Lyapunov policy: {}\n",
        tri(r.def3.lyapunov)
    );
    let _ = writeln!(o, "Condition (1), ζ(s,π) ≤ c on D: {}.", tri(r.def3.cond1));
    if !r.def3.cond1_violations.is_empty() {
        let _ = writeln!(o, "\n| state | ζ(s,π) | ζ(s,π) − c |\n|---|---|---|");
        for v in r.def3.cond1_violations.iter().take(LIST_MAX) {
            let _ = writeln!(
                o,
                "| `{}` | {} | {} |",
                sn[v.state],
                v.zeta_pi.show(),
                v.margin.show()
            );
        }
    }
    let _ = writeln!(
        o,
        "\nCondition (2), ζ(M(s,â),π) ≤ ζ(s,π) on D ({} reading): {}.",
        r.def3.reading,
        tri(r.def3.cond2)
    );
    cond2_table(
        o,
        sn,
        an,
        &r.def3.cond2_violations,
        "| s | â | M(s,â) | ζ(M(s,â),π) | ζ(s,π) | margin |",
    );
}

/// `def3.exists`: whether any policy satisfies Def. 3, with a witness or the blocking states.
fn def3_exists<S: Scalar>(o: &mut String, p: &Page<S>) {
    let m = &p.r.certificate.model;
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let ex = &r.def3_exists;
    let _ = writeln!(
        o,
        "\nDoes any policy satisfy Def. 3 here (ζ(s,a) held fixed)? {} (deterministic policies: {}).",
        tri(ex.exists),
        tri(ex.exists_deterministic)
    );
    if let Some(w) = &ex.witness
        && m.states <= LIST_MAX
    {
        let ma = m.actions;
        let rows: Vec<String> = (0..m.states)
            .map(|s| {
                let acts: Vec<String> = (0..ma)
                    .filter(|&a| w[s * ma + a] > S::zero())
                    .map(|a| {
                        if w[s * ma + a] == S::one() {
                            an[a].clone()
                        } else {
                            format!("{} {}", w[s * ma + a].show(), an[a])
                        }
                    })
                    .collect();
                format!("{} ↦ {}", sn[s], acts.join(" + "))
            })
            .collect();
        let _ = writeln!(
            o,
            "Witness (replayed through Def. 3: {}): {}.",
            tri(ex.witness_lyapunov),
            rows.join(", ")
        );
    }
    for b in ex.blocking.iter().take(5) {
        let _ = writeln!(
            o,
            "\n- `{}` ∈ D has no consistent choice (round {}): {}.",
            sn[b.state],
            b.round,
            b.reasons.join("; ")
        );
    }
}

/// `def3.empirical`: Def. 3 (2) under the empirical model P̂ of D (App. C.1).
fn def3_empirical<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let e = &r.def3_empirical;
    let _ = writeln!(
        o,
        "\nCondition (2) under the empirical model P̂ of D (successors logged in D, App. C.1): {}; \
         support pairs logged and checked: {}{}.",
        tri(e.cond2),
        e.logged_support_pairs,
        if e.unlogged_support_pairs.is_empty() {
            String::new()
        } else {
            format!(
                "; not logged (P̂ undefined, nothing checked): {}",
                e.unlogged_support_pairs
                    .iter()
                    .map(|p| format!("(`{}`, `{}`)", sn[p.state], an[p.action]))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    cond2_table(
        o,
        sn,
        an,
        &e.violations,
        "| s | â | logged s' | ζ(s',π) | ζ(s,π) | margin |",
    );
}

/// `thm1.literal`: Thm. 1 as printed (App. A.1, Eq. 13).
fn thm1_literal<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let r = p.r;
    let lit = &r.thm1.implication;
    let _ = writeln!(o, "\n### Thm. 1 — as printed\n");
    if !lit.applicable {
        let _ = writeln!(o, "Not applicable: the MDP is stochastic.");
    } else {
        let _ = writeln!(
            o,
            "Hypothesis (π Lyapunov): {}; conclusion (π reliable): {}.",
            tri(lit.hypothesis),
            tri(lit.conclusion)
        );
        if lit.counterexample {
            let _ = writeln!(
                o,
                "\n**Counterexample.** π satisfies Def. 3 but the trajectory above leaves G. It passes through {}, \
                 which are not in D, so Def. 3 (2) never constrained them: the proof's Eq. 13 applies condition (2) \
                 at every s_(t−1) of the trajectory, which Def. 3 does not give.",
                list(sn, &r.thm1.trajectory_states_outside_d)
            );
        }
    }
}

/// `thm1.reachable`: the proved variant of Thm. 1.
fn thm1_reachable<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let var = &r.thm1_reachable.implication;
    let _ = writeln!(o, "\n### Thm. 1 — proved variant `thm1.reachable`\n");
    let _ = writeln!(
        o,
        "Hypothesis (ζ non-increasing along every closed-loop step from D ∩ G): {}; conclusion: {}; reach stays in D: {}.",
        tri(var.hypothesis),
        tri(var.conclusion),
        r.thm1_reachable.dataset_closed
    );
    if let Some(v) = r.thm1_reachable.violations.first() {
        let _ = writeln!(
            o,
            "\nFirst closed-loop increase: `{}` --{}--> `{}`, ζ {} → {}.",
            sn[v.state],
            an[v.action],
            sn[v.successor],
            v.zeta_here.show(),
            v.zeta_next.show()
        );
    }
}

/// `lemma2.identity`: Lemma 2, the telescoping identity (Eq. 29–32), and the largest risk.
fn lemma2_identity<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let l2 = &r.lemma2;
    let _ = writeln!(
        o,
        "\n### Lemma 2 — telescoping identity: {}\n",
        tri(l2.holds)
    );
    let _ = writeln!(
        o,
        "For every T by induction (the telescoped sum plus ζ₀ is γ^Tζ_T on every path). Cross-check of the arithmetic: {} starting pairs, {} prefixes up to length {} (requested {}){}; {} path identities and {} expectation identities checked, {} undefined terms (ζ₀ = 0 or γ^T = 0) skipped.",
        l2.pairs_checked,
        l2.prefixes_checked,
        l2.horizon_checked,
        l2.horizon_requested,
        if l2.complete {
            ""
        } else {
            ", stopped at the path budget"
        },
        l2.path_identities_checked,
        l2.expectation_identities_checked,
        l2.undefined_terms
    );
    let worst = l2
        .risks
        .iter()
        .filter_map(|r| r.risk_upper.as_ref().map(|v| (v, r)))
        .fold(
            None::<(&S, &crate::theory::lemma2::PairRisk<S>)>,
            |acc, (v, r)| match acc {
                Some((b, _)) if *b >= *v => acc,
                _ => Some((v, r)),
            },
        );
    if let Some((up, pr)) = worst {
        let lo = pr.risk_lower.as_ref().map(|v| v.show()).unwrap_or_default();
        let _ = writeln!(
            o,
            "\nLargest risk sup_T E[ζ_T/ζ₀] (from (`{}`, `{}`)): {}.",
            sn[pr.s0],
            an[pr.a0],
            if pr.exact {
                format!(
                    "{lo}, attained at T = {} (exact: no later T can exceed it)",
                    pr.argmax_t.unwrap_or(0)
                )
            } else {
                format!(
                    "in [{lo}, {}] (the maximum over T ≤ {}, and the largest ζ reachable after that)",
                    up.show(),
                    l2.horizon_checked
                )
            }
        );
    }
    for f in l2.failures.iter().take(5) {
        let _ = writeln!(
            o,
            "\n- fails ({}) from (`{}`, `{}`) at T = {}: {} ≠ {}",
            f.kind,
            sn[f.s0],
            an[f.a0],
            f.length,
            f.lhs.show(),
            f.rhs.show()
        );
    }
}

/// `prop3.bound`: Prop. 3, the one-step bound (Eq. 72–81).
fn prop3_bound<S: Scalar>(o: &mut String, p: &Page<S>) {
    let sn = &p.sn[..];
    let r = p.r;
    let p3 = &r.prop3;
    let _ = writeln!(o, "\n### Prop. 3 — one-step bound\n");
    if !p3.checked {
        let _ = writeln!(o, "Not checked: D is empty.");
    } else {
        let _ = writeln!(
            o,
            "Hypothesis E_d ζ(s₀,π) ≤ c: {} (mean {}). Bound for every s ∈ D and every T ≥ 1: {} ({}). Step (a) identity: {}. Bound where the reach stays in D: {}. max_D δ = {}{}.",
            tri(p3.hypothesis),
            p3.mean_zeta_on_d
                .as_ref()
                .map(|v| v.show())
                .unwrap_or_default(),
            tri(p3.bound),
            if let Some(f) = p3.failures.first() {
                format!(
                    "decided: it first fails at T = {} from `{}`",
                    f.length, sn[f.state]
                )
            } else if let Some((s0, t)) = p3.first_fails_by {
                format!(
                    "decided: it fails at T = {t} from `{}`, past the step cap, by the geometric lower bound of the sum",
                    sn[s0]
                )
            } else if p3.complete && p3.bound == Tri::Unknown {
                format!(
                    "every T covered, T checked one by one up to {}, but some comparisons are within the f64 tolerance",
                    p3.longest_checked
                )
            } else if p3.complete {
                format!(
                    "decided: T checked one by one up to {}, every later T settled (limit margin, supermartingale, repetition or sign)",
                    p3.longest_checked
                )
            } else {
                format!(
                    "covered T ≤ {}: {}",
                    p3.covered_length.unwrap_or(0),
                    p3.undecided_reason.clone().unwrap_or_default()
                )
            },
            tri(p3.identity),
            tri(p3.closed_variant),
            p3.max_delta_on_d
                .as_ref()
                .map(|v| v.show())
                .unwrap_or_default(),
            p3.argmax_delta
                .map(|s| format!(" at `{}`", sn[s]))
                .unwrap_or_default()
        );
        if !p3.failures.is_empty() {
            let _ = writeln!(
                o,
                "\n| s₀ | first failing T | E Σ (lhs) | bound (rhs) | reach in D | escape state |\n|---|---|---|---|---|---|"
            );
            for f in p3.failures.iter().take(LIST_MAX) {
                let _ = writeln!(
                    o,
                    "| `{}` | {} | {} | {} | {} | {} |",
                    sn[f.state],
                    f.length,
                    f.lhs.show(),
                    f.rhs.show(),
                    f.closed,
                    f.escape.map(|e| format!("`{}`", sn[e])).unwrap_or_default()
                );
            }
        }
    }
}

/// `prop1.existence`: Prop. 1, the invariant set W, a witness or the blocking states, and the
/// coverage hypothesis.
fn prop1_existence<S: Scalar>(o: &mut String, p: &Page<S>) {
    let m = &p.r.certificate.model;
    let sn = &p.sn[..];
    let an = &p.an[..];
    let r = p.r;
    let p1 = &r.prop1;
    let _ = writeln!(o, "\n### Prop. 1 — existence of a reliable policy\n");
    let _ = writeln!(
        o,
        "Largest invariant low-uncertainty set W = {}.",
        list(sn, &p1.invariant)
    );
    let _ = writeln!(
        o,
        "A reliable policy exists: {}.",
        tri(p1.implication.conclusion)
    );
    if let Some(w) = &p1.witness {
        if m.states <= LIST_MAX {
            let acts: Vec<String> = w
                .iter()
                .enumerate()
                .map(|(s, &a)| format!("{} ↦ {}", sn[s], an[a]))
                .collect();
            let _ = writeln!(
                o,
                "Witness (replayed through Def. 2: {}): {}.",
                tri(p1.witness_reliable),
                acts.join(", ")
            );
        } else {
            let _ = writeln!(
                o,
                "Witness replayed through Def. 2: {}.",
                tri(p1.witness_reliable)
            );
        }
    }
    for b in p1.blocking.iter().take(5) {
        let why: Vec<String> = b
            .killers
            .iter()
            .enumerate()
            .map(|(a, &(k, rank))| format!("{} → `{}` (removed at rank {rank})", an[a], sn[k]))
            .collect();
        let _ = writeln!(
            o,
            "\n- `{}` ∈ D has ζ(s,a) ≤ c for every action ({}), so it is in G_f(π) for every π, yet every action leads out of W: {}.",
            sn[b.state],
            b.zeta
                .iter()
                .map(|z| z.show())
                .collect::<Vec<_>>()
                .join(", "),
            why.join("; ")
        );
    }
    let cov = &p1.coverage;
    if cov.computed {
        let _ = writeln!(
            o,
            "\nCoverage hypothesis (an optimal action seen at every s ∈ D): {}{}. The proof sketch's claim \"π* is reliable\": {}.",
            if cov.uncovered_states.is_empty() {
                "holds".to_string()
            } else {
                format!("fails at {}", list(sn, &cov.uncovered_states))
            },
            cov.c_star
                .as_ref()
                .map(|c| format!(", C* = {}", c.show()))
                .unwrap_or_default(),
            tri(cov.pi_star_reliable)
        );
    } else if let Some(reason) = &cov.reason {
        let _ = writeln!(o, "\nCoverage hypothesis not evaluated: {reason}.");
    }
}
