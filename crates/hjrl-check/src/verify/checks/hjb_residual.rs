//! `hjb_residual` (network values, travel cost, infinite horizon): a proved bound on
//! sup over the ROI of |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }|, the residual
//! of the discounted HJB equation (paper, eq. "discounted HJB"; proofs-notes/hjb_residual.md),
//! by branch and bound over boxes ([`crate::verify::network::hjb`]).

use crate::format::decimal::Dec;
use crate::format::model::ProblemModel;
use crate::format::network::NetworkModel;
use crate::format::report_v1::CheckReport;
use crate::verify::checks::bellman_residual::{histogram, piece_text};
use crate::verify::exact::{le_f64_rat, print_lower, print_upper};
use crate::verify::model::IntervalModel;
use crate::verify::network::bnb::{search, start_cells, Grid, Outcome, Settings, Stop};
use crate::verify::network::hjb::Hjb;
use crate::verify::report;
use std::time::Instant;

#[doc = include_str!("../../../../../proofs-notes/hjb_residual.md")]
pub mod note {}

/// Starting cells per axis (lowered in higher dimensions to fit the budget).
pub const CELLS: usize = 64;
/// Most boxes the search bounds by default (`--hjb-budget`).
pub const BUDGET: usize = 400_000;
/// Without a claim the search stops once its bound is within this factor of its lower bound.
pub const TARGET_RATIO: f64 = 1.3;

/// The search and its geometry.
#[derive(Clone, Debug)]
pub struct HjbResidual {
    pub out: Outcome,
    pub grid: Grid,
    pub seconds: f64,
}

/// Runs the branch and bound (`claim`: the claimed bound, steering only).
pub fn compute(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &NetworkModel,
    cells: usize,
    budget: usize,
    claim: Option<f64>,
) -> HjbResidual {
    let t = Instant::now();
    let hjb = Hjb::new(p, m, net);
    let grid = Grid::new(p, &start_cells(&vec![cells; p.dim], budget));
    let settings = Settings {
        cells: grid.cells.clone(),
        max_depth: 10,
        budget,
        ratio: TARGET_RATIO,
        claim,
        tighten_budget: 0,
    };
    let out = search(&hjb, &grid, &settings, &|_| {});
    HjbResidual {
        out,
        grid,
        seconds: t.elapsed().as_secs_f64(),
    }
}

fn boxes(grid: &Grid, piece: &crate::verify::network::bnb::Piece) -> String {
    piece_text(grid, piece)
        .iter()
        .map(|[a, b]| format!("[{a}, {b}]"))
        .collect::<Vec<_>>()
        .join(" x ")
}

/// The row.
pub fn check(claim: Option<&Dec>, r: &HjbResidual) -> CheckReport {
    let o = &r.out;
    let stop = match o.stop {
        Stop::Tight => "tight",
        Stop::Depth => "depth limit",
        Stop::Budget => "budget",
    };
    let how = format!(
        "sup over the ROI of |lambda W - opt_u (h + grad W . f)| <= {}, attained on the box {}; {} cells of {}, {} boxes bounded, depth <= {}, stopped: {stop}; >= {} at the center of {}",
        print_upper(o.sup),
        boxes(&r.grid, &o.worst),
        r.grid.count(),
        r.grid.cells.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("x"),
        o.bounded,
        o.deepest,
        print_lower(o.lower),
        boxes(&r.grid, &o.lower_at),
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
    row.attained_at = Some(piece_text(&r.grid, &o.worst));
    row.histogram = Some(histogram(&o.per_cell));
    row
}
