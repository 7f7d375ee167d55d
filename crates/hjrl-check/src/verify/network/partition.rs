//! A proved supremum over the ROI of a nonnegative quantity (the Bellman residual, a gradient
//! norm, the HJB residual) from a box partition given by a hint (`hjrl/box-hint/v1`): every
//! leaf of the hint's trees is bounded once, the supremum is the largest leaf bound
//! (proofs-notes/box_hints.md). The checker never splits, merges or adds a box: the search
//! that chose the partition is the prover's (`hjrl prove`).

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::format::box_hint::{BoxHint, LEAF, SECOND, SPLIT};
use crate::format::problem_model::ProblemModel;
use crate::verify::exact::enclose;
use crate::verify::ival::{self, Ival};
use num_bigint::BigInt;
use num_rational::BigRational;
use rayon::prelude::*;

/// Deepest bisection a hint may ask for (so that piece coordinates stay exact integers).
pub const MAX_LEVEL: u32 = 24;
/// Most start cells per axis a hint may state.
pub const MAX_CELLS_PER_AXIS: u64 = 1 << 24;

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
}

/// A box: cell `cell` (flat, C order) bisected `level` times, piece `local` per axis.
#[derive(
    Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct CellBox {
    pub cell: usize,
    pub level: u32,
    pub local: Vec<u64>,
}

impl CellBox {
    /// The start cell `cell` itself.
    pub fn root(cell: usize, n: usize) -> CellBox {
        CellBox {
            cell,
            level: 0,
            local: vec![0; n],
        }
    }

    /// Child `c` of a split (bit k of `c` = the upper half on axis k).
    pub fn child(&self, c: u64) -> CellBox {
        CellBox {
            cell: self.cell,
            level: self.level + 1,
            local: (0..self.local.len())
                .map(|k| 2 * self.local[k] + (c >> k & 1))
                .collect(),
        }
    }
}

/// The boxes' geometry: the ROI split into `cells[k]` equal parts per axis.
#[derive(Clone, Debug)]
pub struct RoiCells {
    lo: Vec<Ival>,
    h: Vec<Ival>,
    pub cells: Vec<usize>,
}

impl RoiCells {
    pub fn new(p: &ProblemModel, cells: &[usize]) -> RoiCells {
        let (lo, h) = p
            .axes
            .iter()
            .zip(cells)
            .map(|(a, &c)| {
                let n = BigRational::from_integer(BigInt::from(c.max(1)));
                (enclose(&a.lo), enclose(&((&a.hi - &a.lo) / n)))
            })
            .unzip();
        RoiCells {
            lo,
            h,
            cells: cells.to_vec(),
        }
    }

    /// The start cells a hint states, checked against the problem (dimension, at most
    /// [`MAX_CELLS_PER_AXIS`] per axis, and no more cells than the hint has tokens: every
    /// cell owns at least one).
    pub fn of_hint(p: &ProblemModel, h: &BoxHint) -> Result<RoiCells, String> {
        if h.cells.len() != p.dim {
            return Err(format!(
                "the hint has {} axes, the problem {}",
                h.cells.len(),
                p.dim
            ));
        }
        if let Some(k) = h.cells.iter().position(|&c| c > MAX_CELLS_PER_AXIS) {
            return Err(format!(
                "axis {k} has {} start cells, more than {MAX_CELLS_PER_AXIS}",
                h.cells[k]
            ));
        }
        let count = h
            .cells
            .iter()
            .try_fold(1u64, |a, &c| a.checked_mul(c))
            .filter(|&c| c <= h.tokens.len() as u64);
        if count.is_none() {
            return Err(format!(
                "{} start cells need at least as many tokens; the hint has {}",
                h.cells
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join("x"),
                h.tokens.len()
            ));
        }
        let cells: Vec<usize> = h
            .cells
            .iter()
            .map(|&c| usize::try_from(c).unwrap_or(usize::MAX))
            .collect();
        Ok(RoiCells::new(p, &cells))
    }

