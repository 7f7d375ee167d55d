//! Adam (Kingma & Ba), one parameter tensor at a time, as the trainer applies it.

use candle_core::{Tensor, Var};

/// Adam moments of one parameter tensor.
pub(super) struct Moments {
    pub(super) m: Tensor,
    pub(super) v: Tensor,
}

pub(super) fn adam_update(
    var: &Var,
    g: &Tensor,
    mo: &mut Moments,
    lr: f64,
    t: u64,
    [b1, b2, eps]: [f64; 3],
) -> candle_core::Result<()> {
    mo.m = ((&mo.m * b1)? + (g * (1.0 - b1))?)?;
    mo.v = ((&mo.v * b2)? + (g.sqr()? * (1.0 - b2))?)?;
    let ti = i32::try_from(t).unwrap_or(i32::MAX);
    let mhat = (&mo.m / (1.0 - b1.powi(ti)))?;
    let vhat = (&mo.v / (1.0 - b2.powi(ti)))?;
    let step = (mhat / (vhat.sqrt()? + eps)?)?;
    var.set(&(var.as_tensor() - (step * lr)?)?)
}
