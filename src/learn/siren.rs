//! The SIREN value network in candle (Sitzmann et al.; DeepReach's layout): layers
//! y_k = sin(w0 (W_k y_{k-1} + b_k)), the last layer linear, weights [out, in] as in
//! PyTorch's `nn.Linear`. Initialisation from a seeded ChaCha8 stream (candle's CPU RNG
//! cannot be seeded): first layer U(+-1/fan_in), the others U(+-sqrt(6/fan_in)/w0).

use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Tensor name of layer `k`'s weight / bias in the safetensors files (`layers.k.weight`).
pub fn weight_name(k: usize) -> String {
    format!("layers.{k}.weight")
}
/// See [`weight_name`].
pub fn bias_name(k: usize) -> String {
    format!("layers.{k}.bias")
}

/// Trainable parameters, one (weight, bias) pair per layer.
pub struct Siren {
    pub params: Vec<(Var, Var)>,
    pub w0: f64,
}

/// The widths [input, hidden..., 1].
pub fn widths(dim: usize, hidden: &[usize]) -> Vec<usize> {
    let mut w = vec![dim];
    w.extend_from_slice(hidden);
    w.push(1);
    w
}

impl Siren {
    /// SIREN initialisation for the given widths.
    pub fn init(widths: &[usize], w0: f64, rng: &mut ChaCha8Rng, dev: &Device) -> Result<Siren> {
        let mut params = Vec::new();
        for (k, pair) in widths.windows(2).enumerate() {
            let (fan_in, out) = (pair[0], pair[1]);
            let lim = if k == 0 {
                1.0 / fan_in as f64
            } else {
                (6.0 / fan_in as f64).sqrt() / w0
            };
            let mut draw = |n: usize| -> Vec<f32> {
                (0..n).map(|_| rng.random_range(-lim..lim) as f32).collect()
            };
            let w = Tensor::from_vec(draw(out * fan_in), (out, fan_in), dev)?;
            let b = Tensor::from_vec(draw(out), out, dev)?;
            params.push((Var::from_tensor(&w)?, Var::from_tensor(&b)?));
        }
        Ok(Siren { params, w0 })
    }

    /// The parameters as plain tensors (a detached copy: the target network).
    pub fn snapshot(&self) -> Result<Vec<(Tensor, Tensor)>> {
        self.params
            .iter()
            .map(|(w, b)| Ok((w.as_tensor().copy()?, b.as_tensor().copy()?)))
            .collect()
    }

    /// The network at `z` ([batch, dim], already mapped to the network's input).
    pub fn forward(&self, z: &Tensor) -> Result<Tensor> {
        let p: Vec<(Tensor, Tensor)> = self
            .params
            .iter()
            .map(|(w, b)| (w.as_tensor().clone(), b.as_tensor().clone()))
            .collect();
        forward(&p, self.w0, z)
    }
}

/// The network with parameters `p` at `z` ([batch, dim]): [batch, 1].
pub fn forward(p: &[(Tensor, Tensor)], w0: f64, z: &Tensor) -> Result<Tensor> {
    let mut h = z.clone();
    let last = p.len().saturating_sub(1);
    for (k, (w, b)) in p.iter().enumerate() {
        h = h.matmul(&w.t()?)?.broadcast_add(b)?;
        if k < last {
            // SIREN's activation, vectorized (candle's sin calls libm per element)
            h = super::trig::sin(&h.affine(w0, 0.0)?)?;
        }
    }
    Ok(h)
}

/// A tensor as a row-major f32 vector.
pub fn to_vec(t: &Tensor) -> Result<Vec<f32>> {
    t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()
}
