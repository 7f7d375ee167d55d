//! Covered pieces of the unicycle systems (proofs-notes/sign.md, "Covered pieces"): a piece is
//! inside when, after a prefix of b >= 1 actions of the reaching player, every state it can
//! be in lies in pieces that the hint proves inside within n - b steps. The reaching player
//! then looks at the state at t_b and plays the proof of a piece holding it: a strategy that
//! reads the state at step times. The n of every inside leaf (a witness's step count, a
//! covered leaf's stated n) strictly falls along every look-up, so the proofs are well
//! founded without any order among the cells. A piece is outside (finite horizon) when a
//! prefix of the avoiding player keeps it out of the target up to t_b and every state it can
//! then be in lies in pieces proved outside: by induction on the time kept out (each link
//! adds b dt >= dt), every such piece keeps out on [0, T].

use super::hint::{actions, step_count, Cursor};
use super::unicycle::{Piece, Unicycles};
use super::*;
use crate::format::sign_hint::{SignHint, COVERED, COVERED_OUTSIDE, INSIDE, OUTSIDE, SPLIT};
use std::collections::BTreeMap;

/// Most level-0 cells one box of a covered piece's reachable set may meet (else its proof
/// fails); an axis meeting more fails before its cells are listed.
pub const COVER_CELLS: usize = 64;
/// Most tokens the look-ups of one covered piece may read, over all the cells its boxes
/// meet, each cell read once (else its proof fails).
pub const COVER_TOKENS: usize = 16384;
/// Most boxes one covered piece's reachable set may be given as (the frame's splits of
/// [`super::unicycle::FRAME_SPLITS`] fit; else its proof fails).
pub const COVER_BOXES: usize = 16;
/// Most leaf-box tests of one covered piece: a leaf is tested against every box that meets
/// its cell (else its proof fails).
pub const COVER_TESTS: usize = COVER_TOKENS * COVER_BOXES;
const _: () = assert!(super::unicycle::FRAME_SPLITS <= COVER_BOXES);

/// A rational upper bound of pi: pi rounded up at the 29th decimal (checked against Machin's
/// formula in exact rationals by this module's tests).
pub const PI_UPPER: &str = "3.14159265358979323846264338328";

/// Whether a periodic axis of period `p` (exact) holds the whole circle: p >= 2 pi, proved by
/// p >= 2 [`PI_UPPER`]. Then every heading has a representative in [lo, lo + 2 pi), inside
/// the axis' cells [lo, lo + p).
pub fn holds_circle(p: &BigRational) -> bool {
    let pi = crate::format::decimal::Dec::literal(PI_UPPER).to_rational();
    *p >= pi * BigRational::from_integer(BigInt::from(2))
}

/// The cells one axis of a box meets: per cell j (0 <= j < cells), the ends of the box's
/// interval in index units (node i at i) it is compared with.
type AxisCells = Vec<(i64, (f64, f64))>;

/// The boxes that meet one cell: the cell's index per axis, and per box (per axis) the ends
/// of the box's interval in index units.
struct CellBoxes {
    j: Vec<i64>,
    ends: Vec<Vec<(f64, f64)>>,
}

/// What the look-ups of one covered piece have used and found.
struct Lookup {
    /// what the leaves met must be: outside (covered outside), else inside (covered)
    outside: bool,
    /// per box meeting the current cell (and per axis), the ends of its interval there
    ends: Vec<Vec<(f64, f64)>>,
    tokens: usize,
    /// leaf-box tests made
    tests: usize,
    /// the largest steps of the leaves met
    steps: usize,
}

/// An integer as a point interval (ENTIRE when it is not exactly representable).
fn int_ival(j: i64) -> Ival {
    let exact = j.unsigned_abs() < 1 << 52;
    let x = ival::point_u64(j.unsigned_abs()).filter(|_| exact);
    match x {
        Some(x) if j < 0 => ival::ZERO - x,
        Some(x) => x,
        None => ival::ENTIRE,
    }
}

