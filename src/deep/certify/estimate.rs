//! The estimators behind the claims: ζ̂(s,π) with its Monte Carlo standard error, the
//! one-step decrease of Def. 3 (2) at sampled successors, and the rollouts of Def. 2, each draw
//! seeded from its index so that any one can be replayed alone.

use super::*;

// Distinct streams of the one seed.
pub(super) const ROWS: u64 = 0x524f_5753;
pub(super) const CALIB: u64 = 0x4341_4c49;
pub(super) const STARTS: u64 = 0x5354_4152;
pub(super) const ZETA: u64 = 0x5a45_5441;
pub(super) const ACTS: u64 = 0x4143_5453;
pub(super) const ROLL_ACTS: u64 = 0x524f_4c4c;
pub(super) const PERTURB: u64 = 0x5045_5254;
pub(super) const CLOSED: u64 = 0x434c_4f53;
pub(super) const CLOSED_ACTS: u64 = 0x434c_4143;
pub(super) const DYNAMICS: u64 = 0x4459_4e41;

/// The seed of draw `index` of `stream`: independent of every other draw, so one draw can be
/// re-made alone.
pub(super) fn key(seed: u64, stream: u64, index: u64) -> u64 {
    step_seed(step_seed(seed ^ stream, 0), index)
}

/// The `i`-th draw of a uniform dataset row, with replacement.
pub(super) fn row_of(seed: u64, stream: u64, i: usize, n_rows: usize) -> usize {
    ChaCha8Rng::seed_from_u64(key(seed, stream, i as u64)).random_range(0..n_rows)
}

/// `k` standard-normal f32 draws from ChaCha8 seeded with `seed`.
pub(super) fn normals(seed: u64, k: usize) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..k)
        .map(|_| rng.sample::<f64, _>(StandardNormal) as f32)
        .collect()
}

/// States per network pass. Every pass of the certificate has exactly this many states (the
/// last chunk padded with zero rows): libtorch's CPU kernels give a row results that depend on
/// the batch's shape but not on the other rows, so with one shape a state gets the same bits in
/// a batch of a thousand as alone (which is what makes [`replay`] exact).
pub const CHUNK: usize = 128;

/// `f` on `obs` (`[B·D]`) in chunks of [`CHUNK`] states, each padded to the full chunk; `f`
/// gets the padded chunk and returns `per` values per state of it, of which the real states'
/// are kept.
pub(super) fn chunked<T>(
    obs: &[f32],
    d: usize,
    per: usize,
    mut f: impl FnMut(&[f32]) -> Result<Vec<T>>,
) -> Result<Vec<T>> {
    let b = obs.len() / d;
    let mut out = Vec::with_capacity(b * per);
    let mut buf = vec![0f32; CHUNK * d];
    for chunk in obs.chunks(CHUNK * d) {
        let real = chunk.len() / d;
        buf[..chunk.len()].copy_from_slice(chunk);
        buf[chunk.len()..].fill(0.0);
        let mut v = f(&buf)?;
        v.truncate(real * per);
        out.extend(v);
    }
    Ok(out)
}

pub(super) fn to_f64(t: &Tensor) -> Result<Vec<f64>> {
    Vec::<f64>::try_from(t.to_kind(Kind::Double).to_device(Device::Cpu).reshape([-1]))
        .map_err(|e| Error::Unsupported(format!("reading a tensor back: {e}")))
}

pub(super) fn to_f32(t: &Tensor) -> Result<Vec<f32>> {
    Vec::<f32>::try_from(t.to_kind(Kind::Float).to_device(Device::Cpu).reshape([-1]))
        .map_err(|e| Error::Unsupported(format!("reading a tensor back: {e}")))
}

/// ζ̂ at some states: per state the n per-action values ζ(s, a_k) = std_j Q_j(s, a_k) and their
/// mean.
#[derive(Clone, Debug, Default)]
pub struct Zeta {
    pub n: usize,
    pub mean: Vec<f64>,
    /// `[states · n]`, state-major.
    pub samples: Vec<f64>,
}

impl Zeta {
    pub fn sample(&self, i: usize) -> &[f64] {
        &self.samples[i * self.n..(i + 1) * self.n]
    }

    /// The Monte Carlo standard error of ζ̂(s_i): the sample std of its n values over √n.
    pub fn se(&self, i: usize) -> f64 {
        let (_, v) = stats::mean_variance(self.sample(i));
        (v / self.n as f64).sqrt()
    }
}

