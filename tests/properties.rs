//! Property tests (proptest) of the mathematical building blocks on both sides.
//!
//! - solver operator (`hjrl::solve::build_operator`, `Operator::backup`): monotone (exactly,
//!   in f64) and a gamma-contraction (up to f64 rounding) on random small 1-2D problems;
//! - interpolation exactness on multilinear functions: the solver's `Lattice::locate`/`interp`
//!   (f64, 1-3D, points inside and outside the box) and the checker's
//!   `verify::interp::hull_on_box` (point boxes: the exact value is contained, compared in
//!   rationals; boxes: the hull contains the function at sampled points of the box);
//! - enclosure soundness of the checker's primitives, against exact rationals
//!   (`BigRational::from_float` is exact): `exact::enclose` (contains, tightest),
//!   `print_upper`/`print_lower` (round the right way, 17 digits), `affine_table`,
//!   `affine_floor_table`, `point_u64`/`point_i64`, and the interval operations the checker
//!   calls (`+ - * /`, `mul_add`, `sqr`, `sqrt`, `exp`, `min`, `max`, `hull`, `mag`, `mig`,
//!   `wid`, `certainly_le`) on random intervals at sampled rational points (ends, midpoint,
//!   sevenths); `exp` against Taylor bounds with remainder;
//! - decimal strings: `Dec::parse` accepts exactly the documented grammar (compared with a
//!   reference recogniser written here on random strings), `to_rational` is the exact value,
//!   `from_rational_exact` round-trips and refuses non-terminating rationals;
//! - the a-posteriori bound ||V - V*|| <= eps / (1 - gamma) for coarse value iterates V on
//!   random contractive problems, V* from policy iteration to 1e-14 (its own residual r*
//!   enters as the slack r* / (1 - gamma)).

use hjrl::format::decimal::Dec;
use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::{Method, Problem};
use hjrl::solve::grid::Lattice;
use hjrl::solve::{self, iterate, SolveOptions};
use hjrl::verify::exact;
use hjrl::verify::interp::hull_on_box;
use hjrl::verify::ival::{self, Ival};
use num_bigint::BigInt;
use num_rational::BigRational as Q;
use num_traits::{One, Signed, ToPrimitive, Zero};
use proptest::prelude::*;
use serde_json::{json, Value};

