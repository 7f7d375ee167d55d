//! Bounds on the gradient of a network over a box (proofs-notes/lipschitz.md): the naive
//! product of layer norms, the interval Jacobian (the backward pass in intervals) and the
//! Taylor-model Jacobian; the LipLP relaxation of the backward pass is [`super::lip_lp`].
//!
//! Notation. The network is z_0 = s_in * x + o_in, a_l = W_l z_{l-1} + b_l,
//! z_l = act_l(f_l a_l), W(x) = s_out z_L + o_out. With d_l = f_l act_l'(f_l a_l)
//! (f_l cos(f_l a_l) for a sine layer, 1 for identity), the backward signals are
//! delta_{L-1} = d_{L-1} (the one output neuron; layers counted from 0 here),
//! t_l = W_{l+1}^T delta_{l+1}, delta_l = t_l * d_l, u = W_0^T delta_0, and
//! grad W(x) = s_out * s_in * u (entrywise). The Lipschitz constant of W for the inf-norm on
//! states is sup ||grad W||_1 = sup sum_i sigma_i |u_i| with sigma_i = |s_out s_in_i|.

// The only f64 operations here are negations (exact); bounds are interval operations.
#![allow(clippy::float_arithmetic)]

use super::forward::NetEval;
use super::partition::{Bounder, BoxBound};
use super::taylor::{self, ITm, Tms};
use crate::verify::ival::{self, Ival};

/// The backward pass over one box in degree-2 Taylor models (of the box coordinates).
#[derive(Clone, Debug)]
pub struct Models {
    /// per layer: models of d_l (`None` for an identity layer: d = 1)
    pub d: Vec<Option<Tms>>,
    pub t: Vec<Tms>,
    pub delta: Vec<Tms>,
    /// models of u_i
    pub u: Tms,
    /// the model of W over the box
    pub w: ITm,
    /// an enclosure of W over the box
    pub value: Ival,
}

/// The backward pass over one box, in intervals: every enclosure holds for every point of
/// the box.
#[derive(Clone, Debug)]
pub struct Backward {
    /// per layer, per neuron: d_l
    pub d: Vec<Vec<Ival>>,
    /// per layer: t_l (the top layer's is [1])
    pub t: Vec<Vec<Ival>>,
    /// per layer: delta_l = t_l * d_l
    pub delta: Vec<Vec<Ival>>,
    /// u = W_0^T delta_0
    pub u: Vec<Ival>,
    /// an enclosure of W over the box
    pub value: Ival,
}

/// The network's gradient, bounded over boxes.
pub struct Gradient {
    pub net: NetEval,
    /// sigma_i = |s_out s_in_i|, enclosed
    pub(super) sigma: Vec<Ival>,
    /// W_l^T per layer (cols x rows, row-major)
    wt: Vec<Vec<f64>>,
}

impl Gradient {
    pub fn new(net: NetEval) -> Gradient {
        let sigma = net
            .in_scale
            .iter()
            .map(|&s| ival::abs(net.out_scale * s))
            .collect();
        let wt = net
            .layers
            .iter()
            .map(|l| {
                let mut t = vec![0.0; l.weight.len()];
                for i in 0..l.rows {
                    for j in 0..l.cols {
                        t[j * l.rows + i] = l.weight[i * l.cols + j];
                    }
                }
                t
            })
            .collect();
        Gradient { net, sigma, wt }
    }

