//! The checker's system abstraction: what every check needs to know about the dynamics,
//! for linear and nonlinear systems alike (proofs-notes/semantics.md, "Systems").
//!
//! - [`index_feet`]: the foot map of one scheme step in index space, row by row, as sums of
//!   tables over one axis each (an interval per entry, enclosing an exact real), possibly
//!   scaled per (control, disturbance) pair, plus a per-pair shift. Linear systems also give
//!   the exact rationals behind their rows (for the exact row plans of `interval_model`).
//! - [`lipschitz_f`]: a proved L_f with ||f(x, u, d) - f(y, u, d)||_inf <= L_f ||x - y||_inf for
//!   all states and all (u, d) in the boxes; [`step_norm`]: a proved Lipschitz constant of the
//!   step map x -> y(x, u, d) in the inf-norm.
//!
//! The (control, disturbance) pairs are numbered a = u * nd + d (`nd` disturbances, one
//! empty disturbance without a game).
//!
//! **Nonlinear rows.** For the Euler step y = x + dt f(x, u, d) the index coordinate is
//! s_k = (y_k - lo_k) / h_k = i_k + dt f_k / h_k. Dubins (x' = v cos th, y' = v sin th,
//! th' = u) and Air3D (x' = -v_e + v_p cos psi + u y, y' = v_p sin psi - u x, psi' = d - u)
//! have rows that are sums of a function of one coordinate and of (pair) x (one coordinate):
//! each table entry encloses its exact term, with cos and sin enclosed by MPFR (inari), and
//! interval sums and products of enclosures enclose the exact sum and product. The exact
//! flow with the input held over the step (`step: "exact"`) has rows of the same shape
//! (`held_flow.rs`).

use super::exact::{affine_table, enclose};
use super::ival::{self, Ival};
use crate::format::problem_model::{ProblemModel, QMatrix, SystemModel};
use crate::format::problem_v1::Step;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};

/// One term of a row: `table[i_j]`, times `scale[a]` when scaled (a the pair).
#[derive(Clone, Debug)]
pub struct Term {
    pub j: usize,
    pub table: Vec<Ival>,
    pub scale: Option<Vec<Ival>>,
}

/// One row k of the index-space foot map: s_k = sum of its terms + shift[a][k].
#[derive(Clone, Debug)]
pub struct FootRow {
    /// Never empty.
    pub terms: Vec<Term>,
}

/// The exact data of a linear row: s_k = c_k + sum_j G_kj i_j + b_k(a).
pub type ExactRows = (Vec<(BigRational, Vec<BigRational>)>, Vec<Vec<BigRational>>);

/// The index-space foot map of a problem (module docs).
#[derive(Clone, Debug)]
pub struct IndexFeet {
    pub rows: Vec<FootRow>,
    /// `shift[a][k]` encloses the pair's constant in row k; `None` when it is exactly 0.
    pub shift: Vec<Vec<Option<Ival>>>,
    /// Linear systems: (c_k, G_k.) per row and the exact shifts `[a][k]`.
    pub exact: Option<ExactRows>,
}

/// The (control, disturbance) pairs in the order a = u * nd + d.
pub fn pairs(p: &ProblemModel) -> Vec<(&[BigRational], &[BigRational])> {
    p.actions
        .iter()
        .flat_map(|u| p.disturbances.iter().map(move |d| (&u[..], &d[..])))
        .collect()
}

/// The exact step map (M, N) of a linear system's foot points y = M x + N u: Euler
/// (M = I + dt A, N = dt B) or the exact flow over dt (A nilpotent, validated by
/// `format::problem_model`); `None` for a nonlinear system.
pub fn step_map(p: &ProblemModel) -> Option<(QMatrix, QMatrix)> {
    let SystemModel::Linear { a, b, .. } = &p.system else {
        return None;
    };
    if p.step == Step::Exact {
        if let Some(flow) = super::flow::Flow::new(a, b) {
            return Some(flow.step_exact(&p.dt));
        }
    }
    let n = a.len();
    let m = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let d = if i == j {
                        BigRational::one()
                    } else {
                        BigRational::zero()
                    };
                    d + &p.dt * &a[i][j]
                })
                .collect()
        })
        .collect();
    let nb = b
        .iter()
        .map(|row| row.iter().map(|v| &p.dt * v).collect())
        .collect();
    Some((m, nb))
}

/// The index-space foot map (module docs).
pub fn index_feet(p: &ProblemModel) -> IndexFeet {
    match &p.system {
        SystemModel::Linear { .. } => linear_feet(p),
        SystemModel::Dubins3d { speed } if p.step == Step::Exact => {
            super::held_flow::dubins_feet(p, speed)
        }
        SystemModel::Dubins3d { speed } => dubins_feet(p, speed),
        SystemModel::Air3d {
            evader_speed,
            pursuer_speed,
        } if p.step == Step::Exact => super::held_flow::air3d_feet(p, evader_speed, pursuer_speed),
        SystemModel::Air3d {
            evader_speed,
            pursuer_speed,
        } => air3d_feet(p, evader_speed, pursuer_speed),
    }
}

