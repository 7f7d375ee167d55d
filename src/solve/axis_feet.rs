//! Per-axis foot tables (untrusted): when coordinate k of a step reads only x_k and at most
//! one other coordinate x_j (the integrators: x_k' = x_{k+1}), the foot's cell index and
//! local coordinate on axis k depend only on (i_k, i_j, action). A table of those per axis
//! (n_k n_j A entries, kilobytes) replaces the per-node foot cache (nodes x actions entries:
//! 40 GB for the 6-D chained integrator at 21^6) with the same bits: each entry is computed
//! by the same `Dynamics::step` and `Lattice::locate_axis` from a state whose other
//! coordinates the step does not read (`Dynamics::step_reads`).

use super::dynamics::Dynamics;
use super::grid::Lattice;

/// Axis k's table.
struct AxisTable {
    /// the other coordinate the step's coordinate k reads, if any
    other: Option<usize>,
    /// entries per value of i_k: n_other * actions (actions when `other` is `None`)
    per_own: usize,
    per_other: usize,
    /// cell index times the axis stride, and the local coordinate
    offset: Vec<u32>,
    t: Vec<f64>,
}

/// Every axis's table.
pub struct AxisFeet {
    tables: Vec<AxisTable>,
}

/// Most entries of one axis's table.
const MAX_ENTRIES: usize = 1 << 24;

impl AxisFeet {
    /// The tables, when every coordinate of the step reads at most one other coordinate
    /// and the offsets fit in u32; `None` otherwise.
    pub fn new(
        grid: &Lattice,
        dynamics: &dyn Dynamics,
        actions: &[Vec<f64>],
        dt: f64,
    ) -> Option<AxisFeet> {
        let d = grid.dim();
        u32::try_from(grid.len).ok()?;
        let na = actions.len();
        let mut tables = Vec::with_capacity(d);
        for k in 0..d {
            let reads = dynamics.step_reads(k)?;
            let other = match reads.as_slice() {
                [own] if *own == k => None,
                [own, j] if *own == k => Some(*j),
                _ => return None,
            };
            let n_other = other.map_or(1, |j| grid.n[j]);
            let entries = grid.n[k].checked_mul(n_other)?.checked_mul(na)?;
            if entries > MAX_ENTRIES {
                return None;
            }
            let (mut offset, mut t) = (Vec::with_capacity(entries), Vec::with_capacity(entries));
            // the other coordinates at their lower ends: the step does not read them
            let mut x: Vec<f64> = grid.lo.clone();
            let mut y = vec![0.0; d];
            for ik in 0..grid.n[k] {
                x[k] = grid.coordinate(k, ik);
                for ij in 0..n_other {
                    if let Some(j) = other {
                        x[j] = grid.coordinate(j, ij);
                    }
                    for u in actions {
                        dynamics.step(&x, u, dt, &mut y);
                        let (c, tk) = grid.locate_axis(k, y[k]);
                        offset.push(u32::try_from(c * grid.strides[k]).ok()?);
                        t.push(tk);
                    }
                }
            }
            tables.push(AxisTable {
                other,
                per_own: n_other * na,
                per_other: na,
                offset,
                t,
            });
        }
        Some(AxisFeet { tables })
    }

    /// The other coordinate the step's coordinate `k` reads, if any.
    pub fn other(&self, k: usize) -> Option<usize> {
        self.tables[k].other
    }

    /// Axis `k`'s entry for own index `ik`, other index `ij` (0 when there is no other) and
    /// action `a`: the foot cell's index times the axis stride, and the local coordinate.
    #[inline(always)]
    pub fn entry(&self, k: usize, ik: usize, ij: usize, a: usize) -> (usize, f64) {
        let tab = &self.tables[k];
        let j = ik * tab.per_own + ij * tab.per_other + a;
        (tab.offset[j] as usize, tab.t[j])
    }

    /// Whether actions `a` and `b` move axis `k` alike: every entry of their columns has the
    /// same bits.
    pub fn same_column(&self, k: usize, a: usize, b: usize) -> bool {
        let tab = &self.tables[k];
        let step = tab.per_other;
        (0..tab.offset.len() / step).all(|r| {
            let (x, y) = (r * step + a, r * step + b);
            tab.offset[x] == tab.offset[y] && tab.t[x].to_bits() == tab.t[y].to_bits()
        })
    }

    /// The foot of the node with multi-index `idx` under action `a`: the flat index of its
    /// cell's lowest vertex and its local coordinates, as [`Lattice::locate`] gives them.
    #[inline(always)]
    pub fn foot<const D: usize>(&self, idx: &[usize; D], a: usize) -> (usize, [f64; D]) {
        let mut base = 0usize;
        let mut t = [0.0; D];
        for (k, tab) in self.tables.iter().enumerate().take(D) {
            let j = idx[k] * tab.per_own + tab.other.map_or(0, |o| idx[o] * tab.per_other) + a;
            base += tab.offset[j] as usize;
            t[k] = tab.t[j];
        }
        (base, t)
    }
}
