//! Interval multilinear interpolation over every cell a foot box touches.
//!
//! Works in index space (see `model.rs`): along axis k the clamped foot box is an interval
//! `s` inside [0, n_k - 1]; cell c covers [c, c + 1] and has local coordinate t = s - c.
//! The interpolant of semantics.md takes c = min(floor(s), n - 2); because the interpolant
//! is continuous the choice on a grid line does not matter for a point, but a *box* may
//! lie in several cells, and the enclosure must cover all of them. So:
//!
//! - the touched cells are c = max(ceil(a), 1) - 1 ..= min(floor(b), n - 2) for s = [a, b]
//!   (exactly the c with [c, c + 1] meeting [a, b]); a box on the grid line j touches the
//!   cells j - 1 and j;
//! - in cell c the box's local coordinates lie in t_c = (s - c) ∩ [0, 1] (the part of the
//!   box inside the cell), with weights w0 = 1 - t_c on node c and w1 = t_c on node c + 1;
//! - the enclosure is the hull, over the touched cells, of the weighted sums (evaluated
//!   axis by axis, so the hull is taken per axis: see [`eval`]).
//!
//! A cell where t_c is exactly {0} or {1} contributes the single node c (or c + 1) with
//! weight exactly 1 on this axis; two cells that reduce to the same single node give the
//! same enclosure, and that enclosure is computed once. A box meeting more than two cells on
//! an axis (impossible for the tight enclosures `model.rs` builds, possible only for absurd
//! parameters) is reported as [`PieceError::Wide`], and the caller falls back to the hull
//! of all grid values, which contains every convex combination of them.

use super::ival::{self, Ival};

/// Largest state dimension a problem can have (format::problem_model accepts 1 to 16).
pub const MAX_DIM: usize = 16;

/// The foot box on one axis meets cell `base` with weights (w0 on node `base`, w1 on node
/// `next`: `base + 1`, or 0 across the seam of a periodic axis), or lies exactly on node
/// `base` (`single`, weight 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    pub base: usize,
    pub next: usize,
    pub w0: Ival,
    pub w1: Ival,
    pub single: bool,
}

/// The one or two cells the foot box meets on one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisPieces {
    pub pieces: [Piece; 2],
    pub len: usize,
}

impl Default for AxisPieces {
    fn default() -> Self {
        let p = Piece {
            base: 0,
            next: 1,
            w0: ival::ONE,
            w1: ival::ZERO,
            single: true,
        };
        AxisPieces {
            pieces: [p, p],
            len: 0,
        }
    }
}

impl AxisPieces {
    /// The pieces in use.
    pub fn as_slice(&self) -> &[Piece] {
        &self.pieces[..self.len.min(2)]
    }
}

/// Why the pieces of an axis could not be formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PieceError {
    /// The box meets more than two cells: use the hull of all values.
    Wide,
    /// A structural property failed (empty box, box outside the grid, a weight outside
    /// [0, 1], weights not summing to 1): reported by the `contraction` check.
    Structure(&'static str),
}

