//! Summaries over everything reachable from each state, in time linear in the model.
//!
//! Several checkers ask, for every start `s₀` of many, a question about the set `R(s₀)` of states
//! reachable from `s₀` in the support graph of π (edges `s → s'` with `π(a|s) > 0` and
//! `P(s'|s,a) > 0`): the least and largest `ζ(s,π)` on it (Prop. 3), whether some state of it
//! breaks a local condition (Prop. 3's supermartingale test), the largest `ζ(s,a)` on its
//! support pairs (Lemma 2's upper bound of the risk). A search per start costs
//! `|starts| × |R|`, quadratic at scale. Instead, the graph is condensed once into its strongly
//! connected components (Tarjan's algorithm, iterative, `O(|S| + |E|)`): every state of a
//! component reaches the same set, and the components come out in reverse topological order
//! (each after every component it reaches), so one pass folds a per-state value over
//! `R(s) = own(component of s) ∪ R(successor components)` for every state at once.
//!
//! The fold is exact for any associative, commutative, idempotent `join` (min, max, or):
//! `R(s)` is a union, and a state reached along several paths is joined more than once.

use crate::mdp::{Policy, TabularMdp};
use crate::num::Scalar;

/// The strongly connected components of π's support graph.
#[derive(Clone, Debug)]
pub struct Condensation {
    /// The component of each state. Components are numbered in reverse topological order:
    /// every edge `s → s'` has `comp[s'] ≤ comp[s]`.
    pub comp: Vec<u32>,
    /// The number of components.
    pub n_comps: usize,
    /// Adjacency of the support graph (CSR: the successors of `s` are
    /// `succ[offsets[s]..offsets[s + 1]]`), repeated successors kept once per action.
    offsets: Vec<usize>,
    succ: Vec<u32>,
}

impl Condensation {
    /// Condenses the support graph of `policy` on `mdp`.
    pub fn new<S: Scalar>(mdp: &TabularMdp<S>, policy: &Policy<S>) -> Condensation {
        let n = mdp.n_states;
        let mut offsets = Vec::with_capacity(n + 1);
        let mut succ = Vec::new();
        offsets.push(0);
        for s in 0..n {
            for a in policy.support(s) {
                succ.extend_from_slice(mdp.support(s, a));
            }
            offsets.push(succ.len());
        }
        let comp = tarjan(n, &offsets, &succ);
        let n_comps = comp.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
        Condensation {
            comp,
            n_comps,
            offsets,
            succ,
        }
    }

    /// The successors of `s` in the support graph.
    pub fn successors(&self, s: usize) -> &[u32] {
        &self.succ[self.offsets[s]..self.offsets[s + 1]]
    }

    /// For every state `s`, `join` of `own(s')` over every `s'` reachable from `s` (`s`
    /// included). `join` must be associative, commutative and idempotent.
    pub fn fold<T: Clone>(&self, own: impl Fn(usize) -> T, join: impl Fn(T, T) -> T) -> Vec<T> {
        let n = self.comp.len();
        // The states of each component, components in their (reverse topological) order.
        let mut start = vec![0usize; self.n_comps + 1];
        for &c in &self.comp {
            start[c as usize + 1] += 1;
        }
        for c in 0..self.n_comps {
            start[c + 1] += start[c];
        }
        let mut members = vec![0u32; n];
        let mut fill = start.clone();
        for s in 0..n {
            let c = self.comp[s] as usize;
            members[fill[c]] = s as u32;
            fill[c] += 1;
        }
        let mut value: Vec<Option<T>> = vec![None; self.n_comps];
        for c in 0..self.n_comps {
            let mut acc: Option<T> = None;
            let mut add = |x: T| {
                acc = Some(match acc.take() {
                    None => x,
                    Some(a) => join(a, x),
                })
            };
            for &s in &members[start[c]..start[c + 1]] {
                let s = s as usize;
                add(own(s));
                for &t in self.successors(s) {
                    let d = self.comp[t as usize] as usize;
                    if d != c {
                        // d < c: that component is final.
                        add(value[d].clone().expect("a successor component comes first"));
                    }
                }
            }
            value[c] = acc;
        }
        (0..n)
            .map(|s| {
                value[self.comp[s] as usize]
                    .clone()
                    .expect("every component has a member")
            })
            .collect()
    }
}

