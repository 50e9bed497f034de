//! Every error class of the `luc-mdp/1` format, one fixture each under `fixtures/malformed/`.
//!
//! Each case runs the built binary, `luc check FILE`, and asserts exit code 2, nothing on standard
//! output, no panic, and the exact first line of standard error:
//! `error: FILE: PATH: MESSAGE`. A fixture added to the folder without a row in [`CASES`] fails
//! [`every_malformed_fixture_has_a_case`].

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// How the message after `FILE: PATH: ` is compared.
#[derive(Clone, Copy)]
enum Msg {
    /// The whole rest of the line.
    Exact(&'static str),
    /// The start of the rest of the line (for serde's long lists of expected fields).
    Prefix(&'static str),
}
use Msg::{Exact, Prefix};

/// `(file stem, field path, message)`.
const CASES: &[(&str, &str, Msg)] = &[
    // Shape (serde): format tag, types, unknown fields, JSON syntax.
    (
        "unknown-format",
        "format",
        Exact("unknown format `luc-mdp/2` (expected `luc-mdp/1`)"),
    ),
    (
        "missing-format",
        "format",
        Exact("missing field (expected `luc-mdp/1`)"),
    ),
    (
        "wrong-type",
        "next[1]",
        Exact("invalid type: string \"b\", expected a row (an array) at line 6 column 26"),
    ),
    (
        "control-char-name",
        "states[1]",
        Exact("name \"b\\nc\" is empty or has a control character"),
    ),
    (
        "wrong-type-states",
        "states",
        Exact(
            "invalid type: string \"ab\", expected a count or a list of names at line 4 column 16",
        ),
    ),
    (
        "dataset-tuple-length",
        "dataset[0]",
        Exact("invalid length 3, expected a tuple of size 4 at line 7 column 29"),
    ),
    (
        "unknown-field",
        "gama",
        Prefix("unknown field `gama`, expected one of `format`, `name`,"),
    ),
    (
        "invalid-json",
        "line 5, column 3",
        Exact("invalid JSON: expected `,` or `}`"),
    ),
    (
        "trailing-garbage",
        "line 12, column 1",
        Exact("trailing characters after the fixture's JSON value"),
    ),
    // States and actions.
    (
        "next-index-out-of-range",
        "next[1][0]",
        Exact("state index 5 out of range (there are 2)"),
    ),
    (
        "unknown-state-name",
        "next[0][1]",
        Exact("unknown state `c`"),
    ),
    (
        "negative-index",
        "dataset[0][0]",
        Exact("state: index -1 is negative"),
    ),
    (
        "duplicate-state-names",
        "states[2]",
        Exact("duplicate name `a` (also at states[0])"),
    ),
    ("empty-states", "states", Exact("must not be empty")),
    (
        "states-count-huge",
        "policy",
        Exact("has 2 entries, expected 1000000000 (one row per state)"),
    ),
    (
        "actions-count-huge",
        "policy[0]",
        Exact("has 2 entries, expected 4000000000 (one entry per action)"),
    ),
    // Rows of the wrong length.
    (
        "next-row-count",
        "next",
        Exact("has 1 entry, expected 2 (one row per state)"),
    ),
    (
        "next-row-length",
        "next[1]",
        Exact("has 1 entry, expected 2 (one successor per action)"),
    ),
    (
        "transitions-row-length",
        "transitions[1]",
        Exact("has 1 entry, expected 2 (one distribution per action)"),
    ),
    (
        "policy-row-length",
        "policy[1]",
        Exact("has 3 entries, expected 2 (one entry per action)"),
    ),
    (
        "zeta-row-length",
        "zeta[0]",
        Exact("has 1 entry, expected 2 (one entry per action)"),
    ),
    (
        "reward-row-length",
        "reward",
        Exact("has 3 entries, expected 2 (one row per state)"),
    ),
    // Probabilities.
    (
        "negative-probability",
        "transitions[0][1][1][1]",
        Exact("probability -1/2 is negative"),
    ),
    (
        "transitions-sum-exact",
        "transitions[3][1]",
        Exact("probabilities sum to 7/10"),
    ),
    (
        "transitions-sum-float",
        "transitions[0][1]",
        Exact("probabilities sum to 0.999 (more than 1e-9 from 1)"),
    ),
    ("policy-sum", "policy[1]", Exact("probabilities sum to 5/6")),
    (
        "policy-sum-float",
        "policy[1]",
        Exact("probabilities sum to 1.0000000999999998 (more than 1e-9 from 1)"),
    ),
    // Numbers.
    ("negative-zeta", "zeta[1][0]", Exact("ζ -1/4 is negative")),
    (
        "nan-string",
        "zeta[0][1]",
        Exact("`NaN`: NaN and infinities are not allowed"),
    ),
    (
        "inf-string",
        "threshold",
        Exact("`inf`: NaN and infinities are not allowed"),
    ),
    ("gamma-one", "gamma", Exact("γ = 1 is outside [0, 1)")),
    (
        "gamma-negative",
        "gamma",
        Exact("γ = -1/10 is outside [0, 1)"),
    ),
    (
        "bad-rational",
        "threshold",
        Exact("`1/0` has a zero denominator"),
    ),
    (
        "bad-number-string",
        "zeta[1][1]",
        Exact("`one` is not a number (expected an integer, a decimal or p/q)"),
    ),
    // The dataset against M.
    (
        "dataset-contradicts-m",
        "dataset[1][3]",
        Exact("successor `a` contradicts the deterministic M(a, y) = `b`"),
    ),
    (
        "dataset-zero-probability",
        "dataset[1][3]",
        Exact("successor `a` has probability 0 under P(·|b, x)"),
    ),
    (
        "dataset-reward-contradicts-table",
        "dataset[1][2]",
        Exact("reward 1 contradicts the fixture's reward r(b, y) = 1/2"),
    ),
    (
        "threshold-negative",
        "threshold",
        Exact("c = -1/4 is negative (ζ ≥ 0, so G would be empty for every policy)"),
    ),
    // Alternatives: exactly one of each pair.
    (
        "both-next-and-transitions",
        "transitions",
        Exact("give one of `next` (deterministic), `transitions` or `mu` (linear), not several"),
    ),
    (
        "neither-next-nor-transitions",
        "next",
        Exact("missing: give `next` (deterministic M), `transitions` or `mu` (linear)"),
    ),
    (
        "both-zeta-and-uncertainty",
        "uncertainty",
        Exact("give either `zeta` or `uncertainty`, not both"),
    ),
    (
        "unknown-uncertainty-kind",
        "uncertainty.kind",
        Exact("unknown kind `ensemble` (expected `bellman_gap` or `elliptical`)"),
    ),
    (
        "unknown-uncertainty-backup",
        "uncertainty.backup",
        Exact("unknown backup `min` (expected `policy` or `max`)"),
    ),
    (
        "bellman-gap-without-f",
        "uncertainty.f",
        Exact("missing: `bellman_gap` needs the value function f(s,a) of Eq. 4"),
    ),
    // Linear MDPs.
    (
        "linear-mu-negative",
        "mu[1]",
        Exact("P(b|a,x) = ⟨φ(a,x), μ(b)⟩ = -1/2 is negative"),
    ),
    (
        "linear-mu-sum",
        "features[0][0]",
        Exact("P(·|a,x) = ⟨φ(a,x), μ(·)⟩ sums to 5/6"),
    ),
    (
        "linear-feature-dimension",
        "features[1][0]",
        Exact("has 3 entries, expected 2 (the dimension d of features[0][0])"),
    ),
    (
        "linear-mu-without-features",
        "mu",
        Exact("needs the `features` φ(s,a) of a linear MDP"),
    ),
    (
        "linear-mu-and-next",
        "mu",
        Exact("give one of `next` (deterministic), `transitions` or `mu` (linear), not several"),
    ),
    (
        "linear-theta-and-reward",
        "theta",
        Exact("give either `reward` or `theta`, not both"),
    ),
    (
        "elliptical-without-features",
        "uncertainty.kind",
        Exact("`elliptical` needs the `features` φ(s,a) of a linear MDP"),
    ),
    (
        "elliptical-singular",
        "uncertainty.lambda",
        Exact(
            "Λ = λI + Σ_D φφᵀ (λ = 0, |D| = 1, d = 2) is not positive definite: the dataset's features do not span ℝ^2; use λ > 0",
        ),
    ),
    (
        "elliptical-with-f",
        "uncertainty.f",
        Exact("not a parameter of the `elliptical` kind (it takes `beta` and `lambda`)"),
    ),
    // Options.
    (
        "unknown-dataset-states",
        "dataset_states",
        Exact("unknown reading `next` (expected `first` or `first_and_next`)"),
    ),
    (
        "horizon-too-large",
        "horizon",
        Exact("100 is larger than the maximum 64"),
    ),
];

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/malformed")
}

fn luc_check(file: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_luc"))
        .arg("check")
        .arg(file)
        .output()
        .expect("run luc")
}

/// Checks one case; returns a description of what is wrong.
fn check_case(stem: &str, path: &str, msg: Msg) -> Result<(), String> {
    let file = dir().join(format!("{stem}.json"));
    if !file.exists() {
        return Err(format!("{stem}: {} does not exist", file.display()));
    }
    let out = luc_check(&file);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut bad = Vec::new();
    if stderr.contains("panicked") {
        bad.push("panicked".to_string());
    }
    if out.status.code() != Some(2) {
        bad.push(format!("exit status {:?}, expected 2", out.status.code()));
    }
    if !stdout.is_empty() {
        bad.push(format!("unexpected standard output: {stdout}"));
    }
    let line = stderr.lines().next().unwrap_or("");
    let head = format!("error: {}: {path}: ", file.display());
    match line.strip_prefix(&head) {
        None => bad.push(format!("stderr does not start with `{head}`")),
        Some(rest) => match msg {
            Exact(m) if rest != m => bad.push(format!("message `{rest}`, expected `{m}`")),
            Prefix(m) if !rest.starts_with(m) => {
                bad.push(format!("message `{rest}`, expected it to start with `{m}`"))
            }
            _ => {}
        },
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(format!("{stem}: {}\n  stderr: {stderr}", bad.join("; ")))
    }
}

#[test]
fn every_malformed_fixture_is_rejected_with_its_path_and_message() {
    let failures: Vec<String> = CASES
        .iter()
        .filter_map(|&(stem, path, msg)| check_case(stem, path, msg).err())
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

#[test]
fn every_malformed_fixture_has_a_case() {
    let mut missing = Vec::new();
    for entry in std::fs::read_dir(dir()).expect("fixtures/malformed") {
        let path = entry.expect("directory entry").path();
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        if path.extension().and_then(|e| e.to_str()) == Some("json")
            && !CASES.iter().any(|c| c.0 == stem)
        {
            missing.push(path.display().to_string());
        } else if path.extension().and_then(|e| e.to_str()) != Some("json") {
            missing.push(format!("{} (not a .json fixture)", path.display()));
        }
    }
    assert!(
        missing.is_empty(),
        "fixtures without a row in CASES: {missing:?}"
    );
}

#[test]
fn case_table_has_no_duplicates() {
    for (i, c) in CASES.iter().enumerate() {
        assert!(
            !CASES[..i].iter().any(|d| d.0 == c.0),
            "duplicate case {}",
            c.0
        );
    }
}

/// The library rejects the same files with the same path (no panic on the library path either).
#[test]
fn library_reports_the_same_paths() {
    for &(stem, path, _) in CASES {
        let file = dir().join(format!("{stem}.json"));
        match luc::fixture::load(&file) {
            Ok(_) => panic!("{stem}: accepted"),
            Err(e) => {
                let text = e.to_string();
                let head = format!("{}: {path}: ", file.display());
                assert!(
                    text.starts_with(&head),
                    "{stem}: `{text}` does not start with `{head}`"
                );
            }
        }
    }
}

/// Float sums within 1e-9 of 1 are accepted; exact sums must be exactly 1.
#[test]
fn float_sums_within_1e9_are_accepted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let ok = r#"{
  "format": "luc-mdp/1", "gamma": 0.5, "states": ["a", "b"], "actions": ["x", "y"],
  "transitions": [[[["a", 1.0]], [["a", 0.5], ["b", 0.4999999999]]], [[["b", 1.0]], [["b", 1.0]]]],
  "dataset": [["a", "x", 0.0, "a"]],
  "zeta": [[0.0, 0.25], [0.25, 0.25]],
  "policy": [[1.0, 0.0], [0.5, 0.5000000004]],
  "threshold": 0.5
}"#;
    let file = dir.path().join("within.json");
    std::fs::write(&file, ok).expect("write");
    let out = luc_check(&file);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(2), "rejected: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    // The same sum (1e-10 short of 1) in exact arithmetic is rejected.
    let exact = r#"{
  "format": "luc-mdp/1", "gamma": "1/2", "states": ["a", "b"], "actions": ["x", "y"],
  "transitions": [[[["a", 1]], [["a", "1/2"], ["b", "4999999999/10000000000"]]], [[["b", 1]], [["b", 1]]]],
  "dataset": [["a", "x", 0, "a"]],
  "zeta": [[0, "1/4"], ["1/4", "1/4"]],
  "policy": [[1, 0], ["1/2", "1/2"]],
  "threshold": "1/2"
}"#;
    let file = dir.path().join("exact.json");
    std::fs::write(&file, exact).expect("write");
    let out = luc_check(&file);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("transitions[0][1]: probabilities sum to 9999999999/10000000000"),
        "{stderr}"
    );
}

