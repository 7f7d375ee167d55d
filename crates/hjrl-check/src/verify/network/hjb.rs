//! The HJB residual of a network over the continuum (proofs-notes/hjb_residual.md):
//! q(x) = |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }|, opt = min (reach) or max
//! (avoid), bounded on boxes from degree-2 Taylor models of W, of grad W (the backward pass
//! of `gradient`), of h (`residual`'s cost model) and of f(x, u) = A x + B u.

use super::forward::NetEval;
use super::gradient::Gradient;
use super::partition::{Bounder, BoxBound};
use super::residual::BoxResidual;
use super::taylor::{self, ITm};
use crate::format::network::NetworkModel;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Mode;
use crate::verify::exact::enclose;
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};

/// The problem's HJB operator, enclosed, and the network.
pub struct Hjb {
    grad: Gradient,
    /// for the cost model
    op: BoxResidual,
    lambda: Ival,
    a: Vec<Vec<Ival>>,
    /// B u per action
    bu: Vec<Vec<Ival>>,
    mode: Mode,
}

impl Hjb {
    pub fn new(p: &ProblemModel, im: &IntervalModel, net: &NetworkModel) -> Hjb {
        // network values are admitted for linear systems only (verify::prepare)
        let empty = Vec::new();
        let (a, b) = p.linear().unwrap_or((&empty, &empty));
        let a: Vec<Vec<Ival>> = a.iter().map(|r| r.iter().map(enclose).collect()).collect();
        let b: Vec<Vec<Ival>> = b.iter().map(|r| r.iter().map(enclose).collect()).collect();
        let bu = im
            .actions
            .iter()
            .map(|u| {
                b.iter()
                    .map(|row| {
                        row.iter()
                            .zip(u)
                            .fold(ival::ZERO, |s, (&x, &y)| x.mul_add(y, s))
                    })
                    .collect()
            })
            .collect();
        Hjb {
            grad: Gradient::new(NetEval::new(net, p.dim)),
            op: BoxResidual::new(p, im, net),
            lambda: im.lambda,
            a,
            bu,
            mode: p.mode,
        }
    }
}

impl Bounder for Hjb {
    /// Guarantee: for every x of the box xc +- r, q(x) <= upper; q(xc) >= lower; W lies in
    /// `value`. Proof: for each action, lambda W - h - sum_i (grad W)_i f_i(., u) has a model
    /// (linear combinations and `ITm::mul` of models of the same box coordinates); the HJB
    /// residual is the max (reach) or min (avoid) over actions of those, whose enclosures
    /// are combined the same way.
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
        let mut range: Option<Ival> = None;
        let mut center: Option<Ival> = None;
        for bu in &self.bu {
            let mut q = base.clone();
            for i in 0..n {
                let mut f = ITm::constant(lay, bu[i]);
                for (j, xj) in x.iter().enumerate() {
                    f = ITm::lin_comb(ival::ONE, &f, self.a[i][j], xj);
                }
                let gf = grad[i].mul(&f, lay);
                q = ITm::lin_comb(ival::ONE, &q, ival::ZERO - ival::ONE, &gf);
            }
            let (rr, rc) = (q.range(lay), q.at_center());
            let pick = |a: Ival, b: Ival| match self.mode {
                Mode::Reach => ival::max(a, b),
                Mode::Avoid => ival::min(a, b),
            };
            range = Some(range.map_or(rr, |a| pick(a, rr)));
            center = Some(center.map_or(rc, |a| pick(a, rc)));
        }
        BoxBound {
            upper: ival::mag(range.unwrap_or(ival::ENTIRE)),
            lower: ival::mig(center.unwrap_or(ival::ENTIRE)),
            value: w.range(lay),
        }
    }
}