/// The cells j in [0, cells) that the interval `t` (index units) meets, each with t's
/// ends: cell j = [j, j + 1] meets [a, b] when j + 1 >= a and j <= b. `None` when they are
/// more than [`COVER_CELLS`] (checked before they are listed).
fn meeting(t: Ival, cells: i64) -> Option<AxisCells> {
    let floor = |x: f64| {
        ival::point(x)
            .and_then(|p| num_traits::ToPrimitive::to_i64(&ival::floor(p).inf()))
            .filter(|v| v.unsigned_abs() < 1 << 52)
    };
    let (Some(fa), Some(fb)) = (floor(t.inf()), floor(t.sup())) else {
        return Some(Vec::new());
    };
    // fa = floor(a) <= a, equal when a is an integer
    let first = if int_ival(fa).inf() >= t.inf() {
        fa - 1
    } else {
        fa
    };
    let (a, b) = (first.max(0), fb.min(cells - 1));
    if b.saturating_sub(a) >= i64::try_from(COVER_CELLS).ok()? {
        return None;
    }
    Some((a..=b).map(|j| (j, (t.inf(), t.sup()))).collect())
}

impl Classifier {
    /// A covered leaf's proof (`runs`: its prefix of b steps, `n`: its steps to the target):
    /// 1 <= b <= n <= K - 1 (the inside witnesses' bound), and the boxes of
    /// [`Unicycles::reach_boxes`] are covered by inside leaves of at most n - b steps
    /// ([`Classifier::cover_steps`]).
    pub fn covered_holds(
        &self,
        uni: &Unicycles,
        piece: &Piece,
        runs: &[u32],
        n: usize,
        all: (&SignHint, &HintIndex),
    ) -> bool {
        let Some(b) = step_count(runs) else {
            return false;
        };
        if b == 0 || n < b || n > self.max_steps {
            return false;
        }
        uni.reach_boxes(piece, actions(runs))
            .and_then(|boxes| self.cover_steps(&boxes, all))
            .is_some_and(|s| s <= n - b)
    }

    /// A covered outside leaf's proof (`runs`: the avoiding player's prefix of b steps):
    /// 1 <= b <= K, the prefix keeps the piece out of the open target on [0, b dt]
    /// ([`Unicycles::escape_boxes`]), and every leaf of `all` that meets one of the boxes
    /// reachable at b dt is outside or covered outside ([`Classifier::cover_outside`]).
    pub fn covered_outside_holds(
        &self,
        uni: &Unicycles,
        piece: &Piece,
        runs: &[u32],
        all: (&SignHint, &HintIndex),
    ) -> bool {
        let seq: Vec<usize> = actions(runs).collect();
        if seq.is_empty() || seq.len() > self.steps {
            return false;
        }
        uni.escape_boxes(piece, &seq)
            .is_some_and(|boxes| self.cover_outside(&boxes, all))
    }

    /// Whether every leaf of `all` whose closed box meets one of the closed `boxes` is
    /// outside or covered outside, under the limits of [`Classifier::cover_steps`].
    pub fn cover_outside(&self, boxes: &[[Ival; 3]], all: (&SignHint, &HintIndex)) -> bool {
        self.boxes_cover(boxes, all, true).is_some()
    }

    /// The largest steps to the target (an inside leaf's witness steps, a covered leaf's n)
    /// among the leaves of `all` whose closed boxes meet one of the closed `boxes` (state
    /// coordinates), when every one of them is proved inside; `None` when one is not, when a
    /// box leaves the grid on a clamped axis or reaches a heading outside [lo - 3 turns,
    /// lo + 4 turns) (a box 2 pi wide or more meets every cell of the axis), when a box meets more
    /// than [`COVER_CELLS`] cells or there are more than [`COVER_BOXES`] boxes, or when the
    /// look-ups read more than [`COVER_TOKENS`] tokens or make more than [`COVER_TESTS`]
    /// leaf-box tests (or when there is no box, or a box meets no cell). Every point of a box lies in some leaf that meets it (the leaves of a
    /// cell's tree tile the cell, the cells tile the grid). Each cell met is read once for
    /// all the boxes that meet it. The comparisons are exact: the leaves' ends are dyadic
    /// rationals, the boxes' ends outward-rounded enclosures.
    pub fn cover_steps(&self, boxes: &[[Ival; 3]], all: (&SignHint, &HintIndex)) -> Option<usize> {
        self.boxes_cover(boxes, all, false)
    }

