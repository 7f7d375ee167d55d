//! The interval primitive: the only file of the checker that names `inari`.
//!
//! **Relies on:** inari 2.0 (IEEE 1788 interval arithmetic). Every basic operation
//! (`+ - * /`, `mul_add`, `sqr`, `sqrt`) returns an interval that contains the exact real
//! result for every choice of reals in its arguments (outward rounding, set through MXCSR on
//! the haswell code path); `exp` is MPFR-backed with correctly rounded endpoints (gmp
//! feature). `min`, `max`, `convex_hull`, `intersection`, `inf`, `sup`, `mag` are exact.
//! Nothing else here rounds. See `proofs-notes/floating_point.md`.
//!
//! Everything that enters an interval from outside does so through [`point`] (an exact f64,
//! i.e. an exact dyadic rational) or through `exact::enclose` (an exact rational).

/// The interval type of the checker (inari's bare interval, no decorations).
pub type Ival = inari::Interval;

/// The empty set.
pub const EMPTY: Ival = inari::Interval::EMPTY;
/// The whole real line.
pub const ENTIRE: Ival = inari::Interval::ENTIRE;
// The three constants below are built by inari's `const_interval!`, which stores the lower
// end negated: the "arithmetic" clippy sees is the exact negation of a literal.
/// {0}.
#[allow(clippy::float_arithmetic)]
pub const ZERO: Ival = inari::const_interval!(0.0, 0.0);
/// {1}.
#[allow(clippy::float_arithmetic)]
pub const ONE: Ival = inari::const_interval!(1.0, 1.0);
/// An enclosure of pi (inari's constant).
pub const PI: Ival = inari::Interval::PI;
/// An enclosure of pi / 2 (inari's constant).
pub const FRAC_PI_2: Ival = inari::Interval::FRAC_PI_2;
/// [0, 1], where interpolation weights must lie.
#[allow(clippy::float_arithmetic)]
pub const UNIT: Ival = inari::const_interval!(0.0, 1.0);

/// The point interval {v} of a finite f64 `v` (exact); `None` for NaN and infinities.
pub fn point(v: f64) -> Option<Ival> {
    if v.is_finite() {
        inari::Interval::try_from((v, v)).ok()
    } else {
        None
    }
}

/// The interval [lo, hi] of two f64 bounds; `None` unless `lo <= hi` (infinite ends allowed
/// where IEEE 1788 allows them: `lo < +inf`, `hi > -inf`).
pub fn from_bounds(lo: f64, hi: f64) -> Option<Ival> {
    inari::Interval::try_from((lo, hi)).ok()
}

/// The point interval of an integer below 2^53 (exactly representable); `None` above.
pub fn point_u64(n: u64) -> Option<Ival> {
    if let Ok(small) = u32::try_from(n) {
        return point(f64::from(small)); // u32 -> f64 is exact
    }
    if n >= (1u64 << 53) {
        return None;
    }
    // n = hi 2^32 + lo with both halves converted exactly (u32 -> f64 is exact); the product
    // and the sum are exact integers below 2^53, so the interval operations are exact too.
    let hi = u32::try_from(n >> 32).ok()?;
    let lo = u32::try_from(n & 0xffff_ffff).ok()?;
    Some(point(f64::from(hi))? * point(4294967296.0)? + point(f64::from(lo))?)
}

/// The point interval of a signed integer of magnitude below 2^53; `None` otherwise.
pub fn point_i64(n: i64) -> Option<Ival> {
    let m = point_u64(n.unsigned_abs())?;
    Some(if n < 0 { ZERO - m } else { m })
}

/// e^x, MPFR-backed: the tightest enclosure of {e^y : y in x} up to correct rounding.
pub fn exp(x: Ival) -> Ival {
    x.exp()
}

/// The square root (correctly rounded outward); empty for x < 0.
pub fn sqrt(x: Ival) -> Ival {
    x.sqrt()
}

