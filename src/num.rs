//! The scalar abstraction: exact rationals or `f64` with an explicit tolerance.
//!
//! Every checker in [`crate::theory`] is generic over [`Scalar`]. A fixture whose numbers are all
//! integers or `"p/q"` strings is decided in [`Rational`] arithmetic, where every comparison is exact
//! and no verdict is ever undecided. A fixture with a non-integer JSON number is decided in `f64`, and
//! a comparison `a ≤ b` is three-valued ([`Tri`]): with `t = tol · max(1, |a|, |b|)`, true when
//! `a ≤ b − t` or `a == b` bit for bit, false when `a > b + t`, unknown in between.
//!
//! [`linear_solve`] is Gaussian elimination in either arithmetic (exact for rationals).

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};
use serde_json::Value;
use std::fmt::Debug;
use std::str::FromStr;

/// Exact rational numbers (arbitrary precision: long trajectories multiply many γ's).
pub type Rational = BigRational;

/// A three-valued truth value, for comparisons made within a tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Tri {
    True,
    False,
    Unknown,
}

impl Tri {
    pub fn from_bool(b: bool) -> Tri {
        if b { Tri::True } else { Tri::False }
    }
    pub fn and(self, o: Tri) -> Tri {
        match (self, o) {
            (Tri::False, _) | (_, Tri::False) => Tri::False,
            (Tri::True, Tri::True) => Tri::True,
            _ => Tri::Unknown,
        }
    }
    pub fn or(self, o: Tri) -> Tri {
        match (self, o) {
            (Tri::True, _) | (_, Tri::True) => Tri::True,
            (Tri::False, Tri::False) => Tri::False,
            _ => Tri::Unknown,
        }
    }
    #[allow(clippy::should_implement_trait)]
    pub fn not(self) -> Tri {
        match self {
            Tri::True => Tri::False,
            Tri::False => Tri::True,
            Tri::Unknown => Tri::Unknown,
        }
    }
    /// Material implication `self ⇒ o`.
    pub fn implies(self, o: Tri) -> Tri {
        self.not().or(o)
    }
    /// `Some(true)`, `Some(false)` or `None` (unknown).
    pub fn to_option(self) -> Option<bool> {
        match self {
            Tri::True => Some(true),
            Tri::False => Some(false),
            Tri::Unknown => None,
        }
    }
    pub fn is_true(self) -> bool {
        self == Tri::True
    }
    pub fn is_false(self) -> bool {
        self == Tri::False
    }
}

/// A number as read from a fixture: exact (a JSON integer or a `"p/q"` string) or a float.
#[derive(Clone, Debug, PartialEq)]
pub enum Num {
    Exact(Rational),
    Float(f64),
}

impl Num {
    pub fn is_exact(&self) -> bool {
        matches!(self, Num::Exact(_))
    }
    pub fn to_f64(&self) -> f64 {
        match self {
            Num::Exact(r) => rational_to_f64(r),
            Num::Float(f) => *f,
        }
    }
    /// Parses `"p/q"`, `"p"`, or a decimal like `"0.25"` (decimals in strings are exact).
    pub fn parse_str(s: &str) -> Result<Num, String> {
        parse_rational(s).map(Num::Exact)
    }
}

/// Parses an exact rational from `"p/q"`, an integer, or a finite decimal such as `"-0.125"`.
pub fn parse_rational(s: &str) -> Result<Rational, String> {
    let t = s.trim();
    if t.is_empty() {
        return Err("empty number string".into());
    }
    if let Some((p, q)) = t.split_once('/') {
        let p = BigInt::from_str(p.trim()).map_err(|_| format!("`{s}` is not a rational p/q"))?;
        let q = BigInt::from_str(q.trim()).map_err(|_| format!("`{s}` is not a rational p/q"))?;
        if q.is_zero() {
            return Err(format!("`{s}` has a zero denominator"));
        }
        return Ok(Rational::new(p, q));
    }
    if let Some((ip, fp)) = t.split_once('.') {
        let neg = ip.starts_with('-');
        let ip_digits = ip.trim_start_matches(['-', '+']);
        if (ip_digits.is_empty() && fp.is_empty())
            || !ip_digits.chars().all(|c| c.is_ascii_digit())
            || !fp.chars().all(|c| c.is_ascii_digit())
        {
            return Err(format!("`{s}` is not a number"));
        }
        let digits = format!("{ip_digits}{fp}");
        let n = BigInt::from_str(if digits.is_empty() { "0" } else { &digits })
            .map_err(|_| format!("`{s}` is not a number"))?;
        let d = num_traits::pow(BigInt::from(10), fp.len());
        let r = Rational::new(n, d);
        return Ok(if neg { -r } else { r });
    }
    BigInt::from_str(t)
        .map(Rational::from_integer)
        .map_err(|_| format!("`{s}` is not a number (expected an integer, a decimal or p/q)"))
}

pub fn rational_to_f64(r: &Rational) -> f64 {
    r.to_f64().unwrap_or(f64::NAN)
}

