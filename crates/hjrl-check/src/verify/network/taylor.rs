//! Degree-2 Taylor models over a box, in the box's normalized coordinates d in [-1, 1]^n.
//!
//! A model of a function f on the box is a polynomial P(d) = c + sum_i g_i d_i +
//! sum_{i <= j} q_ij d_i d_j and a radius e with |f(d) - P(d)| <= e for every d in the box
//! (proofs-notes/network_residual.md, "Taylor models"). Two storages:
//! - [`Tms`], a vector of models with f64 coefficients: the hot path through wide layers,
//!   with the rounding of every f64 operation bounded a priori ([`super::fp`]) and added to e;
//! - [`ITm`], one model with interval coefficients: the few operations per box around the
//!   network (input and output maps, clamping, the cost, the residual), in inari.
//!
//! Since |d_i| <= 1, a coefficient contributes at most its magnitude anywhere on the box;
//! that is how rounding errors of coefficients become part of e.

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::float_arithmetic, clippy::neg_cmp_op_on_partial_ord)]

use super::fp::{self, up, U};
use crate::verify::ival::{self, Ival};

/// The coefficient layout for n box coordinates: [c, g_0..g_{n-1}, q_00, q_01, .., q_{n-1,n-1}]
/// (upper triangle, row by row).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Box dimension n.
    pub n: usize,
    /// Coefficients per model: 1 + n + n (n + 1) / 2.
    pub k: usize,
}

impl Layout {
    pub fn new(n: usize) -> Layout {
        Layout {
            n,
            k: 1 + n + n * (n + 1) / 2,
        }
    }

    /// Index of q_ij (i <= j).
    pub fn quad(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        // rows 0..i hold n, n-1, .., n-i+1 entries
        1 + self.n + i * self.n - i * i.saturating_sub(1) / 2 - i + j
    }
}

/// m models with f64 coefficients (row-major, `k` per model) and radii. The models of
/// `groups` independent evaluations are interleaved: model j * groups + g is neuron j of
/// evaluation g (so one pass over a weight matrix serves every evaluation).
#[derive(Clone, Debug, PartialEq)]
pub struct Tms {
    pub m: usize,
    pub groups: usize,
    pub coef: Vec<f64>,
    pub err: Vec<f64>,
}

impl Tms {
    pub fn zeros(lay: Layout, m: usize, groups: usize) -> Tms {
        Tms {
            m,
            groups,
            coef: vec![0.0; m * lay.k],
            err: vec![0.0; m],
        }
    }
}

/// Lanes per input model in the product kernel: the k coefficients, the radius, and the sum
/// of the coefficients' magnitudes.
fn lanes(lay: Layout) -> usize {
    lay.k + 2
}

/// The product kernel: for each row i and lane l of each group, out[i][l] = sum_j w~[i][j]
/// x[j][l], where w~ = w on the coefficient lanes and |w| on the last two lanes of every
/// group. Each entry is a sum of products in some order, with fused multiply-adds (fact 2
/// of [`super::fp`] holds for any order, FMA or not).
fn kernel_fixed<const S: usize, const G: usize>(
    w: &[f64],
    rows: usize,
    cols: usize,
    x: &[f64],
    out: &mut [f64],
) {
    let row_lanes = S * G;
    #[inline(always)]
    fn step<const S: usize, const G: usize>(acc: &mut [[f64; S]; G], wij: f64, xr: &[f64]) {
        let wa = wij.abs();
        let pat: [f64; S] = std::array::from_fn(|l| if l < S - 2 { wij } else { wa });
        for (g, ag) in acc.iter_mut().enumerate() {
            let Some(xg) = xr.get(g * S..(g + 1) * S) else {
                return;
            };
            for l in 0..S {
                ag[l] = pat[l].mul_add(xg[l], ag[l]);
            }
        }
    }
    for i in 0..rows {
        let wr = &w[i * cols..(i + 1) * cols];
        let mut even = [[0.0f64; S]; G];
        let mut odd = [[0.0f64; S]; G];
        let mut pairs = wr.chunks_exact(2);
        let mut j = 0;
        for p in &mut pairs {
            step::<S, G>(&mut even, p[0], &x[j * row_lanes..(j + 1) * row_lanes]);
            step::<S, G>(&mut odd, p[1], &x[(j + 1) * row_lanes..(j + 2) * row_lanes]);
            j += 2;
        }
        if let [last] = pairs.remainder() {
            step::<S, G>(&mut even, *last, &x[j * row_lanes..(j + 1) * row_lanes]);
        }
        let o = &mut out[i * row_lanes..(i + 1) * row_lanes];
        for g in 0..G {
            for l in 0..S {
                o[g * S + l] = even[g][l] + odd[g][l];
            }
        }
    }
}