    /// [`Classifier::cover_steps`] (or, with `outside`, [`Classifier::cover_outside`]): the
    /// largest steps of the leaves met (0 with `outside`).
    fn boxes_cover(
        &self,
        boxes: &[[Ival; 3]],
        all: (&SignHint, &HintIndex),
        outside: bool,
    ) -> Option<usize> {
        if boxes.is_empty() || boxes.len() > COVER_BOXES {
            return None;
        }
        let mut met: BTreeMap<usize, CellBoxes> = BTreeMap::new();
        for bx in boxes {
            self.box_cells(bx, &mut met)?;
        }

        let mut look = Lookup {
            outside,
            ends: Vec::new(),
            tokens: 0,
            tests: 0,
            steps: 0,
        };
        for (flat, cell) in met {
            look.ends = cell.ends;
            let mut cur = Cursor {
                hint: all.1.cell(all.0, flat),
                t: 0,
                w: 0,
            };
            self.look_up(&mut cur, &mut look, &cell.j, 0, &vec![0; self.n])?;
        }
        Some(look.steps)
    }

    /// Adds the cells one box meets to `met` (flat index: the cell's index and, per combination
    /// of the axes' cells, the box's ends there); `None` when an axis fails
    /// ([`Classifier::axis_cells`]) or the box meets no cell or more than [`COVER_CELLS`].
    fn box_cells(&self, bx: &[Ival], met: &mut BTreeMap<usize, CellBoxes>) -> Option<()> {
        let mut axes = Vec::with_capacity(self.n);
        let mut cells = 1usize;
        for k in 0..self.n {
            let a = self.axis_cells(k, *bx.get(k)?)?;
            cells = cells.checked_mul(a.len()).filter(|&c| c <= COVER_CELLS)?;
            axes.push(a);
        }
        // a box meets at least one cell; nothing looked at proves nothing
        if cells == 0 {
            return None;
        }
        for combo in 0..cells {
            let (mut flat, mut rest) = (0usize, combo);
            let (mut j, mut ends) = (vec![0i64; self.n], vec![(0.0, 0.0); self.n]);
            for k in (0..self.n).rev() {
                (j[k], ends[k]) = axes[k][rest % axes[k].len()];
                rest /= axes[k].len();
            }
            for (k, &jk) in j.iter().enumerate() {
                flat = flat * self.cell_shape[k] + usize::try_from(jk).ok()?;
            }
            let cell = met.entry(flat).or_insert_with(|| CellBoxes {
                j,
                ends: Vec::new(),
            });
            cell.ends.push(ends);
        }
        Some(())
    }

    /// The cells axis k of a box meets (`x`: the box's interval on the axis). A clamped axis:
    /// the interval in index units must lie in [0, cells]. A periodic axis (the heading, of a
    /// period P >= 2 pi proved at construction): every heading theta of `x` has the
    /// representative theta - 2 pi m in [lo, lo + 2 pi), within [lo, lo + P), for
    /// m = floor((theta - lo) / 2 pi), which must lie in -3..=3; each m's interval
    /// x - 2 pi m in index units gives the cells it meets in [0, cells).
    fn axis_cells(&self, k: usize, x: Ival) -> Option<AxisCells> {
        let cells = i64::try_from(self.cell_shape[k]).ok()?;
        let index = |x: Ival| (x - self.lo[k]) / self.h[k];
        if !self.periodic[k] {
            let t = index(x);
            // the grid's nodes are 0..=cells in index units
            if t.is_empty() || t.inf() < 0.0 || int_ival(cells).inf() < t.sup() {
                return None;
            }
            return meeting(t, cells);
        }
        if !self.circle.get(k).copied().unwrap_or(false) {
            return None;
        }
        let two_pi = ival::PI * ival::point(2.0)?;
        let turns = (x - self.lo[k]) / two_pi;
        if turns.is_empty() || turns.inf() < -3.0 || turns.sup() >= 4.0 {
            return None;
        }
        let mut out = Vec::new();
        for m in -3..=3 {
            let t = index(x - int_ival(m) * two_pi);
            if t.sup() >= 0.0 && t.inf() <= int_ival(cells).sup() {
                out.extend(meeting(t, cells)?);
            }
            if out.len() > COVER_CELLS {
                return None;
            }
        }
        Some(out)
    }

