//! [feature `sim`] Parity with Gymnasium: replays `fixtures/gymnasium/parity-v4.json` (recorded by
//! `scripts/record_gymnasium.py` with gymnasium 1.4.0 and MuJoCo 3.17.0) through luc's
//! environments from the recorded post-reset states, and requires observations and rewards equal
//! within 1e-6 and identical termination steps.

use luc::sim::{Env, Kind};
use serde_json::Value;

const TOL: f64 = 1e-6;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn close(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .enumerate()
        .find(|(_, (x, y))| (*x - *y).abs() > TOL)
        .map(|(i, (x, y))| (i, *x, *y))
}

#[test]
fn environments_match_gymnasium_recordings() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/gymnasium/parity-v4.json"
    );
    let rec: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    assert_eq!(rec["format"], "luc-gym-parity/1");
    assert_eq!(rec["mujoco"], "3.17.0");
    let envs = rec["envs"].as_object().unwrap();
    assert_eq!(envs.len(), 3);
    let mut steps_checked = 0;
    for (id, e) in envs {
        let kind = Kind::parse(id).unwrap_or_else(|| panic!("unknown env {id}"));
        let mut env = Env::new(kind).unwrap();
        assert_eq!(env.act_dim(), floats(&e["action_low"]).len(), "{id}");
        assert_eq!(
            env.action_bounds().0,
            floats(&e["action_low"]).as_slice(),
            "{id}"
        );
        assert!(
            (env.dt() - e["dt"].as_f64().unwrap()).abs() < 1e-15,
            "{id}: dt"
        );
        for (k, ep) in e["episodes"].as_array().unwrap().iter().enumerate() {
            env.set_state(&floats(&ep["qpos"]), &floats(&ep["qvel"]))
                .unwrap();
            let steps = ep["steps"].as_array().unwrap();
            for (t, st) in steps.iter().enumerate() {
                let out = env.step(&floats(&st["action"])).unwrap();
                let want = floats(&st["obs"]);
                assert_eq!(out.obs.len(), want.len(), "{id} episode {k}: obs dim");
                if let Some((i, a, b)) = close(&out.obs, &want) {
                    panic!("{id} episode {k} step {t}: obs[{i}] = {a}, Gymnasium {b}");
                }
                let r = st["reward"].as_f64().unwrap();
                assert!(
                    (out.reward - r).abs() <= TOL,
                    "{id} episode {k} step {t}: reward {} vs {r}",
                    out.reward
                );
                assert_eq!(
                    out.terminated,
                    st["terminated"].as_bool().unwrap(),
                    "{id} episode {k} step {t}: terminated"
                );
                assert_eq!(
                    out.truncated,
                    st["truncated"].as_bool().unwrap(),
                    "{id} episode {k} step {t}: truncated"
                );
                steps_checked += 1;
            }
            let last = steps.last().unwrap();
            let ended =
                last["terminated"].as_bool().unwrap() || last["truncated"].as_bool().unwrap();
            assert!(
                ended || steps.len() == rec["max_steps"].as_u64().unwrap() as usize,
                "{id} episode {k}"
            );
        }
    }
    assert_eq!(steps_checked, 449, "every recorded step is replayed");
}

#[test]
fn transition_is_deterministic_and_leaves_the_episode_alone() {
    let mut env = Env::new(Kind::Hopper).unwrap();
    env.reset(7);
    env.step(&[0.1, -0.2, 0.3]).unwrap();
    let before = env.state();
    let (q, v) = before.clone();
    let a = env.transition(&q, &v, &[0.5, 0.5, -0.5]).unwrap();
    let b = env.transition(&q, &v, &[0.5, 0.5, -0.5]).unwrap();
    assert_eq!(a.obs, b.obs, "bit-identical successors");
    assert_eq!(a.reward.to_bits(), b.reward.to_bits());
    assert_eq!(env.state(), before, "the running episode is undisturbed");
}