    /// The number of cells (saturating).
    pub fn count(&self) -> usize {
        self.cells.iter().fold(1usize, |a, &c| a.saturating_mul(c))
    }

    /// The multi-index of a flat cell number (C order).
    pub fn index(&self, flat: usize) -> Vec<usize> {
        let mut idx = vec![0; self.cells.len()];
        let mut r = flat;
        for k in (0..self.cells.len()).rev() {
            let c = self.cells[k].max(1);
            idx[k] = r % c;
            r /= c;
        }
        idx
    }

    /// Enclosures [a_k, b_k] of the piece per axis (they contain the exact piece, so the
    /// pieces of a partition cover the ROI).
    pub fn bounds(&self, piece: &CellBox) -> Vec<Ival> {
        let idx = self.index(piece.cell);
        let den = ival::point_u64(1u64 << piece.level.min(62)).unwrap_or(ival::ENTIRE);
        (0..self.cells.len())
            .map(|k| {
                let base = (idx[k] as u64) << piece.level.min(62);
                let a = ival::point_u64(base + piece.local[k]).unwrap_or(ival::ENTIRE);
                let b = ival::point_u64(base + piece.local[k] + 1).unwrap_or(ival::ENTIRE);
                let lo = self.h[k].mul_add(a / den, self.lo[k]);
                let hi = self.h[k].mul_add(b / den, self.lo[k]);
                lo.convex_hull(hi)
            })
            .collect()
    }

    /// A center and half widths whose box contains the piece.
    pub fn center_radius(&self, piece: &CellBox) -> (Vec<f64>, Vec<f64>) {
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
}

/// The supremum over a hint's partition.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    /// sup over the ROI of q <= sup
    #[serde(with = "crate::verify::shard::bits")]
    pub sup: f64,
    /// the first leaf (cell order, then preorder) whose bound is `sup`
    pub worst: CellBox,
    /// q >= lower at the center of `lower_at`
    #[serde(with = "crate::verify::shard::bits")]
    pub lower: f64,
    pub lower_at: CellBox,
    /// per start cell: the largest bound over its leaves
    #[serde(with = "crate::verify::shard::bits_vec")]
    pub per_cell: Vec<f64>,
    /// leaves bounded, of them bounded a second way, deepest level
    pub leaves: usize,
    pub second: usize,
    pub deepest: u32,
}

/// Where a cell's tokens start, and how many second-bound leaves come before it.
#[derive(Clone, Copy, Debug)]
struct CellStart {
    token: usize,
    second: usize,
}

/// Splits the token stream into the start cells' trees (checking each is a complete tree no
/// deeper than [`MAX_LEVEL`], and that no token is left over); with `second_ok` false a
/// token 2 is refused.
fn cell_starts(
    n: usize,
    cells: usize,
    tokens: &[u8],
    second_ok: bool,
) -> Result<Vec<CellStart>, String> {
    if cells > tokens.len() {
        return Err(format!(
            "{cells} start cells need at least as many tokens; the hint has {}",
            tokens.len()
        ));
    }
    let kids = 1usize << n;
    let mut starts = Vec::with_capacity(cells);
    let (mut at, mut seconds) = (0usize, 0usize);
    for cell in 0..cells {
        starts.push(CellStart {
            token: at,
            second: seconds,
        });
        // children still to read at each open level
        let mut open: Vec<usize> = Vec::new();
        loop {
            let Some(&tok) = tokens.get(at) else {
                return Err(format!(
                    "the tokens end inside the tree of start cell {cell}"
                ));
            };
            at += 1;
            match tok {
                SPLIT if open.len() >= MAX_LEVEL as usize => {
                    return Err(format!(
                        "token {}: a split below level {MAX_LEVEL} (start cell {cell})",
                        at - 1
                    ))
                }
                SPLIT => {
                    open.push(kids);
                    continue;
                }
                SECOND if !second_ok => {
                    return Err(format!(
                    "token {}: a leaf marked for a second bound, which this check does not have",
                    at - 1
                ))
                }
                SECOND => seconds += 1,
                _ => {}
            }
            // a leaf: close every finished level
            while let Some(left) = open.last_mut() {
                *left -= 1;
                if *left > 0 {
                    break;
                }
                open.pop();
            }
            if open.is_empty() {
                break;
            }
        }
    }
    if at != tokens.len() {
        return Err(format!(
            "{} tokens after the last start cell's tree",
            tokens.len() - at
        ));
    }
    Ok(starts)
}