/// Formats a rational as `p/q` (or `p` when the denominator is 1).
pub fn fmt_rational(r: &Rational) -> String {
    if r.denom().is_one() {
        r.numer().to_string()
    } else {
        format!("{}/{}", r.numer(), r.denom())
    }
}

/// The scalar field the checkers compute in.
pub trait Scalar:
    Clone
    + Debug
    + PartialOrd
    + Send
    + Sync
    + 'static
    + num_traits::Num
    + Signed
    + for<'a> std::ops::AddAssign<&'a Self>
{
    /// `true` for exact arithmetic.
    const EXACT: bool;
    /// The name reported in certificates: `"exact"` or `"f64"`.
    const MODE: &'static str;
    fn from_num(n: &Num) -> Self;
    fn from_u64(n: u64) -> Self;
    fn as_f64(&self) -> f64;
    /// The JSON form in reports: a `"p/q"` string for rationals, a number for floats.
    fn to_json(&self) -> Value;
    /// Human form for Markdown.
    fn show(&self) -> String;
    /// Three-valued `self ≤ other` within `tol` (ignored in exact mode).
    fn leq(&self, other: &Self, tol: f64) -> Tri;
    /// Equality of two computations of the same quantity (an identity): exact in rational mode;
    /// in f64, true when `|a − b| ≤ tol · max(1, |a|, |b|)` (ε-correct) and *unknown* otherwise:
    /// floating point cannot refute an identity, only fail to confirm it.
    fn identity_eq(&self, other: &Self, tol: f64) -> Tri {
        if Self::EXACT {
            return Tri::from_bool(self == other);
        }
        let (a, b) = (self.as_f64(), other.as_f64());
        if (a - b).abs() <= tol * 1f64.max(a.abs()).max(b.abs()) {
            Tri::True
        } else {
            Tri::Unknown
        }
    }
    /// `γ^k`.
    fn powi(&self, k: usize) -> Self {
        let mut r = Self::one();
        for _ in 0..k {
            r = r * self.clone();
        }
        r
    }
    fn max_of(a: Self, b: Self) -> Self {
        if b > a { b } else { a }
    }
    /// The exact value as a rational (a double is a dyadic rational); `None` for NaN or ±∞.
    fn to_rational(&self) -> Option<Rational>;
}

impl Scalar for f64 {
    const EXACT: bool = false;
    const MODE: &'static str = "f64";
    fn from_num(n: &Num) -> f64 {
        n.to_f64()
    }
    fn from_u64(n: u64) -> f64 {
        n as f64
    }
    fn as_f64(&self) -> f64 {
        *self
    }
    fn to_rational(&self) -> Option<Rational> {
        Rational::from_float(*self)
    }
    fn to_json(&self) -> Value {
        serde_json::Number::from_f64(*self)
            .map(Value::Number)
            .unwrap_or_else(|| Value::String(self.to_string()))
    }
    fn show(&self) -> String {
        let s = format!("{self}");
        if s.len() > 12 {
            format!("{self:.6e}")
        } else {
            s
        }
    }
    /// The tolerance is relative to the magnitudes: `tol · max(1, |a|, |b|)`.
    fn leq(&self, other: &f64, tol: f64) -> Tri {
        let t = tol * 1f64.max(self.abs()).max(other.abs());
        if self == other || *self <= *other - t {
            Tri::True
        } else if *self > *other + t {
            Tri::False
        } else {
            Tri::Unknown
        }
    }
}

impl Scalar for Rational {
    const EXACT: bool = true;
    const MODE: &'static str = "exact";
    fn from_num(n: &Num) -> Rational {
        match n {
            Num::Exact(r) => r.clone(),
            // Only reached if an f64 is forced into exact mode; floats are dyadic rationals.
            Num::Float(f) => Rational::from_float(*f).unwrap_or_else(Rational::zero),
        }
    }
    fn from_u64(n: u64) -> Rational {
        Rational::from_integer(BigInt::from(n))
    }
    fn as_f64(&self) -> f64 {
        rational_to_f64(self)
    }
    fn to_rational(&self) -> Option<Rational> {
        Some(self.clone())
    }
    fn to_json(&self) -> Value {
        Value::String(fmt_rational(self))
    }
    fn show(&self) -> String {
        fmt_rational(self)
    }
    fn leq(&self, other: &Rational, _tol: f64) -> Tri {
        Tri::from_bool(self <= other)
    }
}

