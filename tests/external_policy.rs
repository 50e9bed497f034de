//! Policies trained outside luc, certified through the `luc-policy-critic/1` layout
//! (`docs/formats.md`): `scripts/export_policy.py` converts a model built in Python with random
//! weights (CORL's SAC-N/EDAC classes, plain PyTorch modules) and luc must reproduce the source
//! model's ζ(s,π) to 1e-5 and its deterministic actions to 1e-6 (`tests/python/policy_case.py`
//! computes them in PyTorch); a converted `luc-agent/1` certifies as the original does; a
//! TorchScript module under luc's contract gives PyTorch's values too; and every malformed file
//! is an error that names the tensor, field or method.
//!
//! Python is `$LUC_PYTHON` or `.native/venv/bin/python` with the torch and safetensors that
//! `scripts/native.sh torch` installs (the `deep` feature needs that torch's libtorch anyway).

use luc::deep::certify::{Checkpoint, ZetaFn};
use luc::deep::checkpoint::{parse_tensors, write_tensors};
use luc::deep::policy::PolicyCritic;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tch::{Device, Tensor};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn python() -> PathBuf {
    std::env::var_os("LUC_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".native/venv/bin/python"))
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn run_python(args: &[&str]) -> Output {
    let o = Command::new(python())
        .current_dir(root())
        .args(args)
        .output()
        .expect("run python (scripts/native.sh torch installs it)");
    assert!(o.status.success(), "python {args:?}: {}", text(&o));
    o
}

fn luc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_luc"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

/// The reference values `policy_case.py` computed from the source model.
#[derive(serde::Deserialize)]
struct Expected {
    obs: Vec<Vec<f32>>,
    eps: Vec<Vec<f32>>,
    zeta_pi: Vec<f64>,
    det_actions: Vec<Vec<f64>>,
    /// `[K][100]`, at the deterministic actions.
    q: Vec<Vec<f64>>,
}

fn to_vec(t: &Tensor) -> Vec<f64> {
    Vec::<f64>::try_from(t.to_kind(tch::Kind::Double).reshape([-1])).unwrap()
}

/// Largest `|a − b| / (1 + |b|)`.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / (1.0 + y.abs()))
        .fold(0.0, f64::max)
}

/// One converted case: the file and what the source model computed.
fn case(kind: &str, env: &str, seed: u64, dir: &Path) -> (PathBuf, Expected) {
    case_with(kind, env, seed, dir, &[])
}

fn case_with(kind: &str, env: &str, seed: u64, dir: &Path, extra: &[&str]) -> (PathBuf, Expected) {
    let seed = seed.to_string();
    let mut args = vec![
        "tests/python/policy_case.py",
        kind,
        dir.to_str().unwrap(),
        "--env",
        env,
        "--seed",
        &seed,
    ];
    args.extend_from_slice(extra);
    run_python(&args);
    let file = if kind == "torchscript" {
        dir.join("policy.pt")
    } else {
        dir.join("policy.safetensors")
    };
    let expected: Expected =
        serde_json::from_str(&std::fs::read_to_string(dir.join("expected.json")).unwrap()).unwrap();
    (file, expected)
}

/// luc's ζ(s,π) with the case's noise vectors, its deterministic actions and its Q values,
/// against the source model's.
fn compare(policy: &dyn PolicyCritic, e: &Expected, what: &str) {
    let spec = policy.spec();
    let (d, a) = (spec.obs_dim, spec.act_dim);
    let obs: Vec<f32> = e.obs.iter().flatten().copied().collect();
    let eps: Vec<f32> = e.eps.iter().flatten().copied().collect();
    let zf = ZetaFn::with_noise(policy, &eps, e.eps.len(), 0);
    let z = zf.eval(policy, &obs).unwrap();
    let err = rel(&z.mean, &e.zeta_pi);
    assert!(err <= 1e-5, "{what}: ζ(s,π) differs by {err:e}");
    let x = Tensor::from_slice(&obs).view([e.obs.len() as i64, d as i64]);
    let act = policy.act(&x).unwrap();
    let want: Vec<f64> = e.det_actions.iter().flatten().copied().collect();
    let got = to_vec(&act);
    let worst = got
        .iter()
        .zip(&want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-6, "{what}: actions differ by {worst:e}");
    assert_eq!(got.len(), e.obs.len() * a);
    let q = tch::no_grad(|| policy.q_all(&x, &act)).unwrap();
    let want: Vec<f64> = e.q.iter().flatten().copied().collect();
    let err = rel(&to_vec(&q), &want);
    assert!(err <= 1e-5, "{what}: Q differs by {err:e}");
    // The values are not degenerate: the members disagree, so ζ is not 0.
    assert!(e.zeta_pi.iter().all(|&z| z > 1e-3), "{what}: ζ near 0");
}

#[test]
fn corl_and_pytorch_models_convert_to_the_same_zeta_and_actions() {
    for (kind, env) in [("corl", "Hopper-v4"), ("modules", "Walker2d-v4")] {
        let dir = tempfile::tempdir().unwrap();
        let (file, expected) = case(kind, env, 7, dir.path());
        let ck = Checkpoint::read(&file, Device::Cpu).unwrap();
        assert_eq!(ck.format, "luc-policy-critic/1");
        assert!(ck.converted_from.is_some());
        compare(ck.policy.as_ref(), &expected, kind);
    }
}

/// The file's header (the `luc` entry, as JSON) and tensors, to edit.
fn parts(file: &Path) -> (serde_json::Value, Vec<(String, Tensor)>) {
    let bytes = std::fs::read(file).unwrap();
    parse_tensors::<serde_json::Value>(&bytes, "f", Some(Device::Cpu)).unwrap()
}

/// `luc eval` on the edited file: exit 2 and its message.
fn refused(header: &serde_json::Value, tensors: &[(String, Tensor)], dir: &Path) -> String {
    let path = dir.join("edited.safetensors");
    write_tensors(tensors, header.to_string(), &path).unwrap();
    let o = luc(&["eval", path.to_str().unwrap(), "--episodes", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn malformed_layout_files_are_errors_naming_the_tensor_or_field() {
    let dir = tempfile::tempdir().unwrap();
    let (file, _) = case("corl", "Hopper-v4", 3, dir.path());
    let (header, tensors) = parts(&file);
    let edit = |name: &str, f: &dyn Fn(&Tensor) -> Tensor| -> Vec<(String, Tensor)> {
        tensors
            .iter()
            .map(|(n, t)| (n.clone(), if n == name { f(t) } else { t.shallow_clone() }))
            .collect()
    };
    // A square weight stored [in, out]: the shape is right, the probe finds it.
    for name in ["pi.hidden.1.weight", "q.2.weight"] {
        let t = edit(name, &|t| t.transpose(-1, -2).contiguous());
        let msg = refused(&header, &t, dir.path());
        assert!(
            msg.contains(name) && msg.contains("transposed"),
            "{name}: {msg}"
        );
    }
    // A missing tensor, a wrong shape, an extra tensor.
    let missing: Vec<_> = tensors
        .iter()
        .filter(|(n, _)| n != "pi.mean.bias")
        .map(|(n, t)| (n.clone(), t.shallow_clone()))
        .collect();
    let msg = refused(&header, &missing, dir.path());
    assert!(
        msg.contains("pi.mean.bias") && msg.contains("missing"),
        "{msg}"
    );
    let t = edit("q.0.bias", &|t| t.narrow(1, 0, 5).contiguous());
    let msg = refused(&header, &t, dir.path());
    assert!(
        msg.contains("q.0.bias") && msg.contains("expected"),
        "{msg}"
    );
    let mut extra: Vec<_> = tensors
        .iter()
        .map(|(n, t)| (n.clone(), t.shallow_clone()))
        .collect();
    extra.push(("log_alpha".into(), Tensor::from_slice(&[0.0f32])));
    let msg = refused(&header, &extra, dir.path());
    assert!(msg.contains("log_alpha"), "{msg}");
    // A weight changed without the probe: the probe names where the networks differ.
    let t = edit("pi.mean.bias", &|t| t + 0.5);
    let msg = refused(&header, &t, dir.path());
    assert!(msg.contains("probe") && msg.contains("mean"), "{msg}");
    // Header fields out of range, unknown, or of the wrong type.
    for (field, value, needle) in [
        ("gamma", serde_json::json!(1.5), "gamma"),
        ("env", serde_json::json!("Ant-v4"), "env"),
        ("action_high", serde_json::json!(2.0), "action_low"),
        ("obs_dim", serde_json::json!(12), "obs_dim"),
        ("extra", serde_json::json!(1), "extra"),
        ("format", serde_json::json!("luc-agent/9"), "format"),
    ] {
        let mut h = header.clone();
        h[field] = value;
        let msg = refused(&h, &tensors, dir.path());
        assert!(msg.contains(needle), "{field}: {msg}");
    }
    let mut h = header.clone();
    h["critic"]["num_qs"] = serde_json::json!(1);
    let msg = refused(&h, &tensors, dir.path());
    assert!(msg.contains("critic.num_qs"), "{msg}");
    let mut h = header.clone();
    h["actor"]["activation"] = serde_json::json!("tanh");
    let msg = refused(&h, &tensors, dir.path());
    assert!(msg.contains("actor.activation"), "{msg}");
    let mut h = header.clone();
    h["probe"]["q"] = serde_json::json!([[0.0]]);
    let msg = refused(&h, &tensors, dir.path());
    assert!(msg.contains("probe.q"), "{msg}");
}

/// The committed tiny `luc-agent/1` checkpoint, converted to the layout, certifies as the
/// original: the same verdicts and estimates, and only the source block differs.
#[test]
fn a_converted_luc_agent_certifies_as_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let converted = dir.path().join("tiny.safetensors");
    run_python(&[
        "scripts/export_policy.py",
        "luc-agent",
        "fixtures/deep/tiny-luc-hopper.safetensors",
        "-o",
        converted.to_str().unwrap(),
    ]);
    let original = Checkpoint::read(
        &root().join("fixtures/deep/tiny-luc-hopper.safetensors"),
        Device::Cpu,
    )
    .unwrap();
    let layout = Checkpoint::read(&converted, Device::Cpu).unwrap();
    assert_eq!(original.policy.spec(), layout.policy.spec());
    // ζ and actions on the dataset's observations.
    let data =
        luc::data::h5::read_d4rl(&root().join("fixtures/deep/tiny-hopper-random.hdf5")).unwrap();
    let obs: Vec<f32> = data.observations[..100 * 11].to_vec();
    let zf = |p: &dyn PolicyCritic| ZetaFn::new(p, 8, 5).eval(p, &obs).unwrap().mean;
    let err = rel(&zf(layout.policy.as_ref()), &zf(original.policy.as_ref()));
    assert!(err <= 1e-5, "ζ differs by {err:e}");
    let certify = |file: &str| -> serde_json::Value {
        let o = luc(&[
            "certify",
            file,
            "--dataset",
            "fixtures/deep/tiny-hopper-random.hdf5",
            "--states",
            "100",
            "--calibration",
            "50",
            "--actions",
            "4",
            "--zeta-samples",
            "4",
            "--rollouts",
            "4",
            "--horizon",
            "30",
            "--dynamics-rows",
            "20",
            "--seed",
            "3",
            "--threads",
            "1",
            "--format",
            "json",
        ]);
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let a = certify("fixtures/deep/tiny-luc-hopper.safetensors");
    let b = certify(converted.to_str().unwrap());
    assert_eq!(b["source"]["checkpoint_format"], "luc-policy-critic/1");
    assert!(
        b["source"].get("algo").is_none(),
        "no training run for a layout file"
    );
    assert_eq!(a["summary"], b["summary"]);
    for (id, claim) in a["claims"].as_object().unwrap() {
        let other = &b["claims"][id];
        assert_eq!(claim["status"], other["status"], "{id}");
        let (x, y) = (claim["estimate"].as_f64(), other["estimate"].as_f64());
        if let (Some(x), Some(y)) = (x, y) {
            assert!((x - y).abs() <= 1e-6 * (1.0 + x.abs()), "{id}: {x} vs {y}");
        }
    }
    // `luc eval` takes it too, and gives the original's returns.
    let ev = |file: &str| -> serde_json::Value {
        let o = luc(&["eval", file, "--episodes", "2", "--format", "json"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (ea, eb) = (
        ev("fixtures/deep/tiny-luc-hopper.safetensors"),
        ev(converted.to_str().unwrap()),
    );
    let ra = ea["evaluation"]["returns"].as_array().unwrap();
    let rb = eb["evaluation"]["returns"].as_array().unwrap();
    for (x, y) in ra.iter().zip(rb) {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!(
            (x - y).abs() <= 1e-3 * (1.0 + x.abs()),
            "returns {x} vs {y}"
        );
    }
}

/// A TorchScript module under the contract (`scripts/luc_torchscript.py`'s template around
/// plain PyTorch networks): the same ζ and actions as PyTorch's, a certificate, and an error
/// naming the method for a module that breaks the contract.
#[test]
fn torchscript_modules_under_the_contract_certify_and_broken_ones_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (file, expected) = case("torchscript", "Hopper-v4", 5, dir.path());
    let ck = Checkpoint::read(&file, Device::Cpu).unwrap();
    assert_eq!(ck.format, "TorchScript");
    assert_eq!(ck.policy.spec().num_qs, 10);
    compare(ck.policy.as_ref(), &expected, "torchscript");
    let o = luc(&[
        "certify",
        file.to_str().unwrap(),
        "--dataset",
        "fixtures/deep/tiny-hopper-random.hdf5",
        "--states",
        "50",
        "--calibration",
        "30",
        "--actions",
        "2",
        "--zeta-samples",
        "4",
        "--rollouts",
        "2",
        "--horizon",
        "10",
        "--dynamics-rows",
        "10",
        "--format",
        "json",
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["source"]["checkpoint_format"], "TorchScript");
    for (broken, needle) in [
        ("missing-method", "q_all()"),
        ("wrong-shape", "expected [K, 4]"),
        ("nan", "NaN"),
    ] {
        let sub = dir.path().join(broken);
        let small = ["--hidden", "8", "--num-qs", "2", "--break", broken];
        let (file, _) = case_with("torchscript", "Hopper-v4", 5, &sub, &small);
        let o = luc(&["eval", file.to_str().unwrap(), "--episodes", "1"]);
        assert_eq!(o.status.code(), Some(2), "{broken}: {}", text(&o));
        let msg = String::from_utf8_lossy(&o.stderr);
        assert!(msg.contains(needle), "{broken}: {msg}");
    }
    // Not a TorchScript archive at all, though it starts as a zip file does.
    let fake = dir.path().join("fake.pt");
    std::fs::write(&fake, b"PK\x03\x04 not really").unwrap();
    let o = luc(&["eval", fake.to_str().unwrap(), "--episodes", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("TorchScript"));
}
