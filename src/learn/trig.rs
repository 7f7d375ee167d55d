//! Vectorizable f32 sine and cosine for SIREN's activations, and the candle op that uses them
//! (untrusted: training only; the certificate's network is evaluated by the checker on its own).
//!
//! candle evaluates `sin` and `cos` with libm, one call per element: 31% of a TD step of the
//! (256, 256) SIREN at batch 8192 (perf, `cargo bench --bench train`). These are SLEEF's
//! `xsinf`/`xcosf` of accuracy class u35 (at most 3.5 ulp): a reduction by pi in three parts
//! and one odd polynomial, written without a branch per element so that LLVM vectorizes the
//! loops over a tensor (AVX2 and FMA: the build's `target-cpu=haswell`). Arguments with
//! |x| >= 125 (where SLEEF switches to a finer reduction) and non-finite ones take libm's
//! value in a second, scalar pass.

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor};
use std::f32::consts::FRAC_1_PI;

// SLEEF's constants as published (sleefsp.c): the f32 nearest each literal
/// pi = A + B + C, each with few enough bits that q * A is exact for |q| < 2^8.
#[allow(clippy::excessive_precision)]
const PI_A2: f32 = 3.1414794921875;
#[allow(clippy::excessive_precision)]
const PI_B2: f32 = 0.00011315941810607910156;
#[allow(clippy::excessive_precision)]
const PI_C2: f32 = 1.9841872589410058936e-09;
/// Beyond this the three-part reduction loses accuracy; libm takes over.
const RANGE: f32 = 125.0;

/// sin(d) for |d| <= pi/2 (SLEEF's minimax coefficients of `xsinf`).
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn odd_poly(d: f32) -> f32 {
    let s = d * d;
    let mut u = 2.6083159809786593541503e-06_f32;
    u = u.mul_add(s, -0.0001981069071916863322258);
    u = u.mul_add(s, 0.00833307858556509017944336);
    u = u.mul_add(s, -0.166666597127914428710938);
    s.mul_add(u * d, d)
}

/// `u` with its sign flipped when `flip` is 1.
#[inline(always)]
fn flip_sign(u: f32, flip: u32) -> f32 {
    f32::from_bits(u.to_bits() ^ (flip << 31))
}

/// The low bits of the integer-valued `q` (|q| < 2^22): 1.5 * 2^23 + q is exact and has q's
/// two's-complement low bits as its own (a cast `q as i32` saturates, which LLVM does not
/// vectorize).
#[inline(always)]
fn low_bits(q: f32) -> u32 {
    (q + 12_582_912.0).to_bits()
}

#[inline(always)]
fn sin_reduced(x: f32) -> f32 {
    let q = (x * FRAC_1_PI).round_ties_even();
    let d = q.mul_add(-PI_C2, q.mul_add(-PI_B2, q.mul_add(-PI_A2, x)));
    // sin(x) = (-1)^q sin(x - q pi); |q| < 2^8 here
    flip_sign(odd_poly(d), low_bits(q) & 1)
}

#[inline(always)]
fn cos_reduced(x: f32) -> f32 {
    // cos(x) = sin(x + pi/2): q odd, d = x - q pi/2 in [-pi/2, pi/2]
    let q = 2.0f32.mul_add((x * FRAC_1_PI - 0.5).round_ties_even(), 1.0);
    let d = q.mul_add(
        -PI_C2 * 0.5,
        q.mul_add(-PI_B2 * 0.5, q.mul_add(-PI_A2 * 0.5, x)),
    );
    flip_sign(odd_poly(d), ((low_bits(q) >> 1) & 1) ^ 1)
}

/// NaN, or |v| >= [`RANGE`].
#[inline(always)]
fn outside(v: f32) -> bool {
    v.is_nan() | (v.abs() >= RANGE)
}

/// Whether some element is NaN or has |x| >= [`RANGE`] (a branch-free, vectorizable scan).
fn out_of_range(x: &[f32]) -> bool {
    x.iter().fold(false, |b, v| b | outside(*v))
}

/// `out[i] = sin(x[i])` (within 3.5 ulp).
pub fn sin_into(x: &[f32], out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = sin_reduced(v);
    }
    if out_of_range(x) {
        for (o, &v) in out.iter_mut().zip(x) {
            if outside(v) {
                *o = v.sin();
            }
        }
    }
}

/// `out[i] = cos(x[i])` (within 3.5 ulp).
pub fn cos_into(x: &[f32], out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = cos_reduced(v);
    }
    if out_of_range(x) {
        for (o, &v) in out.iter_mut().zip(x) {
            if outside(v) {
                *o = v.cos();
            }
        }
    }
}