/// The standard error of the difference of two ζ̂ computed from the same action noises (common
/// random numbers): the sample std over k of ζ(s', a'_k) − ζ(s, a_k), over √n.
pub fn pair_se(succ: &[f64], state: &[f64]) -> f64 {
    let d: Vec<f64> = succ.iter().zip(state).map(|(a, b)| a - b).collect();
    let (_, v) = stats::mean_variance(&d);
    (v / d.len() as f64).sqrt()
}

/// The certificate's one ζ estimator: ζ̂(s,π) = (1/n) Σ_k std_j Q_j(s, a_k) with
/// a_k = tanh(μ(s) + σ(s)ε_k), and the **same** n standard-normal vectors ε₁…ε_n for every
/// state (**common random numbers**). So ζ̂ is one deterministic function of the state: comparing
/// ζ̂(s) with ζ̂(M(s,â)) (Def. 3 (2)) or with c along a rollout compares the function, not two
/// independent Monte Carlo draws (which, for a successor one step away, would "violate" the
/// decrease with probability about m/(m+1) whatever the policy). The Monte Carlo error is then a
/// shift shared by the compared pair; [`pair_se`] estimates it.
pub struct ZetaFn {
    eps: Tensor,
    pub n: usize,
    pub seed: u64,
}

impl ZetaFn {
    pub fn new(policy: &dyn PolicyCritic, n: usize, seed: u64) -> ZetaFn {
        let e = normals(seed, n * policy.spec().act_dim);
        ZetaFn::with_noise(policy, &e, n, seed)
    }

    /// The estimator with given noise vectors ε₁…ε_n (`eps`: `[n·act_dim]`, vector-major);
    /// `seed` is only recorded.
    pub fn with_noise(policy: &dyn PolicyCritic, eps: &[f32], n: usize, seed: u64) -> ZetaFn {
        let spec = policy.spec();
        ZetaFn {
            eps: Tensor::from_slice(eps)
                .view([1, n as i64, spec.act_dim as i64])
                .to_device(spec.device),
            n,
            seed,
        }
    }

    /// ζ̂ at the rows of `obs` (`[B·D]`, row-major), in passes of [`CHUNK`] states.
    pub fn eval(&self, policy: &dyn PolicyCritic, obs: &[f32]) -> Result<Zeta> {
        let spec = policy.spec();
        let d = spec.obs_dim;
        let (a, n) = (spec.act_dim as i64, self.n as i64);
        let samples = chunked(obs, d, self.n, |chunk| {
            let b = CHUNK as i64;
            let z = tch::no_grad(|| -> Result<Tensor> {
                let s = Tensor::from_slice(chunk)
                    .view([b, d as i64])
                    .to_device(spec.device);
                let (mean, log_std) = policy.pi_params(&s)?;
                let act = (mean.unsqueeze(1) + log_std.exp().unsqueeze(1) * &self.eps)
                    .tanh()
                    .reshape([b * n, a]);
                let sr = s.repeat_interleave_self_int(n, 0, None);
                Ok(policy.q_all(&sr, &act)?.std_dim(0, true, false))
            })?;
            to_f64(&z)
        })?;
        let mean = samples
            .chunks(self.n)
            .map(|v| v.iter().sum::<f64>() / self.n as f64)
            .collect();
        Ok(Zeta {
            n: self.n,
            mean,
            samples,
        })
    }
}

/// The policy's actions at the rows of `obs`: `tanh(μ(s))` without noise, else
/// `tanh(μ(s) + σ(s)ε)` for each of the `noise.len() / (B·A)` noise vectors of a state
/// (`noise`: state-major, `[B·m·A]`), in passes of [`CHUNK`] states.
pub(super) fn policy_actions(
    policy: &dyn PolicyCritic,
    obs: &[f32],
    noise: Option<&[f32]>,
) -> Result<Vec<f32>> {
    let spec = policy.spec();
    let (d, a) = (spec.obs_dim, spec.act_dim);
    let b = obs.len() / d;
    let heads = chunked(obs, d, 2 * a, |chunk| {
        let s = Tensor::from_slice(chunk)
            .view([CHUNK as i64, d as i64])
            .to_device(spec.device);
        let (mean, log_std) = tch::no_grad(|| policy.pi_params(&s))?;
        to_f32(&Tensor::cat(&[mean, log_std], 1))
    })?;
    let Some(noise) = noise else {
        return Ok((0..b)
            .flat_map(|i| heads[i * 2 * a..i * 2 * a + a].iter().map(|m| m.tanh()))
            .collect());
    };
    let m = noise.len() / (b * a).max(1);
    let mut out = Vec::with_capacity(b * m * a);
    for i in 0..b {
        let (mean, log_std) = (
            &heads[i * 2 * a..i * 2 * a + a],
            &heads[i * 2 * a + a..(i + 1) * 2 * a],
        );
        for j in 0..m {
            let e = &noise[(i * m + j) * a..(i * m + j + 1) * a];
            out.extend((0..a).map(|k| (mean[k] + log_std[k].exp() * e[k]).tanh()));
        }
    }
    Ok(out)
}

