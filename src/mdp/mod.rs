//! Finite MDPs, datasets and policies (the paper's Sec. 3 setting), and the empirical model of a
//! dataset ([`empirical`]).
//!
//! Conventions (stated once, used everywhere): values and operators carry no `(1−γ)` normalisation;
//! `T^π f(s,a) = r(s,a) + γ Σ_{s'} P(s'|s,a) Σ_{a'} π(a'|s') f(s',a')`.

pub mod empirical;
pub mod linear;

pub use empirical::{EmpiricalModel, LoggedSupport};

use crate::num::Scalar;
use serde::Serialize;

/// A finite MDP `(S, A, P, R, γ)` with a sparse transition table.
///
/// Deterministic MDPs (every `P(·|s,a)` a point mass, written `M(s,a)` in the paper) store one
/// successor per pair and no probabilities, so a 10⁶×4 table costs 16 MB.
#[derive(Clone, Debug)]
pub struct TabularMdp<S> {
    pub n_states: usize,
    pub n_actions: usize,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
    pub gamma: S,
    /// `None`: deterministic layout, `succ[s*m+a] = M(s,a)`. `Some(off)`: pair `k` owns
    /// `succ[off[k]..off[k+1]]` with probabilities `prob[off[k]..off[k+1]]` (all positive).
    offsets: Option<Vec<usize>>,
    succ: Vec<u32>,
    prob: Vec<S>,
    /// `r(s,a)`, row-major, when the fixture gives one.
    pub reward: Option<Vec<S>>,
}

impl<S: Scalar> TabularMdp<S> {
    /// A deterministic MDP from its successor table `next[s*m+a] = M(s,a)`.
    pub fn deterministic(
        state_names: Vec<String>,
        action_names: Vec<String>,
        gamma: S,
        next: Vec<u32>,
        reward: Option<Vec<S>>,
    ) -> Self {
        let (n, m) = (state_names.len(), action_names.len());
        assert_eq!(next.len(), n * m, "successor table has the wrong size");
        TabularMdp {
            n_states: n,
            n_actions: m,
            state_names,
            action_names,
            gamma,
            offsets: None,
            succ: next,
            prob: Vec::new(),
            reward,
        }
    }

    /// A stochastic MDP from per-pair successor lists `rows[s*m+a] = [(s', p)]` with `p > 0`.
    /// If every row has a single successor (its probability is 1, up to the f64 validation
    /// tolerance), the deterministic layout is used.
    pub fn stochastic(
        state_names: Vec<String>,
        action_names: Vec<String>,
        gamma: S,
        rows: Vec<Vec<(u32, S)>>,
        reward: Option<Vec<S>>,
    ) -> Self {
        let (n, m) = (state_names.len(), action_names.len());
        assert_eq!(rows.len(), n * m, "transition table has the wrong size");
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        let mut succ = Vec::new();
        let mut prob = Vec::new();
        offsets.push(0);
        for row in rows {
            for (t, p) in row {
                succ.push(t);
                prob.push(p);
            }
            offsets.push(succ.len());
        }
        Self::from_csr(
            state_names,
            action_names,
            gamma,
            offsets,
            succ,
            prob,
            reward,
        )
    }

    /// A stochastic MDP from its table in compressed rows: pair `k = s·m+a` owns
    /// `succ[offsets[k]..offsets[k+1]]` with probabilities `prob[…]` (all positive), as a reader
    /// that streams the pairs in order builds it, without a vector per pair. If every pair has a
    /// single successor, the deterministic layout is used.
    pub fn from_csr(
        state_names: Vec<String>,
        action_names: Vec<String>,
        gamma: S,
        offsets: Vec<usize>,
        succ: Vec<u32>,
        prob: Vec<S>,
        reward: Option<Vec<S>>,
    ) -> Self {
        let (n, m) = (state_names.len(), action_names.len());
        assert_eq!(offsets.len(), n * m + 1, "offset table has the wrong size");
        assert_eq!(
            succ.len(),
            prob.len(),
            "successors and probabilities differ in length"
        );
        if succ.len() == n * m && offsets.windows(2).all(|w| w[1] == w[0] + 1) {
            return Self::deterministic(state_names, action_names, gamma, succ, reward);
        }
        TabularMdp {
            n_states: n,
            n_actions: m,
            state_names,
            action_names,
            gamma,
            offsets: Some(offsets),
            succ,
            prob,
            reward,
        }
    }

