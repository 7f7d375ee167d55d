//! The HJB residual of a network over the continuum (proofs-notes/hjb_residual.md):
//! q(x) = |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }|, opt = min (reach) or max
//! (avoid), with opp_d over the disturbances of a game inside, bounded on boxes from
//! degree-2 Taylor models of W, of grad W (the backward pass of `gradient`), of h
//! (`residual`'s cost model) and of f(x, u, d) (`next_state::Dynamics::field`).

use super::forward::NetEval;
use super::gradient::Gradient;
use super::partition::{Bounder, BoxBound};
use super::residual::{self, BoxResidual};
use super::taylor::{self, ITm};
use crate::format::network::NetworkModel;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Mode;
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};

/// The problem's HJB operator, enclosed, and the network.
pub struct Hjb {
    grad: Gradient,
    /// for the cost model and the dynamics
    op: BoxResidual,
    lambda: Ival,
    mode: Mode,
}

impl Hjb {
    pub fn new(p: &ProblemModel, im: &IntervalModel, net: &NetworkModel) -> Hjb {
        Hjb {
            grad: Gradient::new(NetEval::new(net, p.dim)),
            op: BoxResidual::new(p, im, net),
            lambda: im.lambda,
            mode: p.mode,
        }
    }
}

impl Bounder for Hjb {
    /// Guarantee: for every x of the box xc +- r, q(x) <= upper; q(xc) >= lower; W lies in
    /// `value`. Proof: for each (control, disturbance) pair a, q_a = lambda W - h - sum_i
    /// (grad W)_i f_i(., u_a, d_a) has a model (linear combinations and `ITm::mul` of models
    /// of the same box coordinates); lambda W - opt_u opp_d (h + grad W . f) = opp_u opt_d q_a
    /// (`residual::game_of`), whose enclosures are combined the same way.
    fn bound_box(&self, xc: &[f64], r: &[f64]) -> BoxBound {
        let lay = self.grad.net.lay;
        let n = xc.len();
        let x = taylor::box_coordinates(lay, xc, r);
        let m = self.grad.models(xc, r);
        let w = m.w.clone();
        let grad: Vec<ITm> = (0..n)
            .map(|i| {
                let u = ITm::from_f64(&m.u.coef[i * lay.k..(i + 1) * lay.k], m.u.err[i]);
                ITm::lin_comb(self.grad.scale(i), &u, ival::ZERO, &u)
            })
            .collect();
        let h = self.op.cost_model(xc, r);
        let base = ITm::lin_comb(self.lambda, &w, ival::ZERO - ival::ONE, &h);
        let dynamics = &self.op.dynamics;
        let per_pair: Vec<(Ival, Ival)> = (0..dynamics.pairs())
            .map(|a| {
                let f = dynamics.field(lay, a, &x);
                let mut q = base.clone();
                for (gi, fi) in grad.iter().zip(&f) {
                    let gf = gi.mul(fi, lay);
                    q = ITm::lin_comb(ival::ONE, &q, ival::ZERO - ival::ONE, &gf);
                }
                (q.range(lay), q.at_center())
            })
            .collect();
        let (range, center) = residual::game_of(self.mode, dynamics.nd(), &per_pair);
        BoxBound {
            upper: ival::mag(range),
            lower: ival::mig(center),
            value: w.range(lay),
        }
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::needless_range_loop,
    clippy::float_arithmetic,
    clippy::float_cmp
)]
mod tests {
    use super::*;
    use crate::format::cert_v1::Activation;
    use num_traits::ToPrimitive;
    use proptest::prelude::*;

