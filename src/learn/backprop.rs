//! The SIREN's forward and backward passes written out for the TD loop (untrusted: training
//! only). Layers y_k = sin(w0 (W_k y_{k-1} + b_k)), the last one linear, as [`super::siren`];
//! the loss mean_i (W(z_i) - t_i)^2; its gradient by the chain rule
//! (dZ_k = dY_k * w0 cos(w0 Z_k), dW_k = dZ_k^T Y_{k-1}, db_k = sum_i dZ_k, dY_{k-1} = dZ_k W_k),
//! and the input gradient of W at a prefix of the batch (the HJB monitor) from the same
//! forward pass. The unit tests compare both gradients with candle's autodiff.
//!
//! Why by hand: candle spent most of a step outside its GEMM (a new tensor per element-wise
//! op, its thread barrier, page faults; perf, ARCHITECTURE.md). Here the batch is cut into
//! [`LANES`] fixed row ranges, run in parallel, each in blocks of [`BLOCK`] rows whose
//! activations stay in cache; every lane sums its own gradient and the lanes are added in
//! order, so the result does not depend on the number of threads.

use super::matmul::{product, Strided};
use super::trig::{cos_into, sin_into};
use candle_core::{Device, Tensor};
use rayon::prelude::*;

/// Fixed row ranges of a batch (the unit of parallel work and of gradient summation).
pub const LANES: usize = 8;
/// Rows per block inside a lane.
pub const BLOCK: usize = 128;

/// One layer: weight `[out, fan_in]` row-major (PyTorch's `nn.Linear`), bias `[out]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    pub w: Vec<f32>,
    pub b: Vec<f32>,
    pub fan_in: usize,
    pub out: usize,
}

/// A SIREN's parameters (or a gradient, or Adam moments of the same shapes) as plain vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub layers: Vec<Layer>,
}

impl Params {
    /// Zeros of the same shapes.
    pub fn zeros_like(&self) -> Params {
        let layers = self
            .layers
            .iter()
            .map(|l| Layer {
                w: vec![0.0; l.w.len()],
                b: vec![0.0; l.b.len()],
                ..*l
            })
            .collect();
        Params { layers }
    }

    /// From (weight `[out, in]`, bias `[out]`) tensors.
    pub fn from_tensors(p: &[(Tensor, Tensor)]) -> candle_core::Result<Params> {
        let layers = p
            .iter()
            .map(|(w, b)| {
                let (out, fan_in) = w.dims2()?;
                Ok(Layer {
                    w: super::siren::to_vec(w)?,
                    b: super::siren::to_vec(b)?,
                    fan_in,
                    out,
                })
            })
            .collect::<candle_core::Result<_>>()?;
        Ok(Params { layers })
    }

    /// As (weight, bias) tensors.
    pub fn to_tensors(&self, dev: &Device) -> candle_core::Result<Vec<(Tensor, Tensor)>> {
        self.layers
            .iter()
            .map(|l| {
                Ok((
                    Tensor::from_vec(l.w.clone(), (l.out, l.fan_in), dev)?,
                    Tensor::from_vec(l.b.clone(), l.out, dev)?,
                ))
            })
            .collect()
    }

    /// Every (weight, bias) slice pair with the matching one of `other` (same shapes).
    pub fn zip_mut<'a>(
        &'a mut self,
        other: &'a Params,
    ) -> impl Iterator<Item = (&'a mut [f32], &'a [f32])> + 'a {
        self.layers
            .iter_mut()
            .zip(&other.layers)
            .flat_map(|(a, b)| [(&mut a.w[..], &b.w[..]), (&mut a.b[..], &b.b[..])])
    }

    /// Whether the layers have the widths `[input, hidden..., output]` and their vectors the
    /// lengths those imply.
    pub fn has_widths(&self, widths: &[usize]) -> bool {
        self.layers.len() + 1 == widths.len()
            && self.layers.iter().zip(widths.windows(2)).all(|(l, w)| {
                (l.fan_in, l.out) == (w[0], w[1]) && l.w.len() == w[0] * w[1] && l.b.len() == w[1]
            })
    }

    fn add_assign(&mut self, other: &Params) {
        for (a, b) in self.zip_mut(other) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }

    fn widest(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.out.max(l.fan_in))
            .max()
            .unwrap_or(0)
    }
}

