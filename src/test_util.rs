//! Helpers shared by the unit tests of several modules: exact numbers written briefly and
//! dataset tuples built in one call.

use crate::mdp::Sample;
use crate::num::{Rational, Scalar, parse_rational};

/// The rational `p/d`.
pub(crate) fn q(p: i64, d: i64) -> Rational {
    Rational::new(p.into(), d.into())
}

/// The rational written `s` (`"p/q"` or a decimal), read as a fixture's numbers are.
pub(crate) fn q_str(s: &str) -> Rational {
    parse_rational(s).unwrap()
}

/// The dataset tuple `(s, a, r, s')`.
pub(crate) fn sample<S: Scalar>(s: usize, a: usize, r: S, next: usize) -> Sample<S> {
    Sample { s, a, r, next }
}