    /// The backward pass over the box xc +- r in Taylor models.
    ///
    /// Guarantee: each model is a model (taylor.rs) of its quantity as a function of the
    /// box coordinates: d_l = f_l cos(arg) is sin(arg + pi/2) scaled by f_l, the transposed
    /// products are `taylor::affine` with W_l^T, the products t d are `taylor::mul`.
    pub fn models(&self, xc: &[f64], r: &[f64]) -> Models {
        let lay = self.net.lay;
        let x = taylor::box_coordinates(lay, xc, r);
        let (out, args) = self.net.eval_with_arguments(&x);
        let layers = &self.net.layers;
        let d: Vec<Option<Tms>> = layers
            .iter()
            .zip(args)
            .map(|(l, mut z)| {
                l.sine.then(|| {
                    taylor::shift(lay, &mut z, ival::FRAC_PI_2);
                    taylor::sine(lay, &mut z);
                    taylor::scale(lay, &mut z, l.freq.0, l.freq.1);
                    z
                })
            })
            .collect();
        let top = layers.len().saturating_sub(1);
        let mut t = vec![Tms::zeros(lay, 0, 1); layers.len()];
        let mut delta = vec![Tms::zeros(lay, 0, 1); layers.len()];
        for k in (0..layers.len()).rev() {
            t[k] = if k == top {
                let mut one = Tms::zeros(lay, layers[k].rows, 1);
                for j in 0..one.m {
                    one.coef[j * lay.k] = 1.0;
                }
                one
            } else {
                let l = &layers[k + 1];
                taylor::affine(lay, &self.wt[k + 1], &[], l.cols, l.rows, &delta[k + 1])
            };
            delta[k] = match &d[k] {
                Some(dk) => taylor::mul(lay, &t[k], dk),
                None => t[k].clone(),
            };
        }
        let u = match layers.first() {
            Some(l) => taylor::affine(lay, &self.wt[0], &[], l.cols, l.rows, &delta[0]),
            None => Tms::zeros(lay, 0, 1),
        };
        Models {
            d,
            t,
            delta,
            u,
            value: out.range(lay),
            w: out,
        }
    }

    /// An enclosure of ||grad W||_1 over the box from its models.
    pub fn model_norm(&self, m: &Models) -> Ival {
        let lay = self.net.lay;
        if m.u.m != self.dim() {
            return ival::ENTIRE;
        }
        (0..m.u.m).fold(ival::ZERO, |s, i| {
            s + self.sigma[i] * ival::abs(range(lay, &m.u, i))
        })
    }

    /// s_out s_in_i, enclosed: (grad W)_i = this times u_i.
    pub fn scale(&self, i: usize) -> Ival {
        self.net.out_scale * self.net.in_scale.get(i).copied().unwrap_or(ival::ENTIRE)
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.sigma.len()
    }

    /// The backward pass over the box xc +- r.
    ///
    /// Guarantee: for every x in the box, each d, t, delta, u of x lies in its enclosure
    /// (the activation arguments are enclosed by the Taylor models of the forward pass,
    /// cos by inari, and the backward products and sums in interval arithmetic).
    pub fn backward(&self, xc: &[f64], r: &[f64]) -> Backward {
        let lay = self.net.lay;
        let x = taylor::box_coordinates(lay, xc, r);
        let (out, args) = self.net.eval_with_arguments(&x);
        let layers = &self.net.layers;
        let d: Vec<Vec<Ival>> = layers
            .iter()
            .zip(&args)
            .map(|(l, z)| {
                (0..z.m)
                    .map(|j| range(lay, z, j))
                    .map(|v| {
                        if l.sine {
                            l.freq_ival * ival::sin_cos(v).1
                        } else {
                            ival::ONE
                        }
                    })
                    .collect()
            })
            .collect();
        let top = layers.len().saturating_sub(1);
        let mut t = vec![Vec::new(); layers.len()];
        let mut delta = vec![Vec::new(); layers.len()];
        for k in (0..layers.len()).rev() {
            t[k] = if k == top {
                vec![ival::ONE; layers[k].rows]
            } else {
                transpose_times(
                    &layers[k + 1].weight,
                    layers[k + 1].rows,
                    layers[k + 1].cols,
                    &delta[k + 1],
                )
            };
            delta[k] = t[k].iter().zip(&d[k]).map(|(&a, &b)| a * b).collect();
        }
        let u = match layers.first() {
            Some(l) => transpose_times(&l.weight, l.rows, l.cols, &delta[0]),
            None => vec![ival::ENTIRE; self.dim()],
        };
        Backward {
            d,
            t,
            delta,
            u,
            value: out.range(lay),
        }
    }