/// A state at which Definition 3 (2) is checked: its observation and simulator state.
#[derive(Clone, Debug)]
pub struct SimState {
    pub obs: Vec<f32>,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

/// How one compared pair (or one state, or one rollout) came out against the κ rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The margin is ≤ 0.
    Holds,
    /// 0 < margin ≤ κ·SE: within the Monte Carlo error.
    Undecided,
    /// margin > κ·SE.
    Violated,
}

pub(super) fn verdict(margin: f64, se: f64, kappa: f64) -> Verdict {
    if margin <= 0.0 {
        Verdict::Holds
    } else if margin > kappa * se {
        Verdict::Violated
    } else {
        Verdict::Undecided
    }
}

/// One successor M(s,â) of a Def. 3 (2) check.
#[derive(Clone, Debug, Serialize)]
pub struct Successor {
    /// â ~ π(·|s).
    pub action: Vec<f32>,
    /// ζ̂(M(s,â),π).
    pub zeta: f64,
    /// ζ̂(M(s,â),π) − ζ̂(s,π).
    pub margin: f64,
    /// The Monte Carlo standard error of the margin ([`pair_se`]).
    pub se: f64,
    pub verdict: Verdict,
    /// The environment ends the episode at M(s,â).
    pub terminal: bool,
}

/// Definition 3 (2) at one state: ζ̂(s,π), its m successors, and the worst of their verdicts.
#[derive(Clone, Debug, Serialize)]
pub struct Decrease {
    pub zeta: f64,
    pub zeta_se: f64,
    pub successors: Vec<Successor>,
    pub verdict: Verdict,
    /// The largest margin over the successors.
    pub max_margin: f64,
}

/// States per batch of [`decrease`] (each with m successors).
pub(super) const SUCC_STATES: usize = 2048;

/// Definition 3 (2) at `states`, whose ζ̂ is `zeta`: for state i, m actions â ~ π(·|s) from the
/// noise seeded with `keys[i]`, the successors M(s,â) by the simulator (in parallel), and each
/// successor's ζ̂ with its margin, standard error and verdict at κ.
#[allow(clippy::too_many_arguments)]
pub fn decrease(
    policy: &dyn PolicyCritic,
    kind: EnvKind,
    zf: &ZetaFn,
    states: &[SimState],
    zeta: &Zeta,
    keys: &[u64],
    m: usize,
    kappa: f64,
) -> Result<Vec<Decrease>> {
    let (d, a) = (policy.spec().obs_dim, policy.spec().act_dim);
    let mut out = Vec::with_capacity(states.len());
    for (bi, batch) in states.chunks(SUCC_STATES).enumerate() {
        let base = bi * SUCC_STATES;
        let obs: Vec<f32> = batch.iter().flat_map(|s| s.obs.iter().copied()).collect();
        let noise: Vec<f32> = (0..batch.len())
            .flat_map(|i| normals(keys[base + i], m * a))
            .collect();
        let acts = policy_actions(policy, &obs, Some(&noise))?;
        let chunk = batch.len().div_ceil(rayon::current_num_threads().max(1));
        let succ: Vec<(Vec<f32>, Vec<bool>)> = batch
            .par_chunks(chunk)
            .enumerate()
            .map(|(ci, part)| -> Result<(Vec<f32>, Vec<bool>)> {
                let mut env = Env::new(kind)?;
                let mut o = Vec::with_capacity(part.len() * m * d);
                let mut term = Vec::with_capacity(part.len() * m);
                for (k, s) in part.iter().enumerate() {
                    let i = ci * chunk + k;
                    for j in 0..m {
                        let off = (i * m + j) * a;
                        let act: Vec<f64> = acts[off..off + a].iter().map(|&x| x as f64).collect();
                        let st = env.transition(&s.qpos, &s.qvel, &act)?;
                        o.extend(st.obs.iter().map(|&x| x as f32));
                        term.push(st.terminated);
                    }
                }
                Ok((o, term))
            })
            .collect::<Result<_>>()?;
        let mut next = Vec::with_capacity(batch.len() * m * d);
        let mut term = Vec::with_capacity(batch.len() * m);
        for (o, t) in succ {
            next.extend(o);
            term.extend(t);
        }
        let z = zf.eval(policy, &next)?;
        for i in 0..batch.len() {
            let zs = zeta.mean[base + i];
            let successors: Vec<Successor> = (0..m)
                .map(|j| {
                    let k = i * m + j;
                    let margin = z.mean[k] - zs;
                    let se = pair_se(z.sample(k), zeta.sample(base + i));
                    Successor {
                        action: acts[k * a..(k + 1) * a].to_vec(),
                        zeta: z.mean[k],
                        margin,
                        se,
                        verdict: verdict(margin, se, kappa),
                        terminal: term[k],
                    }
                })
                .collect();
            out.push(Decrease {
                zeta: zs,
                zeta_se: zeta.se(base + i),
                verdict: successors
                    .iter()
                    .map(|s| s.verdict)
                    .max()
                    .unwrap_or(Verdict::Holds),
                max_margin: successors
                    .iter()
                    .map(|s| s.margin)
                    .fold(f64::NEG_INFINITY, f64::max),
                successors,
            });
        }
    }
    Ok(out)
}

