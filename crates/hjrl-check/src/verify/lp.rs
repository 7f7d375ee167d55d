//! A rigorous upper bound on a linear program's maximum from any dual vector (Neumaier &
//! Shcherbina, "Safe bounds in linear and mixed-integer linear programming", Math. Program.
//! 99, 2004). The LP solver that proposes the dual vector (Clarabel, in the untrusted crate
//! `hjrl-lp`, which this crate does not link) is not trusted: whatever vector it returns, the
//! bound below holds (proofs-notes/lp_dual_bound.md).

use crate::verify::ival::{self, Ival};

#[doc = include_str!("../../../../proofs-notes/lp_dual_bound.md")]
pub mod note {}

/// One constraint row: sum_j coef_j x_j <= rhs, or = rhs when `eq`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub coef: Vec<(usize, f64)>,
    pub rhs: f64,
    pub eq: bool,
}

/// max c^T x subject to the rows and lo <= x <= hi (every bound finite), all data exact
/// f64 values.
#[derive(Clone, Debug, PartialEq)]
pub struct Lp {
    pub c: Vec<f64>,
    pub rows: Vec<Row>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// One row borrowed for an LP solver: (coefficients, right-hand side, is an equality).
pub type RowRef<'a> = (&'a [(usize, f64)], f64, bool);

impl Lp {
    /// The rows as [`RowRef`]s, in order.
    pub fn row_refs(&self) -> Vec<RowRef<'_>> {
        self.rows
            .iter()
            .map(|r| (r.coef.as_slice(), r.rhs, r.eq))
            .collect()
    }
}