fn kernel_dyn(
    w: &[f64],
    rows: usize,
    cols: usize,
    s: usize,
    groups: usize,
    x: &[f64],
    out: &mut [f64],
) {
    let row_lanes = s * groups;
    let mut acc = vec![0.0f64; row_lanes];
    for i in 0..rows {
        let wr = &w[i * cols..(i + 1) * cols];
        acc.iter_mut().for_each(|a| *a = 0.0);
        for (j, &wij) in wr.iter().enumerate() {
            let xr = &x[j * row_lanes..(j + 1) * row_lanes];
            let wa = wij.abs();
            for (l, (a, &xv)) in acc.iter_mut().zip(xr).enumerate() {
                let m = if l % s < s - 2 { wij } else { wa };
                *a = m.mul_add(xv, *a);
            }
        }
        out[i * row_lanes..(i + 1) * row_lanes].copy_from_slice(&acc);
    }
}

/// Models of W z + b from models of z (W row-major rows x cols, exact f64 entries; b exact),
/// for every group of `z`.
///
/// Guarantee: for every row i, group g and d in the box, |(W z_g(d) + b)_i - P(d)| <= err,
/// where P has the computed coefficients. Proof: the exact polynomial of row i has
/// coefficients sum_j W_ij c_jl (+ b_i); the computed ones differ by at most gamma(cols)
/// sum_j |W_ij| |c_jl| plus underflow (fact 2), whose sum over l is gamma(cols) sum_j
/// |W_ij| A_j with A_j = sum_l |c_jl|; the radii propagate as sum_j |W_ij| e_j; adding b_i
/// rounds once.
pub fn affine(lay: Layout, w: &[f64], b: &[f64], rows: usize, cols: usize, z: &Tms) -> Tms {
    let k = lay.k;
    let s = lanes(lay);
    let groups = z.groups.max(1);
    let mut x = vec![0.0f64; z.m * s];
    for t in 0..z.m {
        let c = &z.coef[t * k..(t + 1) * k];
        let xr = &mut x[t * s..(t + 1) * s];
        xr[..k].copy_from_slice(c);
        xr[k] = z.err[t];
        xr[k + 1] = c.iter().map(|v| v.abs()).sum::<f64>();
    }
    let mut acc = vec![0.0f64; rows * groups * s];
    match (s, groups) {
        (8, 1) => kernel_fixed::<8, 1>(w, rows, cols, &x, &mut acc),
        (8, 2) => kernel_fixed::<8, 2>(w, rows, cols, &x, &mut acc),
        (8, 3) => kernel_fixed::<8, 3>(w, rows, cols, &x, &mut acc),
        _ => kernel_dyn(w, rows, cols, s, groups, &x, &mut acc),
    }
    let g = fp::gamma(cols);
    let mut out = Tms::zeros(lay, rows * groups, groups);
    for t in 0..rows * groups {
        let a = &acc[t * s..(t + 1) * s];
        let c = &mut out.coef[t * k..(t + 1) * k];
        c.copy_from_slice(&a[..k]);
        let bi = b.get(t / groups).copied().unwrap_or(0.0);
        let add_round = U * (a[0].abs() + bi.abs());
        c[0] = a[0] + bi;
        // a[k] and a[k + 1] are nonnegative sums of 2 cols and 2 cols + k roundings
        out.err[t] = up(a[k] + g * a[k + 1] + add_round, 2 * cols + k + 10);
    }
    out
}

