//! Generators of small random instances, brute-force reference computations, and the
//! counterexample search used by the property suites.
//!
//! Every generated instance is a valid `luc-mdp/1` instance: probabilities (of P and of π) are
//! small rationals that sum to exactly 1, every dataset tuple's successor lies in the support of
//! `P(·|s,a)`, ζ and the threshold come from `{0, 1/4, 1/2, 3/4, 1}` (so ties are frequent), and γ
//! comes from `{0, 1/2, 9/10}`.
//!
//! Shrinking: the raw tables are drawn at the maximal size of the [`Shape`] and indexed with the
//! maximal stride, and every state index is reduced modulo `|S|`, so the number of states and
//! actions shrinks independently of the tables, and every entry shrinks towards state 0, action 0,
//! ζ = 0, γ = 0, π(a₀|s) = 1, a deterministic MDP and the `first` reading.

#![allow(dead_code)]

use luc::certificate::ClaimId;
use luc::mdp::{DatasetStates, Instance, Policy, Sample, TabularMdp, ZetaSource};
use luc::num::Rational;
use num_bigint::BigInt;
use num_traits::{One, Zero};
use proptest::prelude::*;
use proptest::test_runner::{
    Config, FileFailurePersistence, RngAlgorithm, TestCaseError, TestError, TestRng, TestRunner,
};
use std::cell::Cell;
use std::fmt;

// ---------------------------------------------------------------------------------------------
// Configuration

/// The proptest configuration of a suite: `default_cases` cases unless `PROPTEST_CASES` says
/// otherwise, failures persisted to `file` (a path under `properties/regressions/`, relative to
/// the package root, which is where `cargo test` runs).
pub fn config(file: &'static str, default_cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default_cases);
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(file))),
        ..Config::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Numbers

/// `p/q` as an exact rational.
pub fn q(p: i64, d: i64) -> Rational {
    Rational::new(BigInt::from(p), BigInt::from(d))
}

pub fn int(p: i64) -> Rational {
    Rational::from_integer(BigInt::from(p))
}

/// The values ζ and the threshold `c` are drawn from (many ties).
pub const ZVALS: [(i64, i64); 5] = [(0, 1), (1, 4), (1, 2), (3, 4), (1, 1)];
/// The ζ values of [`Shape::tied`].
pub const TIED: [(i64, i64); 2] = [(0, 1), (1, 2)];
/// The discount factors drawn.
pub const GAMMAS: [(i64, i64); 3] = [(0, 1), (1, 2), (9, 10)];
/// The rewards drawn (when the shape asks for a reward table).
pub const REWARDS: [i64; 4] = [0, 1, 2, -1];

// ---------------------------------------------------------------------------------------------
// Shapes

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dynamics {
    Deterministic,
    Stochastic,
    Either,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    First,
    FirstAndNext,
    Either,
}

/// The size and kind of the instances a strategy draws.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// Inclusive range of `|S|`.
    pub states: (usize, usize),
    /// Inclusive range of `|A|`.
    pub actions: (usize, usize),
    /// Largest support of `P(·|s,a)` in a stochastic MDP (1–3).
    pub max_support: usize,
    pub dynamics: Dynamics,
    /// Whether the MDP carries a reward table (needed for π* in Prop. 1).
    pub reward: bool,
    /// Inclusive range of `|D|` (tuples).
    pub data: (usize, usize),
    pub reading: Reading,
    /// `Instance::horizon` (Lemma 2, Prop. 3).
    pub horizon: usize,
    /// The values ζ(s,a) is drawn from (the threshold is always drawn from [`ZVALS`]).
    pub zvals: &'static [(i64, i64)],
}

