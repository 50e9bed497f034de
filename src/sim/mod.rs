//! [feature `sim`] MuJoCo locomotion environments with the semantics of Gymnasium's `-v4`
//! HalfCheetah, Hopper and Walker2d (the versions that keep the `-v2`/`-v3` semantics the D4RL
//! datasets were recorded with): observation layout, reward terms and weights, health and
//! termination rules, frame skip, reset noise and the 1000-step time limit.
//!
//! Model files come from the Gymnasium 1.4.0 wheel (`.native/assets/`, installed by
//! `scripts/native.sh`). `tests/sim_parity.rs` replays Gymnasium's own trajectories
//! (`fixtures/gymnasium/parity-v4.json`) through these environments.

use crate::error::{Error, Result};
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Gymnasium's time limit for the three environments.
pub const MAX_EPISODE_STEPS: usize = 1000;

/// The three environments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    HalfCheetah,
    Hopper,
    Walker2d,
}

impl Kind {
    pub fn parse(s: &str) -> Option<Kind> {
        match s.to_ascii_lowercase().replace(['-', '_'], "").as_str() {
            "halfcheetah" | "halfcheetahv4" => Some(Kind::HalfCheetah),
            "hopper" | "hopperv4" => Some(Kind::Hopper),
            "walker2d" | "walker2dv4" | "walker" => Some(Kind::Walker2d),
            _ => None,
        }
    }
    /// Gymnasium's id.
    pub fn gym_id(self) -> &'static str {
        match self {
            Kind::HalfCheetah => "HalfCheetah-v4",
            Kind::Hopper => "Hopper-v4",
            Kind::Walker2d => "Walker2d-v4",
        }
    }
    fn model_file(self) -> &'static str {
        match self {
            Kind::HalfCheetah => "half_cheetah.xml",
            Kind::Hopper => "hopper.xml",
            Kind::Walker2d => "walker2d.xml",
        }
    }
    /// The `-v4` constants.
    fn spec(self) -> Spec {
        match self {
            Kind::HalfCheetah => Spec {
                frame_skip: 5,
                forward_weight: 1.0,
                ctrl_weight: 0.1,
                healthy_reward: 0.0,
                reset_noise: 0.1,
                health: None,
                clip_qvel: false,
                gaussian_qvel_noise: true,
            },
            Kind::Hopper => Spec {
                frame_skip: 4,
                forward_weight: 1.0,
                ctrl_weight: 1e-3,
                healthy_reward: 1.0,
                reset_noise: 5e-3,
                health: Some(Health {
                    z: (0.7, f64::INFINITY),
                    angle: (-0.2, 0.2),
                    state: Some((-100.0, 100.0)),
                }),
                clip_qvel: true,
                gaussian_qvel_noise: false,
            },
            Kind::Walker2d => Spec {
                frame_skip: 4,
                forward_weight: 1.0,
                ctrl_weight: 1e-3,
                healthy_reward: 1.0,
                reset_noise: 5e-3,
                health: Some(Health {
                    z: (0.8, 2.0),
                    angle: (-1.0, 1.0),
                    state: None,
                }),
                clip_qvel: true,
                gaussian_qvel_noise: false,
            },
        }
    }
}

/// The health rule of Hopper and Walker2d: open intervals on the torso height `qpos[1]`, its angle
/// `qpos[2]` and (Hopper) every entry of `(qpos, qvel)[2..]`.
#[derive(Clone, Copy, Debug)]
struct Health {
    z: (f64, f64),
    angle: (f64, f64),
    state: Option<(f64, f64)>,
}

#[derive(Clone, Copy, Debug)]
struct Spec {
    frame_skip: usize,
    forward_weight: f64,
    ctrl_weight: f64,
    healthy_reward: f64,
    reset_noise: f64,
    health: Option<Health>,
    /// Hopper and Walker2d observe `clip(qvel, −10, 10)`.
    clip_qvel: bool,
    /// HalfCheetah's velocity reset noise is `scale·N(0,1)`, the others' `U(−scale, scale)`.
    gaussian_qvel_noise: bool,
}

