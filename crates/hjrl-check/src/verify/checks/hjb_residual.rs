//! `hjb_residual` (network values, travel cost, infinite horizon): a proved bound on
//! sup over the ROI of |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }|, the residual
//! of the discounted HJB equation (paper, eq. "discounted HJB"; proofs-notes/hjb_residual.md),
//! on the boxes of its hint ([`crate::verify::network::hjb`], proofs-notes/box_hints.md).

use crate::format::box_hint::BoxHint;
use crate::format::decimal::Dec;
use crate::format::network::NetworkModel;
use crate::format::problem_model::ProblemModel;
use crate::format::report_v1::CheckReport;
use crate::verify::checks::bellman_residual::{box_text, histogram, partition_text, piece_text};
use crate::verify::exact::{le_f64_rat, print_lower, print_upper};
use crate::verify::interval_model::IntervalModel;
use crate::verify::network::hjb::Hjb;
use crate::verify::network::partition::{bound_hint_slice, Outcome, RoiCells};
use crate::verify::report;

#[doc = include_str!("../../../../../proofs-notes/hjb_residual.md")]
pub mod note {}

/// The bound on the hint's partition.
#[derive(Clone, Debug)]
pub struct HjbResidual {
    pub out: Outcome,
    pub roi: RoiCells,
}

/// Bounds the HJB residual on every leaf of the start cells `cells` of the hint
/// `hints.hjb_residual` (all of them, or a shard's slice): the raw outcome
/// ([`Outcome::finished`] once every slice is merged); `Err` says why the hint is rejected.
pub fn compute_slice(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &NetworkModel,
    hint: &BoxHint,
    cells: std::ops::Range<usize>,
) -> Result<Outcome, String> {
    if !hint.duals.is_empty() {
        return Err("an HJB residual hint carries no dual words".into());
    }
    let hjb = Hjb::new(p, m, net);
    let roi = RoiCells::of_hint(p, hint)?;
    let cells = cells.start.min(roi.count())..cells.end.min(roi.count());
    bound_hint_slice(&hjb, &roi, &hint.tokens, None, cells)
}

/// The row.
pub fn check(claim: Option<&Dec>, r: &HjbResidual) -> CheckReport {
    let o = &r.out;
    let how = format!(
        "sup over the ROI of |lambda W - opt_u opp_d (h + grad W . f)| <= {} (opp_d over the disturbances of a game), attained on the box {}; {}; >= {} at the center of {}",
        print_upper(o.sup),
        box_text(&r.roi, &o.worst),
        partition_text(&r.roi, o, ""),
        print_lower(o.lower),
        box_text(&r.roi, &o.lower_at),
    );
    let proved = Some(print_upper(o.sup));
    let mut row = match claim {
        None => report::check(
            "hjb_residual",
            true,
            None,
            proved,
            format!("{how} (no claim)"),
        ),
        Some(c) => super::bound_row(
            "hjb_residual",
            c,
            le_f64_rat(o.sup, &c.to_rational()),
            o.lower,
            print_upper(o.sup),
            &how,
        ),
    };
    row.attained_at = Some(piece_text(&r.roi, &o.worst));
    row.histogram = Some(histogram(&o.per_cell));
    row
}
