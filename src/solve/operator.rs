//! The discrete Bellman operator of the semi-Lagrangian scheme (untrusted, f64).
//!
//! (T V)_i = opt_u { w h(x_i) + gamma I[V](clamp(x_i + dt f(x_i, u))) } for the travel cost,
//! (R V)_i = min(l(x_i), opt_u I[V](clamp(x_i + dt f(x_i, u)))) for the reach cost,
//! opt = min (reach) or max (avoid); see proofs-notes/semantics.md.

use super::axis_feet::AxisFeet;
use super::dynamics::Dynamics;
use super::grid::{Lattice, Stencil};
use super::separable::{Separable, Sweep};
use super::sweep2d;
use crate::format::problem_v1::{CostKind, Mode};
use rayon::prelude::*;
use std::sync::Mutex;

/// Foot-point stencils are cached when they take at most this many bytes.
const STENCIL_CACHE_BYTES: usize = 512 << 20;

/// Nodes per parallel task of a sweep.
const CHUNK: usize = 4096;
// the blocked feet of the AVX2 sweep: every chunk starts at a group of four nodes
const _: () = assert!(CHUNK % 4 == 0);

/// Every (node, action)'s foot point, node-major and action-minor: the flat index of the
/// foot cell's lowest vertex and its local coordinates, exactly what [`Lattice::locate`]
/// returns (so a sweep over the cache computes what a sweep without it does, to the bit).
/// Computed once: the feet do not change between sweeps.
///
/// `blocked` (the 2-D two-action AVX2 sweep's layout): `t` is stored per group of four
/// nodes as `[t_0 of action 0 x 4, t_1 of action 0 x 4, t_0 of action 1 x 4, ...]` (so the
/// kernel loads its lanes without transposing), the last group padded; `base` stays
/// node-major.
#[derive(Default)]
struct Feet<const D: usize> {
    base: Vec<u32>,
    t: Vec<[f64; D]>,
    blocked: bool,
}

impl<const D: usize> Feet<D> {
    /// The local coordinates of node `j`'s foot under action `a` of `na`, from `t` (the whole
    /// cache's, or a chunk's that starts at a multiple of four nodes) in the `blocked` layout.
    #[inline(always)]
    fn blocked_at(t: &[[f64; D]], j: usize, a: usize, na: usize) -> [f64; D] {
        let flat = t.as_flattened();
        let mut out = [0.0; D];
        for (k, o) in out.iter_mut().enumerate() {
            *o = flat[Self::blocked_index(j, a, k, na)];
        }
        out
    }

    /// Where t_k of node `j`'s foot under action `a` of `na` lies in the flattened `blocked`
    /// layout (of the whole cache, or of a chunk that starts at a multiple of four nodes).
    #[inline(always)]
    fn blocked_index(j: usize, a: usize, k: usize, na: usize) -> usize {
        (j / 4) * 4 * D * na + a * 4 * D + 4 * k + j % 4
    }

    /// The local coordinates of node `j`'s foot under action `a` of `na`.
    #[inline(always)]
    fn t_of(&self, j: usize, a: usize, na: usize) -> [f64; D] {
        if self.blocked {
            Self::blocked_at(&self.t, j, a, na)
        } else {
            self.t[j * na + a]
        }
    }
}

/// One chunk of a cached sweep: its nodes' output, policy, cost and input slices, and their
/// feet (`actions` entries per node).
pub(super) struct Chunk<'a, const D: usize> {
    pub(super) o: &'a mut [f64],
    pub(super) p: &'a mut [u16],
    pub(super) cost: &'a [f64],
    pub(super) old: &'a [f64],
    pub(super) base: &'a [u32],
    pub(super) t: &'a [[f64; D]],
}

impl<const D: usize> Chunk<'_, D> {
    /// Its nodes from `k` on.
    fn from(&mut self, k: usize, na: usize) -> Chunk<'_, D> {
        Chunk {
            o: &mut self.o[k..],
            p: &mut self.p[k..],
            cost: &self.cost[k..],
            old: &self.old[k..],
            base: &self.base[k * na..],
            t: &self.t[k * na..],
        }
    }
}

/// The operator on a D-dimensional grid.
pub struct Operator<const D: usize> {
    pub grid: Lattice,
    dynamics: Box<dyn Dynamics>,
    actions: Vec<Vec<f64>>,
    dt: f64,
    /// gamma = e^{-lambda dt} (1 for the reach cost)
    pub gamma: f64,
    /// per node: w h(x_i) (travel) or l(x_i) (reach)
    pub cost: Vec<f64>,
    kind: CostKind,
    mode: Mode,
    /// the reach-cost sign gate: l(x_i) per node of the companion recursion, or `None`
    pub gate: Option<Vec<f64>>,
    /// the foot points; empty when they would not fit in [`STENCIL_CACHE_BYTES`]
    feet: Feet<D>,
    /// without the cache: per-axis foot tables when the step allows them
    axis: Option<AxisFeet>,
    /// with the tables: the sweep's interpolation in two stages, when that saves reads
    separable: Option<Separable>,
    /// the stage-1 arrays of the separable sweep, kept between sweeps
    pool: Mutex<Vec<Vec<f64>>>,
    /// a 2-D, two-action travel operator with a foot cache: the AVX2 sweep of [`sweep2d`]
    /// applies
    wide2d: bool,
    /// the largest base of the foot cache (the AVX2 sweep's bound, checked on every call)
    max_base: usize,
    /// disturbances per control: the actions are the pairs a = u * nd + d of a game (the
    /// backup is opt_u opp_d), or nd = 1 without one
    nd: usize,
}

