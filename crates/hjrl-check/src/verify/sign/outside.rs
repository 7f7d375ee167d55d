//! `outside` proofs (finite horizon): support-function lower bounds of the linear flow over
//! time slabs show that no control with values in U reaches the open target on [0, T].

use super::*;

/// Candidate directions for the outside proofs (|D| = 2).
pub(super) const DIRECTIONS: usize = 64;
/// Time-grid points per scheme step for the support-integral table.
pub(super) const TABLE_PER_STEP: usize = 8;
/// Sub-intervals per table interval in the integral's upper Riemann sum.
pub(super) const TABLE_SUB: usize = 4;

pub(super) struct Outside {
    /// directions (n-vectors, zero off D) and their norms ||d||
    pub(super) dirs: Vec<Vec<Ival>>,
    pub(super) r_norm: Vec<Ival>,
    /// coefficients of e^{A^T t} d per direction
    pub(super) coeffs: Vec<Vec<Vec<Ival>>>,
    /// table[dir][i] >= int_0^{i delta} max(0, rho_U(-B^T e^{A^T s} d)) ds
    pub(super) table: Vec<Vec<f64>>,
    pub(super) delta: Ival,
    pub(super) points: usize,
    /// e^{A t} at each table interval's midpoint, for direction guesses
    pub(super) exp_mid: Vec<IMatrix>,
}

impl Classifier {
    /// Whether no control reaches the target from the box on [0, T].
    pub(super) fn outside(&self, c: &[Ival], scale: Ival) -> bool {
        let Some(o) = &self.outside else { return false };
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        self.outside_slab(o, c, &hw, 0, o.points - 1)
    }

    pub(super) fn outside_slab(
        &self,
        o: &Outside,
        c: &[Ival],
        hw: &[Ival],
        i0: usize,
        i1: usize,
    ) -> bool {
        let (Some(t0), Some(t1)) = (
            u64::try_from(i0).ok().and_then(ival::point_u64),
            u64::try_from(i1).ok().and_then(ival::point_u64),
        ) else {
            return false;
        };
        let t = ival::hull(t0 * o.delta, t1 * o.delta);
        // direction guess: the direction best aligned with the free response at mid-slab
        let mid = (i0 + i1) / 2;
        let guess = o
            .exp_mid
            .get(mid.min(o.exp_mid.len().saturating_sub(1)))
            .map(|e| affine(e, c, &vec![ival::ZERO; self.n]));
        let nd = o.dirs.len();
        let best = match (guess, self.coords.as_slice()) {
            (Some(g), [k0, k1]) => {
                crate::search::direction::nearest(ival::mid(g[*k0]), ival::mid(g[*k1]), nd)
            }
            (Some(g), [k0]) => usize::from(ival::mid(g[*k0]) < 0.0),
            _ => 0,
        };
        // near the guess first; on the finest slabs every direction
        let leaf = i1 - i0 < 2;
        let tries: Vec<usize> = if leaf {
            (0..nd)
                .map(|k| {
                    (best
                        + if k % 2 == 0 {
                            k / 2
                        } else {
                            nd - k.div_ceil(2)
                        })
                        % nd
                })
                .collect()
        } else {
            [0usize, 1, nd - 1, 2, nd - 2]
                .iter()
                .map(|off| (best + off) % nd)
                .collect()
        };
        for j in tries {
            let w = eval_poly(&o.coeffs[j], t);
            // min over the box of w . x0 >= inf of sum_k (w_k c_k - |w_k| hw_k)
            let free = w
                .iter()
                .zip(c)
                .zip(hw)
                .fold(ival::ZERO, |s, ((&wk, &ck), &hk)| {
                    s + wk * ck - ival::abs(wk) * hk
                });
            let Some(integral) = o.table[j].get(i1).copied().and_then(ival::point) else {
                continue;
            };
            if ival::certainly_le(o.r_norm[j], free - integral) {
                return true;
            }
        }
        if i1 - i0 >= 2 {
            let m = (i0 + i1) / 2;
            return self.outside_slab(o, c, hw, i0, m) && self.outside_slab(o, c, hw, m, i1);
        }
        false
    }
}