impl Shape {
    /// 2–10 states, 1–4 actions, supports of 1–3 states, deterministic or stochastic.
    pub const fn general() -> Shape {
        Shape {
            states: (2, 10),
            actions: (1, 4),
            max_support: 3,
            dynamics: Dynamics::Either,
            reward: false,
            data: (1, 8),
            reading: Reading::Either,
            horizon: 4,
            zvals: &ZVALS,
        }
    }
    /// 2–6 states, 1–3 actions, supports of 1–2 states: small enough to enumerate every
    /// trajectory of length `≤ |S|`.
    pub const fn small() -> Shape {
        Shape {
            states: (2, 6),
            actions: (1, 3),
            max_support: 2,
            data: (1, 6),
            ..Shape::general()
        }
    }
    /// 2–4 states, 1–3 actions: small enough to enumerate every deterministic policy.
    pub const fn tiny() -> Shape {
        Shape {
            states: (2, 4),
            actions: (1, 3),
            max_support: 2,
            data: (1, 4),
            ..Shape::general()
        }
    }
    pub const fn deterministic(self) -> Shape {
        Shape {
            dynamics: Dynamics::Deterministic,
            ..self
        }
    }
    pub const fn stochastic(self) -> Shape {
        Shape {
            dynamics: Dynamics::Stochastic,
            ..self
        }
    }
    pub const fn with_reward(self) -> Shape {
        Shape {
            reward: true,
            ..self
        }
    }
    /// ζ drawn from `{0, 1/2}` only: more ties, so Def. 3 (2) and the hypotheses of Thm. 1 hold
    /// far more often.
    pub const fn tied(self) -> Shape {
        Shape {
            zvals: &TIED,
            ..self
        }
    }
    pub const fn horizon(self, h: usize) -> Shape {
        Shape { horizon: h, ..self }
    }
}

// ---------------------------------------------------------------------------------------------
// Generated cases

/// A generated instance. `Debug` prints it as a compact `luc-mdp/1` fixture, so a failing case
/// can be pasted into a file and run with `luc check`.
#[derive(Clone)]
pub struct Case(pub Instance<Rational>);

impl fmt::Debug for Case {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = luc::fixture::to_json(&self.0);
        write!(f, "{}", serde_json::to_string(&v).unwrap_or_default())
    }
}

/// A generated instance and a permutation of its states.
#[derive(Clone, Debug)]
pub struct Permuted {
    pub case: Case,
    pub perm: Vec<usize>,
}

#[derive(Clone, Debug)]
struct Raw {
    n: usize,
    m: usize,
    stochastic: bool,
    gamma: usize,
    /// Per pair (stride `max_actions`): raw successors `(state, weight 1..=3)`.
    succ: Vec<Vec<(usize, u32)>>,
    zeta: Vec<usize>,
    /// Per pair: the weight `0..=2` of the action in π (rows normalised; all-zero rows play a₀).
    pol: Vec<u32>,
    /// Raw `(s, a, pick)`: the tuple `(s mod n, a mod m, r(s,a), supp[pick mod |supp|])`.
    data: Vec<(usize, usize, usize)>,
    threshold: usize,
    reward: Vec<usize>,
    first_and_next: bool,
}

/// Random instances of the given shape.
pub fn instances(shape: Shape) -> impl Strategy<Value = Case> {
    let (max_n, max_m) = (shape.states.1, shape.actions.1);
    let pairs = max_n * max_m;
    let stochastic = match shape.dynamics {
        Dynamics::Deterministic => Just(false).boxed(),
        Dynamics::Stochastic => Just(true).boxed(),
        Dynamics::Either => any::<bool>().boxed(),
    };
    let reading = match shape.reading {
        Reading::First => Just(false).boxed(),
        Reading::FirstAndNext => Just(true).boxed(),
        Reading::Either => any::<bool>().boxed(),
    };
    let succ = prop::collection::vec(
        prop::collection::vec((0..max_n, 1u32..=3), 1..=shape.max_support.max(1)),
        pairs,
    );
    let data = prop::collection::vec((0..max_n, 0..max_m, 0..3usize), shape.data.0..=shape.data.1);
    (
        (
            shape.states.0..=max_n,
            shape.actions.0..=max_m,
            stochastic,
            0..GAMMAS.len(),
        ),
        succ,
        prop::collection::vec(0..shape.zvals.len(), pairs),
        prop::collection::vec(0u32..=2, pairs),
        data,
        0..ZVALS.len(),
        prop::collection::vec(0..REWARDS.len(), pairs),
        reading,
    )
        .prop_map(
            move |((n, m, stochastic, gamma), succ, zeta, pol, data, threshold, reward, fan)| {
                Case(build(
                    shape,
                    Raw {
                        n,
                        m,
                        stochastic,
                        gamma,
                        succ,
                        zeta,
                        pol,
                        data,
                        threshold,
                        reward,
                        first_and_next: fan,
                    },
                ))
            },
        )
}

