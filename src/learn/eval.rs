//! Plain f64 evaluation of a value network (untrusted): comparisons with grids, sampled
//! residual estimates for the trainer's claims.

use crate::format::cert_v1::Activation;
use crate::format::network::NetworkModel;
use num_traits::ToPrimitive;

/// One layer: weight (row-major), bias, rows, cols, and w0 for a sine layer.
type DenseLayer = (Vec<f64>, Vec<f64>, usize, usize, Option<f64>);

/// A network ready for f64 evaluation.
#[derive(Clone, Debug)]
pub struct Net {
    layers: Vec<DenseLayer>,
    in_scale: Vec<f64>,
    in_offset: Vec<f64>,
    out_scale: f64,
    out_offset: f64,
}

fn f(q: &num_rational::BigRational) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

impl Net {
    /// From a validated network value.
    pub fn new(m: &NetworkModel) -> Net {
        Net {
            layers: m
                .layers
                .iter()
                .map(|l| {
                    let w0 = match l.activation {
                        Activation::Sine => Some(f(&l.frequency)),
                        Activation::Identity => None,
                    };
                    (l.weight.clone(), l.bias.clone(), l.rows, l.cols, w0)
                })
                .collect(),
            in_scale: m.input_scale.iter().map(f).collect(),
            in_offset: m.input_offset.iter().map(f).collect(),
            out_scale: f(&m.output_scale),
            out_offset: f(&m.output_offset),
        }
    }

    /// V(x).
    pub fn value(&self, x: &[f64]) -> f64 {
        let mut h: Vec<f64> = x
            .iter()
            .zip(&self.in_scale)
            .zip(&self.in_offset)
            .map(|((x, s), o)| s * x + o)
            .collect();
        for (w, b, rows, cols, w0) in &self.layers {
            let mut out = b.clone();
            for (r, o) in out.iter_mut().enumerate().take(*rows) {
                let row = &w[r * cols..(r + 1) * cols];
                *o += row.iter().zip(&h).map(|(a, b)| a * b).sum::<f64>();
                if let Some(w0) = w0 {
                    *o = (w0 * *o).sin();
                }
            }
            h = out;
        }
        self.out_scale * h.first().copied().unwrap_or(f64::NAN) + self.out_offset
    }

    /// (V(x), grad V(x)) by the chain rule.
    pub fn value_grad(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let mut h: Vec<f64> = x
            .iter()
            .zip(&self.in_scale)
            .zip(&self.in_offset)
            .map(|((x, s), o)| s * x + o)
            .collect();
        let mut derivs = Vec::with_capacity(self.layers.len());
        for (w, b, rows, cols, w0) in &self.layers {
            let mut out = b.clone();
            let mut d = vec![1.0; *rows];
            for (r, o) in out.iter_mut().enumerate().take(*rows) {
                let row = &w[r * cols..(r + 1) * cols];
                *o += row.iter().zip(&h).map(|(a, b)| a * b).sum::<f64>();
                if let Some(w0) = w0 {
                    d[r] = w0 * (w0 * *o).cos();
                    *o = (w0 * *o).sin();
                }
            }
            derivs.push(d);
            h = out;
        }
        let v = self.out_scale * h.first().copied().unwrap_or(f64::NAN) + self.out_offset;
        // backward: delta = d_top, then t = W^T delta, delta = t * d
        let mut delta: Vec<f64> = derivs.last().cloned().unwrap_or_default();
        for (k, (w, _, rows, cols, _)) in self.layers.iter().enumerate().rev() {
            let mut t = vec![0.0; *cols];
            for (r, &dr) in delta.iter().enumerate().take(*rows) {
                for (tj, wj) in t.iter_mut().zip(&w[r * cols..(r + 1) * cols]) {
                    *tj += wj * dr;
                }
            }
            delta = if k == 0 {
                t
            } else {
                t.iter().zip(&derivs[k - 1]).map(|(a, b)| a * b).collect()
            };
        }
        let g = delta
            .iter()
            .zip(&self.in_scale)
            .map(|(u, s)| self.out_scale * s * u)
            .collect();
        (v, g)
    }
}
