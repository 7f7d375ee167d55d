//! The checker's interval model of a validated problem.
//!
//! Built once from [`ProblemModel`] (exact rationals, already validated by
//! `format::problem_model`); every number here is an enclosure of an exact rational made by
//! `exact.rs`, or an interval expression of such enclosures. Nothing here depends on the
//! value file.
//!
//! **Index space.** The foot point of node i under action u is, per coordinate k
//! (semantics.md, "Foot points"),
//!
//! ```text
//! y_k = sum_j M_kj x_j + (N u)_k,      x_j = lo_j + i_j h_j,
//! s_k = (y_k - lo_k) / h_k
//!     = c_k + sum_j G_kj i_j + b_k(u)   with
//!   c_k    = (sum_j M_kj lo_j - lo_k) / h_k,
//!   G_kj   = M_kj h_j / h_k,
//!   b_k(u) = (N u)_k / h_k,
//! ```
//!
//! where the step map is M = I + dt A, N = dt B for Euler foot points (the paper's) and
//! M = e^{A dt}, N = (int_0^dt e^{A s} ds) B for the exact flow (`flow.rs`, A nilpotent).
//!
//! all exact rationals. Clamping y_k to [lo_k, hi_k] is clamping s_k to [0, n_k - 1]
//! (s is an increasing affine image of y, since h_k > 0). The interpolant needs only s.
//!
//! Two ways to get s_k per node ([`RowPlan`]), neither touching a rational in the hot loop:
//!
//! - exactly, for rows s_k = o + F_u(i_j) (o = i_k or 0): the integrator rows and the rows
//!   that depend on one coordinate. F_u(i_j) = q + r/d is tabulated over (u, i_j) in integer
//!   arithmetic; per node the clamp is integer logic, and the weights r/d, (d - r)/d are
//!   tightest enclosures computed once;
//! - as an interval box, for every other row: the enclosures of `c_k + G_kj0 i` and `G_kj i`
//!   for the nonzero G_kj (tables over one axis) and of b_k(u) are added per node.

use super::exact::{self, affine_table, enclose};
use super::interp::{self, ExactEntry, PieceError};
use super::ival::{self, Ival};
use super::system::{self, FootRow};
use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Mode, SignGate, Step};
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::Zero;

/// Which horizon the certificate is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HorizonSteps {
    /// The discounted fixed point (lambda > 0).
    Infinite,
    /// K steps of the recursion.
    Finite { steps: u64 },
}

/// Most entries (actions x nodes of one axis) of a precomputed table of a row.
pub const ROW_TABLE_CAP: usize = 1 << 16;

/// How the hot loop gets the pieces of row k (the foot coordinate on axis k).
#[derive(Clone, Debug)]
pub enum RowPlan {
    /// The foot coordinate is computed *exactly*: s_k = o + F_u(i_j) with
    /// F_u(i_j) = c_k + b_k(u) + G_kj i_j an exact rational (integer arithmetic, see
    /// `exact::affine_floor_table`) and o = i_k when `own` (rows with G_kk = 1 and one other
    /// nonzero G_kj: the integrator rows) or o = 0 (rows with one nonzero G_kj, j = k
    /// allowed). `entries[u * n_j + i_j]` holds F_u(i_j) = q + r/d with its weights; per
    /// node the clamp is exact integer logic ([`interp::place`]). The foot is a point, so it
    /// meets one cell, or lies on a node (both neighbouring cells then give that node).
    Exact {
        j: usize,
        own: bool,
        n_j: usize,
        entries: Vec<Result<ExactEntry, PieceError>>,
    },
    /// Interval foot boxes computed per node ([`IntervalModel::clamped_box`],
    /// [`interp::axis_pieces`]): every other row, and rows whose integers do not fit.
    PerNode,
}

