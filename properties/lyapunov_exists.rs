//! `def3.exists` (Definition 3, Eq. 3: does any policy satisfy it?) against brute force: every
//! deterministic policy of a tiny instance is tried, and every two-action mixture on a grid of
//! weights; the fixed point must agree with the first and never contradict the second. On f64
//! instances, against the same instance converted to its rationals and decided in rational
//! arithmetic throughout: every field equal.

use crate::r#gen::{self as g, Shape};
use luc::mdp::{Instance, Policy, dataset_states, zeta_pi};
use luc::num::{Rational, Tri, rational_to_f64};
use luc::theory::lyapunov::check_lyapunov;
use luc::theory::lyapunov_exists::{check_exists, check_on_rationals};
use num_traits::{One, Zero};
use proptest::prelude::*;

fn d_of(inst: &Instance<Rational>) -> Vec<usize> {
    dataset_states(inst.mdp.n_states, &inst.dataset, inst.dataset_states)
}

fn is_lyapunov(inst: &Instance<Rational>, pi: &Policy<Rational>) -> bool {
    let c = g::threshold(inst);
    let zp = zeta_pi(pi, &inst.zeta, inst.mdp.n_states);
    check_lyapunov(&inst.mdp, pi, &zp, &c, &d_of(inst), 0.0).lyapunov == Tri::True
}

/// Every deterministic policy (`|A|^|S|` of them), tried through the Def. 3 checker.
fn some_deterministic(inst: &Instance<Rational>) -> bool {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let total = m.pow(n as u32);
    (0..total).any(|mut k| {
        let actions: Vec<usize> = (0..n)
            .map(|_| {
                let a = k % m;
                k /= m;
                a
            })
            .collect();
        is_lyapunov(inst, &Policy::deterministic(m, &actions))
    })
}

/// Policies mixing at most two actions per state with weights in {1/4, 1/2, 3/4} at the states
/// of D, the least uncertain action elsewhere: a brute-force search for a stochastic witness.
fn some_mixture(inst: &Instance<Rational>) -> bool {
    let (n, m) = (inst.mdp.n_states, inst.mdp.n_actions);
    let d = d_of(inst);
    // Per state, its options: (a, b, weight on b).
    let weights = [g::q(1, 4), g::q(1, 2), g::q(3, 4)];
    let options: Vec<Vec<(usize, usize, Rational)>> = (0..n)
        .map(|s| {
            if d.binary_search(&s).is_err() {
                let best = (0..m)
                    .min_by(|&a, &b| inst.zeta[s * m + a].cmp(&inst.zeta[s * m + b]))
                    .unwrap();
                return vec![(best, best, Rational::zero())];
            }
            let mut v: Vec<(usize, usize, Rational)> =
                (0..m).map(|a| (a, a, Rational::zero())).collect();
            for a in 0..m {
                for b in a + 1..m {
                    for w in &weights {
                        v.push((a, b, w.clone()));
                    }
                }
            }
            v
        })
        .collect();
    let total: usize = options.iter().map(|o| o.len()).product();
    (0..total).any(|mut k| {
        let mut probs = vec![Rational::zero(); n * m];
        for s in 0..n {
            let (a, b, w) = &options[s][k % options[s].len()];
            k /= options[s].len();
            if a == b {
                probs[s * m + a] = Rational::one();
            } else {
                probs[s * m + b] = w.clone();
                probs[s * m + a] = Rational::one() - w;
            }
        }
        is_lyapunov(
            inst,
            &Policy {
                n_actions: m,
                probs,
            },
        )
    })
}

/// The ζ values and thresholds of the f64 instances, indexed by the generator's value in
/// `{0, 1/4, 1/2, 3/4, 1}` (so that ties stay ties): those values themselves; values that are not
/// dyadic; −0, the least subnormal and values far apart (a mixture's weight `(v − lo)/(hi − lo)`
/// may round to 0); NaN and ±∞ (which the conversion reads as 0, and with them −0 and 0 tie).
const F64_ZVALS: [[f64; 5]; 4] = [
    [0.0, 0.25, 0.5, 0.75, 1.0],
    [0.0, 0.1, 0.3, 0.7, 1.0],
    [-0.0, 5e-324, 1e-300, 0.1, 1e300],
    [f64::NAN, -0.0, f64::INFINITY, 0.5, f64::NEG_INFINITY],
];

/// A generated instance in f64 with each ζ value and the threshold replaced by its entry of
/// `F64_ZVALS[table]`.
fn f64_instance(inst: &Instance<Rational>, table: usize) -> Instance<f64> {
    let grid = [0.0, 0.25, 0.5, 0.75, 1.0];
    let map = |x: f64| F64_ZVALS[table][grid.iter().position(|&y| y == x).unwrap()];
    let mut fi = g::to_f64(inst);
    for z in &mut fi.zeta {
        *z = map(*z);
    }
    fi.threshold = fi.threshold.map(map);
    fi
}

