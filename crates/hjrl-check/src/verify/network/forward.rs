//! The network W(x) of a certificate as a map from Taylor models of the state coordinates
//! to a Taylor model of its output (proofs-notes/network_residual.md, "The network").

use super::taylor::{self, ITm, Layout};
use crate::format::cert_v1::Activation;
use crate::format::network::NetworkModel;
use crate::verify::exact::enclose;
use crate::verify::ival::{self, Ival};

/// One layer ready for the product kernel.
pub(super) struct Layer {
    pub(super) rows: usize,
    pub(super) cols: usize,
    /// row-major (rows x cols), the exact stored values
    pub(super) weight: Vec<f64>,
    bias: Vec<f64>,
    /// the frequency as f64 and a bound on its distance to the exact rational
    pub(super) freq: (f64, f64),
    /// an enclosure of the exact frequency
    pub(super) freq_ival: Ival,
    /// true when the frequency is exactly 1 (no scaling)
    unit_freq: bool,
    pub(super) sine: bool,
}

/// The network of a certificate, with its affine maps enclosed.
pub struct NetEval {
    pub lay: Layout,
    pub(super) in_scale: Vec<Ival>,
    in_offset: Vec<Ival>,
    pub(super) layers: Vec<Layer>,
    pub(super) out_scale: Ival,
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
                    freq_ival: f,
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
        self.forward(inputs, |_, _| {})
    }

    /// [`NetEval::eval`] that also returns, per layer, the models of every neuron's
    /// activation argument (frequency (W z + b)) over the box.
    ///
    /// Guarantee: with `x` as in [`NetEval::eval`], model j of `args[l]` is a model of the
    /// argument of neuron j of layer l.
    pub fn eval_with_arguments(&self, x: &[ITm]) -> (ITm, Vec<taylor::Tms>) {
        let lay = self.lay;
        let mut args = Vec::with_capacity(self.layers.len());
        let out = self
            .forward(&[x.to_vec()], |_, z| args.push(z.clone()))
            .pop()
            .unwrap_or_else(|| ITm::constant(lay, ival::ENTIRE));
        (out, args)
    }

    /// The forward pass; `on_argument(l, z)` sees the models of layer l's activation
    /// arguments.
    fn forward(
        &self,
        inputs: &[Vec<ITm>],
        mut on_argument: impl FnMut(usize, &taylor::Tms),
    ) -> Vec<ITm> {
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
        for (li, l) in self.layers.iter().enumerate() {
            z = taylor::affine(lay, &l.weight, &l.bias, l.rows, l.cols, &z);
            if !l.unit_freq {
                taylor::scale(lay, &mut z, l.freq.0, l.freq.1);
            }
            on_argument(li, &z);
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