/// Multiplies every model by a real sigma with |sigma - s| <= eps.
pub fn scale(lay: Layout, z: &mut Tms, s: f64, eps: f64) {
    let k = lay.k;
    for j in 0..z.m {
        let c = &mut z.coef[j * k..(j + 1) * k];
        let a: f64 = c.iter().map(|v| v.abs()).sum();
        c.iter_mut().for_each(|v| *v *= s);
        // |sigma f - fl(s P)| <= (|s| + eps) e + eps A + U |s| A
        z.err[j] = up((s.abs() + eps) * z.err[j] + (eps + U * s.abs()) * a, k + 10);
    }
}

/// Replaces every model of t by a model of sin(t) (second-order Taylor expansion about the
/// model's constant term; proofs-notes/network_residual.md, "sin of a model").
///
/// With t = c + l(d) + q(d) + eps, |l| <= L, |q| <= Q, |eps| <= e, rho = L + Q + e:
/// sin(c + tau) = S + C tau - S tau^2 / 2 + R3, |R3| <= rho^3 / 6, and tau^2 = l^2 + r with
/// |r| <= 2 L (Q + e) + (Q + e)^2 (and |R3| <= rho^3 / 6 max |cos| on [c - rho, c + rho],
/// at most min(1, |C| + rho) since cos is 1-Lipschitz). The model keeps S + C (l + q) - S l^2 / 2 and moves the
/// rest, the errors of the enclosed S, C (eta each) and the coefficients' rounding to e.
/// When rho > 1 the model is the constant S with radius eta + min(rho, 2) instead.
pub fn sine(lay: Layout, z: &mut Tms) {
    let (n, k) = (lay.n, lay.k);
    let g4 = fp::gamma(4);
    for j in 0..z.m {
        let c = &mut z.coef[j * k..(j + 1) * k];
        let e = z.err[j];
        let l = up(c[1..=n].iter().map(|v| v.abs()).sum::<f64>(), n);
        let q = up(c[n + 1..].iter().map(|v| v.abs()).sum::<f64>(), k);
        let rho = up(l + q + e, 2);
        let (s, co, eta) = fp::sin_cos(c[0]);
        if !(rho <= 1.0) {
            c.iter_mut().for_each(|v| *v = 0.0);
            c[0] = s;
            z.err[j] = up(eta + rho.min(2.0), 2);
            continue;
        }
        // quadratic part: C q - S l^2 / 2, with l^2 = sum_i g_i^2 d_i^2 + 2 sum_{i<j} g_i g_j d_i d_j
        for a in 0..n {
            for b in a..n {
                let idx = lay.quad(a, b);
                let gg = c[1 + a] * c[1 + b];
                let sq = if a == b { 0.5 * s * gg } else { s * gg };
                c[idx] = co * c[idx] - sq;
            }
        }
        for v in &mut c[1..=n] {
            *v *= co;
        }
        c[0] = s;
        let (sa, ca) = (s.abs(), co.abs());
        let qe = q + e;
        let err = (ca + eta) * e
            + eta * (1.0 + l + q + 0.5 * l * l)
            + 0.5 * (sa + eta) * (2.0 * l * qe + qe * qe)
            + rho * rho * rho / 6.0 * (ca + eta + rho).min(1.0)
            + g4 * (ca * (l + q) + sa * l * l);
        z.err[j] = up(err, 40);
    }
}

/// Models of the n state coordinates over the box xc +- r: x_i(d) = xc_i + r_i d_i
/// (exact, radius 0).
pub fn box_coordinates(lay: Layout, xc: &[f64], r: &[f64]) -> Vec<ITm> {
    (0..lay.n)
        .map(|i| {
            let mut t = ITm::constant(lay, ival::point(xc[i]).unwrap_or(ival::ENTIRE));
            t.coef[1 + i] = ival::point(r[i]).unwrap_or(ival::ENTIRE);
            t
        })
        .collect()
}

