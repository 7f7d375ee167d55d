//! The network W(x) of a certificate as a map from Taylor models of the state coordinates
//! to a Taylor model of its output (proofs-notes/network_residual.md, "The network").

use super::taylor::{self, ITm, Layout};
use crate::format::cert_v1::Activation;
use crate::format::network::NetworkModel;
use crate::verify::exact::enclose;
use crate::verify::ival::{self, Ival};

/// One layer ready for the product kernel.
struct Layer {
    rows: usize,
    cols: usize,
    weight: Vec<f64>,
    bias: Vec<f64>,
    /// the frequency as f64 and a bound on its distance to the exact rational
    freq: (f64, f64),
    /// true when the frequency is exactly 1 (no scaling)
    unit_freq: bool,
    sine: bool,
}

/// The network of a certificate, with its affine maps enclosed.
pub struct NetEval {
    pub lay: Layout,
    in_scale: Vec<Ival>,
    in_offset: Vec<Ival>,
    layers: Vec<Layer>,
    out_scale: Ival,
    out_offset: Ival,
}

impl NetEval {
    /// For a validated network on an n-dimensional state.
    pub fn new(net: &NetworkModel, n: usize) -> NetEval {
        let layers = net
            .layers
            .iter()
            .map(|l| {
                let f = enclose(&l.frequency);
                let mid = ival::mid(f);
                let eps = ival::mag(f - ival::point(mid).unwrap_or(ival::ENTIRE));
                Layer {
                    rows: l.rows,
                    cols: l.cols,
                    weight: l.weight.clone(),
                    bias: l.bias.clone(),
                    freq: (mid, eps),
                    unit_freq: f == ival::ONE,
                    sine: l.activation == Activation::Sine,
                }
            })
            .collect();
        NetEval {
            lay: Layout::new(n),
            in_scale: net.input_scale.iter().map(enclose).collect(),
            in_offset: net.input_offset.iter().map(enclose).collect(),
            layers,
            out_scale: enclose(&net.output_scale),
            out_offset: enclose(&net.output_offset),
        }
    }

    /// A model of W over the box from models of the n state coordinates over it.
    ///
    /// Guarantee: if each `x[i]` is a model of coordinate i of a map d -> x(d) on the box,
    /// the result is a model of d -> W(x(d)) (each step's guarantee in `taylor`).
    pub fn eval(&self, x: &[ITm]) -> ITm {
        self.eval_many(&[x.to_vec()])
            .pop()
            .unwrap_or_else(|| ITm::constant(self.lay, ival::ENTIRE))
    }

    /// [`NetEval::eval`] of several inputs at once (one pass over each weight matrix).
    pub fn eval_many(&self, inputs: &[Vec<ITm>]) -> Vec<ITm> {
        let lay = self.lay;
        let groups = inputs.len();
        let n = self.in_scale.len();
        // input neuron j of evaluation g is model j * groups + g
        let mut z0 = Vec::with_capacity(n * groups);
        for j in 0..n {
            for x in inputs {
                let xi = &x[j];
                let mut t = ITm::lin_comb(self.in_scale[j], xi, ival::ZERO, xi);
                t.coef[0] += self.in_offset[j];
                z0.push(t);
            }
        }
        let mut z = taylor::to_tms(lay, &z0, groups);
        for l in &self.layers {
            z = taylor::affine(lay, &l.weight, &l.bias, l.rows, l.cols, &z);
            if !l.unit_freq {
                taylor::scale(lay, &mut z, l.freq.0, l.freq.1);
            }
            if l.sine {
                taylor::sine(lay, &mut z);
            }
        }
        (0..groups)
            .map(|g| {
                let out = ITm::from_f64(&z.coef[g * lay.k..(g + 1) * lay.k], z.err[g]);
                let mut w = ITm::lin_comb(self.out_scale, &out, ival::ZERO, &out);
                w.coef[0] += self.out_offset;
                w
            })
            .collect()
    }

    /// An enclosure of W at a point (a model over a box of radius 0).
    pub fn at_point(&self, x: &[f64]) -> Ival {
        let models: Vec<ITm> = x
            .iter()
            .map(|&v| ITm::constant(self.lay, ival::point(v).unwrap_or(ival::ENTIRE)))
            .collect();
        self.eval(&models).at_center()
    }
}
