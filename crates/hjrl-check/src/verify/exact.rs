//! Exact rationals in and out of intervals: the only way a decimal parameter enters the
//! checker, and the only way a proved bound leaves it as text.
//!
//! - [`enclose`]: the tightest interval [lo, hi] with f64 ends around an exact rational q.
//!   The ends are *found* with any float guess but *accepted* only after the exact
//!   comparisons `rat(lo) <= q <= rat(hi)` and "no float lies strictly between lo and q
//!   (q and hi)", done in `BigRational` (`BigRational::from_float` is exact: every finite
//!   f64 is a dyadic rational).
//! - [`affine_table`]: enclosures of `c0 + c1 i` for `i = 0..n` (grid coordinates, foot
//!   offsets), without `BigRational` per entry: exact integer arithmetic and one correctly
//!   rounded interval division, or a sound interval fallback.
//! - [`print_upper`] / [`print_lower`]: an f64 bound as a decimal string that is >= (<=)
//!   the value, checked by parsing the text back into a rational and comparing exactly.
//! - [`le_f64_rat`] / [`lt_rat_one`]: the exact comparisons that decide pass/fail.

use super::ival::{self, Ival};
use crate::format::decimal::Dec;
use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

const SIGN: u64 = 1 << 63;

/// Order-preserving map from finite f64 to u64 (both zeros map next to each other).
fn ord(v: f64) -> u64 {
    let b = v.to_bits();
    if b & SIGN != 0 {
        !b
    } else {
        b | SIGN
    }
}

/// Inverse of [`ord`].
fn unord(k: u64) -> f64 {
    if k & SIGN != 0 {
        f64::from_bits(k & !SIGN)
    } else {
        f64::from_bits(!k)
    }
}

/// Key of -f64::MAX and of f64::MAX: every key in between is a finite f64.
fn key_min() -> u64 {
    ord(f64::MIN)
}
fn key_max() -> u64 {
    ord(f64::MAX)
}

/// The exact rational value of a finite f64 (`None` for NaN and infinities).
pub fn rat(v: f64) -> Option<BigRational> {
    BigRational::from_float(v)
}

/// rat of a key in [key_min, key_max] (always finite).
fn rat_key(k: u64) -> BigRational {
    rat(unord(k)).unwrap_or_else(BigRational::zero)
}