/// Adds a real constant c (enclosed) to every model: c_0 <- fl(c_0 + mid(c)), the rounding
/// and the distance of c to mid(c) (at most wid(c)) added to the radius.
pub fn shift(lay: Layout, z: &mut Tms, c: Ival) {
    let (mid, wid) = (ival::mid(c), ival::wid(c));
    for j in 0..z.m {
        let c0 = &mut z.coef[j * lay.k];
        *c0 += mid;
        // |fl(a + b) - (a + b)| <= U |a + b| <= 2 U |fl(a + b)| in any rounding mode
        z.err[j] = up(z.err[j] + 2.0 * U * c0.abs() + wid, 4);
    }
}

/// The elementwise product of two vectors of models (same count, one group), truncated to
/// degree 2.
///
/// Guarantee: if a_j, b_j are models of f_j, g_j on the box, the result is a model of
/// f_j g_j. Proof: with P, Q the polynomials and |P| <= A_P, |Q| <= A_Q on the box (sums of
/// coefficient magnitudes), f g - P Q = P eps_g + Q eps_f + eps_f eps_g; the dropped terms of
/// P Q (degree 3 and 4) are bounded by the products of the linear and quadratic magnitude
/// sums; each kept coefficient is a sum of products of P's and Q's coefficients, computed
/// with error at most gamma(2k) times the sum of the magnitudes of its products (fact 2),
/// and all of those together are at most A_P A_Q.
pub fn mul(lay: Layout, a: &Tms, b: &Tms) -> Tms {
    let (n, k) = (lay.n, lay.k);
    let mut out = Tms::zeros(lay, a.m.min(b.m), 1);
    let gk = fp::gamma(2 * k);
    for j in 0..out.m {
        let p = &a.coef[j * k..(j + 1) * k];
        let q = &b.coef[j * k..(j + 1) * k];
        let c = &mut out.coef[j * k..(j + 1) * k];
        c[0] = p[0] * q[0];
        for i in 0..n {
            c[1 + i] = p[0] * q[1 + i] + p[1 + i] * q[0];
        }
        for i in 0..n {
            for l in i..n {
                let idx = lay.quad(i, l);
                let cross = if i == l {
                    p[1 + i] * q[1 + i]
                } else {
                    p[1 + i] * q[1 + l] + p[1 + l] * q[1 + i]
                };
                c[idx] = p[0] * q[idx] + p[idx] * q[0] + cross;
            }
        }
        let lin = |v: &[f64]| v[1..=n].iter().map(|x| x.abs()).sum::<f64>();
        let quad = |v: &[f64]| v[n + 1..].iter().map(|x| x.abs()).sum::<f64>();
        let (lp, lq, qp, qq) = (lin(p), lin(q), quad(p), quad(q));
        let (ap, aq) = (p[0].abs() + lp + qp, q[0].abs() + lq + qq);
        let (ep, eq) = (a.err[j], b.err[j]);
        let dropped = lp * qq + qp * lq + qp * qq;
        out.err[j] = up(
            ap * eq + aq * ep + ep * eq + dropped + gk * ap * aq,
            4 * k + 20,
        );
    }
    out
}

/// One model with interval coefficients (layout `lay`) and radius `e`.
#[derive(Clone, Debug, PartialEq)]
pub struct ITm {
    pub coef: Vec<Ival>,
    pub e: f64,
}

impl ITm {
    /// The constant model {v}.
    pub fn constant(lay: Layout, v: Ival) -> ITm {
        let mut coef = vec![ival::ZERO; lay.k];
        coef[0] = v;
        ITm { coef, e: 0.0 }
    }

    /// An enclosure of the model's range over the box (interval evaluation; d_i^2 in [0, 1]).
    pub fn range(&self, lay: Layout) -> Ival {
        let sym = ival::from_bounds(-1.0, 1.0).unwrap_or(ival::ENTIRE);
        let err = ival::from_bounds(-self.e, self.e).unwrap_or(ival::ENTIRE);
        let mut r = self.coef[0] + err;
        for i in 0..lay.n {
            r = self.coef[1 + i].mul_add(sym, r);
            for j in i..lay.n {
                let w = if i == j { ival::UNIT } else { sym };
                r = self.coef[lay.quad(i, j)].mul_add(w, r);
            }
        }
        r
    }

