//! The cell walk: every level-0 cell in C order (in chunks), each undecided box bisected up
//! to the depth, and the value bounded on every decided piece against what its verdict
//! requires.

use super::*;

/// The value bounds of the multilinear interpolant on a piece: [min, max] over the piece's
/// corners (a multilinear function on a box attains its extremes at corners), each corner
/// value enclosed in interval arithmetic from the exact vertex values.
pub(super) fn piece_bounds(
    values: &[Ival],
    strides: &[usize],
    base: usize,
    n: usize,
    level: u32,
    local: &[u64],
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    if level == 0 {
        // the piece is the cell: its corners are the vertices (2^n look-ups, not 4^n)
        for vert in 0..(1usize << n) {
            let idx = (0..n)
                .filter(|k| vert >> k & 1 == 1)
                .fold(base, |i, k| i + strides[k]);
            let v = values.get(idx).copied().unwrap_or(ival::ENTIRE);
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
            let mut idx = base;
            for k in 0..n {
                if vert >> k & 1 == 1 {
                    w *= t[k];
                    idx += strides[k];
                } else {
                    w *= ival::ONE - t[k];
                }
            }
            v = w.mul_add(values.get(idx).copied().unwrap_or(ival::ENTIRE), v);
        }
        lo = lo.min(v.inf());
        hi = hi.max(v.sup());
    }
    (lo, hi)
}

/// Cells classified per chunk of [`Classifier::run_with`].
pub const CHUNK: usize = 1024;

/// The cells of a run, in C order: all of them when `complete`, else a prefix (the run
/// stopped once the mismatches decided the verdict).
pub struct Classified {
    pub cells: Vec<CellResult>,
    pub complete: bool,
}

/// Bounds (lo, hi) of the value on a piece: (cell multi-index, its base node, level, local).
pub type PieceBound<'a> = dyn Fn(&[usize], usize, u32, &[u64]) -> (f64, f64) + Sync + 'a;

/// What one cell's walk carries.
pub(super) struct Walk<'a> {
    cost: CostKind,
    zeta: &'a BigRational,
    idx: &'a [usize],
    base: usize,
    bound: &'a PieceBound<'a>,
    two_phase: TwoPhase,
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
    /// Classifies every cell (bisecting undecided ones) and checks the value's sign on every
    /// decided piece. Deterministic: cells are independent and collected in order.
    pub fn run(
        &self,
        m: &IntervalModel,
        values: &[Ival],
        cost: CostKind,
        zeta: &BigRational,
        stop_after: Option<u64>,
    ) -> Classified {
        let bound = |_: &[usize], base: usize, level: u32, local: &[u64]| {
            piece_bounds(values, &m.strides, base, self.n, level, local)
        };
        self.run_with(m, cost, zeta, &bound, stop_after)
    }

    /// [`Classifier::run`] for any value: `bound(cell, base node, level, local)` returns
    /// (lo, hi) with lo <= V <= hi on the piece. Cells are classified in C order, in chunks
    /// of [`CHUNK`] cells; with `stop_after = Some(k)` the run stops after the first chunk
    /// that brings the mismatched cells above k (the verdict is then decided), so a wrong
    /// value costs no more than a right one. Deterministic: the chunks do not depend on
    /// the number of threads.
    pub fn run_with(
        &self,
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        stop_after: Option<u64>,
    ) -> Classified {
        let cell_shape: Vec<usize> = m.shape.iter().map(|&s| s.saturating_sub(1)).collect();
        let cells: usize = cell_shape.iter().product();
        let mut out: Vec<CellResult> = Vec::new();
        let mut mismatched = 0u64;
        let mut start = 0usize;
        while start < cells {
            let end = cells.min(start.saturating_add(CHUNK));
            let chunk = self.run_cells(&cell_shape, m, cost, zeta, bound, start..end);
            mismatched += chunk.iter().filter(|c| !c.mismatches.is_empty()).count() as u64;
            out.extend(chunk);
            start = end;
            if stop_after.is_some_and(|k| mismatched > k) && start < cells {
                return Classified {
                    cells: out,
                    complete: false,
                };
            }
        }
        Classified {
            cells: out,
            complete: true,
        }
    }

    pub(super) fn run_cells(
        &self,
        cell_shape: &[usize],
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        range: std::ops::Range<usize>,
    ) -> Vec<CellResult> {
        range
            .into_par_iter()
            .map(|flat| {
                let mut idx = vec![0usize; self.n];
                let mut r = flat;
                for k in (0..self.n).rev() {
                    idx[k] = r % cell_shape[k];
                    r /= cell_shape[k];
                }
                let base: usize = idx.iter().zip(&m.strides).map(|(i, s)| i * s).sum();
                let mut res = CellResult {
                    class: CellClass::Undecided,
                    area: [0; 3],
                    mismatches: Vec::new(),
                };
                let mut seen = [false; 3];
                let walk = Walk {
                    cost,
                    zeta,
                    idx: &idx,
                    base,
                    bound,
                    two_phase: TwoPhase::new(),
                };
                self.descend(&walk, 0, &vec![0; self.n], &mut res, &mut seen);
                res.class = match seen {
                    [true, false, false] => CellClass::Inside,
                    [false, true, false] => CellClass::Outside,
                    [false, false, true] => CellClass::Undecided,
                    _ => CellClass::Mixed,
                };
                res
            })
            .collect()
    }

    pub(super) fn descend(
        &self,
        w: &Walk<'_>,
        level: u32,
        local: &[u64],
        res: &mut CellResult,
        seen: &mut [bool; 3],
    ) {
        let v = self.classify(w.idx, level, local, &w.two_phase);
        if v == Verdict::Undecided && level < self.depth {
            for child in 0..(1u64 << self.n) {
                let l: Vec<u64> = (0..self.n)
                    .map(|k| 2 * local[k] + (child >> k & 1))
                    .collect();
                self.descend(w, level + 1, &l, res, seen);
            }
            return;
        }
        let area = piece_area(self.n, self.depth, level);
        let slot = match v {
            Verdict::Inside => 0,
            Verdict::Outside => 1,
            Verdict::Undecided => 2,
        };
        res.area[slot] += area;
        seen[slot] = true;
        if v != Verdict::Undecided {
            let (lo, hi) = (w.bound)(w.idx, w.base, level, local);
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
