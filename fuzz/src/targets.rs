//! One function per reader of a user file, taking the file's bytes. Each runs the reader as
//! `luc` runs it on a file and then what `luc` does next with a file that was accepted, so that
//! the fuzzer reaches the code a real input reaches. An `Err` is a correct answer to a bad file;
//! only a panic, a hang or an allocation past the bound is a finding.

/// `luc check FILE`: the `luc-mdp/1` fixture reader (its parse cut into members held to the
/// parse of the whole text), then every claim's checker on what it accepts (Markdown and JSON
/// rendering included).
pub fn fixture(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // A large fixture is parsed cut into its members (`luc::fixture::split`); whatever that
    // parse accepts, the parse of the whole text must accept as the same fixture.
    if let Some(cut) = luc::fixture::split::parse_members(text) {
        let whole: Result<luc::fixture::RawFixture, _> = serde_json::from_str(text);
        match whole {
            Ok(whole) => assert_eq!(format!("{cut:?}"), format!("{whole:?}")),
            Err(e) => panic!("the cut parse accepted a text the whole parse rejects: {e}"),
        }
    }
    let Ok(inst) = luc::fixture::parse(text, "fuzz.json", "fuzz") else {
        return;
    };
    match inst {
        luc::fixture::AnyInstance::Exact(i) => certify(&i),
        luc::fixture::AnyInstance::Float(i) => certify(&i),
    }
}

/// `luc check MODEL.drn --gamma 9/10 [--zeta Z.csv] [--policy P.csv] [--dataset D.csv]`: the DRN
/// reader and its CSV side tables, then the certificate. The input is the DRN text, then, after
/// each line `%%`, the ζ, π and D tables in turn (absent ones fall back to the file's reward
/// models and labels, as on the command line).
pub fn drn(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut parts = text.split("\n%%\n");
    let model = parts.next().unwrap_or_default();
    let mut table = |file| {
        parts
            .next()
            .map(|text| luc::export::drn::Table { file, text })
    };
    let tables = luc::export::drn::Tables {
        gamma: Some("9/10"),
        zeta: table("zeta.csv"),
        policy: table("policy.csv"),
        dataset: table("dataset.csv"),
    };
    let Ok(inst) = luc::export::drn::parse(model, "fuzz.drn", "fuzz", &tables) else {
        return;
    };
    match inst {
        luc::fixture::AnyInstance::Exact(i) => certify(&i),
        luc::fixture::AnyInstance::Float(i) => certify(&i),
    }
}

use luc::certificate::OutputFormat;

fn certify<S: luc::num::Scalar>(inst: &luc::mdp::Instance<S>) {
    let settings = luc::theory::Settings::default();
    if let Ok(report) = luc::certificate::certify(inst, &settings) {
        for format in [OutputFormat::Markdown, OutputFormat::Json] {
            let _ = luc::certificate::render(inst, &report, format);
        }
    }
}

/// `luc verify CERT`: the `luc-lp-certificate/1` reader, then the exact re-check.
pub fn lp_certificate(data: &[u8]) {
    let Ok(cert) = serde_json::from_slice::<luc::solve::lp::LpCertificate>(data) else {
        return;
    };
    let _ = luc::solve::lp::verify(&cert, luc::solve::lp::VERIFY_TOLERANCE);
}

/// `luc dataset` and the deep commands' `--dataset FILE`: the D4RL / Minari HDF5 reader, with
/// every optional array.
pub fn hdf5(data: &[u8]) {
    let opts = luc::data::h5::ReadOptions::ALL;
    let _ = luc::data::h5::read_d4rl_bytes(data.to_vec(), "fuzz.hdf5", opts);
}

/// `luc certify`, `luc eval`, `luc bench`: the policy file reader (`luc-agent/1` checkpoints and
/// `luc-policy-critic/1` files, the probe evaluated), tensors loaded on the CPU.
#[cfg(feature = "deep")]
pub fn safetensors(data: &[u8]) {
    let _ = luc::deep::checkpoint::load_bytes(data, "fuzz.safetensors", tch::Device::Cpu);
}