fn cfg(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn q(v: f64) -> Q {
    Q::from_float(v).expect("finite")
}

fn qi(n: i64) -> Q {
    Q::from_integer(BigInt::from(n))
}

/// rat(lo) <= r <= rat(hi), exactly (infinite ends allowed).
fn contains(x: Ival, r: &Q) -> bool {
    let (lo, hi) = (x.inf(), x.sup());
    let lo_ok = lo == f64::NEG_INFINITY || (lo.is_finite() && q(lo) <= *r);
    let hi_ok = hi == f64::INFINITY || (hi.is_finite() && q(hi) >= *r);
    !x.is_empty() && lo_ok && hi_ok
}

/// A dyadic f64 m 2^e with a 20-bit mantissa (exact, and products stay exact).
fn dyadic() -> impl Strategy<Value = f64> {
    (-(1i64 << 20)..(1i64 << 20), -30i32..30).prop_map(|(m, e)| m as f64 * 2f64.powi(e))
}

/// Any finite f64 of moderate exponent.
fn moderate() -> impl Strategy<Value = f64> {
    (any::<i64>(), -60i32..60).prop_map(|(m, e)| (m >> 11) as f64 * 2f64.powi(e - 52))
}

fn ival_of(a: f64, b: f64) -> Ival {
    ival::from_bounds(a.min(b), a.max(b)).expect("ordered ends")
}

/// Sample points of [a, b]: the ends, the midpoint and two sevenths, as exact rationals.
fn samples(x: Ival) -> Vec<Q> {
    let (a, b) = (q(x.inf()), q(x.sup()));
    let d = &b - &a;
    vec![
        a.clone(),
        b.clone(),
        (&a + &b) / qi(2),
        &a + &d * Q::new(1.into(), 7.into()),
        &a + &d * Q::new(5.into(), 7.into()),
    ]
}

// ----------------------------------------------------------------- problems (solver side)

/// `m / 10^k` as a decimal string.
fn dec(m: i64, k: u32) -> String {
    if m == 0 {
        "0".into()
    } else {
        format!("{m}e-{k}")
    }
}

/// A random 1-2D linear problem (travel cost, infinite horizon, lambda > 0).
fn problem() -> impl Strategy<Value = Value> {
    (
        1usize..=2,
        prop::collection::vec(2u64..=8, 2),
        prop::collection::vec(-20i64..=20, 4),
        prop::collection::vec(-10i64..=10, 2),
        prop::collection::vec(-10i64..=10, 1..=3),
        (5i64..=30, 5i64..=20, 1i64..=15, any::<bool>()),
    )
        .prop_map(|(d, nodes, a, b, acts, (lam, dt, r, avoid))| {
            let a: Vec<Vec<String>> = (0..d)
                .map(|i| (0..d).map(|j| dec(a[i * 2 + j], 1)).collect())
                .collect();
            let b: Vec<Vec<String>> = (0..d).map(|i| vec![dec(b[i], 1)]).collect();
            let axes: Vec<Value> = (0..d)
                .map(|k| json!({"lo": "-1", "hi": "1.5", "nodes": nodes[k]}))
                .collect();
            json!({
                "schema": "hjrl/problem/v1",
                "system": {"kind": "linear", "a": a, "b": b},
                "controls": {"box": {"lo": ["-1"], "hi": ["1"]},
                             "actions": acts.iter().map(|&m| vec![dec(m, 1)]).collect::<Vec<_>>()},
                "cost": {"kind": "travel", "alpha": "1", "radius": dec(r, 1), "coords": [0]},
                "mode": if avoid { "avoid" } else { "reach" },
                "lambda": dec(lam, 1),
                "dt": dec(dt, 2),
                "horizon": "infinite",
                "grid": {"axes": axes, "boundary": "clamp"}
            })
        })
}

fn model(doc: &Value) -> ProblemModel {
    let p: Problem = serde_json::from_value(doc.clone()).expect("parses");
    ProblemModel::from_format(&p, &Limits::default()).expect("valid")
}

/// (T v)_i for every node, the solver's gamma, and max_i |T v - v| (the f64 residual).
fn solver_t(m: &ProblemModel, v: &[f64]) -> (Vec<f64>, f64) {
    fn run<const D: usize>(m: &ProblemModel, v: &[f64]) -> (Vec<f64>, f64) {
        let op = solve::build_operator::<D>(m);
        ((0..v.len()).map(|i| op.backup(v, i).0).collect(), op.gamma)
    }
    match m.dim {
        1 => run::<1>(m, v),
        _ => run::<2>(m, v),
    }
}

fn sup_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(cfg(256))]

    /// V1 <= V2 implies T V1 <= T V2 (exactly: every f64 step is monotone), and
    /// ||T V1 - T V2|| <= gamma ||V1 - V2|| up to rounding.
    #[test]
    fn solver_operator_is_monotone_and_contractive(
        doc in problem(),
        seed in prop::collection::vec((-5.0f64..5.0, 0.0f64..2.0), 64),
    ) {
        let m = model(&doc);
        let n = m.node_count;
        let v1: Vec<f64> = (0..n).map(|i| seed[i % 64].0).collect();
        let v2: Vec<f64> = (0..n).map(|i| seed[i % 64].0 + seed[(i * 7 + 3) % 64].1).collect();
        let (t1, gamma) = solver_t(&m, &v1);
        let (t2, _) = solver_t(&m, &v2);
        for i in 0..n {
            prop_assert!(t1[i] <= t2[i], "node {}: {} > {}\n{}", i, t1[i], t2[i], doc);
        }
        let (din, dout) = (sup_dist(&v1, &v2), sup_dist(&t1, &t2));
        prop_assert!(dout <= gamma * din + 1e-14 * 8.0, "{} > {} * {}\n{}", dout, gamma, din, doc);
    }

    /// The a-posteriori bound: ||V - V*|| <= eps / (1 - gamma) with eps = ||T V - V||.
    #[test]
    fn a_posteriori_bound(doc in problem(), sweeps in 1u64..12) {
        let m = model(&doc);
        let opts = SolveOptions {
            method: Method::PolicyIteration,
            tolerance: 1e-14,
            max_iterations: 20_000,
            f32_output: false,
        };
        let star = solve::solve(&m, &opts, &|_, _| {}).expect("solves");
        let gamma = star.gamma;
        let (t_star, _) = solver_t(&m, &star.values);
        let r_star = sup_dist(&t_star, &star.values);
        prop_assert!(r_star < 1e-12, "V* not converged: residual {}", r_star);
        fn coarse<const D: usize>(m: &ProblemModel, k: u64) -> Vec<f64> {
            let op = solve::build_operator::<D>(m);
            iterate::value_iteration(&op, 0.0, k, &|_, _| {}).values
        }
        let v = if m.dim == 1 { coarse::<1>(&m, sweeps) } else { coarse::<2>(&m, sweeps) };
        let (tv, _) = solver_t(&m, &v);
        let eps = sup_dist(&tv, &v);
        let dist = sup_dist(&v, &star.values);
        let bound = eps / (1.0 - gamma) + r_star / (1.0 - gamma) + 1e-12;
        prop_assert!(dist <= bound, "||V - V*|| = {} > eps/(1-gamma) = {} (eps {}, gamma {})",
            dist, eps / (1.0 - gamma), eps, gamma);
    }
}

