//! UNTRUSTED: Clarabel's dual vectors for the checker's LP bound (the prover writes them into
//! `hints.lipschitz`; any vector gives a rigorous bound there, `verify::lp`).

use hjrl_check::verify::lp::Lp;

/// Clarabel's dual vector for `lp` (`None` when it does not report the LP solved).
pub fn duals(lp: &Lp) -> Option<Vec<f64>> {
    hjrl_lp::solve_max(&lp.c, &lp.row_refs(), &lp.lo, &lp.hi).map(|(_, y)| y)
}

/// Clarabel's dual vectors for every LP of the Lipschitz bound over the box of `b`, in the
/// order `Gradient::lp_bound_with` reads them (a zero vector where Clarabel gives none).
pub fn gradient_duals(
    g: &hjrl_check::verify::network::gradient::Gradient,
    b: &hjrl_check::verify::network::gradient::Backward,
) -> Vec<f64> {
    let rows = g.lp_rows();
    g.lp_programs(b)
        .iter()
        .flat_map(|lp| {
            duals(lp)
                .filter(|y| y.len() == rows)
                .unwrap_or_else(|| vec![0.0; rows])
        })
        .collect()
}

/// The LP bound on sup over the box of `b` of ||grad W||_1 with Clarabel's duals.
pub fn gradient_lp_bound(
    g: &hjrl_check::verify::network::gradient::Gradient,
    b: &hjrl_check::verify::network::gradient::Backward,
) -> f64 {
    g.lp_bound_with(b, &gradient_duals(g, b))
}
