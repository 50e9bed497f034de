//! Uncertainty quantifiers ζ(s,a).
//!
//! Here: an explicit table, or the exact Bellman gap of Eq. 4,
//! `ζ_f(s,a) = |(T f − T̂ f)(s,a)|`, computed from the true `P`, the empirical `P̂` of the dataset and
//! a given value function `f`. With the default `reward: "known"` the two operators share `r`, so
//! `ζ_f(s,a) = γ |Σ_{s'} (P − P̂)(s'|s,a) V_f(s')|`, exactly Eq. 24 of the paper's Lemma 1 proof.

pub mod ensemble;

use crate::mdp::{EmpiricalModel, Policy, Sample, TabularMdp, ZetaSource};
use crate::num::Scalar;

/// How the next-state value `V_f(s')` in the backup is formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backup {
    /// `V_f(s') = f(s',π) = Σ_{a'} π(a'|s') f(s',a')` (the operator `T^π`).
    Policy,
    /// `V_f(s') = max_{a'} f(s',a')` (the operator `T^Π` with Π all policies, Eq. 1).
    Max,
}

/// Which reward the empirical operator uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RewardModel {
    /// `T` and `T̂` share the true reward (Eq. 24).
    Known,
    /// `T̂` uses the mean dataset reward `r̂(s,a)`; `T` the fixture's `reward`.
    Empirical,
}

/// ζ at pairs with no data, where `P̂(·|s,a)` is undefined.
#[derive(Clone, Debug, PartialEq)]
pub enum Unvisited<S> {
    /// `P̂(·|s,a) = 0` and `r̂ = 0`: the empirical operator sums over no samples.
    ZeroModel,
    /// A given value.
    Value(S),
}

/// The specification of Eq. 4 for a fixture.
#[derive(Clone, Debug)]
pub struct BellmanGap<S> {
    /// `f(s,a)`, row-major.
    pub f: Vec<S>,
    pub backup: Backup,
    pub reward: RewardModel,
    pub unvisited: Unvisited<S>,
}

impl<S: Scalar> BellmanGap<S> {
    pub fn source(&self) -> ZetaSource {
        ZetaSource::BellmanGap {
            backup: match self.backup {
                Backup::Policy => "policy".into(),
                Backup::Max => "max".into(),
            },
            reward: match self.reward {
                RewardModel::Known => "known".into(),
                RewardModel::Empirical => "empirical".into(),
            },
            unvisited: match &self.unvisited {
                Unvisited::ZeroModel => "zero_model".into(),
                Unvisited::Value(v) => v.show(),
            },
        }
    }
}

/// `V_f(s)` for every state.
pub fn state_values<S: Scalar>(f: &[S], policy: &Policy<S>, n: usize, backup: Backup) -> Vec<S> {
    let m = policy.n_actions;
    (0..n)
        .map(|s| match backup {
            Backup::Policy => {
                let mut acc = S::zero();
                for a in 0..m {
                    acc += &(policy.prob(s, a).clone() * f[s * m + a].clone());
                }
                acc
            }
            Backup::Max => {
                let mut best = f[s * m].clone();
                for a in 1..m {
                    best = S::max_of(best, f[s * m + a].clone());
                }
                best
            }
        })
        .collect()
}

/// The exact Bellman gap `|(T f − T̂ f)(s,a)|` of Eq. 4 for every pair, row-major.
pub fn bellman_gap<S: Scalar>(
    mdp: &TabularMdp<S>,
    data: &[Sample<S>],
    policy: &Policy<S>,
    spec: &BellmanGap<S>,
) -> Vec<S> {
    let (n, m) = (mdp.n_states, mdp.n_actions);
    let v = state_values(&spec.f, policy, n, spec.backup);
    let model = EmpiricalModel::new(n, m, data);
    let mut out = Vec::with_capacity(n * m);
    for s in 0..n {
        for a in 0..m {
            let k = s * m + a;
            let mut true_next = S::zero();
            for (t, p) in mdp.transitions(s, a) {
                true_next += &(p * v[t].clone());
            }
            let r = match (&spec.reward, &mdp.reward) {
                (RewardModel::Empirical, Some(r)) => r[k].clone(),
                _ => S::zero(),
            };
            let tf = r + mdp.gamma.clone() * true_next;
            let z = if model.count[k] == 0 {
                match &spec.unvisited {
                    Unvisited::ZeroModel => tf.abs(),
                    Unvisited::Value(z) => z.clone(),
                }
            } else {
                // Summed in the order the successors occur in D.
                let mut emp_next = S::zero();
                for (t, c) in model.next_in_data_order(k) {
                    emp_next += &(S::from_u64(c) * v[t].clone());
                }
                let emp_next = emp_next / S::from_u64(model.count[k]);
                let r_hat = match spec.reward {
                    RewardModel::Empirical => model.reward[k].clone(),
                    RewardModel::Known => S::zero(),
                };
                (tf - (r_hat + mdp.gamma.clone() * emp_next)).abs()
            };
            out.push(z);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::q_str as q;

    #[test]
    fn gap_is_zero_on_exactly_observed_deterministic_pairs() {
        // s0 --a0--> s1, s1 --a0--> s1; only (s0,a0) observed.
        let mdp = TabularMdp::deterministic(
            vec!["s0".into(), "s1".into()],
            vec!["a0".into()],
            q("1/2"),
            vec![1, 1],
            None,
        );
        let data = vec![Sample {
            s: 0,
            a: 0,
            r: q("0"),
            next: 1,
        }];
        let pol = Policy::deterministic(1, &[0, 0]);
        let spec = BellmanGap {
            f: vec![q("1"), q("3")],
            backup: Backup::Policy,
            reward: RewardModel::Known,
            unvisited: Unvisited::ZeroModel,
        };
        let z = bellman_gap(&mdp, &data, &pol, &spec);
        assert_eq!(z[0], q("0"));
        // Unvisited (s1,a0): |T f| = γ·V(s1) = 3/2.
        assert_eq!(z[1], q("3/2"));
    }

    #[test]
    fn gap_of_a_stochastic_pair_is_the_model_error() {
        // P(·|s0,a0) = (1/2, 1/2) over {s0, s1}; data saw s1 twice.
        let mdp = TabularMdp::stochastic(
            vec!["s0".into(), "s1".into()],
            vec!["a0".into()],
            q("1/2"),
            vec![vec![(0, q("1/2")), (1, q("1/2"))], vec![(1, q("1"))]],
            None,
        );
        let data = vec![
            Sample {
                s: 0,
                a: 0,
                r: q("0"),
                next: 1,
            },
            Sample {
                s: 0,
                a: 0,
                r: q("0"),
                next: 1,
            },
        ];
        let pol = Policy::deterministic(1, &[0, 0]);
        let spec = BellmanGap {
            f: vec![q("2"), q("4")],
            backup: Backup::Max,
            reward: RewardModel::Known,
            unvisited: Unvisited::ZeroModel,
        };
        let z = bellman_gap(&mdp, &data, &pol, &spec);
        // γ |(1/2·2 + 1/2·4) − 4| = 1/2 · 1 = 1/2.
        assert_eq!(z[0], q("1/2"));
    }
}
