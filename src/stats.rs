//! The confidence statements of the statistical certificate.
//!
//! On a trained deep agent every claim of the exact certificate becomes a proportion or a mean
//! estimated from samples (dataset states, simulator successors, rollouts). This module turns a
//! sample into an interval that holds with a stated confidence, and states the assumptions under
//! which it does ([`Interval::assumptions`]); the report prints them next to each claim.
//!
//! | function | what it bounds | guarantee |
//! |---|---|---|
//! | [`clopper_pearson`] | a proportion k/n | exact: coverage ≥ 1 − δ for every p (conservative) |
//! | [`clopper_pearson_upper`] | a proportion, one-sided | exact, P(p ≤ bound) ≥ 1 − δ |
//! | [`wilson`] | a proportion | approximate (normal score test); no coverage guarantee |
//! | [`hoeffding`] | the mean of values in [a, b] | exact for every distribution on [a, b] |
//! | [`empirical_bernstein`] | the mean of values in [a, b] | exact (Maurer & Pontil 2009, Thm. 4) |
//! | [`clopper_pearson_lower`] | a proportion, one-sided | exact, P(p ≥ bound) ≥ 1 − δ |
//! | [`trials_for_zero_violations`], [`trials_for_width`] | the sample size of a plan | exact (Clopper–Pearson), Hoeffding |
//! | [`mcnemar_exact`] | paired binary outcomes | exact binomial test on the discordant pairs (McNemar 1947) |
//! | [`paired_t_interval`], [`welch_interval`] | a mean paired difference; a difference of two independent means | Student's t; Welch–Satterthwaite (approximate for non-normal values) |
//!
//! The special functions are statrs's (the regularised incomplete beta function and the normal
//! quantile); the Clopper–Pearson endpoints are found by bisection on the binomial tail itself, so
//! that each endpoint is, to 1e-15, the p at which that tail equals δ/2.

use crate::error::{Error, Result};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};
use statrs::function::beta::beta_reg;

/// A two-sided (or, with `lo` or `hi` at the range's end, one-sided) confidence interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// The point estimate (the sample proportion or mean).
    pub estimate: f64,
    pub lo: f64,
    pub hi: f64,
    /// 1 − δ.
    pub confidence: f64,
    /// `clopper-pearson`, `clopper-pearson-upper`, `clopper-pearson-lower`, `wilson`, `hoeffding`,
    /// `empirical-bernstein`, `student-t-paired` or `welch`.
    pub method: &'static str,
    /// The sample size.
    pub n: u64,
}

impl Interval {
    /// What must be true of the sample for the stated confidence to hold.
    pub fn assumptions(&self) -> &'static str {
        match self.method {
            "clopper-pearson" | "clopper-pearson-upper" | "clopper-pearson-lower" => {
                "n independent Bernoulli trials with one common success probability"
            }
            "wilson" => {
                "n independent Bernoulli trials with one common success probability; the normal \
                 approximation to the score statistic (coverage can fall below the nominal level)"
            }
            "hoeffding" | "empirical-bernstein" => {
                "n independent, identically distributed values, each within the stated range"
            }
            "student-t-paired" => {
                "n independent pairs whose differences share one normal distribution (otherwise \
                 the coverage is approximate, by the central limit theorem)"
            }
            "welch" => {
                "two independent samples, each of independent values from one normal distribution \
                 of its own mean and variance; the Welch–Satterthwaite degrees of freedom make the \
                 coverage approximate even then"
            }
            _ => "",
        }
    }
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

fn delta_of(confidence: f64) -> Result<f64> {
    if confidence.is_finite() && confidence > 0.0 && confidence < 1.0 {
        Ok(1.0 - confidence)
    } else {
        Err(Error::Usage(format!(
            "confidence: {confidence} is not in (0, 1)"
        )))
    }
}

fn check_counts(k: u64, n: u64) -> Result<()> {
    if n == 0 {
        return Err(Error::Usage("n: no trials (the sample is empty)".into()));
    }
    if k > n {
        return Err(Error::Usage(format!("k: {k} successes in {n} trials")));
    }
    Ok(())
}

/// The p in [0, 1] at which the monotone `f` crosses `target`, by bisection to machine precision.
/// `increasing` says which way `f` goes.
fn bisect(f: impl Fn(f64) -> f64, target: f64, increasing: bool) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if (f(mid) < target) == increasing {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// P(X ≥ k) for X ~ Binomial(n, p): the regularised incomplete beta function I_p(k, n − k + 1).
pub fn binomial_sf(k: u64, n: u64, p: f64) -> f64 {
    if k == 0 {
        1.0
    } else if k > n {
        0.0
    } else {
        beta_reg(k as f64, (n - k + 1) as f64, p.clamp(0.0, 1.0))
    }
}

/// The p at which P(X ≥ k | p) = α (0 when k = 0): the Clopper–Pearson lower tail bound.
fn cp_lower(k: u64, n: u64, alpha: f64) -> f64 {
    if k == 0 {
        0.0
    } else {
        bisect(|p| binomial_sf(k, n, p), alpha, true)
    }
}

/// The p at which P(X ≤ k | p) = α (1 when k = n): the Clopper–Pearson upper tail bound.
fn cp_upper(k: u64, n: u64, alpha: f64) -> f64 {
    if k == n {
        1.0
    } else {
        // P(X ≤ k | p) = 1 − P(X ≥ k + 1 | p), decreasing in p.
        bisect(|p| 1.0 - binomial_sf(k + 1, n, p), alpha, false)
    }
}

/// The exact (Clopper–Pearson 1934) two-sided interval for a binomial proportion, equal tails:
/// `lo` solves P(X ≥ k | lo) = δ/2 (0 when k = 0) and `hi` solves P(X ≤ k | hi) = δ/2 (1 when
/// k = n).
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_counts(k, n)?;
    let (lo, hi) = (cp_lower(k, n, delta / 2.0), cp_upper(k, n, delta / 2.0));
    Ok(Interval {
        estimate: k as f64 / n as f64,
        lo,
        hi,
        confidence,
        method: "clopper-pearson",
        n,
    })
}

