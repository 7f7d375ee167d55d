//! `fixed_point_distance` (infinite horizon): ||V - V*||_inf <= eps_hi / (1 - gamma_hi).

use crate::format::report_v1::CheckReport;
use crate::verify::checks::bellman_residual::Residual;
use crate::verify::exact::print_upper;
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival;
use crate::verify::report;

#[doc = include_str!("../../../../../proofs-notes/fixed_point_distance.md")]
pub mod note {}

/// B >= eps_hi / (1 - gamma): the sup of the interval quotient point(eps_hi) / (1 - gamma),
/// rounded outward; +inf when 1 - gamma is not certainly positive.
pub fn bound(m: &IntervalModel, eps_hi: f64) -> f64 {
    let Some(eps) = ival::point(eps_hi) else {
        return f64::INFINITY;
    };
    let gap = ival::ONE - m.gamma;
    if !ival::certainly_le(ival::ZERO, gap) || gap.contains(0.0) {
        return f64::INFINITY;
    }
    (eps / gap).sup()
}

/// The check: passes when `bellman_residual` passed and the bound is finite.
pub fn check(m: &IntervalModel, r: &Residual, residual_passed: bool) -> CheckReport {
    check_bound(
        m,
        r.hi,
        residual_passed,
        "||V - V*||_inf <= {} where V* is the unique fixed point of the discrete operator T on the grid (Banach)",
    )
}

/// The check of a network value: W against the fixed point of T on bounded functions of
/// the ROI (next states clamped), from the continuum residual.
pub fn check_network(m: &IntervalModel, eps_hi: f64, residual_passed: bool) -> CheckReport {
    check_bound(
        m,
        eps_hi,
        residual_passed,
        "sup over the ROI of |W - V*| <= {} where V* is the unique bounded fixed point of T on functions of the ROI, next states clamped to it or wrapped around its periodic axes (Banach)",
    )
}

fn check_bound(m: &IntervalModel, eps_hi: f64, residual_passed: bool, what: &str) -> CheckReport {
    let b = bound(m, eps_hi);
    let text = print_upper(b);
    let finite = b.is_finite();
    let detail = if residual_passed && finite {
        what.replacen("{}", &text, 1)
    } else if residual_passed {
        "no finite bound: 1 - gamma is not certainly positive".to_string()
    } else if !finite {
        "not established: bellman_residual failed (no finite residual bound)".to_string()
    } else {
        format!(
            "not established: bellman_residual failed (the bound {text} = eps_hi / (1 - gamma_hi) would follow from it)"
        )
    };
    report::check(
        "fixed_point_distance",
        residual_passed && finite,
        None,
        Some(text),
        detail,
    )
}