    /// An enclosure of the value at the box center (d = 0).
    pub fn at_center(&self) -> Ival {
        self.coef[0] + ival::from_bounds(-self.e, self.e).unwrap_or(ival::ENTIRE)
    }

    /// a x + b y for interval scalars a, b.
    pub fn lin_comb(a: Ival, x: &ITm, b: Ival, y: &ITm) -> ITm {
        let coef = x
            .coef
            .iter()
            .zip(&y.coef)
            .map(|(&p, &q)| a * p + b * q)
            .collect();
        let e = up(ival::mag(a) * x.e + ival::mag(b) * y.e, 4);
        ITm { coef, e }
    }

    /// The product of two models, truncated to degree 2 (interval coefficients).
    ///
    /// Guarantee: if self and o are models of f and g on the box, the result is a model of
    /// f g (the proof of [`mul`], with the kept coefficients enclosed by inari instead of
    /// bounded by gamma).
    pub fn mul(&self, o: &ITm, lay: Layout) -> ITm {
        let n = lay.n;
        let (p, q) = (&self.coef, &o.coef);
        let mut c = vec![ival::ZERO; lay.k];
        c[0] = p[0] * q[0];
        for i in 0..n {
            c[1 + i] = p[0] * q[1 + i] + p[1 + i] * q[0];
        }
        for i in 0..n {
            for l in i..n {
                let idx = lay.quad(i, l);
                let cross = if i == l {
                    p[1 + i] * q[1 + i]
                } else {
                    p[1 + i] * q[1 + l] + p[1 + l] * q[1 + i]
                };
                c[idx] = p[0] * q[idx] + p[idx] * q[0] + cross;
            }
        }
        let mags = |v: &[Ival]| v.iter().map(|&x| ival::mag(x)).sum::<f64>();
        let (lp, lq) = (mags(&p[1..=n]), mags(&q[1..=n]));
        let (qp, qq) = (mags(&p[n + 1..]), mags(&q[n + 1..]));
        let (ap, aq) = (ival::mag(p[0]) + lp + qp, ival::mag(q[0]) + lq + qq);
        let e = ap * o.e + aq * self.e + self.e * o.e + lp * qq + qp * lq + qp * qq;
        ITm {
            coef: c,
            e: up(e, 4 * lay.k + 20),
        }
    }

    /// The f64 model nearest to this one: midpoints, with the widths moved into the radius.
    pub fn to_f64(&self, out_coef: &mut [f64]) -> f64 {
        let mut widths = 0.0f64;
        for (o, &c) in out_coef.iter_mut().zip(&self.coef) {
            *o = ival::mid(c);
            widths += ival::wid(c);
        }
        if !out_coef.iter().all(|v| v.is_finite()) {
            return f64::INFINITY;
        }
        up(self.e + widths, self.coef.len() + 2)
    }

    /// The model of a row of f64 coefficients (exact) and radius e.
    pub fn from_f64(coef: &[f64], e: f64) -> ITm {
        ITm {
            coef: coef
                .iter()
                .map(|&v| ival::point(v).unwrap_or(ival::ENTIRE))
                .collect(),
            e,
        }
    }