/// The scalar parameters of an operator.
pub struct OperatorParams {
    pub actions: Vec<Vec<f64>>,
    pub dt: f64,
    pub gamma: f64,
    pub w: f64,
    pub kind: CostKind,
    pub mode: Mode,
    pub alpha: f64,
    pub radius: f64,
    pub coords: Vec<usize>,
    /// Gate the travel continuation by the sign of the reach-cost companion.
    pub sign_gate: bool,
    /// Disturbances per control (1 without a game); `actions` are then the (control,
    /// disturbance) pairs a = u * nd + d, each the control's input followed by the
    /// disturbance's.
    pub disturbances: usize,
}

impl<const D: usize> Operator<D> {
    /// Builds the operator; precomputes costs and (memory permitting) foot-point stencils.
    pub fn new(grid: Lattice, dynamics: Box<dyn Dynamics>, p: OperatorParams) -> Self {
        let cost_of = |kind: CostKind| -> Vec<f64> {
            (0..grid.len)
                .into_par_iter()
                .map(|i| {
                    let mut x = [0.0; D];
                    grid.node(i, &mut x);
                    let norm = p.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
                    match kind {
                        CostKind::Travel => p.w * p.alpha * (norm - p.radius).min(0.0),
                        CostKind::Reach => norm - p.radius,
                    }
                })
                .collect()
        };
        let cost = cost_of(p.kind);
        let gate = (p.sign_gate && p.kind == CostKind::Travel).then(|| cost_of(CostKind::Reach));
        let mut op = Operator {
            grid,
            dynamics,
            actions: p.actions,
            dt: p.dt,
            gamma: p.gamma,
            cost,
            kind: p.kind,
            mode: p.mode,
            gate,
            feet: Feet::default(),
            axis: None,
            separable: None,
            pool: Mutex::new(Vec::new()),
            wide2d: false,
            max_base: 0,
            nd: p.disturbances.max(1),
        };
        let n = op.grid.len.saturating_mul(op.actions.len());
        let bytes = n.saturating_mul(4 + std::mem::size_of::<[f64; D]>());
        // In 6-D the per-axis tables beat a cache past 64 MB (ci6d at 9^6, a 248 MB cache:
        // 40.7 s cached, 24.8 s on the tables; at 7^6, 55 MB: 5.2 s cached, 5.7 s); in 4-D
        // the cache wins even at 407 MB (pdi4d-41: 14.0 s cached, 21.1 s). Same bits either way.
        if D >= 6 && bytes > 64 << 20 {
            op.axis = AxisFeet::new(&op.grid, op.dynamics.as_ref(), &op.actions, op.dt);
        }
        // the AVX2 sweep of 2-D two-action travel operators reads its feet blocked
        let wide2d = D == 2 && op.actions.len() == 2 && op.kind == CostKind::Travel && op.nd == 1;
        if op.axis.is_none() && bytes <= STENCIL_CACHE_BYTES && u32::try_from(op.grid.len).is_ok() {
            op.feet = op.build_feet(wide2d);
        } else if op.axis.is_none() {
            op.axis = AxisFeet::new(&op.grid, op.dynamics.as_ref(), &op.actions, op.dt);
        }
        op.wide2d = wide2d && !op.feet.base.is_empty();
        op.max_base = sweep2d::max_base(&op.feet.base);
        op.separable = op
            .axis
            .as_ref()
            .and_then(|axis| Separable::new(&op.grid, axis, op.actions.len()));
        op
    }