/// Tarjan's strongly connected components without recursion; components are numbered in the
/// order they complete, which is a reverse topological order.
fn tarjan(n: usize, offsets: &[usize], succ: &[u32]) -> Vec<u32> {
    const NONE: u32 = u32::MAX;
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<u32> = Vec::new();
    // The call stack: (state, position in its successor list).
    let mut calls: Vec<(u32, usize)> = Vec::new();
    let (mut next_index, mut next_comp) = (0u32, 0u32);
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        calls.push((root as u32, offsets[root]));
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root as u32);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut pos)) = calls.last_mut() {
            let v = v as usize;
            if *pos < offsets[v + 1] {
                let w = succ[*pos] as usize;
                *pos += 1;
                if index[w] == NONE {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w as u32);
                    on_stack[w] = true;
                    calls.push((w as u32, offsets[w]));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            calls.pop();
            if let Some(&(u, _)) = calls.last() {
                let u = u as usize;
                low[u] = low[u].min(low[v]);
            }
            if low[v] == index[v] {
                loop {
                    let w = stack.pop().expect("v is on the stack") as usize;
                    on_stack[w] = false;
                    comp[w] = next_comp;
                    if w == v {
                        break;
                    }
                }
                next_comp += 1;
            }
        }
    }
    comp
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{Policy, TabularMdp};
    use proptest::prelude::*;

    fn det(n: usize, succ: Vec<u32>) -> TabularMdp<f64> {
        TabularMdp::deterministic(
            (0..n).map(|s| format!("s{s}")).collect(),
            vec!["a".into(), "b".into()],
            0.9,
            succ,
            None,
        )
    }

    proptest! {
        /// The fold agrees with a search from every state, on random deterministic graphs with
        /// random supports.
        #[test]
        fn fold_matches_a_search_per_state(
            n in 1usize..40,
            raw in proptest::collection::vec((0u32..40, 0u32..40, 0u8..3), 40),
            vals in proptest::collection::vec(-5i32..5, 40),
        ) {
            let succ: Vec<u32> = (0..n).flat_map(|s| [raw[s].0 % n as u32, raw[s].1 % n as u32]).collect();
            let mdp = det(n, succ);
            let mut probs = vec![0.0; 2 * n];
            for s in 0..n {
                match raw[s].2 { 0 => probs[2 * s] = 1.0, 1 => probs[2 * s + 1] = 1.0,
                    _ => { probs[2 * s] = 0.5; probs[2 * s + 1] = 0.5 } }
            }
            let pi = Policy { n_actions: 2, probs };
            let c = Condensation::new(&mdp, &pi);
            for s in 0..n {
                for &t in c.successors(s) {
                    prop_assert!(c.comp[t as usize] <= c.comp[s]);
                }
            }
            let maxes = c.fold(|s| vals[s], i32::max);
            for s in 0..n {
                let (order, _, _) = crate::theory::bfs(&mdp, &pi, &[s]);
                let want = order.iter().map(|&u| vals[u]).max().unwrap();
                prop_assert_eq!(maxes[s], want, "state {}", s);
            }
        }
    }

    #[test]
    fn a_long_chain_does_not_overflow_the_stack() {
        let n = 200_000;
        let succ: Vec<u32> = (0..n as u32)
            .flat_map(|s| [(s + 1) % n as u32; 2])
            .collect();
        let mdp = det(n, succ);
        let pi = Policy::deterministic(2, &vec![0; n]);
        let c = Condensation::new(&mdp, &pi);
        assert_eq!(c.n_comps, 1);
        let m = c.fold(|s| s, usize::max);
        assert!(m.iter().all(|&x| x == n - 1));
    }
}