// ----------------------------------------------------------------- interpolation

/// A multilinear function sum over subsets S of c_S prod_{k in S} y_k.
fn multilinear(c: &[f64], y: &[f64]) -> f64 {
    let d = y.len();
    (0..1usize << d)
        .map(|s| {
            (0..d)
                .filter(|k| s >> k & 1 == 1)
                .fold(c[s], |acc, k| acc * y[k])
        })
        .sum()
}

fn multilinear_q(c: &[f64], y: &[Q]) -> Q {
    let d = y.len();
    (0..1usize << d)
        .map(|s| {
            (0..d)
                .filter(|k| s >> k & 1 == 1)
                .fold(q(c[s]), |acc, k| acc * &y[k])
        })
        .fold(Q::zero(), |a, b| a + b)
}

/// C-order strides of a shape.
fn strides(shape: &[usize]) -> Vec<usize> {
    let mut s = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        s[k] = s[k + 1] * shape[k + 1];
    }
    s
}

fn multi_index(mut flat: usize, shape: &[usize]) -> Vec<usize> {
    let mut out = vec![0; shape.len()];
    for k in (0..shape.len()).rev() {
        out[k] = flat % shape[k];
        flat /= shape[k];
    }
    out
}

proptest! {
    #![proptest_config(cfg(256))]

    /// The solver's multilinear interpolant reproduces a multilinear function (of the
    /// clamped point) up to rounding, in 1 to 3 dimensions.
    #[test]
    fn solver_interpolation_is_exact_on_multilinear(
        shape in prop::collection::vec(2usize..7, 1..=3),
        lo in prop::collection::vec(-3.0f64..0.0, 3),
        width in prop::collection::vec(0.5f64..4.0, 3),
        c in prop::collection::vec(-3.0f64..3.0, 8),
        ys in prop::collection::vec(prop::collection::vec(-5.0f64..5.0, 3), 8),
    ) {
        let d = shape.len();
        let hi: Vec<f64> = (0..d).map(|k| lo[k] + width[k]).collect();
        let g = Lattice::new(lo[..d].to_vec(), hi.clone(), shape.clone());
        let mut x = vec![0.0; d];
        let v: Vec<f64> = (0..g.len).map(|i| { g.node(i, &mut x); multilinear(&c, &x) }).collect();
        for y in &ys {
            let y = &y[..d];
            let clamped: Vec<f64> = (0..d).map(|k| y[k].clamp(lo[k], hi[k])).collect();
            let want = multilinear(&c, &clamped);
            let got = match d {
                1 => g.interp(&v, &g.locate::<1>(y)),
                2 => g.interp(&v, &g.locate::<2>(y)),
                _ => g.interp(&v, &g.locate::<3>(y)),
            };
            prop_assert!((got - want).abs() <= 1e-12 * (1.0 + want.abs()) * 64.0,
                "{:?} at {:?}: {} vs {}", shape, y, got, want);
        }
    }

    /// The checker's hull over a point box contains the exact value of a multilinear
    /// function of the index coordinates (exact rational comparison) and is tight; over a
    /// box it contains the function at the box's corners and centre.
    #[test]
    fn checker_hull_contains_multilinear(
        shape in prop::collection::vec(2usize..7, 1..=3),
        cm in prop::collection::vec(-64i64..64, 8),
        pts in prop::collection::vec(prop::collection::vec((0u32..1000, 0u32..64), 3), 6),
    ) {
        let d = shape.len();
        let c: Vec<f64> = cm.iter().map(|&m| m as f64 / 8.0).collect();
        let st = strides(&shape);
        let n: usize = shape.iter().product();
        let vals: Vec<Ival> = (0..n)
            .map(|f| {
                let idx: Vec<f64> = multi_index(f, &shape).iter().map(|&i| i as f64).collect();
                ival::point(multilinear(&c, &idx)).expect("finite")
            })
            .collect();
        for p in &pts {
            // a point s_k = top * a / 1000 (rational, enclosed) and a box of width w/64
            let mut sq = Vec::new();
            let mut pbox = Vec::new();
            let mut wbox = Vec::new();
            for k in 0..d {
                let top = (shape[k] - 1) as i64;
                let s = Q::new(BigInt::from(top * i64::from(p[k].0)), BigInt::from(1000));
                pbox.push(exact::enclose(&s));
                sq.push(s);
                let a = f64::from(p[k].0) / 1000.0 * top as f64;
                let b = (a + f64::from(p[k].1) / 64.0).min(top as f64);
                wbox.push(ival_of(a, b));
            }
            let h = hull_on_box(&vals, &shape, &st, &pbox).expect("inside the grid");
            let want = multilinear_q(&c, &sq);
            prop_assert!(contains(h, &want), "point {:?}: {:?} misses {}", sq, h, want);
            prop_assert!(ival::wid(h) <= 1e-12 * (1.0 + want.to_f64().unwrap_or(0.0).abs()), "point box enclosure too wide: {:?}", h);
            let h = hull_on_box(&vals, &shape, &st, &wbox).expect("inside the grid");
            for corner in 0..(1usize << d) {
                let y: Vec<Q> = (0..d)
                    .map(|k| if corner >> k & 1 == 1 { q(wbox[k].sup()) } else { q(wbox[k].inf()) })
                    .collect();
                let want = multilinear_q(&c, &y);
                prop_assert!(contains(h, &want), "box {:?} corner {}: {:?} misses {}", wbox, corner, h, want);
            }
            let mid: Vec<Q> = (0..d).map(|k| (q(wbox[k].inf()) + q(wbox[k].sup())) / qi(2)).collect();
            prop_assert!(contains(h, &multilinear_q(&c, &mid)));
        }
    }
}