    /// The foot cache, by rows of the last axis (`grid.len <= u32::MAX`: every base fits in
    /// u32), its `t` in the `blocked` layout when asked: the nodes' coordinates from per-axis
    /// tables of `lo + i h` (the expression of [`Lattice::node`], so the same bits), then
    /// [`Operator::compute_stencil`]'s step and location.
    fn build_feet(&self, blocked: bool) -> Feet<D> {
        let (g, na) = (&self.grid, self.actions.len());
        let row = g.n[D - 1];
        // blocked: every task starts at a multiple of four nodes
        let rows_per = if blocked {
            (CHUNK / row / 4 * 4).max(4)
        } else {
            (CHUNK / row).max(1)
        };
        let coords: Vec<Vec<f64>> = (0..D)
            .map(|k| (0..g.n[k]).map(|i| g.coordinate(k, i)).collect())
            .collect();
        let n = g.len.saturating_mul(na);
        let padded = if blocked {
            g.len.div_ceil(4) * 4 * na
        } else {
            n
        };
        let (mut base, mut t) = (vec![0u32; n], vec![[0.0; D]; padded]);
        let per = rows_per * row * na;
        base.par_chunks_mut(per)
            .zip(t.par_chunks_mut(per))
            .enumerate()
            .for_each(|(c, (bs, ts))| {
                let mut x = [0.0; D];
                let first = c * rows_per * row;
                let mut idx = g.multi_index_array::<D>(first);
                for (k, xk) in x.iter_mut().enumerate() {
                    *xk = coords[k][idx[k]];
                }
                let tflat = ts.as_flattened_mut();
                for (j, b) in bs.chunks_mut(na).enumerate() {
                    for (a, u) in self.actions.iter().enumerate() {
                        // a fresh output, as in compute_stencil
                        let mut y = [0.0; D];
                        self.dynamics.step(&x, u, self.dt, &mut y);
                        let s = g.locate::<D>(&y);
                        // base < grid.len <= u32::MAX (the caller checks)
                        b[a] = s.base as u32;
                        for (k, tk) in s.t.iter().enumerate() {
                            let at = if blocked {
                                Feet::<D>::blocked_index(j, a, k, na)
                            } else {
                                (j * na + a) * D + k
                            };
                            tflat[at] = *tk;
                        }
                    }
                    // the next node in C order
                    for k in (0..D).rev() {
                        idx[k] += 1;
                        if idx[k] < g.n[k] {
                            x[k] = coords[k][idx[k]];
                            break;
                        }
                        idx[k] = 0;
                        x[k] = coords[k][0];
                    }
                }
            });
        Feet { base, t, blocked }
    }

    /// Number of actions.
    pub fn actions(&self) -> usize {
        self.actions.len()
    }

    fn compute_stencil(&self, i: usize, a: usize) -> Stencil<D> {
        let mut x = [0.0; D];
        let mut f = [0.0; D];
        self.grid.node(i, &mut x);
        self.dynamics.step(&x, &self.actions[a], self.dt, &mut f);
        self.grid.locate::<D>(&f)
    }

    #[inline]
    fn stencil(&self, i: usize, a: usize) -> Stencil<D> {
        if self.feet.base.is_empty() {
            if let Some(axis) = &self.axis {
                let idx = self.grid.multi_index_array::<D>(i);
                let (base, t) = axis.foot(&idx, a);
                return Stencil { base, t };
            }
            self.compute_stencil(i, a)
        } else {
            let j = i * self.actions.len() + a;
            Stencil {
                base: self.feet.base[j] as usize,
                t: self.feet.t_of(i, a, self.actions.len()),
            }
        }
    }

    /// The continuation value of action `a` at node `i`: gamma I[V](foot) (travel) or
    /// I[V](foot) (reach).
    #[inline]
    fn continuation(&self, v: &[f64], i: usize, a: usize) -> f64 {
        let s = self.stencil(i, a);
        self.gamma * self.grid.interp(v, &s)
    }

    /// The optimization direction.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Appends the grid nodes whose values (T V)_i depends on under action `a`: the
    /// vertices of the foot point's cell that carry a nonzero interpolation weight.
    pub fn dependencies(&self, i: usize, a: u16, out: &mut Vec<usize>) {
        let s = self.stencil(i, usize::from(a));
        for corner in 0..(1usize << D) {
            let mut idx = s.base;
            let mut nonzero = true;
            for k in 0..D {
                if corner >> (D - 1 - k) & 1 == 1 {
                    nonzero &= s.t[k] != 0.0;
                    idx += self.grid.strides[k];
                } else {
                    nonzero &= s.t[k] != 1.0;
                }
            }
            if nonzero {
                out.push(idx);
            }
        }
    }

    /// Disturbances per control (1 without a game).
    pub fn disturbances(&self) -> usize {
        self.nd
    }

    /// (T V)_i of a game, opt_u opp_d, and the first optimal control (not pair).
    fn backup_game(&self, v: &[f64], i: usize) -> (f64, u16) {
        let (opt, opp) = match self.mode {
            Mode::Reach => (
                f64::lt as fn(&f64, &f64) -> bool,
                f64::gt as fn(&f64, &f64) -> bool,
            ),
            Mode::Avoid => (
                f64::gt as fn(&f64, &f64) -> bool,
                f64::lt as fn(&f64, &f64) -> bool,
            ),
        };
        let (mut best, mut arg) = (0.0, 0u16);
        for u in 0..self.actions.len() / self.nd {
            let mut inner = 0.0;
            for d in 0..self.nd {
                let c = self.continuation(v, i, u * self.nd + d);
                if d == 0 || opp(&c, &inner) {
                    inner = c;
                }
            }
            if u == 0 || opt(&inner, &best) {
                best = inner;
                arg = u as u16;
            }
        }
        (self.combine(i, best), arg)
    }

