//! Best-first branch and bound over the ROI: a proved supremum of a nonnegative quantity
//! (the Bellman residual, a gradient norm, the HJB residual) from per-box bounds.
//!
//! Whatever the quantity, a [`Bounder`] bounds it on one box and at the box center; the
//! search splits the box with the largest bound until that bound is within a factor of the
//! best lower bound, decides a claim, or hits the depth limit or the budget. The supremum it
//! reports is the largest bound over a partition of the ROI, so it is proved whenever every
//! box bound is (floating point here only orders and stops the search).

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::float_arithmetic, clippy::neg_cmp_op_on_partial_ord)]

use crate::format::model::ProblemModel;
use crate::verify::exact::enclose;
use crate::verify::ival::{self, Ival};
use num_bigint::BigInt;
use num_rational::BigRational;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// What a quantity q >= 0 of one box is bounded by.
#[derive(Clone, Copy, Debug)]
pub struct BoxBound {
    /// sup over the box of q <= upper (+inf when nothing could be proved)
    pub upper: f64,
    /// q at the box center >= lower
    pub lower: f64,
    /// an enclosure of W over the box (ENTIRE where the bounder does not compute it)
    pub value: Ival,
}

/// Bounds a quantity q >= 0 on boxes.
pub trait Bounder: Sync {
    /// Guarantee: sup over the box xc +- r of q <= upper, and q(xc) >= lower.
    fn bound_box(&self, xc: &[f64], r: &[f64]) -> BoxBound;

    /// A second, costlier bound on sup over the box of q, tried once on a box the search
    /// would otherwise split (`None`: this bounder has none).
    ///
    /// Guarantee: when `Some(b)`, sup over the box xc +- r of q <= b.
    fn tighten(&self, _xc: &[f64], _r: &[f64]) -> Option<f64> {
        None
    }
}

/// How far to search.
#[derive(Clone, Debug)]
pub struct Settings {
    /// cells per axis of the starting partition
    pub cells: Vec<usize>,
    /// most bisections of a cell
    pub max_depth: u32,
    /// most boxes bounded in all (the starting cells included)
    pub budget: usize,
    /// stop once the largest bound is within this factor of the proved lower bound
    pub ratio: f64,
    /// with a claim: stop once the largest bound is below it (proved) or the lower bound
    /// above it (refuted), instead of the ratio rule
    pub claim: Option<f64>,
    /// most boxes on which `Bounder::tighten` is tried (0: never)
    pub tighten_budget: usize,
}

impl Settings {
    /// Whether a box with bound `upper` still needs splitting, given the lower bound.
    fn open(&self, upper: f64, lower: f64) -> bool {
        match self.claim {
            Some(c) => upper > c && lower <= c,
            None => upper > self.ratio * lower,
        }
    }
}

/// A box: cell `cell` (flat, C order) bisected `level` times, piece `local` per axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    pub cell: usize,
    pub level: u32,
    pub local: Vec<u64>,
}

#[derive(Clone, Debug)]
struct Leaf {
    piece: Piece,
    b: BoxBound,
    /// whether `Bounder::tighten` was tried on this box
    tightened: bool,
}

impl PartialEq for Leaf {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Leaf {}
impl PartialOrd for Leaf {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Leaf {
    /// by bound, then (deterministically) by position
    fn cmp(&self, o: &Self) -> Ordering {
        self.b
            .upper
            .total_cmp(&o.b.upper)
            .then_with(|| o.piece.cell.cmp(&self.piece.cell))
            .then_with(|| o.piece.level.cmp(&self.piece.level))
            .then_with(|| o.piece.local.cmp(&self.piece.local))
    }
}

/// Why the search stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// the largest bound is within `ratio` of the lower bound, or decides the claim
    Tight,
    /// the box with the largest bound is at the depth limit
    Depth,
    /// the box budget is spent
    Budget,
}

/// The search's result.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// sup over the ROI of q <= sup
    pub sup: f64,
    /// where the bound `sup` is attained (a box of the final partition)
    pub worst: Piece,
    /// q >= lower at the center of `lower_at`
    pub lower: f64,
    pub lower_at: Piece,
    /// per starting cell: the largest bound over its boxes
    pub per_cell: Vec<f64>,
    /// boxes bounded, boxes in the final partition, deepest level reached
    pub bounded: usize,
    /// boxes on which `Bounder::tighten` was tried
    pub tightened: usize,
    pub leaves: usize,
    pub deepest: u32,
    pub stop: Stop,
}

/// The boxes' geometry: the ROI split into `cells[k]` equal parts per axis.
#[derive(Clone, Debug)]
pub struct Grid {
    lo: Vec<Ival>,
    h: Vec<Ival>,
    pub cells: Vec<usize>,
}