/// One step's result.
#[derive(Clone, Debug)]
pub struct Step {
    pub obs: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Where the model files are: `$LUC_ASSETS`, else `.native/assets` in the source tree.
pub fn assets_dir() -> PathBuf {
    std::env::var_os("LUC_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".native/assets"))
}

/// A locomotion environment.
pub struct Env {
    kind: Kind,
    spec: Spec,
    model: Arc<MjModel>,
    data: MjData<Arc<MjModel>>,
    init_qpos: Vec<f64>,
    low: Vec<f64>,
    high: Vec<f64>,
    steps: usize,
    /// How many action entries were clipped to the bounds so far.
    pub clipped: u64,
}

impl Env {
    /// Loads the environment's model from [`assets_dir`].
    pub fn new(kind: Kind) -> Result<Env> {
        let path = assets_dir().join(kind.model_file());
        if !path.exists() {
            return Err(Error::Unsupported(format!(
                "{}: model file missing (run scripts/native.sh assets)",
                path.display()
            )));
        }
        let model = MjModel::from_xml(&path)
            .map_err(|e| Error::Unsupported(format!("{}: {e:?}", path.display())))?;
        let model = Arc::new(model);
        let data = MjData::new(model.clone());
        let init_qpos = data.qpos().to_vec();
        let ranges = model.actuator_ctrlrange();
        let low = ranges.iter().map(|r| r[0]).collect();
        let high = ranges.iter().map(|r| r[1]).collect();
        Ok(Env {
            kind,
            spec: kind.spec(),
            model,
            data,
            init_qpos,
            low,
            high,
            steps: 0,
            clipped: 0,
        })
    }

    pub fn kind(&self) -> Kind {
        self.kind
    }
    pub fn obs_dim(&self) -> usize {
        self.data.qpos().len() - 1 + self.data.qvel().len()
    }
    pub fn act_dim(&self) -> usize {
        self.low.len()
    }
    /// The action bounds (the actuators' control ranges).
    pub fn action_bounds(&self) -> (&[f64], &[f64]) {
        (&self.low, &self.high)
    }
    /// Seconds per environment step (`timestep × frame_skip`).
    pub fn dt(&self) -> f64 {
        self.model.ffi().opt.timestep * self.spec.frame_skip as f64
    }

    /// Resets to the initial state plus Gymnasium's reset noise, drawn from ChaCha8 seeded by `seed`
    /// (the distribution is Gymnasium's; the random stream is not numpy's).
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let s = self.spec.reset_noise;
        let qpos: Vec<f64> = self
            .init_qpos
            .iter()
            .map(|q| q + rng.random_range(-s..=s))
            .collect();
        let nv = self.data.qvel().len();
        let qvel: Vec<f64> = (0..nv)
            .map(|_| {
                if self.spec.gaussian_qvel_noise {
                    s * standard_normal(&mut rng)
                } else {
                    rng.random_range(-s..=s)
                }
            })
            .collect();
        self.set_state(&qpos, &qvel).expect("sizes match the model");
        self.observation()
    }

    /// `(qpos, qvel)`.
    pub fn state(&self) -> (Vec<f64>, Vec<f64>) {
        (self.data.qpos().to_vec(), self.data.qvel().to_vec())
    }

    /// Restores a state as Gymnasium's `set_state` does (reset the data, write `qpos`, `qvel`,
    /// `mj_forward`), and restarts the time limit.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<()> {
        if qpos.len() != self.data.qpos().len() || qvel.len() != self.data.qvel().len() {
            return Err(Error::Usage(format!(
                "{}: state has {} + {} entries, expected {} + {}",
                self.kind.gym_id(),
                qpos.len(),
                qvel.len(),
                self.data.qpos().len(),
                self.data.qvel().len()
            )));
        }
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.steps = 0;
        Ok(())
    }

    /// One environment step: clip the action to the bounds (counting clipped entries), apply it for
    /// `frame_skip` physics steps, and return the observation, the reward and the flags.
    pub fn step(&mut self, action: &[f64]) -> Result<Step> {
        if action.len() != self.act_dim() {
            return Err(Error::Usage(format!(
                "{}: action has {} entries, expected {}",
                self.kind.gym_id(),
                action.len(),
                self.act_dim()
            )));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::Usage(format!(
                "{}: action[{i}] is {}",
                self.kind.gym_id(),
                action[i]
            )));
        }
        let mut ctrl_cost = 0.0;
        {
            let ctrl = self.data.ctrl_mut();
            for (i, &a) in action.iter().enumerate() {
                let c = a.clamp(self.low[i], self.high[i]);
                if c != a {
                    self.clipped += 1;
                }
                ctrl[i] = c;
                ctrl_cost += c * c;
            }
        }
        let x_before = self.data.qpos()[0];
        for _ in 0..self.spec.frame_skip {
            self.data.step();
        }
        let x_after = self.data.qpos()[0];
        let x_velocity = (x_after - x_before) / self.dt();
        let forward = self.spec.forward_weight * x_velocity;
        let healthy = self.is_healthy();
        // Gymnasium: healthy_reward counts when healthy or when unhealthy states terminate.
        let reward = forward
            + if self.spec.health.is_some() {
                self.spec.healthy_reward
            } else {
                0.0
            }
            - self.spec.ctrl_weight * ctrl_cost;
        self.steps += 1;
        Ok(Step {
            obs: self.observation(),
            reward,
            terminated: !healthy,
            truncated: self.steps >= MAX_EPISODE_STEPS,
        })
    }

    /// The successor observation `M(s,a)` of the state `(qpos, qvel)` under `action`, leaving the
    /// running episode undisturbed (its state is saved and restored).
    pub fn transition(&mut self, qpos: &[f64], qvel: &[f64], action: &[f64]) -> Result<Step> {
        let (q0, v0) = self.state();
        let steps = self.steps;
        let clipped = self.clipped;
        self.set_state(qpos, qvel)?;
        let out = self.step(action);
        self.set_state(&q0, &v0)?;
        self.steps = steps;
        self.clipped = clipped;
        out
    }

    fn is_healthy(&self) -> bool {
        let Some(h) = self.spec.health else {
            return true;
        };
        let q = self.data.qpos();
        let (z, angle) = (q[1], q[2]);
        let inside = |x: f64, (lo, hi): (f64, f64)| lo < x && x < hi;
        let state_ok = h.state.is_none_or(|r| {
            q.iter()
                .chain(self.data.qvel().iter())
                .skip(2)
                .all(|&x| inside(x, r))
        });
        state_ok && inside(z, h.z) && inside(angle, h.angle)
    }

    fn observation(&self) -> Vec<f64> {
        let mut o: Vec<f64> = self.data.qpos()[1..].to_vec();
        if self.spec.clip_qvel {
            o.extend(self.data.qvel().iter().map(|v| v.clamp(-10.0, 10.0)));
        } else {
            o.extend_from_slice(self.data.qvel());
        }
        o
    }
}

/// A standard normal draw (Box–Muller), for HalfCheetah's velocity reset noise.
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