fn spacings(p: &ProblemModel) -> Vec<BigRational> {
    p.axes.iter().map(|a| a.spacing()).collect()
}

/// x' = A x + B u: s_k = c_k + sum_j G_kj i_j + b_k(u) with c_k = (sum_j M_kj lo_j - lo_k)
/// / h_k, G_kj = M_kj h_j / h_k, b_k(u) = (N u)_k / h_k (interval_model's module docs).
fn linear_feet(p: &ProblemModel) -> IndexFeet {
    let dim = p.dim;
    let shape = p.shape();
    let lo: Vec<BigRational> = p.axes.iter().map(|a| a.lo.clone()).collect();
    let h = spacings(p);
    let Some((m_q, n_q)) = step_map(p) else {
        return IndexFeet {
            rows: Vec::new(),
            shift: Vec::new(),
            exact: None,
        };
    };
    let mut rows = Vec::with_capacity(dim);
    let mut exact_rows = Vec::with_capacity(dim);
    for k in 0..dim {
        let mut c = -&lo[k];
        for j in 0..dim {
            c += &m_q[k][j] * &lo[j];
        }
        let c = c / &h[k];
        let mut terms = Vec::new();
        let mut g_row = Vec::with_capacity(dim);
        for j in 0..dim {
            let g = &m_q[k][j] * &h[j] / &h[k];
            g_row.push(g.clone());
            if g.is_zero() {
                continue;
            }
            let c0 = if terms.is_empty() {
                c.clone()
            } else {
                BigRational::zero()
            };
            let table = affine_table(&c0, &g, shape[j]);
            terms.push(Term {
                j,
                table,
                scale: None,
            });
        }
        if terms.is_empty() {
            // s_k does not depend on the node: a constant table over axis k.
            let table = affine_table(&c, &BigRational::zero(), shape[k]);
            terms.push(Term {
                j: k,
                table,
                scale: None,
            });
        }
        rows.push(FootRow { terms });
        exact_rows.push((c, g_row));
    }
    let shift_exact: Vec<Vec<BigRational>> = pairs(p)
        .iter()
        .map(|(u, _)| {
            (0..dim)
                .map(|k| {
                    let nu = n_q[k]
                        .iter()
                        .zip(u.iter())
                        .fold(BigRational::zero(), |s, (a, b)| s + a * b);
                    nu / &h[k]
                })
                .collect()
        })
        .collect();
    IndexFeet {
        rows,
        shift: enclose_shifts(&shift_exact),
        exact: Some((exact_rows, shift_exact)),
    }
}

fn enclose_shifts(exact: &[Vec<BigRational>]) -> Vec<Vec<Option<Ival>>> {
    exact
        .iter()
        .map(|row| {
            row.iter()
                .map(|s| (!s.is_zero()).then(|| enclose(s)))
                .collect()
        })
        .collect()
}

/// The own term of an Euler row: i_k, exactly.
pub(super) fn own(p: &ProblemModel, k: usize) -> Term {
    let n = p.axes.get(k).map_or(0, |a| a.nodes);
    Term {
        j: k,
        table: affine_table(&BigRational::zero(), &BigRational::one(), n),
        scale: None,
    }
}

/// Enclosures of the coordinates lo_j + i h_j of axis j.
pub(super) fn coordinates(p: &ProblemModel, j: usize) -> Vec<Ival> {
    let a = &p.axes[j];
    affine_table(&a.lo, &a.spacing(), a.nodes)
}

/// `c0 + c1 trig(angle_i)` over the nodes of the angle axis `j`, trig = cos or sin.
fn trig_term(p: &ProblemModel, j: usize, c0: &BigRational, c1: &BigRational, cos: bool) -> Term {
    let (e0, e1) = (enclose(c0), enclose(c1));
    let table = coordinates(p, j)
        .into_iter()
        .map(|th| {
            let (s, c) = ival::sin_cos(th);
            e1.mul_add(if cos { c } else { s }, e0)
        })
        .collect();
    Term {
        j,
        table,
        scale: None,
    }
}

/// Per-pair shifts of the heading row only: `rate(u, d)` dt / h_k.
pub(super) fn heading_shifts(
    p: &ProblemModel,
    k: usize,
    rate: impl Fn(&[BigRational], &[BigRational]) -> BigRational,
) -> Vec<Vec<Option<Ival>>> {
    let h = p.axes[k].spacing();
    let exact: Vec<Vec<BigRational>> = pairs(p)
        .iter()
        .map(|(u, d)| {
            let mut row = vec![BigRational::zero(); p.dim];
            row[k] = rate(u, d) * &p.dt / &h;
            row
        })
        .collect();
    enclose_shifts(&exact)
}

pub(super) fn first(v: &[BigRational]) -> BigRational {
    v.first().cloned().unwrap_or_else(BigRational::zero)
}