    /// Whether every transition is a point mass (the hypothesis of Theorem 1).
    pub fn is_deterministic(&self) -> bool {
        self.offsets.is_none()
    }

    #[inline]
    pub fn sa(&self, s: usize, a: usize) -> usize {
        s * self.n_actions + a
    }

    /// The support of `P(·|s,a)`.
    #[inline]
    pub fn support(&self, s: usize, a: usize) -> &[u32] {
        let k = self.sa(s, a);
        match &self.offsets {
            None => &self.succ[k..k + 1],
            Some(off) => &self.succ[off[k]..off[k + 1]],
        }
    }

    /// `(s', P(s'|s,a))` for the support of `P(·|s,a)`.
    pub fn transitions(&self, s: usize, a: usize) -> Vec<(usize, S)> {
        let k = self.sa(s, a);
        match &self.offsets {
            None => vec![(self.succ[k] as usize, S::one())],
            Some(off) => (off[k]..off[k + 1])
                .map(|i| (self.succ[i] as usize, self.prob[i].clone()))
                .collect(),
        }
    }

    /// `M(s,a)` of a deterministic MDP.
    #[inline]
    pub fn next(&self, s: usize, a: usize) -> Option<usize> {
        match &self.offsets {
            None => Some(self.succ[self.sa(s, a)] as usize),
            Some(_) => None,
        }
    }

    /// `P(·|s,a)` of every pair, as [`Rows`].
    pub fn rows(&self) -> Rows<S> {
        let m = self.n_actions;
        (0..self.n_states * m)
            .map(|k| self.transitions(k / m, k % m))
            .collect()
    }

    /// Number of stored transitions (the size of the table the checks are linear in).
    pub fn n_transitions(&self) -> usize {
        self.succ.len()
    }

    /// The same MDP with its states renamed: state `s` becomes `perm[s]`.
    pub fn permute_states(&self, perm: &[usize]) -> Self {
        let (n, m) = (self.n_states, self.n_actions);
        let mut names = vec![String::new(); n];
        for s in 0..n {
            names[perm[s]] = self.state_names[s].clone();
        }
        let mut rows: Vec<Vec<(u32, S)>> = vec![Vec::new(); n * m];
        let mut reward = self.reward.as_ref().map(|_| vec![S::zero(); n * m]);
        for s in 0..n {
            for a in 0..m {
                let mut row: Vec<(u32, S)> = self
                    .transitions(s, a)
                    .into_iter()
                    .map(|(t, p)| (perm[t] as u32, p))
                    .collect();
                row.sort_by_key(|x| x.0);
                rows[perm[s] * m + a] = row;
                if let (Some(r), Some(old)) = (reward.as_mut(), self.reward.as_ref()) {
                    r[perm[s] * m + a] = old[s * m + a].clone();
                }
            }
        }
        Self::stochastic(
            names,
            self.action_names.clone(),
            self.gamma.clone(),
            rows,
            reward,
        )
    }
}

/// A transition kernel per pair (pair-major): `rows[s·m+a] = [(s', p)]`. A row may sum to less
/// than 1: the empirical `P̂` is the zero measure at a pair without data.
pub type Rows<S> = Vec<Vec<(usize, S)>>;

/// One dataset tuple `(s, a, r, s')`.
#[derive(Clone, Debug, Serialize)]
pub struct Sample<S: Scalar> {
    pub s: usize,
    pub a: usize,
    #[serde(serialize_with = "crate::num::ser")]
    pub r: S,
    pub next: usize,
}

/// What "s ∈ D" means (the paper does not say): the states occurring as first components of
/// dataset tuples, or those and the successors `s'` as well.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DatasetStates {
    #[default]
    First,
    FirstAndNext,
}

impl DatasetStates {
    pub fn parse(s: &str) -> Option<DatasetStates> {
        match s {
            "first" => Some(DatasetStates::First),
            "first_and_next" | "first-and-next" | "all" => Some(DatasetStates::FirstAndNext),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            DatasetStates::First => "first",
            DatasetStates::FirstAndNext => "first_and_next",
        }
    }
}