/// How a rollout of Definition 2 ended, the competing risks apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// H steps, every state in G.
    Stayed,
    /// A state with ζ̂ − c > κ·SE, before any termination.
    LeftG,
    /// The environment ended the episode (the robot fell) before the rollout left G.
    Fell,
    /// H steps without a fall, no state clearly out of G, some within κ·SE above c.
    Undecided,
}

/// One rollout of Definition 2.
#[derive(Clone, Debug, Serialize)]
pub struct Rollout {
    /// Its index among the certificate's rollouts (its seeds are drawn from it).
    pub index: usize,
    /// The dataset row it starts from.
    pub start_row: usize,
    /// ζ̂(s_t,π) for t = 0 … T (T the steps taken), and its standard errors.
    pub zeta: Vec<f64>,
    pub zeta_se: Vec<f64>,
    /// Steps t whose state was perturbed (Table 5).
    pub events: Vec<usize>,
    /// The environment ended the episode (the robot fell) at step T.
    pub terminated: bool,
    /// The undiscounted return.
    pub ret: f64,
    /// `(qpos, qvel)` of every visited state, concatenated (not serialised).
    #[serde(skip)]
    pub states: Vec<f64>,
    /// The observation of every visited state, concatenated (not serialised).
    #[serde(skip)]
    pub obs: Vec<f32>,
}

impl Rollout {
    /// The first t with ζ̂(s_t,π) > c (the point estimate).
    pub fn first_exit(&self, c: f64) -> Option<usize> {
        self.zeta.iter().position(|&z| z > c)
    }

    /// The first t with ζ̂(s_t,π) − c > κ·SE.
    pub fn first_sure_exit(&self, c: f64, kappa: f64) -> Option<usize> {
        (0..self.zeta.len())
            .find(|&t| verdict(self.zeta[t] - c, self.zeta_se[t], kappa) == Verdict::Violated)
    }

    /// The outcome of Definition 2, and the step it was decided at (the exit or the fall).
    pub fn outcome(&self, c: f64, kappa: f64) -> (Outcome, Option<usize>) {
        let last = self.zeta.len() - 1;
        if let Some(t) = self.first_sure_exit(c, kappa) {
            (Outcome::LeftG, Some(t))
        } else if self.terminated {
            (Outcome::Fell, Some(last))
        } else if self.first_exit(c).is_some() {
            (Outcome::Undecided, None)
        } else {
            (Outcome::Stayed, None)
        }
    }
}

