//! The cell walk: every level-0 cell in C order (in chunks), each undecided box bisected up
//! to the depth, and the value bounded on every decided piece against what its verdict
//! requires.

use super::*;
use crate::format::sign_hint::SignHint;

/// The value bounds of the multilinear interpolant on a piece: [min, max] over the piece's
/// corners (a multilinear function on a box attains its extremes at corners), each corner
/// value enclosed in interval arithmetic from the exact vertex values. `verts`: the flat
/// node indices of the cell's 2^n vertices ([`IntervalModel::cell_vertices`], which wraps
/// the seam of a periodic axis).
pub(super) fn piece_bounds(
    values: &[Ival],
    verts: &[usize],
    n: usize,
    level: u32,
    local: &[u64],
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let value = |vert: usize| {
        verts
            .get(vert)
            .and_then(|&i| values.get(i))
            .copied()
            .unwrap_or(ival::ENTIRE)
    };
    if level == 0 {
        // the piece is the cell: its corners are the vertices (2^n look-ups, not 4^n)
        for vert in 0..(1usize << n) {
            let v = value(vert);
            lo = lo.min(v.inf());
            hi = hi.max(v.sup());
        }
        return (lo, hi);
    }
    let denom = ival::point_u64(1u64 << level).unwrap_or(ival::ONE);
    for corner in 0..(1usize << n) {
        // local coordinate of this corner of the piece on each axis: (local + bit) / 2^level
        let t: Vec<Ival> = (0..n)
            .map(|k| {
                (ival::point_u64(local[k] + (corner as u64 >> k & 1)).unwrap_or(ival::ENTIRE))
                    / denom
            })
            .collect();
        let mut v = ival::ZERO;
        for vert in 0..(1usize << n) {
            let mut w = ival::ONE;
            for (k, &tk) in t.iter().enumerate() {
                if vert >> k & 1 == 1 {
                    w *= tk;
                } else {
                    w *= ival::ONE - tk;
                }
            }
            v = w.mul_add(value(vert), v);
        }
        lo = lo.min(v.inf());
        hi = hi.max(v.sup());
    }
    (lo, hi)
}

/// Cells classified per chunk of [`Classifier::run_with`].
pub const CHUNK: usize = 1024;

/// The cells of a run, in C order: all of them when `complete`, else a prefix (the run
/// stopped once the mismatches decided the verdict, or at a rejected hint).
pub struct Classified {
    pub cells: Vec<CellResult>,
    pub complete: bool,
    /// the area unit: pieces are counted in 2^(-n depth) cells
    pub depth: u32,
    /// the first cell whose hinted proof did not hold (the claim then fails)
    pub rejected: Option<HintError>,
}

/// Bounds (lo, hi) of the value on a piece: (cell multi-index, the flat node indices of its
/// vertices ([`IntervalModel::cell_vertices`]), level, local).
pub type PieceBound<'a> = dyn Fn(&[usize], &[usize], u32, &[u64]) -> (f64, f64) + Sync + 'a;

/// What one cell's walk carries.
pub(super) struct Walk<'a> {
    cost: CostKind,
    zeta: &'a BigRational,
    pub(super) idx: &'a [usize],
    /// the cell's vertices, the seam of a periodic axis wrapped
    verts: &'a [usize],
    bound: &'a PieceBound<'a>,
    /// the area unit (and the deepest level a piece may have)
    pub(super) depth: u32,
    /// the whole hint, where covered pieces look up the pieces that cover them
    pub(super) all: (&'a SignHint, &'a HintIndex),
}

/// What a decided piece requires of the value: the one definition both the check and its
/// report row use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Requirement {
    /// inside: V < 0
    Negative,
    /// outside, travel cost: |V| <= zeta
    NearZero,
    /// outside, reach cost (a level-set value): V >= -zeta
    NotBelowMinusZeta,
    /// undecided: nothing
    Nothing,
}

impl Requirement {
    /// The requirement of a piece with `verdict` under `cost`.
    pub fn of(verdict: Verdict, cost: CostKind) -> Requirement {
        match (verdict, cost) {
            (Verdict::Inside, _) => Requirement::Negative,
            (Verdict::Outside, CostKind::Travel) => Requirement::NearZero,
            (Verdict::Outside, CostKind::Reach) => Requirement::NotBelowMinusZeta,
            (Verdict::Undecided, _) => Requirement::Nothing,
        }
    }

    /// Whether every value in [lo, hi] meets the requirement (compared exactly).
    pub fn holds(self, lo: f64, hi: f64, zeta: &BigRational) -> bool {
        match self {
            Requirement::Negative => hi.partial_cmp(&0.0) == Some(std::cmp::Ordering::Less),
            Requirement::NearZero => le_f64_rat(hi, zeta) && ge_f64_rat(lo, &(-zeta.clone())),
            Requirement::NotBelowMinusZeta => ge_f64_rat(lo, &(-zeta.clone())),
            Requirement::Nothing => true,
        }
    }

    /// The requirement in words, with the tolerance `zeta` printed.
    pub fn text(self, zeta: &impl std::fmt::Display) -> String {
        match self {
            Requirement::Negative => "V < 0".into(),
            Requirement::NearZero => format!("|V| <= {zeta}"),
            Requirement::NotBelowMinusZeta => format!("V >= -{zeta}"),
            Requirement::Nothing => "nothing".into(),
        }
    }
}

