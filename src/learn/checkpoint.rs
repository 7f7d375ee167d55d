//! What the TD loop carries from one iteration to the next (`State`: the network, its target
//! copy, the Adam moments, the random stream, the iteration) and its checkpoint file, which
//! holds all of it so that a resumed run continues bit for bit.

use super::backprop::Params;
use super::config::TrainConfig;
use super::optimizer::Moments;
use super::siren::{self, Siren};
use super::task::Task;
use anyhow::{bail, Context};
use candle_core::{Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;

/// Everything the loop carries from one iteration to the next.
pub(super) struct State {
    pub(super) net: Params,
    pub(super) target: Params,
    pub(super) moments: Moments,
    pub(super) rng: ChaCha8Rng,
    pub(super) iteration: u64,
}

pub(super) fn fresh(task: &Task, cfg: &TrainConfig, dev: &Device) -> anyhow::Result<State> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let init = Siren::init(&siren::widths(task.dim, &cfg.hidden), cfg.w0, &mut rng, dev)?;
    let net = Params::from_tensors(&init.snapshot()?)?;
    Ok(State {
        target: net.clone(),
        moments: Moments {
            m: net.zeros_like(),
            v: net.zeros_like(),
        },
        net,
        rng,
        iteration: 0,
    })
}

fn tensor_bytes(t: &Tensor) -> anyhow::Result<(Vec<usize>, Vec<u8>)> {
    let v = siren::to_vec(t)?;
    Ok((
        t.dims().to_vec(),
        v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    ))
}

/// Serializes named f32 tensors (and metadata) as safetensors bytes.
pub fn safetensors_bytes(
    named: &[(String, Tensor)],
    meta: Option<HashMap<String, String>>,
) -> anyhow::Result<Vec<u8>> {
    let owned: Vec<(String, Vec<usize>, Vec<u8>)> = named
        .iter()
        .map(|(n, t)| {
            let (s, b) = tensor_bytes(t)?;
            Ok((n.clone(), s, b))
        })
        .collect::<anyhow::Result<_>>()?;
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = owned
        .iter()
        .map(|(n, s, b)| {
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b)
                .map(|v| (n.clone(), v))
                .map_err(|e| anyhow::anyhow!("tensor {n}: {e}"))
        })
        .collect::<anyhow::Result<_>>()?;
    safetensors::serialize(views, meta).map_err(|e| anyhow::anyhow!("safetensors: {e}"))
}

fn read_tensors(
    bytes: &[u8],
    dev: &Device,
) -> anyhow::Result<(HashMap<String, Tensor>, HashMap<String, String>)> {
    let (_, meta) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| anyhow::anyhow!("checkpoint: {e}"))?;
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| anyhow::anyhow!("checkpoint: {e}"))?;
    let mut out = HashMap::new();
    for (name, view) in st.tensors() {
        let vals: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.insert(name, Tensor::from_vec(vals, view.shape(), dev)?);
    }
    Ok((out, meta.metadata().clone().unwrap_or_default()))
}

pub(super) fn save_checkpoint(path: &Path, s: &State, cfg: &TrainConfig) -> anyhow::Result<()> {
    let dev = Device::Cpu;
    let mut named = Vec::new();
    let groups = [
        ("value", &s.net),
        ("target", &s.target),
        ("m", &s.moments.m),
        ("v", &s.moments.v),
    ];
    for (prefix, p) in groups {
        for (k, (w, b)) in p.to_tensors(&dev)?.into_iter().enumerate() {
            named.push((format!("{prefix}.{k}.weight"), w));
            named.push((format!("{prefix}.{k}.bias"), b));
        }
    }
    let meta = HashMap::from([
        ("iteration".to_string(), s.iteration.to_string()),
        ("rng_word_pos".to_string(), s.rng.get_word_pos().to_string()),
        ("config".to_string(), serde_json::to_string(cfg)?),
    ]);
    let bytes = safetensors_bytes(&named, Some(meta))?;
    crate::solve::write_cert::write_atomic(path, &bytes)
        .with_context(|| format!("cannot write {}", path.display()))
}

pub(super) fn load_checkpoint(
    path: &Path,
    cfg: &TrainConfig,
    dev: &Device,
) -> anyhow::Result<State> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (t, meta) = read_tensors(&bytes, dev)?;
    let saved: TrainConfig = serde_json::from_str(meta.get("config").map_or("", String::as_str))
        .context("checkpoint: config")?;
    // the iteration budget may grow on resume; every other setting must match
    let same = TrainConfig {
        iterations: cfg.iterations,
        ..saved.clone()
    };
    if &same != cfg {
        bail!(
            "{}: the checkpoint was written with other settings ({})",
            path.display(),
            serde_json::to_string(&saved).unwrap_or_default()
        );
    }
    let get = |n: String| -> anyhow::Result<Tensor> {
        t.get(&n)
            .cloned()
            .with_context(|| format!("checkpoint: missing {n}"))
    };
    let layers = cfg.hidden.len() + 1;
    let group = |prefix: &str| -> anyhow::Result<Params> {
        let pairs = (0..layers)
            .map(|k| {
                Ok((
                    get(format!("{prefix}.{k}.weight"))?,
                    get(format!("{prefix}.{k}.bias"))?,
                ))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(Params::from_tensors(&pairs)?)
    };
    let (net, target) = (group("value")?, group("target")?);
    let moments = Moments {
        m: group("m")?,
        v: group("v")?,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let pos: u128 = meta
        .get("rng_word_pos")
        .and_then(|p| p.parse().ok())
        .context("checkpoint: rng_word_pos")?;
    rng.set_word_pos(pos);
    let iteration = meta
        .get("iteration")
        .and_then(|p| p.parse().ok())
        .context("checkpoint: iteration")?;
    Ok(State {
        net,
        target,
        moments,
        rng,
        iteration,
    })
}