/// One cell's result: (largest bound, its leaf), (largest center lower bound, its leaf),
/// leaves, second bounds, deepest level.
type CellOutcome = ((f64, CellBox), (f64, CellBox), usize, usize, u32);

/// The second bound of a leaf: its ordinal among the hint's second-bound leaves, its center
/// and half widths.
pub type SecondBound<'a> = &'a (dyn Fn(usize, &[f64], &[f64]) -> Option<f64> + Sync);

fn bound_cell<B: Bounder>(
    op: &B,
    roi: &RoiCells,
    cell: usize,
    start: CellStart,
    tokens: &[u8],
    second: SecondBound<'_>,
) -> CellOutcome {
    let n = roi.cells.len();
    let root = CellBox::root(cell, n);
    let mut worst = (f64::NEG_INFINITY, root.clone());
    let mut lower = (0.0f64, root.clone());
    let (mut leaves, mut seconds, mut deepest) = (0usize, 0usize, 0u32);
    let kids = 1u64 << n;
    // the open splits and the next child of each: at most MAX_LEVEL frames (`cell_starts`)
    let mut frames: Vec<(CellBox, u64)> = Vec::new();
    let mut next = Some(root);
    let mut at = start.token;
    while let Some(piece) = next.take() {
        let tok = tokens.get(at).copied().unwrap_or(LEAF);
        at += 1;
        if tok == SPLIT {
            next = Some(piece.child(0));
            frames.push((piece, 1));
            continue;
        }
        // the next box in preorder: the next child of the innermost open split
        while let Some((parent, k)) = frames.last_mut() {
            if *k < kids {
                next = Some(parent.child(*k));
                *k += 1;
                break;
            }
            frames.pop();
        }
        let (c, r) = roi.center_radius(&piece);
        let b = op.bound_box(&c, &r);
        let mut upper = if b.upper.is_nan() {
            f64::INFINITY
        } else {
            b.upper
        };
        if tok == SECOND {
            if let Some(s) = second(start.second + seconds, &c, &r) {
                if s < upper {
                    upper = s;
                }
            }
            seconds += 1;
        }
        leaves += 1;
        deepest = deepest.max(piece.level);
        if b.lower > lower.0 {
            lower = (b.lower, piece.clone());
        }
        if !(upper <= worst.0) {
            worst = (upper, piece);
        }
    }
    (worst, lower, leaves, seconds, deepest)
}

/// Bounds every leaf of the hint's partition (`second`: the second bound of a leaf marked 2,
/// `None` where the check has none: then a token 2 rejects the hint).
///
/// Guarantee: when `Ok`, sup over the ROI of q <= `sup`. Proof: the trees are complete (each
/// split has its 2^n children, `cell_starts`), so their leaves partition every start cell and
/// the start cells partition the ROI; every point lies in a leaf, whose box (`center_radius`
/// contains its enclosure) has q <= its bound. Deterministic: the cells are reduced in order,
/// whatever the number of threads.
pub fn bound_hint<B: Bounder>(
    op: &B,
    roi: &RoiCells,
    tokens: &[u8],
    second: Option<SecondBound<'_>>,
) -> Result<Outcome, String> {
    bound_hint_slice(op, roi, tokens, second, 0..roi.count()).map(Outcome::finished)
}