/// What one TD step needs from the network: the loss, its gradient, and W and grad_z W at the
/// first `hjb_rows` states of the batch.
pub struct TdGradient {
    pub loss: f64,
    pub grad: Params,
    pub values: Vec<f32>,
    /// row-major `[hjb_rows, dim]`
    pub input_grad: Vec<f32>,
}

/// Buffers of one lane: per hidden layer w0 Z_k, Y_k = sin(w0 Z_k) and w0 cos(w0 Z_k) of a block.
struct Lane {
    scaled: Vec<Vec<f32>>,
    act: Vec<Vec<f32>>,
    dcos: Vec<Vec<f32>>,
    out: Vec<f32>,
    dy: [Vec<f32>; 2],
    grad: Params,
}

impl Lane {
    fn new(p: &Params) -> Lane {
        let hidden = &p.layers[..p.layers.len().saturating_sub(1)];
        let bufs = || hidden.iter().map(|l| vec![0.0; BLOCK * l.out]).collect();
        let wide = BLOCK * p.widest();
        Lane {
            scaled: bufs(),
            act: bufs(),
            dcos: bufs(),
            out: vec![0.0; BLOCK * p.layers.last().map_or(0, |l| l.out)],
            dy: [vec![0.0; wide], vec![0.0; wide]],
            grad: p.zeros_like(),
        }
    }

    /// The forward pass of `rows` inputs `z` (row-major); the outputs in `self.out`.
    fn forward(&mut self, p: &Params, w0: f32, z: &[f32], rows: usize) {
        let last = p.layers.len() - 1;
        for (k, l) in p.layers.iter().enumerate() {
            let input = if k == 0 { z } else { &self.act[k - 1][..] };
            let dst = if k == last {
                &mut self.out[..]
            } else {
                &mut self.scaled[k][..]
            };
            for row in dst[..rows * l.out].chunks_exact_mut(l.out) {
                row.copy_from_slice(&l.b);
            }
            let x = Strided::rows(input, rows, l.fan_in);
            product(dst, x, Strided::rows(&l.w, l.out, l.fan_in).t(), true);
            if k < last {
                let s = &mut self.scaled[k][..rows * l.out];
                s.iter_mut().for_each(|v| *v *= w0);
                sin_into(s, &mut self.act[k][..rows * l.out]);
            }
        }
    }

    /// w0 cos(w0 Z_k) of the block last run forward.
    fn derivatives(&mut self, w0: f32, rows: usize) {
        for (s, c) in self.scaled.iter().zip(&mut self.dcos) {
            let n = rows * s.len() / BLOCK;
            cos_into(&s[..n], &mut c[..n]);
            c[..n].iter_mut().for_each(|v| *v *= w0);
        }
    }

    /// Back from `dout` (`[rows, out]`) through the block last run forward (after
    /// [`Lane::derivatives`]); adds the weight gradient into `self.grad` when `weights`, and
    /// writes grad_z into `dz` when given. Only the first `rows` rows of the block are used.
    fn backward(
        &mut self,
        p: &Params,
        z: &[f32],
        rows: usize,
        dout: &[f32],
        weights: bool,
        dz: Option<&mut [f32]>,
    ) {
        let last = p.layers.len() - 1;
        let [cur, next] = &mut self.dy;
        let mut dz = dz;
        for k in (0..=last).rev() {
            let l = &p.layers[k];
            let g: &[f32] = if k == last {
                &dout[..rows * l.out]
            } else {
                let c = &self.dcos[k][..rows * l.out];
                cur[..rows * l.out]
                    .iter_mut()
                    .zip(c)
                    .for_each(|(d, c)| *d *= c);
                &cur[..rows * l.out]
            };
            let gv = Strided::rows(g, rows, l.out);
            if weights {
                let input = if k == 0 { z } else { &self.act[k - 1][..] };
                let gl = &mut self.grad.layers[k];
                product(
                    &mut gl.w,
                    gv.t(),
                    Strided::rows(input, rows, l.fan_in),
                    true,
                );
                for row in g.chunks_exact(l.out) {
                    gl.b.iter_mut().zip(row).for_each(|(b, v)| *b += v);
                }
            }
            let w = Strided::rows(&l.w, l.out, l.fan_in);
            if k > 0 {
                product(&mut next[..rows * l.fan_in], gv, w, false);
                std::mem::swap(cur, next);
            } else if let Some(dz) = dz.take() {
                product(&mut dz[..rows * l.fan_in], gv, w, false);
            }
        }
    }
}