// ----------------------------------------------------------------- interval primitives

/// A random rational: (numerator up to 2^90, denominator up to 2^70), sometimes huge or tiny.
fn rational() -> impl Strategy<Value = Q> {
    (
        any::<i64>(),
        any::<u32>(),
        1u64..u64::MAX,
        0u32..24,
        -360i32..360,
    )
        .prop_map(|(a, b, d, dbits, e10)| {
            let num = BigInt::from(a) * BigInt::from(1u64 << 26) + BigInt::from(b);
            let den = BigInt::from(d >> dbits.min(63)).max(BigInt::one());
            let r = Q::new(num, den);
            let p = Q::from_integer(BigInt::from(10).pow(e10.unsigned_abs() / 3));
            if e10 >= 0 {
                r * p
            } else {
                r / p
            }
        })
}

/// e^x for a rational x, as rational bounds [lo, hi] (argument reduction to |y| <= 1/2,
/// alternating/positive Taylor series with remainder, squaring).
fn exp_bounds(x: &Q) -> (Q, Q) {
    let mut j = 0u32;
    let mut y = x.clone();
    let half = Q::new(1.into(), 2.into());
    while y.abs() > half {
        y /= qi(2);
        j += 1;
    }
    // |remainder after n terms| <= |y|^n / n! * 2 for |y| <= 1/2 (n = 24: below 1e-30)
    let n = 24u32;
    let mut term = Q::one();
    let mut sum = Q::one();
    for k in 1..n {
        term = term * &y / qi(i64::from(k));
        sum += &term;
    }
    let rem = (term * &y / qi(i64::from(n))).abs() * qi(2);
    let (lo, hi) = (&sum - &rem, &sum + &rem);
    let scale = Q::from_integer(BigInt::one() << 160usize);
    let (mut lo, mut hi) = (
        (&lo * &scale).floor() / &scale,
        (&hi * &scale).ceil() / &scale,
    );
    for _ in 0..j {
        lo = ((&lo * &lo) * &scale).floor() / &scale;
        hi = ((&hi * &hi) * &scale).ceil() / &scale;
    }
    (lo, hi)
}

