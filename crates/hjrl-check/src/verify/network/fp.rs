//! Floating-point arithmetic with a priori error bounds: the one place of the checker where
//! f64 operations run in the hot loop. Every function here returns, beside its f64 result,
//! a bound that is proved to cover the rounding error (proofs-notes/network_residual.md,
//! "Rounding"). Nothing here assumes round-to-nearest: `U` bounds the relative error of one
//! operation in *every* IEEE 754 rounding mode, so the bounds hold whatever mode inari
//! leaves behind.
//!
//! The facts used (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed.):
//! 1. one operation on finite f64 values returns `(x op y)(1 + d) + a`, `|d| <= U`, and an
//!    absolute underflow term `|a| <= 2^-1074` (zero for additions);
//! 2. a sum of `n` products computed in *any* order (with or without fused multiply-add)
//!    differs from the exact sum by at most `gamma(n) * sum |x_j| |y_j| + n 2^-1074`
//!    (Higham, section 3.1 and Lemma 3.4; the order-independence is the remark after 3.5);
//! 3. a nonnegative expression with `m` roundings and no subtractions is computed with
//!    relative error at most `(1 - U)^-m - 1`: [`up`] turns its computed value into a bound.

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::float_arithmetic, clippy::neg_cmp_op_on_partial_ord)]

use crate::verify::ival;

/// Relative error of one f64 operation, in every rounding mode (2^-52).
pub const U: f64 = 2.220_446_049_250_313e-16;
/// Absolute slack that covers every underflow term of one kernel call (2^-900, far above
/// `n 2^-1074` for any width this checker accepts).
pub const TINY: f64 = 1.1830521861667747e-271; // 2^-900 (exact)

/// An upper bound of the exact value of a nonnegative expression whose computed value is
/// `x` and which took at most `m` roundings without a subtraction (fact 3): `x (1 + (4m + 8)
/// U) + TINY`, itself computed with two more roundings that the `+ 8` covers. A non-finite
/// or negative `x` gives +inf.
pub fn up(x: f64, m: usize) -> f64 {
    if !(x >= 0.0 && x.is_finite()) {
        return f64::INFINITY;
    }
    let m = m.min(1 << 40) as f64; // exact: an integer below 2^53
    x * (1.0 + (4.0 * m + 8.0) * U) + TINY
}

/// An upper bound of gamma(n) = n U / (1 - n U) (fact 2), +inf when n U >= 1/2.
pub fn gamma(n: usize) -> f64 {
    let n = n.min(1 << 40) as f64;
    let nu = n * U; // exact: n < 2^53 times a power of two
    if nu >= 0.5 {
        return f64::INFINITY;
    }
    // nu / (1 - nu) <= 2 nu for nu <= 1/2; 2 nu is exact
    2.0 * nu
}

/// Taylor coefficients 1/k! for k = 0..=23, each within 25 U of the exact value (products
/// of at most 23 roundings, one division).
const fn inv_factorials() -> [f64; 24] {
    let mut f = [1.0f64; 24];
    let mut acc = 1.0f64;
    let mut k = 1;
    while k < 24 {
        acc *= k as f64;
        f[k] = 1.0 / acc;
        k += 1;
    }
    f
}

const INV_FACT: [f64; 24] = inv_factorials();

/// Error bound of [`sin_cos_reduced`] for |t| <= 0.8 (proofs-notes/network_residual.md,
/// "sin and cos"): truncation below 1e-24, coefficient errors below 5e-15, Horner's
/// rounding below 1.3e-14; 1e-13 covers their sum with room.
pub const POLY_ERR: f64 = 1e-13;