/// The exact one-sided upper bound on a binomial proportion (for a violation rate): the p at
/// which P(X ≤ k | p) = δ; P(true rate ≤ bound) ≥ 1 − δ. With k = 0 it is 1 − δ^(1/n) (the "rule
/// of three" is its approximation 3/n at δ = 0.05).
pub fn clopper_pearson_upper(k: u64, n: u64, confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_counts(k, n)?;
    let hi = cp_upper(k, n, delta);
    Ok(Interval {
        estimate: k as f64 / n as f64,
        lo: 0.0,
        hi,
        confidence,
        method: "clopper-pearson-upper",
        n,
    })
}

/// The standard normal quantile z with P(Z ≤ z) = q.
pub fn normal_quantile(q: f64) -> f64 {
    // Normal::standard() cannot fail.
    let z = Normal::standard();
    z.inverse_cdf(q)
}

/// Wilson's (1927) score interval: the p with |p̂ − p| ≤ z·sqrt(p(1 − p)/n), z = Φ⁻¹(1 − δ/2),
/// in closed form (no continuity correction).
pub fn wilson(k: u64, n: u64, confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_counts(k, n)?;
    let z = normal_quantile(1.0 - delta / 2.0);
    let (nf, ph) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let centre = (ph + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = z / (1.0 + z2 / nf) * (ph * (1.0 - ph) / nf + z2 / (4.0 * nf * nf)).sqrt();
    Ok(Interval {
        estimate: ph,
        lo: if k == 0 {
            0.0
        } else {
            (centre - half).max(0.0)
        },
        hi: if k == n {
            1.0
        } else {
            (centre + half).min(1.0)
        },
        confidence,
        method: "wilson",
        n,
    })
}

fn check_range(range: (f64, f64)) -> Result<()> {
    let (a, b) = range;
    if a.is_finite() && b.is_finite() && a < b {
        Ok(())
    } else {
        Err(Error::Usage(format!(
            "range: [{a}, {b}] is not a finite interval"
        )))
    }
}

fn check_samples(samples: &[f64], range: (f64, f64), min: usize) -> Result<()> {
    check_range(range)?;
    if samples.len() < min {
        return Err(Error::Usage(format!(
            "samples: {} given, at least {min} needed",
            samples.len()
        )));
    }
    if let Some((i, x)) = samples
        .iter()
        .enumerate()
        .find(|(_, x)| !(range.0 <= **x && **x <= range.1))
    {
        return Err(Error::Usage(format!(
            "samples[{i}]: {x} is outside the stated range [{}, {}]",
            range.0, range.1
        )));
    }
    Ok(())
}

fn clip(estimate: f64, half: f64, range: (f64, f64)) -> (f64, f64) {
    (
        (estimate - half).max(range.0),
        (estimate + half).min(range.1),
    )
}

/// Hoeffding's (1963) two-sided bound for the mean of n independent values in [a, b]:
/// |mean − μ| ≤ (b − a)·sqrt(ln(2/δ) / (2n)) with probability ≥ 1 − δ (clipped to [a, b]).
pub fn hoeffding(mean: f64, n: u64, range: (f64, f64), confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_range(range)?;
    if n == 0 {
        return Err(Error::Usage("n: no samples".into()));
    }
    if !(range.0 <= mean && mean <= range.1) {
        return Err(Error::Usage(format!(
            "mean: {mean} is outside the stated range [{}, {}]",
            range.0, range.1
        )));
    }
    let half = (range.1 - range.0) * ((2.0 / delta).ln() / (2.0 * n as f64)).sqrt();
    let (lo, hi) = clip(mean, half, range);
    Ok(Interval {
        estimate: mean,
        lo,
        hi,
        confidence,
        method: "hoeffding",
        n,
    })
}

/// The sample mean and the unbiased sample variance (Welford's update).
pub fn mean_variance(samples: &[f64]) -> (f64, f64) {
    let (mut m, mut s) = (0.0f64, 0.0f64);
    for (i, &x) in samples.iter().enumerate() {
        let d = x - m;
        m += d / (i + 1) as f64;
        s += d * (x - m);
    }
    let n = samples.len();
    (m, if n > 1 { s / (n - 1) as f64 } else { 0.0 })
}

/// The empirical-Bernstein bound of Maurer & Pontil (2009, Theorem 4), two-sided: for n ≥ 2
/// independent values in [a, b] with unbiased sample variance V,
/// |mean − μ| ≤ sqrt(2V·ln(4/δ)/n) + 7(b − a)·ln(4/δ) / (3(n − 1)) with probability ≥ 1 − δ
/// (the theorem's one-sided bound applied to each side at δ/2). It is tighter than Hoeffding's
/// when the variance is small, as it is for ζ-margins concentrated near zero.
pub fn empirical_bernstein(
    samples: &[f64],
    range: (f64, f64),
    confidence: f64,
) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_samples(samples, range, 2)?;
    let (mean, var) = mean_variance(samples);
    let n = samples.len() as f64;
    let l = (4.0 / delta).ln();
    let half = (2.0 * var * l / n).sqrt() + 7.0 * (range.1 - range.0) * l / (3.0 * (n - 1.0));
    let (lo, hi) = clip(mean, half, range);
    Ok(Interval {
        estimate: mean,
        lo,
        hi,
        confidence,
        method: "empirical-bernstein",
        n: samples.len() as u64,
    })
}