    /// A model of phi(t) for a nondecreasing, piecewise-linear phi with kinks at `kinks`
    /// (given as `phi` on intervals): phi(t) lies in s t + beta, where s is the chord slope
    /// (any slope is valid) and beta is the hull of phi(p) - s p over the ends of t's range
    /// and the kinks inside it (phi - s t is piecewise linear, so its extremes are there).
    pub fn relax(&self, lay: Layout, phi: impl Fn(Ival) -> Ival, kinks: &[Ival]) -> ITm {
        let r = self.range(lay);
        let (tl, tu) = (r.inf(), r.sup());
        let (Some(pl), Some(pu)) = (ival::point(tl), ival::point(tu)) else {
            return ITm {
                coef: vec![ival::ENTIRE; lay.k],
                e: f64::INFINITY,
            };
        };
        let slope = if tu > tl {
            ival::mid((phi(pu) - phi(pl)) / (pu - pl))
        } else {
            1.0
        };
        let slope = if slope.is_finite() {
            slope.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let s = ival::point(slope).unwrap_or(ival::ONE);
        let mut beta = (phi(pl) - s * pl).convex_hull(phi(pu) - s * pu);
        for &kk in kinks {
            if kk.sup() > tl && kk.inf() < tu {
                // the kink is (possibly) inside: phi - s t at every point of its enclosure
                let p = kk.intersection(r);
                beta = beta.convex_hull(phi(p) - s * p);
            }
        }
        let mut coef: Vec<Ival> = self.coef.iter().map(|&c| s * c).collect();
        coef[0] += beta;
        ITm {
            coef,
            e: up(slope * self.e, 1),
        }
    }
}

impl ITm {
    /// Models of sin(t) and cos(t) for a model t (second-order Taylor expansion about a
    /// point c near t's constant term; proofs-notes/network_residual.md, step 5, "sin and cos of a
    /// state coordinate").
    ///
    /// Guarantee: if `self` is a model of t on the box, the results are models of sin t and
    /// cos t. Proof: with tau = t - c (a model with the constant term shifted by the exact c)
    /// and |tau| <= rho on the box, sin(c + tau) = S + C tau - S tau^2 / 2 + R and cos(c +
    /// tau) = C - S tau - C tau^2 / 2 + R', |R|, |R'| <= rho^3 / 6 (Lagrange: the third
    /// derivatives are bounded by 1); S and C enclose sin c and cos c (MPFR), tau^2 is the
    /// product model, and the remainders join the constant term. When rho > 1 (or is not
    /// finite) both models are the constant [-1, 1].
    pub fn sin_cos(&self, lay: Layout) -> (ITm, ITm) {
        let unit = ival::from_bounds(-1.0, 1.0).unwrap_or(ival::ENTIRE);
        let crude = || (ITm::constant(lay, unit), ITm::constant(lay, unit));
        let Some(c) = ival::point(ival::mid(self.coef[0])) else {
            return crude();
        };
        let mut tau = self.clone();
        tau.coef[0] = self.coef[0] - c;
        let rho = ival::mag(tau.range(lay));
        if !(rho <= 1.0) {
            return crude();
        }
        let r = ival::point(rho).unwrap_or(ival::ENTIRE);
        let six = ival::point(6.0).unwrap_or(ival::ENTIRE);
        let r3 = (r * r * r / six).sup();
        let rem = ival::from_bounds(-r3, r3).unwrap_or(ival::ENTIRE);
        let (s, co) = ival::sin_cos(c);
        let half = ival::point(0.5).unwrap_or(ival::ENTIRE);
        let tau2 = tau.mul(&tau, lay);
        let mut sin = ITm::lin_comb(co, &tau, ival::ZERO - s * half, &tau2);
        sin.coef[0] += s + rem;
        let mut cos = ITm::lin_comb(ival::ZERO - s, &tau, ival::ZERO - co * half, &tau2);
        cos.coef[0] += co + rem;
        (sin, cos)
    }