/// The pieces of the clamped foot box `s` (index units) on an axis with `n >= 2` nodes;
/// `top` is the point n - 1. Also verifies the structural properties the contraction
/// argument rests on: s ⊆ [0, n - 1], every weight ⊆ [0, 1], w0 + w1 ∋ 1.
pub fn axis_pieces(s: Ival, n: usize, top: Ival) -> Result<AxisPieces, PieceError> {
    if s.is_empty() {
        return Err(PieceError::Structure("empty foot box"));
    }
    if !s.subset(ival::hull(ival::ZERO, top)) {
        return Err(PieceError::Structure(
            "clamped foot box outside the grid box",
        ));
    }
    // A point box on node j: every touched cell (j - 1 with t = 1, j with t = 0) reduces to
    // the single node j, exactly what the general path below computes, without arithmetic.
    let fl = s.floor();
    if s.is_singleton() && fl == s {
        if let Some(j) = num_traits::ToPrimitive::to_usize(&fl.inf()).filter(|&j| j < n) {
            let mut out = AxisPieces::default();
            out.pieces[0].base = j;
            out.pieces[0].next = j + 1;
            out.len = 1;
            return Ok(out);
        }
    }
    // ceil(a) and floor(b) are exact integers in [0, n - 1]; to_usize is exact on them.
    let ceil_a = num_traits::ToPrimitive::to_usize(&s.ceil().inf());
    let floor_b = num_traits::ToPrimitive::to_usize(&fl.sup());
    let (Some(ceil_a), Some(floor_b)) = (ceil_a, floor_b) else {
        return Err(PieceError::Structure("foot box not in index range"));
    };
    let last_cell = n.saturating_sub(2);
    let c_lo = ceil_a.max(1) - 1;
    let c_hi = floor_b.min(last_cell);
    if c_lo > c_hi {
        return Err(PieceError::Structure("foot box meets no cell"));
    }
    if c_hi - c_lo >= 2 {
        return Err(PieceError::Wide);
    }
    let mut out = AxisPieces::default();
    for c in c_lo..=c_hi {
        let cp = u64::try_from(c)
            .ok()
            .and_then(ival::point_u64)
            .ok_or(PieceError::Structure("cell index too large"))?;
        // t = (s - c) ∩ [0, 1]: the local coordinates of the part of the box in cell c.
        let t = (s - cp).intersection(ival::UNIT);
        if t.is_empty() {
            return Err(PieceError::Structure(
                "foot box misses a cell it was found to touch",
            ));
        }
        push_piece(&mut out, cell_piece(t, c, c + 1)?);
    }
    Ok(out)
}

/// The piece of a box with local coordinates `t` (nonempty, in [0, 1]) in the cell from node
/// `base` to node `next`: a single node when t is exactly 0 or 1, else the weights
/// w0 = 1 - t, w1 = t, whose structural properties (w0, w1 ⊆ [0, 1], w0 + w1 ∋ 1) are checked,
/// not assumed (they are what makes the interpolant a convex combination).
fn cell_piece(t: Ival, base: usize, next: usize) -> Result<Piece, PieceError> {
    let single = |node: usize| Piece {
        base: node,
        next: node + 1,
        w0: ival::ONE,
        w1: ival::ZERO,
        single: true,
    };
    if t == ival::ZERO {
        return Ok(single(base));
    }
    if t == ival::ONE {
        return Ok(single(next));
    }
    let w0 = ival::ONE - t;
    if !(w0.subset(ival::UNIT) && t.subset(ival::UNIT)) {
        return Err(PieceError::Structure("interpolation weight outside [0, 1]"));
    }
    if !(w0 + t).contains(1.0) {
        return Err(PieceError::Structure(
            "interpolation weights do not sum to 1",
        ));
    }
    Ok(Piece {
        base,
        next,
        w0,
        w1: t,
        single: false,
    })
}

/// Appends a piece unless it is a single node already there (two cells that reduce to the
/// same node give the same enclosure). At most two pieces are ever pushed.
fn push_piece(out: &mut AxisPieces, piece: Piece) {
    let dup = out
        .as_slice()
        .iter()
        .any(|q| q.single && piece.single && q.base == piece.base);
    if !dup && out.len < 2 {
        out.pieces[out.len] = piece;
        out.len += 1;
    }
}