    /// An enclosure of grad W (per coordinate) from a backward pass.
    pub fn grad(&self, b: &Backward) -> Vec<Ival> {
        b.u.iter()
            .zip(&self.net.in_scale)
            .map(|(&u, &s)| self.net.out_scale * s * u)
            .collect()
    }

    /// An enclosure of ||grad W||_1 from a backward pass (its sup bounds the box, its inf
    /// bounds the norm below when the box is a point).
    pub fn norm(&self, b: &Backward) -> Ival {
        b.u.iter()
            .zip(&self.sigma)
            .fold(ival::ZERO, |s, (&u, &g)| s + g * ival::abs(u))
    }

    /// The naive bound: |s_out| prod_l (f_l ||W_l||_inf) max_i |s_in_i|, valid on all of
    /// R^n (|act'| <= 1, submultiplicativity of the induced inf-norm).
    pub fn naive(&self) -> f64 {
        let mut p = ival::abs(self.net.out_scale);
        for l in &self.net.layers {
            let norm = (0..l.rows)
                .map(|i| {
                    l.weight[i * l.cols..(i + 1) * l.cols]
                        .iter()
                        .fold(ival::ZERO, |s, &w| s + ival::abs(pt(w)))
                })
                .fold(ival::ZERO, ival::max);
            let f = if l.sine {
                ival::abs(l.freq_ival)
            } else {
                ival::ONE
            };
            p = p * f * norm;
        }
        let s = self
            .net
            .in_scale
            .iter()
            .fold(ival::ZERO, |m, &s| ival::max(m, ival::abs(s)));
        (p * s).sup()
    }
}

/// The range over the box of model j of `z`.
pub(super) fn range(lay: taylor::Layout, z: &Tms, j: usize) -> Ival {
    ITm::from_f64(&z.coef[j * lay.k..(j + 1) * lay.k], z.err[j]).range(lay)
}

/// The f64 as a point interval (ENTIRE for a non-finite value).
pub(super) fn pt(v: f64) -> Ival {
    ival::point(v).unwrap_or(ival::ENTIRE)
}

/// W^T v for W row-major (rows x cols), in intervals.
fn transpose_times(w: &[f64], rows: usize, cols: usize, v: &[Ival]) -> Vec<Ival> {
    let mut out = vec![ival::ZERO; cols];
    for (i, &vi) in v.iter().enumerate().take(rows) {
        for (o, &wij) in out.iter_mut().zip(&w[i * cols..(i + 1) * cols]) {
            *o = pt(wij).mul_add(vi, *o);
        }
    }
    out
}

impl Bounder for Gradient {
    /// q = ||grad W||_1: the Taylor-model Jacobian's bound over the box, the lower end of
    /// its enclosure at the center.
    fn bound_box(&self, xc: &[f64], r: &[f64]) -> BoxBound {
        let m = self.models(xc, r);
        let zero = vec![0.0; r.len()];
        let c = self.models(xc, &zero);
        BoxBound {
            upper: self.model_norm(&m).sup(),
            lower: ival::mig(self.model_norm(&c)),
            value: m.value,
        }
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::float_arithmetic,
    clippy::cast_possible_truncation,
    clippy::needless_range_loop
)]
mod tests {
    use super::*;
    use crate::format::cert_v1::Activation;
    use crate::format::network::NetworkModel;
    use crate::verify::network::residual::tests::siren;
    use proptest::prelude::*;

    /// ||grad W(x)||_1 in plain f64 (forward pass, then the chain rule), for the fixture's
    /// SIRENs (input scale 0.4, output scale 1, frequency 30).
    fn grad_norm_f64(net: &NetworkModel, x: [f64; 2]) -> f64 {
        let (_, g) = value_grad_f64(net, x);
        g[0].abs() + g[1].abs()
    }