/// The set of states "in D" under a reading, sorted, without duplicates.
pub fn dataset_states<S: Scalar>(
    n_states: usize,
    data: &[Sample<S>],
    reading: DatasetStates,
) -> Vec<usize> {
    let mut mark = vec![false; n_states];
    for x in data {
        mark[x.s] = true;
        if reading == DatasetStates::FirstAndNext {
            mark[x.next] = true;
        }
    }
    (0..n_states).filter(|&s| mark[s]).collect()
}

/// A stochastic policy `π(a|s)`, dense and row-major.
#[derive(Clone, Debug)]
pub struct Policy<S> {
    pub n_actions: usize,
    pub probs: Vec<S>,
}

impl<S: Scalar> Policy<S> {
    #[inline]
    pub fn prob(&self, s: usize, a: usize) -> &S {
        &self.probs[s * self.n_actions + a]
    }
    /// `a ∈ supp π(·|s)` (the paper's "â ∈ π").
    #[inline]
    pub fn in_support(&self, s: usize, a: usize) -> bool {
        *self.prob(s, a) > S::zero()
    }
    pub fn support(&self, s: usize) -> impl Iterator<Item = usize> + '_ {
        (0..self.n_actions).filter(move |&a| self.in_support(s, a))
    }
    /// The deterministic policy choosing `actions[s]`.
    pub fn deterministic(n_actions: usize, actions: &[usize]) -> Self {
        let mut probs = vec![S::zero(); actions.len() * n_actions];
        for (s, &a) in actions.iter().enumerate() {
            probs[s * n_actions + a] = S::one();
        }
        Policy { n_actions, probs }
    }
}

/// Where ζ(s,a) came from.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ZetaSource {
    /// Given as a table in the fixture.
    Explicit,
    /// The exact Bellman gap `|(T f − T̂ f)(s,a)|` of Eq. 4.
    BellmanGap {
        backup: String,
        reward: String,
        unvisited: String,
    },
    /// PEVI's elliptical bonus `β·sqrt(φᵀΛ⁻¹φ)`, `Λ = λI + Σ_D φφᵀ`, on a linear MDP (f64).
    Elliptical { beta: f64, lambda: f64 },
}

/// Everything a check needs: the MDP, D, π, ζ and the threshold `c`.
#[derive(Clone, Debug)]
pub struct Instance<S: Scalar> {
    pub name: String,
    pub description: String,
    pub mdp: TabularMdp<S>,
    pub dataset: Vec<Sample<S>>,
    pub policy: Policy<S>,
    /// ζ(s,a), row-major.
    pub zeta: Vec<S>,
    pub zeta_source: ZetaSource,
    pub threshold: Option<S>,
    pub horizon: Option<usize>,
    pub dataset_states: DatasetStates,
    /// The linear structure (features, and μ, θ where given) of a linear MDP.
    pub linear: Option<linear::LinearMdp<S>>,
}

impl<S: Scalar> Instance<S> {
    /// `ζ(s,π) = Σ_a π(a|s) ζ(s,a)` for every state (Definition 1's `ζ_f(s,π)`).
    pub fn zeta_pi(&self) -> Vec<S> {
        zeta_pi(&self.policy, &self.zeta, self.mdp.n_states)
    }

    /// The same instance in `f64` (every number rounded to the nearest double).
    pub fn to_f64(&self) -> Instance<f64> {
        let f = |x: &S| x.as_f64();
        let (n, m) = (self.mdp.n_states, self.mdp.n_actions);
        let rows: Vec<Vec<(u32, f64)>> = (0..n * m)
            .map(|k| {
                self.mdp
                    .transitions(k / m, k % m)
                    .iter()
                    .map(|(t, p)| (*t as u32, f(p)))
                    .collect()
            })
            .collect();
        let mdp = TabularMdp::stochastic(
            self.mdp.state_names.clone(),
            self.mdp.action_names.clone(),
            f(&self.mdp.gamma),
            rows,
            self.mdp.reward.as_ref().map(|r| r.iter().map(f).collect()),
        );
        let fv = |v: &[S]| v.iter().map(f).collect::<Vec<f64>>();
        Instance {
            name: self.name.clone(),
            description: self.description.clone(),
            mdp,
            dataset: self
                .dataset
                .iter()
                .map(|x| Sample {
                    s: x.s,
                    a: x.a,
                    r: f(&x.r),
                    next: x.next,
                })
                .collect(),
            policy: Policy {
                n_actions: m,
                probs: fv(&self.policy.probs),
            },
            zeta: fv(&self.zeta),
            zeta_source: self.zeta_source.clone(),
            threshold: self.threshold.as_ref().map(f),
            horizon: self.horizon,
            dataset_states: self.dataset_states,
            linear: self.linear.as_ref().map(|l| linear::LinearMdp {
                n_states: l.n_states,
                n_actions: l.n_actions,
                dim: l.dim,
                phi: fv(&l.phi),
                mu: l.mu.as_deref().map(fv),
                theta: l.theta.as_deref().map(fv),
            }),
        }
    }