    /// One cell's tree below the piece (`level`, `local`) of cell `j`: every leaf that meets
    /// one of the boxes (`look.ends`) must be inside (with `look.outside`: outside); `None`
    /// when one is not or the tokens or tests run out.
    fn look_up(
        &self,
        cur: &mut Cursor<'_>,
        look: &mut Lookup,
        j: &[i64],
        level: u32,
        local: &[u64],
    ) -> Option<()> {
        look.tokens += 1;
        if look.tokens > COVER_TOKENS {
            return None;
        }
        let tok = cur.token().ok()?;
        if tok == SPLIT {
            for child in 0..(1u64 << self.n) {
                let l: Vec<u64> = (0..self.n)
                    .map(|k| 2 * local[k] + (child >> k & 1))
                    .collect();
                self.look_up(cur, look, j, level + 1, &l)?;
            }
            return Some(());
        }
        let record = if self.carries_witness(tok) {
            Some(cur.record(tok).ok()?)
        } else {
            None
        };
        let size = ival::point_u64(1u64 << level)?;
        let at =
            |k: usize, i: u64| int_ival(j[k]) + ival::point_u64(i).unwrap_or(ival::ENTIRE) / size;
        let leaf: Vec<(f64, f64)> = (0..self.n)
            .map(|k| (at(k, local[k]).inf(), at(k, local[k] + 1).sup()))
            .collect();
        look.tests += look.ends.len();
        if look.tests > COVER_TESTS {
            return None;
        }
        let meets = look.ends.iter().any(|ends| {
            leaf.iter()
                .zip(ends)
                .all(|(&(lo, hi), &(a, b))| hi >= a && lo <= b)
        });
        if !meets {
            return Some(());
        }
        let steps = match (look.outside, tok, record) {
            (false, INSIDE, Some((None, runs))) => step_count(runs)?,
            (false, COVERED, Some((Some(n), _))) => n,
            (true, OUTSIDE | COVERED_OUTSIDE, _) => 0,
            _ => return None,
        };
        look.steps = look.steps.max(steps);
        Some(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_arithmetic)]
mod tests {
    use super::*;

    /// pi from Machin's formula, pi = 16 atan(1/5) - 4 atan(1/239), with the alternating
    /// series cut after `terms` terms: (lower, upper) bounds (the partial sums of an
    /// alternating series with decreasing terms bracket its sum).
    fn machin(terms: u32) -> (BigRational, BigRational) {
        let atan = |x: i64| {
            let x = BigRational::new(BigInt::from(1), BigInt::from(x));
            let mut sums = (BigRational::from_integer(BigInt::from(0)), x.clone());
            let mut p = x.clone();
            let mut s = BigRational::from_integer(BigInt::from(0));
            for k in 0..terms {
                let term = &p / BigRational::from_integer(BigInt::from(2 * k + 1));
                s = if k % 2 == 0 { s + term } else { s - term };
                p = &p * &x * &x;
                if k + 2 == terms {
                    sums.0 = s.clone();
                }
            }
            sums.1 = s.clone();
            // the last two partial sums bracket atan(x)
            if sums.0 < sums.1 {
                sums
            } else {
                (sums.1, sums.0)
            }
        };
        let (a_lo, a_hi) = atan(5);
        let (b_lo, b_hi) = atan(239);
        let c = |k: i64| BigRational::from_integer(BigInt::from(k));
        (c(16) * a_lo - c(4) * b_hi, c(16) * a_hi - c(4) * b_lo)
    }

    #[test]
    fn pi_upper_is_above_pi_and_within_1e_minus_29() {
        let (lo, hi) = machin(30);
        let bound = crate::format::decimal::Dec::literal(PI_UPPER).to_rational();
        assert!(hi < bound, "the bound is above pi");
        let gap = BigRational::new(BigInt::from(1), BigInt::from(10).pow(29));
        assert!(bound - lo < gap, "and tight");
    }

    #[test]
    fn the_preset_period_holds_the_circle_and_a_short_one_does_not() {
        let dec = |s: &'static str| crate::format::decimal::Dec::literal(s).to_rational();
        assert!(holds_circle(&dec("6.28318530717958647693")));
        assert!(!holds_circle(&dec("6.283185307179586")));
        assert!(!holds_circle(&dec("6.28318530717958647692")));
    }

