//! UNTRUSTED: the searches of the network checks (`bellman_residual`, `lipschitz`,
//! `hjb_residual`): a branch and bound over the ROI each ([`super::boxes`]), with the
//! trusted crate's box bounds, and the LP dual vectors Clarabel proposes for the Lipschitz
//! leaves it tightens. Their final partitions are the hints `hints.residual`,
//! `hints.lipschitz`, `hints.hjb_residual` (proofs-notes/box_hints.md).

use super::boxes::{search, start_cells, Searched, Settings};
use crate::format::decimal::Dec;
use crate::format::error::{InputError, InputErrorKind};
use crate::format::network::NetworkModel;
use crate::format::problem_model::ProblemModel;
use crate::verify::exact::enclose;
use crate::verify::interval_model::IntervalModel;
use crate::verify::network::forward::NetEval;
use crate::verify::network::gradient::Gradient;
use crate::verify::network::hjb::Hjb;
use crate::verify::network::partition::RoiCells;
use crate::verify::network::residual::BoxResidual;
use crate::verify::shard::Shard;

/// How the Lipschitz constant's boxes are bounded while searching.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LipschitzMethod {
    /// the Taylor-model Jacobian only
    Interval,
    /// the same, tightened by the LP relaxation (Clarabel's duals) on the first boxes the
    /// search would split
    Lp,
    /// both searches; the hint keeps the one with the smaller bound
    Both,
}

/// The searches' settings (`hjrl prove --residual-cells ...`).
#[derive(Clone, Debug)]
pub struct NetworkSearch {
    /// residual: cells per axis of the starting partition (`None`: the problem grid's cells)
    pub residual_cells: Option<usize>,
    pub residual_depth: u32,
    pub residual_budget: usize,
    /// residual: most boxes on which the Lipschitz bound is tried before bisecting
    pub residual_fallback: usize,
    pub lipschitz_method: LipschitzMethod,
    pub lipschitz_cells: usize,
    pub lipschitz_depth: u32,
    pub lipschitz_budget: usize,
    /// most boxes the LP tightens
    pub lp_boxes: usize,
    pub hjb_cells: usize,
    pub hjb_depth: u32,
    pub hjb_budget: usize,
    /// `hjrl prove --shard I/N`: search this slice of every partition's start cells, with
    /// the slice's share of each budget
    pub shard: Shard,
}

/// The start cells `shard` searches of `roi`, and its share of `budget` (at least one box
/// per start cell).
fn share(shard: Shard, roi: &RoiCells, budget: usize) -> (std::ops::Range<usize>, usize) {
    let slice = shard.range(roi.count());
    let part = (budget as u128 * slice.len() as u128 / roi.count().max(1) as u128) as usize;
    (slice.clone(), part.max(slice.len()))
}

impl Default for NetworkSearch {
    fn default() -> Self {
        NetworkSearch {
            residual_cells: None,
            residual_depth: 8,
            residual_budget: 500_000,
            residual_fallback: 0,
            lipschitz_method: LipschitzMethod::Interval,
            lipschitz_cells: 16,
            lipschitz_depth: 12,
            lipschitz_budget: 200_000,
            lp_boxes: 32,
            hjb_cells: 64,
            hjb_depth: 10,
            hjb_budget: 400_000,
            shard: Shard::WHOLE,
        }
    }
}

/// Each search stops once its largest bound is within this factor of its lower bound
/// (residual, Lipschitz, HJB), unless a claim decides it first.
pub const RATIOS: [f64; 3] = [1.3, 1.05, 1.3];

/// A claim as an f64 just below it, to steer a search (the checker compares exactly).
fn steering(claim: &Option<Dec>) -> Option<f64> {
    claim.as_ref().map(|c| enclose(&c.to_rational()).inf())
}