/// The smallest δ a certificate accepts: the binomial tails are computed in f64 (statrs's
/// regularised incomplete beta), and bisection finds an endpoint whose tail is δ only while δ is
/// well above the tail's rounding error. Below it the bound would print digits it has not got.
pub const MIN_DELTA: f64 = 1e-9;

/// 1 − δ in [1/2, 1 − [`MIN_DELTA`]], or an error naming `option` (the command-line flag).
pub fn check_confidence(confidence: f64, option: &str) -> Result<f64> {
    if confidence.is_finite() && (0.5..=1.0 - MIN_DELTA).contains(&confidence) {
        Ok(1.0 - confidence)
    } else {
        Err(Error::Usage(format!(
            "{option} {confidence}: must be in [0.5, 1 − {MIN_DELTA:e}] (δ = 1 − confidence below \
             {MIN_DELTA:e} is beyond the f64 binomial tails the bounds are computed from)"
        )))
    }
}

/// The exact one-sided lower bound on a binomial proportion: the p at which P(X ≥ k | p) = δ (0
/// when k = 0); P(true rate ≥ bound) ≥ 1 − δ. Together with [`clopper_pearson_upper`] at the
/// same δ it is the two-sided Clopper–Pearson (1934) interval at 1 − 2δ.
pub fn clopper_pearson_lower(k: u64, n: u64, confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_counts(k, n)?;
    let lo = cp_lower(k, n, delta);
    Ok(Interval {
        estimate: k as f64 / n as f64,
        lo,
        hi: 1.0,
        confidence,
        method: "clopper-pearson-lower",
        n,
    })
}

/// The fewest trials n for which zero violations make the one-sided Clopper–Pearson upper bound
/// at 1 − δ at most p: 1 − δ^(1/n) ≤ p, i.e. n = ⌈ln δ / ln(1 − p)⌉ (459 for p = δ = 0.01). The
/// closed form is checked against the bound itself and moved by one where rounding put it on the
/// wrong side.
pub fn trials_for_zero_violations(p: f64, confidence: f64) -> Result<u64> {
    let delta = delta_of(confidence)?;
    if !(p.is_finite() && 0.0 < p && p < 1.0) {
        return Err(Error::Usage(format!("rate: {p} is not in (0, 1)")));
    }
    let mut n = ((delta.ln() / (-p).ln_1p()).ceil() as u64).max(1);
    let upper0 = |n: u64| 1.0 - delta.powf(1.0 / n as f64);
    while upper0(n) > p {
        n += 1;
    }
    while n > 1 && upper0(n - 1) <= p {
        n -= 1;
    }
    Ok(n)
}