    /// The Air3D preset's classifier, and a hint whose every cell is inside in 3 steps but
    /// cell `X`, split once: its child 0 (the lower half on every axis) undecided, the other
    /// children inside in 5 steps.
    fn split_cell_hint() -> (Classifier, SignHint, HintIndex) {
        split_cell_hint_at(X)
    }

    /// [`split_cell_hint`] with the split cell at `j`.
    fn split_cell_hint_at(j: [usize; 3]) -> (Classifier, SignHint, HintIndex) {
        hint_with(|c, cell, h| {
            if cell != c.flat(j) {
                return false;
            }
            h.tokens
                .extend([SPLIT, crate::format::sign_hint::UNDECIDED]);
            for _ in 1..8 {
                inside(h, 5);
            }
            true
        })
    }

    /// An inside leaf of `steps` steps.
    fn inside(h: &mut SignHint, steps: u32) {
        h.tokens.push(INSIDE);
        h.words.extend([1, steps]);
    }

    impl Classifier {
        fn flat(&self, j: [usize; 3]) -> usize {
            (j[0] * self.cell_shape[1] + j[1]) * self.cell_shape[2] + j[2]
        }
    }

    /// The Air3D preset's classifier and a hint whose cells are inside in 3 steps, but those
    /// for which `tree` writes their tree (and says so).
    fn hint_with(
        tree: impl Fn(&Classifier, usize, &mut SignHint) -> bool,
    ) -> (Classifier, SignHint, HintIndex) {
        use crate::verify::network::next_state::tests::preset;
        let p = preset("air3d", |_| {});
        let m = crate::verify::interval_model::IntervalModel::new(&p);
        let c = Classifier::new(&p, &m).unwrap();
        let total = m.cell_count();
        let mut h = SignHint {
            dim: 3,
            cells: total as u64,
            ..SignHint::default()
        };
        for cell in 0..total {
            if !tree(&c, cell, &mut h) {
                inside(&mut h, 3);
            }
        }
        let ix = c.index_hint(&h, total).unwrap();
        (c, h, ix)
    }

    /// A full tree of `depth` levels of inside leaves (585 tokens at depth 3).
    fn full_tree(h: &mut SignHint, depth: u32) {
        if depth == 0 {
            inside(h, 3);
            return;
        }
        h.tokens.push(SPLIT);
        for _ in 0..8 {
            full_tree(h, depth - 1);
        }
    }

    #[test]
    fn a_box_across_the_heading_seam_meets_the_cells_on_both_sides() {
        // cell (10, 10, 0) split, its lower heading half (child 0) undecided
        let (c, h, ix) = split_cell_hint_at([10, 10, 0]);
        let all = (&h, &ix);
        let top = c.cell_shape[2] as f64;
        // headings about lo + 2 pi (index `top`) are headings about lo: cell 0's lower half
        assert_eq!(c.cover_steps(&[box_at(&c, [10.25, 10.25, top])], all), None);
        assert_eq!(c.cover_steps(&[box_at(&c, [10.25, 10.25, 0.0])], all), None);
        // the last cell's upper part alone, and cell 0's upper half: inside
        assert_eq!(
            c.cover_steps(&[box_at(&c, [10.25, 10.25, top - 0.5])], all),
            Some(3)
        );
        assert_eq!(
            c.cover_steps(&[box_at(&c, [10.25, 10.25, 0.75])], all),
            Some(5)
        );
        // a turn later the same
        let later = box_at(&c, [10.25, 10.25, 2.0 * top]);
        assert_eq!(c.cover_steps(&[later], all), None);
    }

