//! A trained network's certificate: its claims estimated by sampling (untrusted; the checker
//! proves or refutes them), the weights file and the certificate, written atomically.

use super::checkpoint::safetensors_bytes;
use super::config::TrainConfig;
use super::siren;
use super::task::Task;
use super::train::RunPaths;
use anyhow::Context;
use candle_core::Tensor;

/// The claims a trained network's certificate makes, estimated (untrusted) by sampling.
pub struct NetClaims {
    pub modulus: crate::format::decimal::Dec,
    /// 1.5 x the largest sampled |W(x) - (T W)(x)|
    pub residual: crate::format::decimal::Dec,
    pub sampled_residual: f64,
    pub zero_tolerance: Option<crate::format::decimal::Dec>,
    pub max_sign_mismatches: Option<u64>,
    /// 1.25 x the largest sampled ||grad W||_1
    pub lipschitz: Option<crate::format::decimal::Dec>,
    /// 2 x the largest sampled HJB residual
    pub hjb_residual: Option<crate::format::decimal::Dec>,
}

/// max over `states` of ||grad W(x)||_1 and of the HJB residual
/// |lambda W(x) - opt_u opp_d { h(x) + grad W(x) . f(x, u, d) }| (f64).
pub fn sampled_gradient_terms(task: &Task, net: &super::eval::Net, states: &[f64]) -> (f64, f64) {
    let d = task.dim;
    let mut fx = vec![0.0; d];
    let (mut lip, mut hjb) = (0.0f64, 0.0f64);
    for x in states.chunks_exact(d) {
        let (v, g) = net.value_grad(x);
        lip = lip.max(g.iter().map(|v| v.abs()).sum());
        let best = task.game(|a| {
            task.field(x, a, &mut fx);
            task.h(x) + g.iter().zip(&fx).map(|(a, b)| a * b).sum::<f64>()
        });
        hjb = hjb.max((task.lambda * v - best).abs());
    }
    (lip, hjb)
}

/// max over `states` of |W(x) - opt_u opp_d { w h(x) + gamma W(y(x, u, d)) }| (f64), y the
/// clamped or wrapped Euler step.
pub fn sampled_residual(task: &Task, net: &super::eval::Net, states: &[f64]) -> f64 {
    let d = task.dim;
    let mut fx = vec![0.0; d];
    let mut y = vec![0.0; d];
    let mut worst: f64 = 0.0;
    for x in states.chunks_exact(d) {
        let best = task.game(|a| {
            task.step(x, a, &mut fx, &mut y);
            task.w * task.h(x) + task.gamma * net.value(&y)
        });
        worst = worst.max((net.value(x) - best).abs());
    }
    worst
}

/// Writes STEM.safetensors (the value network, f32, `layers.k.weight` / `layers.k.bias`) and
/// the certificate, both atomically.
pub fn write_certificate(
    problem: &crate::format::problem_v1::Problem,
    task: &Task,
    cfg: &TrainConfig,
    params: &[(Tensor, Tensor)],
    paths: &RunPaths,
    claims: &NetClaims,
    stats: serde_json::Value,
) -> anyhow::Result<()> {
    use crate::format::cert_v1::{
        Activation, Certificate, Claims, InputMap, Layer, OutputMap, ValueKind, ValueRef,
        CERT_SCHEMA,
    };
    use crate::format::decimal::Dec;
    let mut named = Vec::new();
    for (k, (w, b)) in params.iter().enumerate() {
        named.push((siren::weight_name(k), w.clone()));
        named.push((siren::bias_name(k), b.clone()));
    }
    let bytes = safetensors_bytes(&named, None)?;
    let dec = |v: f64| Dec::parse(&format!("{v:e}")).map_err(|e| anyhow::anyhow!("{e}"));
    let last = params.len().saturating_sub(1);
    let w0 = dec(cfg.w0)?;
    let layers = (0..params.len())
        .map(|k| Layer {
            weight: siren::weight_name(k),
            bias: Some(siren::bias_name(k)),
            activation: if k < last {
                Activation::Sine
            } else {
                Activation::Identity
            },
            frequency: (k < last).then(|| w0.clone()),
        })
        .collect();
    let input = InputMap {
        scale: task
            .in_scale
            .iter()
            .map(|&v| dec(v))
            .collect::<anyhow::Result<_>>()?,
        offset: task
            .in_offset
            .iter()
            .map(|&v| dec(if v == 0.0 { 0.0 } else { v }))
            .collect::<anyhow::Result<_>>()?,
    };
    let weights_name = paths
        .weights
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let cert = Certificate {
        schema: CERT_SCHEMA.to_string(),
        problem: problem.clone(),
        value: ValueRef {
            kind: ValueKind::Network,
            path: weights_name,
            sha256: crate::format::sha256_hex(&bytes),
            input: Some(input),
            layers: Some(layers),
            output: Some(OutputMap {
                scale: Dec::literal("1"),
                offset: Dec::literal("0"),
            }),
        },
        hints: None,
        claims: Claims {
            contraction_modulus: Some(claims.modulus.clone()),
            bellman_residual: Some(claims.residual.clone()),
            zero_tolerance: claims.zero_tolerance.clone(),
            max_sign_mismatches: claims.max_sign_mismatches,
            lipschitz: claims.lipschitz.clone(),
            hjb_residual: claims.hjb_residual.clone(),
            ..Default::default()
        },
        solver: Some(stats),
    };
    crate::solve::write_cert::write_atomic(&paths.weights, &bytes)
        .with_context(|| format!("cannot write {}", paths.weights.display()))?;
    let text = serde_json::to_string_pretty(&cert)? + "\n";
    crate::solve::write_cert::write_atomic(&paths.cert, text.as_bytes())
        .with_context(|| format!("cannot write {}", paths.cert.display()))
}