/// Runs `luc check FILE` with the data segment limited to `limit_kib` (`ulimit -d`, which bounds
/// every heap allocation on Linux), with extra environment variables.
fn luc_check_bounded(file: &Path, limit_kib: u64, env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(format!("ulimit -d {limit_kib} && exec \"$0\" check \"$1\""))
        .arg(env!("CARGO_BIN_EXE_luc"))
        .arg(file);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run luc under sh")
}

/// Exit 2, nothing on standard output, no panic, and a first line of standard error that starts
/// with `error: FILE: ` followed by `head`.
fn assert_rejected(out: &Output, file: &Path, head: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(out.stdout.is_empty(), "stdout: {:?}", out.stdout);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let want = format!("error: {}: {head}", file.display());
    let line = stderr.lines().next().unwrap_or("");
    assert!(
        line.starts_with(&want),
        "`{line}` does not start with `{want}`"
    );
}

/// Heap bound for the inputs below: far under what reading any of them whole would take.
const BOUND_KIB: u64 = 256 * 1024;

/// A 2 GiB fixture (a sparse file, so it costs no disk) is refused on its size before a byte is
/// read; the limit is the environment's to raise, and a limit that is not a number is an error.
#[test]
fn a_fixture_over_the_input_limit_is_refused_unread() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("huge.json");
    let f = std::fs::File::create(&file).expect("create");
    f.set_len(2 << 30).expect("set_len");
    drop(f);
    let out = luc_check_bounded(&file, BOUND_KIB, &[]);
    assert_rejected(
        &out,
        &file,
        "the file has 2147483648 bytes, over luc's input limit of 1073741824 bytes (set LUC_MAX_INPUT_BYTES",
    );

    let small = dir.path().join("small.json");
    std::fs::write(&small, "{\"format\": \"luc-mdp/1\"}").expect("write");
    let out = luc_check_bounded(&small, BOUND_KIB, &[("LUC_MAX_INPUT_BYTES", "10")]);
    assert_rejected(
        &out,
        &small,
        "the file has 23 bytes, over luc's input limit of 10 bytes",
    );
    let out = luc_check_bounded(&small, BOUND_KIB, &[("LUC_MAX_INPUT_BYTES", "lots")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.starts_with("error: LUC_MAX_INPUT_BYTES=\"lots\": expected a number of bytes"),
        "{stderr}"
    );
}