proptest! {
    #![proptest_config(cfg(1024))]

    /// enclose(q) contains q exactly and is the tightest f64 interval.
    #[test]
    fn enclose_is_tight_and_sound(r in rational()) {
        let x = exact::enclose(&r);
        prop_assert!(contains(x, &r), "{} not in {:?}", r, x);
        let (lo, hi) = (x.inf(), x.sup());
        if x.is_singleton() {
            prop_assert_eq!(q(lo), r.clone());
        } else if lo.is_finite() && hi.is_finite() {
            prop_assert_eq!(lo.next_up(), hi, "not tightest: {:?} around {}", x, r);
            prop_assert!(q(lo) < r && r < q(hi));
        }
    }

    /// print_upper >= v >= print_lower exactly, both within about 17 significant digits.
    #[test]
    fn printing_rounds_outward(bits in any::<u64>()) {
        let v = f64::from_bits(bits);
        prop_assume!(v.is_finite());
        let up = Dec::parse(&exact::print_upper(v)).expect("decimal").to_rational();
        let down = Dec::parse(&exact::print_lower(v)).expect("decimal").to_rational();
        let r = q(v);
        prop_assert!(up >= r && down <= r, "{} / {} around {:e}", exact::print_upper(v), exact::print_lower(v), v);
        let tol = r.abs() * Q::new(1.into(), BigInt::from(10u64).pow(15));
        prop_assert!(&up - &r <= tol && &r - &down <= tol, "too loose around {:e}", v);
    }

    /// Interval operations contain the exact results at sampled points.
    #[test]
    fn interval_operations_are_sound(
        a in dyadic(), b in dyadic(), c in dyadic(), d in dyadic(), e in moderate(), f in moderate(),
    ) {
        let x = ival_of(a, b);
        let y = ival_of(c, d);
        let z = ival_of(e, f);
        let (sx, sy, sz) = (samples(x), samples(y), samples(z));
        for (i, p) in sx.iter().enumerate() {
            let r = &sy[i];
            let s = &sz[(i + 2) % 5];
            prop_assert!(contains(x + y, &(p + r)), "+");
            prop_assert!(contains(x - y, &(p - r)), "-");
            prop_assert!(contains(x * y, &(p * r)), "*");
            prop_assert!(contains(x * z, &(p * s)), "* (moderate)");
            if !r.is_zero() && !y.contains(0.0) {
                prop_assert!(contains(x / y, &(p / r)), "/");
            }
            prop_assert!(contains(x.mul_add(y, z), &(p * r + s)), "mul_add");
            prop_assert!(contains(ival::sqr(x), &(p * p)), "sqr");
            prop_assert!(contains(ival::min(x, y), &p.clone().min(r.clone())), "min");
            prop_assert!(contains(ival::max(x, y), &p.clone().max(r.clone())), "max");
            prop_assert!(contains(ival::hull(x, y), p) && contains(ival::hull(x, y), r), "hull");
            prop_assert!(q(ival::mag(x)) >= p.abs(), "mag");
            prop_assert!(q(ival::mig(x)) <= p.abs(), "mig");
            prop_assert!(q(ival::wid(x)) >= q(x.sup()) - q(x.inf()), "wid");
            if !p.is_negative() {
                // sqrt: lo^2 <= p <= hi^2 with lo >= 0
                let sq = ival::sqrt(x);
                let (lo, hi) = (q(sq.inf().max(0.0)), q(sq.sup()));
                prop_assert!(&lo * &lo <= *p && *p <= &hi * &hi, "sqrt {:?} at {}", sq, p);
            }
        }
        if ival::certainly_le(x, y) {
            for p in &sx {
                for r in &sy {
                    prop_assert!(p <= r, "certainly_le");
                }
            }
        }
    }

    /// point_u64 / point_i64 are exact below 2^53 and refuse above.
    #[test]
    fn integer_points(n in any::<u64>(), m in any::<i64>()) {
        match ival::point_u64(n) {
            Some(x) => {
                prop_assert!(n < 1u64 << 53);
                prop_assert!(x.is_singleton() && q(x.inf()) == Q::from_integer(BigInt::from(n)));
            }
            None => prop_assert!(n >= 1u64 << 53),
        }
        let m = m >> (m.unsigned_abs() % 16);
        match ival::point_i64(m) {
            Some(x) => prop_assert!(x.is_singleton() && q(x.inf()) == Q::from_integer(BigInt::from(m))),
            None => prop_assert!(m.unsigned_abs() >= 1u64 << 53),
        }
    }

    /// affine_table encloses c0 + c1 i; affine_floor_table is its exact floor decomposition.
    #[test]
    fn affine_tables(c0n in -10_000i64..10_000, c0d in 1i64..500, c1n in -10_000i64..10_000, c1d in 1i64..500, n in 1usize..40) {
        let c0 = Q::new(c0n.into(), c0d.into());
        let c1 = Q::new(c1n.into(), c1d.into());
        let t = exact::affine_table(&c0, &c1, n);
        prop_assert_eq!(t.len(), n);
        for (i, x) in t.iter().enumerate() {
            let v = &c0 + &c1 * qi(i as i64);
            prop_assert!(contains(*x, &v), "entry {}: {:?} misses {}", i, x, v);
        }
        if let Some((den, ft)) = exact::affine_floor_table(&c0, &c1, n) {
            for (i, &(fl, r)) in ft.iter().enumerate() {
                let v = &c0 + &c1 * qi(i as i64);
                prop_assert!(r < den);
                prop_assert_eq!(v, qi(fl) + Q::new(BigInt::from(r), BigInt::from(den)));
            }
        }
    }
}