/// sin t and cos t for |t| <= 0.8 by their Taylor polynomials to degree 23 / 22, in Horner
/// form in s = t^2; each within [`POLY_ERR`] of the exact value.
pub fn sin_cos_reduced(t: f64) -> (f64, f64) {
    let f = &INV_FACT;
    let s = t * t;
    // sin t = t (1/1! - s/3! + s^2/5! - ...), to the term t^23 / 23!
    let mut ps = 0.0f64;
    for k in (0..12).rev() {
        let c = if k % 2 == 0 {
            f[2 * k + 1]
        } else {
            -f[2 * k + 1]
        };
        ps = ps * s + c;
    }
    let mut pc = 0.0f64;
    for k in (0..12).rev() {
        let c = if k % 2 == 0 { f[2 * k] } else { -f[2 * k] };
        pc = pc * s + c;
    }
    (t * ps, pc)
}

/// sin c and cos c of a finite f64 `c` with a common error bound: returns (S, C, eta) with
/// |sin c - S| <= eta and |cos c - C| <= eta. The reduction c = k pi/2 + t is enclosed in
/// interval arithmetic (inari's enclosure of pi/2), so eta = width of t's enclosure +
/// [`POLY_ERR`]. Arguments beyond 2^30 in magnitude, or a reduction that fails to land in
/// [-0.8, 0.8], give the trivially true (0, 0, 1).
pub fn sin_cos(c: f64) -> (f64, f64, f64) {
    const TRIVIAL: (f64, f64, f64) = (0.0, 0.0, 1.0);
    if !(c.abs() <= 1073741824.0) {
        return TRIVIAL;
    }
    // any integer k is mathematically valid; rounding c 2/pi is a selection
    let k = (c * std::f64::consts::FRAC_2_PI).round();
    let (Some(cp), Some(kp)) = (ival::point(c), ival::point(k)) else {
        return TRIVIAL;
    };
    let t = cp - kp * ival::FRAC_PI_2;
    let (lo, hi) = (t.inf(), t.sup());
    if !(lo >= -0.8 && hi <= 0.8) {
        return TRIVIAL;
    }
    let tm = ival::mid(t);
    let eta = up(ival::wid(t) + POLY_ERR, 2);
    let (s, co) = sin_cos_reduced(tm);
    // sin(k pi/2 + t), cos(k pi/2 + t) by the quadrant k mod 4 (k is an integer below 2^30)
    #[allow(clippy::cast_possible_truncation)] // k is an integer of magnitude below 2^31
    let q = (k as i64).rem_euclid(4);
    let (sc, cc) = match q {
        0 => (s, co),
        1 => (co, -s),
        2 => (-s, -co),
        _ => (-co, s),
    };
    (sc, cc, eta)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn constants_are_what_they_say() {
        assert_eq!(U, 2f64.powi(-52));
        assert_eq!(TINY, 2f64.powi(-900));
        assert!(gamma(256) >= 256.0 * U / (1.0 - 256.0 * U));
        assert!(up(1.0, 10) > 1.0);
        assert!(up(f64::NAN, 1).is_infinite());
        assert!(up(-1.0, 1).is_infinite());
    }

    fn check(c: f64) {
        let (s, co, eta) = sin_cos(c);
        let ci = ival::point(c).unwrap();
        let (si, cosi) = ival::sin_cos(ci); // MPFR-backed enclosures
        let ds = ival::mag(ival::point(s).unwrap() - si);
        let dc = ival::mag(ival::point(co).unwrap() - cosi);
        assert!(ds <= eta && dc <= eta, "c {c}: {ds} {dc} > {eta}");
        assert!(eta < 1e-12, "c {c}: eta {eta}");
    }

    #[test]
    fn sin_cos_quadrants() {
        for c in [
            0.0, 0.5, -0.5, 1.0, 2.0, 3.0, 3.2, 4.7, -4.7, 6.3, 100.0, -1234.5,
        ] {
            check(c);
        }
        assert_eq!(sin_cos(f64::NAN), (0.0, 0.0, 1.0));
        assert_eq!(sin_cos(1e300), (0.0, 0.0, 1.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The enclosure contains inari's (MPFR) sin and cos at every argument.
        #[test]
        fn sin_cos_encloses(c in -2000.0f64..2000.0) {
            check(c);
        }
    }
}