/// [`bound_hint`] on the start cells `cells` only (a shard's slice): the whole token stream
/// is split and checked as in [`bound_hint`], the leaves of the slice's cells are bounded.
/// The outcome is raw (no leaf: `sup` is -inf); [`Outcome::merge`] of the slices of a
/// partition of the cells, in order, then [`Outcome::finished`], is [`bound_hint`]'s result.
pub fn bound_hint_slice<B: Bounder>(
    op: &B,
    roi: &RoiCells,
    tokens: &[u8],
    second: Option<SecondBound<'_>>,
    cells: std::ops::Range<usize>,
) -> Result<Outcome, String> {
    let n = roi.cells.len();
    let starts = cell_starts(n, roi.count(), tokens, second.is_some())?;
    let none = |_: usize, _: &[f64], _: &[f64]| None;
    let second = second.unwrap_or(&none);
    let slice = starts.get(cells.clone()).unwrap_or(&[]);
    let per: Vec<CellOutcome> = slice
        .par_iter()
        .enumerate()
        .map(|(k, &s)| bound_cell(op, roi, cells.start + k, s, tokens, second))
        .collect();
    let mut out = Outcome::empty(n);
    for ((w, wp), (l, lp), leaves, seconds, deepest) in per {
        out.per_cell.push(w);
        if !(w <= out.sup) {
            out.sup = w;
            out.worst = wp;
        }
        if l > out.lower {
            out.lower = l;
            out.lower_at = lp;
        }
        out.leaves += leaves;
        out.second += seconds;
        out.deepest = out.deepest.max(deepest);
    }
    Ok(out)
}

impl Outcome {
    /// The outcome of no cell (the identity of [`Outcome::merge`]).
    pub fn empty(n: usize) -> Outcome {
        let root = CellBox::root(0, n);
        Outcome {
            sup: f64::NEG_INFINITY,
            worst: root.clone(),
            lower: 0.0,
            lower_at: root,
            per_cell: Vec::new(),
            leaves: 0,
            second: 0,
            deepest: 0,
        }
    }

    /// The outcome of `self`'s cells followed by `next`'s: the same first maximum (cell
    /// order, then preorder) and sums as one pass over both.
    pub fn merge(mut self, next: Outcome) -> Outcome {
        if !(next.sup <= self.sup) {
            self.sup = next.sup;
            self.worst = next.worst;
        }
        if next.lower > self.lower {
            self.lower = next.lower;
            self.lower_at = next.lower_at;
        }
        self.per_cell.extend(next.per_cell);
        self.leaves = self.leaves.saturating_add(next.leaves);
        self.second = self.second.saturating_add(next.second);
        self.deepest = self.deepest.max(next.deepest);
        self
    }

    /// A partition without a leaf proves nothing: its supremum is +inf.
    pub fn finished(mut self) -> Outcome {
        if self.leaves == 0 {
            self.sup = f64::INFINITY;
        }
        self
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn incomplete_deep_or_long_trees_are_refused() {
        // 2-D, 2 start cells: a leaf, then a split into four leaves
        let ok = [LEAF, SPLIT, LEAF, LEAF, SECOND, LEAF];
        let s = cell_starts(2, 2, &ok, true).unwrap();
        assert_eq!((s[1].token, s[1].second), (1, 0));
        assert!(cell_starts(2, 2, &ok, false)
            .unwrap_err()
            .contains("second"));
        assert!(cell_starts(2, 2, &ok[..5], true)
            .unwrap_err()
            .contains("end inside"));
        let mut long = ok.to_vec();
        long.push(LEAF);
        assert!(cell_starts(2, 2, &long, true)
            .unwrap_err()
            .contains("after the last"));
        // 1-D: a chain of splits, each with a leaf sibling; 24 levels are accepted, 25 not
        let chain = |levels: usize| -> Vec<u8> {
            let mut t = Vec::new();
            for _ in 0..levels {
                t.extend([SPLIT, LEAF]);
            }
            t.push(LEAF);
            t
        };
        assert!(cell_starts(1, 1, &chain(MAX_LEVEL as usize), true).is_ok());
        assert!(cell_starts(1, 1, &chain(MAX_LEVEL as usize + 1), true)
            .unwrap_err()
            .contains("below level"));
        assert!(cell_starts(2, 7, &ok, true)
            .unwrap_err()
            .contains("at least as many"));
    }
}