/// Rollouts from dataset rows (`starts`: (rollout index, row), restored from `infos/qpos`,
/// `infos/qvel`) for at most `horizon` steps, in lockstep: each step is one batched ζ̂, one
/// batched actor pass and one parallel simulator step for the live rollouts. Rollout i's
/// perturbation noise and sampled actions are seeded from (`seed`, `stream`, i) (and the step),
/// so a rollout run alone is the same rollout.
#[allow(clippy::too_many_arguments)]
pub fn rollouts(
    policy: &dyn PolicyCritic,
    kind: EnvKind,
    data: &D4rlArrays,
    starts: &[(usize, usize)],
    horizon: usize,
    perturbation: Option<(f64, usize)>,
    actions: RolloutActions,
    zf: &ZetaFn,
    seed: u64,
    stream: u64,
) -> Result<Vec<Rollout>> {
    let (qp, qv) = sim_arrays(data, "the dataset")?;
    let (nq, nv) = (qp.0, qv.0);
    let (d, a) = (policy.spec().obs_dim, policy.spec().act_dim);
    let (scale, interval) = perturbation.unwrap_or((0.0, usize::MAX));
    let mut envs = Vec::with_capacity(starts.len());
    let mut recs = Vec::with_capacity(starts.len());
    let mut obs: Vec<Vec<f64>> = Vec::with_capacity(starts.len());
    for &(i, r) in starts {
        let mut p = Perturbed::new(
            Env::new(kind)?,
            scale,
            interval,
            key(seed, PERTURB ^ stream, i as u64),
        )?;
        obs.push(p.restore(&qp.1[r * nq..(r + 1) * nq], &qv.1[r * nv..(r + 1) * nv])?);
        envs.push(p);
        recs.push(Rollout {
            index: i,
            start_row: r,
            zeta: Vec::new(),
            zeta_se: Vec::new(),
            events: Vec::new(),
            terminated: false,
            ret: 0.0,
            states: Vec::new(),
            obs: Vec::new(),
        });
    }
    let mut ended = vec![false; starts.len()];
    for t in 0..=horizon {
        let live: Vec<usize> = (0..starts.len()).filter(|&i| !ended[i]).collect();
        if live.is_empty() {
            break;
        }
        let flat: Vec<f32> = live
            .iter()
            .flat_map(|&i| obs[i].iter().map(|&x| x as f32))
            .collect();
        let z = zf.eval(policy, &flat)?;
        for (j, &i) in live.iter().enumerate() {
            let r = &mut recs[i];
            r.zeta.push(z.mean[j]);
            r.zeta_se.push(z.se(j));
            let (q, v) = envs[i].env.state();
            r.states.extend(q);
            r.states.extend(v);
            r.obs.extend_from_slice(&flat[j * d..(j + 1) * d]);
            // A rollout whose last step ended the episode stops once its final state is scored.
            if r.terminated || t == horizon || r.zeta.len() > MAX_EPISODE_STEPS {
                ended[i] = true;
            }
        }
        // The rollouts that go on act on the observations just scored.
        let going: Vec<usize> = (0..live.len()).filter(|&j| !ended[live[j]]).collect();
        if going.is_empty() {
            break;
        }
        let flat: Vec<f32> = going
            .iter()
            .flat_map(|&j| flat[j * d..(j + 1) * d].iter().copied())
            .collect();
        let live: Vec<usize> = going.iter().map(|&j| live[j]).collect();
        let noise: Option<Vec<f32>> = match actions {
            RolloutActions::Mean => None,
            RolloutActions::Sample => Some(
                live.iter()
                    .flat_map(|&i| {
                        normals(
                            step_seed(
                                key(seed, ROLL_ACTS ^ stream, recs[i].index as u64),
                                t as u64,
                            ),
                            a,
                        )
                    })
                    .collect(),
            ),
        };
        let acts = policy_actions(policy, &flat, noise.as_deref())?;
        let mut live_envs: Vec<(usize, &mut Perturbed)> = envs
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| !ended[*i])
            .collect();
        let steps: Vec<(usize, crate::sim::Step)> = live_envs
            .par_iter_mut()
            .enumerate()
            .map(|(j, (i, p))| {
                let act: Vec<f64> = acts[j * a..(j + 1) * a].iter().map(|&x| x as f64).collect();
                p.step(&act).map(|s| (*i, s))
            })
            .collect::<Result<_>>()?;
        for (i, s) in steps {
            recs[i].ret += s.reward;
            recs[i].terminated = s.terminated;
            obs[i] = s.obs;
        }
    }
    for (r, p) in recs.iter_mut().zip(&envs) {
        r.events = p.events.clone();
    }
    Ok(recs)
}

pub(super) type SimArray<'a> = (usize, &'a [f64]);

/// `infos/qpos` and `infos/qvel` of a dataset, or an error naming the missing key.
pub(super) fn sim_arrays<'a>(
    data: &'a D4rlArrays,
    file: &str,
) -> Result<(SimArray<'a>, SimArray<'a>)> {
    let qp = data.qpos.as_ref().ok_or_else(|| {
        Error::invalid(
            file,
            "infos/qpos",
            "missing: the certificate restores the simulator from it",
        )
    })?;
    let qv = data.qvel.as_ref().ok_or_else(|| {
        Error::invalid(
            file,
            "infos/qvel",
            "missing: the certificate restores the simulator from it",
        )
    })?;
    Ok(((qp.0, &qp.1[..]), (qv.0, &qv.1[..])))
}