/// Dubins: s_0 = i_0 + (dt v / h_0) cos th, s_1 = i_1 + (dt v / h_1) sin th,
/// s_2 = i_2 + dt u / h_2.
fn dubins_feet(p: &ProblemModel, v: &BigRational) -> IndexFeet {
    let h = spacings(p);
    let zero = BigRational::zero();
    let rows = vec![
        FootRow {
            terms: vec![
                own(p, 0),
                trig_term(p, 2, &zero, &(&p.dt * v / &h[0]), true),
            ],
        },
        FootRow {
            terms: vec![
                own(p, 1),
                trig_term(p, 2, &zero, &(&p.dt * v / &h[1]), false),
            ],
        },
        FootRow {
            terms: vec![own(p, 2)],
        },
    ];
    IndexFeet {
        rows,
        shift: heading_shifts(p, 2, |u, _| first(u)),
        exact: None,
    }
}

/// `coordinate_i * scale[a]` with scale[a] = `c(u, d)` dt / h_k (the bilinear terms of Air3D).
fn scaled_term(
    p: &ProblemModel,
    k: usize,
    j: usize,
    c: impl Fn(&[BigRational], &[BigRational]) -> BigRational,
) -> Term {
    let h = p.axes[k].spacing();
    let scale = pairs(p)
        .iter()
        .map(|(u, d)| enclose(&(c(u, d) * &p.dt / &h)))
        .collect();
    Term {
        j,
        table: coordinates(p, j),
        scale: Some(scale),
    }
}

/// Air3D: s_0 = i_0 + dt(-v_e + v_p cos psi)/h_0 + (dt u / h_0) y,
/// s_1 = i_1 + (dt v_p / h_1) sin psi - (dt u / h_1) x, s_2 = i_2 + dt (d - u) / h_2.
fn air3d_feet(p: &ProblemModel, ve: &BigRational, vp: &BigRational) -> IndexFeet {
    let h = spacings(p);
    let zero = BigRational::zero();
    let rows = vec![
        FootRow {
            terms: vec![
                own(p, 0),
                trig_term(p, 2, &(-&p.dt * ve / &h[0]), &(&p.dt * vp / &h[0]), true),
                scaled_term(p, 0, 1, |u, _| first(u)),
            ],
        },
        FootRow {
            terms: vec![
                own(p, 1),
                trig_term(p, 2, &zero, &(&p.dt * vp / &h[1]), false),
                scaled_term(p, 1, 0, |u, _| -first(u)),
            ],
        },
        FootRow {
            terms: vec![own(p, 2)],
        },
    ];
    IndexFeet {
        rows,
        shift: heading_shifts(p, 2, |u, d| first(d) - first(u)),
        exact: None,
    }
}

fn inf_norm(a: &[Vec<BigRational>]) -> BigRational {
    a.iter()
        .map(|row| row.iter().fold(BigRational::zero(), |s, v| s + v.abs()))
        .fold(BigRational::zero(), |m, v| if v > m { v } else { m })
}

fn max_abs(lo: &[BigRational], hi: &[BigRational]) -> BigRational {
    lo.iter()
        .chain(hi)
        .map(|v| v.abs())
        .fold(BigRational::zero(), |m, v| if v > m { v } else { m })
}

/// A proved L_f for the inf-norm, valid for all states and all (u, d) in the boxes: ||A||_inf
/// for linear systems; the largest row sum of |df_i/dx_j| bounded over the boxes otherwise
/// (Dubins: |v sin th|, |v cos th| <= v; Air3D: |u| + v_p in the x and y rows, 0 in psi's).
pub fn lipschitz_f(p: &ProblemModel) -> BigRational {
    match &p.system {
        SystemModel::Linear { a, .. } => inf_norm(a),
        SystemModel::Dubins3d { speed } => speed.clone(),
        SystemModel::Air3d { pursuer_speed, .. } => max_abs(&p.u_lo, &p.u_hi) + pursuer_speed,
    }
}

/// A proved Lipschitz constant of the step map x -> y(x, u, d) in the inf-norm: ||M||_inf for
/// linear systems, 1 + dt L_f for a step of a nonlinear one. Euler: the mean value theorem
/// row by row, |y_k(x) - y_k(x')| <= |x_k - x'_k| + dt |f_k(x) - f_k(x')|. Exact flow
/// (`held_flow`): the row sums of |dy_k/dx_j| are, for Dubins, 1 + v |S sin th + C cos th|
/// <= 1 + v |S + i C| = 1 + v |int_0^dt e^{ius} ds| <= 1 + v dt; for Air3D's x and y rows |cos(u dt)| + |sin(u dt)| + v_p |int_0^dt ...| <=
/// 1 + |u| dt + v_p dt (|sin a| <= |a|), and 1 in psi's row: 1 + dt L_f in both.
pub fn step_norm(p: &ProblemModel) -> BigRational {
    match step_map(p) {
        Some((m, _)) => inf_norm(&m),
        None => BigRational::one() + &p.dt * lipschitz_f(p),
    }
}

/// Whether a system is linear (its exact flows are available to `sign`).
pub fn is_linear(p: &ProblemModel) -> bool {
    matches!(p.system, SystemModel::Linear { .. })
}
