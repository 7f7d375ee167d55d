//! UNTRUSTED: Clarabel proposes a dual vector for a [`crate::verify::lp::Lp`]; the checker
//! turns any such vector into a rigorous bound (`verify::lp::safe_upper_bound`).

use crate::verify::lp::Lp;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// The LP solved in floating point: Clarabel's objective (c^T x of its primal point) and
/// its dual vector for the LP's rows (in their order). `None` when Clarabel does not report
/// the problem solved.
pub fn solve_max(lp: &Lp) -> Option<(f64, Vec<f64>)> {
    let n = lp.c.len();
    // rows: the equalities first (zero cone), then the inequalities and the box
    let eq: Vec<usize> = (0..lp.rows.len()).filter(|&i| lp.rows[i].eq).collect();
    let le: Vec<usize> = (0..lp.rows.len()).filter(|&i| !lp.rows[i].eq).collect();
    let (mut ri, mut ci, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, &i) in eq.iter().chain(&le).enumerate() {
        for &(j, a) in &lp.rows[i].coef {
            ri.push(k);
            ci.push(j);
            vals.push(a);
        }
        b.push(lp.rows[i].rhs);
    }
    let mut k = eq.len() + le.len();
    for j in 0..n {
        ri.extend([k, k + 1]);
        ci.extend([j, j]);
        vals.extend([1.0, -1.0]);
        b.extend([lp.hi[j], -lp.lo[j]]);
        k += 2;
    }
    let a = CscMatrix::new_from_triplets(k, n, ri, ci, vals);
    let p = CscMatrix::<f64>::zeros((n, n));
    let q: Vec<f64> = lp.c.iter().map(|v| -v).collect();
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
    let mut y = vec![0.0; lp.rows.len()];
    for (pos, &i) in eq.iter().chain(&le).enumerate() {
        y[i] = sol.z[pos];
    }
    Some((-sol.obj_val, y))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::verify::lp::{safe_upper_bound, Row};
    use proptest::prelude::*;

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