    /// (T V)_i and the first optimal action (of a game: control).
    #[inline]
    pub fn backup(&self, v: &[f64], i: usize) -> (f64, u16) {
        if self.nd > 1 {
            return self.backup_game(v, i);
        }
        let mut best = self.continuation(v, i, 0);
        let mut arg = 0u16;
        for a in 1..self.actions.len() {
            let c = self.continuation(v, i, a);
            let better = match self.mode {
                Mode::Reach => c < best,
                Mode::Avoid => c > best,
            };
            if better {
                best = c;
                arg = a as u16;
            }
        }
        (self.combine(i, best), arg)
    }

    /// The value of node `i` under the fixed action `a`.
    #[inline]
    pub fn backup_action(&self, v: &[f64], i: usize, a: u16) -> f64 {
        self.combine(i, self.continuation(v, i, usize::from(a)))
    }

    #[inline]
    fn combine(&self, i: usize, cont: f64) -> f64 {
        match self.kind {
            CostKind::Travel => self.cost[i] + cont,
            CostKind::Reach => self.cost[i].min(cont),
        }
    }

    /// out = T v (synchronous, parallel); writes the greedy policy; returns max |out - v|.
    pub fn apply(&self, v: &[f64], out: &mut [f64], policy: &mut [u16]) -> f64 {
        // the zipped chunks below stop at the shortest input: a short buffer must not pass
        let n = self.grid.len;
        assert!(
            v.len() == n && out.len() == n && policy.len() == n,
            "buffers of {n} nodes"
        );
        if self.nd > 1 {
            // a game: node by node (the sweep kernels take one optimum)
            return self.apply_uncached(v, out, policy);
        }
        if self.feet.base.is_empty() {
            let Some(axis) = &self.axis else {
                return self.apply_uncached(v, out, policy);
            };
            if let Some(plan) = &self.separable {
                return self.apply_separable(plan, axis, v, out, policy);
            }
            return match (self.mode, self.kind) {
                (Mode::Reach, CostKind::Travel) => {
                    self.apply_axis::<true, true>(axis, v, out, policy)
                }
                (Mode::Reach, CostKind::Reach) => {
                    self.apply_axis::<true, false>(axis, v, out, policy)
                }
                (Mode::Avoid, CostKind::Travel) => {
                    self.apply_axis::<false, true>(axis, v, out, policy)
                }
                (Mode::Avoid, CostKind::Reach) => {
                    self.apply_axis::<false, false>(axis, v, out, policy)
                }
            };
        }
        match (self.mode, self.kind) {
            (Mode::Reach, CostKind::Travel) => self.apply_cached::<true, true>(v, out, policy),
            (Mode::Reach, CostKind::Reach) => self.apply_cached::<true, false>(v, out, policy),
            (Mode::Avoid, CostKind::Travel) => self.apply_cached::<false, true>(v, out, policy),
            (Mode::Avoid, CostKind::Reach) => self.apply_cached::<false, false>(v, out, policy),
        }
    }