    /// W(x) and grad W(x) of a network in f64, by forward-mode differentiation.
    fn value_grad(net: &NetworkModel, x: &[f64]) -> (f64, Vec<f64>) {
        let f = |v: &num_rational::BigRational| v.to_f64().unwrap();
        let n = x.len();
        let mut z: Vec<f64> = (0..n)
            .map(|k| f(&net.input_scale[k]) * x[k] + f(&net.input_offset[k]))
            .collect();
        // dz[i][k] = d z_i / d x_k
        let mut dz: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|k| if i == k { f(&net.input_scale[k]) } else { 0.0 })
                    .collect()
            })
            .collect();
        for l in &net.layers {
            let w0 = f(&l.frequency);
            let (mut nz, mut ndz) = (vec![0.0; l.rows], vec![vec![0.0; n]; l.rows]);
            for i in 0..l.rows {
                let mut acc = l.bias[i];
                let mut dacc = vec![0.0; n];
                for j in 0..l.cols {
                    acc += l.weight[i * l.cols + j] * z[j];
                    for k in 0..n {
                        dacc[k] += l.weight[i * l.cols + j] * dz[j][k];
                    }
                }
                if l.activation == Activation::Sine {
                    nz[i] = (w0 * acc).sin();
                    let c = w0 * (w0 * acc).cos();
                    ndz[i] = dacc.iter().map(|v| c * v).collect();
                } else {
                    nz[i] = acc;
                    ndz[i] = dacc;
                }
            }
            (z, dz) = (nz, ndz);
        }
        let s = f(&net.output_scale);
        (
            s * z[0] + f(&net.output_offset),
            dz[0].iter().map(|v| s * v).collect(),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The HJB residual of Dubins (reach, travel cost) and of the discounted Air3D game
        /// (avoid: max over the evader's turn of the min over the pursuer's), both with dt
        /// 0.1, at sampled points, in f64, lies within the box bound.
        #[test]
        fn game_hjb_bounds_contain_sampled_residuals(
            seed in 0u64..1000,
            air in any::<bool>(),
            s in prop::array::uniform3(-1.0f64..1.0),
            r in prop_oneof![1e-4f64..0.01, 0.01f64..0.05],
        ) {
            let p = crate::verify::network::residual::tests::unicycle(air);
            let im = IntervalModel::new(&p);
            let (lo, hi): (Vec<f64>, Vec<f64>) =
                (0..3).map(|k| (ival::mid(im.lo[k]), ival::mid(im.hi[k]))).unzip();
            let scale: Vec<f64> = (0..3).map(|k| 2.0 / (hi[k] - lo[k])).collect();
            let offset: Vec<f64> = (0..3).map(|k| -(hi[k] + lo[k]) / (hi[k] - lo[k])).collect();
            let net = crate::verify::network::residual::tests::siren_n(seed, 3, 6, 1.0, &scale, &offset);
            let xc: Vec<f64> = (0..3).map(|k| 0.5 * (lo[k] + hi[k]) + 0.45 * s[k] * (hi[k] - lo[k])).collect();
            let rr = [r * (hi[0] - lo[0]), r * (hi[1] - lo[1]), r];
            let b = Hjb::new(&p, &im, &net).bound_box(&xc, &rr);
            prop_assert!(b.upper.is_finite());
            let lambda = ival::mid(im.lambda);
            let rad = ival::mid(im.radius);
            let (ve, vp) = if air { (5.0, 5.0) } else { (1.0, 0.0) };
            for i in 0..5 {
                for j in 0..5 {
                    for k in 0..5 {
                        let d = [f64::from(i) / 2.0 - 1.0, f64::from(j) / 2.0 - 1.0, f64::from(k) / 2.0 - 1.0];
                        let x: Vec<f64> = (0..3).map(|q| xc[q] + rr[q] * d[q]).collect();
                        let (w, g) = value_grad(&net, &x);
                        let h = ((x[0] * x[0] + x[1] * x[1]).sqrt() - rad).min(0.0);
                        let ham = |u: f64, dd: f64| {
                            let f = if air {
                                [-ve + vp * x[2].cos() + u * x[1], vp * x[2].sin() - u * x[0], dd - u]
                            } else {
                                [ve * x[2].cos(), ve * x[2].sin(), u]
                            };
                            h + g[0] * f[0] + g[1] * f[1] + g[2] * f[2]
                        };
                        let opt = if air {
                            // avoid: max over u of min over d
                            [-1.0, 1.0].iter().map(|&u| ham(u, -1.0).min(ham(u, 1.0))).fold(f64::NEG_INFINITY, f64::max)
                        } else {
                            [-1.0, 0.0, 1.0].iter().map(|&u| ham(u, 0.0)).fold(f64::INFINITY, f64::min)
                        };
                        let res = (lambda * w - opt).abs();
                        let tol = 1e-9 * (1.0 + res + g.iter().map(|v| v.abs()).sum::<f64>() * 20.0);
                        prop_assert!(res <= b.upper + tol, "HJB residual {res} > {} at {x:?}", b.upper);
                    }
                }
            }
        }
    }
}