/// The interval model. Fields are public for tests; the checks only read them.
#[derive(Clone, Debug)]
pub struct IntervalModel {
    /// State dimension n.
    pub dim: usize,
    /// Nodes per axis.
    pub shape: Vec<usize>,
    /// C-order strides (last axis fastest).
    pub strides: Vec<usize>,
    pub node_count: usize,
    pub mode: Mode,
    pub cost: CostKind,
    pub horizon: HorizonSteps,
    /// Foot points by Euler or by the exact flow (semantics.md, "Discretizations").
    pub step: Step,
    /// The reach-cost sign gate of the travel continuation.
    pub sign_gate: SignGate,
    /// True when lambda = 0 exactly (then gamma = 1 and w = dt exactly).
    pub lambda_zero: bool,
    /// Enclosures of the scalar parameters.
    pub lambda: Ival,
    pub dt: Ival,
    /// gamma = e^{-lambda dt} (paper, eq. bellman-discrete-stationary).
    pub gamma: Ival,
    /// w = (1 - gamma) / lambda, or dt when lambda = 0.
    pub w: Ival,
    pub alpha: Ival,
    pub radius: Ival,
    /// Enclosure of the exact r^2.
    pub radius_sq: Ival,
    /// Target coordinates D.
    pub coords: Vec<usize>,
    /// Grid ends and spacing per axis.
    pub lo: Vec<Ival>,
    pub hi: Vec<Ival>,
    pub h: Vec<Ival>,
    /// A (n x n) and B (n x m), entry-wise enclosures (for reports and tests); empty for a
    /// nonlinear system.
    pub a: Vec<Vec<Ival>>,
    pub b: Vec<Vec<Ival>>,
    /// The actions, entry-wise enclosures.
    pub actions: Vec<Vec<Ival>>,
    /// The disturbances, entry-wise enclosures (one empty disturbance without a game).
    pub disturbances: Vec<Vec<Ival>>,
    /// `x[k][i]` encloses lo_k + i h_k.
    pub x: Vec<Vec<Ival>>,
    /// `x_sq[k][i]` encloses (lo_k + i h_k)^2.
    pub x_sq: Vec<Vec<Ival>>,
    /// The index-space foot map (see the module docs).
    pub rows: Vec<FootRow>,
    /// `shift[a][k]` encloses the constant of row k under the (control, disturbance) pair
    /// a = u * nd + d (b_k(u) = (N u)_k / h_k for a linear system); `None` when exactly 0.
    pub shift: Vec<Vec<Option<Ival>>>,
    /// Per axis: periodic (foot coordinates wrapped) or clamped.
    pub periodic: Vec<bool>,
    /// n_k - 1 as a point interval (the clamp's upper end in index space).
    pub top: Vec<Ival>,
    /// Per row: how the hot loop gets its pieces.
    pub plans: Vec<RowPlan>,
    /// Exact lo_k and h_k (for printing node coordinates).
    pub lo_exact: Vec<BigRational>,
    pub h_exact: Vec<BigRational>,
}

pub use super::system::step_map;

fn int(n: usize) -> BigRational {
    BigRational::from_integer(BigInt::from(n))
}

impl IntervalModel {
    /// Builds the interval model. Infallible: a validated problem always has one (huge
    /// parameters give wide or infinite enclosures, which can only make checks fail).
    pub fn new(p: &ProblemModel) -> IntervalModel {
        let dim = p.dim;
        let shape = p.shape();
        let mut strides = vec![1usize; dim];
        for k in (0..dim.saturating_sub(1)).rev() {
            strides[k] = strides[k + 1].saturating_mul(shape[k + 1]);
        }
        let lo_exact: Vec<BigRational> = p.axes.iter().map(|a| a.lo.clone()).collect();
        let h_exact: Vec<BigRational> = p.axes.iter().map(|a| a.spacing()).collect();

        let lambda_zero = p.lambda.is_zero();
        let lambda = enclose(&p.lambda);
        let dt = enclose(&p.dt);
        // gamma = e^{-lambda dt}: enclose the exact product, then MPFR exp; 1 exactly when
        // lambda = 0. w = (1 - gamma)/lambda, or dt when lambda = 0 (semantics.md).
        let (gamma, w) = if lambda_zero {
            (ival::ONE, dt)
        } else {
            let g = ival::gamma_enclosure(enclose(&-(&p.lambda * &p.dt)));
            (g, (ival::ONE - g) / lambda)
        };

        // the index-space foot map of the system (verify/system.rs)
        let feet = system::index_feet(p);
        let x: Vec<Vec<Ival>> = (0..dim)
            .map(|k| affine_table(&lo_exact[k], &h_exact[k], shape[k]))
            .collect();
        let x_sq = x
            .iter()
            .map(|t| t.iter().map(|&v| ival::sqr(v)).collect())
            .collect();
        let top = shape
            .iter()
            .map(|&n| enclose(&int(n.saturating_sub(1))))
            .collect();
        let enc_m = |m: &Vec<Vec<BigRational>>| -> Vec<Vec<Ival>> {
            m.iter().map(|r| r.iter().map(enclose).collect()).collect()
        };
        let (a, b) = p
            .linear()
            .map_or((Vec::new(), Vec::new()), |(a, b)| (enc_m(a), enc_m(b)));
        let enc_set = |s: &Vec<Vec<BigRational>>| -> Vec<Vec<Ival>> {
            s.iter().map(|u| u.iter().map(enclose).collect()).collect()
        };
        let horizon = match p.horizon {
            HorizonModel::Infinite => HorizonSteps::Infinite,
            HorizonModel::Finite { steps, .. } => HorizonSteps::Finite { steps },
        };
        let mut m = IntervalModel {
            dim,
            node_count: p.node_count,
            mode: p.mode,
            cost: p.cost.kind,
            horizon,
            step: p.step,
            sign_gate: p.sign_gate,
            lambda_zero,
            lambda,
            dt,
            gamma,
            w,
            alpha: enclose(&p.cost.alpha),
            radius: enclose(&p.cost.radius),
            radius_sq: enclose(&(&p.cost.radius * &p.cost.radius)),
            coords: p.cost.coords.clone(),
            lo: p.axes.iter().map(|a| enclose(&a.lo)).collect(),
            hi: p.axes.iter().map(|a| enclose(&a.hi)).collect(),
            h: h_exact.iter().map(enclose).collect(),
            a,
            b,
            actions: enc_set(&p.actions),
            disturbances: enc_set(&p.disturbances),
            x,
            x_sq,
            rows: feet.rows,
            shift: feet.shift,
            periodic: p.axes.iter().map(|a| a.periodic()).collect(),
            top,
            shape,
            strides,
            plans: Vec::new(),
            lo_exact,
            h_exact,
        };
        m.plans = (0..dim)
            .map(|k| match &feet.exact {
                Some((rows, shifts)) if !m.periodic[k] => m.plan(k, &rows[k], shifts),
                _ => RowPlan::PerNode,
            })
            .collect();
        m
    }