/// The pieces of the foot box `s` (index units, not reduced) on a periodic axis of `n >= 2`
/// nodes: the axis is the circle R / nZ in index units, node c at c mod n, and cell c spans
/// [c, c + 1] from node c mod n to node (c + 1) mod n (the seam cell n - 1 runs from node
/// n - 1 to node 0). Any shift of s by a multiple of n names the same points of the circle,
/// so s is first shifted by -q n with the integer q = floor(inf(s / n)); then the touched
/// cells are c = floor(a) ..= floor(b) of the shifted box [a, b] (every integer c with
/// [c, c + 1] meeting [a, b]), with t = (s - c) ∩ [0, 1] as for a clamped axis. A box
/// meeting more than two cells is [`PieceError::Wide`].
pub fn periodic_pieces(s: Ival, n: usize) -> Result<AxisPieces, PieceError> {
    if s.is_empty() {
        return Err(PieceError::Structure("empty foot box"));
    }
    let (Some(np), Ok(ni)) = (
        u64::try_from(n).ok().and_then(ival::point_u64),
        i64::try_from(n),
    ) else {
        return Err(PieceError::Structure("cell index too large"));
    };
    if n < 2 || !s.is_common_interval() {
        return Err(PieceError::Wide);
    }
    // q and c as exact integers (|q n| < 2^53 keeps the shift exact up to rounding of s)
    let to_int = |v: f64| num_traits::ToPrimitive::to_i64(&v).filter(|x| x.abs() < 1 << 52);
    let Some(q) = to_int((s / np).floor().inf()) else {
        return Err(PieceError::Wide);
    };
    let Some(shift) = q.checked_mul(ni).and_then(ival::point_i64) else {
        return Err(PieceError::Wide);
    };
    let s = s - shift;
    let fl = s.floor();
    let (Some(c_lo), Some(c_hi)) = (to_int(fl.inf()), to_int(fl.sup())) else {
        return Err(PieceError::Wide);
    };
    if c_hi - c_lo >= 2 {
        return Err(PieceError::Wide);
    }
    let wrap = |c: i64| usize::try_from(c.rem_euclid(ni)).unwrap_or(0);
    let mut out = AxisPieces::default();
    for c in c_lo..=c_hi {
        let Some(cp) = ival::point_i64(c) else {
            return Err(PieceError::Structure("cell index too large"));
        };
        let t = (s - cp).intersection(ival::UNIT);
        if t.is_empty() {
            // only the right end of the box can sit on the cell's lower edge: floor(b) = c
            // with b = c is t = {0}, never empty; an empty t is a structural failure
            return Err(PieceError::Structure(
                "foot box misses a cell it was found to touch",
            ));
        }
        push_piece(&mut out, cell_piece(t, wrap(c), wrap(c + 1))?);
    }
    Ok(out)
}

/// An exact foot coordinate on one axis, s = o + q + r/d (0 <= r < d, o a per-node integer
/// offset, 0 or i_k): `piece` is what it gives when no clamping is needed, based at 0: a
/// single node when r = 0, else weights w0 ⊇ {(d - r)/d}, w1 ⊇ {r/d} (tightest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactEntry {
    pub q: i64,
    pub piece: Piece,
}

/// The [`ExactEntry`] of s = q + r/d, with the structural checks of [`axis_pieces`] on its
/// weights.
pub fn exact_entry(q: i64, r: u64, d: u64) -> Result<ExactEntry, PieceError> {
    if r == 0 {
        let piece = Piece {
            base: 0,
            next: 1,
            w0: ival::ONE,
            w1: ival::ZERO,
            single: true,
        };
        return Ok(ExactEntry { q, piece });
    }
    let (Some(rp), Some(rest), Some(dp)) = (
        ival::point_u64(r),
        d.checked_sub(r).and_then(ival::point_u64),
        ival::point_u64(d),
    ) else {
        return Err(PieceError::Structure("exact foot coordinate too large"));
    };
    // quotients of exact integers below 2^53: correctly rounded outward, the tightest
    let (w0, w1) = (rest / dp, rp / dp);
    if !(w0.subset(ival::UNIT) && w1.subset(ival::UNIT)) {
        return Err(PieceError::Structure("interpolation weight outside [0, 1]"));
    }
    if !(w0 + w1).contains(1.0) {
        return Err(PieceError::Structure(
            "interpolation weights do not sum to 1",
        ));
    }
    let piece = Piece {
        base: 0,
        next: 1,
        w0,
        w1,
        single: false,
    };
    Ok(ExactEntry { q, piece })
}