/// Half from `shape`, half from `shape.tied()` (so Def. 3 and the hypotheses of Thm. 1 hold
/// often enough to exercise the implications).
pub fn mixed(shape: Shape) -> BoxedStrategy<Case> {
    prop_oneof![instances(shape), instances(shape.tied())].boxed()
}

/// Random instances with a random permutation of their states.
pub fn permuted(shape: Shape) -> impl Strategy<Value = Permuted> {
    mixed(shape).prop_flat_map(|case| {
        let n = case.0.mdp.n_states;
        (
            Just(case),
            Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
        )
            .prop_map(|(case, perm)| Permuted { case, perm })
    })
}

fn build(shape: Shape, raw: Raw) -> Instance<Rational> {
    let (n, m) = (raw.n, raw.m);
    let stride = shape.actions.1;
    let k = |s: usize, a: usize| s * stride + a;
    let mut rows: Vec<Vec<(u32, Rational)>> = Vec::with_capacity(n * m);
    for s in 0..n {
        for a in 0..m {
            let list = &raw.succ[k(s, a)];
            if !raw.stochastic {
                rows.push(vec![((list[0].0 % n) as u32, Rational::one())]);
                continue;
            }
            let mut merged: Vec<(u32, u32)> = Vec::new();
            for &(t, w) in list {
                let t = (t % n) as u32;
                match merged.iter_mut().find(|e| e.0 == t) {
                    Some(e) => e.1 += w,
                    None => merged.push((t, w)),
                }
            }
            merged.sort_by_key(|e| e.0);
            let total: u32 = merged.iter().map(|e| e.1).sum();
            rows.push(
                merged
                    .into_iter()
                    .map(|(t, w)| (t, q(w as i64, total as i64)))
                    .collect(),
            );
        }
    }
    let reward: Option<Vec<Rational>> = shape.reward.then(|| {
        (0..n)
            .flat_map(|s| (0..m).map(move |a| (s, a)))
            .map(|(s, a)| int(REWARDS[raw.reward[k(s, a)]]))
            .collect()
    });
    let (zg, gd) = GAMMAS[raw.gamma];
    let mdp = TabularMdp::stochastic(
        (0..n).map(|i| format!("s{i}")).collect(),
        (0..m).map(|i| format!("a{i}")).collect(),
        q(zg, gd),
        rows,
        reward.clone(),
    );
    let mut probs = Vec::with_capacity(n * m);
    for s in 0..n {
        let mut w: Vec<u32> = (0..m).map(|a| raw.pol[k(s, a)]).collect();
        if w.iter().all(|&x| x == 0) {
            w[0] = 1;
        }
        let total: u32 = w.iter().sum();
        probs.extend(w.into_iter().map(|x| q(x as i64, total as i64)));
    }
    let zeta: Vec<Rational> = (0..n)
        .flat_map(|s| (0..m).map(move |a| (s, a)))
        .map(|(s, a)| {
            let (p, d) = shape.zvals[raw.zeta[k(s, a)]];
            q(p, d)
        })
        .collect();
    let dataset = raw
        .data
        .iter()
        .map(|&(s, a, pick)| {
            let (s, a) = (s % n, a % m);
            let supp = mdp.support(s, a);
            let next = supp[pick % supp.len()] as usize;
            let r = reward
                .as_ref()
                .map(|r| r[s * m + a].clone())
                .unwrap_or_else(Rational::zero);
            Sample { s, a, r, next }
        })
        .collect();
    let (tp, td) = ZVALS[raw.threshold];
    Instance {
        name: "generated".into(),
        description: String::new(),
        mdp,
        dataset,
        policy: Policy {
            n_actions: m,
            probs,
        },
        zeta,
        zeta_source: ZetaSource::Explicit,
        threshold: Some(q(tp, td)),
        horizon: Some(shape.horizon),
        dataset_states: if raw.first_and_next {
            DatasetStates::FirstAndNext
        } else {
            DatasetStates::First
        },
        linear: None,
    }
}

/// The same instance in `f64` (every number rounded to the nearest double).
pub fn to_f64(inst: &Instance<Rational>) -> Instance<f64> {
    inst.to_f64()
}

// ---------------------------------------------------------------------------------------------
// Brute-force reference computations (independent of `luc::theory`)

/// The threshold `c` of a generated instance.
pub fn threshold(inst: &Instance<Rational>) -> Rational {
    inst.threshold
        .clone()
        .expect("generated instances carry a threshold")
}

