//! The empirical model of a dataset D: the counts `N(s,a)`, `N(s,a,s')` and the mean reward
//! `r̂(s,a)`, in D's arithmetic (exact for rational fixtures). Everything the paper builds from D
//! reads them here: `P̂(s'|s,a) = N(s,a,s')/N(s,a)` of the empirical Bellman operator `T̂` (Eq. 4,
//! the LUC estimation of Eq. 5–8, Theorem 2), the data density `d(s,a) = N(s,a)/N`, and the
//! behaviour policy's empirical form `π̂_β(a|s) = N(s,a)/N(s)`.

use super::{Policy, Rows, Sample};
use crate::num::Scalar;

/// The empirical model `P̂`, `r̂` of a dataset: counts per pair.
#[derive(Clone, Debug)]
pub struct EmpiricalModel<S> {
    pub n_states: usize,
    pub n_actions: usize,
    /// `N(s,a)`.
    pub count: Vec<u64>,
    /// `r̂(s,a)`, the mean reward (0 where unvisited).
    pub reward: Vec<S>,
    /// `P̂(·|s,a)` as `(s', N(s,a,s'))`, sorted by `s'`.
    pub next: Vec<Vec<(usize, u64)>>,
    /// Per pair, the positions in `next[k]` in the order the successors first occur in D; empty
    /// when that order is already sorted.
    first_seen: Vec<Vec<u32>>,
}

/// The support of `P̂`: the distinct logged triples `(s, a, s')` of a dataset, sorted. What the
/// empirical reading of Def. 3 (2) walks, in time and memory of the dataset's size whatever the
/// model's (an [`EmpiricalModel`] has a row for every pair).
#[derive(Clone, Debug)]
pub struct LoggedSupport {
    triples: Vec<(usize, usize, usize)>,
}

impl LoggedSupport {
    pub fn new<S: Scalar>(data: &[Sample<S>]) -> LoggedSupport {
        let mut triples: Vec<_> = data.iter().map(|x| (x.s, x.a, x.next)).collect();
        triples.sort_unstable();
        triples.dedup();
        LoggedSupport { triples }
    }

    /// The successors logged from `(s, a)`, increasing; none when `N(s,a) = 0`.
    pub fn successors(&self, s: usize, a: usize) -> impl ExactSizeIterator<Item = usize> + '_ {
        let lo = self.triples.partition_point(|&(x, y, _)| (x, y) < (s, a));
        let hi = self.triples.partition_point(|&(x, y, _)| (x, y) <= (s, a));
        self.triples[lo..hi].iter().map(|&(_, _, t)| t)
    }
}

impl<S: Scalar> EmpiricalModel<S> {
    /// `N(s,a)` alone, pair-major, without the rest of the model.
    pub fn counts(n_states: usize, n_actions: usize, data: &[Sample<S>]) -> Vec<u64> {
        let mut count = vec![0u64; n_states * n_actions];
        for x in data {
            count[x.s * n_actions + x.a] += 1;
        }
        count
    }

    pub fn new(n_states: usize, n_actions: usize, data: &[Sample<S>]) -> Self {
        let (n, m) = (n_states, n_actions);
        let count = Self::counts(n, m, data);
        let mut rsum = vec![S::zero(); n * m];
        let mut next: Vec<Vec<(usize, u64)>> = vec![Vec::new(); n * m];
        for x in data {
            let k = x.s * m + x.a;
            rsum[k] += &x.r;
            match next[k].iter_mut().find(|e| e.0 == x.next) {
                Some(e) => e.1 += 1,
                None => next[k].push((x.next, 1)),
            }
        }
        let mut first_seen = vec![Vec::new(); n * m];
        for (row, seen) in next.iter_mut().zip(&mut first_seen) {
            if row.is_sorted() {
                continue;
            }
            // `by_s[j]` is the data-order index of the j-th successor in sorted order.
            let mut by_s: Vec<u32> = (0..row.len() as u32).collect();
            by_s.sort_unstable_by_key(|&i| row[i as usize].0);
            let mut position = vec![0u32; row.len()];
            for (j, &i) in by_s.iter().enumerate() {
                position[i as usize] = j as u32;
            }
            *seen = position;
            row.sort_unstable();
        }
        let reward = (0..n * m)
            .map(|k| {
                if count[k] > 0 {
                    rsum[k].clone() / S::from_u64(count[k])
                } else {
                    S::zero()
                }
            })
            .collect();
        EmpiricalModel {
            n_states,
            n_actions,
            count,
            reward,
            next,
            first_seen,
        }
    }

    pub fn visited(&self, s: usize, a: usize) -> bool {
        self.count[s * self.n_actions + a] > 0
    }

