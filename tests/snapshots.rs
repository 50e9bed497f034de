//! insta snapshots of the Markdown and JSON certificate of every teaching and counterexample
//! fixture. A new fixture without a reviewed snapshot fails under CI (insta refuses to write
//! snapshots when `CI` is set).

use luc::certificate::{OutputFormat, certify_any};
use luc::mdp::fixture;
use luc::theory::Settings;
use std::path::Path;

fn fixtures_in(dir: &str) -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut v: Vec<_> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    v.sort();
    v
}

fn snapshot_dir(dir: &str) {
    let files = fixtures_in(dir);
    assert!(!files.is_empty(), "no fixtures in {dir}");
    for path in files {
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let inst = fixture::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let settings = Settings::default();
        let (md, code) = certify_any(&inst, &settings, OutputFormat::Markdown).unwrap();
        let (json, code2) = certify_any(&inst, &settings, OutputFormat::Json).unwrap();
        assert_eq!(code, code2);
        let prefix = dir.replace('/', "-");
        insta::assert_snapshot!(format!("{prefix}-{stem}.md"), md);
        insta::assert_snapshot!(format!("{prefix}-{stem}.json"), json);
    }
}

#[test]
fn teaching_fixtures() {
    snapshot_dir("fixtures/teach");
}

#[test]
fn counterexample_fixtures() {
    snapshot_dir("fixtures/counterexamples");
}

/// `(name, reliable, lyapunov, refuted claims)`.
type Expect<'a> = (&'a str, Option<bool>, Option<bool>, &'a [&'a str]);

/// The verdicts each teaching example exists to show (the pages in `theory/` explain them).
#[test]
fn teaching_verdicts() {
    use luc::mdp::fixture::AnyInstance;
    let expect: &[Expect] = &[
        ("figure1-lyapunov", Some(true), Some(true), &[]),
        ("figure1-myopic", Some(false), Some(false), &["prop3.bound"]),
        (
            "thm1-gap",
            Some(false),
            Some(true),
            &["thm1.literal", "prop3.bound"],
        ),
        ("stochastic-support", Some(false), Some(false), &[]),
        (
            "no-reliable-policy",
            Some(false),
            Some(false),
            &["prop1.existence"],
        ),
        ("vacuous-region", None, Some(false), &[]),
        (
            "prop3-escape",
            Some(false),
            Some(true),
            &["thm1.literal", "prop3.bound"],
        ),
        ("bellman-gap", Some(true), Some(true), &[]),
        ("figure1-offline", Some(true), Some(false), &[]),
        ("linear-elliptical", Some(true), Some(true), &[]),
        ("prop2-stochastic", Some(true), Some(false), &[]),
    ];
    for (name, reliable, lyapunov, cex) in expect {
        let text = luc::examples::get(name).unwrap();
        // Every teaching example is exact except the linear one (its bonus has a square root).
        let s = match fixture::parse(text, name, name).unwrap() {
            AnyInstance::Exact(i) => {
                luc::certificate::certify(&i, &Settings::default())
                    .unwrap()
                    .certificate
                    .summary
            }
            AnyInstance::Float(i) => {
                assert_eq!(*name, "linear-elliptical", "{name} should be exact");
                luc::certificate::certify(&i, &Settings::default())
                    .unwrap()
                    .certificate
                    .summary
            }
        };
        let s = &s;
        assert_eq!(s.reliable, *reliable, "{name}: reliable");
        assert_eq!(s.lyapunov, *lyapunov, "{name}: lyapunov");
        assert_eq!(
            s.counterexamples,
            cex.iter().map(|x| x.to_string()).collect::<Vec<_>>(),
            "{name}"
        );
    }
}

/// The literal Theorem 1 is refuted under both readings of "s ∈ D" by `thm1-gap` (its dataset tuple
/// is a self-loop, so the successors add no state).
#[test]
fn thm1_gap_refutes_under_both_readings() {
    use luc::mdp::DatasetStates;
    use luc::mdp::fixture::AnyInstance;
    let text = luc::examples::get("thm1-gap").unwrap();
    let AnyInstance::Exact(mut i) = fixture::parse(text, "thm1-gap", "thm1-gap").unwrap() else {
        panic!("thm1-gap should be exact")
    };
    for reading in [DatasetStates::First, DatasetStates::FirstAndNext] {
        i.dataset_states = reading;
        let r = luc::certificate::certify(&i, &Settings::default()).unwrap();
        let lit = &r.certificate.claims["thm1.literal"];
        assert_eq!(lit.holds, Some(false), "{reading:?}");
        assert!(lit.counterexample, "{reading:?}");
        assert_eq!(r.certificate.model.dataset_states, reading.name());
    }
}

/// Issue 4's Figure-1 story, from the algorithms: on `figure1-offline` with β̂ = 0.85, β = 1 and
/// greedy policies, the baseline's policy takes the shortcut and leaves the reliable region; LUC's
/// (Eq. 8) stays on the road. Both certificates are snapshotted (`theory/teach/figure1-offline.md`).
#[test]
fn figure1_offline_story() {
    use luc::mdp::fixture::AnyInstance;
    use luc::solve::PolicyForm;
    use luc::solve::luc::{EstimationConfig, Method, induced_instance};
    let text = luc::examples::get("figure1-offline").unwrap();
    let AnyInstance::Exact(inst) =
        fixture::parse(text, "figure1-offline", "figure1-offline").unwrap()
    else {
        panic!("figure1-offline should be exact")
    };
    for (method, name, reliable) in [
        (Method::Baseline, "baseline", false),
        (Method::Luc, "luc", true),
    ] {
        let cfg = EstimationConfig {
            method,
            beta_hat: 0.85,
            beta: 1.0,
            policy: PolicyForm::Greedy,
            ..Default::default()
        };
        let (_, induced) = induced_instance(&inst, &cfg).unwrap();
        let AnyInstance::Exact(i) = induced else {
            panic!("a greedy policy keeps the fixture exact")
        };
        let r = luc::certificate::certify(&i, &Settings::default()).unwrap();
        assert_eq!(r.certificate.summary.reliable, Some(reliable), "{name}");
        let start_fast = i.policy.probs[1] == luc::num::Rational::from_integer(1.into());
        assert_eq!(start_fast, !reliable, "{name}: the policy at the start");
        let md = luc::certificate::render(&i, &r, luc::certificate::OutputFormat::Markdown);
        insta::assert_snapshot!(format!("figure1-offline-{name}"), md);
    }
}