/// `ζ(s,π) = Σ_a π(a|s) ζ(s,a)`, computed directly.
pub fn naive_zeta_pi(inst: &Instance<Rational>) -> Vec<Rational> {
    let m = inst.mdp.n_actions;
    (0..inst.mdp.n_states)
        .map(|s| {
            (0..m).fold(Rational::zero(), |acc, a| {
                acc + &inst.policy.probs[s * m + a] * &inst.zeta[s * m + a]
            })
        })
        .collect()
}

/// Definition 1 membership, computed directly: `s ∈ G ⟺ ζ(s,π) ≤ c`.
pub fn naive_in_g(inst: &Instance<Rational>) -> Vec<bool> {
    let c = threshold(inst);
    naive_zeta_pi(inst).iter().map(|z| *z <= c).collect()
}

/// "s ∈ D" under the instance's reading, computed directly from the tuples.
pub fn naive_in_d(inst: &Instance<Rational>) -> Vec<bool> {
    let mut d = vec![false; inst.mdp.n_states];
    for x in &inst.dataset {
        d[x.s] = true;
        if inst.dataset_states == DatasetStates::FirstAndNext {
            d[x.next] = true;
        }
    }
    d
}

pub fn mask_to_list(mask: &[bool]) -> Vec<usize> {
    (0..mask.len()).filter(|&s| mask[s]).collect()
}

/// The one-step moves `(a, s')` out of `s`: `π(a|s) > 0` and `P(s'|s,a) > 0`.
pub fn moves(inst: &Instance<Rational>, s: usize) -> Vec<(usize, usize)> {
    let m = inst.mdp.n_actions;
    let mut out = Vec::new();
    for a in 0..m {
        if inst.policy.probs[s * m + a] <= Rational::zero() {
            continue;
        }
        for (t, p) in inst.mdp.transitions(s, a) {
            if p > Rational::zero() {
                out.push((a, t));
            }
        }
    }
    out
}

/// Calls `visit(states, actions)` on every trajectory `s₀ a₀ s₁ … s_k` from `start` with
/// `k ≤ max_steps` transitions, following the supports of π and P (no pruning, no memo).
pub fn for_each_trajectory(
    inst: &Instance<Rational>,
    start: usize,
    max_steps: usize,
    visit: &mut dyn FnMut(&[usize], &[usize]),
) {
    fn go(
        inst: &Instance<Rational>,
        states: &mut Vec<usize>,
        actions: &mut Vec<usize>,
        max_steps: usize,
        visit: &mut dyn FnMut(&[usize], &[usize]),
    ) {
        visit(states, actions);
        if actions.len() == max_steps {
            return;
        }
        let s = *states.last().expect("non-empty");
        for (a, t) in moves(inst, s) {
            states.push(t);
            actions.push(a);
            go(inst, states, actions, max_steps, visit);
            states.pop();
            actions.pop();
        }
    }
    go(inst, &mut vec![start], &mut Vec::new(), max_steps, visit);
}

/// Reachability by iterating `R ← R ∪ succ(R)` `|S|` times (no queue, no parents): the set
/// reachable from `sources`, and per state the least number of steps reaching it.
pub fn layered_reach(inst: &Instance<Rational>, sources: &[usize]) -> Vec<Option<usize>> {
    let n = inst.mdp.n_states;
    let mut dist: Vec<Option<usize>> = vec![None; n];
    for &s in sources {
        dist[s] = Some(0);
    }
    for k in 1..=n {
        let layer: Vec<usize> = (0..n).filter(|&s| dist[s].is_some()).collect();
        for s in layer {
            for (_, t) in moves(inst, s) {
                if dist[t].is_none() {
                    dist[t] = Some(k);
                }
            }
        }
    }
    dist
}

/// Whether the deterministic policy `actions` is reliable (Def. 2), by layered reachability.
pub fn naive_reliable_deterministic(inst: &Instance<Rational>, actions: &[usize]) -> bool {
    let mut i = inst.clone();
    i.policy = Policy::deterministic(inst.mdp.n_actions, actions);
    let g = naive_in_g(&i);
    let d = naive_in_d(&i);
    let starts: Vec<usize> = (0..i.mdp.n_states).filter(|&s| d[s] && g[s]).collect();
    let dist = layered_reach(&i, &starts);
    (0..i.mdp.n_states).all(|s| dist[s].is_none() || g[s])
}

