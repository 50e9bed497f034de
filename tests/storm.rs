//! Storm cross-check of the PRISM and DRN exports (`luc::export::prism`, `luc::export::drn`):
//! Definition 2 (reliable policy) decided by our checker and by Storm on `P>=1 [ G "reliable" ]`
//! in every initial state of the exported chain, read from the PRISM program and from the DRN
//! file, must agree, on every teaching fixture (both readings of "s ∈ D") and on 200 seeded
//! random instances in exact rationals (every fifth also in f64).
//!
//! Storm is reached through `stormpy` (`scripts/native.sh storm`), from `$LUC_PYTHON` or the
//! repository's `.native/venv/bin/python`; without it the test says it was skipped and why, and
//! passes (set `LUC_REQUIRE_STORM=1` to make that a failure). All models go to Storm in one
//! Python process (`scripts/storm_check.py --manifest`).

use luc::certificate::ClaimId;
use luc::export::{self, ChainExport, PrismOptions, Reference};
use luc::fixture::{self, AnyInstance};
use luc::mdp::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use luc::num::Rational;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const RANDOM: u64 = 200;
const SEED: u64 = 0x5707_4d00;

/// Prints past the test harness's capture (a skip must be visible in a passing run).
fn say(msg: &str) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// The Python with stormpy, its version, or why there is none.
fn find_storm() -> Result<(PathBuf, String), String> {
    let py = std::env::var_os("LUC_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".native/venv/bin/python"));
    let out = Command::new(&py)
        .args(["-c", "import stormpy; print(stormpy.__version__)"])
        .output()
        .map_err(|e| format!("stormpy not importable from {}: {e}", py.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("(no message)").to_string();
        return Err(format!(
            "stormpy not importable from {}: {last} (install it with `scripts/native.sh storm`)",
            py.display()
        ));
    }
    Ok((py, String::from_utf8_lossy(&out.stdout).trim().to_string()))
}

fn q(p: i64, d: i64) -> Rational {
    Rational::new(p.into(), d.into())
}

/// `k` positive weights from `1..=4`, normalised to exact probabilities.
fn distribution(rng: &mut ChaCha8Rng, k: usize) -> Vec<Rational> {
    let w: Vec<i64> = (0..k).map(|_| rng.random_range(1..=4)).collect();
    let total: i64 = w.iter().sum();
    w.iter().map(|&x| q(x, total)).collect()
}

/// The random instance of `seed`: 1–8 states, 1–3 actions, deterministic (even seeds) or
/// stochastic (1–3 successors), π deterministic or mixed, ζ on a grid of quarters, `c` in
/// {1/4, 1/2, 3/4}, 1–(n+2) dataset tuples (none for every tenth seed), either reading of "s ∈ D".
fn random_instance(seed: u64) -> Instance<Rational> {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED ^ seed);
    let n = rng.random_range(1..=8usize);
    let m = rng.random_range(1..=3usize);
    let names = |p: &str, k: usize| (0..k).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
    let deterministic = seed.is_multiple_of(2);
    let mdp = if deterministic {
        let next = (0..n * m).map(|_| rng.random_range(0..n) as u32).collect();
        TabularMdp::deterministic(names("s", n), names("a", m), q(9, 10), next, None)
    } else {
        let rows = (0..n * m)
            .map(|_| {
                let succ = luc::experiment::random_support(&mut rng, n);
                let k = succ.len();
                succ.into_iter().zip(distribution(&mut rng, k)).collect()
            })
            .collect();
        TabularMdp::stochastic(names("s", n), names("a", m), q(9, 10), rows, None)
    };
    let mut probs = vec![q(0, 1); n * m];
    for s in 0..n {
        if rng.random_bool(0.5) {
            probs[s * m + rng.random_range(0..m)] = q(1, 1);
        } else {
            let mut support: Vec<usize> = (0..m).filter(|_| rng.random_bool(0.6)).collect();
            if support.is_empty() {
                support.push(rng.random_range(0..m));
            }
            let d = distribution(&mut rng, support.len());
            for (a, p) in support.into_iter().zip(d) {
                probs[s * m + a] = p;
            }
        }
    }
    let zeta = (0..n * m).map(|_| q(rng.random_range(0..=4), 4)).collect();
    let threshold = q(rng.random_range(1..=3), 4);
    // Every tenth dataset empty (D ∩ G = ∅: the sentinel), the others 1–(n+2) tuples.
    let size = if seed % 10 == 3 {
        0
    } else {
        rng.random_range(1..=n + 2)
    };
    let dataset = (0..size)
        .map(|_| {
            let (s, a) = (rng.random_range(0..n), rng.random_range(0..m));
            let support = mdp.support(s, a);
            let next = support[rng.random_range(0..support.len())] as usize;
            Sample {
                s,
                a,
                r: q(0, 1),
                next,
            }
        })
        .collect();
    Instance {
        name: format!("random-{seed}"),
        description: String::new(),
        mdp,
        dataset,
        policy: Policy {
            n_actions: m,
            probs,
        },
        zeta,
        zeta_source: ZetaSource::Explicit,
        threshold: Some(threshold),
        horizon: None,
        dataset_states: if rng.random_bool(0.5) {
            DatasetStates::First
        } else {
            DatasetStates::FirstAndNext
        },
        linear: None,
    }
}

struct Case {
    id: String,
    model: ChainExport,
    /// The same chain in DRN.
    drn: ChainExport,
    reference: Reference,
    random: bool,
    deterministic: bool,
}

fn case(id: String, inst: &AnyInstance, opts: &PrismOptions, random: bool) -> Option<Case> {
    let model = match export::prism_any(inst, opts) {
        Ok(m) => m,
        // An f64 instance with undecided membership is refused by design (tested in src/export).
        Err(e) if matches!(inst, AnyInstance::Float(_)) && e.to_string().contains("undecided") => {
            return None;
        }
        Err(e) => panic!("{id}: export failed: {e}"),
    };
    let drn =
        export::drn_any(inst, opts).unwrap_or_else(|e| panic!("{id}: DRN export failed: {e}"));
    assert_eq!(
        (&drn.initial, &drn.region, &drn.dataset, drn.sentinel),
        (
            &model.initial,
            &model.region,
            &model.dataset,
            model.sentinel
        ),
        "{id}: the DRN and PRISM exports encode different chains"
    );
    let reference = export::reference_any(inst, opts).unwrap_or_else(|e| panic!("{id}: {e}"));
    let deterministic = match inst {
        AnyInstance::Exact(i) => i.mdp.is_deterministic(),
        AnyInstance::Float(i) => i.mdp.is_deterministic(),
    };
    Some(Case {
        id,
        model,
        drn,
        reference,
        random,
        deterministic,
    })
}

fn cases() -> (Vec<Case>, usize) {
    let mut out = Vec::new();
    let mut refused = 0;
    for (name, text) in luc::examples::TEACH {
        let inst = fixture::parse(text, name, name).expect("teaching fixture");
        for reading in [DatasetStates::First, DatasetStates::FirstAndNext] {
            let opts = PrismOptions {
                reading: Some(reading),
                ..Default::default()
            };
            match case(format!("{name}.{}", reading.name()), &inst, &opts, false) {
                Some(c) => out.push(c),
                None => refused += 1,
            }
        }
    }
    for seed in 0..RANDOM {
        let inst = random_instance(seed);
        let f64_too = seed.is_multiple_of(5);
        let f = inst.to_f64();
        let opts = PrismOptions::default();
        out.extend(case(
            format!("random-{seed}"),
            &AnyInstance::Exact(inst),
            &opts,
            true,
        ));
        if f64_too {
            match case(
                format!("random-{seed}.f64"),
                &AnyInstance::Float(f),
                &opts,
                true,
            ) {
                Some(c) => out.push(c),
                None => refused += 1,
            }
        }
    }
    (out, refused)
}

#[test]
fn storm_agrees_with_def2_on_teaching_and_random_instances() {
    let t0 = Instant::now();
    let (py, version) = match find_storm() {
        Ok(x) => x,
        Err(why) => {
            if std::env::var_os("LUC_REQUIRE_STORM").is_some_and(|v| v == "1") {
                panic!("LUC_REQUIRE_STORM=1 but {why}");
            }
            say(&format!("storm cross-check skipped: {why}"));
            return;
        }
    };
    let (cases, refused) = cases();

    // Both verdicts must occur among the random instances, on both kinds of MDP, and Def. 2 must
    // hold non-vacuously somewhere: otherwise the comparison would prove little.
    let random: Vec<&Case> = cases.iter().filter(|c| c.random).collect();
    for det in [true, false] {
        let kind: Vec<&&Case> = random.iter().filter(|c| c.deterministic == det).collect();
        let violated = kind.iter().filter(|c| !c.reference.holds).count();
        let nonvacuous = kind
            .iter()
            .filter(|c| c.reference.holds && !c.reference.initial.is_empty())
            .count();
        assert!(
            violated > 0 && nonvacuous > 0,
            "deterministic={det}: {violated} violated, {nonvacuous} non-vacuously reliable of {}",
            kind.len()
        );
    }
    assert!(random.iter().any(|c| c.model.sentinel.is_some()));

    let dir = tempfile::tempdir().expect("temp dir");
    let mut models = Vec::new();
    for c in &cases {
        let file = dir.path().join(format!("{}.pm", c.id));
        std::fs::write(&file, &c.model.text).expect("write model");
        models.push(json!({ "id": c.id, "file": file, "exact": c.model.exact }));
        let file = dir.path().join(format!("{}.drn", c.id));
        std::fs::write(&file, &c.drn.text).expect("write model");
        models.push(json!({ "id": format!("{}.drn", c.id), "file": file, "exact": c.drn.exact }));
    }
    let manifest = dir.path().join("manifest.json");
    let results = dir.path().join("results.json");
    std::fs::write(&manifest, json!({ "models": models }).to_string()).expect("write manifest");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/storm_check.py");
    let out = Command::new(&py)
        .arg(&script)
        .arg("--manifest")
        .arg(&manifest)
        .arg("--out")
        .arg(&results)
        .output()
        .expect("run storm_check.py");
    assert!(
        out.status.success(),
        "storm_check.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: Value =
        serde_json::from_str(&std::fs::read_to_string(&results).expect("results")).unwrap();
    let results = results["results"].as_array().expect("results array");
    assert_eq!(results.len(), 2 * cases.len());

    let states = |v: &Value| -> Vec<usize> {
        v.as_array()
            .expect("a list of states")
            .iter()
            .map(|x| x.as_u64().expect("a state") as usize)
            .collect()
    };
    let mut disagreements = Vec::new();
    let pairs = cases
        .iter()
        .flat_map(|c| [(c, false), (c, true)])
        .zip(results);
    for ((c, is_drn), r) in pairs {
        let (id, text) = if is_drn {
            (format!("{}.drn", c.id), &c.drn.text)
        } else {
            (format!("{}.pm", c.id), &c.model.text)
        };
        assert_eq!(r["id"], if is_drn { id.as_str() } else { c.id.as_str() });
        let ours_violating = &c.reference.violating;
        let problem = if let Some(e) = r.get("error") {
            Some(format!("Storm failed: {e}"))
        } else {
            let holds = r["holds"].as_bool().expect("holds");
            let initial = states(&r["initial"]);
            let violating = states(&r["violating"]);
            if holds != c.reference.holds
                || initial != c.model.initial
                || &violating != ours_violating
            {
                Some(format!(
                    "Storm: holds {holds}, initial {initial:?}, violating {violating:?}; \
                     ours: holds {}, initial {:?} (exported {:?}), violating {ours_violating:?}",
                    c.reference.holds, c.reference.initial, c.model.initial
                ))
            } else {
                None
            }
        };
        if let Some(p) = problem {
            disagreements.push((id, text, p));
        }
    }
    if let Some((id, text, p)) = disagreements.first() {
        panic!(
            "{} of {} models disagree; the first, {id}: {p}\n--- {id} ---\n{text}",
            disagreements.len(),
            2 * cases.len(),
        );
    }
    let violated = cases.iter().filter(|c| !c.reference.holds).count();
    let vacuous = cases.iter().filter(|c| c.model.sentinel.is_some()).count();
    let reliable = cases.len() - violated - vacuous;
    let teaching = cases.iter().filter(|c| !c.random).count();
    let f64s = cases.iter().filter(|c| !c.model.exact).count();
    say(&format!(
        "storm cross-check (stormpy {version}): Storm agrees with Def. 2 on all {} models, each as PRISM and as DRN \
         ({teaching} teaching, {} random; {f64s} in f64; {refused} f64 exports refused as undecided): \
         {violated} violated, {reliable} reliable, {vacuous} vacuously reliable (sentinel), in {:.1} s",
        cases.len(),
        cases.len() - teaching,
        t0.elapsed().as_secs_f64()
    ));
}

/// The claims of the exact certificate that depend only on π's chain, ζ(·,π), c and the set D,
/// which is what the DRN export carries: they must have the same verdicts on the instance read
/// back from the DRN file as on the original. (The others quantify over every action of the
/// MDP, over ζ(s,a) per action, or over the dataset's tuples, which the chain does not keep.)
const CHAIN_CLAIMS: [ClaimId; 7] = [
    ClaimId::Def1Region,
    ClaimId::Def2Reliable,
    ClaimId::Def2Strong,
    ClaimId::Def3Cond1,
    ClaimId::Def3Cond2,
    ClaimId::Def3Lyapunov,
    ClaimId::Thm1Reachable,
];

/// Export → DRN text → `luc::export::drn::parse` → the same G, the same D, the same Def. 2
/// verdict and violating starts (our reference on both), and the same verdicts of
/// [`CHAIN_CLAIMS`], on every teaching fixture and random instance of the Storm cross-check.
/// Needs no Storm.
#[test]
fn drn_round_trip_keeps_the_chain_verdicts() {
    fn one<S: luc::num::Scalar>(id: &str, inst: &Instance<S>, reading: DatasetStates) {
        let opts = PrismOptions {
            reading: Some(reading),
            ..Default::default()
        };
        let exported = match export::drn(inst, &opts) {
            Ok(x) => x,
            Err(e) if !S::EXACT && e.to_string().contains("undecided") => return,
            Err(e) => panic!("{id}: {e}"),
        };
        let gamma = inst.mdp.gamma.show();
        let tables = export::drn::Tables {
            gamma: Some(&gamma),
            ..Default::default()
        };
        let back = export::drn::parse(&exported.text, id, id, &tables)
            .unwrap_or_else(|e| panic!("{id}: the export does not read back: {e}"));
        let mut orig = inst.clone();
        orig.dataset_states = reading;
        let check_back = |mut b: Instance<S>| {
            b.threshold = inst.threshold.clone();
            let n = inst.mdp.n_states;
            assert_eq!(b.mdp.n_states, exported.n_states, "{id}");
            // The same region (plus the sentinel) and the same D.
            let back_ref = export::reference(&b, &PrismOptions::default())
                .unwrap_or_else(|e| panic!("{id}: {e}"));
            let orig_ref = export::reference(&orig, &opts).unwrap();
            assert_eq!(back_ref.holds, orig_ref.holds, "{id}: Def. 2");
            assert_eq!(
                back_ref.violating, orig_ref.violating,
                "{id}: violating starts"
            );
            assert_eq!(back_ref.initial, orig_ref.initial, "{id}: D ∩ G");
            let d_back = luc::mdp::dataset_states(b.mdp.n_states, &b.dataset, b.dataset_states);
            assert_eq!(d_back, exported.dataset, "{id}: D");
            let settings = luc::theory::Settings::default();
            let c1 = luc::certificate::certify(&orig, &settings).unwrap();
            let c2 = luc::certificate::certify(&b, &settings).unwrap();
            for claim in CHAIN_CLAIMS {
                assert_eq!(
                    c1.certificate.claim(claim).holds,
                    c2.certificate.claim(claim).holds,
                    "{id}: {claim:?}"
                );
            }
            let g_back: Vec<usize> = c2
                .region
                .inside
                .iter()
                .copied()
                .filter(|&s| s < n)
                .collect();
            assert_eq!(g_back, c1.region.inside, "{id}: G");
        };
        match back {
            AnyInstance::Exact(b) => {
                assert!(S::EXACT, "{id}: an f64 export read back as exact");
                let any: Box<dyn std::any::Any> = Box::new(b);
                check_back(*any.downcast::<Instance<S>>().unwrap());
            }
            AnyInstance::Float(b) => {
                assert!(!S::EXACT, "{id}: an exact export read back as f64");
                let any: Box<dyn std::any::Any> = Box::new(b);
                check_back(*any.downcast::<Instance<S>>().unwrap());
            }
        }
    }
    let mut count = 0;
    for (name, text) in luc::examples::TEACH {
        let inst = fixture::parse(text, name, name).expect("teaching fixture");
        for reading in [DatasetStates::First, DatasetStates::FirstAndNext] {
            let id = format!("{name}.{}", reading.name());
            match &inst {
                AnyInstance::Exact(i) => one(&id, i, reading),
                AnyInstance::Float(i) => one(&id, i, reading),
            }
            count += 1;
        }
    }
    for seed in 0..RANDOM {
        let inst = random_instance(seed);
        let reading = inst.dataset_states;
        one(&format!("random-{seed}"), &inst, reading);
        one(&format!("random-{seed}.f64"), &inst.to_f64(), reading);
        count += 2;
    }
    say(&format!(
        "DRN round trip: {count} instances keep their chain verdicts"
    ));
}