/// An upper bound on the LP's maximum (+inf when none can be given, e.g. a NaN or infinite
/// datum or a dual vector of the wrong length).
///
/// Guarantee: for every x with lo <= x <= hi satisfying every row, c^T x <= the result.
/// Proof: let y' be y with its inequality entries replaced by max(y_i, 0) (so y'_i >= 0 where
/// the row is an inequality). For such x, y'^T A x <= y'^T b, hence
/// c^T x = y'^T A x + r^T x <= y'^T b + sum_j sup (r_j [lo_j, hi_j]) with r = c - A^T y',
/// and both terms are evaluated in outward-rounded interval arithmetic. An infeasible LP has
/// no such x and the bound holds vacuously.
pub fn safe_upper_bound(lp: &Lp, y: &[f64]) -> f64 {
    let n = lp.c.len();
    if y.len() != lp.rows.len() || lp.lo.len() != n || lp.hi.len() != n {
        return f64::INFINITY;
    }
    let pt = |v: f64| ival::point(v).unwrap_or(ival::ENTIRE);
    let mut r: Vec<Ival> = lp.c.iter().map(|&v| pt(v)).collect();
    let mut dual = ival::ZERO;
    for (row, &yi) in lp.rows.iter().zip(y) {
        let yi = if row.eq {
            pt(yi)
        } else {
            ival::max(pt(yi), ival::ZERO)
        };
        dual = yi.mul_add(pt(row.rhs), dual);
        for &(j, a) in &row.coef {
            match r.get_mut(j) {
                Some(rj) => *rj -= yi * pt(a),
                None => return f64::INFINITY,
            }
        }
    }
    let mut total = dual;
    for ((&rj, &l), &h) in r.iter().zip(&lp.lo).zip(&lp.hi) {
        let Some(bx) = ival::from_bounds(l, h) else {
            return f64::INFINITY;
        };
        if !(l.is_finite() && h.is_finite()) {
            return f64::INFINITY;
        }
        total += rj * bx;
    }
    let s = total.sup();
    if s.is_nan() {
        f64::INFINITY
    } else {
        s
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_arithmetic)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Clarabel's objective and dual vector (the untrusted solver, a dev-dependency).
    fn solve_max(lp: &Lp) -> Option<(f64, Vec<f64>)> {
        hjrl_lp::solve_max(&lp.c, &lp.row_refs(), &lp.lo, &lp.hi)
    }

    fn row(coef: &[f64], rhs: f64, eq: bool) -> Row {
        Row {
            coef: coef.iter().copied().enumerate().collect(),
            rhs,
            eq,
        }
    }

    /// max x1 + x2 s.t. x1 + 2 x2 <= 4, 3 x1 + x2 <= 6, 0 <= x <= 10: optimum 2.8 at
    /// (1.6, 1.2), dual (0.4, 0.2).
    fn textbook() -> Lp {
        Lp {
            c: vec![1.0, 1.0],
            rows: vec![row(&[1.0, 2.0], 4.0, false), row(&[3.0, 1.0], 6.0, false)],
            lo: vec![0.0; 2],
            hi: vec![10.0; 2],
        }
    }

    #[test]
    fn known_optimum_is_bounded_tightly() {
        let lp = textbook();
        let exact = safe_upper_bound(&lp, &[0.4, 0.2]);
        assert!((2.8..=2.8 * (1.0 + 1e-12)).contains(&exact), "{exact}");
        let (obj, y) = solve_max(&lp).unwrap();
        let b = safe_upper_bound(&lp, &y);
        assert!((obj - 2.8).abs() < 1e-6, "{obj}");
        assert!((2.8..=2.8 * (1.0 + 1e-6)).contains(&b), "{b} from {y:?}");
        // an equality row: max x1 + 2 x2 s.t. x1 + x2 = 1, 0 <= x, x2 <= 0.7 -> 1.7
        let lp = Lp {
            c: vec![1.0, 2.0],
            rows: vec![row(&[1.0, 1.0], 1.0, true)],
            lo: vec![0.0; 2],
            hi: vec![5.0, 0.7],
        };
        let (obj, y) = solve_max(&lp).unwrap();
        let b = safe_upper_bound(&lp, &y);
        assert!((obj - 1.7).abs() < 1e-6);
        assert!((1.7..=1.7 * (1.0 + 1e-6)).contains(&b), "{b} from {y:?}");
    }

    #[test]
    fn a_tampered_dual_only_loosens_the_bound() {
        let lp = textbook();
        let (_, y) = solve_max(&lp).unwrap();
        for (i, d) in [(0, 0.1), (0, -0.3), (1, 1.0), (1, -5.0)] {
            let mut t = y.clone();
            t[i] += d;
            let b = safe_upper_bound(&lp, &t);
            assert!(b >= 2.8, "tampered {t:?}: {b}");
        }
        assert!(safe_upper_bound(&lp, &[f64::NAN, 0.0]).is_infinite());
        assert!(safe_upper_bound(&lp, &[0.4]).is_infinite());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Random LPs with x = 0 feasible: the bound from Clarabel's dual and from an arbitrary
        /// vector is >= the objective of every sampled feasible point.
        #[test]
        fn bound_dominates_feasible_points(
            a in proptest::collection::vec(-2.0f64..2.0, 12),
            b in proptest::collection::vec(0.0f64..3.0, 4),
            c in proptest::collection::vec(-1.0f64..1.0, 3),
            junk in proptest::collection::vec(-1.0f64..1.0, 4),
            pts in proptest::collection::vec(proptest::collection::vec(-1.0f64..1.0, 3), 64),
        ) {
            let lp = Lp {
                c: c.clone(),
                rows: (0..4).map(|i| row(&a[3 * i..3 * i + 3], b[i], false)).collect(),
                lo: vec![-1.0; 3],
                hi: vec![1.0; 3],
            };
            let mut duals = vec![junk];
            if let Some((_, y)) = solve_max(&lp) {
                duals.push(y);
            }
            for y in &duals {
                let bound = safe_upper_bound(&lp, y);
                for x in &pts {
                    let feasible = (0..4).all(|i| (0..3).map(|j| a[3 * i + j] * x[j]).sum::<f64>() <= b[i]);
                    if feasible {
                        let obj: f64 = (0..3).map(|j| c[j] * x[j]).sum();
                        prop_assert!(obj <= bound + 1e-12, "{obj} > {bound}");
                    }
                }
            }
        }
    }
}