/// The upper Riemann sums of the control's support term for one direction d, whose
/// e^{A^T s} d has the polynomial coefficients `cf`: entry i (i = 0..=per) is an upper bound
/// on int_0^{i delta} max(0, rho_U(+-B^T e^{A^T s} d)) ds (`negate`: the minus sign, the
/// bound *outside* subtracts; else the plus sign, the bound avoid's containment adds), with
/// `sub` = delta / TABLE_SUB enclosed and rho_U(g) = sum_j max(g_j lo_j, g_j hi_j).
#[allow(clippy::too_many_arguments)]
pub(super) fn support_table(
    flow: &Flow,
    cf: &[Vec<Ival>],
    ulo: &[Ival],
    uhi: &[Ival],
    per: usize,
    sub: Ival,
    negate: bool,
) -> Vec<f64> {
    let mut acc = ival::ZERO;
    let mut out = Vec::with_capacity(per + 1);
    out.push(0.0);
    for i in 0..per {
        for s in 0..TABLE_SUB {
            let k = (i * TABLE_SUB + s) as u64;
            let s_lo = ival::point_u64(k).unwrap_or(ival::ENTIRE) * sub;
            let s_hi = ival::point_u64(k + 1).unwrap_or(ival::ENTIRE) * sub;
            let g = flow.b_transpose(&eval_poly(cf, ival::hull(s_lo, s_hi)));
            let rho = g.iter().enumerate().fold(ival::ZERO, |acc, (j, &gj)| {
                let gj = if negate { ival::ZERO - gj } else { gj };
                acc + ival::max(gj * ulo[j], gj * uhi[j])
            });
            let top = ival::point(ival::max(rho, ival::ZERO).sup()).unwrap_or(ival::ENTIRE);
            acc = top.mul_add(sub, acc);
        }
        out.push(acc.sup());
    }
    out
}

pub(super) fn build_outside(
    flow: &Flow,
    p: &ProblemModel,
    m: &IntervalModel,
    t: &BigRational,
    steps: u64,
) -> Outside {
    let n = p.dim;
    let per = usize::try_from(steps).unwrap_or(1).max(1) * TABLE_PER_STEP;
    let delta_q = t / q_int(per);
    let delta = enclose(&delta_q);
    let sub = enclose(&(&delta_q / q_int(TABLE_SUB)));
    let two_pi = ival::point(2.0).unwrap_or(ival::ONE) * ival::PI;
    let dcount = if p.cost.coords.len() == 1 {
        2
    } else {
        DIRECTIONS
    };
    let mut dirs = Vec::with_capacity(dcount);
    for j in 0..dcount {
        let mut d = vec![ival::ZERO; n];
        if p.cost.coords.len() == 1 {
            d[p.cost.coords[0]] = if j == 0 {
                ival::ONE
            } else {
                ival::ZERO - ival::ONE
            };
        } else {
            let theta = two_pi * ival::point_u64(j as u64).unwrap_or(ival::ZERO)
                / ival::point_u64(dcount as u64).unwrap_or(ival::ONE);
            let (s, c) = ival::sin_cos(theta);
            // any direction is sound: use exact f64 points near (cos, sin)
            d[p.cost.coords[0]] = ival::point(ival::mid(c)).unwrap_or(ival::ZERO);
            d[p.cost.coords[1]] = ival::point(ival::mid(s)).unwrap_or(ival::ZERO);
        }
        dirs.push(d);
    }
    let r_norm = dirs
        .iter()
        .map(|d| m.radius * ival::sqrt(norm_sq_d(&p.cost.coords, d)))
        .collect();
    let coeffs: Vec<Vec<Vec<Ival>>> = dirs.iter().map(|d| flow.adjoint_coeffs(d)).collect();
    let ulo: Vec<Ival> = p.u_lo.iter().map(enclose).collect();
    let uhi: Vec<Ival> = p.u_hi.iter().map(enclose).collect();
    let table = coeffs
        .iter()
        .map(|cf| support_table(flow, cf, &ulo, &uhi, per, sub, true))
        .collect();
    let exp_mid = (0..per)
        .map(|i| {
            let tm = (ival::point_u64(i as u64).unwrap_or(ival::ZERO)
                + ival::point(0.5).unwrap_or(ival::ZERO))
                * delta;
            flow.exp_at(tm)
        })
        .collect();
    Outside {
        dirs,
        r_norm,
        coeffs,
        table,
        delta,
        points: per + 1,
        exp_mid,
    }
}