/// The pieces of s = offset + q + r/d on an axis with n nodes, clamped to [0, n - 1]: exact
/// integer logic on p = offset + q. With t = r/d in [0, 1): p < 0 means s < 0 (clamped to
/// node 0); a single p > n - 1, or a weighted p >= n - 1, means s > n - 1 (node n - 1);
/// otherwise no clamping is needed and s lies in cell p (or on node p).
pub fn place(e: &ExactEntry, offset: usize, n: usize, out: &mut AxisPieces) -> Option<()> {
    let p = i64::try_from(offset).ok()?.checked_add(e.q)?;
    let last = n.checked_sub(1)?;
    out.len = 1;
    let piece = &mut out.pieces[0];
    let node = |piece: &mut Piece, base: usize| {
        piece.base = base;
        piece.next = base + 1;
        piece.single = true;
    };
    if p < 0 {
        node(piece, 0);
        return Some(());
    }
    let p = usize::try_from(p).ok()?;
    if e.piece.single {
        node(piece, p.min(last));
    } else if p >= last {
        node(piece, last);
    } else {
        *piece = Piece {
            base: p,
            next: p + 1,
            ..e.piece
        };
    }
    Some(())
}

/// The enclosure of the interpolant over the pieces of axes `k..`, at flat offset `off`
/// (the contribution of axes `..k` already fixed).
///
/// Soundness, by induction from the last axis: for any real point of the box in any
/// touched cell, its value is (1 - t) P(base) + t P(base + 1) with t in the piece's
/// weights and P the partial interpolants over the remaining axes, which lie in
/// `eval(k + 1, ..)`; interval arithmetic is inclusion isotone, and the hull over the pieces
/// covers every cell the box meets on this axis.
pub fn eval(values: &[Ival], strides: &[usize], axes: &[AxisPieces], k: usize, off: usize) -> Ival {
    let (Some(ax), Some(&stride)) = (axes.get(k), strides.get(k)) else {
        return values.get(off).copied().unwrap_or(ival::ENTIRE);
    };
    let mut acc = ival::EMPTY;
    for p in ax.as_slice() {
        let at = off + p.base * stride;
        let v = if p.single {
            eval(values, strides, axes, k + 1, at)
        } else {
            let a = eval(values, strides, axes, k + 1, at);
            let b = eval(values, strides, axes, k + 1, off + p.next * stride);
            // (1 - t) a + t b with both weights >= 0: no dependency blow-up on interval a, b
            p.w1.mul_add(b, p.w0 * a)
        };
        acc = ival::hull(acc, v);
    }
    acc
}

/// Most axes with a weighted pair that [`eval_simple`] takes (2^6 corners on the stack).
pub const SIMPLE_LERPS: usize = 6;

/// [`eval`] for the common case where the box meets one cell per axis and at most
/// [`SIMPLE_LERPS`] axes need a weighted pair (the others sit exactly on a node): the same
/// operations in the same order as [`eval`] (innermost axis first; a hull over one piece is
/// that piece), without the recursion. `None` when the case does not apply.
pub fn eval_simple(values: &[Ival], strides: &[usize], axes: &[AxisPieces]) -> Option<Ival> {
    let mut off = 0usize;
    let mut lerp = [(0usize, ival::ONE, ival::ZERO); SIMPLE_LERPS];
    let mut m = 0usize;
    for (ax, &stride) in axes.iter().zip(strides) {
        if ax.len != 1 {
            return None;
        }
        let p = ax.pieces[0];
        off += p.base * stride;
        if !p.single {
            if m == SIMPLE_LERPS {
                return None;
            }
            // the step from node base to node next (negative across a periodic seam:
            // wrapping arithmetic, exact modulo 2^64, so base + step is next's offset)
            let step = (p.next * stride).wrapping_sub(p.base * stride);
            lerp[m] = (step, p.w0, p.w1);
            m += 1;
        }
    }
    let at = |o: usize| values.get(o).copied().unwrap_or(ival::ENTIRE);
    // corner c: bit (m - 1 - a) says node base + 1 on lerp axis a
    let mut buf = [ival::EMPTY; 1 << SIMPLE_LERPS];
    for (c, slot) in buf.iter_mut().enumerate().take(1 << m) {
        let mut o = off;
        for (a, l) in lerp.iter().enumerate().take(m) {
            if (c >> (m - 1 - a)) & 1 == 1 {
                o = o.wrapping_add(l.0);
            }
        }
        *slot = at(o);
    }
    for a in (0..m).rev() {
        let (_, w0, w1) = lerp[a];
        for q in 0..(1usize << a) {
            buf[q] = w1.mul_add(buf[2 * q + 1], w0 * buf[2 * q]);
        }
    }
    Some(buf[0])
}