/// The most violations k among n trials with which the one-sided upper bound at 1 − δ is still at
/// most p (`None` when even k = 0 is not enough).
pub fn max_violations_supported(n: u64, p: f64, confidence: f64) -> Result<Option<u64>> {
    if n == 0 {
        return Ok(None);
    }
    // The bound increases with k: bisect on k.
    let ok = |k: u64| -> Result<bool> { Ok(clopper_pearson_upper(k, n, confidence)?.hi <= p) };
    if !ok(0)? {
        return Ok(None);
    }
    let (mut lo, mut hi) = (0u64, n);
    while lo < hi {
        let mid = lo + (hi - lo).div_ceil(2);
        if ok(mid)? {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    Ok(Some(lo))
}

/// The trials for an estimate within ±ε of a proportion with confidence 1 − δ whatever the
/// proportion: n = ⌈ln(2/δ) / (2ε²)⌉, the two-sided Hoeffding (1963) bound for values in [0, 1]
/// (for proportions, Okamoto 1959), the sample size of PRISM's APMC method.
pub fn trials_for_width(width: f64, confidence: f64) -> Result<u64> {
    let delta = delta_of(confidence)?;
    if !(width.is_finite() && 0.0 < width && width < 1.0) {
        return Err(Error::Usage(format!("width: {width} is not in (0, 1)")));
    }
    Ok(((2.0 / delta).ln() / (2.0 * width * width)).ceil() as u64)
}

/// Student's t quantile: the t with P(T ≤ t) = q for T with `df` degrees of freedom (statrs's
/// inverse of the regularised incomplete beta function). `df` must be finite and positive and q
/// in (0, 1).
pub fn t_quantile(q: f64, df: f64) -> Result<f64> {
    if !(q > 0.0 && q < 1.0) {
        return Err(Error::Usage(format!("q: {q} is not in (0, 1)")));
    }
    let t = statrs::distribution::StudentsT::new(0.0, 1.0, df)
        .map_err(|_| Error::Usage(format!("df: {df} degrees of freedom (need finite, > 0)")))?;
    Ok(t.inverse_cdf(q))
}

fn check_finite(name: &str, xs: &[f64], min: usize) -> Result<()> {
    if xs.len() < min {
        return Err(Error::Usage(format!(
            "{name}: {} given, at least {min} needed",
            xs.len()
        )));
    }
    if let Some((i, x)) = xs.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(Error::Usage(format!("{name}[{i}]: {x} is not finite")));
    }
    Ok(())
}

/// The exact two-sided McNemar test of "the two paired binary outcomes have the same
/// probability" from the discordant pairs alone: `b` pairs with the outcome in the first member
/// only, `c` in the second only. McNemar (1947), "Note on the sampling error of the difference
/// between correlated proportions or percentages", Psychometrika 12:153–157, gave the
/// chi-square statistic (b − c)²/(b + c); its exact conditional form, as in Fagerland, Lydersen
/// & Laake (2013), "The McNemar test for binary matched-pairs data: mid-p and asymptotic are
/// better than exact conditional", BMC Med. Res. Methodol. 13:91, eq. (1), conditions on
/// n = b + c, under which b ~ Binomial(n, 1/2), and doubles the smaller tail:
/// p = min(1, 2·P(X ≤ min(b, c))). It is exactly 1 when 2·min(b, c) + 1 ≥ n (then
/// P(X ≤ min(b, c)) ≥ 1/2), with no discordant pair included. Otherwise the tail is computed as
/// P(X ≥ n − k) = I_{1/2}(n − k, k + 1), k = min(b, c) (symmetry at 1/2), so a small p keeps its
/// relative precision instead of being 1 minus a number close to 1.
pub fn mcnemar_exact(b: u64, c: u64) -> f64 {
    let k = b.min(c) as f64;
    let n = b as f64 + c as f64;
    if 2.0 * k + 1.0 >= n {
        return 1.0;
    }
    (2.0 * beta_reg(n - k, k + 1.0, 0.5)).min(1.0)
}

/// Student's (1908) t interval, "The probable error of a mean", Biometrika 6:1–25, for the mean
/// of paired differences d_1 … d_n (n ≥ 2): d̄ ± t_{1 − δ/2, n − 1}·s/√n, s the unbiased sample
/// standard deviation. Its coverage is exact when the differences are independent draws of one
/// normal distribution and approximate otherwise (by the central limit theorem, as n grows).
/// When every difference is the same, s = 0 and the interval is the single point d̄.
/// `method`: `student-t-paired`; `n`: the number of pairs.
pub fn paired_t_interval(diffs: &[f64], confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_finite("diffs", diffs, 2)?;
    let (mean, var) = mean_variance(diffs);
    let n = diffs.len() as f64;
    let half = t_quantile(1.0 - delta / 2.0, n - 1.0)? * (var / n).sqrt();
    Ok(Interval {
        estimate: mean,
        lo: mean - half,
        hi: mean + half,
        confidence,
        method: "student-t-paired",
        n: diffs.len() as u64,
    })
}

/// The Welch–Satterthwaite degrees of freedom of [`welch_interval`]:
/// ν = (v_x/n_x + v_y/n_y)² / ((v_x/n_x)²/(n_x − 1) + (v_y/n_y)²/(n_y − 1)), v the unbiased
/// sample variances (Satterthwaite 1946, "An approximate distribution of estimates of variance
/// components", Biometrics Bulletin 2:110–114; Welch 1947, below). None when a sample has fewer
/// than 2 values or both variances are 0 (ν is then 0/0).
pub fn welch_df(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() < 2 || y.len() < 2 {
        return None;
    }
    let (_, vx) = mean_variance(x);
    let (_, vy) = mean_variance(y);
    let (ax, ay) = (vx / x.len() as f64, vy / y.len() as f64);
    let den = ax * ax / (x.len() - 1) as f64 + ay * ay / (y.len() - 1) as f64;
    let df = (ax + ay) * (ax + ay) / den;
    (den > 0.0 && df.is_finite()).then_some(df)
}

/// Welch's (1947) interval, "The generalization of 'Student's' problem when several different
/// population variances are involved", Biometrika 34:28–35, for the difference μ_x − μ_y of the
/// means of two independent samples (each of at least 2 values):
/// x̄ − ȳ ± t_{1 − δ/2, ν}·sqrt(v_x/n_x + v_y/n_y), ν from [`welch_df`]. The variances need not
/// be equal. The coverage is approximate even for normal samples (ν is Satterthwaite's
/// approximation) and for other distributions approximate by the central limit theorem. When both
/// samples have zero variance the interval is the single point x̄ − ȳ. `method`: `welch`; `n`:
/// n_x + n_y.
pub fn welch_interval(x: &[f64], y: &[f64], confidence: f64) -> Result<Interval> {
    let delta = delta_of(confidence)?;
    check_finite("x", x, 2)?;
    check_finite("y", y, 2)?;
    let (mx, vx) = mean_variance(x);
    let (my, vy) = mean_variance(y);
    let se = (vx / x.len() as f64 + vy / y.len() as f64).sqrt();
    let half = match welch_df(x, y) {
        Some(df) => t_quantile(1.0 - delta / 2.0, df)? * se,
        None => 0.0,
    };
    let d = mx - my;
    Ok(Interval {
        estimate: d,
        lo: d - half,
        hi: d + half,
        confidence,
        method: "welch",
        n: (x.len() + y.len()) as u64,
    })
}

/// What `luc certify --plan` prints: the trials a zero-violation `supported` verdict needs at p
/// and 1 − δ (one-sided Clopper–Pearson), how many violations larger samples tolerate, and with a
/// width ε the trials for a rate estimate within ±ε (Hoeffding/Okamoto). Fields are in
/// alphabetical order, the order of its JSON.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub confidence: f64,
    /// δ, rounded to 12 decimals for display.
    pub delta: f64,
    pub larger_samples: Vec<Tolerated>,
    pub rate: f64,
    pub rule: &'static str,
    pub trials_for_width: Option<u64>,
    pub trials_needed: u64,
    pub width: Option<f64>,
    pub width_rule: Option<&'static str>,
}

/// How many violations `trials` trials tolerate for a `supported` verdict (none: not even zero).
#[derive(Clone, Debug, Serialize)]
pub struct Tolerated {
    pub max_violations_supported: Option<u64>,
    pub trials: u64,
}