/// Counts that promise 10¹² states or actions, or 4·10⁹ states against a one-row policy, are
/// errors before any table of that size exists.
#[test]
fn a_fixture_promising_huge_counts_allocates_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cases = [
        ("1000000000000", "2", "states: 1000000000000 is too many"),
        ("1", "1000000000000", "actions: 1000000000000 is too many"),
        (
            "4000000000",
            "2",
            "policy: has 1 entry, expected 4000000000 (one row per state)",
        ),
        (
            "1",
            "4000000000",
            "policy[0]: has 2 entries, expected 4000000000 (one entry per action)",
        ),
    ];
    for (i, (states, actions, head)) in cases.into_iter().enumerate() {
        let file = dir.path().join(format!("counts-{i}.json"));
        let text = format!(
            r#"{{"format": "luc-mdp/1", "gamma": "1/2", "states": {states}, "actions": {actions},
               "next": [[0, 0]], "zeta": [[0, 0]], "policy": [[1, 0]]}}"#
        );
        std::fs::write(&file, text).expect("write");
        assert_rejected(&luc_check_bounded(&file, BOUND_KIB, &[]), &file, head);
    }
}

/// JSON nested 10⁵ deep, at the top level or inside a field: an error naming the position, not a
/// stack overflow (the parser's depth limit), and no tree built to find the format tag.
#[test]
fn deeply_nested_json_is_an_error_not_a_stack_overflow() {
    let dir = tempfile::tempdir().expect("tempdir");
    let deep = |n: usize| format!("{}{}", "[".repeat(n), "]".repeat(n));
    let top = dir.path().join("nested-top.json");
    std::fs::write(&top, deep(100_000)).expect("write");
    assert_rejected(
        &luc_check_bounded(&top, BOUND_KIB, &[]),
        &top,
        "(root): expected a JSON object (a `luc-mdp/1` fixture), found a JSON value starting with `[`",
    );
    // Inside the two fields that accept any JSON value (read untyped), the depth limit answers.
    let cases = [
        (
            "format",
            format!(r#"{{"format": {}}}"#, deep(100_000)),
            "format: invalid type: sequence",
        ),
        (
            "unvisited",
            format!(
                r#"{{"format": "luc-mdp/1", "uncertainty": {{"kind": "bellman_gap", "unvisited": {}}}}}"#,
                deep(100_000)
            ),
            "line 1, column 202: invalid JSON: recursion limit exceeded",
        ),
    ];
    for (name, text, head) in cases {
        let file = dir.path().join(format!("nested-{name}.json"));
        std::fs::write(&file, text).expect("write");
        assert_rejected(&luc_check_bounded(&file, BOUND_KIB, &[]), &file, head);
    }
}