#[test]
fn actions_are_clipped_and_counted_nan_is_an_error() {
    let mut env = Env::new(Kind::Walker2d).unwrap();
    env.reset(0);
    env.step(&[2.0, 0.0, 0.0, 0.0, 0.0, -3.0]).unwrap();
    assert_eq!(env.clipped, 2);
    assert!(env.step(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
    assert!(env.step(&[0.0; 5]).is_err());
    assert_eq!(Env::new(Kind::HalfCheetah).unwrap().obs_dim(), 17);
    assert_eq!(Env::new(Kind::Hopper).unwrap().obs_dim(), 11);
}

#[test]
fn perturbations_follow_table5_and_are_reproducible() {
    use luc::sim::Perturbed;
    assert_eq!(
        Perturbed::table5(Kind::Hopper),
        [(0.01, 100), (0.03, 100), (0.05, 100)]
    );
    let run = |scale: f64, seed: u64| {
        let mut p = Perturbed::new(Env::new(Kind::HalfCheetah).unwrap(), scale, 10, seed).unwrap();
        p.reset(3);
        let obs: Vec<Vec<f64>> = (0..35).map(|_| p.step(&[0.1; 6]).unwrap().obs).collect();
        (obs, p.events.clone())
    };
    let (a, ev) = run(0.05, 1);
    assert_eq!(ev, vec![10, 20, 30]);
    assert_eq!(run(0.05, 1).0, a, "same seed, same trajectory");
    assert_ne!(run(0.05, 2).0, a, "another seed perturbs differently");
    // Before the first perturbation, and with scale 0, the wrapper is the plain environment.
    let (b, _) = run(0.0, 1);
    let mut plain = Env::new(Kind::HalfCheetah).unwrap();
    plain.reset(3);
    let c: Vec<Vec<f64>> = (0..35)
        .map(|_| plain.step(&[0.1; 6]).unwrap().obs)
        .collect();
    assert_eq!(b, c);
    assert_eq!(a[..9], c[..9]);
    assert_ne!(a[9], c[9]);
    assert!(Perturbed::new(Env::new(Kind::Hopper).unwrap(), -1.0, 10, 0).is_err());
}

#[test]
fn batched_stepping_equals_sequential_stepping() {
    let mk = || {
        (0..4)
            .map(|i| {
                let mut e = Env::new(Kind::Walker2d).unwrap();
                e.reset(i);
                e
            })
            .collect::<Vec<_>>()
    };
    let (mut batch, mut seq) = (mk(), mk());
    let actions: Vec<Vec<f64>> = (0..4).map(|i| vec![0.1 * i as f64; 6]).collect();
    for _ in 0..20 {
        let b = luc::sim::step_batch(&mut batch, &actions).unwrap();
        for (i, e) in seq.iter_mut().enumerate() {
            assert_eq!(e.step(&actions[i]).unwrap().obs, b[i].obs);
        }
    }
    assert!(luc::sim::step_batch(&mut batch, &actions[..3]).is_err());
}

/// A policy that depends on the environment, the step count and the observation, so any mix-up of
/// environments, steps or observations in the batch would show.
fn batch_policy(i: usize, t: u64, obs: &[f64], a: &mut [f64]) {
    for (j, x) in a.iter_mut().enumerate() {
        *x = (0.7 * obs[j % obs.len()] + 0.3 * ((i + j) as f64 + 0.1 * t as f64).sin()).tanh();
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same_steps(a: &[luc::sim::Step], b: &[luc::sim::Step], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (j, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(bits(&x.obs), bits(&y.obs), "{what} step {j}: obs");
        assert_eq!(x.reward.to_bits(), y.reward.to_bits(), "{what} step {j}");
        assert_eq!(
            (x.terminated, x.truncated),
            (y.terminated, y.truncated),
            "{what} step {j}"
        );
    }
}

#[test]
fn vec_env_rollout_equals_sequential_stepping_bit_for_bit() {
    use luc::sim::VecEnv;
    for (kind, n, steps) in [(Kind::Hopper, 5, 300), (Kind::HalfCheetah, 3, 1100)] {
        let mut venv = VecEnv::new(kind, n, 11).unwrap();
        let batched = venv.rollout(steps, batch_policy).unwrap();
        assert_eq!(batched.len(), n);
        let mut episodes_ended = 0;
        for (i, got) in batched.iter().enumerate() {
            // The same environment stepped alone, with the documented reset seeds.
            let mut env = Env::new(kind).unwrap();
            let mut episode = 0;
            let mut obs = env.reset(venv.episode_seed(i, episode));
            let mut want = Vec::new();
            for t in 0..steps as u64 {
                let mut a = vec![0.0; env.act_dim()];
                batch_policy(i, t, &obs, &mut a);
                let st = env.step(&a).unwrap();
                obs = st.obs.clone();
                if st.terminated || st.truncated {
                    episode += 1;
                    episodes_ended += 1;
                    obs = env.reset(venv.episode_seed(i, episode));
                }
                want.push(st);
            }
            assert_same_steps(got, &want, &format!("{} env {i}", kind.gym_id()));
            assert_eq!(bits(venv.obs(i)), bits(&obs), "current observation");
            assert_eq!(venv.steps_taken(i), steps as u64);
            assert_eq!(venv.env(i).state(), env.state());
        }
        assert!(
            episodes_ended >= n,
            "{}: automatic resets are exercised",
            kind.gym_id()
        );
    }
}

#[test]
fn vec_env_rollout_is_independent_of_threads_and_of_call_splitting() {
    use luc::sim::VecEnv;
    let run = |threads: usize, calls: &[usize]| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut venv = VecEnv::new(Kind::Walker2d, 4, 3).unwrap();
            let mut per_env: Vec<Vec<luc::sim::Step>> = vec![Vec::new(); 4];
            for &k in calls {
                for (i, s) in venv
                    .rollout(k, batch_policy)
                    .unwrap()
                    .into_iter()
                    .enumerate()
                {
                    per_env[i].extend(s);
                }
            }
            per_env
        })
    };
    let one = run(1, &[200]);
    for (threads, calls) in [(2, &[200][..]), (3, &[50, 1, 149][..])] {
        let other = run(threads, calls);
        for i in 0..4 {
            assert_same_steps(&one[i], &other[i], &format!("{threads} threads env {i}"));
        }
    }
    // A bad action from the policy is an error, not a panic.
    let mut venv = VecEnv::new(Kind::Hopper, 2, 0).unwrap();
    assert!(venv.rollout(3, |_, _, _, a| a[0] = f64::NAN).is_err());
}

/// `luc::data::dims` (the dataset validator's table, usable without MuJoCo) matches the
/// simulator's observation, action, qpos and qvel widths.
#[test]
fn dataset_dims_match_the_simulator() {
    for (kind, name) in [
        (Kind::HalfCheetah, "halfcheetah"),
        (Kind::Hopper, "hopper"),
        (Kind::Walker2d, "walker2d"),
    ] {
        let env = Env::new(kind).unwrap();
        let d = luc::data::dims(name).unwrap();
        let (qpos, qvel) = env.state();
        assert_eq!(
            (env.obs_dim(), env.act_dim(), qpos.len(), qvel.len()),
            (d.obs_dim, d.act_dim, d.nq, d.nv),
            "{name}"
        );
    }
}

/// `luc::data::collect` (random kind): seeded and reproducible, valid for the environment, and
/// its `infos/qpos`, `infos/qvel` are the state *before* each step: restoring them and replaying
/// the row's action gives the row's `next_observations` and reward — to 1e-5, not bit for bit:
/// MuJoCo's constraint solver warm-starts from the previous step's accelerations
/// (`qacc_warmstart`), which (qpos, qvel) do not record, so a restored state converges to a
/// solution that differs in the last bits (measured: at most 1.0e-7, the f32 rounding of the
/// stored values).
#[test]
fn collected_random_datasets_replay_from_their_qpos_qvel() {
    use luc::data::collect::{DatasetKind, collect};
    let d = collect(Kind::Hopper, DatasetKind::Random, 600, 7, false).unwrap();
    assert_eq!(
        d,
        collect(Kind::Hopper, DatasetKind::Random, 600, 7, false).unwrap()
    );
    assert_ne!(
        d,
        collect(Kind::Hopper, DatasetKind::Random, 600, 8, false).unwrap()
    );
    d.validate("collected", luc::data::dims("hopper")).unwrap();
    assert_eq!(d.len(), 600);
    // Random hopper episodes end by falling (terminal), well before the time limit.
    assert!(d.terminals.iter().filter(|&&x| x).count() >= 5);
    assert!(d.timeouts.iter().all(|&x| !x));
    let mut env = Env::new(Kind::Hopper).unwrap();
    let (nq, qpos) = d.qpos.clone().unwrap();
    let (nv, qvel) = d.qvel.clone().unwrap();
    let next = d.next_observations.clone().unwrap();
    let mut worst = 0.0f64;
    for i in (0..600).step_by(37) {
        let a: Vec<f64> = d.action(i).iter().map(|&x| x as f64).collect();
        let st = env
            .transition(&qpos[i * nq..(i + 1) * nq], &qvel[i * nv..(i + 1) * nv], &a)
            .unwrap();
        for (j, (&x, &y)) in st.obs.iter().zip(&next[i * 11..(i + 1) * 11]).enumerate() {
            let err = (x - y as f64).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-5 * (1.0 + x.abs()),
                "row {i}, obs {j}: {x} vs {y}"
            );
        }
        assert!((st.reward - d.rewards[i] as f64).abs() <= 1e-5, "row {i}");
        assert_eq!(st.terminated, d.terminals[i], "row {i}");
    }
    eprintln!("qpos/qvel replay: largest observation difference {worst:e}");
    // Row i+1 starts where row i ended, except across episode boundaries.
    for i in 0..599 {
        if !d.terminals[i] && !d.timeouts[i] {
            assert_eq!(d.obs(i + 1), &next[i * 11..(i + 1) * 11], "row {i}");
        }
    }
    let e = collect(Kind::Hopper, DatasetKind::Medium, 10, 0, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("behaviour checkpoints"), "{e}");
}