    /// (W(x), grad W(x)) in plain f64.
    fn value_grad_f64(net: &NetworkModel, x: [f64; 2]) -> (f64, [f64; 2]) {
        let mut z = vec![0.4 * x[0], 0.4 * x[1]];
        let mut ds = Vec::new();
        for l in &net.layers {
            let mut o = vec![0.0; l.rows];
            let mut d = vec![1.0; l.rows];
            for i in 0..l.rows {
                let acc: f64 = l.bias[i]
                    + (0..l.cols)
                        .map(|j| l.weight[i * l.cols + j] * z[j])
                        .sum::<f64>();
                if l.activation == Activation::Sine {
                    o[i] = (30.0 * acc).sin();
                    d[i] = 30.0 * (30.0 * acc).cos();
                } else {
                    o[i] = acc;
                }
            }
            ds.push(d);
            z = o;
        }
        let mut delta = ds.last().unwrap().clone();
        for k in (0..net.layers.len()).rev() {
            let l = &net.layers[k];
            let mut t = vec![0.0; l.cols];
            for i in 0..l.rows {
                for j in 0..l.cols {
                    t[j] += l.weight[i * l.cols + j] * delta[i];
                }
            }
            if k == 0 {
                return (z[0], [0.4 * t[0], 0.4 * t[1]]);
            }
            delta = t.iter().zip(&ds[k - 1]).map(|(a, b)| a * b).collect();
        }
        (f64::NAN, [f64::NAN; 2])
    }

    fn gradient(net: &NetworkModel) -> Gradient {
        Gradient::new(NetEval::new(net, 2))
    }

    impl Gradient {
        /// The LP bound with Clarabel's dual vectors (the untrusted solver, a dev-dependency).
        fn lp_bound(&self, b: &Backward) -> f64 {
            let lps = self.lp_programs(b);
            let rows = self.lp_rows();
            assert!(lps.iter().all(|lp| lp.rows.len() == rows));
            let duals: Vec<f64> = lps
                .iter()
                .flat_map(|lp| {
                    hjrl_lp::solve_max(&lp.c, &lp.row_refs(), &lp.lo, &lp.hi)
                        .map_or(vec![0.0; rows], |s| s.1)
                })
                .collect();
            self.lp_bound_with(b, &duals)
        }
    }

    /// A 2-3-3-1 SIREN: on a box and on the whole ROI, the LP bound is >= the largest
    /// gradient norm over a 201 x 201 grid of the box, and LP <= interval <= naive.
    #[test]
    fn tiny_network_lp_bound_dominates_exhaustive_grid() {
        let net = siren(3, 3, 1.0);
        let g = gradient(&net);
        for (xc, r) in [
            ([0.3, -0.2], [0.05, 0.05]),
            ([0.0, 0.0], [2.5, 2.5]),
            ([-1.0, 2.0], [0.3, 0.4]),
        ] {
            let b = g.backward(&xc, &r);
            let interval = g.norm(&b).sup();
            let lp = g.lp_bound(&b);
            let mut sampled = 0.0f64;
            for i in 0..=200 {
                for j in 0..=200 {
                    let x = [
                        xc[0] - r[0] + 2.0 * r[0] * i as f64 / 200.0,
                        xc[1] - r[1] + 2.0 * r[1] * j as f64 / 200.0,
                    ];
                    sampled = sampled.max(grad_norm_f64(&net, x));
                }
            }
            assert!(
                sampled * (1.0 - 1e-12) <= lp,
                "{xc:?}: sampled {sampled} > lp {lp}"
            );
            assert!(
                lp <= interval * (1.0 + 1e-9),
                "{xc:?}: lp {lp} > interval {interval}"
            );
            assert!(interval <= g.naive(), "{xc:?}: interval {interval} > naive");
        }
    }