    /// A model of a function that equals, at each point of the box, the function of one of
    /// `models` (possibly a different one at each point); `None` for no models.
    ///
    /// Guarantee: if M_k is a model of g_k for every k and f(d) = g_{k(d)}(d), the result is a
    /// model of f. Proof: g_k(d) lies in P_k(d) + [-e_k, e_k], inside P_0(d) + D_k with D_k
    /// the range of the model (P_k - P_0, radius e_k) (interval subtraction contains every
    /// difference). The result keeps M_0's polynomial and radius and adds the hull of 0 and
    /// D_k to its constant term for every k >= 1; each hull contains 0, so the sum contains
    /// every single D_k.
    pub fn hull_of(lay: Layout, models: &[ITm]) -> Option<ITm> {
        let (first, rest) = models.split_first()?;
        let mut out = first.clone();
        for m in rest {
            let mut diff = ITm::lin_comb(ival::ONE, m, ival::ZERO - ival::ONE, first);
            diff.e = m.e;
            out.coef[0] += ival::hull(ival::ZERO, diff.range(lay));
        }
        Some(out)
    }
}

/// The f64 models of interval models (midpoints; widths into the radii), `groups`
/// interleaved evaluations.
pub fn to_tms(lay: Layout, models: &[ITm], groups: usize) -> Tms {
    let mut out = Tms::zeros(lay, models.len(), groups);
    for (j, t) in models.iter().enumerate() {
        out.err[j] = t.to_f64(&mut out.coef[j * lay.k..(j + 1) * lay.k]);
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn eval(lay: Layout, c: &[f64], d: &[f64]) -> f64 {
        let mut v = c[0];
        for i in 0..lay.n {
            v += c[1 + i] * d[i];
            for j in i..lay.n {
                v += c[lay.quad(i, j)] * d[i] * d[j];
            }
        }
        v
    }

    #[test]
    fn layout_indices_are_a_bijection() {
        for n in 1..7 {
            let lay = Layout::new(n);
            let mut seen = vec![false; lay.k];
            for i in 0..n {
                for j in i..n {
                    let q = lay.quad(i, j);
                    assert!(q > n && q < lay.k && !seen[q], "n {n} ({i},{j}) -> {q}");
                    seen[q] = true;
                    assert_eq!(lay.quad(j, i), q);
                }
            }
        }
    }

    /// sin of a model encloses sin at sampled points.
    #[test]
    fn sine_encloses_samples() {
        let lay = Layout::new(2);
        let mut state = 7u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..200 {
            let scale = 0.5 * (rnd() + 1.0);
            let c: Vec<f64> = (0..lay.k)
                .map(|i| if i == 0 { 20.0 * rnd() } else { scale * rnd() })
                .collect();
            let e = 0.01 * (rnd() + 1.0);
            let mut z = Tms {
                m: 1,
                groups: 1,
                coef: c.clone(),
                err: vec![e],
            };
            sine(lay, &mut z);
            for _ in 0..50 {
                let d = [rnd(), rnd()];
                for eps in [-e, 0.0, e] {
                    let t = eval(lay, &c, &d) + eps;
                    let p = eval(lay, &z.coef, &d);
                    assert!(
                        (t.sin() - p).abs() <= z.err[0] + 1e-12,
                        "{c:?} {e} {d:?}: {} vs {p} (+- {})",
                        t.sin(),
                        z.err[0]
                    );
                }
            }
        }
    }

    /// A model evaluated at a point, in intervals (radius included).
    fn eval_itm(lay: Layout, t: &ITm, d: &[f64]) -> Ival {
        let mut v = t.at_center();
        for i in 0..lay.n {
            let di = ival::point(d[i]).unwrap();
            v = t.coef[1 + i].mul_add(di, v);
            for j in i..lay.n {
                let dj = ival::point(d[j]).unwrap();
                v = t.coef[lay.quad(i, j)].mul_add(di * dj, v);
            }
        }
        v
    }

    #[test]
    fn relax_clamp_encloses() {
        let lay = Layout::new(2);
        let hi = ival::point(2.5).unwrap();
        for (c0, e) in [(2.4, 0.01), (2.45, 0.0), (2.6, 0.02), (2.0, 0.01)] {
            let t = ITm::from_f64(&[c0, 0.1, 0.05, 0.01, 0.0, 0.0], e);
            let r = t.relax(lay, |v| ival::min(v, hi), &[hi]);
            for a in -4..=4 {
                for b in -4..=4 {
                    let d = [f64::from(a) / 4.0, f64::from(b) / 4.0];
                    for eps in [-e, 0.0, e] {
                        let x = c0 + 0.1 * d[0] + 0.05 * d[1] + 0.01 * d[0] * d[0] + eps;
                        let truth = x.min(2.5);
                        let m = eval_itm(lay, &r, &d);
                        assert!(
                            m.inf() - 1e-12 <= truth && truth <= m.sup() + 1e-12,
                            "{c0} {d:?}: {truth} not in {m:?}"
                        );
                    }
                }
            }
        }
    }
}