    /// The same instance with states renamed by `perm` (for invariance properties).
    pub fn permute_states(&self, perm: &[usize]) -> Self {
        let (n, m) = (self.mdp.n_states, self.mdp.n_actions);
        let mut probs = vec![S::zero(); n * m];
        let mut zeta = vec![S::zero(); n * m];
        for s in 0..n {
            for a in 0..m {
                probs[perm[s] * m + a] = self.policy.probs[s * m + a].clone();
                zeta[perm[s] * m + a] = self.zeta[s * m + a].clone();
            }
        }
        Instance {
            name: self.name.clone(),
            description: self.description.clone(),
            mdp: self.mdp.permute_states(perm),
            dataset: self
                .dataset
                .iter()
                .map(|x| Sample {
                    s: perm[x.s],
                    a: x.a,
                    r: x.r.clone(),
                    next: perm[x.next],
                })
                .collect(),
            policy: Policy {
                n_actions: m,
                probs,
            },
            zeta,
            zeta_source: self.zeta_source.clone(),
            threshold: self.threshold.clone(),
            horizon: self.horizon,
            dataset_states: self.dataset_states,
            linear: self.linear.as_ref().map(|l| {
                let d = l.dim;
                let mut phi = vec![S::zero(); l.phi.len()];
                for s in 0..n {
                    for a in 0..m {
                        let (from, to) = ((s * m + a) * d, (perm[s] * m + a) * d);
                        phi[to..to + d].clone_from_slice(&l.phi[from..from + d]);
                    }
                }
                let mu = l.mu.as_ref().map(|mu| {
                    let mut out = vec![S::zero(); mu.len()];
                    for s in 0..n {
                        out[perm[s] * d..(perm[s] + 1) * d]
                            .clone_from_slice(&mu[s * d..(s + 1) * d]);
                    }
                    out
                });
                linear::LinearMdp {
                    n_states: n,
                    n_actions: m,
                    dim: d,
                    phi,
                    mu,
                    theta: l.theta.clone(),
                }
            }),
        }
    }
}

/// `ζ(s,π) = Σ_a π(a|s) ζ(s,a)`.
pub fn zeta_pi<S: Scalar>(policy: &Policy<S>, zeta: &[S], n_states: usize) -> Vec<S> {
    let m = policy.n_actions;
    if m == 0 {
        return vec![S::zero(); n_states];
    }
    let (probs, zeta) = (&policy.probs[..n_states * m], &zeta[..n_states * m]);
    // Row slices instead of `s * m + a` indexing: no bounds checks in the inner loop.
    probs
        .chunks_exact(m)
        .zip(zeta.chunks_exact(m))
        .map(|(pr, ze)| {
            let mut acc = S::zero();
            for (p, z) in pr.iter().zip(ze) {
                if S::EXACT {
                    // Rationals: skip the zero terms (a product and a sum of big integers each).
                    if *p > S::zero() {
                        acc += &(p.clone() * z.clone());
                    }
                } else {
                    // f64: the same sum without a branch the random supports would mispredict
                    // (`acc` is never -0, so adding +0 for an action outside the support is exact).
                    let term = std::hint::select_unpredictable(
                        *p > S::zero(),
                        p.clone() * z.clone(),
                        S::zero(),
                    );
                    acc += &term;
                }
            }
            acc
        })
        .collect()
}