proptest! {
    #![proptest_config(cfg(256))]

    /// exp (the gamma enclosure) contains e^p for sampled p in [-40, 5].
    #[test]
    fn exp_is_sound(a in -40.0f64..5.0, w in 0.0f64..2.0) {
        let a = (a * 1024.0).round() / 1024.0;
        let w = (w * 1024.0).round() / 1024.0;
        let x = ival_of(a, (a + w).min(5.0));
        let ex = ival::exp(x);
        for p in samples(x) {
            let (lo, hi) = exp_bounds(&p);
            prop_assert!(q(ex.inf()) <= lo && hi <= q(ex.sup()), "exp {:?} misses e^{}", ex, p);
        }
        let g = ival::gamma_enclosure(x);
        prop_assert_eq!((g.inf().to_bits(), g.sup().to_bits()), (ex.inf().to_bits(), ex.sup().to_bits()));
    }
}

// ----------------------------------------------------------------- decimal strings

/// The documented grammar, recognised here independently:
/// `-? digits (. digits)? ((e|E) (+|-)? digits)?`, at most 128 characters, an exponent of at
/// most 6 digits and magnitude 400, not negative zero. Returns the exact value.
fn reference_decimal(s: &str) -> Option<Q> {
    if s.is_empty() || s.len() > 128 {
        return None;
    }
    let b = s.as_bytes();
    let mut i = 0;
    let neg = b[0] == b'-';
    if neg {
        i = 1;
    }
    let digits = |i: &mut usize| {
        let start = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        &s[start..*i]
    };
    let int = digits(&mut i);
    if int.is_empty() {
        return None;
    }
    let mut frac = "";
    if i < b.len() && b[i] == b'.' {
        i += 1;
        frac = digits(&mut i);
        if frac.is_empty() {
            return None;
        }
    }
    let mut exp: i64 = 0;
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        let mut eneg = false;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            eneg = b[i] == b'-';
            i += 1;
        }
        let e = digits(&mut i);
        if e.is_empty() || e.len() > 6 {
            return None;
        }
        exp = e.parse::<i64>().ok()?;
        if eneg {
            exp = -exp;
        }
    }
    if i != b.len() || exp.abs() > 400 {
        return None;
    }
    let mant: BigInt = format!("{int}{frac}").parse().ok()?;
    if neg && mant.is_zero() {
        return None;
    }
    let mant = if neg { -mant } else { mant };
    let scale = exp - frac.len() as i64;
    let p = BigInt::from(10).pow(scale.unsigned_abs() as u32);
    Some(if scale >= 0 {
        Q::from_integer(mant * p)
    } else {
        Q::new(mant, p)
    })
}

