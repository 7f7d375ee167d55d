//! The Bellman residual of a network over the continuum: a proved bound on
//! sup_{x in ROI} |W(x) - (T W)(x)|, with T the problem's operator with next states clamped
//! to the ROI (proofs-notes/network_residual.md), by branch and bound over boxes.
//!
//! Floating-point arithmetic in this file only steers the search (which box to split next,
//! when to stop); every bound comes from `taylor` and the interval operations.

// `!(a <= b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::float_arithmetic, clippy::neg_cmp_op_on_partial_ord)]

use super::forward::NetEval;
use super::next_state::Dynamics;
use super::partition::{Bounder, BoxBound};
use super::taylor::{ITm, Layout};
use crate::format::network::NetworkModel;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::{CostKind, Mode};
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};

/// The operator of the problem, enclosed, and the network.
pub struct BoxResidual {
    pub n: usize,
    pub net: NetEval,
    /// the next states of every (control, disturbance) pair
    pub(super) dynamics: Dynamics,
    gamma: Ival,
    w: Ival,
    alpha: Ival,
    radius: Ival,
    coords: Vec<usize>,
    cost: CostKind,
    mode: Mode,
    /// for the Lipschitz fallback ([`BoxResidual::lipschitz_bound`])
    grad: super::gradient::Gradient,
}

impl BoxResidual {
    pub fn new(p: &ProblemModel, im: &IntervalModel, net: &NetworkModel) -> BoxResidual {
        let n = p.dim;
        BoxResidual {
            n,
            net: NetEval::new(net, n),
            dynamics: Dynamics::new(p, im),
            gamma: im.gamma,
            w: im.w,
            alpha: im.alpha,
            radius: im.radius,
            coords: p.cost.coords.clone(),
            cost: p.cost.kind,
            mode: p.mode,
            grad: super::gradient::Gradient::new(NetEval::new(net, n)),
        }
    }

    fn lay(&self) -> Layout {
        self.net.lay
    }

    /// A model of the running cost h over the box.
    pub(super) fn cost_model(&self, xc: &[f64], r: &[f64]) -> ITm {
        let lay = self.lay();
        // ||x_D|| over the box: first-order Taylor about the center with the convexity
        // remainder [0, |r_D|^2 / (2 m)], m = min ||x_D|| on the box (> 0)
        let mut c_sq = ival::ZERO;
        let mut min_sq = ival::ZERO;
        let mut max_sq = ival::ZERO;
        let mut r_sq = ival::ZERO;
        for &k in &self.coords {
            let c = ival::point(xc[k]).unwrap_or(ival::ENTIRE);
            let rk = ival::point(r[k]).unwrap_or(ival::ENTIRE);
            let span = (c - rk).convex_hull(c + rk);
            c_sq += ival::sqr(c);
            min_sq += ival::sqr(ival::point(ival::mig(span)).unwrap_or(ival::ZERO));
            max_sq += ival::sqr(span);
            r_sq += ival::sqr(rk);
        }
        let m = ival::sqrt(min_sq);
        let norm = if m.inf() > 0.0 {
            let cn = ival::sqrt(c_sq);
            let mut t = ITm::constant(lay, cn);
            for &k in &self.coords {
                let c = ival::point(xc[k]).unwrap_or(ival::ENTIRE);
                let rk = ival::point(r[k]).unwrap_or(ival::ENTIRE);
                t.coef[1 + k] = c / cn * rk;
            }
            let two = ival::point(2.0).unwrap_or(ival::ENTIRE);
            let rem = r_sq / (two * ival::point(m.inf()).unwrap_or(ival::ZERO));
            t.coef[0] += ival::hull(ival::ZERO, rem);
            t
        } else {
            ITm::constant(lay, ival::sqrt(max_sq).convex_hull(ival::ZERO))
        };
        let mut t = ITm::lin_comb(ival::ONE, &norm, ival::ZERO, &norm);
        t.coef[0] -= self.radius;
        match self.cost {
            CostKind::Reach => t,
            CostKind::Travel => {
                let range = t.range(lay);
                let clipped = if ival::certainly_le(range, ival::ZERO) {
                    t
                } else if ival::certainly_le(ival::ZERO, range) {
                    ITm::constant(lay, ival::ZERO)
                } else {
                    t.relax(lay, |v| ival::min(v, ival::ZERO), &[ival::ZERO])
                };
                ITm::lin_comb(self.alpha, &clipped, ival::ZERO, &clipped)
            }
        }
    }