impl Grid {
    pub fn new(p: &ProblemModel, cells: &[usize]) -> Grid {
        let (lo, h) = p
            .axes
            .iter()
            .zip(cells)
            .map(|(a, &c)| {
                let n = BigRational::from_integer(BigInt::from(c.max(1)));
                (enclose(&a.lo), enclose(&((&a.hi - &a.lo) / n)))
            })
            .unzip();
        Grid {
            lo,
            h,
            cells: cells.to_vec(),
        }
    }

    /// The number of cells (saturating; [`start_cells`] keeps it within a budget).
    pub fn count(&self) -> usize {
        self.cells.iter().fold(1usize, |a, &c| a.saturating_mul(c))
    }

    /// The multi-index of a flat cell number (C order).
    pub fn index(&self, flat: usize) -> Vec<usize> {
        let mut idx = vec![0; self.cells.len()];
        let mut r = flat;
        for k in (0..self.cells.len()).rev() {
            idx[k] = r % self.cells[k];
            r /= self.cells[k];
        }
        idx
    }

    /// Enclosures [a_k, b_k] of the piece per axis (they contain the exact piece, so the
    /// pieces of a partition cover the ROI).
    pub fn bounds(&self, piece: &Piece) -> Vec<Ival> {
        let idx = self.index(piece.cell);
        let den = ival::point_u64(1u64 << piece.level).unwrap_or(ival::ENTIRE);
        (0..self.cells.len())
            .map(|k| {
                let base = (idx[k] as u64) << piece.level;
                let a = ival::point_u64(base + piece.local[k]).unwrap_or(ival::ENTIRE);
                let b = ival::point_u64(base + piece.local[k] + 1).unwrap_or(ival::ENTIRE);
                let lo = self.h[k].mul_add(a / den, self.lo[k]);
                let hi = self.h[k].mul_add(b / den, self.lo[k]);
                lo.convex_hull(hi)
            })
            .collect()
    }

    /// A center and half widths whose box contains the piece.
    pub fn center_radius(&self, piece: &Piece) -> (Vec<f64>, Vec<f64>) {
        self.bounds(piece)
            .into_iter()
            .map(|b| {
                let c = ival::mid(b);
                let cp = ival::point(c).unwrap_or(ival::ENTIRE);
                let (lo, hi) = (
                    ival::point(b.inf()).unwrap_or(ival::ENTIRE),
                    ival::point(b.sup()).unwrap_or(ival::ENTIRE),
                );
                let r = ival::max(cp - lo, hi - cp).sup();
                (c, r)
            })
            .unzip()
    }

    fn children(&self, p: &Piece) -> Vec<Piece> {
        let n = self.cells.len();
        (0..(1u64 << n))
            .map(|c| Piece {
                cell: p.cell,
                level: p.level + 1,
                local: (0..n).map(|k| 2 * p.local[k] + (c >> k & 1)).collect(),
            })
            .collect()
    }
}

/// Cells per axis of a starting partition: `requested` per axis, the largest axes lowered
/// one cell at a time (never below 1) until the partition has at most a quarter of
/// `budget` boxes, so that the search keeps three quarters of its budget for splitting.
/// Guarantee: the product of the result is <= max(1, budget / 4).
pub fn start_cells(requested: &[usize], budget: usize) -> Vec<usize> {
    let cap = (budget / 4).max(1);
    let mut c: Vec<usize> = requested.iter().map(|&x| x.max(1)).collect();
    let total = |c: &[usize]| c.iter().try_fold(1usize, |a, &x| a.checked_mul(x));
    while total(&c).is_none_or(|t| t > cap) {
        // lower the largest axis: by a tenth when it is large, else by one
        let Some((k, &big)) = c.iter().enumerate().max_by_key(|&(_, &x)| x) else {
            break;
        };
        if big <= 1 {
            break;
        }
        c[k] = big - (big / 10).max(1);
    }
    c
}

fn bound<B: Bounder>(op: &B, grid: &Grid, piece: Piece) -> Leaf {
    let (c, r) = grid.center_radius(&piece);
    Leaf {
        b: op.bound_box(&c, &r),
        piece,
        tightened: false,
    }
}