    #[test]
    fn look_ups_past_the_token_limit_fail() {
        // cells (10..14, 10..14, 10..14) hold full depth-3 trees: 64 x 585 tokens
        let (c, h, ix) = hint_with(|c, cell, h| {
            let s = &c.cell_shape;
            let j = [cell / (s[1] * s[2]), cell / s[2] % s[1], cell % s[2]];
            let deep = j.iter().all(|jk| (10..14).contains(jk));
            if deep {
                full_tree(h, 3);
            }
            deep
        });
        let all = (&h, &ix);
        let mut one = SignHint::default();
        full_tree(&mut one, 3);
        let tokens = one.tokens.len();
        assert_eq!(tokens, 585);
        assert!(64 * tokens > COVER_TOKENS && 8 * tokens <= COVER_TOKENS);
        // 2 x 2 x 2 deep cells: within the limit
        assert_eq!(
            c.cover_steps(&[box_at(&c, [11.0, 11.0, 11.0])], all),
            Some(3)
        );
        // 4 x 4 x 4 deep cells: over it, though every leaf is inside
        let wide: [Ival; 3] = std::array::from_fn(|k| {
            let at = |x: f64| c.lo[k] + c.h[k] * ival::point(x).unwrap();
            ival::hull(at(10.25), at(13.75))
        });
        assert_eq!(c.cover_steps(&[wide], all), None);
        // the same box over shallow cells passes
        let shifted: [Ival; 3] = std::array::from_fn(|k| {
            let at = |x: f64| c.lo[k] + c.h[k] * ival::point(x).unwrap();
            ival::hull(at(20.25), at(23.75))
        });
        assert_eq!(c.cover_steps(&[shifted], all), Some(3));
    }

    /// The split cell of [`split_cell_hint`].
    const X: [usize; 3] = [10, 10, 10];

    /// A small box about the state at cell coordinates `at` (cell j spans [j, j + 1]).
    fn box_at(c: &Classifier, at: [f64; 3]) -> [Ival; 3] {
        std::array::from_fn(|k| {
            let x = c.lo[k] + c.h[k] * ival::point(at[k]).unwrap();
            let r = c.h[k] * ival::point(0.01).unwrap();
            ival::hull(x - r, x + r)
        })
    }

    #[test]
    fn every_box_is_looked_up_in_the_cells_it_meets() {
        let (c, h, ix) = split_cell_hint();
        let all = (&h, &ix);
        let [a, b, d] = X.map(|j| j as f64);
        let upper = box_at(&c, [a + 0.75, b + 0.75, d + 0.75]);
        let lower = box_at(&c, [a + 0.25, b + 0.25, d + 0.25]);
        let elsewhere = box_at(&c, [a + 5.5, b + 2.5, d + 0.5]);
        // on the corner of four cells (one of them X): every leaf met
        let corner = box_at(&c, [a + 1.0, b + 1.0, d + 0.75]);
        assert_eq!(c.cover_steps(&[upper], all), Some(5));
        assert_eq!(c.cover_steps(&[elsewhere], all), Some(3));
        assert_eq!(c.cover_steps(&[elsewhere, upper], all), Some(5));
        assert_eq!(c.cover_steps(&[corner], all), Some(5));
        // a box in the undecided leaf fails the whole cover, whichever box comes first
        assert_eq!(c.cover_steps(&[lower], all), None);
        assert_eq!(c.cover_steps(&[upper, lower], all), None);
        assert_eq!(c.cover_steps(&[lower, elsewhere, upper], all), None);
        // the same cell for 16 boxes is read once: within the token limit either way
        assert_eq!(c.cover_steps(&[upper; COVER_BOXES], all), Some(5));
        assert_eq!(c.cover_steps(&[upper; COVER_BOXES + 1], all), None);
        assert_eq!(c.cover_steps(&[], all), None);
        // outside: no leaf of this hint is outside
        assert!(!c.cover_outside(&[elsewhere], all));
    }

    #[test]
    fn meeting_takes_the_cells_of_closed_intervals() {
        let iv = |a: f64, b: f64| ival::hull(ival::point(a).unwrap(), ival::point(b).unwrap());
        let js = |t: Ival| {
            meeting(t, 10)
                .unwrap()
                .iter()
                .map(|c| c.0)
                .collect::<Vec<_>>()
        };
        assert_eq!(js(iv(2.5, 3.5)), vec![2, 3]);
        // an integer end meets the cell below it too
        assert_eq!(js(iv(3.0, 3.5)), vec![2, 3]);
        assert_eq!(js(iv(0.0, 0.5)), vec![0]);
        assert_eq!(js(iv(9.5, 10.0)), vec![9]);
        assert_eq!(js(iv(-1.5, 0.5)), vec![0]);
    }
}