    /// Bounds W - T W over the box with center `xc` and half widths `r`.
    ///
    /// Guarantee: for every x with |x_i - xc_i| <= r_i, |W(x) - (T W)(x)| <= upper, and
    /// |W(xc) - (T W)(xc)| >= lower; W(x) lies in `value`. Proof: R_a = W - w h - gamma
    /// W(y_a) has a model for each (control, disturbance) pair a (the models of W(x), h and
    /// of W at the next state's variants over the same box coordinates, the variants joined
    /// by `ITm::hull_of`); W - T W = W - opt_u opp_d (w h + gamma W(y_a)) = opp_u opt_d R_a
    /// ([`game_of`]), and the min and max of enclosures enclose it.
    pub fn bound_box(&self, xc: &[f64], r: &[f64]) -> BoxBound {
        let lay = self.lay();
        let x = super::taylor::box_coordinates(lay, xc, r);
        let nexts: Vec<_> = (0..self.dynamics.pairs())
            .map(|a| self.dynamics.next(lay, a, &x))
            .collect();
        let mut inputs = vec![x.clone()];
        for nx in &nexts {
            inputs.extend(nx.variants.iter().cloned());
        }
        let ws = self.net.eval_many(&inputs);
        let entire = ITm::constant(lay, ival::ENTIRE);
        let wx = ws.first().cloned().unwrap_or_else(|| entire.clone());
        let h = self.cost_model(xc, r);
        let base = ITm::lin_comb(ival::ONE, &wx, ival::ZERO - self.w, &h);
        let mut at = 1;
        let per_pair: Vec<(Ival, Ival)> = nexts
            .iter()
            .map(|nx| {
                let k = nx.variants.len();
                let wy = ws
                    .get(at..at + k)
                    .and_then(|v| ITm::hull_of(lay, v))
                    .unwrap_or_else(|| entire.clone());
                at += k;
                let ra = ITm::lin_comb(ival::ONE, &base, ival::ZERO - self.gamma, &wy);
                (ra.range(lay), ra.at_center())
            })
            .collect();
        let (range, center) = game_of(self.mode, self.dynamics.nd(), &per_pair);
        BoxBound {
            upper: ival::mag(range),
            lower: ival::mig(center),
            value: wx.range(lay),
        }
    }
}

/// opp_u opt_d of enclosures per pair a = u * nd + d, for a quantity Q - G_a whose operator
/// takes opt_u opp_d G_a (reach: opt = min, opp = max; avoid the reverse), as (range, value
/// at the center) pairs. Q - min_u max_d G = max_u min_d (Q - G) (and the reverse), and the
/// min and max of enclosures enclose the min and max of the reals in them. ENTIRE for no
/// pairs.
pub(super) fn game_of(mode: Mode, nd: usize, per_pair: &[(Ival, Ival)]) -> (Ival, Ival) {
    type Pick = fn(Ival, Ival) -> Ival;
    let (outer, inner): (Pick, Pick) = match mode {
        Mode::Reach => (ival::max, ival::min),
        Mode::Avoid => (ival::min, ival::max),
    };
    let fold = |f: Pick, it: &mut dyn Iterator<Item = (Ival, Ival)>| {
        let first = it.next()?;
        Some(it.fold(first, |(a, b), (c, d)| (f(a, c), f(b, d))))
    };
    let mut per_u = per_pair
        .chunks(nd.max(1))
        .filter_map(|ch| fold(inner, &mut ch.iter().copied()));
    fold(outer, &mut per_u).unwrap_or((ival::ENTIRE, ival::ENTIRE))
}