/// The lanes' buffers, kept from one step to the next.
pub struct Passes {
    lanes: Vec<Lane>,
    w0: f32,
}

/// Row range `[lo, hi)` of lane `l` in a batch of `n`.
fn lane_rows(l: usize, n: usize) -> (usize, usize) {
    (l * n / LANES, (l + 1) * n / LANES)
}

impl Passes {
    /// Buffers for networks of the shapes of `p`, frequency `w0`.
    pub fn new(p: &Params, w0: f64) -> Passes {
        Passes {
            lanes: (0..LANES).map(|_| Lane::new(p)).collect(),
            w0: w0 as f32,
        }
    }

    /// W at every row of `z` (`[n, dim]`, row-major). Panics unless the network's output
    /// width is 1.
    pub fn values(&mut self, p: &Params, z: &[f32]) -> Vec<f32> {
        assert_eq!(p.layers.last().map(|l| l.out), Some(1), "a scalar network");
        let d = p.layers[0].fan_in;
        let n = z.len() / d;
        let w0 = self.w0;
        let parts: Vec<Vec<f32>> = self
            .lanes
            .par_iter_mut()
            .enumerate()
            .map(|(l, lane)| {
                let (lo, hi) = lane_rows(l, n);
                let mut v = Vec::with_capacity(hi - lo);
                for s in (lo..hi).step_by(BLOCK) {
                    let rows = BLOCK.min(hi - s);
                    lane.forward(p, w0, &z[s * d..(s + rows) * d], rows);
                    v.extend_from_slice(&lane.out[..rows]);
                }
                v
            })
            .collect();
        parts.concat()
    }

    /// The TD loss mean_i (W(z_i) - t_i)^2 over the rows of `z`, its gradient, and W and
    /// grad_z W at the first `hjb_rows` rows. Panics unless the network's output width is 1.
    pub fn td_gradient(&mut self, p: &Params, z: &[f32], t: &[f32], hjb_rows: usize) -> TdGradient {
        assert_eq!(p.layers.last().map(|l| l.out), Some(1), "a scalar network");
        let d = p.layers[0].fan_in;
        let n = t.len();
        let hjb_rows = hjb_rows.min(n);
        let w0 = self.w0;
        let scale = 2.0 / n as f32;
        let ones = vec![1.0f32; BLOCK];
        let parts: Vec<(f64, Vec<f32>, Vec<f32>)> = self
            .lanes
            .par_iter_mut()
            .enumerate()
            .map(|(l, lane)| {
                let (lo, hi) = lane_rows(l, n);
                lane.grad = p.zeros_like();
                let (mut loss, mut vals, mut gz) = (0.0f64, Vec::new(), Vec::new());
                let mut dout = vec![0.0f32; BLOCK];
                for s in (lo..hi).step_by(BLOCK) {
                    let rows = BLOCK.min(hi - s);
                    let zb = &z[s * d..(s + rows) * d];
                    lane.forward(p, w0, zb, rows);
                    for ((o, &w), &ti) in dout.iter_mut().zip(&lane.out[..rows]).zip(&t[s..]) {
                        let e = w - ti;
                        loss += f64::from(e) * f64::from(e);
                        *o = scale * e;
                    }
                    lane.derivatives(w0, rows);
                    lane.backward(p, zb, rows, &dout, true, None);
                    let h = hjb_rows.saturating_sub(s).min(rows);
                    if h > 0 {
                        vals.extend_from_slice(&lane.out[..h]);
                        let mut g = vec![0.0f32; h * d];
                        lane.backward(p, zb, h, &ones, false, Some(&mut g));
                        gz.extend_from_slice(&g);
                    }
                }
                (loss, vals, gz)
            })
            .collect();
        let mut grad = p.zeros_like();
        for lane in &self.lanes {
            grad.add_assign(&lane.grad);
        }
        let mut out = TdGradient {
            loss: 0.0,
            grad,
            values: Vec::with_capacity(hjb_rows),
            input_grad: Vec::with_capacity(hjb_rows * d),
        };
        for (loss, vals, gz) in parts {
            out.loss += loss;
            out.values.extend(vals);
            out.input_grad.extend(gz);
        }
        out.loss /= n as f64;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::siren::{self, Siren};
    use candle_core::Var;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn setup(n: usize) -> (Siren, Params, Vec<f32>, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let net = Siren::init(&[3, 16, 12, 1], 30.0, &mut rng, &Device::Cpu).unwrap();
        let p = Params::from_tensors(&net.snapshot().unwrap()).unwrap();
        let z: Vec<f32> = (0..n * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let t: Vec<f32> = (0..n).map(|_| rng.random_range(-0.5..0.5)).collect();
        (net, p, z, t)
    }

    fn close(a: &[f32], b: &[f32], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-4 * scale,
                "{what}[{i}]: {x} vs candle {y}"
            );
        }
    }