    /// [`Operator::apply`] without the foot cache: every foot point is located again.
    fn apply_uncached(&self, v: &[f64], out: &mut [f64], policy: &mut [u16]) -> f64 {
        out.par_chunks_mut(CHUNK)
            .zip(policy.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (o, p))| {
                let mut change: f64 = 0.0;
                for (j, (oj, pj)) in o.iter_mut().zip(p.iter_mut()).enumerate() {
                    let i = c * CHUNK + j;
                    let (val, arg) = self.backup(v, i);
                    change = change.max((val - v[i]).abs());
                    *oj = val;
                    *pj = arg;
                }
                change
            })
            .reduce(|| 0.0, f64::max)
    }

    /// [`Operator::apply`] in two stages ([`Separable`]): the interpolants to rounding, and
    /// of those the optimum and the lowest optimal action, by the rule of
    /// [`Operator::backup`] (on a near-tie, rounding may pick another action than it does).
    fn apply_separable(
        &self,
        plan: &Separable,
        axis: &AxisFeet,
        v: &[f64],
        out: &mut [f64],
        policy: &mut [u16],
    ) -> f64 {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        let sweep = Sweep {
            gamma: self.gamma,
            cost: &self.cost,
            v,
            pool: &mut pool,
        };
        let g = &self.grid;
        match (self.mode, self.kind) {
            (Mode::Reach, CostKind::Travel) => {
                plan.apply::<D, true, true>(g, axis, sweep, out, policy)
            }
            (Mode::Reach, CostKind::Reach) => {
                plan.apply::<D, true, false>(g, axis, sweep, out, policy)
            }
            (Mode::Avoid, CostKind::Travel) => {
                plan.apply::<D, false, true>(g, axis, sweep, out, policy)
            }
            (Mode::Avoid, CostKind::Reach) => {
                plan.apply::<D, false, false>(g, axis, sweep, out, policy)
            }
        }
    }

    /// [`Operator::apply`] over the per-axis foot tables (the node's multi-index carried
    /// along each chunk): the same operations in the same order as [`Operator::backup`].
    fn apply_axis<const MIN: bool, const TRAVEL: bool>(
        &self,
        axis: &AxisFeet,
        v: &[f64],
        out: &mut [f64],
        policy: &mut [u16],
    ) -> f64 {
        let na = self.actions.len();
        out.par_chunks_mut(CHUNK)
            .zip(policy.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (o, p))| {
                let start = c * CHUNK;
                let mut idx = self.grid.multi_index_array::<D>(start);
                let mut change: f64 = 0.0;
                for (j, (oj, pj)) in o.iter_mut().zip(p.iter_mut()).enumerate() {
                    let i = start + j;
                    let cont = |a: usize| {
                        let (b, t) = axis.foot(&idx, a);
                        self.gamma * self.grid.interp_at(v, b, &t)
                    };
                    let mut best = cont(0);
                    let mut arg = 0usize;
                    for a in 1..na {
                        let c = cont(a);
                        if (MIN && c < best) || (!MIN && c > best) {
                            best = c;
                            arg = a;
                        }
                    }
                    let val = if TRAVEL {
                        self.cost[i] + best
                    } else {
                        self.cost[i].min(best)
                    };
                    change = change.max((val - v[i]).abs());
                    *oj = val;
                    // arg < na <= u16::MAX (the problem's action limit)
                    *pj = arg as u16;
                    for k in (0..D).rev() {
                        idx[k] += 1;
                        if idx[k] < self.grid.n[k] {
                            break;
                        }
                        idx[k] = 0;
                    }
                }
                change
            })
            .reduce(|| 0.0, f64::max)
    }

    /// [`Operator::apply`] over the foot cache, the optimization (`MIN`: reach mode) and the
    /// cost kind (`TRAVEL`) fixed at compile time: the same operations in the same order as
    /// [`Operator::backup`], so the same bits.
    fn apply_cached<const MIN: bool, const TRAVEL: bool>(
        &self,
        v: &[f64],
        out: &mut [f64],
        policy: &mut [u16],
    ) -> f64 {
        let na = self.actions.len();
        let feet = self
            .feet
            .base
            .par_chunks(CHUNK * na)
            .zip(self.feet.t.par_chunks(CHUNK * na));
        out.par_chunks_mut(CHUNK)
            .zip(policy.par_chunks_mut(CHUNK))
            .zip(self.cost.par_chunks(CHUNK).zip(v.par_chunks(CHUNK)))
            .zip(feet)
            .map(|(((o, p), (cost, old)), (base, t))| {
                let c = Chunk {
                    o,
                    p,
                    cost,
                    old,
                    base,
                    t,
                };
                match na {
                    // the presets' action counts, unrolled; 2-D two-action travel in AVX2
                    2 if TRAVEL && self.wide2d => self.sweep_wide2d::<MIN>(v, c),
                    2 => self.sweep_nodes::<MIN, TRAVEL, 2>(v, c),
                    4 => self.sweep_nodes::<MIN, TRAVEL, 4>(v, c),
                    9 => self.sweep_nodes::<MIN, TRAVEL, 9>(v, c),
                    _ => self.sweep_nodes::<MIN, TRAVEL, 0>(v, c),
                }
            })
            .reduce(|| 0.0, f64::max)
    }

    /// [`Operator::sweep_nodes`] of a 2-D two-action travel operator (`self.wide2d`, the feet
    /// `blocked`): four nodes at a time by [`sweep2d::sweep`], the rest of the chunk by the
    /// scalar kernel; the same bits.
    fn sweep_wide2d<const MIN: bool>(&self, v: &[f64], mut c: Chunk<'_, D>) -> f64 {
        debug_assert!(self.wide2d && D == 2 && self.feet.blocked);
        let stride = self.grid.strides[0];
        // SAFETY: max_base is the largest base of self.feet (computed in `new` from the same
        // private cache, which nothing changes afterwards), and c.base is a chunk of it
        let swept =
            unsafe { sweep2d::sweep::<MIN, D>(v, stride, self.gamma, self.max_base, &mut c) };
        let (k, change) = swept.unwrap_or((0, 0.0));
        // the chunk's last nodes (all of them without AVX2) by the scalar kernel, over
        // node-major copies of their feet
        let t: Vec<[f64; D]> = (k..c.o.len())
            .flat_map(|j| [0, 1].map(|a| Feet::<D>::blocked_at(c.t, j, a, 2)))
            .collect();
        let mut rest = c.from(k, 2);
        rest.t = &t;
        change.max(self.sweep_nodes::<MIN, true, 2>(v, rest))
    }

    /// The nodes of one chunk of [`Operator::apply_cached`]; `NA` the number of actions when
    /// it is one of the unrolled counts, else 0.
    // a frame of its own per chunk (not inlined), so that a profile names the hot loop
    #[inline(never)]
    fn sweep_nodes<const MIN: bool, const TRAVEL: bool, const NA: usize>(
        &self,
        v: &[f64],
        c: Chunk<'_, D>,
    ) -> f64 {
        let Chunk {
            o,
            p,
            cost,
            old,
            base,
            t,
        } = c;
        // NA > 0: the action count known at compile time (NA == actions.len()); 0: read it
        let na = if NA > 0 { NA } else { self.actions.len() };
        debug_assert!(NA == 0 || NA == self.actions.len());
        let mut change: f64 = 0.0;
        for j in 0..o.len() {
            let feet = j * na..(j + 1) * na;
            let (bs, ts) = (&base[feet.clone()], &t[feet]);
            let mut best = self.gamma * self.grid.interp_at(v, bs[0] as usize, &ts[0]);
            let mut arg = 0usize;
            for a in 1..na {
                let c = self.gamma * self.grid.interp_at(v, bs[a] as usize, &ts[a]);
                if (MIN && c < best) || (!MIN && c > best) {
                    best = c;
                    arg = a;
                }
            }
            let val = if TRAVEL {
                cost[j] + best
            } else {
                cost[j].min(best)
            };
            change = change.max((val - old[j]).abs());
            o[j] = val;
            // arg < na <= u16::MAX (the problem's action limit)
            p[j] = arg as u16;
        }
        change
    }

    /// One step of the gated travel recursion and its reach companion (both from step
    /// k - 1): out_v = w h + gamma opt_u [I[r](y_u) < 0] I[v](y_u), out_r = min(l, opt_u
    /// I[r](y_u)); writes the greedy policy of the travel part; returns max |out_v - v|.
    /// Without a gate it is [`Operator::apply`] and leaves `out_r` alone.
    pub fn apply_gated(
        &self,
        v: &[f64],
        r: &[f64],
        out_v: &mut [f64],
        out_r: &mut [f64],
        policy: &mut [u16],
    ) -> f64 {
        let Some(l) = &self.gate else {
            return self.apply(v, out_v, policy);
        };
        let better = |c: f64, best: f64| match self.mode {
            Mode::Reach => c < best,
            Mode::Avoid => c > best,
        };
        out_v
            .par_chunks_mut(CHUNK)
            .zip(out_r.par_chunks_mut(CHUNK))
            .zip(policy.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((ov, or), p))| {
                let mut change: f64 = 0.0;
                for j in 0..ov.len() {
                    let i = c * CHUNK + j;
                    let (mut best_v, mut best_r, mut arg) = (0.0, 0.0, 0u16);
                    for a in 0..self.actions.len() {
                        let s = self.stencil(i, a);
                        let ir = self.grid.interp(r, &s);
                        let iv = if ir < 0.0 {
                            self.gamma * self.grid.interp(v, &s)
                        } else {
                            0.0
                        };
                        if a == 0 || better(iv, best_v) {
                            best_v = iv;
                            arg = a as u16;
                        }
                        if a == 0 || better(ir, best_r) {
                            best_r = ir;
                        }
                    }
                    ov[j] = self.cost[i] + best_v;
                    or[j] = l[i].min(best_r);
                    p[j] = arg;
                    change = change.max((ov[j] - v[i]).abs());
                }
                change
            })
            .reduce(|| 0.0, f64::max)
    }

    /// max_i |(T v)_i - v_i| and the node where it is attained (the lowest such node).
    pub fn residual(&self, v: &[f64]) -> (f64, usize) {
        // one sweep into scratch, at a sweep's cost: (T v)_i to the bit of
        // [`Operator::backup`] (to rounding for the separable sweep)
        let n = self.grid.len;
        let (mut out, mut policy) = (vec![0.0; n], vec![0u16; n]);
        self.apply(v, &mut out, &mut policy);
        out.par_iter()
            .zip(v.par_iter())
            .enumerate()
            .map(|(i, (o, x))| ((o - x).abs(), i))
            .reduce(|| (0.0, 0), max_lowest)
    }
}