impl BoxResidual {
    /// A second bound on the residual over the box xc +- r from local Lipschitz constants
    /// (proofs-notes/network_residual.md, "Lipschitz fallback").
    ///
    /// Guarantee: for every x in the box, |W(x) - (T W)(x)| <= the result. Proof: with
    /// rho = max_i r_i and y_a the clamped and wrapped next state of pair a, |R(x) - R(c)| <=
    /// |W(x) - W(c)| + max_a (w |h(x) - h(c)| + gamma |W(y_a(x)) - W(y_a(c))|) (the nested
    /// min and max over pairs is 1-Lipschitz in the sup norm of its arguments) <= (L_B + w
    /// L_h + gamma L_step max_a L_{Y_a}) rho, where L_B and L_{Y_a} bound ||grad W||_1 on the
    /// box and on a box containing every next state of the box (convex, so it contains the
    /// segment between two of them), L_step is the step map's proved inf-norm Lipschitz
    /// constant (`Dynamics::step_lipschitz`), clamping is 1-Lipschitz per coordinate and a
    /// wrap by one fixed multiple of the period an isometry; a box whose next states cross a
    /// seam of a periodic axis has no such bound (the result is infinite). L_h = alpha
    /// sqrt(|D|) (travel) or sqrt(|D|) (reach) bounds the cost's constant for the inf-norm.
    /// |R(c)| is bounded by the box bound of the radius-0 box at c.
    pub fn lipschitz_bound(&self, xc: &[f64], r: &[f64]) -> f64 {
        let n = self.n;
        let lay = self.lay();
        let pt = |v: f64| ival::point(v).unwrap_or(ival::ENTIRE);
        let rho = r.iter().fold(ival::ZERO, |m, &v| ival::max(m, pt(v)));
        let lb = self.grad.model_norm(&self.grad.models(xc, r)).sup();
        let x = super::taylor::box_coordinates(lay, xc, r);
        let mut ly = ival::ZERO;
        for a in 0..self.dynamics.pairs() {
            let next = self.dynamics.next(lay, a, &x);
            let (true, [models]) = (next.seamless, next.variants.as_slice()) else {
                return f64::INFINITY;
            };
            // the box of the next states, as center +- radius
            let (mut yc, mut ry) = (vec![0.0; n], vec![0.0; n]);
            for (i, t) in models.iter().enumerate() {
                let y = t.range(lay);
                let c = ival::mid(y);
                yc[i] = c;
                ry[i] = ival::max(pt(c) - pt(y.inf()), pt(y.sup()) - pt(c)).sup();
            }
            let l = self.grad.model_norm(&self.grad.models(&yc, &ry));
            ly = ival::max(ly, pt(l.sup()));
        }
        let mnorm = self.dynamics.step_lipschitz();
        let d = ival::point_u64(self.coords.len() as u64).unwrap_or(ival::ENTIRE);
        let lh = match self.cost {
            CostKind::Travel => ival::abs(self.alpha) * ival::sqrt(d),
            CostKind::Reach => ival::sqrt(d),
        };
        let at_center = self.bound_box(xc, &vec![0.0; n]).upper;
        let total = pt(at_center) + (pt(lb) + self.w * lh + self.gamma * mnorm * ly) * rho;
        let s = total.sup();
        if s.is_nan() {
            f64::INFINITY
        } else {
            s
        }
    }
}

impl Bounder for BoxResidual {
    fn bound_box(&self, xc: &[f64], r: &[f64]) -> BoxBound {
        BoxResidual::bound_box(self, xc, r)
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::needless_range_loop
)]
pub(crate) mod tests {
    use super::*;
    use crate::format::cert_v1::Activation;
    use crate::format::limits::Limits;
    use crate::format::network::LayerModel;
    use num_rational::BigRational;
    use proptest::prelude::*;