/// Every deterministic policy of `n` states and `m` actions (`m^n` of them).
pub fn all_deterministic_policies(n: usize, m: usize) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for _ in 0..n {
        out = out
            .into_iter()
            .flat_map(|p| (0..m).map(move |a| [p.clone(), vec![a]].concat()))
            .collect();
    }
    out
}

/// The dataset weights `(s, N(s))` over first components, as the certificate builds them.
pub fn first_component_weights<S: luc::num::Scalar>(inst: &Instance<S>) -> Vec<(usize, u64)> {
    let mut w = std::collections::BTreeMap::new();
    for x in &inst.dataset {
        *w.entry(x.s).or_insert(0u64) += 1;
    }
    w.into_iter().collect()
}

// ---------------------------------------------------------------------------------------------
// Counterexample search

/// The seed every counterexample search uses (ChaCha, so the search is reproducible across
/// platforms and proptest versions).
pub const SEARCH_SEED: u64 = 0x4c55_4320_2024;

/// A counterexample found by [`search`].
pub struct Found {
    /// The counterexample as proptest shrank it.
    pub shrunk: Case,
    /// The same after [`minimise`] (still a counterexample).
    pub case: Case,
    /// The (1-based) generated case at which the first counterexample appeared.
    pub first_at: usize,
    /// Property evaluations by the proptest run, shrinking included.
    pub evaluations: usize,
    /// Simplifications [`minimise`] accepted.
    pub minimise_steps: usize,
    pub budget: u32,
    pub seed: u64,
}

impl Found {
    /// Reports the search effort and asserts that the minimised instance is certified as a
    /// counterexample to `claim`.
    pub fn assert_refutes(&self, claim: ClaimId) {
        eprintln!(
            "{claim}: first counterexample at case {} of {}; proptest shrank it within {} evaluations to {:?}; minimise took {} steps to {:?}",
            self.first_at,
            self.budget,
            self.evaluations,
            self.shrunk,
            self.minimise_steps,
            self.case
        );
        assert!(self.first_at >= 1 && self.first_at <= self.budget as usize);
        let rep = certify(&self.case.0);
        assert_eq!(rep.certificate.claim(claim).holds, Some(false), "{claim}");
        assert!(rep.certificate.claim(claim).counterexample, "{claim}");
    }

    /// How the counterexample was found, for the fixture's description: the search `test` in
    /// `file` over `space`.
    pub fn provenance(&self, test: &str, file: &str, space: &str) -> String {
        format!(
            "Found by the property search `{test}` ({file}): proptest TestRunner, ChaCha seed \
             {:#x}, {space}; the first counterexample was generated case {} (budget {}); proptest \
             shrank it within {} property evaluations in all, then the greedy pass `minimise` \
             (properties/gen.rs: states no dataset state reaches dropped, unused actions and tuples \
             dropped, values lowered, rows made deterministic) reached this instance; accepted \
             simplification steps: {}.",
            self.seed, self.first_at, self.budget, self.evaluations, self.minimise_steps
        )
    }
}

