//! The interpolation step of a sweep in two stages (untrusted, f64).
//!
//! Multilinear interpolation is a tensor product: I[V](y) = sum_c prod_k w_k(c_k; y_k) V_c.
//! With the per-axis foot tables ([`AxisFeet`]) the weights on axis k depend on the node only
//! through (i_k, i_j), j the one other coordinate the step's coordinate k reads. Take a set P
//! of axes that holds the axis each of its axes reads (an integrator's chain, say). Summing
//! the corners on P first, for every node at once, gives one array per class of actions that
//! move P alike, A_c[i_P, c_Q] = sum_{c_P} prod_{k in P} w_k V[c_P, c_Q]; the rest Q is then
//! summed per node and action from A_c. For the 6-D chained integrator (9 actions, P one chain
//! moved by the second control: 3 classes) that is 3 x 8 + 9 x 8 corners per node and sweep
//! instead of 9 x 64.
//!
//! Within a stage the corners are reduced axis by axis as in [`Lattice::interp_at`], but the
//! stages split the axes differently: the interpolants agree with the per-node ones to
//! rounding (a few ulps, tested), not to the bit.

use super::axis_feet::AxisFeet;
use super::grid::Lattice;
use rayon::prelude::*;

/// Nodes per parallel task.
const CHUNK: usize = 4096;

/// Most bytes the stage-1 arrays may take together.
const MAX_STAGE_BYTES: usize = 8 << 30;

/// The two stages: which axes, which actions share a stage-1 array.
#[derive(Debug)]
pub struct Separable {
    /// stage 1: the axes summed first (each one's read axis among them), ascending
    first: Vec<usize>,
    /// stage 2: the other axes, ascending
    second: Vec<usize>,
    /// per action: the stage-1 array it reads
    class_of: Vec<usize>,
    /// per stage-1 array: the lowest action of its class
    reps: Vec<usize>,
    /// flat offsets of each stage's corners (bit m - 1 - j set: +1 on the stage's j-th axis)
    first_corners: Vec<usize>,
    second_corners: Vec<usize>,
}

/// The scalars and arrays of one sweep.
pub struct Sweep<'a> {
    pub gamma: f64,
    pub cost: &'a [f64],
    pub v: &'a [f64],
    /// stage-1 arrays, kept between sweeps
    pub pool: &'a mut Vec<Vec<f64>>,
}