    /// s_k = sum of the row's table entries (+ b_k(u)), before clamping; `at(j)` is i_j.
    /// Encloses (y_k - lo_k)/h_k for the exact foot y (module docs).
    pub fn row_box(&self, k: usize, u: usize, at: impl Fn(usize) -> usize) -> Ival {
        let mut s = ival::EMPTY;
        let Some(row) = self.rows.get(k) else {
            return ival::ENTIRE;
        };
        for (n, t) in row.terms.iter().enumerate() {
            let mut term = t.table.get(at(t.j)).copied().unwrap_or(ival::ENTIRE);
            if let Some(scale) = &t.scale {
                term *= scale.get(u).copied().unwrap_or(ival::ENTIRE);
            }
            s = if n == 0 { term } else { s + term };
        }
        if let Some(Some(b)) = self.shift.get(u).and_then(|sh| sh.get(k)) {
            s += *b;
        }
        s
    }

    /// The clamped foot box on axis k in index units: s_k clamped to [0, n_k - 1], which is
    /// y_k clamped to [lo_k, hi_k] (exact ends, so the clamp adds no rounding).
    pub fn clamped_box(&self, k: usize, u: usize, at: impl Fn(usize) -> usize) -> Ival {
        let top = self.top.get(k).copied().unwrap_or(ival::ENTIRE);
        ival::min(ival::max(self.row_box(k, u, at), ival::ZERO), top)
    }

    /// The pieces of the foot on axis k under pair `u` (index units): clamped to the grid
    /// box ([`interp::axis_pieces`]) or wrapped around a periodic axis
    /// ([`interp::periodic_pieces`]).
    pub fn foot_axis(
        &self,
        k: usize,
        u: usize,
        at: impl Fn(usize) -> usize,
    ) -> Result<interp::AxisPieces, PieceError> {
        let n = self.shape.get(k).copied().unwrap_or(0);
        if self.periodic.get(k).copied().unwrap_or(false) {
            interp::periodic_pieces(self.row_box(k, u, at), n)
        } else {
            let top = self.top.get(k).copied().unwrap_or(ival::ENTIRE);
            interp::axis_pieces(self.clamped_box(k, u, at), n, top)
        }
    }

    /// The cells of the multilinear interpolant per axis: n_k - 1 between the nodes of a
    /// clamped axis, n_k around a periodic one (its seam cell joins node n_k - 1 to node 0,
    /// so the cells cover the whole period).
    pub fn cell_shape(&self) -> Vec<usize> {
        self.shape
            .iter()
            .zip(&self.periodic)
            .map(|(&n, &p)| if p { n } else { n.saturating_sub(1) })
            .collect()
    }