    /// `(s', N(s,a,s'))` of pair `k` in the order the successors first occur in D.
    pub fn next_in_data_order(&self, k: usize) -> impl Iterator<Item = (usize, u64)> + '_ {
        let row = &self.next[k];
        let seen = &self.first_seen[k];
        (0..row.len()).map(move |i| {
            if seen.is_empty() {
                row[i]
            } else {
                row[seen[i] as usize]
            }
        })
    }

    /// `E_{s'~P̂(·|s,a)} g(s')` for pair `k` (0 where unvisited).
    pub fn expect(&self, k: usize, g: &[S]) -> S {
        let nk = self.count[k];
        if nk == 0 {
            return S::zero();
        }
        let mut e = S::zero();
        for &(t, c) in &self.next[k] {
            e += &(S::from_u64(c) * g[t].clone());
        }
        e / S::from_u64(nk)
    }

    /// `P̂(·|s,a) = N(s,a,s')/N(s,a)` of every pair; the zero measure (an empty row) where
    /// `N(s,a) = 0`.
    pub fn rows(&self) -> Rows<S> {
        (0..self.count.len())
            .map(|k| {
                let nk = S::from_u64(self.count[k]);
                self.next[k]
                    .iter()
                    .map(|&(t, c)| (t, S::from_u64(c) / nk.clone()))
                    .collect()
            })
            .collect()
    }

    /// The data density `d(s,a) = N(s,a)/N` (Lemma 1's proof, Theorem 2).
    pub fn density(&self) -> Vec<S> {
        let total: u64 = self.count.iter().sum();
        let nt = S::from_u64(total.max(1));
        self.count
            .iter()
            .map(|&c| S::from_u64(c) / nt.clone())
            .collect()
    }

    /// The pairs with `N(s,a) > 0`, i.e. `d(s,a) > 0`, in order.
    pub fn pairs_with_data(&self) -> Vec<usize> {
        (0..self.count.len())
            .filter(|&k| self.count[k] > 0)
            .collect()
    }

    /// The behaviour policy's empirical form `π̂_β(a|s) = N(s,a)/N(s)`; uniform at states with no
    /// data.
    pub fn behaviour_policy(&self) -> Policy<S> {
        let (n, m) = (self.n_states, self.n_actions);
        let mut probs = vec![S::zero(); n * m];
        for s in 0..n {
            let tot: u64 = self.count[s * m..(s + 1) * m].iter().sum();
            for a in 0..m {
                probs[s * m + a] = if tot == 0 {
                    S::one() / S::from_u64(m as u64)
                } else {
                    S::from_u64(self.count[s * m + a]) / S::from_u64(tot)
                };
            }
        }
        Policy {
            n_actions: m,
            probs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::Rational;

    #[test]
    fn empirical_model_counts() {
        let data: Vec<Sample<f64>> = vec![
            Sample {
                s: 0,
                a: 1,
                r: 1.0,
                next: 1,
            },
            Sample {
                s: 0,
                a: 1,
                r: 3.0,
                next: 0,
            },
            Sample {
                s: 0,
                a: 1,
                r: 2.0,
                next: 1,
            },
        ];
        let e = EmpiricalModel::new(2, 2, &data);
        assert_eq!(e.count, vec![0, 3, 0, 0]);
        assert_eq!(e.reward[1], 2.0);
        assert_eq!(e.next[1], vec![(0, 1), (1, 2)]);
        assert_eq!(
            e.next_in_data_order(1).collect::<Vec<_>>(),
            vec![(1, 2), (0, 1)]
        );
        assert!((e.expect(1, &[3.0, 6.0]) - 5.0).abs() < 1e-15);
        let b = e.behaviour_policy();
        assert_eq!(b.probs, vec![0.0, 1.0, 0.5, 0.5]);
        assert_eq!(e.density(), vec![0.0, 1.0, 0.0, 0.0]);
        assert_eq!(e.pairs_with_data(), vec![1]);
        assert_eq!(e.rows()[1], vec![(0, 1.0 / 3.0), (1, 2.0 / 3.0)]);
    }

    #[test]
    fn rational_rewards_are_exact_means() {
        let q = |p: i64, d: i64| Rational::new(p.into(), d.into());
        let data = vec![
            Sample {
                s: 0,
                a: 0,
                r: q(1, 3),
                next: 2,
            },
            Sample {
                s: 0,
                a: 0,
                r: q(1, 6),
                next: 0,
            },
            Sample {
                s: 0,
                a: 0,
                r: q(1, 2),
                next: 1,
            },
        ];
        let e = EmpiricalModel::new(3, 1, &data);
        assert_eq!(e.reward[0], q(1, 3));
        assert_eq!(e.next[0], vec![(0, 1), (1, 1), (2, 1)]);
        let order: Vec<usize> = e.next_in_data_order(0).map(|x| x.0).collect();
        assert_eq!(order, vec![2, 0, 1]);
        assert_eq!(e.expect(0, &[q(3, 1), q(0, 1), q(0, 1)]), q(1, 1));
    }
}