/// The enclosure of `I[V]` over the clamped index box `s` (one interval per axis), or an
/// error. `shape` and `strides` describe the C-order grid of `values`.
pub fn hull_on_box(
    values: &[Ival],
    shape: &[usize],
    strides: &[usize],
    s: &[Ival],
) -> Result<Ival, PieceError> {
    let mut axes = [AxisPieces::default(); MAX_DIM];
    if s.len() > MAX_DIM || s.len() != shape.len() {
        return Err(PieceError::Structure("dimension mismatch"));
    }
    for (k, (&sk, &n)) in s.iter().zip(shape).enumerate() {
        let top = u64::try_from(n.saturating_sub(1))
            .ok()
            .and_then(ival::point_u64)
            .unwrap_or(ival::ENTIRE);
        axes[k] = axis_pieces(sk, n, top)?;
    }
    let axes = &axes[..s.len()];
    Ok(eval_simple(values, strides, axes).unwrap_or_else(|| eval(values, strides, axes, 0, 0)))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp, clippy::float_arithmetic)]
mod tests {
    use super::*;

    fn p(v: f64) -> Ival {
        ival::point(v).unwrap()
    }
    fn iv(a: f64, b: f64) -> Ival {
        ival::from_bounds(a, b).unwrap()
    }

    /// On a periodic axis of 4 nodes: a point in the seam cell weighs node 3 and node 0; a
    /// point one period away is the same; a point on node 4 is node 0; a box across node 3
    /// meets cells 2 and 3 (the seam); a box wider than a cell pair is wide.
    #[test]
    fn a_periodic_box_wraps_at_the_seam() {
        let values = [p(0.0), p(10.0), p(20.0), p(30.0)];
        let at = |s: Ival| {
            let a = periodic_pieces(s, 4).unwrap();
            let axes = [a];
            (a, eval(&values, &[1], &axes, 0, 0))
        };
        let (a, v) = at(p(3.5));
        assert_eq!((a.len, a.pieces[0].base, a.pieces[0].next), (1, 3, 0));
        assert_eq!(v, p(15.0));
        assert_eq!(at(p(-0.5)).1, p(15.0));
        assert_eq!(at(p(11.5)).1, p(15.0));
        let (a, v) = at(p(4.0));
        assert!(a.pieces[0].single && a.pieces[0].base == 0 && a.len == 1);
        assert_eq!(v, p(0.0));
        let (a, v) = at(iv(2.75, 3.25));
        assert_eq!(a.len, 2);
        assert_eq!(
            (a.pieces[0].base, a.pieces[1].base, a.pieces[1].next),
            (2, 3, 0)
        );
        // the exact range is [22.5, 30] (cell 2: [27.5, 30], the seam cell: [22.5, 30]);
        // with independent weight enclosures cell 2 gives [0.75, 1] 30 + [0, 0.25] 20
        assert_eq!(v, iv(22.5, 35.0));
        assert_eq!(periodic_pieces(iv(0.5, 2.5), 4), Err(PieceError::Wide));
        assert_eq!(periodic_pieces(ival::ENTIRE, 4), Err(PieceError::Wide));
        assert!(periodic_pieces(ival::EMPTY, 4).is_err());
    }