proptest! {
    #![proptest_config(g::config("properties/regressions/lyapunov_exists.txt", 128))]

    /// On f64, `check_exists` compares doubles and forms rationals only for the weights of
    /// mixtures; it must give what deciding the instance's rationals gives (the conversion of
    /// every number, the exact fixed point and replay, the witness rounded back), field by field:
    /// verdicts, witness bits, replay, blocking states, rounds and reasons.
    #[test]
    fn def3_exists_f64_equals_its_rationals(
        case in g::mixed(Shape::small()),
        table in 0..F64_ZVALS.len(),
    ) {
        let fi = f64_instance(&case.0, table);
        let d = dataset_states(fi.mdp.n_states, &fi.dataset, fi.dataset_states);
        let c = fi.threshold.unwrap();
        let fast = check_exists(&fi.mdp, &fi.zeta, &c, &d, 1e-9);
        let exact = check_on_rationals(&fi.mdp, &fi.zeta, &c, &d);
        // Debug prints every double exactly (−0 included), so equal text is equal fields.
        prop_assert_eq!(format!("{fast:?}"), format!("{exact:?}"));
        prop_assert_eq!(
            serde_json::to_string(&fast).unwrap(),
            serde_json::to_string(&exact).unwrap()
        );
    }

    /// A finite double other than −0 is its rational rounded to the nearest double: the numbers
    /// in the blocking reasons of an f64 instance are printed from the doubles the fixed point
    /// compares, where the conversion printed them from their rationals.
    #[test]
    fn a_double_is_its_rational_rounded(bits in any::<u64>()) {
        let x = f64::from_bits(bits);
        prop_assume!(x.is_finite() && x.to_bits() != (-0.0f64).to_bits());
        let back = rational_to_f64(&Rational::from_float(x).unwrap());
        prop_assert_eq!(back.to_bits(), x.to_bits());
    }

    /// The deterministic fixed point equals the enumeration of every deterministic policy; the
    /// stochastic one is implied by it, never contradicted by a grid of mixtures, and its
    /// witness is Lyapunov.
    #[test]
    fn def3_exists_agrees_with_brute_force(case in g::instances(Shape::tiny())) {
        let inst = &case.0;
        let d = d_of(inst);
        let v = check_exists(&inst.mdp, &inst.zeta, &g::threshold(inst), &d, 0.0);
        prop_assert_eq!(v.exists_deterministic, Tri::from_bool(some_deterministic(inst)));
        prop_assert_ne!(v.exists, Tri::Unknown);
        if v.exists_deterministic == Tri::True {
            prop_assert_eq!(v.exists, Tri::True);
        }
        if v.exists == Tri::False {
            prop_assert!(!some_mixture(inst), "the grid found a Lyapunov mixture");
            prop_assert!(!v.blocking.is_empty());
        } else {
            let w = v.witness.clone().unwrap();
            prop_assert_eq!(v.witness_lyapunov, Tri::True);
            let pi = Policy { n_actions: inst.mdp.n_actions, probs: w };
            prop_assert!(is_lyapunov(inst, &pi), "the witness is not Lyapunov");
        }
    }

    /// In f64 the verdict never contradicts the exact one.
    #[test]
    fn def3_exists_f64_agrees_with_exact(case in g::instances(Shape::small())) {
        let inst = &case.0;
        let d = d_of(inst);
        let e = check_exists(&inst.mdp, &inst.zeta, &g::threshold(inst), &d, 0.0);
        let fi = g::to_f64(inst);
        let c = fi.threshold.unwrap();
        let f = check_exists(&fi.mdp, &fi.zeta, &c, &d, 1e-9);
        for (x, y) in [(e.exists, f.exists), (e.exists_deterministic, f.exists_deterministic)] {
            prop_assert!(y == x || y == Tri::Unknown, "exact {:?}, f64 {:?}", x, y);
        }
    }
}

/// The doubles at the ends of the range, where a random bit pattern seldom lands.
#[test]
fn the_extreme_doubles_are_their_rationals_rounded() {
    let sub = f64::from_bits(1);
    for x in [
        0.0,
        sub,
        -sub,
        f64::from_bits(0x000f_ffff_ffff_ffff),
        f64::MIN_POSITIVE,
        1.0 - f64::EPSILON / 2.0,
        1.0 + f64::EPSILON,
        f64::MAX,
        f64::MIN,
    ] {
        let back = rational_to_f64(&Rational::from_float(x).unwrap());
        assert_eq!(back.to_bits(), x.to_bits(), "{x:e}");
    }
}

/// Only a mixture is Lyapunov: at the data state `s` (c = 1/2), `a1` has ζ = 1 > c and leads to
/// `t` (min ζ 2/5), `a2` has ζ = 0 and leads to `u` (min ζ 1/10 > 0). No deterministic policy
/// satisfies Def. 3, but `p·a1 + (1−p)·a2` does for every p ∈ [2/5, 1/2]; the checker finds
/// the least uncertain one, p = 2/5.
#[test]
fn def3_exists_needs_a_mixture() {
    let text = r#"{"format":"luc-mdp/1","gamma":"1/2","states":["s","t","u"],"actions":["a1","a2"],
        "next":[["t","u"],["t","t"],["u","u"]],"dataset":[["s","a1","0","t"]],
        "zeta":[["1","0"],["2/5","2/5"],["1/10","1/10"]],
        "policy":[["1","0"],["1","0"],["1","0"]],"threshold":"1/2"}"#;
    let inst = match luc::fixture::parse(text, "mix", "mix").unwrap() {
        luc::fixture::AnyInstance::Exact(i) => i,
        _ => unreachable!(),
    };
    let v = check_exists(
        &inst.mdp,
        &inst.zeta,
        &g::threshold(&inst),
        &d_of(&inst),
        0.0,
    );
    assert_eq!(v.exists_deterministic, Tri::False);
    assert_eq!(v.exists, Tri::True);
    let w = v.witness.unwrap();
    assert_eq!((w[0].clone(), w[1].clone()), (g::q(2, 5), g::q(3, 5)));
    assert_eq!(v.witness_lyapunov, Tri::True);
}
