//! UNTRUSTED: best-first branch and bound over the ROI, and the hint it leaves
//! (`hjrl/box-hint/v1`). The search splits the box with the largest bound (in batches, the
//! same on any number of threads) until that bound is within a factor of the best lower
//! bound, decides a claim, or hits the depth limit or the budget; its final partition is the
//! hint the checker bounds leaf by leaf (`hjrl_check::verify::network::partition`).
//! Floating point here only orders and stops the search.

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use hjrl_check::format::box_hint::{BoxHint, LEAF, SECOND, SPLIT};
use hjrl_check::verify::network::partition::{Bounder, CellBox, RoiCells, MAX_LEVEL};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

/// A second, costlier bound tried once on a box the search would otherwise split: the bound
/// and the dual words a hint carries for it (`None`: no bound).
pub type Tighten<'a> = &'a (dyn Fn(&[f64], &[f64]) -> Option<(f64, Vec<f64>)> + Sync);

/// How far to search.
#[derive(Clone, Debug)]
pub struct Settings {
    /// cells per axis of the starting partition
    pub cells: Vec<usize>,
    /// most bisections of a cell (at most the checker's `MAX_LEVEL`)
    pub max_depth: u32,
    /// most boxes bounded in all (the starting cells included)
    pub budget: usize,
    /// stop once the largest bound is within this factor of the proved lower bound
    pub ratio: f64,
    /// with a claim: stop once the largest bound is below it (proved) or the lower bound
    /// above it (refuted), instead of the ratio rule
    pub claim: Option<f64>,
    /// most boxes on which the second bound is tried (0: never)
    pub tighten_budget: usize,
    /// the start cells searched (`hjrl prove --shard`: a slice; the hint then holds their
    /// trees only, in order)
    pub slice: std::ops::Range<usize>,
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

#[derive(Clone, Debug)]
struct Leaf {
    piece: CellBox,
    upper: f64,
    /// whether the second bound was tried on this box
    tightened: bool,
    /// the dual words of a second bound that improved this box's bound
    second: Option<Vec<f64>>,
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
        self.upper
            .total_cmp(&o.upper)
            .then_with(|| o.piece.cmp(&self.piece))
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

/// The search's result: the hint, and what the search saw (the checker recomputes the
/// bounds from the hint; these are the prover's own numbers for its message).
#[derive(Clone, Debug)]
pub struct Searched {
    pub hint: BoxHint,
    pub sup: f64,
    pub lower: f64,
    pub bounded: usize,
    pub tightened: usize,
    pub leaves: usize,
    pub stop: Stop,
}

/// Cells per axis of a starting partition: `requested` per axis, the largest axes lowered
/// (by a tenth when large, else by one; never below 1) until the partition has at most a
/// quarter of `budget` boxes, so that the search keeps three quarters for splitting.
/// Guarantee: the product of the result is <= max(1, budget / 4).
pub fn start_cells(requested: &[usize], budget: usize) -> Vec<usize> {
    let cap = (budget / 4).max(1);
    let mut c: Vec<usize> = requested.iter().map(|&x| x.max(1)).collect();
    let total = |c: &[usize]| c.iter().try_fold(1usize, |a, &x| a.checked_mul(x));
    while total(&c).is_none_or(|t| t > cap) {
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

fn bound<B: Bounder>(op: &B, roi: &RoiCells, piece: CellBox) -> (Leaf, f64) {
    let (c, r) = roi.center_radius(&piece);
    let b = op.bound_box(&c, &r);
    let upper = if b.upper.is_nan() {
        f64::INFINITY
    } else {
        b.upper
    };
    (
        Leaf {
            piece,
            upper,
            tightened: false,
            second: None,
        },
        b.lower,
    )
}

/// Searches from every starting cell of `roi` and returns the final partition as a hint.
/// Deterministic: the batches and their order do not depend on the number of threads.
pub fn search<B: Bounder>(
    op: &B,
    roi: &RoiCells,
    s: &Settings,
    tighten: Option<Tighten<'_>>,
) -> Searched {
    let n = roi.cells.len();
    let slice = s.slice.start.min(roi.count())..s.slice.end.min(roi.count());
    let count = slice.len();
    let first: Vec<(Leaf, f64)> = slice
        .clone()
        .into_par_iter()
        .map(|cell| bound(op, roi, CellBox::root(cell, n)))
        .collect();
    let mut bounded = count;
    let mut lower = 0.0f64;
    let mut heap = BinaryHeap::with_capacity(count);
    for (l, lo) in first {
        lower = lower.max(lo);
        heap.push(l);
    }
    let mut tightened = 0usize;
    let max_depth = s.max_depth.min(MAX_LEVEL);
    let kids_each = 1usize << n;
    let stop = loop {
        let Some(top) = heap.peek() else {
            break Stop::Tight;
        };
        if !s.open(top.upper, lower) {
            break Stop::Tight;
        }
        let can_tighten = |t: &Leaf, fresh: usize| {
            tighten.is_some() && !t.tightened && tightened + fresh < s.tighten_budget
        };
        if top.piece.level >= max_depth && !can_tighten(top, 0) {
            break Stop::Depth;
        }
        // a split bounds 2^n children (and is not worth it past 1/16 of the budget)
        let room = if kids_each <= s.budget / 16 {
            s.budget.saturating_sub(bounded) / kids_each
        } else {
            0
        };
        // boxes not yet tightened get the second bound first (within its budget, at any
        // depth); the others are split (above the depth limit, within the box budget)
        let (mut fresh, mut split) = (Vec::new(), Vec::new());
        while fresh.len() + split.len() < 64 {
            let Some(t) = heap.peek() else { break };
            if !s.open(t.upper, lower) {
                break;
            }
            if can_tighten(t, fresh.len()) {
                fresh.extend(heap.pop());
            } else if t.piece.level < max_depth && split.len() < room {
                split.extend(heap.pop());
            } else {
                break;
            }
        }
        if fresh.is_empty() && split.is_empty() {
            break Stop::Budget;
        }
        if let (false, Some(f)) = (fresh.is_empty(), tighten) {
            tightened += fresh.len();
            let retried: Vec<Leaf> = fresh
                .into_par_iter()
                .map(|mut t| {
                    let (c, r) = roi.center_radius(&t.piece);
                    if let Some((b, words)) = f(&c, &r) {
                        if b < t.upper {
                            t.upper = b;
                            t.second = Some(words);
                        }
                    }
                    t.tightened = true;
                    t
                })
                .collect();
            heap.extend(retried);
        }
        let kids: Vec<(Leaf, f64)> = split
            .par_iter()
            .flat_map_iter(|t| (0..kids_each as u64).map(|c| t.piece.child(c)))
            .collect::<Vec<CellBox>>()
            .into_par_iter()
            .map(|p| bound(op, roi, p))
            .collect();
        bounded += kids.len();
        for (k, lo) in kids {
            lower = lower.max(lo);
            heap.push(k);
        }
    };
    let leaves = heap.into_vec();
    let sup = leaves.iter().fold(f64::NEG_INFINITY, |m, l| m.max(l.upper));
    let count_leaves = leaves.len();
    Searched {
        hint: encode(roi, leaves, slice),
        sup,
        lower,
        bounded,
        tightened,
        leaves: count_leaves,
        stop,
    }
}

/// The final partition as trees in preorder, per start cell of `slice` in order (a leaf whose
/// second bound improved it is marked 2 and its dual words go to the dual stream in token
/// order).
fn encode(roi: &RoiCells, leaves: Vec<Leaf>, slice: std::ops::Range<usize>) -> BoxHint {
    let n = roi.cells.len();
    let mut at: HashMap<CellBox, Option<Vec<f64>>> = HashMap::with_capacity(leaves.len());
    for l in leaves {
        at.insert(l.piece, l.second);
    }
    let mut tokens = Vec::with_capacity(at.len());
    let mut duals = Vec::new();
    for cell in slice {
        let mut stack = vec![CellBox::root(cell, n)];
        while let Some(p) = stack.pop() {
            match at.remove(&p) {
                Some(Some(words)) => {
                    tokens.push(SECOND);
                    duals.extend(words);
                }
                Some(None) => tokens.push(LEAF),
                None if p.level < MAX_LEVEL => {
                    tokens.push(SPLIT);
                    stack.extend((0..(1u64 << n)).rev().map(|c| p.child(c)));
                }
                // not reached: the leaves partition every cell within the depth limit
                None => tokens.push(LEAF),
            }
        }
    }
    BoxHint {
        cells: roi.cells.iter().map(|&c| c as u64).collect(),
        tokens,
        duals,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn start_cells_fit_a_quarter_of_the_budget() {
        assert_eq!(start_cells(&[50, 50], 500_000), vec![50, 50]);
        let c = start_cells(&[30; 6], 500_000);
        assert!(c.iter().product::<usize>() <= 125_000, "{c:?}");
        assert_eq!(start_cells(&[5, 5], 0), vec![1, 1]);
    }
}