/// `f` (one of [`sin_into`], [`cos_into`]) over a contiguous f32 tensor, as a new storage
/// ([`sin`] makes its argument contiguous).
fn map_f32(s: &CpuStorage, l: &Layout, f: fn(&[f32], &mut [f32])) -> Result<(CpuStorage, Shape)> {
    let CpuStorage::F32(v) = s else {
        candle_core::bail!("the vectorized sin/cos take f32 tensors")
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        candle_core::bail!("the vectorized sin/cos take contiguous tensors")
    };
    let mut out = vec![0.0f32; b - a];
    f(&v[a..b], &mut out);
    Ok((CpuStorage::F32(out), l.shape().clone()))
}

/// sin of every element of an f32 tensor, differentiable (its gradient is `cos`).
pub fn sin(t: &Tensor) -> Result<Tensor> {
    t.contiguous()?.apply_op1(Sin)
}

/// The op behind [`sin`] (contiguous f32 arguments only).
pub struct Sin;
/// Element-wise cos of an f32 tensor (no gradient: only `Sin`'s backward uses it).
pub struct Cos;

impl CustomOp1 for Sin {
    fn name(&self) -> &'static str {
        "hjrl-sin-f32"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        map_f32(s, l, sin_into)
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(
            grad_res.mul(&arg.contiguous()?.apply_op1_no_bwd(&Cos)?)?,
        ))
    }
}

impl CustomOp1 for Cos {
    fn name(&self) -> &'static str {
        "hjrl-cos-f32"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        map_f32(s, l, cos_into)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    /// ulps between an f32 and the f64 reference (rounded to f32 first).
    fn ulps(got: f32, exact: f64) -> f64 {
        let r = exact as f32;
        let ulp = (f32::from_bits(r.abs().to_bits() + 1) - r.abs()) as f64;
        ((got as f64) - exact).abs() / ulp.max(f32::MIN_POSITIVE as f64)
    }

    #[test]
    fn within_four_ulp_of_the_exact_values_and_libm_outside_the_range() {
        let xs: Vec<f32> = (-400_000..=400_000)
            .map(|k| k as f32 * 3.3e-4)
            .chain([
                0.0,
                -0.0,
                1e-30,
                124.99,
                125.0,
                1e4,
                -3e5,
                f32::INFINITY,
                f32::NAN,
            ])
            .collect();
        let (mut s, mut c) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        sin_into(&xs, &mut s);
        cos_into(&xs, &mut c);
        let mut worst = (0.0f64, 0.0f64);
        for (i, &x) in xs.iter().enumerate() {
            if !x.is_finite() {
                assert!(s[i].is_nan() && c[i].is_nan(), "{x}");
                continue;
            }
            if x.abs() >= RANGE {
                assert_eq!((s[i], c[i]), (x.sin(), x.cos()), "{x}");
                continue;
            }
            // absolute error near the zeros (where an ulp of a tiny result means little)
            let (es, ec) = ((x as f64).sin(), (x as f64).cos());
            let us = ulps(s[i], es).min(((s[i] as f64) - es).abs() / 6e-8);
            let uc = ulps(c[i], ec).min(((c[i] as f64) - ec).abs() / 6e-8);
            worst = (worst.0.max(us), worst.1.max(uc));
        }
        assert!(
            worst.0 <= 4.0 && worst.1 <= 4.0,
            "worst ulp (sin, cos) = {worst:?}"
        );
    }

    #[test]
    fn the_op_matches_candles_sin_and_its_gradient_is_cos() -> Result<()> {
        let dev = Device::Cpu;
        let x = Var::from_tensor(&(Tensor::randn(0f32, 20.0, (64, 33), &dev)?))?;
        let fast = sin(x.as_tensor())?;
        let slow = x.as_tensor().sin()?;
        let diff = (&fast - &slow)?.abs()?.max_all()?.to_scalar::<f32>()?;
        assert!(diff <= 5e-7, "max |fast - candle| = {diff}");
        // a strided (transposed) input gives the same values
        let t = sin(&x.as_tensor().t()?)?.t()?;
        let d2 = (&t - &fast)?.abs()?.max_all()?.to_scalar::<f32>()?;
        assert_eq!(d2, 0.0);
        let g = fast.sum_all()?.backward()?;
        let grad = g.get(x.as_tensor()).expect("a gradient for x");
        let dc = (grad - x.as_tensor().cos()?)?
            .abs()?
            .max_all()?
            .to_scalar::<f32>()?;
        assert!(dc <= 5e-7, "max |grad - cos| = {dc}");
        Ok(())
    }
}
