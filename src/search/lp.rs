//! UNTRUSTED: Clarabel's dual vectors for the checker's LP bound
//! ([`hjrl_check::verify::lp::DualSource`]); any vector gives a rigorous bound there.

use hjrl_check::verify::lp::Lp;

/// Clarabel's dual vector for `lp` (`None` when it does not report the LP solved).
pub fn duals(lp: &Lp) -> Option<Vec<f64>> {
    hjrl_lp::solve_max(&lp.c, &lp.row_refs(), &lp.lo, &lp.hi).map(|(_, y)| y)
}
