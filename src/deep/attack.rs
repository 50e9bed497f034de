//! [features `sim`, `deep`] RORL's observation attacks (App. B.1): `random`, `action_diff` and
//! `min_Q` within the box |δ_d| ≤ ε·σ_d, used by the evaluation episodes and `luc bench attack`.

use super::agent::jeffrey;
use super::policy::PolicyCritic;
use crate::error::{Error, Result};
use serde::Serialize;
use tch::{Kind, Tensor};

/// RORL's observation attacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Attack {
    #[serde(rename = "random")]
    Random,
    #[serde(rename = "action_diff")]
    ActionDiff,
    #[serde(rename = "min_Q")]
    MinQ,
}

impl Attack {
    /// RORL's name of the attack.
    pub fn name(self) -> &'static str {
        match self {
            Attack::Random => "random",
            Attack::ActionDiff => "action_diff",
            Attack::MinQ => "min_Q",
        }
    }
}

/// The budgets ε of `luc bench attack` unless told otherwise (0: no attack).
pub const BUDGETS: [f64; 5] = [0.0, 0.05, 0.1, 0.15, 0.2];

/// Random candidates per state of the zero-order attacks (RORL's 50).
pub const CANDIDATES: i64 = 50;

/// The observations the actor sees under `attack` at budget ε, for true observations `obs`
/// `[B, D]`; row i's draws come from libtorch's generator seeded with `seeds[i]`, so a row's
/// attack does not depend on which other rows are in the batch (episodes that end early do not
/// shift the others' noise). No gradient.
pub fn attacked(
    policy: &dyn PolicyCritic,
    obs: &Tensor,
    attack: Attack,
    eps: f64,
    seeds: &[u64],
) -> Result<Tensor> {
    let Some(sigma) = policy.obs_std() else {
        return Err(Error::Usage(
            "the attack's budget is ε·σ with σ the dataset's observation std, which a policy \
             without observation normalisation (a checkpoint trained with norm_input = false, a \
             luc-policy-critic/1 file without obs_norm) does not store"
                .into(),
        ));
    };
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(Error::Usage(format!("--eps {eps}: must be finite and ≥ 0")));
    }
    let (b, d) = (obs.size()[0], obs.size()[1]);
    if seeds.len() as i64 != b {
        return Err(Error::Usage(format!(
            "attack: {} seeds for {b} observations",
            seeds.len()
        )));
    }
    tch::no_grad(|| -> Result<Tensor> {
        let box_noise = |n: i64| {
            let rows: Vec<Tensor> = seeds
                .iter()
                .map(|&sd| {
                    tch::manual_seed(sd as i64);
                    Tensor::rand([1, n, d], (Kind::Float, obs.device()))
                })
                .collect();
            (Tensor::cat(&rows, 0) * 2.0 - 1.0) * eps * &sigma
        };
        match attack {
            Attack::Random => Ok(obs + box_noise(1).view([b, d])),
            Attack::ActionDiff => {
                let n = CANDIDATES;
                let cand = obs.unsqueeze(1) + box_noise(n);
                let (m0, l0) = policy.pi_params(obs)?;
                let (m, l) = policy.pi_params(&cand.view([b * n, d]))?;
                let a = m.size()[1];
                let div = jeffrey(
                    &m0.unsqueeze(1),
                    &l0.unsqueeze(1),
                    &m.view([b, n, a]),
                    &l.view([b, n, a]),
                );
                Ok(gather_rows(&cand, &div.argmax(1, false)))
            }
            Attack::MinQ => {
                let n = CANDIDATES + 1;
                let noise = box_noise(CANDIDATES);
                let zero = Tensor::zeros([b, 1, d], (Kind::Float, obs.device()));
                let cand = obs.unsqueeze(1) + Tensor::cat(&[zero, noise], 1);
                let act = policy.act(&cand.view([b * n, d]))?;
                let truth = obs
                    .unsqueeze(1)
                    .expand([b, n, d], false)
                    .reshape([b * n, d]);
                let q = policy.q_all(&truth, &act)?.mean_dim(0, false, Kind::Float);
                Ok(gather_rows(&cand, &q.view([b, n]).argmin(1, false)))
            }
        }
    })
}

/// `cand[i, idx[i], :]` for each i: `[B, n, D]`, `[B]` → `[B, D]`.
fn gather_rows(cand: &Tensor, idx: &Tensor) -> Tensor {
    let (b, d) = (cand.size()[0], cand.size()[2]);
    cand.gather(1, &idx.view([b, 1, 1]).expand([b, 1, d], false), false)
        .view([b, d])
}