    /// The number of cells, [`IntervalModel::cell_shape`]'s product (saturating).
    pub fn cell_count(&self) -> usize {
        self.cell_shape()
            .iter()
            .fold(1usize, |c, &k| c.saturating_mul(k))
    }

    /// The flat node indices of the 2^dim vertices of cell `idx` (vertex bit k set: the
    /// upper node on axis k), in vertex order; on the seam cell of a periodic axis the
    /// upper node is node 0. `idx` must be a cell of [`IntervalModel::cell_shape`].
    pub fn cell_vertices(&self, idx: &[usize]) -> Vec<usize> {
        debug_assert_eq!(idx.len(), self.dim);
        let base: usize = idx.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
        // the seam: the upper node is node 0, so subtract what `base` added on axis k
        let seam = |k: usize| self.periodic[k] && idx[k] + 1 >= self.shape[k];
        (0..1usize << self.dim)
            .map(|vert| {
                (0..self.dim)
                    .filter(|k| vert >> k & 1 == 1)
                    .fold(base, |i, k| {
                        if seam(k) {
                            i - idx[k] * self.strides[k]
                        } else {
                            i + self.strides[k]
                        }
                    })
            })
            .collect()
    }

    /// Disturbances per control (the pairs are a = u * nd + d).
    pub fn nd(&self) -> usize {
        self.disturbances.len().max(1)
    }

    /// The plan of row k (see [`RowPlan`]); `exact` is (c_k, G_k.), `shift_exact[u][k]` is
    /// b_k(u).
    fn plan(
        &self,
        k: usize,
        exact: &(BigRational, Vec<BigRational>),
        shift_exact: &[Vec<BigRational>],
    ) -> RowPlan {
        let (c, g) = exact;
        let one = BigRational::from_integer(BigInt::from(1));
        let nonzero: Vec<usize> = (0..self.dim).filter(|&j| !g[j].is_zero()).collect();
        let others: Vec<usize> = nonzero.iter().copied().filter(|&j| j != k).collect();
        // s_k = o + c_k + b_k(u) + G_kj i_j
        let (j, own) = match (nonzero.as_slice(), others.as_slice()) {
            ([j], _) => (*j, false),
            ([], _) => (k, false),
            (_, [j]) if g.get(k) == Some(&one) => (*j, true),
            _ => return RowPlan::PerNode,
        };
        let n_j = self.shape.get(j).copied().unwrap_or(0);
        let actions = self.shift.len();
        if actions.checked_mul(n_j).is_none_or(|e| e > ROW_TABLE_CAP) {
            return RowPlan::PerNode;
        }
        let zero = BigRational::zero();
        let g_kj = if nonzero.is_empty() { &zero } else { &g[j] };
        let mut entries = Vec::with_capacity(actions * n_j);
        for sh in shift_exact {
            let b = sh.get(k).cloned().unwrap_or_else(BigRational::zero);
            let Some((d, table)) = exact::affine_floor_table(&(c + b), g_kj, n_j) else {
                return RowPlan::PerNode;
            };
            entries.extend(table.iter().map(|&(q, r)| interp::exact_entry(q, r, d)));
        }
        RowPlan::Exact {
            j,
            own,
            n_j,
            entries,
        }
    }

    /// The multi-index of a flat C-order index.
    pub fn multi_index(&self, flat: usize) -> Vec<usize> {
        let mut rest = flat;
        self.strides
            .iter()
            .zip(&self.shape)
            .map(|(&s, &n)| {
                let i = rest.checked_div(s).unwrap_or(0);
                rest -= i.saturating_mul(s).min(rest);
                i.min(n.saturating_sub(1))
            })
            .collect()
    }

    /// The exact coordinates of a node, as text (for reports).
    pub fn coordinates_text(&self, idx: &[usize]) -> String {
        let parts: Vec<String> = idx
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                exact::fmt_rational(&exact::coordinate(&self.lo_exact[k], &self.h_exact[k], i))
            })
            .collect();
        format!("({})", parts.join(", "))
    }
}