    pub(crate) fn stage2(mode: &str) -> ProblemModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join("certificates/problems/di2d-stage2.json");
        let mut p = crate::format::read_problem(&path, 1 << 20).unwrap();
        if mode == "avoid" {
            p.mode = Mode::Avoid;
        }
        ProblemModel::from_format(&p, &Limits::default()).unwrap()
    }

    pub(crate) fn q(v: f64) -> BigRational {
        crate::verify::exact::rat(v).unwrap()
    }

    /// A SIREN 2-h-h-1 with Sitzmann-style weights from a seed (w0 = 30 in the hidden layers).
    pub(crate) fn siren(seed: u64, h: usize, out_gain: f64) -> NetworkModel {
        siren_n(seed, 2, h, out_gain, &[0.4, 0.4], &[0.0, 0.0])
    }

    /// [`siren`] with `inputs` inputs and input map z = scale x + offset.
    pub(crate) fn siren_n(
        seed: u64,
        inputs: usize,
        h: usize,
        out_gain: f64,
        scale: &[f64],
        offset: &[f64],
    ) -> NetworkModel {
        let mut s = seed
            .wrapping_mul(2862933555777941757)
            .wrapping_add(3037000493);
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        };
        let sizes = [inputs, h, h, 1];
        let layers = (0..3)
            .map(|i| {
                let (a, b) = (sizes[i], sizes[i + 1]);
                let lim = if i == 0 {
                    1.0 / a as f64
                } else {
                    (6.0 / a as f64).sqrt() / 30.0
                };
                let g = if i == 2 { out_gain } else { 1.0 };
                LayerModel {
                    rows: b,
                    cols: a,
                    weight: (0..a * b)
                        .map(|_| (g * lim * rnd()) as f32 as f64)
                        .collect(),
                    bias: (0..b).map(|_| (lim * rnd()) as f32 as f64).collect(),
                    activation: if i < 2 {
                        Activation::Sine
                    } else {
                        Activation::Identity
                    },
                    frequency: if i < 2 { q(30.0) } else { q(1.0) },
                    f32_stored: true,
                }
            })
            .collect();
        NetworkModel {
            input_scale: scale.iter().map(|&v| q(v)).collect(),
            input_offset: offset.iter().map(|&v| q(v)).collect(),
            layers,
            output_scale: q(1.0),
            output_offset: q(0.0),
        }
    }

    /// The residual at a point in plain f64 (the reference the bounds must contain).
    fn residual_f64(net: &NetworkModel, avoid: bool, x: [f64; 2]) -> (f64, f64) {
        let value = |y: [f64; 2]| {
            let mut z = vec![0.4 * y[0], 0.4 * y[1]];
            for l in &net.layers {
                let mut o = vec![0.0; l.rows];
                for (i, oi) in o.iter_mut().enumerate() {
                    let mut acc = l.bias[i];
                    for j in 0..l.cols {
                        acc += l.weight[i * l.cols + j] * z[j];
                    }
                    *oi = if l.activation == Activation::Sine {
                        (30.0 * acc).sin()
                    } else {
                        acc
                    };
                }
                z = o;
            }
            z[0]
        };
        let (dt, gamma) = (0.05f64, (-0.05f64).exp());
        let w = 1.0 - gamma;
        let h = ((x[0] * x[0] + x[1] * x[1]).sqrt() - 0.5).min(0.0);
        let mut best: Option<f64> = None;
        for u in [-1.0, 1.0] {
            let y = [
                (x[0] + dt * x[1]).clamp(-2.5, 2.5),
                (x[1] + dt * u).clamp(-2.5, 2.5),
            ];
            let c = w * h + gamma * value(y);
            best = Some(match best {
                None => c,
                Some(b) if avoid => b.max(c),
                Some(b) => b.min(c),
            });
        }
        let wx = value(x);
        (wx - best.unwrap_or(0.0), wx)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// On random boxes (near the ROI's edges, where next states are clamped, and near the
        /// target's rim and center, where the cost has kinks), the residual and the value at
        /// sampled points lie within the proved bounds.
        #[test]
        fn box_bounds_contain_sampled_residuals(
            seed in 0u64..1000,
            width in 2usize..12,
            gain in prop_oneof![Just(1.0), Just(30.0)],
            avoid in any::<bool>(),
            cx in prop_oneof![-2.5f64..2.5, 2.3f64..2.5, -0.6f64..0.6],
            cy in prop_oneof![-2.5f64..2.5, -2.5f64..-2.3, -0.6f64..0.6],
            r in prop_oneof![1e-4f64..0.01, 0.01f64..0.1],
        ) {
            let p = stage2(if avoid { "avoid" } else { "reach" });
            let im = IntervalModel::new(&p);
            let net = siren(seed, width, gain);
            let op = BoxResidual::new(&p, &im, &net);
            let b = op.bound_box(&[cx, cy], &[r, r]);
            let lip = op.lipschitz_bound(&[cx, cy], &[r, r]);
            prop_assert!(b.upper.is_finite());
            let (rc, _) = residual_f64(&net, avoid, [cx, cy]);
            prop_assert!(b.lower <= rc.abs() + 1e-9, "lower {} > |R(c)| {}", b.lower, rc.abs());
            for i in 0..7 {
                for j in 0..7 {
                    let x = [cx + r * (f64::from(i) / 3.0 - 1.0), cy + r * (f64::from(j) / 3.0 - 1.0)];
                    let (rx, wx) = residual_f64(&net, avoid, x);
                    prop_assert!(rx.abs() <= b.upper + 1e-9, "|R({x:?})| = {} > {}", rx.abs(), b.upper);
                    prop_assert!(rx.abs() <= lip + 1e-9, "|R({x:?})| = {} > Lipschitz bound {}", rx.abs(), lip);
                    prop_assert!(b.value.inf() - 1e-9 <= wx && wx <= b.value.sup() + 1e-9);
                }
            }
        }
    }

    /// A hint's partition (20 x 20 cells, every other cell split twice, some leaves marked
    /// for the Lipschitz bound): the proved supremum covers a dense sample, the lower bound
    /// is attained, and the result does not depend on the number of threads.
    #[test]
    fn partition_covers_a_dense_sample_and_is_deterministic() {
        use crate::format::box_hint::{LEAF, SECOND, SPLIT};
        use crate::verify::network::partition::{bound_hint, RoiCells};
        let p = stage2("reach");
        let im = IntervalModel::new(&p);
        let net = siren(7, 8, 30.0);
        let op = BoxResidual::new(&p, &im, &net);
        let roi = RoiCells::new(&p, &[20, 20]);
        let mut tokens = Vec::new();
        for cell in 0..400 {
            if cell % 2 == 0 {
                tokens.push(SPLIT);
                for k in 0..4 {
                    tokens.push(SPLIT);
                    tokens.extend([LEAF, if k == 1 { SECOND } else { LEAF }, LEAF, LEAF]);
                }
            } else {
                tokens.push(if cell % 3 == 0 { SECOND } else { LEAF });
            }
        }
        let second = |_: usize, xc: &[f64], r: &[f64]| Some(op.lipschitz_bound(xc, r));
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| bound_hint(&op, &roi, &tokens, Some(&second)).unwrap())
        };
        let a = run(1);
        let b = run(2);
        assert_eq!(a.sup.to_bits(), b.sup.to_bits());
        assert_eq!(a.worst, b.worst);
        assert_eq!(
            (a.leaves, a.second, a.deepest),
            (200 * 16 + 200, 200 + 67, 2)
        );
        let mut sampled = 0.0f64;
        for i in 0..=200 {
            for j in 0..=200 {
                let x = [-2.5 + 0.025 * f64::from(i), -2.5 + 0.025 * f64::from(j)];
                sampled = sampled.max(residual_f64(&net, false, x).0.abs());
            }
        }
        assert!(sampled <= a.sup + 1e-9, "{sampled} > {}", a.sup);
        let (c, _) = roi.center_radius(&a.lower_at);
        let at = residual_f64(&net, false, [c[0], c[1]]).0.abs();
        assert!(
            a.lower <= at + 1e-9,
            "lower {} > |R| {at} at its point",
            a.lower
        );
        assert!(a.sup >= a.lower && a.sup.is_finite());
        assert_eq!(a.per_cell.len(), 400);
    }

    /// W(y) of a network in plain f64 (any input count).
    fn value_f64(net: &NetworkModel, y: &[f64]) -> f64 {
        use num_traits::ToPrimitive;
        let f = |v: &BigRational| v.to_f64().unwrap();
        let mut z: Vec<f64> = (0..y.len())
            .map(|k| f(&net.input_scale[k]) * y[k] + f(&net.input_offset[k]))
            .collect();
        for l in &net.layers {
            let w0 = f(&l.frequency);
            z = (0..l.rows)
                .map(|i| {
                    let acc = l.bias[i]
                        + (0..l.cols)
                            .map(|j| l.weight[i * l.cols + j] * z[j])
                            .sum::<f64>();
                    if l.activation == Activation::Sine {
                        (w0 * acc).sin()
                    } else {
                        acc
                    }
                })
                .collect();
        }
        f(&net.output_scale) * z[0] + f(&net.output_offset)
    }

    /// The discounted travel-cost Air3D game (avoid: the evader maximizes, the pursuer
    /// minimizes) and Dubins (reach), both with dt 0.1 so that next states cross the seam.
    pub(crate) fn unicycle(air: bool) -> ProblemModel {
        use crate::verify::network::next_state::tests::preset;
        preset(if air { "air3d" } else { "dubins3d" }, |v| {
            v["dt"] = serde_json::json!("0.1");
            if air {
                v["lambda"] = serde_json::json!("1");
                v["horizon"] = serde_json::json!("infinite");
                v["cost"] = serde_json::json!({"kind": "travel", "alpha": "1", "radius": "5", "coords": [0, 1]});
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Dubins and the Air3D game: on random boxes (across the heading's seam, near the
        /// clamped edges, at the target's rim) the residual at sampled points, computed in
        /// f64 with the nested optimum over controls and disturbances and the wrapped step,
        /// lies within the proved box bound and the Lipschitz bound.
        #[test]
        fn game_box_bounds_contain_sampled_residuals(
            seed in 0u64..1000,
            air in any::<bool>(),
            s in prop::array::uniform3(prop_oneof![-1.0f64..1.0, 0.95f64..1.0, -1.0f64..-0.95]),
            r in prop_oneof![1e-4f64..0.01, 0.01f64..0.05],
        ) {
            use crate::verify::network::next_state::tests::reference;
            let p = unicycle(air);
            let im = IntervalModel::new(&p);
            let (lo, hi): (Vec<f64>, Vec<f64>) = (0..3).map(|k| (ival::mid(im.lo[k]), ival::mid(im.hi[k]))).unzip();
            let scale: Vec<f64> = (0..3).map(|k| 2.0 / (hi[k] - lo[k])).collect();
            let offset: Vec<f64> = (0..3).map(|k| -(hi[k] + lo[k]) / (hi[k] - lo[k])).collect();
            let net = siren_n(seed, 3, 8, 1.0, &scale, &offset);
            let op = BoxResidual::new(&p, &im, &net);
            let xc: Vec<f64> = (0..3).map(|k| 0.5 * (lo[k] + hi[k]) + 0.5 * s[k] * (hi[k] - lo[k])).collect();
            let rr = [r * (hi[0] - lo[0]), r * (hi[1] - lo[1]), r];
            let b = op.bound_box(&xc, &rr);
            let lip = op.lipschitz_bound(&xc, &rr);
            prop_assert!(b.upper.is_finite());
            let (gamma, w) = (ival::mid(im.gamma), ival::mid(im.w));
            let nd = im.nd();
            let residual = |x: &[f64]| {
                let h = ((x[0] * x[0] + x[1] * x[1]).sqrt() - ival::mid(im.radius)).min(0.0);
                let g: Vec<f64> = (0..im.shift.len()).map(|a| w * h + gamma * value_f64(&net, &reference(&p, a, x).1)).collect();
                let t = g.chunks(nd).map(|c| if air { c.iter().copied().fold(f64::INFINITY, f64::min) } else { c.iter().copied().fold(f64::NEG_INFINITY, f64::max) });
                let t = if air { t.fold(f64::NEG_INFINITY, f64::max) } else { t.fold(f64::INFINITY, f64::min) };
                value_f64(&net, x) - t
            };
            for i in 0..5 {
                for j in 0..5 {
                    for k in 0..5 {
                        let d = [f64::from(i) / 2.0 - 1.0, f64::from(j) / 2.0 - 1.0, f64::from(k) / 2.0 - 1.0];
                        let x: Vec<f64> = (0..3).map(|q| xc[q] + rr[q] * d[q]).collect();
                        let rx = residual(&x).abs();
                        prop_assert!(rx <= b.upper + 1e-9, "|R({x:?})| = {rx} > {}", b.upper);
                        prop_assert!(rx <= lip + 1e-9, "|R({x:?})| = {rx} > Lipschitz bound {lip}");
                    }
                }
            }
            prop_assert!(b.lower <= residual(&xc).abs() + 1e-9);
        }
    }
}
