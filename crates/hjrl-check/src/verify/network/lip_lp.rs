//! The LipLP relaxation of a network's backward pass over a box (Jordan & Dimakis 2020;
//! proofs-notes/lipschitz.md, bound 4.): its LPs, and the bound on sup ||grad W||_1 from one
//! dual vector per LP, made rigorous by [`crate::verify::lp::safe_upper_bound`] whatever the
//! vectors are (Clarabel proposes them in the prover; a Lipschitz hint carries them).

// The only f64 operations here are negations (exact); bounds are interval operations.
#![allow(clippy::float_arithmetic)]

use super::gradient::{pt, range, Backward, Gradient};
use super::taylor::Tms;
use crate::verify::ival::{self, Ival};
use crate::verify::lp::{safe_upper_bound, Lp, Row};

impl Gradient {
    /// The natural interval backward pass intersected with the models' ranges: the LP's
    /// variable boxes (both enclose every point's values, so their intersection does).
    pub fn lp_boxes(&self, xc: &[f64], r: &[f64]) -> Backward {
        let lay = self.net.lay;
        let m = self.models(xc, r);
        let mut b = self.backward(xc, r);
        let meet = |v: &mut Vec<Ival>, z: &Tms| {
            for (j, x) in v.iter_mut().enumerate().take(z.m) {
                *x = x.intersection(range(lay, z, j));
            }
        };
        for k in 0..b.t.len() {
            meet(&mut b.t[k], &m.t[k]);
            if let Some(dk) = &m.d[k] {
                meet(&mut b.d[k], dk);
            }
            meet(&mut b.delta[k], &m.delta[k]);
        }
        meet(&mut b.u, &m.u);
        b
    }

    /// How many LPs bound ||grad W||_1 on a box: one per sign pattern up to 3 dimensions
    /// (2^n), else two per axis (max u_i and max -u_i).
    pub fn lp_count(&self) -> usize {
        let n = self.dim();
        if n <= 3 {
            1 << n
        } else {
            2 * n
        }
    }

    /// Rows of every LP of [`Gradient::lp_programs`] (the network's shape alone fixes it:
    /// one equality per neuron of the backward pass's transposed products, four McCormick
    /// rows per neuron).
    pub fn lp_rows(&self) -> usize {
        let layers = &self.net.layers;
        let eq: usize = layers.iter().map(|l| l.cols).sum();
        let mc: usize = layers.iter().map(|l| 4 * l.rows).sum();
        eq + mc
    }

    /// Sets the objective of LP `k` of [`Gradient::lp_programs`] in `lp` (a relaxation).
    /// With s_i >= sigma_i the upper ends: up to 3 dimensions, LP k is sign pattern k with
    /// objective sum_i p_i s_i u_i; above, LP 2i is max u_i and LP 2i + 1 is max -u_i.
    fn set_objective(&self, lp: &mut Lp, k: usize) {
        let n = self.dim();
        let u0 = lp.c.len() - n;
        lp.c.iter_mut().for_each(|c| *c = 0.0);
        if n <= 3 {
            for i in 0..n {
                let s = self.sigma[i].sup();
                lp.c[u0 + i] = if (k >> i) & 1 == 1 { -s } else { s };
            }
        } else if let Some(c) = lp.c.get_mut(u0 + k / 2) {
            *c = if k % 2 == 0 { 1.0 } else { -1.0 };
        }
    }

    /// The LPs whose maxima bound ||grad W||_1 over the box of `b` (their dual vectors, in
    /// this order, are what a Lipschitz hint carries per LP leaf; `set_objective`).
    pub fn lp_programs(&self, b: &Backward) -> Vec<Lp> {
        let base = self.relaxation(b);
        (0..self.lp_count())
            .map(|k| {
                let mut lp = base.clone();
                self.set_objective(&mut lp, k);
                lp
            })
            .collect()
    }