    /// The seam's step is negative: eval_simple (wrapping offsets) agrees with eval on
    /// every point of a 2-D grid whose last axis is periodic.
    #[test]
    fn the_seam_in_eval_simple_is_the_seam_in_eval() {
        let (n0, n1) = (3usize, 5usize);
        let values: Vec<Ival> = (0..n0 * n1).map(|i| p((i * i % 7) as f64)).collect();
        let strides = [n1, 1];
        for s0 in [0.0, 0.25, 1.5, 2.0] {
            for s1 in [-0.25, 0.0, 3.5, 4.25, 4.75, 7.5] {
                let a0 = axis_pieces(p(s0), n0, p((n0 - 1) as f64)).unwrap();
                let a1 = periodic_pieces(p(s1), n1).unwrap();
                let axes = [a0, a1];
                let simple = eval_simple(&values, &strides, &axes).unwrap();
                assert_eq!(simple, eval(&values, &strides, &axes, 0, 0), "{s0} {s1}");
            }
        }
    }

    #[test]
    fn box_on_grid_line_covers_both_cells() {
        // 1D grid of 4 nodes, values 0, 10, 0, 5; a box around node 2 from both sides
        let v: Vec<Ival> = [0.0, 10.0, 0.0, 5.0].iter().map(|&x| p(x)).collect();
        let s = iv(1.9, 2.1);
        let a = axis_pieces(s, 4, p(3.0)).unwrap();
        assert_eq!(a.len, 2);
        assert_eq!(a.pieces[0].base, 1);
        assert_eq!(a.pieces[1].base, 2);
        let h = hull_on_box(&v, &[4], &[1], &[s]).unwrap();
        // cell 1: t in [0.9, 1] -> values in [0, 1]; cell 2: t in [0, 0.1] -> [0, 0.5]
        assert!(h.inf() <= 0.0 && h.sup() >= 1.0 - 1e-12);
        assert!(h.sup() <= 1.0 + 1e-12);
    }

    #[test]
    fn point_on_grid_line_is_the_node_value() {
        let v: Vec<Ival> = [0.0, 10.0, 0.0, 5.0].iter().map(|&x| p(x)).collect();
        for j in 0..4 {
            let a = axis_pieces(p(j as f64), 4, p(3.0)).unwrap();
            assert_eq!(a.len, 1, "node {j}");
            assert!(a.pieces[0].single);
            assert_eq!(a.pieces[0].base, j);
            let h = hull_on_box(&v, &[4], &[1], &[p(j as f64)]).unwrap();
            assert_eq!(h, v[j]);
        }
    }

    #[test]
    fn weights_in_unit_interval() {
        for s in [iv(0.25, 0.25), iv(0.0, 0.5), iv(2.5, 3.0), iv(0.999, 1.001)] {
            let a = axis_pieces(s, 4, p(3.0)).unwrap();
            for q in a.as_slice() {
                assert!(q.w0.subset(ival::UNIT) && q.w1.subset(ival::UNIT));
                assert!((q.w0 + q.w1).contains(1.0));
            }
        }
    }

    #[test]
    fn two_dimensional_bilinear() {
        // V(i, j) = i + 2 j is reproduced exactly by bilinear interpolation
        let shape = [3, 4];
        let strides = [4, 1];
        let v: Vec<Ival> = (0..12)
            .map(|f| p((f / 4) as f64 + 2.0 * (f % 4) as f64))
            .collect();
        let h = hull_on_box(&v, &shape, &strides, &[p(0.5), p(2.25)]).unwrap();
        assert!(h.contains(0.5 + 4.5));
        assert!(h.wid() < 1e-14);
        // a box straddling the corner (1, 1) on both axes: 4 cells
        let h = hull_on_box(&v, &shape, &strides, &[iv(0.9, 1.1), iv(0.9, 1.1)]).unwrap();
        assert!(h.inf() <= 0.9 + 1.8 && h.sup() >= 1.1 + 2.2);
    }

    /// `eval_simple` on the index box `s` is some and has the bits of `eval`.
    fn assert_simple_is_the_recursion(v: &[Ival], shape: &[usize], s: &[Ival]) {
        let mut strides = vec![1usize; shape.len()];
        for k in (0..shape.len() - 1).rev() {
            strides[k] = strides[k + 1] * shape[k + 1];
        }
        let mut axes = [AxisPieces::default(); MAX_DIM];
        for k in 0..shape.len() {
            let top = p((shape[k] - 1) as f64);
            axes[k] = axis_pieces(s[k], shape[k], top).unwrap();
        }
        let axes = &axes[..shape.len()];
        let a = eval_simple(v, &strides, axes).unwrap();
        let b = eval(v, &strides, axes, 0, 0);
        assert_eq!(
            (a.inf().to_bits(), a.sup().to_bits()),
            (b.inf().to_bits(), b.sup().to_bits())
        );
    }