/// The larger of two (value, node) pairs, the lower node on a tie.
fn max_lowest(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::super::dynamics::Linear;
    use super::*;

    fn di(n: usize, mode: Mode) -> Operator<2> {
        chain::<2>(n, mode, CostKind::Travel)
    }

    /// Two double integrators side by side when D = 4 (the planar one, four corner actions),
    /// one when D = 2 (two actions); `n` nodes per axis on [-2.5, 2.5].
    fn chain<const D: usize>(n: usize, mode: Mode, kind: CostKind) -> Operator<D> {
        let grid = Lattice::new(vec![-2.5; D], vec![2.5; D], vec![n; D]);
        let half = D / 2;
        let mut a = vec![vec![0.0; D]; D];
        let mut b = vec![vec![0.0; half]; D];
        for k in 0..half {
            a[k][half + k] = 1.0;
            b[half + k][k] = 1.0;
        }
        let actions: Vec<Vec<f64>> = (0..1usize << half)
            .map(|c| {
                (0..half)
                    .map(|k| if c >> k & 1 == 1 { 1.0 } else { -1.0 })
                    .collect()
            })
            .collect();
        let (lambda, dt) = (1.0f64, 0.05f64);
        let gamma = (-lambda * dt).exp();
        Operator::new(
            grid,
            Box::new(Linear::new(a, b)),
            OperatorParams {
                actions,
                dt,
                gamma: if kind == CostKind::Reach { 1.0 } else { gamma },
                w: -(-lambda * dt).exp_m1() / lambda,
                kind,
                mode,
                alpha: 1.0,
                radius: 0.5,
                coords: (0..half).collect(),
                sign_gate: false,
                disturbances: 1,
            },
        )
    }

    /// The double integrator on an `n0` x `n1` grid (two actions, travel cost).
    fn di_shape(n0: usize, n1: usize, mode: Mode) -> Operator<2> {
        let mut op = chain::<2>(2, mode, CostKind::Travel);
        let grid = Lattice::new(vec![-2.5, -2.0], vec![2.5, 2.0], vec![n0, n1]);
        let dynamics = std::mem::replace(&mut op.dynamics, Box::new(Linear::new(vec![], vec![])));
        Operator::new(
            grid,
            dynamics,
            OperatorParams {
                actions: op.actions.clone(),
                dt: op.dt,
                gamma: op.gamma,
                w: 0.05,
                kind: CostKind::Travel,
                mode,
                alpha: 1.0,
                radius: 0.5,
                coords: vec![0],
                sign_gate: false,
                disturbances: 1,
            },
        )
    }

    /// The 2-D two-action travel sweep (AVX2 over the blocked cache, scalar tails) equals
    /// the node-by-node sweep to the bit on grids of every length mod 4, non-square, with rows
    /// longer than a chunk and chunks of short rows, and on its scalar path alone; every
    /// node's stencil is the located foot's.
    #[test]
    fn the_blocked_sweep_is_the_node_by_node_one_on_any_shape() {
        let shapes = [
            (2, 2),
            (2, 3),
            (3, 3),
            (5, 7),
            (7, 3),
            (2, 5001),
            (4097, 2),
            (64, 67),
            (129, 33),
        ];
        for (n0, n1) in shapes {
            for mode in [Mode::Reach, Mode::Avoid] {
                let op = di_shape(n0, n1, mode);
                assert!(op.wide2d && op.feet.blocked, "{n0} x {n1}");
                let mut bare = di_shape(n0, n1, mode);
                (bare.feet, bare.axis, bare.wide2d) = (Feet::default(), None, false);
                // a bound that fails: every node by the scalar tail
                let mut scalar = di_shape(n0, n1, mode);
                scalar.max_base = usize::MAX;
                let len = n0 * n1;
                for i in 0..len {
                    for a in 0..2 {
                        let (s, r) = (op.stencil(i, a), bare.compute_stencil(i, a));
                        assert_eq!(
                            (s.base, s.t.map(f64::to_bits)),
                            (r.base, r.t.map(f64::to_bits)),
                            "{n0} x {n1}: node {i}, action {a}"
                        );
                    }
                }
                let v = pseudo_random(len, 3);
                let run = |o: &Operator<2>| {
                    let (mut out, mut p) = (vec![0.0; len], vec![9u16; len]);
                    let c = o.apply(&v, &mut out, &mut p);
                    let bits: Vec<u64> = out.iter().map(|x| x.to_bits()).collect();
                    (bits, p, c.to_bits())
                };
                let want = run(&bare);
                assert_eq!(run(&op), want, "{n0} x {n1}, {mode:?}");
                assert_eq!(run(&scalar), want, "{n0} x {n1}, {mode:?}: scalar path");
                assert_eq!(op.residual(&v), bare.residual(&v));
            }
        }
    }

    fn pseudo_random(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    #[test]
    fn monotone_and_contractive() {
        for mode in [Mode::Reach, Mode::Avoid] {
            let op = di(21, mode);
            let n = op.grid.len;
            let v1 = pseudo_random(n, 1);
            let bump = pseudo_random(n, 2);
            let v2: Vec<f64> = v1.iter().zip(&bump).map(|(a, b)| a + b.abs()).collect();
            let (mut t1, mut t2, mut p) = (vec![0.0; n], vec![0.0; n], vec![0u16; n]);
            op.apply(&v1, &mut t1, &mut p);
            op.apply(&v2, &mut t2, &mut p);
            // monotone: v1 <= v2 implies T v1 <= T v2
            assert!(t1.iter().zip(&t2).all(|(a, b)| a <= b));
            // contraction with modulus gamma
            let d_in = v1
                .iter()
                .zip(&v2)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let d_out = t1
                .iter()
                .zip(&t2)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                d_out <= op.gamma * d_in + 1e-15,
                "{d_out} > {} * {d_in}",
                op.gamma
            );
        }
    }

    /// The cached sweep against the same operator with its cache dropped (every foot
    /// located again, node by node through `backup`): same values, policy and change to the
    /// bit, for both modes and cost kinds, over several chunks (67^2 nodes > CHUNK) and in 4-D.
    fn cached_equals_uncached<const D: usize>(n: usize, mode: Mode, kind: CostKind) {
        let op = chain::<D>(n, mode, kind);
        assert!(!op.feet.base.is_empty(), "the foot cache is built");
        // 2-D two-action travel: the AVX2 kernel (67^2 = 4096 + 393 nodes: a chunk of whole
        // groups of four and one with a scalar tail)
        assert_eq!(op.wide2d, D == 2 && kind == CostKind::Travel);
        let mut bare = chain::<D>(n, mode, kind);
        bare.feet = Feet::default();
        assert!(bare.axis.is_none());
        // and the per-axis foot tables (what a grid too large for the cache uses)
        let mut axis = chain::<D>(n, mode, kind);
        axis.feet = Feet::default();
        axis.axis = AxisFeet::new(&axis.grid, axis.dynamics.as_ref(), &axis.actions, axis.dt);
        assert!(
            axis.axis.is_some(),
            "an integrator's step reads one other coordinate"
        );
        // and the two-stage sweep over those tables
        let mut passes = chain::<D>(n, mode, kind);
        passes.feet = Feet::default();
        passes.axis = AxisFeet::new(
            &passes.grid,
            passes.dynamics.as_ref(),
            &passes.actions,
            passes.dt,
        );
        passes.separable = passes
            .axis
            .as_ref()
            .and_then(|t| Separable::new(&passes.grid, t, passes.actions.len()));
        // (in 2-D two stages read as many corners as one: not taken)
        assert_eq!(
            passes.separable.is_some(),
            D > 2,
            "an integrator's chains separate"
        );
        let len = op.grid.len;
        // a random grid (different actions win) and a flat one (every action ties: the
        // first one must be taken)
        for (v, random) in [(pseudo_random(len, 7), true), (vec![0.25; len], false)] {
            let (mut a, mut b) = (vec![0.0; len], vec![0.0; len]);
            let (mut pa, mut pb) = (vec![7u16; len], vec![7u16; len]);
            let ca = op.apply(&v, &mut a, &mut pa);
            let cb = bare.apply(&v, &mut b, &mut pb);
            let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "D = {D}, {mode:?}, {kind:?}");
            assert_eq!(pa, pb);
            assert_eq!(ca.to_bits(), cb.to_bits());
            let (mut c, mut pc) = (vec![0.0; len], vec![7u16; len]);
            let cc = axis.apply(&v, &mut c, &mut pc);
            assert_eq!(
                bits(&a),
                bits(&c),
                "axis tables: D = {D}, {mode:?}, {kind:?}"
            );
            assert_eq!((pa.clone(), ca.to_bits()), (pc, cc.to_bits()));
            // two stages: the same sums in another order (a few ulps), the same actions
            let (mut e, mut pe) = (vec![0.0; len], vec![7u16; len]);
            for _ in 0..2 {
                // twice: the second sweep reuses the pool's arrays
                let ce = passes.apply(&v, &mut e, &mut pe);
                let worst = a
                    .iter()
                    .zip(&e)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst <= 1e-15,
                    "passes: D = {D}, {mode:?}, {kind:?}: {worst:e}"
                );
                assert!((ca - ce).abs() <= 1e-15);
                assert_eq!(pa, pe, "passes: the same optimal actions");
            }
            let (ra, rp) = (op.residual(&v), passes.residual(&v));
            assert!((ra.0 - rp.0).abs() <= 1e-15, "{ra:?} {rp:?}");
            // (on the flat grid many nodes tie, and rounding may pick another of them)
            assert!(!random || ra.1 == rp.1, "{ra:?} {rp:?}");
            for i in (0..len).step_by(7) {
                let (x, y) = (op.backup(&v, i), axis.backup(&v, i));
                assert_eq!((x.0.to_bits(), x.1), (y.0.to_bits(), y.1), "backup at {i}");
            }
            if random {
                assert!(
                    pa.iter().any(|&p| p != 0),
                    "different actions win somewhere"
                );
            } else {
                assert!(pa.iter().all(|&p| p == 0), "ties go to the first action");
            }
        }
    }

    #[test]
    fn the_cached_sweep_is_the_uncached_one_to_the_bit() {
        for mode in [Mode::Reach, Mode::Avoid] {
            for kind in [CostKind::Travel, CostKind::Reach] {
                cached_equals_uncached::<2>(67, mode, kind);
                cached_equals_uncached::<3>(13, mode, kind);
                cached_equals_uncached::<4>(9, mode, kind);
                cached_equals_uncached::<6>(5, mode, kind);
            }
        }
    }

    #[test]
    fn zero_off_target_is_a_fixed_point_of_the_cost_free_part() {
        // T 0 equals the cost term: zero at nodes off the target, negative on it.
        let op = di(11, Mode::Reach);
        let n = op.grid.len;
        let (mut t, mut p) = (vec![0.0; n], vec![0u16; n]);
        op.apply(&vec![0.0; n], &mut t, &mut p);
        assert_eq!(t, op.cost);
        assert!(t.iter().any(|&c| c < 0.0) && t.iter().all(|&c| c <= 0.0));
    }
}