impl Separable {
    /// The split with the fewest corner reads per node and sweep, when it beats summing all
    /// 2^D corners per action and its arrays fit in [`MAX_STAGE_BYTES`]; `None` otherwise.
    pub fn new(grid: &Lattice, feet: &AxisFeet, actions: usize) -> Option<Separable> {
        let d = grid.dim();
        if d == 0 || d > 6 || actions == 0 || grid.n.iter().any(|&n| n < 2) {
            return None;
        }
        // cost: corner reads, three times dearer in a stage whose weights change along the
        // last axis (read per node) than in one whose weights hold along it (read per row)
        let weight = |axes: &[usize]| if varies(feet, d, axes) { 3 } else { 1 };
        let all: Vec<usize> = (0..d).collect();
        let plain = (actions << d) * weight(&all);
        let mut best: Option<(usize, usize)> = None;
        for set in 1..(1usize << d) - 1 {
            let closed = (0..d)
                .filter(|k| set >> k & 1 == 1)
                .all(|k| feet.other(k).is_none_or(|j| set >> j & 1 == 1));
            if !closed {
                continue;
            }
            let first: Vec<usize> = (0..d).filter(|k| set >> k & 1 == 1).collect();
            let second: Vec<usize> = (0..d).filter(|k| set >> k & 1 == 0).collect();
            let (classes, _) = classes(feet, &first, actions);
            let bytes = classes.saturating_mul(grid.len).saturating_mul(8);
            let cost = (classes << first.len()) * weight(&first)
                + (actions << second.len()) * weight(&second);
            if bytes <= MAX_STAGE_BYTES && cost < plain && best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, set));
            }
        }
        let (_, set) = best?;
        let first: Vec<usize> = (0..d).filter(|k| set >> k & 1 == 1).collect();
        let second: Vec<usize> = (0..d).filter(|k| set >> k & 1 == 0).collect();
        let (count, class_of) = classes(feet, &first, actions);
        let reps = (0..count)
            .map(|c| class_of.iter().position(|&x| x == c).unwrap_or(0))
            .collect();
        Some(Separable {
            first_corners: corners(grid, &first),
            second_corners: corners(grid, &second),
            first,
            second,
            class_of,
            reps,
        })
    }

    /// Corner reads per node and sweep (stage 1 and stage 2).
    pub fn reads(&self) -> usize {
        self.first_corners.len() * self.reps.len() + self.second_corners.len() * self.class_of.len()
    }

    /// Grid-sized f64 arrays the first stage holds.
    pub fn arrays(&self) -> usize {
        self.reps.len()
    }

    /// out = T v as [`Operator::apply`](super::operator::Operator::apply) computes it (the
    /// optimum of gamma I[v](foot) over the actions, the lowest optimal action in `policy`,
    /// combined with the cost: `TRAVEL` adds, else takes the min; `MIN`: minimize); returns
    /// max |out - v|.
    pub fn apply<const D: usize, const MIN: bool, const TRAVEL: bool>(
        &self,
        grid: &Lattice,
        feet: &AxisFeet,
        sweep: Sweep,
        out: &mut [f64],
        policy: &mut [u16],
    ) -> f64 {
        let pool = sweep.pool;
        pool.resize_with(self.reps.len(), Vec::new);
        for (stage, &rep) in pool.iter_mut().zip(&self.reps) {
            stage.resize(grid.len, 0.0);
            self.first_stage::<D>(grid, feet, rep, sweep.v, stage);
        }
        let stages: &[Vec<f64>] = pool;
        let n_last = grid.n[D - 1];
        let rows = (CHUNK / n_last).max(1);
        out.par_chunks_mut(rows * n_last)
            .zip(policy.par_chunks_mut(rows * n_last))
            .enumerate()
            .map(|(c, (o, p))| {
                let mut cont = vec![0.0; n_last];
                let mut change: f64 = 0.0;
                for (r, (orow, prow)) in o.chunks_mut(n_last).zip(p.chunks_mut(n_last)).enumerate()
                {
                    let i0 = (c * rows + r) * n_last;
                    let idx = grid.multi_index_array::<D>(i0);
                    for a in 0..self.class_of.len() {
                        let stage = &stages[self.class_of[a]];
                        let at = Row {
                            grid,
                            feet,
                            idx: &idx,
                            i0,
                            a,
                        };
                        at.interpolate(&self.second, &self.second_corners, stage, &mut cont);
                        // arg < actions <= u16::MAX (the problem's action limit)
                        let au = a as u16;
                        for ((b, q), &x) in orow.iter_mut().zip(prow.iter_mut()).zip(&cont) {
                            let x = sweep.gamma * x;
                            // selects, not branches: which action wins is data
                            let take = a == 0 || (MIN && x < *b) || (!MIN && x > *b);
                            *b = if take { x } else { *b };
                            *q = if take { au } else { *q };
                        }
                    }
                    let (cost, old) = (&sweep.cost[i0..i0 + n_last], &sweep.v[i0..i0 + n_last]);
                    for ((b, &h), &v0) in orow.iter_mut().zip(cost).zip(old) {
                        let val = if TRAVEL { h + *b } else { h.min(*b) };
                        change = change.max((val - v0).abs());
                        *b = val;
                    }
                }
                change
            })
            .reduce(|| 0.0, f64::max)
    }

    /// `out` = `v` summed over the stage-1 corners at the feet of action `rep`.
    fn first_stage<const D: usize>(
        &self,
        grid: &Lattice,
        feet: &AxisFeet,
        rep: usize,
        v: &[f64],
        out: &mut [f64],
    ) {
        let n_last = grid.n[D - 1];
        let rows = (CHUNK / n_last).max(1);
        out.par_chunks_mut(rows * n_last)
            .enumerate()
            .for_each(|(c, o)| {
                for (r, orow) in o.chunks_mut(n_last).enumerate() {
                    let i0 = (c * rows + r) * n_last;
                    let idx = grid.multi_index_array::<D>(i0);
                    let at = Row {
                        grid,
                        feet,
                        idx: &idx,
                        i0,
                        a: rep,
                    };
                    at.interpolate(&self.first, &self.first_corners, v, orow);
                }
            });
    }
}

/// Whether the weights of a stage on `axes` change along the last axis (an axis of it is
/// the last one or reads it).
fn varies(feet: &AxisFeet, d: usize, axes: &[usize]) -> bool {
    axes.iter()
        .any(|&k| k == d - 1 || feet.other(k) == Some(d - 1))
}

/// The classes of actions that move the axes `first` alike (every table entry the same
/// bits), numbered by their lowest action: (count, class of each action).
fn classes(feet: &AxisFeet, first: &[usize], actions: usize) -> (usize, Vec<usize>) {
    let mut reps: Vec<usize> = Vec::new();
    let class_of = (0..actions)
        .map(|a| {
            let same = |r: &usize| first.iter().all(|&k| feet.same_column(k, *r, a));
            match reps.iter().position(same) {
                Some(c) => c,
                None => {
                    reps.push(a);
                    reps.len() - 1
                }
            }
        })
        .collect();
    (reps.len(), class_of)
}

/// Flat offsets of the corners of a cell on `axes` (bit m - 1 - j: the j-th of them).
fn corners(grid: &Lattice, axes: &[usize]) -> Vec<usize> {
    let m = axes.len();
    (0..1usize << m)
        .map(|c| {
            (0..m)
                .filter(|j| c >> (m - 1 - j) & 1 == 1)
                .map(|j| grid.strides[axes[j]])
                .sum()
        })
        .collect()
}