/// Enclosures of sin and cos over x, MPFR-backed through inari (the nonlinear systems' foot
/// rows, `system.rs`; and candidate directions, where any direction is sound).
pub fn sin_cos(x: Ival) -> (Ival, Ival) {
    (x.sin(), x.cos())
}

/// An enclosure of cos over x (MPFR-backed through inari).
pub fn cos(x: Ival) -> Ival {
    x.cos()
}

/// {floor(y) : y in x}: an interval with integer ends.
pub fn floor(x: Ival) -> Ival {
    x.floor()
}

/// An enclosure of atan2(y, x) in (-pi, pi] over the boxes (empty where only (0, 0) is).
pub fn atan2(y: Ival, x: Ival) -> Ival {
    y.atan2(x)
}

/// {|y| : y in x}.
pub fn abs(x: Ival) -> Ival {
    x.abs()
}

/// The midpoint of a nonempty bounded interval (a selection, not a bound).
pub fn mid(x: Ival) -> f64 {
    x.mid()
}

/// True when every element of `a` is < every element of `b` (a.sup < b.inf), both nonempty.
pub fn certainly_lt(a: Ival, b: Ival) -> bool {
    !a.is_empty() && !b.is_empty() && a.strict_precedes(b)
}

/// {y^2 : y in x}.
pub fn sqr(x: Ival) -> Ival {
    x.sqr()
}

/// Smallest convex set containing both.
pub fn hull(a: Ival, b: Ival) -> Ival {
    a.convex_hull(b)
}

/// {min(x, y) : x in a, y in b}.
pub fn min(a: Ival, b: Ival) -> Ival {
    a.min(b)
}

/// {max(x, y) : x in a, y in b}.
pub fn max(a: Ival, b: Ival) -> Ival {
    a.max(b)
}

/// sup {|x| : x in a}, exact; +inf for an empty interval (so that an empty enclosure can
/// never make a bound look small).
pub fn mag(a: Ival) -> f64 {
    let m = a.mag();
    if m.is_nan() {
        f64::INFINITY
    } else {
        m
    }
}

/// inf {|x| : x in a}, exact; 0 for an empty interval (a lower bound used only in messages).
pub fn mig(a: Ival) -> f64 {
    let m = a.mig();
    if m.is_nan() {
        0.0
    } else {
        m
    }
}

/// Width sup - inf rounded up; +inf for an empty interval.
pub fn wid(a: Ival) -> f64 {
    let w = a.wid();
    if w.is_nan() {
        f64::INFINITY
    } else {
        w
    }
}

/// True when every element of `a` is <= every element of `b` (a.sup <= b.inf), both nonempty.
pub fn certainly_le(a: Ival, b: Ival) -> bool {
    !a.is_empty() && !b.is_empty() && a.precedes(b)
}

/// gamma = e^{-lambda dt} enclosed from an enclosure of the exact number -lambda dt (paper,
/// "Relative Exponential Discount": the continuation weight of eq. bellman-discrete-stationary).
pub fn gamma_enclosure(minus_lambda_dt: Ival) -> Ival {
    exp(minus_lambda_dt)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn points_are_exact() {
        let p = point(0.1).unwrap();
        assert_eq!(p.inf().to_bits(), 0.1f64.to_bits());
        assert_eq!(p.sup().to_bits(), 0.1f64.to_bits());
        assert!(point(f64::NAN).is_none());
        assert!(point(f64::INFINITY).is_none());
        assert_eq!(point_u64(12345).unwrap(), point(12345.0).unwrap());
        let big = (1u64 << 53) - 1;
        let b = point_u64(big).unwrap();
        assert!(b.is_singleton());
        assert!(point_u64(1u64 << 53).is_none());
        assert_eq!(point_i64(-7).unwrap(), point(-7.0).unwrap());
    }

    #[test]
    fn empty_is_never_small() {
        assert!(mag(EMPTY).is_infinite());
        assert!(wid(EMPTY).is_infinite());
        assert!(!certainly_le(EMPTY, ONE));
    }
}