impl Plan {
    /// The plan at rate p = `rate` and `confidence`, with an optional half-width ε; every value
    /// is checked, the error naming its option.
    pub fn new(rate: f64, confidence: f64, width: Option<f64>) -> Result<Plan> {
        let delta = check_confidence(confidence, "--confidence")?;
        let delta = (delta * 1e12).round() / 1e12;
        if !(rate.is_finite() && rate > 0.0 && rate < 1.0) {
            return Err(Error::Usage(format!("--rate {rate}: must be in (0, 1)")));
        }
        if let Some(w) = width
            && !(w.is_finite() && w > 0.0 && w < 1.0)
        {
            return Err(Error::Usage(format!("--width {w}: must be in (0, 1)")));
        }
        let n = trials_for_zero_violations(rate, confidence)?;
        let larger_samples = [1u64, 2, 5, 10]
            .iter()
            .map(|&m| {
                Ok(Tolerated {
                    max_violations_supported: max_violations_supported(m * n, rate, confidence)?,
                    trials: m * n,
                })
            })
            .collect::<Result<_>>()?;
        Ok(Plan {
            confidence,
            delta,
            larger_samples,
            rate,
            rule: "supported when the one-sided Clopper–Pearson upper bound at 1 − δ on the violation rate is ≤ p; with zero violations in n trials it is 1 − δ^(1/n), so n = ⌈ln δ / ln(1 − p)⌉",
            trials_for_width: width.map(|w| trials_for_width(w, confidence)).transpose()?,
            trials_needed: n,
            width,
            width_rule: width.map(|_| "an estimate of the rate within ±ε with confidence 1 − δ whatever the rate: n = ⌈ln(2/δ) / (2ε²)⌉ (Hoeffding 1963; Okamoto 1959)"),
        })
    }