/// Strings over the alphabet of decimals (and of their near misses).
fn decimalish() -> impl Strategy<Value = String> {
    let tok = prop_oneof![
        8 => "[0-9]{1,4}",
        2 => Just(".".to_string()),
        2 => Just("e".to_string()),
        1 => Just("E".to_string()),
        2 => Just("-".to_string()),
        1 => Just("+".to_string()),
        1 => Just("0".to_string()),
        1 => prop_oneof![Just("nan"), Just("inf"), Just("NaN"), Just(" "), Just("x"), Just("Infinity")]
            .prop_map(str::to_string),
    ];
    prop::collection::vec(tok, 1..8).prop_map(|v| v.concat())
}

/// Well-formed decimals: sign, digits, fraction, exponent.
fn wellformed() -> impl Strategy<Value = String> {
    (
        any::<bool>(),
        "[0-9]{1,12}",
        prop::option::of("[0-9]{1,12}"),
        prop::option::of((
            prop_oneof![Just("e"), Just("E")],
            prop_oneof![Just(""), Just("+"), Just("-")],
            0u32..40,
        )),
    )
        .prop_map(|(neg, int, frac, exp)| {
            let mut s = String::new();
            if neg {
                s.push('-');
            }
            s.push_str(&int);
            if let Some(f) = frac {
                s.push('.');
                s.push_str(&f);
            }
            if let Some((e, sign, x)) = exp {
                s.push_str(&format!("{e}{sign}{x}"));
            }
            s
        })
}