/// A node multi-index as text, `(3, 14)`.
pub fn index_text(idx: &[usize]) -> String {
    let parts: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
    format!("({})", parts.join(", "))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
pub(crate) mod tests {
    use super::*;
    use crate::format::limits::Limits;
    use crate::format::problem_v1::Problem;

    pub(crate) fn di_problem(n: u64) -> Problem {
        let text = format!(
            r#"{{"schema":"hjrl/problem/v1","system":{{"kind":"double_integrator"}},
            "controls":{{"box":{{"lo":["-1"],"hi":["1"]}},"actions":[["-1"],["1"]]}},
            "cost":{{"kind":"travel","alpha":"1","radius":"0.5","coords":[0,1]}},
            "mode":"reach","lambda":"1","dt":"0.05","horizon":"infinite",
            "grid":{{"axes":[{{"lo":"-2.5","hi":"2.5","nodes":{n}}},{{"lo":"-2.5","hi":"2.5","nodes":{n}}}],"boundary":"clamp"}}}}"#
        );
        serde_json::from_str(&text).unwrap()
    }

    #[test]
    fn cells_wrap_the_seam_of_a_periodic_axis() {
        let mut m = IntervalModel::new(
            &ProblemModel::from_format(&di_problem(4), &Limits::default()).unwrap(),
        );
        // 4 x 4 nodes, strides (4, 1): 3 x 3 cells clamped
        assert_eq!((m.cell_shape(), m.cell_count()), (vec![3, 3], 9));
        assert_eq!(m.cell_vertices(&[2, 2]), vec![10, 14, 11, 15]);
        // axis 1 periodic: 4 cells on it, the last one joins node 3 to node 0
        m.periodic = vec![false, true];
        assert_eq!((m.cell_shape(), m.cell_count()), (vec![3, 4], 12));
        assert_eq!(m.cell_vertices(&[1, 2]), vec![6, 10, 7, 11]);
        assert_eq!(m.cell_vertices(&[1, 3]), vec![7, 11, 4, 8]);
    }

    #[test]
    fn exact_step_map_of_the_double_integrator() {
        let mut prob = di_problem(5);
        prob.discretization = Some(crate::format::problem_v1::Discretization {
            step: Step::Exact,
            sign_gate: SignGate::None,
        });
        let p =
            ProblemModel::from_format(&prob, &crate::format::limits::Limits::default()).unwrap();
        let (m, n) = step_map(&p).unwrap();
        let q = |a: i64, b: i64| BigRational::new(BigInt::from(a), BigInt::from(b));
        // M = [[1, dt], [0, 1]], N = [dt^2/2, dt] with dt = 1/20
        assert_eq!(m, vec![vec![q(1, 1), q(1, 20)], vec![q(0, 1), q(1, 1)]]);
        assert_eq!(n, vec![vec![q(1, 800)], vec![q(1, 20)]]);
        let mut euler = prob.clone();
        euler.discretization = None;
        let p =
            ProblemModel::from_format(&euler, &crate::format::limits::Limits::default()).unwrap();
        assert_eq!(step_map(&p).unwrap().1, vec![vec![q(0, 1)], vec![q(1, 20)]]);
    }

    #[test]
    fn double_integrator_foot_rows() {
        let p = ProblemModel::from_format(&di_problem(21), &Limits::default()).unwrap();
        let m = IntervalModel::new(&p);
        assert_eq!(m.strides, vec![21, 1]);
        // h = 1/4, dt/h = 1/5: s_0 = -0.5 + i0 + 0.0125 i1... check against exact
        // c_0 = (dt/h) A_01 lo_1 = 0.2 * -2.5 = -0.5; G_00 = 1; G_01 = dt h/h = 0.05
        assert_eq!(m.rows[0].terms.len(), 2);
        assert_eq!(m.rows[0].terms[0].j, 0);
        assert_eq!(m.rows[0].terms[0].table[3], ival::point(2.5).unwrap());
        assert_eq!(m.rows[0].terms[1].j, 1);
        let g = m.rows[0].terms[1].table[1];
        assert!(g.contains(0.05) || g.sup() == 0.05);
        assert_eq!(m.rows[1].terms.len(), 1);
        assert_eq!(m.rows[1].terms[0].table[7], ival::point(7.0).unwrap());
        // b_1(u) = dt u / h = -0.2, 0.2; b_0 = 0
        assert!(m.shift[0][0].is_none());
        assert!(m.shift[1][1].unwrap().contains(0.2));
        assert!(m.gamma.contains(0.951229424500714) || m.gamma.inf() <= 0.951229424500714);
        assert!(m.gamma.sup() < 1.0);
        assert_eq!(m.x[0][0], ival::point(-2.5).unwrap());
        assert_eq!(m.x[1][20], ival::point(2.5).unwrap());
        assert_eq!(m.multi_index(21 * 3 + 5), vec![3, 5]);
        assert_eq!(m.coordinates_text(&[0, 10]), "(-2.5, 0)");
    }
}