pub(super) fn violates(
    verdict: Verdict,
    cost: CostKind,
    lo: f64,
    hi: f64,
    zeta: &BigRational,
) -> bool {
    !Requirement::of(verdict, cost).holds(lo, hi, zeta)
}

impl Classifier {
    /// Checks every cell's hinted proofs and the value's sign on every decided piece.
    /// Deterministic: cells are independent and collected in order.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        m: &IntervalModel,
        values: &[Ival],
        cost: CostKind,
        zeta: &BigRational,
        stop_after: Option<u64>,
        source: (&SignHint, &HintIndex),
        cells: std::ops::Range<usize>,
    ) -> Classified {
        let bound = |_: &[usize], verts: &[usize], level: u32, local: &[u64]| {
            piece_bounds(values, verts, self.n, level, local)
        };
        self.run_with(m, cost, zeta, &bound, stop_after, source, cells)
    }

    /// [`Classifier::run`] for any value: `bound(cell, vertices, level, local)` returns
    /// (lo, hi) with lo <= V <= hi on the piece. Cells are checked in C order, in chunks of
    /// [`CHUNK`] cells; with `stop_after = Some(k)` the run stops after the first chunk that
    /// brings the mismatched cells above k (the verdict is then decided), and at the first
    /// chunk with a rejected hint, so a wrong value or hint costs no more than a right one.
    /// Deterministic: the chunks do not depend on the number of threads. Only the cells in
    /// `cells` (a shard's slice, C order) are checked; `cells` of the result are theirs.
    #[allow(clippy::too_many_arguments)]
    pub fn run_with(
        &self,
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        stop_after: Option<u64>,
        source: (&SignHint, &HintIndex),
        range: std::ops::Range<usize>,
    ) -> Classified {
        let cell_shape = m.cell_shape();
        let cells: usize = range.end.min(m.cell_count());
        let depth = source.1.depth;
        let mut out = Classified {
            cells: Vec::new(),
            complete: false,
            depth,
            rejected: None,
        };
        let mut mismatched = 0u64;
        let mut start = range.start;
        while start < cells {
            let end = cells.min(start.saturating_add(CHUNK));
            let chunk =
                self.run_cells(&cell_shape, m, cost, zeta, bound, start..end, source, depth);
            for (flat, r) in (start..end).zip(chunk) {
                match r {
                    Ok(c) => {
                        mismatched += u64::from(!c.mismatches.is_empty());
                        out.cells.push(c);
                    }
                    Err(why) => {
                        out.rejected = Some(HintError { cell: flat, why });
                        return out;
                    }
                }
            }
            start = end;
            if stop_after.is_some_and(|k| mismatched > k) && start < cells {
                return out;
            }
        }
        out.complete = true;
        out
    }

    fn cell_at(
        &self,
        cell_shape: &[usize],
        m: &IntervalModel,
        flat: usize,
    ) -> (Vec<usize>, Vec<usize>) {
        let mut idx = vec![0usize; self.n];
        let mut r = flat;
        for k in (0..self.n).rev() {
            idx[k] = r % cell_shape[k];
            r /= cell_shape[k];
        }
        let verts = m.cell_vertices(&idx);
        (idx, verts)
    }

    #[allow(clippy::too_many_arguments)]
    fn walk<'a>(
        &self,
        cost: CostKind,
        zeta: &'a BigRational,
        idx: &'a [usize],
        verts: &'a [usize],
        bound: &'a PieceBound<'a>,
        depth: u32,
        all: (&'a SignHint, &'a HintIndex),
    ) -> Walk<'a> {
        Walk {
            cost,
            zeta,
            idx,
            verts,
            bound,
            depth,
            all,
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_cells(
        &self,
        cell_shape: &[usize],
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        range: std::ops::Range<usize>,
        (h, ix): (&SignHint, &HintIndex),
        depth: u32,
    ) -> Vec<Result<CellResult, String>> {
        range
            .into_par_iter()
            .map(|flat| {
                let (idx, verts) = self.cell_at(cell_shape, m, flat);
                let w = self.walk(cost, zeta, &idx, &verts, bound, depth, (h, ix));
                self.check_cell(&w, ix.cell(h, flat))
            })
            .collect()
    }

    /// Counts a checked leaf: its area, its class, and a mismatch when the value's bounds
    /// on it contradict what its verdict requires.
    pub(super) fn record(
        &self,
        w: &Walk<'_>,
        v: Verdict,
        level: u32,
        local: &[u64],
        res: &mut CellResult,
        seen: &mut [bool; 3],
    ) {
        let area = piece_area(self.n, w.depth, level);
        let slot = match v {
            Verdict::Inside => 0,
            Verdict::Outside => 1,
            Verdict::Undecided => 2,
        };
        res.area[slot] += area;
        seen[slot] = true;
        if v != Verdict::Undecided {
            let (lo, hi) = (w.bound)(w.idx, w.verts, level, local);
            if violates(v, w.cost, lo, hi, w.zeta) {
                res.mismatches.push(PieceMismatch {
                    verdict: v,
                    level,
                    local: local.to_vec(),
                    value_lo: lo,
                    value_hi: hi,
                });
            }
        }
    }
}