    /// The plan in words.
    pub fn markdown(&self) -> String {
        let (rate, confidence, delta, n) =
            (self.rate, self.confidence, self.delta, self.trials_needed);
        let mut s = format!(
            "A zero-violation `supported` verdict at p = {rate}, confidence {confidence} (δ = {delta}) needs {n} trials (one-sided Clopper–Pearson: n = ⌈ln δ / ln(1 − p)⌉).\n"
        );
        for t in &self.larger_samples {
            let m = match t.max_violations_supported {
                Some(m) => m.to_string(),
                None => "null".to_string(),
            };
            s += &format!(
                "- {} trials: supported with at most {m} violations\n",
                t.trials
            );
        }
        if let (Some(w), Some(m)) = (self.width, self.trials_for_width) {
            s += &format!(
                "An estimate within ±{w} at confidence {confidence} needs {m} trials (Hoeffding/Okamoto: ⌈ln(2/δ) / (2ε²)⌉).\n"
            );
        }
        s += "In `luc certify` the trials are the dataset states (--states) for Def. 3, and the rollouts (--rollouts) for Def. 2 and the closed loop.\n";
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::function::factorial::ln_binomial;

    /// P(X = k) for X ~ Binomial(n, p), by its formula (the brute-force peer of beta_reg).
    fn pmf(k: u64, n: u64, p: f64) -> f64 {
        if p == 0.0 {
            return (k == 0) as u8 as f64;
        }
        if p == 1.0 {
            return (k == n) as u8 as f64;
        }
        (ln_binomial(n, k) + k as f64 * p.ln() + (n - k) as f64 * (1.0 - p).ln()).exp()
    }

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b} (tol {tol})");
    }

    /// Newcombe (1998), "Two-sided confidence intervals for the single proportion", Stat. Med.
    /// 17:857–872, Table II: methods 3 (Wilson score) and 5 (Clopper–Pearson), 95%, to 4 places.
    #[test]
    fn newcombe_table_ii() {
        let rows = [
            (81, 263, (0.2553, 0.3662), (0.2527, 0.3676)),
            (15, 148, (0.0624, 0.1605), (0.0578, 0.1617)),
            (0, 20, (0.0, 0.1611), (0.0, 0.1684)),
            (1, 29, (0.0061, 0.1718), (0.0009, 0.1776)),
        ];
        for (k, n, w, cp) in rows {
            let wi = wilson(k, n, 0.95).unwrap();
            close(wi.lo, w.0, 5e-5);
            close(wi.hi, w.1, 5e-5);
            let c = clopper_pearson(k, n, 0.95).unwrap();
            close(c.lo, cp.0, 5e-5);
            close(c.hi, cp.1, 5e-5);
        }
    }

    /// The closed forms at the ends: k = 0 gives hi = 1 − (δ/2)^(1/n), k = n gives
    /// lo = (δ/2)^(1/n); the one-sided k = 0 bound is 1 − δ^(1/n).
    #[test]
    fn closed_forms_at_the_ends() {
        for n in [1u64, 2, 7, 50, 1000, 100_000] {
            for conf in [0.9, 0.95, 0.999] {
                let d: f64 = 1.0 - conf;
                let c0 = clopper_pearson(0, n, conf).unwrap();
                close(c0.hi, 1.0 - (d / 2.0).powf(1.0 / n as f64), 1e-12);
                let cn = clopper_pearson(n, n, conf).unwrap();
                close(cn.lo, (d / 2.0).powf(1.0 / n as f64), 1e-12);
                let u = clopper_pearson_upper(0, n, conf).unwrap();
                close(u.hi, 1.0 - d.powf(1.0 / n as f64), 1e-12);
            }
        }
        close(normal_quantile(0.975), 1.959_963_984_540_054, 1e-12);
    }

    /// Each endpoint is where the binomial tail, summed term by term, equals δ/2.
    #[test]
    fn endpoints_solve_the_tail_equations_by_brute_force() {
        for n in [1u64, 3, 10, 40, 120] {
            for k in 0..=n {
                let c = clopper_pearson(k, n, 0.95).unwrap();
                if k > 0 {
                    let tail: f64 = (k..=n).map(|j| pmf(j, n, c.lo)).sum();
                    close(tail, 0.025, 1e-9);
                }
                if k < n {
                    let tail: f64 = (0..=k).map(|j| pmf(j, n, c.hi)).sum();
                    close(tail, 0.025, 1e-9);
                }
                let u = clopper_pearson_upper(k, n, 0.9).unwrap();
                if k < n {
                    let tail: f64 = (0..=k).map(|j| pmf(j, n, u.hi)).sum();
                    close(tail, 0.1, 1e-9);
                }
            }
        }
    }

    /// Exact coverage, by summing the binomial pmf over the outcomes whose interval contains p:
    /// at least the confidence for every p on a grid, for Clopper–Pearson (two- and one-sided),
    /// Hoeffding and empirical Bernstein on Bernoulli samples (whose sample variance depends on k
    /// only). Wilson has no such guarantee and is left out.
    #[test]
    fn exact_coverage_on_a_grid() {
        let conf = 0.9;
        for n in [2u64, 5, 13, 30, 60] {
            let cps: Vec<_> = (0..=n)
                .map(|k| clopper_pearson(k, n, conf).unwrap())
                .collect();
            let ups: Vec<_> = (0..=n)
                .map(|k| clopper_pearson_upper(k, n, conf).unwrap())
                .collect();
            let hs: Vec<_> = (0..=n)
                .map(|k| hoeffding(k as f64 / n as f64, n, (0.0, 1.0), conf).unwrap())
                .collect();
            let ebs: Vec<_> = (0..=n)
                .map(|k| {
                    let s: Vec<f64> = (0..n).map(|i| (i < k) as u8 as f64).collect();
                    empirical_bernstein(&s, (0.0, 1.0), conf).unwrap()
                })
                .collect();
            for g in 0..=400 {
                let p = g as f64 / 400.0;
                for (name, set) in [
                    ("cp", &cps),
                    ("upper", &ups),
                    ("hoeffding", &hs),
                    ("eb", &ebs),
                ] {
                    let cov: f64 = (0..=n)
                        .filter(|&k| set[k as usize].contains(p))
                        .map(|k| pmf(k, n, p))
                        .sum();
                    assert!(cov >= conf - 1e-12, "{name} n={n} p={p}: coverage {cov}");
                }
            }
        }
    }

    #[test]
    fn interval_order_and_nesting() {
        for (k, n) in [(0u64, 10u64), (3, 10), (10, 10), (7, 1000)] {
            let a = clopper_pearson(k, n, 0.9).unwrap();
            let b = clopper_pearson(k, n, 0.99).unwrap();
            assert!(b.lo <= a.lo && a.hi <= b.hi);
            assert!(a.lo <= a.estimate && a.estimate <= a.hi);
            let w = wilson(k, n, 0.95).unwrap();
            assert!(w.lo <= w.estimate && w.estimate <= w.hi);
        }
        // Hoeffding by its formula: n = 100, [0, 1], 95%: sqrt(ln 40 / 200).
        let h = hoeffding(0.5, 100, (0.0, 1.0), 0.95).unwrap();
        close(h.hi - 0.5, (40f64.ln() / 200.0).sqrt(), 1e-15);
        // Empirical Bernstein by its formula.
        let s = [0.0, 0.1, 0.2, 0.3, 0.4];
        let e = empirical_bernstein(&s, (0.0, 1.0), 0.9).unwrap();
        let l = 40f64.ln();
        let half = (2.0 * 0.025 * l / 5.0).sqrt() + 7.0 * l / 12.0;
        close(e.estimate, 0.2, 1e-15);
        close(e.hi, (0.2 + half).min(1.0), 1e-12);
        assert_eq!(e.lo, 0.0);
    }

    #[test]
    fn bad_inputs_name_the_parameter() {
        let msg = |r: Result<Interval>| r.unwrap_err().to_string();
        assert!(msg(clopper_pearson(3, 2, 0.9)).starts_with("k:"));
        assert!(msg(clopper_pearson(0, 0, 0.9)).starts_with("n:"));
        assert!(msg(wilson(1, 2, 1.0)).starts_with("confidence:"));
        assert!(msg(hoeffding(2.0, 5, (0.0, 1.0), 0.9)).starts_with("mean:"));
        assert!(msg(hoeffding(0.5, 5, (1.0, 0.0), 0.9)).starts_with("range:"));
        assert!(msg(empirical_bernstein(&[0.5], (0.0, 1.0), 0.9)).starts_with("samples:"));
        assert!(msg(empirical_bernstein(&[0.5, 1.5], (0.0, 1.0), 0.9)).starts_with("samples[1]:"));
        assert!(
            msg(empirical_bernstein(&[0.5, f64::NAN], (0.0, 1.0), 0.9)).starts_with("samples[1]:")
        );
    }

    /// The one-sided bounds at 1 − δ are the ends of the two-sided interval at 1 − 2δ, and the
    /// lower one solves its tail equation.
    #[test]
    fn one_sided_bounds_are_the_two_sided_ends_at_twice_delta() {
        for n in [1u64, 7, 40, 120] {
            for k in 0..=n {
                let two = clopper_pearson(k, n, 0.9).unwrap();
                let lo = clopper_pearson_lower(k, n, 0.95).unwrap();
                let hi = clopper_pearson_upper(k, n, 0.95).unwrap();
                close(lo.lo, two.lo, 1e-12);
                close(hi.hi, two.hi, 1e-12);
                if k > 0 {
                    let tail: f64 = (k..=n).map(|j| pmf(j, n, lo.lo)).sum();
                    close(tail, 0.05, 1e-9);
                }
            }
        }
    }

    /// The planned sample sizes: the 459 for p = δ = 0.01, the closed form's neighbours
    /// on the right sides of p, and Hoeffding's n for a width.
    #[test]
    fn planned_trials() {
        assert_eq!(trials_for_zero_violations(0.01, 0.99).unwrap(), 459);
        assert_eq!(trials_for_zero_violations(0.05, 0.95).unwrap(), 59);
        for (p, c) in [(0.01, 0.99), (0.05, 0.95), (0.001, 0.999), (0.2, 0.6)] {
            let n = trials_for_zero_violations(p, c).unwrap();
            assert!(clopper_pearson_upper(0, n, c).unwrap().hi <= p, "{p} {c}");
            if n > 1 {
                assert!(
                    clopper_pearson_upper(0, n - 1, c).unwrap().hi > p,
                    "{p} {c}"
                );
            }
            assert_eq!(max_violations_supported(n, p, c).unwrap(), Some(0));
            assert_eq!(max_violations_supported(n - 1, p, c).unwrap(), None);
        }
        // 100 trials at p = δ = 0.05: 0 or 1 violation is supported, 2 are not.
        assert_eq!(max_violations_supported(100, 0.05, 0.95).unwrap(), Some(1));
        assert!(clopper_pearson_upper(1, 100, 0.95).unwrap().hi <= 0.05);
        assert!(clopper_pearson_upper(2, 100, 0.95).unwrap().hi > 0.05);
        // ln(2/0.01)/(2·0.01²) = 26491.6.
        assert_eq!(trials_for_width(0.01, 0.99).unwrap(), 26_492);
        assert_eq!(trials_for_width(0.05, 0.95).unwrap(), 738);
        assert!(trials_for_width(0.0, 0.95).is_err());
        assert!(trials_for_zero_violations(1.0, 0.95).is_err());
    }

    #[test]
    fn confidence_is_checked_naming_the_option() {
        assert!(check_confidence(0.95, "--confidence").is_ok());
        for bad in [0.99999999999995, 1.0, 0.4, f64::NAN] {
            let e = check_confidence(bad, "--confidence")
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("--confidence "), "{e}");
        }
        // Every bound works across the accepted range.
        for c in [0.5, 0.9, 0.999_999, 1.0 - MIN_DELTA] {
            for (k, n) in [(0u64, 1u64), (0, 459), (3, 10_000), (100, 100)] {
                let lo = clopper_pearson_lower(k, n, c).unwrap();
                let hi = clopper_pearson_upper(k, n, c).unwrap();
                assert!(lo.lo <= lo.estimate && lo.estimate <= hi.hi, "{c} {k} {n}");
                assert!(hi.hi.is_finite() && lo.lo.is_finite());
            }
        }
    }

    /// McNemar's exact p-value is twice the binomial(b + c, 1/2) tail at min(b, c), summed by
    /// hand, capped at 1.
    #[test]
    fn mcnemar_is_the_doubled_binomial_tail() {
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(3, 3), 1.0);
        // b = 0, c = 5: 2 · (1/2)^5.
        close(mcnemar_exact(0, 5), 2.0 / 32.0, 1e-12);
        for (b, c) in [(1u64, 9u64), (2, 10), (12, 4), (0, 20)] {
            let n = b + c;
            let tail: f64 = (0..=b.min(c)).map(|j| pmf(j, n, 0.5)).sum();
            close(mcnemar_exact(b, c), (2.0 * tail).min(1.0), 1e-12);
            assert_eq!(mcnemar_exact(b, c), mcnemar_exact(c, b));
        }
    }

    /// The exact two-sided p-value by integer arithmetic: 2·Σ_{j ≤ min(b,c)} C(n, j) / 2ⁿ.
    fn mcnemar_brute(b: u64, c: u64) -> f64 {
        let n = b + c;
        let k = b.min(c);
        let mut binom: u128 = 1;
        let mut tail: u128 = 0;
        for j in 0..=k {
            if j > 0 {
                binom = binom * (n - j + 1) as u128 / j as u128;
            }
            tail += binom;
        }
        (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0)
    }

    /// Published values: Fagerland, Lydersen & Laake (2013), Table 1 (Bentur et al.'s airway
    /// hyper-responsiveness data, 1 and 7 discordant pairs): 2·9/256; Armitage & Berry (1994),
    /// "Statistical Methods in Medical Research", 3rd ed., p. 127 (two culture media, 12 and 2
    /// discordant specimens): two-sided P = 0.0129. Then every (b, c) with b + c ≤ 100 against
    /// the integer sum, the symmetry in b and c, and a tail far below 1e-16 kept to relative
    /// precision.
    #[test]
    fn mcnemar_exact_matches_published_and_brute_force_values() {
        close(mcnemar_exact(1, 7), 9.0 / 128.0, 1e-13);
        close(mcnemar_exact(12, 2), 0.0129, 5e-5);
        close(mcnemar_exact(12, 2), 2.0 * 106.0 / 16384.0, 1e-13);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        assert_eq!(mcnemar_exact(4, 5), 1.0);
        assert_eq!(mcnemar_exact(0, 1), 1.0);
        // 2·P(X ≤ 2) for n = 6: 2·22/64, the largest p below 1 at n = 6.
        close(mcnemar_exact(2, 4), 44.0 / 64.0, 1e-13);
        for n in 0..=100u64 {
            for b in 0..=n {
                let (p, q) = (mcnemar_exact(b, n - b), mcnemar_brute(b, n - b));
                assert!((p - q).abs() <= 1e-12 * q, "b={b} c={}: {p} vs {q}", n - b);
                assert_eq!(p, mcnemar_exact(n - b, b));
            }
        }
        // 2·2⁻¹⁰⁰ ≈ 1.6e-30: 1 − P(X ≥ 1) would have given 0.
        let p = mcnemar_exact(0, 100);
        assert!((p / 2f64.powi(-99) - 1.0).abs() < 1e-10, "{p}");
    }

    /// P(T ≤ q) for Student's t with ν degrees of freedom, by Simpson's rule on the density
    /// Γ((ν+1)/2)/(√(νπ)Γ(ν/2))·(1 + t²/ν)^(−(ν+1)/2) over [0, q] (the brute-force peer of the
    /// incomplete beta function).
    fn t_cdf_brute(q: f64, nu: f64) -> f64 {
        use statrs::function::gamma::ln_gamma;
        let c = (ln_gamma((nu + 1.0) / 2.0) - ln_gamma(nu / 2.0)).exp() / (nu * PI).sqrt();
        let f = |t: f64| c * (1.0 + t * t / nu).powf(-(nu + 1.0) / 2.0);
        let m = 20_000;
        let h = q / m as f64;
        let inner: f64 = (1..m)
            .map(|i| f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 })
            .sum();
        0.5 + h / 3.0 * (f(0.0) + inner + f(q))
    }
    use std::f64::consts::PI;

    /// Student's t quantiles to six places, as R's `qt` prints them (and every printed t table to
    /// three): t_{0.975, 2} = 4.302653, t_{0.975, 9} = 2.262157, t_{0.995, 4} = 4.604095; and
    /// every quantile solves P(T ≤ t) = q by direct integration, fractional degrees of freedom
    /// included (Welch's ν).
    #[test]
    fn t_quantiles_match_printed_tables_and_integration() {
        close(t_quantile(0.975, 2.0).unwrap(), 4.302653, 5e-7);
        close(t_quantile(0.975, 9.0).unwrap(), 2.262157, 5e-7);
        close(t_quantile(0.995, 4.0).unwrap(), 4.604095, 5e-7);
        for nu in [1.0, 2.0, 3.5, 9.0, 17.776, 30.0, 200.0] {
            for q in [0.9, 0.95, 0.975, 0.995] {
                let t = t_quantile(q, nu).unwrap();
                close(t_cdf_brute(t, nu), q, 1e-9);
            }
        }
        assert!(
            t_quantile(1.0, 3.0)
                .unwrap_err()
                .to_string()
                .starts_with("q:")
        );
        assert!(
            t_quantile(0.9, 0.0)
                .unwrap_err()
                .to_string()
                .starts_with("df:")
        );
        assert!(
            t_quantile(0.9, f64::NAN)
                .unwrap_err()
                .to_string()
                .starts_with("df:")
        );
    }

    /// Student's (1908) sleep data (Cushny & Peebles' hours of extra sleep under two drugs, ten
    /// patients), as in R's `sleep` data set, whose `t.test` examples print: paired, mean
    /// difference −1.58, 95 % interval [−2.4598858, −0.7001142]; Welch, ν = 17.776, 95 % interval
    /// [−3.3654832, 0.2054832].
    #[test]
    fn t_intervals_reproduce_the_sleep_data_examples() {
        let g1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0];
        let g2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4];
        let d: Vec<f64> = g1.iter().zip(&g2).map(|(a, b)| a - b).collect();
        let p = paired_t_interval(&d, 0.95).unwrap();
        close(p.estimate, -1.58, 1e-12);
        close(p.lo, -2.4598858, 5e-8);
        close(p.hi, -0.7001142, 5e-8);
        assert_eq!((p.n, p.method), (10, "student-t-paired"));
        assert!(!p.assumptions().is_empty());
        let w = welch_interval(&g1, &g2, 0.95).unwrap();
        close(w.estimate, -1.58, 1e-12);
        close(w.lo, -3.3654832, 5e-8);
        close(w.hi, 0.2054832, 5e-8);
        close(welch_df(&g1, &g2).unwrap(), 17.776, 5e-4);
        assert_eq!((w.n, w.method), (20, "welch"));
        assert!(!w.assumptions().is_empty());
    }

    /// The intervals by their formulas on small samples, the degenerate zero-variance case, and
    /// the errors naming the argument.
    #[test]
    fn t_intervals_by_hand_and_their_errors() {
        // d = (1, 2, 3): mean 2, s = 1, half width t_{0.975,2}/√3.
        let p = paired_t_interval(&[1.0, 2.0, 3.0], 0.95).unwrap();
        close(p.hi - 2.0, 4.302652729749462 / 3f64.sqrt(), 1e-9);
        close(2.0 - p.lo, 4.302652729749462 / 3f64.sqrt(), 1e-9);
        // Wider at higher confidence.
        let q = paired_t_interval(&[1.0, 2.0, 3.0], 0.99).unwrap();
        assert!(q.lo < p.lo && p.hi < q.hi);
        // x = (1, 3), y = (0, 0, 0): v_x = 2, v_y = 0, so ν = 1 and the half width is
        // t_{0.975,1}·1 = tan(0.475π).
        let w = welch_interval(&[1.0, 3.0], &[0.0, 0.0, 0.0], 0.95).unwrap();
        close(welch_df(&[1.0, 3.0], &[0.0; 3]).unwrap(), 1.0, 1e-12);
        close(w.estimate, 2.0, 1e-15);
        close(w.hi - 2.0, (0.475 * PI).tan(), 1e-9);
        // Equal values: a point.
        let z = paired_t_interval(&[0.5; 4], 0.9).unwrap();
        assert_eq!((z.lo, z.hi), (0.5, 0.5));
        let z = welch_interval(&[1.0; 3], &[2.0; 2], 0.9).unwrap();
        assert_eq!((z.lo, z.hi), (-1.0, -1.0));
        assert_eq!(welch_df(&[1.0; 3], &[2.0; 2]), None);
        let msg = |r: Result<Interval>| r.unwrap_err().to_string();
        assert!(msg(paired_t_interval(&[1.0], 0.95)).starts_with("diffs:"));
        assert!(msg(paired_t_interval(&[], 0.95)).starts_with("diffs:"));
        assert!(msg(paired_t_interval(&[1.0, f64::NAN], 0.95)).starts_with("diffs[1]:"));
        assert!(msg(paired_t_interval(&[1.0, 2.0], 1.0)).starts_with("confidence:"));
        assert!(msg(welch_interval(&[1.0], &[1.0, 2.0], 0.95)).starts_with("x:"));
        assert!(msg(welch_interval(&[1.0, 2.0], &[f64::INFINITY, 2.0], 0.95)).starts_with("y[0]:"));
        assert!(msg(welch_interval(&[1.0, 2.0], &[1.0, 2.0], f64::NAN)).starts_with("confidence:"));
    }
}