/// Solves `A x = b` by Gaussian elimination with partial pivoting (exact for rationals); `None`
/// when `A` is singular.
pub fn linear_solve<S: Scalar>(mut a: Vec<Vec<S>>, mut b: Vec<S>) -> Option<Vec<S>> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| {
            a[i][col]
                .abs()
                .partial_cmp(&a[j][col].abs())
                .unwrap_or(std::cmp::Ordering::Equal)
        })?;
        if a[piv][col] == S::zero() {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..n {
            if a[row][col] == S::zero() {
                continue;
            }
            let f = a[row][col].clone() / a[col][col].clone();
            for k in col..n {
                let v = f.clone() * a[col][k].clone();
                a[row][k] = a[row][k].clone() - v;
            }
            let v = f * b[col].clone();
            b[row] = b[row].clone() - v;
        }
    }
    let mut x = vec![S::zero(); n];
    for row in (0..n).rev() {
        let mut acc = b[row].clone();
        for k in row + 1..n {
            acc = acc - a[row][k].clone() * x[k].clone();
        }
        x[row] = acc / a[row][row].clone();
    }
    Some(x)
}

/// Serialises a scalar through [`Scalar::to_json`] (for `#[serde(serialize_with)]`).
pub fn ser<S: Scalar, Se: serde::Serializer>(v: &S, s: Se) -> Result<Se::Ok, Se::Error> {
    serde::Serialize::serialize(&v.to_json(), s)
}

/// Serialises an optional scalar.
pub fn ser_opt<S: Scalar, Se: serde::Serializer>(
    v: &Option<S>,
    s: Se,
) -> Result<Se::Ok, Se::Error> {
    serde::Serialize::serialize(&v.as_ref().map(|x| x.to_json()), s)
}

/// A slice of scalars that serialises as the list of their [`Scalar::to_json`] forms, one at a
/// time, so that a serialiser that keeps only part of a list converts only that part.
pub struct Scalars<'a, S>(pub &'a [S]);

impl<S: Scalar> serde::Serialize for Scalars<'_, S> {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> Result<Se::Ok, Se::Error> {
        struct One<'a, S>(&'a S);
        impl<S: Scalar> serde::Serialize for One<'_, S> {
            fn serialize<Se: serde::Serializer>(&self, s: Se) -> Result<Se::Ok, Se::Error> {
                self.0.to_json().serialize(s)
            }
        }
        s.collect_seq(self.0.iter().map(One))
    }
}

/// Serialises a slice of scalars.
pub fn ser_vec<S: Scalar, Se: serde::Serializer>(v: &[S], s: Se) -> Result<Se::Ok, Se::Error> {
    serde::Serialize::serialize(&Scalars(v), s)
}

/// Serialises an optional vector of scalars.
pub fn ser_opt_vec<S: Scalar, Se: serde::Serializer>(
    v: &Option<Vec<S>>,
    s: Se,
) -> Result<Se::Ok, Se::Error> {
    serde::Serialize::serialize(&v.as_deref().map(Scalars), s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rationals_and_decimals() {
        assert_eq!(fmt_rational(&parse_rational("6/8").unwrap()), "3/4");
        assert_eq!(fmt_rational(&parse_rational("-0.125").unwrap()), "-1/8");
        assert_eq!(fmt_rational(&parse_rational("7").unwrap()), "7");
        assert_eq!(fmt_rational(&parse_rational(".5").unwrap()), "1/2");
        assert!(parse_rational("1/0").is_err());
        assert!(parse_rational("abc").is_err());
        assert!(parse_rational("1.2.3").is_err());
        assert!(parse_rational("").is_err());
    }

    #[test]
    fn float_comparisons_are_three_valued() {
        assert_eq!(1.0f64.leq(&2.0, 1e-9), Tri::True);
        assert_eq!(2.0f64.leq(&1.0, 1e-9), Tri::False);
        assert_eq!((0.1f64 + 0.2).leq(&0.3, 1e-9), Tri::Unknown);
        assert_eq!(0.3f64.leq(&0.3, 1e-9), Tri::True);
        assert_eq!(0.3f64.leq(&(0.1 + 0.2), 1e-9), Tri::Unknown);
        assert_eq!(0.3f64.leq(&0.3, 0.0), Tri::True);
    }

    #[test]
    fn identities_compare_with_a_relative_tolerance() {
        assert_eq!((0.1f64 + 0.2).identity_eq(&0.3, 1e-9), Tri::True);
        assert_eq!(1e12f64.identity_eq(&(1e12 + 1.0), 1e-9), Tri::True);
        assert_eq!(1.0f64.identity_eq(&1.001, 1e-9), Tri::Unknown);
        // The comparison tolerance scales with the magnitudes.
        assert_eq!(
            (-270999999.9999999f64).leq(&-270999999.99999994, 1e-9),
            Tri::Unknown
        );
        let (a, b) = (
            parse_rational("1/3").unwrap(),
            parse_rational("333333333/1000000000").unwrap(),
        );
        assert_eq!(a.identity_eq(&b, 1e-3), Tri::False);
    }

    #[test]
    fn tri_logic() {
        assert_eq!(Tri::True.implies(Tri::False), Tri::False);
        assert_eq!(Tri::False.implies(Tri::Unknown), Tri::True);
        assert_eq!(Tri::Unknown.and(Tri::False), Tri::False);
        assert_eq!(Tri::Unknown.or(Tri::True), Tri::True);
    }
}