    /// Every LP has `lp_rows` rows, and a dual vector of the wrong length gives +inf.
    #[test]
    fn lp_rows_and_dual_lengths() {
        let net = siren(5, 4, 1.0);
        let g = gradient(&net);
        let b = g.backward(&[0.4, 0.1], &[0.4, 0.4]);
        let lps = g.lp_programs(&b);
        assert_eq!(lps.len(), g.lp_count());
        assert!(lps.iter().all(|lp| lp.rows.len() == g.lp_rows()));
        let zeros = vec![0.0; g.lp_count() * g.lp_rows()];
        assert!(g.lp_bound_with(&b, &zeros).is_finite());
        assert!(g.lp_bound_with(&b, &zeros[1..]).is_infinite());
    }

    /// The LP is a relaxation: on a box where the interval Jacobian is loose, it is tighter.
    #[test]
    fn lp_tightens_the_interval_jacobian() {
        let net = siren(5, 8, 1.0);
        let g = gradient(&net);
        let b = g.backward(&[0.4, 0.1], &[0.4, 0.4]);
        let (interval, lp) = (g.norm(&b).sup(), g.lp_bound(&b));
        assert!(lp < 0.95 * interval, "lp {lp} vs interval {interval}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Random small SIRENs and boxes: the interval and LP bounds are >= the gradient norm
        /// at 49 points of the box; the enclosure at the center is below the sampled value
        /// there.
        #[test]
        fn bounds_dominate_sampled_gradient_norms(
            seed in 0u64..1000,
            h in 2usize..7,
            gain in prop_oneof![Just(1.0f64), Just(30.0f64)],
            cx in -2.5f64..2.5, cy in -2.5f64..2.5,
            rx in 0.001f64..1.0, ry in 0.001f64..1.0,
        ) {
            let net = siren(seed, h, gain);
            let g = gradient(&net);
            let (xc, r) = ([cx, cy], [rx, ry]);
            let b = g.backward(&xc, &r);
            let interval = g.norm(&b).sup();
            let lp = g.lp_bound(&b);
            let bb = Bounder::bound_box(&g, &xc, &r);
            for i in 0..7 {
                for j in 0..7 {
                    let x = [cx - rx + 2.0 * rx * i as f64 / 6.0, cy - ry + 2.0 * ry * j as f64 / 6.0];
                    let s = grad_norm_f64(&net, x) * (1.0 - 1e-12);
                    prop_assert!(s <= interval, "sampled {} > interval {}", s, interval);
                    prop_assert!(s <= lp, "sampled {} > lp {}", s, lp);
                    prop_assert!(s <= bb.upper, "sampled {} > Taylor-model bound {}", s, bb.upper);
                }
            }
            let c = grad_norm_f64(&net, xc);
            prop_assert!(bb.lower <= c * (1.0 + 1e-9) + 1e-12, "lower {} > sampled {}", bb.lower, c);
            // the HJB box bound of the Stage II problem (reach: min over u = +-1 of
            // h + grad W . (x1, u), lambda = 1, h = min(0, |x| - 0.5))
            let p = crate::verify::network::residual::tests::stage2("reach");
            let im = crate::verify::interval_model::IntervalModel::new(&p);
            let hjb = crate::verify::network::hjb::Hjb::new(&p, &im, &net).bound_box(&xc, &r);
            for i in 0..5 {
                for j in 0..5 {
                    let x = [cx - rx + 2.0 * rx * i as f64 / 4.0, cy - ry + 2.0 * ry * j as f64 / 4.0];
                    let (w, gr) = value_grad_f64(&net, x);
                    let h = ((x[0] * x[0] + x[1] * x[1]).sqrt() - 0.5).min(0.0);
                    let best = [-1.0, 1.0]
                        .iter()
                        .map(|u| h + gr[0] * x[1] + gr[1] * u)
                        .fold(f64::INFINITY, f64::min);
                    let res = (w - best).abs();
                    let tol = 1e-9 * (1.0 + res + gr[0].abs() + gr[1].abs());
                    prop_assert!(res <= hjb.upper + tol, "HJB residual {} > {} at {:?}", res, hjb.upper, x);
                    prop_assert!(hjb.value.inf() - tol <= w && w <= hjb.value.sup() + tol);
                }
            }
        }
    }
}
