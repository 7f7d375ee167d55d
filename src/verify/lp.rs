//! A rigorous upper bound on a linear program's maximum from any dual vector (Neumaier &
//! Shcherbina, "Safe bounds in linear and mixed-integer linear programming", Math. Program.
//! 99, 2004). The LP solver that proposes the dual vector (Clarabel, `search::lp`) is not
//! trusted: whatever vector it returns, the bound below holds (proofs-notes/lp_dual_bound.md).

use crate::verify::ival::{self, Ival};

#[doc = include_str!("../../proofs-notes/lp_dual_bound.md")]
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