    /// 2,601 rows: 325 or 326 per lane, so three blocks of 128 and a partial one, lanes of
    /// unequal length; the HJB prefix (300 rows) crosses block boundaries in lane 0.
    #[test]
    fn td_gradient_matches_candle_autodiff() {
        let (n, h) = (2601, 300);
        let (net, p, z, t) = setup(n);
        let dev = Device::Cpu;
        let zt = Tensor::from_vec(z.clone(), (n, 3), &dev).unwrap();
        let tt = Tensor::from_vec(t.clone(), (n, 1), &dev).unwrap();
        let pred = net.forward(&zt).unwrap();
        let loss = (&pred - &tt).unwrap().sqr().unwrap().mean_all().unwrap();
        let grads = loss.backward().unwrap();
        let mut passes = Passes::new(&p, 30.0);
        let got = passes.td_gradient(&p, &z, &t, h);
        let want_loss = f64::from(loss.to_scalar::<f32>().unwrap());
        assert!((got.loss - want_loss).abs() <= 1e-5 * want_loss, "loss");
        for (k, ((w, b), l)) in net.params.iter().zip(&got.grad.layers).enumerate() {
            let gw = siren::to_vec(grads.get(w.as_tensor()).unwrap()).unwrap();
            let gb = siren::to_vec(grads.get(b.as_tensor()).unwrap()).unwrap();
            close(&l.w, &gw, &format!("dW{k}"));
            close(&l.b, &gb, &format!("db{k}"));
        }
        // W and grad_z W at the first h rows
        let zs = Var::from_tensor(&zt.narrow(0, 0, h).unwrap()).unwrap();
        let out = net.forward(zs.as_tensor()).unwrap();
        let gz = out.sum_all().unwrap().backward().unwrap();
        let gz = siren::to_vec(gz.get(zs.as_tensor()).unwrap()).unwrap();
        close(&got.input_grad, &gz, "grad_z");
        close(&got.values, &siren::to_vec(&out).unwrap(), "W");
        // the values pass agrees with the training pass and with candle
        let v = passes.values(&p, &z);
        close(&v, &siren::to_vec(&pred).unwrap(), "values");
    }

    #[test]
    fn lanes_do_not_depend_on_the_thread_count() {
        let (_, p, z, t) = setup(1000);
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| Passes::new(&p, 30.0).td_gradient(&p, &z, &t, 1000))
        };
        let (a, b) = (run(1), run(3));
        assert_eq!(a.loss.to_bits(), b.loss.to_bits());
        assert_eq!(a.grad, b.grad);
        assert_eq!(a.input_grad, b.input_grad);
    }
}