/// The largest key whose float is <= q, or `None` if q < -f64::MAX.
fn floor_key(q: &BigRational) -> Option<u64> {
    let (kmin, kmax) = (key_min(), key_max());
    if *q < rat_key(kmin) {
        return None;
    }
    if rat_key(kmax) <= *q {
        return Some(kmax);
    }
    // Invariant: rat(lo) <= q < rat(hi). Start from a float guess (not trusted: it only
    // narrows the bracket after exact comparisons), then bisect.
    let (mut lo, mut hi) = (kmin, kmax);
    if let Some(g) = q.to_f64().filter(|g| g.is_finite()) {
        let k = ord(g).clamp(kmin, kmax);
        if rat_key(k) <= *q {
            lo = k;
            if k < kmax && *q < rat_key(k + 1) {
                return Some(k);
            }
        } else {
            hi = k;
            if k > kmin && rat_key(k - 1) <= *q {
                return Some(k - 1);
            }
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if rat_key(mid) <= *q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// The tightest interval with f64 ends containing the exact rational q: lo is the largest
/// f64 <= q (or -inf), hi the smallest f64 >= q (or +inf). A point interval iff q is an f64.
pub fn enclose(q: &BigRational) -> Ival {
    let lo_key = floor_key(q);
    let lo = lo_key.map_or(f64::NEG_INFINITY, unord);
    let exact = lo_key.is_some_and(|k| rat_key(k) == *q);
    let hi = match lo_key {
        _ if exact => lo,
        None => f64::MIN,
        Some(k) if k < key_max() => unord(k + 1),
        Some(_) => f64::INFINITY,
    };
    // -0.0 as an end is replaced by +0.0 (same rational).
    let lo = if lo.to_bits() == (-0.0f64).to_bits() {
        0.0
    } else {
        lo
    };
    let hi = if hi.to_bits() == (-0.0f64).to_bits() {
        0.0
    } else {
        hi
    };
    ival::from_bounds(lo, hi).unwrap_or(ival::ENTIRE)
}

/// Encloses the decimal `d` exactly.
pub fn enclose_dec(d: &Dec) -> Ival {
    enclose(&d.to_rational())
}

fn int(n: i64) -> BigRational {
    BigRational::from_integer(BigInt::from(n))
}

/// Enclosures of `c0 + c1 * i` for `i = 0..n`.
///
/// Fast path: with D = lcm(den c0, den c1), A = c0 D, B = c1 D integers and
/// |A| + |B| (n - 1) < 2^53, every numerator A + B i is an exact integer below 2^53, so
/// `point(A + B i) / point(D)` is the correctly rounded outward quotient: the tightest
/// enclosure. Otherwise `enclose(c1) * i + enclose(c0)` (a sound, slightly wider enclosure).
pub fn affine_table(c0: &BigRational, c1: &BigRational, n: usize) -> Vec<Ival> {
    let fast = (|| {
        let d = c0.denom().lcm(c1.denom());
        let a = (c0.numer() * (&d / c0.denom())).to_i64()?;
        let b = (c1.numer() * (&d / c1.denom())).to_i64()?;
        let d = d.to_u64()?;
        let last = i128::from(u32::try_from(n.checked_sub(1)?).ok()?);
        let reach = i128::from(a).abs() + i128::from(b).abs() * last;
        if reach >= 1i128 << 53 || d >= 1u64 << 53 {
            return None;
        }
        let den = ival::point_u64(d)?;
        (0..n)
            .map(|i| {
                let i = i64::try_from(i).ok()?;
                let num = a.checked_add(b.checked_mul(i)?)?;
                Some(ival::point_i64(num)? / den)
            })
            .collect::<Option<Vec<Ival>>>()
    })();
    if let Some(t) = fast {
        return t;
    }
    let (e0, e1) = (enclose(c0), enclose(c1));
    (0..n)
        .map(|i| {
            let i = u64::try_from(i).ok().and_then(ival::point_u64);
            match i {
                Some(i) => e1.mul_add(i, e0),
                None => ival::ENTIRE,
            }
        })
        .collect()
}

/// The exact values v_i = c0 + c1 i for i = 0..n as v_i = q_i + r_i / d with
/// q_i = floor(v_i) and 0 <= r_i < d, over the common denominator d = lcm(den c0, den c1):
/// integer arithmetic only (i128, checked). `None` when d >= 2^53 or a q_i does not fit i64.
pub fn affine_floor_table(
    c0: &BigRational,
    c1: &BigRational,
    n: usize,
) -> Option<(u64, Vec<(i64, u64)>)> {
    let d = c0.denom().lcm(c1.denom());
    let a = (c0.numer() * (&d / c0.denom())).to_i128()?;
    let b = (c1.numer() * (&d / c1.denom())).to_i128()?;
    let d = d.to_u64().filter(|&d| d < 1u64 << 53)?;
    let di = i128::from(d);
    (0..n)
        .map(|i| {
            let num = a.checked_add(b.checked_mul(i128::try_from(i).ok()?)?)?;
            let q = i64::try_from(num.div_euclid(di)).ok()?;
            let r = u64::try_from(num.rem_euclid(di)).ok()?;
            Some((q, r))
        })
        .collect::<Option<Vec<_>>>()
        .map(|t| (d, t))
}

/// Exact `v <= q` for an f64 `v` (`-inf <= q` is true, `+inf`/NaN `<= q` false).
pub fn le_f64_rat(v: f64, q: &BigRational) -> bool {
    match rat(v) {
        Some(r) => r <= *q,
        None => v.is_infinite() && v.is_sign_negative(),
    }
}

/// Exact `v >= q` for an f64 `v` (`+inf >= q` is true, `-inf`/NaN `>= q` false).
pub fn ge_f64_rat(v: f64, q: &BigRational) -> bool {
    match rat(v) {
        Some(r) => r >= *q,
        None => v.is_infinite() && v.is_sign_positive(),
    }
}

/// Exact `q < 1`.
pub fn lt_rat_one(q: &BigRational) -> bool {
    *q < BigRational::one()
}

/// Exact `1 <= q`.
pub fn one_le_rat(q: &BigRational) -> bool {
    BigRational::one() <= *q
}

/// A decimal string >= v (about 17 significant digits).
pub fn print_upper(v: f64) -> String {
    print_bound(v, true)
}

/// A decimal string <= v (about 17 significant digits).
pub fn print_lower(v: f64) -> String {
    print_bound(v, false)
}

fn print_bound(v: f64, up: bool) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    let fallback = if up { "inf" } else { "-inf" };
    let Some(q) = rat(v) else {
        return if v.is_sign_positive() { "inf" } else { "-inf" }.into();
    };
    if q.is_zero() {
        return "0".into();
    }
    // Decimal exponent of v, taken from Rust's formatter: only a guess that decides how
    // many digits are printed; the bound itself is computed and checked exactly below.
    let shown = format!("{v:e}");
    let e10: i64 = shown
        .rsplit_once('e')
        .and_then(|(_, e)| e.parse().ok())
        .unwrap_or(0);
    let mut shift = 16 - e10; // 17 significant digits: |q| 10^shift in [1e16, 1e17)
    if (&q * pow10(shift)).abs() < BigRational::from_integer(BigInt::from(10u64.pow(16))) {
        shift += 1; // the guessed exponent was one too high
    }
    let scaled = &q * pow10(shift);
    let m = if up { scaled.ceil() } else { scaled.floor() }.to_integer();
    let text = render(&m, -shift);
    let back = Dec::parse(&text).map(|d| d.to_rational());
    match back {
        Ok(b) if (up && b >= q) || (!up && b <= q) => text,
        _ => fallback.into(),
    }
}

/// 10^e as an exact rational (e may be negative).
fn pow10(e: i64) -> BigRational {
    let p = BigInt::from(10u32).pow(u32::try_from(e.unsigned_abs()).unwrap_or(u32::MAX));
    if e >= 0 {
        BigRational::from_integer(p)
    } else {
        BigRational::new(BigInt::one(), p)
    }
}

/// The decimal text of m 10^exp: plain for moderate exponents, scientific otherwise, no
/// trailing zeros; always accepted by [`Dec::parse`].
fn render(m: &BigInt, exp: i64) -> String {
    if m.is_zero() {
        return "0".into();
    }
    let sign = if m.is_negative() { "-" } else { "" };
    let mut digits = m.abs().to_string();
    let mut exp = exp;
    while digits.len() > 1 && digits.ends_with('0') {
        digits.pop();
        exp += 1;
    }
    let nd = i64::try_from(digits.len()).unwrap_or(i64::MAX);
    let sci = exp + nd - 1; // value = d.ddd * 10^sci
    if (-6..=16).contains(&sci) {
        if exp >= 0 {
            let zeros = "0".repeat(usize::try_from(exp).unwrap_or(0));
            format!("{sign}{digits}{zeros}")
        } else if sci >= 0 {
            let cut = usize::try_from(sci + 1).unwrap_or(0);
            format!("{sign}{}.{}", &digits[..cut], &digits[cut..])
        } else {
            let zeros = "0".repeat(usize::try_from(-sci - 1).unwrap_or(0));
            format!("{sign}0.{zeros}{digits}")
        }
    } else {
        let (head, tail) = digits.split_at(1);
        if tail.is_empty() {
            format!("{sign}{head}e{sci}")
        } else {
            format!("{sign}{head}.{tail}e{sci}")
        }
    }
}

/// A rational for people: its exact decimal when it has one of at most 24 digits, else `p/q`.
pub fn fmt_rational(q: &BigRational) -> String {
    let mut den = q.denom().clone();
    let (two, five) = (BigInt::from(2u32), BigInt::from(5u32));
    let (mut n2, mut n5) = (0u32, 0u32);
    while den.is_even() && !den.is_zero() {
        den /= &two;
        n2 += 1;
    }
    while (&den % &five).is_zero() && !den.is_zero() {
        den /= &five;
        n5 += 1;
    }
    let k = n2.max(n5);
    if den.is_one() && k <= 24 {
        let m = q.numer() * two.pow(k - n2) * five.pow(k - n5);
        let text = render(&m, -i64::from(k));
        if text.len() <= 32 {
            return text;
        }
    }
    format!("{}/{}", q.numer(), q.denom())
}

/// Exact `lo + i h` for reporting a node coordinate.
pub fn coordinate(lo: &BigRational, h: &BigRational, i: usize) -> BigRational {
    lo + h * int(i64::try_from(i).unwrap_or(i64::MAX))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp, clippy::float_arithmetic)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn q(n: i64, d: i64) -> BigRational {
        BigRational::new(n.into(), d.into())
    }

    fn contains(x: Ival, r: &BigRational) -> bool {
        le_f64_rat(x.inf(), r) && ge_f64_rat(x.sup(), r)
    }

    #[test]
    fn tenth_is_enclosed_tightly() {
        let x = enclose(&q(1, 10));
        assert!(contains(x, &q(1, 10)));
        assert!(rat(x.inf()).unwrap() < q(1, 10) && q(1, 10) < rat(x.sup()).unwrap());
        assert_eq!(x.sup(), 0.1); // 0.1f64 > 1/10
        assert_eq!(x.inf(), 0.09999999999999999);
        assert_eq!(enclose_dec(&Dec::parse("0.05").unwrap()).sup(), 0.05);
    }

    #[test]
    fn dyadics_are_points() {
        for (n, d) in [(5, 2), (-5, 2), (0, 1), (1, 1024), (3, 1)] {
            let x = enclose(&q(n, d));
            assert!(x.is_singleton(), "{n}/{d}");
        }
        assert_eq!(enclose(&q(0, 1)), ival::ZERO); // (inari reports inf() of [0, 0] as -0.0)
    }

    #[test]
    fn huge_and_tiny() {
        let big = BigRational::from_integer(BigInt::from(10u32).pow(400));
        let x = enclose(&big);
        assert_eq!(x.inf(), f64::MAX);
        assert!(x.sup().is_infinite());
        let x = enclose(&-big);
        assert!(x.inf().is_infinite() && x.sup() == f64::MIN);
        let tiny = BigRational::new(BigInt::one(), BigInt::from(10u32).pow(400));
        let x = enclose(&tiny);
        assert_eq!(x.inf(), 0.0);
        assert_eq!(x.sup(), 5e-324);
        let x = enclose(&-tiny);
        assert_eq!(x.inf(), -5e-324);
        assert_eq!(x.sup(), 0.0);
    }

    #[test]
    fn gamma_contains_exp_minus_005() {
        // e^{-0.05} = 0.95122942450071400909...
        let g = ival::gamma_enclosure(enclose(&q(-1, 20)));
        let below = BigRational::new(951229424500714009i64.into(), BigInt::from(10u32).pow(18));
        let above = BigRational::new(951229424500714010i64.into(), BigInt::from(10u32).pow(18));
        assert!(le_f64_rat(g.inf(), &below));
        assert!(ge_f64_rat(g.sup(), &above));
        assert!(g.sup() < 1.0 && g.wid() < 3e-16);
    }

    #[test]
    fn printing_examples() {
        assert_eq!(print_upper(0.0), "0");
        assert_eq!(print_upper(1.0), "1");
        assert_eq!(print_upper(0.5), "0.5");
        assert_eq!(print_upper(-2.5), "-2.5");
        assert_eq!(print_upper(1e-12), "9.9999999999999998e-13");
        assert_eq!(print_lower(1e-12), "9.9999999999999997e-13");
        // 0.1f64 = 0.1000000000000000055511...: up gives 0.10000000000000001, down 0.1
        assert_eq!(print_upper(0.1), "0.10000000000000001");
        assert_eq!(print_lower(0.1), "0.1");
        assert_eq!(print_upper(f64::INFINITY), "inf");
        assert_eq!(print_lower(f64::NEG_INFINITY), "-inf");
        assert_eq!(render(&BigInt::from(123), 20), "1.23e22");
        assert_eq!(render(&BigInt::from(-123), -10), "-1.23e-8");
        assert_eq!(render(&BigInt::from(12), 2), "1200");
        assert_eq!(render(&BigInt::from(12), -5), "0.00012");
    }

    #[test]
    fn fmt_rational_examples() {
        assert_eq!(fmt_rational(&q(1, 20)), "0.05");
        assert_eq!(fmt_rational(&q(-5, 2)), "-2.5");
        assert_eq!(fmt_rational(&q(1, 3)), "1/3");
        assert_eq!(fmt_rational(&q(7, 1)), "7");
    }

    #[test]
    fn affine_fast_path_is_tightest() {
        let (c0, c1) = (q(-5, 2), q(1, 40));
        let t = affine_table(&c0, &c1, 201);
        for (i, x) in t.iter().enumerate() {
            let exact = &c0 + &c1 * q(i as i64, 1);
            assert_eq!(*x, enclose(&exact), "i = {i}");
        }
        // slow path (huge numerators) is still an enclosure
        let big = BigRational::new(BigInt::from(10u32).pow(30) + 1u32, BigInt::from(3u32));
        let t = affine_table(&big, &q(1, 7), 5);
        for (i, x) in t.iter().enumerate() {
            let exact = &big + q(i as i64, 7);
            assert!(contains(*x, &exact));
        }
    }

    #[test]
    fn floor_table_is_exact() {
        let (c0, c1) = (q(-5, 2), q(1, 20));
        let (d, t) = affine_floor_table(&c0, &c1, 101).unwrap();
        for (i, &(fl, r)) in t.iter().enumerate() {
            let v = &c0 + &c1 * q(i as i64, 1);
            assert_eq!(v.floor().to_integer(), BigInt::from(fl));
            assert_eq!(
                v - BigRational::from_integer(BigInt::from(fl)),
                q(r as i64, d as i64)
            );
            assert!(r < d);
        }
    }

    proptest! {
        #[test]
        fn decimal_enclosure_contains_its_rational(m in -10_000_000_000i64..10_000_000_000, e in -30i32..30) {
            let text = format!("{m}e{e}");
            let Ok(d) = Dec::parse(&text) else { return Ok(()); };
            let r = d.to_rational();
            let x = enclose(&r);
            prop_assert!(contains(x, &r));
            // tightest: no f64 strictly inside (lo, r) or (r, hi)
            if !x.is_singleton() {
                let (lo, hi) = (x.inf(), x.sup());
                prop_assert_eq!(ord(hi), ord(lo) + 1);
            }
        }

        #[test]
        fn printed_bounds_are_outward(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assume!(v.is_finite());
            let r = rat(v).unwrap();
            let up = Dec::parse(&print_upper(v)).unwrap().to_rational();
            let down = Dec::parse(&print_lower(v)).unwrap().to_rational();
            prop_assert!(up >= r, "{} < {v:e}", print_upper(v));
            prop_assert!(down <= r, "{} > {v:e}", print_lower(v));
        }
    }
}
