//! Definition 1, the f–π reliable region (Eq. 2): `G_f(π) = { s : ζ_f(s,π) ≤ c }` with
//! `ζ_f(s,π) = E_{a∼π(·|s)} ζ_f(s,a)`.

use crate::num::{Scalar, Tri};
use serde::Serialize;

/// The region, with each state's membership three-valued (exact mode: never unknown).
#[derive(Clone, Debug, Serialize)]
#[serde(bound = "")]
pub struct Region<S: Scalar> {
    #[serde(serialize_with = "crate::num::ser")]
    pub threshold: S,
    #[serde(skip)]
    pub zeta_pi: Vec<S>,
    #[serde(skip)]
    pub member: Vec<Tri>,
    /// States definitely in `G`.
    pub inside: Vec<usize>,
    /// States definitely outside `G`.
    pub outside: Vec<usize>,
    /// States within the tolerance of `c` (f64 mode only).
    pub undecided: Vec<usize>,
}

impl<S: Scalar> Region<S> {
    /// `s ∈ G` for certain.
    #[inline]
    pub fn surely_in(&self, s: usize) -> bool {
        self.member[s] == Tri::True
    }
    /// `s ∈ G` cannot be excluded.
    #[inline]
    pub fn maybe_in(&self, s: usize) -> bool {
        self.member[s] != Tri::False
    }
}

/// Definition 1 (Eq. 2): computes `G_f(π)` from `ζ(s,π)` and the threshold `c`.
pub fn reliable_region<S: Scalar>(zeta_pi: Vec<S>, threshold: S, tol: f64) -> Region<S> {
    // One pass over the states (this runs on every check of a 10⁶-state instance).
    let mut member = Vec::with_capacity(zeta_pi.len());
    let (mut inside, mut outside, mut undecided) = (Vec::new(), Vec::new(), Vec::new());
    for (s, z) in zeta_pi.iter().enumerate() {
        let t = z.leq(&threshold, tol);
        member.push(t);
        match t {
            Tri::True => inside.push(s),
            Tri::False => outside.push(s),
            Tri::Unknown => undecided.push(s),
        }
    }
    Region {
        inside,
        outside,
        undecided,
        threshold,
        zeta_pi,
        member,
    }
}