    /// The LP bound on sup over the box of ||grad W||_1 from `duals`, one dual vector per LP
    /// of [`Gradient::lp_programs`] concatenated (+inf when the length is not
    /// `lp_count() * lp_rows()`).
    ///
    /// Guarantee: every x of the box gives a feasible point of each LP (the enclosures of
    /// `b` are its variable bounds, the linear backward steps its equality rows, McCormick's
    /// envelopes of delta = t d its inequalities), and ||grad W(x)||_1 <= the max over the
    /// sign patterns of the objectives at that point (up to 3 dimensions), or
    /// <= sum_i sigma_i max(max u_i, max -u_i) (above); each maximum is bounded by
    /// `safe_upper_bound` whatever the dual vector.
    pub fn lp_bound_with(&self, b: &Backward, duals: &[f64]) -> f64 {
        let n = self.dim();
        let rows = self.lp_rows();
        let count = self.lp_count();
        if rows == 0 || duals.len() != count * rows {
            return f64::INFINITY;
        }
        // one relaxation, its objective set in turn (no copy per LP)
        let mut lp = self.relaxation(b);
        let maxima: Vec<Ival> = duals
            .chunks_exact(rows)
            .enumerate()
            .map(|(k, y)| {
                self.set_objective(&mut lp, k);
                pt(safe_upper_bound(&lp, y))
            })
            .collect();
        let total = if n <= 3 {
            maxima.iter().fold(ival::ZERO, |m, &v| ival::max(m, v))
        } else {
            (0..n).fold(ival::ZERO, |t, i| {
                let m = ival::max(ival::max(maxima[2 * i], maxima[2 * i + 1]), ival::ZERO);
                t + self.sigma[i] * m
            })
        };
        let s = total.sup();
        if s.is_nan() {
            f64::INFINITY
        } else {
            s
        }
    }

    /// The LipLP relaxation's constraints (objective zero); variables per layer t, d, delta,
    /// then u.
    pub fn relaxation(&self, b: &Backward) -> Lp {
        let layers = &self.net.layers;
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        let mut push = |v: &[Ival]| -> usize {
            let at = lo.len();
            for x in v {
                lo.push(x.inf());
                hi.push(x.sup());
            }
            at
        };
        let mut offs = Vec::with_capacity(layers.len());
        for k in 0..layers.len() {
            let t = push(&b.t[k]);
            let d = push(&b.d[k]);
            let e = push(&b.delta[k]);
            offs.push((t, d, e));
        }
        let u0 = push(&b.u);
        let mut rows = Vec::new();
        for k in 0..layers.len() {
            let (t0, d0, e0) = offs[k];
            if k + 1 < layers.len() {
                // t_k[j] - sum_i W_{k+1}[i][j] delta_{k+1}[i] = 0
                let l = &layers[k + 1];
                let e1 = offs[k + 1].2;
                for j in 0..l.cols {
                    let mut coef = vec![(t0 + j, 1.0)];
                    coef.extend((0..l.rows).map(|i| (e1 + i, -l.weight[i * l.cols + j])));
                    rows.push(Row {
                        coef,
                        rhs: 0.0,
                        eq: true,
                    });
                }
            }
            for j in 0..b.delta[k].len() {
                rows.extend(mccormick(t0 + j, d0 + j, e0 + j, b.t[k][j], b.d[k][j]));
            }
        }
        if let Some(l) = layers.first() {
            for i in 0..l.cols {
                let mut coef = vec![(u0 + i, 1.0)];
                coef.extend((0..l.rows).map(|j| (offs[0].2 + j, -l.weight[j * l.cols + i])));
                rows.push(Row {
                    coef,
                    rhs: 0.0,
                    eq: true,
                });
            }
        }
        Lp {
            c: vec![0.0; lo.len()],
            rows,
            lo,
            hi,
        }
    }
}

/// McCormick's envelopes of e = t d over t in [tl, tu], d in [dl, du] as four rows
/// `... <= rhs`, each rhs rounded up (so each row holds for every (t, d) of the box).
fn mccormick(t: usize, d: usize, e: usize, ti: Ival, di: Ival) -> [Row; 4] {
    let (tl, tu, dl, du) = (ti.inf(), ti.sup(), di.inf(), di.sup());
    let up = |a: f64, b: f64| (pt(a) * pt(b)).sup();
    let row = |se: f64, ct: f64, cd: f64, rhs: f64| Row {
        coef: vec![(e, se), (t, ct), (d, cd)],
        rhs,
        eq: false,
    };
    [
        // (t - tl)(d - dl) >= 0:  -e + dl t + tl d <= tl dl
        row(-1.0, dl, tl, up(tl, dl)),
        // (tu - t)(du - d) >= 0:  -e + du t + tu d <= tu du
        row(-1.0, du, tu, up(tu, du)),
        // (tu - t)(d - dl) >= 0:  e - dl t - tu d <= -tu dl
        row(1.0, -dl, -tu, up(-tu, dl)),
        // (t - tl)(du - d) >= 0:  e - du t - tl d <= -tl du
        row(1.0, -du, -tl, up(-tl, du)),
    ]
}