    #[test]
    fn simple_path_is_bit_identical_to_the_recursion() {
        let v: Vec<Ival> = (0..60)
            .map(|f| p(((f * 37) % 11) as f64 * 0.37 - 1.5))
            .collect();
        for s in [
            [p(0.5), p(2.25), p(3.0)],
            [p(1.0), p(2.0), p(3.0)],
            [iv(0.3, 0.31), iv(1.7, 1.71), iv(2.2, 2.25)],
            [p(2.0), iv(0.1, 0.2), p(4.0)],
        ] {
            assert_simple_is_the_recursion(&v, &[3, 4, 5], &s);
        }
    }

    #[test]
    fn simple_path_is_bit_identical_to_the_recursion_in_6d() {
        let shape = [3usize, 4, 3, 3, 4, 3];
        let v: Vec<Ival> = (0..shape.iter().product::<usize>())
            .map(|f| {
                let x = ((f * 37) % 11) as f64 * 0.37;
                iv(x - 1.5, x - 1.4)
            })
            .collect();
        // 4, 5 and 6 weighted axes, some on a node
        for s in [
            [p(0.5), p(2.25), p(1.0), p(0.125), iv(1.3, 1.31), p(1.75)],
            [p(1.5), p(0.25), p(0.3), p(1.125), p(2.0), p(1.75)],
            [
                iv(0.3, 0.31),
                iv(1.7, 1.71),
                iv(1.2, 1.25),
                p(0.9),
                p(2.5),
                iv(0.01, 0.02),
            ],
        ] {
            assert_simple_is_the_recursion(&v, &shape, &s);
        }
    }

    #[test]
    fn exact_entries_and_clamping() {
        let e = exact_entry(2, 1, 4).unwrap(); // s = 2.25 + offset
        assert!(!e.piece.single && e.piece.w1 == p(0.25) && e.piece.w0 == p(0.75));
        let put = |e: &ExactEntry, off: usize, n: usize| {
            let mut out = AxisPieces::default();
            place(e, off, n, &mut out).unwrap();
            out
        };
        let at = |off: usize, n: usize| put(&e, off, n);
        assert_eq!(at(0, 10).pieces[0].base, 2);
        assert_eq!(at(6, 10).pieces[0].base, 8); // s = 8.25 in cell 8
        assert!(at(7, 10).pieces[0].single && at(7, 10).pieces[0].base == 9); // 9.25 -> 9
        let neg = exact_entry(-3, 1, 3).unwrap(); // s = -2.67 + offset
        assert!(put(&neg, 1, 10).pieces[0].single);
        assert_eq!(put(&neg, 1, 10).pieces[0].base, 0);
        assert_eq!(put(&neg, 3, 10).pieces[0].base, 0); // s = 0.33 in cell 0
        assert!(!put(&neg, 3, 10).pieces[0].single);
        let on = exact_entry(4, 0, 7).unwrap(); // exactly on node 4 + offset
        assert_eq!(put(&on, 5, 10).pieces[0].base, 9);
        assert_eq!(put(&on, 6, 10).pieces[0].base, 9);
        let w = exact_entry(0, 1, 3).unwrap().piece;
        assert!(w.w1.contains(1.0 / 3.0) && w.w1.wid() <= 6e-17);
    }

    #[test]
    fn refusals() {
        assert_eq!(axis_pieces(iv(0.5, 2.5), 4, p(3.0)), Err(PieceError::Wide));
        assert!(matches!(
            axis_pieces(iv(-0.5, 0.5), 4, p(3.0)),
            Err(PieceError::Structure(_))
        ));
        assert!(matches!(
            axis_pieces(ival::EMPTY, 4, p(3.0)),
            Err(PieceError::Structure(_))
        ));
    }
}