/// One row of the last axis under one action: the row's first node `i0`, its multi-index
/// `idx` (last entry 0).
struct Row<'a, const D: usize> {
    grid: &'a Lattice,
    feet: &'a AxisFeet,
    idx: &'a [usize; D],
    i0: usize,
    a: usize,
}

/// Nodes of a row reduced together where the weights hold along it.
const BLOCK: usize = 8;

impl<const D: usize> Row<'_, D> {
    /// `dst[m]` = `src` interpolated on `axes` at the foot of the row's node m, the other axes
    /// at the node's own index: the stage's corners gathered and reduced axis by axis, the
    /// first of `axes` first (the same sums whether the weights change along the row or not).
    #[inline(always)]
    fn interpolate(&self, axes: &[usize], corners: &[usize], src: &[f64], dst: &mut [f64]) {
        // the corner count known at compile time: unrolled, and no buffer to clear
        match corners.len() {
            2 => self.interpolate_c::<2>(axes, corners, src, dst),
            4 => self.interpolate_c::<4>(axes, corners, src, dst),
            8 => self.interpolate_c::<8>(axes, corners, src, dst),
            16 => self.interpolate_c::<16>(axes, corners, src, dst),
            _ => self.interpolate_c::<32>(axes, corners, src, dst),
        }
    }

    #[inline(always)]
    fn interpolate_c<const C: usize>(
        &self,
        axes: &[usize],
        corners: &[usize],
        src: &[f64],
        dst: &mut [f64],
    ) {
        let (g, last) = (self.grid, D - 1);
        // the axes whose weights hold along the row: their part of the base, their t
        let mut base = self.i0;
        let mut t = [0.0f64; D];
        let mut per_node = false;
        for (j, &k) in axes.iter().enumerate() {
            let other = self.feet.other(k);
            if k == last || other == Some(last) {
                per_node = true;
                continue;
            }
            let (off, tk) =
                self.feet
                    .entry(k, self.idx[k], other.map_or(0, |o| self.idx[o]), self.a);
            // off <= (n_k - 2) stride_k and idx[k] stride_k <= i0: the cell lies in the grid
            base = base
                .wrapping_sub(self.idx[k].wrapping_mul(g.strides[k]))
                .wrapping_add(off);
            t[j] = tk;
        }
        if per_node {
            for (m, d) in dst.iter_mut().enumerate() {
                let (mut b, mut tm) = (base.wrapping_add(m), t);
                for (j, &k) in axes.iter().enumerate() {
                    let other = self.feet.other(k);
                    let (ik, ij) = if k == last {
                        (m, other.map_or(0, |o| self.idx[o]))
                    } else if other == Some(last) {
                        (self.idx[k], m)
                    } else {
                        continue;
                    };
                    let (off, tk) = self.feet.entry(k, ik, ij, self.a);
                    b = b
                        .wrapping_sub(ik.wrapping_mul(g.strides[k]))
                        .wrapping_add(off);
                    tm[j] = tk;
                }
                *d = reduce::<D, C>(src, b, corners, &tm);
            }
            return;
        }
        for (m0, d) in (0..dst.len()).step_by(BLOCK).zip(dst.chunks_mut(BLOCK)) {
            let w = d.len();
            let mut acc = [[0.0f64; BLOCK]; C];
            for (row, &off) in acc.iter_mut().zip(&corners[..C]) {
                let s = base.wrapping_add(off).wrapping_add(m0);
                if w == BLOCK {
                    // a fixed length: inlined loads, not a call to memmove
                    let block: &[f64; BLOCK] =
                        src[s..s + BLOCK].try_into().unwrap_or(&[0.0; BLOCK]);
                    *row = *block;
                } else {
                    for (r, x) in row.iter_mut().zip(&src[s..s + w]) {
                        *r = *x;
                    }
                }
            }
            let mut half = C >> 1;
            let mut j = 0;
            while half > 0 {
                let tj = t[j];
                for q in 0..half {
                    let (lo, hi) = acc.split_at_mut(half);
                    for m in 0..BLOCK {
                        lo[q][m] = (1.0 - tj) * lo[q][m] + tj * hi[q][m];
                    }
                }
                half >>= 1;
                j += 1;
            }
            for (x, y) in d.iter_mut().zip(&acc[0]) {
                *x = *y;
            }
        }
    }
}

/// The `C` corners of `src` at `base` (offsets `corner_offsets`, C of them: a stage has 1 to
/// D - 1 <= 5 axes) reduced with the local coordinates `t`, the first axis first.
#[inline(always)]
fn reduce<const D: usize, const C: usize>(
    src: &[f64],
    base: usize,
    corner_offsets: &[usize],
    t: &[f64; D],
) -> f64 {
    let mut buf = [0.0f64; C];
    for (b, &off) in buf.iter_mut().zip(&corner_offsets[..C]) {
        *b = src[base.wrapping_add(off)];
    }
    crate::solve::grid::reduce_corners(&mut buf, t)
}