/// The residual search's starting partition: `--residual-cells` per axis, or the problem
/// grid's cells lowered to fit a quarter of the budget.
pub fn residual_cells(p: &ProblemModel, s: &NetworkSearch) -> Result<Vec<usize>, InputError> {
    let grid: Vec<usize> = p
        .shape()
        .iter()
        .map(|&k| k.saturating_sub(1).max(1))
        .collect();
    let cells = match s.residual_cells {
        Some(c) => vec![c.max(1); p.dim],
        None => start_cells(&grid, s.residual_budget),
    };
    let fits = cells
        .iter()
        .try_fold(1usize, |a, &c| a.checked_mul(c))
        .is_some_and(|t| t <= s.residual_budget);
    if !fits {
        return Err(InputError::new(
            "--residual-cells",
            InputErrorKind::Invalid(format!(
                "the residual search starts from {} cells per axis in {} dimensions, more than the budget of {} boxes (--residual-budget)",
                cells.first().copied().unwrap_or(0),
                p.dim,
                s.residual_budget
            )),
        ));
    }
    Ok(cells)
}

/// The residual's partition (leaves where the Lipschitz bound helped are marked).
pub fn residual(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &NetworkModel,
    s: &NetworkSearch,
    claim: &Option<Dec>,
) -> Result<Searched, InputError> {
    let op = BoxResidual::new(p, m, net);
    let roi = RoiCells::new(p, &residual_cells(p, s)?);
    let (slice, budget) = share(s.shard, &roi, s.residual_budget);
    let settings = Settings {
        cells: roi.cells.clone(),
        max_depth: s.residual_depth,
        budget,
        slice,
        ratio: RATIOS[0],
        claim: steering(claim),
        tighten_budget: s.residual_fallback,
    };
    let lip = |xc: &[f64], r: &[f64]| Some((op.lipschitz_bound(xc, r), Vec::new()));
    Ok(search(&op, &roi, &settings, Some(&lip)))
}

/// The Lipschitz constant's partition, with Clarabel's duals on the LP leaves.
pub fn lipschitz(
    p: &ProblemModel,
    net: &NetworkModel,
    s: &NetworkSearch,
    claim: &Option<Dec>,
) -> Searched {
    let g = Gradient::new(NetEval::new(net, p.dim));
    let roi = RoiCells::new(
        p,
        &start_cells(&vec![s.lipschitz_cells; p.dim], s.lipschitz_budget),
    );
    let (slice, budget) = share(s.shard, &roi, s.lipschitz_budget);
    let run = |lp: bool| {
        let settings = Settings {
            cells: roi.cells.clone(),
            max_depth: s.lipschitz_depth,
            budget,
            slice: slice.clone(),
            ratio: RATIOS[1],
            claim: steering(claim),
            tighten_budget: if lp { s.lp_boxes } else { 0 },
        };
        let tighten = |xc: &[f64], r: &[f64]| {
            let b = g.lp_boxes(xc, r);
            let duals = crate::search::lp::gradient_duals(&g, &b);
            Some((g.lp_bound_with(&b, &duals), duals))
        };
        search(&g, &roi, &settings, lp.then_some(&tighten as _))
    };
    match s.lipschitz_method {
        LipschitzMethod::Interval => run(false),
        LipschitzMethod::Lp => run(true),
        LipschitzMethod::Both => {
            let (a, b) = (run(false), run(true));
            if b.sup < a.sup {
                b
            } else {
                a
            }
        }
    }
}

/// The HJB residual's partition.
pub fn hjb(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &NetworkModel,
    s: &NetworkSearch,
    claim: &Option<Dec>,
) -> Searched {
    let op = Hjb::new(p, m, net);
    let roi = RoiCells::new(p, &start_cells(&vec![s.hjb_cells; p.dim], s.hjb_budget));
    let (slice, budget) = share(s.shard, &roi, s.hjb_budget);
    let settings = Settings {
        cells: roi.cells.clone(),
        max_depth: s.hjb_depth,
        budget,
        slice,
        ratio: RATIOS[2],
        claim: steering(claim),
        tighten_budget: 0,
    };
    search(&op, &roi, &settings, None)
}