proptest! {
    #![proptest_config(cfg(2048))]

    /// Dec::parse accepts exactly the reference grammar, with the same exact value.
    #[test]
    fn decimal_grammar_and_value(s in prop_oneof![decimalish(), wellformed()]) {
        let want = reference_decimal(&s);
        match Dec::parse(&s) {
            Ok(d) => {
                prop_assert!(want.is_some(), "accepted {:?}", s);
                prop_assert_eq!(d.to_rational(), want.unwrap());
                prop_assert_eq!(d.as_str(), s.as_str());
            }
            Err(_) => prop_assert!(want.is_none(), "refused {:?}", s),
        }
    }

    /// to_rational then from_rational_exact gives back the same rational, as a valid Dec.
    #[test]
    fn decimal_round_trip(s in wellformed()) {
        if let Ok(d) = Dec::parse(&s) {
            let r = d.to_rational();
            let back = Dec::from_rational_exact(&r).expect("a terminating decimal");
            prop_assert_eq!(back.to_rational(), r.clone());
            prop_assert!(Dec::parse(back.as_str()).is_ok());
            prop_assert!(exact::le_f64_rat(exact::enclose(&r).inf(), &r));
        }
    }

    /// from_rational_exact: Some exactly for denominators 2^a 5^b.
    #[test]
    fn from_rational_exact_terminates_iff_2_5(n in -1_000_000i64..1_000_000, a in 0u32..30, b in 0u32..30, other in prop_oneof![Just(1i64), Just(3), Just(7), Just(11), Just(49)]) {
        let den = BigInt::from(2).pow(a) * BigInt::from(5).pow(b) * BigInt::from(other);
        let r = Q::new(BigInt::from(n), den);
        let terminating = {
            let mut d = r.denom().clone();
            for p in [BigInt::from(2), BigInt::from(5)] {
                while (&d % &p).is_zero() {
                    d /= &p;
                }
            }
            d.is_one()
        };
        match Dec::from_rational_exact(&r) {
            Some(d) => {
                prop_assert!(terminating);
                prop_assert_eq!(d.to_rational(), r.clone());
            }
            None => prop_assert!(!terminating, "{} refused", r),
        }
        prop_assert!(r.to_f64().is_some());
    }
}

proptest! {
    #![proptest_config(cfg(128))]

    /// The checker's grid Lipschitz constant (`checks::lipschitz::check_grid`, exact) bounds
    /// the slope of the solver's interpolant between random points (inf-norm), and equals the
    /// solver's own f64 computation (`write_cert::interpolant_lipschitz`) up to rounding.
    #[test]
    fn grid_lipschitz_bounds_interpolant_slopes(
        doc in problem(),
        vals in prop::collection::vec(-1.0f64..1.0, 64),
        pairs in prop::collection::vec(prop::collection::vec(0.0f64..1.0, 4), 24),
    ) {
        let m = model(&doc);
        let d = m.dim;
        let shape: Vec<usize> = m.axes.iter().map(|a| a.nodes).collect();
        let n: usize = shape.iter().product();
        let v: Vec<f64> = (0..n).map(|i| vals[i % vals.len()] * (1.0 + i as f64 / 7.0)).collect();
        let im = hjrl::verify::interval_model::IntervalModel::new(&m);
        let iv: Vec<Ival> = v.iter().map(|&x| ival::point(x).unwrap()).collect();
        let row = hjrl::verify::checks::lipschitz::check_grid(&m, &im, &hjrl::verify::checks::lipschitz::compute_grid(&m, &im, &v, &iv), None);
        let l: f64 = row.proved.as_deref().unwrap().parse().unwrap();
        let h: Vec<f64> = m.axes.iter().map(|a| a.spacing().to_f64().unwrap()).collect();
        let solver_l = hjrl::solve::write_cert::interpolant_lipschitz(&shape, &v, &h, &vec![false; d]);
        prop_assert!((l - solver_l).abs() <= 1e-12 * (1.0 + l), "checker {} vs solver {}", l, solver_l);
        let g = Lattice::new(vec![-1.0; d], vec![1.5; d], shape.clone());
        for p in &pairs {
            let x: Vec<f64> = (0..d).map(|k| -1.0 + 2.5 * p[k]).collect();
            let y: Vec<f64> = (0..d).map(|k| -1.0 + 2.5 * p[2 + k]).collect();
            let at = |z: &[f64]| match d {
                1 => g.interp(&v, &g.locate::<1>(z)),
                _ => g.interp(&v, &g.locate::<2>(z)),
            };
            let dist = (0..d).map(|k| (x[k] - y[k]).abs()).fold(0.0, f64::max);
            let (a, b) = (at(&x), at(&y));
            prop_assert!((a - b).abs() <= l * dist * (1.0 + 1e-9) + 1e-12,
                "|V(x) - V(y)| = {} > L ||x - y|| = {} ({:?}, {:?})", (a - b).abs(), l * dist, x, y);
        }
    }
}