/// Searches `strategy` for an instance with `is_counterexample(inst) == true`, with a proptest
/// `TestRunner` (ChaCha seeded by `seed`, no failure persistence), for at most `budget` cases;
/// returns the counterexample proptest shrank to, and that instance after [`minimise`].
pub fn search<St: Strategy<Value = Case>>(
    strategy: St,
    budget: u32,
    seed: u64,
    is_counterexample: impl Fn(&Instance<Rational>) -> bool,
) -> Option<Found> {
    let cfg = Config {
        cases: budget,
        failure_persistence: None,
        ..Config::default()
    };
    let mut bytes = [0u8; 32];
    bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let mut runner =
        TestRunner::new_with_rng(cfg, TestRng::from_seed(RngAlgorithm::ChaCha, &bytes));
    let evaluations = Cell::new(0usize);
    let first_at = Cell::new(0usize);
    let result = runner.run(&strategy, |case| {
        evaluations.set(evaluations.get() + 1);
        if is_counterexample(&case.0) {
            if first_at.get() == 0 {
                first_at.set(evaluations.get());
            }
            Err(TestCaseError::fail("counterexample"))
        } else {
            Ok(())
        }
    });
    match result {
        Ok(()) => None,
        Err(TestError::Fail(_, shrunk)) => {
            let (min, steps) = minimise(&shrunk.0, &is_counterexample);
            Some(Found {
                case: Case(min),
                shrunk,
                first_at: first_at.get(),
                evaluations: evaluations.get(),
                minimise_steps: steps,
                budget,
                seed,
            })
        }
        Err(TestError::Abort(r)) => panic!("search aborted: {r}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Minimisation of counterexamples (after proptest's shrinking)

/// The parts of an instance, editable.
#[derive(Clone)]
struct Parts {
    n: usize,
    m: usize,
    gamma: Rational,
    rows: Vec<Vec<(usize, Rational)>>,
    reward: Option<Vec<Rational>>,
    policy: Vec<Rational>,
    zeta: Vec<Rational>,
    data: Vec<(usize, usize, usize)>,
    threshold: Rational,
    reading: DatasetStates,
    horizon: Option<usize>,
}

impl Parts {
    fn of(inst: &Instance<Rational>) -> Parts {
        let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
        Parts {
            n,
            m,
            gamma: inst.mdp.gamma.clone(),
            rows: (0..n * m)
                .map(|k| inst.mdp.transitions(k / m, k % m))
                .collect(),
            reward: inst.mdp.reward.clone(),
            policy: inst.policy.probs.clone(),
            zeta: inst.zeta.clone(),
            data: inst.dataset.iter().map(|x| (x.s, x.a, x.next)).collect(),
            threshold: threshold(inst),
            reading: inst.dataset_states,
            horizon: inst.horizon,
        }
    }

    fn build(&self, like: &Instance<Rational>) -> Instance<Rational> {
        let m = self.m;
        let mdp = TabularMdp::stochastic(
            (0..self.n).map(|i| format!("s{i}")).collect(),
            (0..m).map(|i| format!("a{i}")).collect(),
            self.gamma.clone(),
            self.rows
                .iter()
                .map(|r| r.iter().map(|(t, p)| (*t as u32, p.clone())).collect())
                .collect(),
            self.reward.clone(),
        );
        let dataset = self
            .data
            .iter()
            .map(|&(s, a, next)| Sample {
                s,
                a,
                r: self
                    .reward
                    .as_ref()
                    .map(|r| r[s * m + a].clone())
                    .unwrap_or_else(Rational::zero),
                next,
            })
            .collect();
        Instance {
            name: like.name.clone(),
            description: like.description.clone(),
            mdp,
            dataset,
            policy: Policy {
                n_actions: m,
                probs: self.policy.clone(),
            },
            zeta: self.zeta.clone(),
            zeta_source: ZetaSource::Explicit,
            threshold: Some(self.threshold.clone()),
            horizon: self.horizon,
            dataset_states: self.reading,
            linear: None,
        }
    }

    /// Keeps only the states reachable, under any action, from the states the dataset mentions;
    /// renumbers them in increasing order. Every checker's verdict depends only on this
    /// forward-closed set.
    fn collect_garbage(&self) -> Parts {
        let (n, m) = (self.n, self.m);
        let mut keep = vec![false; n];
        let mut stack: Vec<usize> = self.data.iter().flat_map(|&(s, _, t)| [s, t]).collect();
        while let Some(s) = stack.pop() {
            if std::mem::replace(&mut keep[s], true) {
                continue;
            }
            for a in 0..m {
                stack.extend(
                    self.rows[s * m + a]
                        .iter()
                        .map(|e| e.0)
                        .filter(|&t| !keep[t]),
                );
            }
        }
        let old: Vec<usize> = (0..n).filter(|&s| keep[s]).collect();
        if old.len() == n || old.len() < 2 {
            return self.clone();
        }
        let mut new_of = vec![usize::MAX; n];
        for (i, &s) in old.iter().enumerate() {
            new_of[s] = i;
        }
        let pick = |v: &[Rational]| -> Vec<Rational> {
            old.iter()
                .flat_map(|&s| v[s * m..(s + 1) * m].to_vec())
                .collect()
        };
        Parts {
            n: old.len(),
            rows: old
                .iter()
                .flat_map(|&s| (0..m).map(move |a| s * m + a))
                .map(|k| {
                    self.rows[k]
                        .iter()
                        .map(|(t, p)| (new_of[*t], p.clone()))
                        .collect()
                })
                .collect(),
            reward: self.reward.as_ref().map(|r| pick(r)),
            policy: pick(&self.policy),
            zeta: pick(&self.zeta),
            data: self
                .data
                .iter()
                .map(|&(s, a, t)| (new_of[s], a, new_of[t]))
                .collect(),
            ..self.clone()
        }
    }

    /// Every one-step simplification.
    fn candidates(&self) -> Vec<Parts> {
        let (n, m) = (self.n, self.m);
        let mut out = Vec::new();
        let smaller = |x: &Rational, set: &[(i64, i64)]| -> Vec<Rational> {
            set.iter()
                .map(|&(p, d)| q(p, d))
                .filter(|v| v < x)
                .collect()
        };
        // Drop an action no policy plays and no tuple uses.
        for a in 0..m {
            if m > 1
                && (0..n).all(|s| self.policy[s * m + a].is_zero())
                && self.data.iter().all(|x| x.1 != a)
            {
                let cols = |v: &[Rational]| -> Vec<Rational> {
                    (0..n * m)
                        .filter(|k| k % m != a)
                        .map(|k| v[k].clone())
                        .collect()
                };
                out.push(Parts {
                    m: m - 1,
                    rows: (0..n * m)
                        .filter(|k| k % m != a)
                        .map(|k| self.rows[k].clone())
                        .collect(),
                    reward: self.reward.as_ref().map(|r| cols(r)),
                    policy: cols(&self.policy),
                    zeta: cols(&self.zeta),
                    data: self
                        .data
                        .iter()
                        .map(|&(s, b, t)| (s, if b > a { b - 1 } else { b }, t))
                        .collect(),
                    ..self.clone()
                });
            }
        }
        // Drop a tuple.
        if self.data.len() > 1 {
            for i in 0..self.data.len() {
                let mut p = self.clone();
                p.data.remove(i);
                out.push(p);
            }
        }
        if self.reading != DatasetStates::First {
            out.push(Parts {
                reading: DatasetStates::First,
                ..self.clone()
            });
        }
        for g in smaller(&self.gamma, &GAMMAS) {
            out.push(Parts {
                gamma: g,
                ..self.clone()
            });
        }
        for c in smaller(&self.threshold, &ZVALS) {
            out.push(Parts {
                threshold: c,
                ..self.clone()
            });
        }
        // A stochastic pair made deterministic (tuples of the pair follow).
        for k in 0..n * m {
            if self.rows[k].len() > 1 {
                for &(t, _) in &self.rows[k] {
                    let mut p = self.clone();
                    p.rows[k] = vec![(t, Rational::one())];
                    for x in p.data.iter_mut().filter(|x| x.0 * m + x.1 == k) {
                        x.2 = t;
                    }
                    out.push(p);
                }
            }
        }
        // A policy row made deterministic.
        for s in 0..n {
            let supp: Vec<usize> = (0..m)
                .filter(|&a| !self.policy[s * m + a].is_zero())
                .collect();
            if supp.len() > 1 {
                for a in supp {
                    let mut p = self.clone();
                    for b in 0..m {
                        p.policy[s * m + b] = if a == b {
                            Rational::one()
                        } else {
                            Rational::zero()
                        };
                    }
                    out.push(p);
                }
            }
        }
        for k in 0..n * m {
            for z in smaller(&self.zeta[k], &ZVALS) {
                let mut p = self.clone();
                p.zeta[k] = z;
                out.push(p);
            }
            if let Some(r) = &self.reward
                && !r[k].is_zero()
            {
                let mut p = self.clone();
                p.reward.as_mut().unwrap()[k] = Rational::zero();
                out.push(p);
            }
        }
        out
    }
}

/// Greedily simplifies a counterexample while it stays one: drops the states no dataset state
/// can reach, unused actions and tuples, lowers γ, `c` and ζ entries, makes policy rows and
/// transition rows deterministic, zeroes rewards — one accepted step at a time, until no step
/// applies. Returns the result and the number of accepted steps.
pub fn minimise(
    inst: &Instance<Rational>,
    is_counterexample: &dyn Fn(&Instance<Rational>) -> bool,
) -> (Instance<Rational>, usize) {
    assert!(is_counterexample(inst));
    let mut cur = Parts::of(inst);
    let mut steps = 0;
    loop {
        let gc = cur.collect_garbage();
        if gc.n < cur.n && is_counterexample(&gc.build(inst)) {
            cur = gc;
            steps += 1;
        }
        match cur
            .candidates()
            .into_iter()
            .find(|p| is_counterexample(&p.build(inst)))
        {
            Some(p) => {
                cur = p;
                steps += 1;
            }
            None => return (cur.build(inst), steps),
        }
    }
}

/// Writes a counterexample as a pretty `luc-mdp/1` fixture.
pub fn write_fixture(path: &str, name: &str, description: String, inst: &Instance<Rational>) {
    let mut i = inst.clone();
    i.name = name.into();
    i.description = description;
    let text = serde_json::to_string_pretty(&luc::fixture::to_json(&i)).expect("serialisable");
    std::fs::write(path, text + "\n").expect("fixture written");
}

/// The absolute path of a file in the package.
pub fn package_path(rel: &str) -> String {
    format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// Loads an exact fixture.
pub fn load_exact(rel: &str) -> Instance<Rational> {
    match luc::fixture::load(std::path::Path::new(&package_path(rel))) {
        Ok(luc::fixture::AnyInstance::Exact(i)) => i,
        Ok(_) => panic!("{rel}: expected an exact fixture"),
        Err(e) => panic!("{rel}: {e}"),
    }
}

/// `certify` with the default settings.
pub fn certify<S: luc::num::Scalar>(inst: &Instance<S>) -> luc::certificate::Report<S> {
    luc::certificate::certify(inst, &luc::theory::Settings::default()).expect("certify")
}

// ---------------------------------------------------------------------------------------------
// The generators are not vacuous

/// The [`mixed`] generator produces, in a sample of 200 instances (fixed seed), every kind of
/// case the properties need: deterministic and stochastic MDPs, both readings of "s ∈ D", policies
/// with partial and with non-trivial support, reliable and unreliable policies, Lyapunov
/// policies, instances where the hypotheses of `thm1.reachable`, Thm. 1 and Prop. 3 hold, and
/// instances with and without a reliable policy. (Counterexamples to Thm. 1 as printed are rarer;
/// the searches in `thm1`, `prop3` and `prop1` find those.)
#[test]
fn generator_covers_the_interesting_cases() {
    use luc::num::Tri;
    use proptest::strategy::ValueTree;
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = mixed(Shape::general());
    let total = 200;
    let mut count = std::collections::BTreeMap::<&str, usize>::new();
    for _ in 0..total {
        let case = strategy.new_tree(&mut runner).expect("a case").current();
        let inst = &case.0;
        let rep = certify(inst);
        let m = inst.mdp.n_actions;
        let rows = |f: &dyn Fn(usize) -> bool| {
            (0..inst.mdp.n_states).any(|s| {
                f((0..m)
                    .filter(|&a| !inst.policy.probs[s * m + a].is_zero())
                    .count())
            })
        };
        let mut tick = |k: &'static str, b: bool| *count.entry(k).or_default() += b as usize;
        tick("stochastic", !inst.mdp.is_deterministic());
        tick(
            "first_and_next",
            inst.dataset_states == DatasetStates::FirstAndNext,
        );
        tick("partial policy row", m > 1 && rows(&|k| k < m));
        tick("mixed policy row", rows(&|k| k > 1));
        tick("reliable", rep.def2.holds == Tri::True);
        tick("unreliable", rep.def2.holds == Tri::False);
        tick("lyapunov", rep.def3.lyapunov == Tri::True);
        tick("cond2 fails", rep.def3.cond2 == Tri::False);
        tick(
            "thm1.reachable hypothesis",
            rep.thm1_reachable.implication.hypothesis == Tri::True,
        );
        tick(
            "thm1.literal hypothesis (det)",
            rep.thm1.implication.applicable && rep.thm1.implication.hypothesis == Tri::True,
        );
        tick("prop3 hypothesis", rep.prop3.hypothesis == Tri::True);
        tick("prop3 bound fails", rep.prop3.bound == Tri::False);
        tick(
            "reliable policy exists",
            rep.prop1.implication.conclusion == Tri::True,
        );
        tick(
            "no reliable policy",
            rep.prop1.implication.conclusion == Tri::False,
        );
        tick("gamma = 0", inst.mdp.gamma.is_zero());
    }
    eprintln!("generator coverage over {total} cases: {count:#?}");
    for (k, v) in &count {
        assert!(
            *v >= total / 40,
            "only {v} of {total} generated cases are `{k}`"
        );
    }
}
