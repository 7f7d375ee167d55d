//! UNTRUSTED: Clarabel proposes a dual vector for a linear program; the checker
//! (`hjrl_check::verify::lp::safe_upper_bound`) turns any such vector into a rigorous bound.
//! A crate of its own so that the trusted crate never links Clarabel (only its tests do).

#![forbid(unsafe_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// One constraint row: sum_j coef_j x_j <= rhs, or = rhs when `eq`.
pub type RowRef<'a> = (&'a [(usize, f64)], f64, bool);

/// max c^T x subject to `rows` and lo <= x <= hi, solved in floating point: Clarabel's
/// objective (c^T x of its primal point) and its dual vector for the rows (in their order).
/// `None` when Clarabel does not report the problem solved.
pub fn solve_max(c: &[f64], rows: &[RowRef], lo: &[f64], hi: &[f64]) -> Option<(f64, Vec<f64>)> {
    let n = c.len();
    // rows: the equalities first (zero cone), then the inequalities and the box
    let eq: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].2).collect();
    let le: Vec<usize> = (0..rows.len()).filter(|&i| !rows[i].2).collect();
    let (mut ri, mut ci, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, &i) in eq.iter().chain(&le).enumerate() {
        for &(j, a) in rows[i].0 {
            ri.push(k);
            ci.push(j);
            vals.push(a);
        }
        b.push(rows[i].1);
    }
    let mut k = eq.len() + le.len();
    for j in 0..n {
        ri.extend([k, k + 1]);
        ci.extend([j, j]);
        vals.extend([1.0, -1.0]);
        b.extend([hi[j], -lo[j]]);
        k += 2;
    }
    let a = CscMatrix::new_from_triplets(k, n, ri, ci, vals);
    let p = CscMatrix::<f64>::zeros((n, n));
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    let cones = [
        SupportedConeT::ZeroConeT(eq.len()),
        SupportedConeT::NonnegativeConeT(k - eq.len()),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    if sol.status != SolverStatus::Solved {
        return None;
    }
    let mut y = vec![0.0; rows.len()];
    for (pos, &i) in eq.iter().chain(&le).enumerate() {
        y[i] = sol.z[pos];
    }
    Some((-sol.obj_val, y))
}