/// Bounds every starting cell, then splits the box with the largest bound (in batches) until
/// the bound is within `ratio` of the best proved lower bound, the depth limit or the budget.
/// Deterministic: the batches and their order do not depend on the number of threads.
pub fn search<B: Bounder>(op: &B, grid: &Grid, s: &Settings, progress: &dyn Fn(usize)) -> Outcome {
    let n = grid.cells.len();
    let count = grid.count();
    if count > s.budget {
        // nothing is allocated: the starting partition alone is over the budget
        let none = Piece {
            cell: 0,
            level: 0,
            local: vec![0; n],
        };
        return Outcome {
            sup: f64::INFINITY,
            worst: none.clone(),
            lower: 0.0,
            lower_at: none,
            per_cell: Vec::new(),
            bounded: 0,
            tightened: 0,
            leaves: 0,
            deepest: 0,
            stop: Stop::Budget,
        };
    }
    let first: Vec<Leaf> = (0..count)
        .into_par_iter()
        .map(|cell| {
            bound(
                op,
                grid,
                Piece {
                    cell,
                    level: 0,
                    local: vec![0; n],
                },
            )
        })
        .collect();
    let mut bounded = count;
    progress(bounded);
    let mut lower = 0.0f64;
    let mut lower_at = first.first().map(|l| l.piece.clone()).unwrap_or(Piece {
        cell: 0,
        level: 0,
        local: vec![0; n],
    });
    for l in &first {
        if l.b.lower > lower {
            lower = l.b.lower;
            lower_at = l.piece.clone();
        }
    }
    let mut heap: BinaryHeap<Leaf> = first.into_iter().collect();
    let mut tightened = 0usize;
    let batch = 64usize;
    let stop = loop {
        let Some(top) = heap.peek() else {
            break Stop::Tight;
        };
        if !s.open(top.b.upper, lower) {
            break Stop::Tight;
        }
        if top.piece.level >= s.max_depth {
            break Stop::Depth;
        }
        // a split bounds 2^n children: take only as many boxes as the budget still covers
        let kids_each = u32::try_from(n)
            .ok()
            .and_then(|n| 1usize.checked_shl(n))
            .filter(|&k| k > 0 && n < usize::BITS as usize)
            // a split into more than 1/16 of the budget is not worth it (high dimensions:
            // the search then reports the bound of its starting partition)
            .filter(|&k| k <= s.budget / 16);
        let Some(room) = kids_each.map(|k| s.budget.saturating_sub(bounded) / k) else {
            break Stop::Budget;
        };
        if room == 0 {
            break Stop::Budget;
        }
        let mut take = Vec::new();
        while take.len() < batch.min(room) {
            match heap.peek() {
                Some(t) if t.piece.level < s.max_depth && s.open(t.b.upper, lower) => {
                    if let Some(t) = heap.pop() {
                        take.push(t);
                    }
                }
                _ => break,
            }
        }
        // boxes not yet tightened get the costlier bound first (within its budget)
        let mut split = Vec::with_capacity(take.len());
        let mut fresh = Vec::new();
        for t in take {
            if !t.tightened && tightened + fresh.len() < s.tighten_budget {
                fresh.push(t);
            } else {
                split.push(t);
            }
        }
        if !fresh.is_empty() {
            tightened += fresh.len();
            let retried: Vec<Leaf> = fresh
                .into_par_iter()
                .map(|mut t| {
                    let (c, r) = grid.center_radius(&t.piece);
                    if let Some(b) = op.tighten(&c, &r) {
                        if b < t.b.upper {
                            t.b.upper = b;
                        }
                    }
                    t.tightened = true;
                    t
                })
                .collect();
            heap.extend(retried);
        }
        let take = split;
        let kids: Vec<Leaf> = take
            .par_iter()
            .flat_map_iter(|t| grid.children(&t.piece))
            .collect::<Vec<Piece>>()
            .into_par_iter()
            .map(|p| bound(op, grid, p))
            .collect();
        bounded += kids.len();
        progress(bounded);
        for k in kids {
            if k.b.lower > lower {
                lower = k.b.lower;
                lower_at = k.piece.clone();
            }
            heap.push(k);
        }
    };
    let leaves = heap.into_vec();
    let mut per_cell = vec![0.0f64; count];
    let mut deepest = 0;
    let mut worst: Option<&Leaf> = None;
    for l in &leaves {
        let slot = &mut per_cell[l.piece.cell];
        if !(l.b.upper <= *slot) {
            *slot = l.b.upper;
        }
        deepest = deepest.max(l.piece.level);
        if worst.is_none_or(|w| l > w) {
            worst = Some(l);
        }
    }
    let (sup, worst) = worst.map_or((f64::INFINITY, lower_at.clone()), |w| {
        (w.b.upper, w.piece.clone())
    });
    Outcome {
        sup,
        worst,
        lower,
        lower_at,
        per_cell,
        bounded,
        tightened,
        leaves: leaves.len(),
        deepest,
        stop,
    }
}
