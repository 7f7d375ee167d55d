//! The paper's Algorithm 1 ("Sample-based RL training loop"): iid uniform batches over the
//! ROI, each through one TD step ([`super::td_step`]: the clamped Euler step of every state
//! and action, the TD target, the MSE loss, Adam, the soft target update, the HJB monitor),
//! every iteration logged (TD loss, HJB loss, learning rate, seconds). Checkpoints hold
//! everything the loop needs to continue bit for bit.

use super::backprop::Passes;
pub use super::certify::{sampled_gradient_terms, sampled_residual, write_certificate, NetClaims};
pub use super::checkpoint::safetensors_bytes;
use super::checkpoint::{fresh, load_checkpoint, save_checkpoint};
use super::config::TrainConfig;
use super::siren;
pub use super::task::{uniform_states, Task};
use super::td_step::td_step;
pub use super::td_step::{Replay, HJB_SAMPLES};
use anyhow::{bail, Context};
use candle_core::{Device, Tensor};
use rand::Rng;
use std::path::{Path, PathBuf};

/// One row of the training log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    pub iteration: u64,
    pub td_loss: f64,
    pub hjb_loss: f64,
    pub lr: f64,
    pub seconds: f64,
}

/// Paths of a run: STEM.safetensors, STEM.cert.json, STEM.train.csv, STEM.ckpt.safetensors.
pub struct RunPaths {
    pub cert: PathBuf,
    pub weights: PathBuf,
    pub log: PathBuf,
    pub checkpoint: PathBuf,
    pub stem: String,
}

impl RunPaths {
    /// The paths beside the certificate `cert` (`DIR/NAME.cert.json`).
    pub fn new(cert: &Path) -> RunPaths {
        let name = cert
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "net".into());
        let stem = name
            .strip_suffix(".cert.json")
            .or_else(|| name.strip_suffix(".json"))
            .unwrap_or(&name)
            .to_string();
        let dir = cert.parent().map(Path::to_path_buf).unwrap_or_default();
        RunPaths {
            cert: cert.to_path_buf(),
            weights: dir.join(format!("{stem}.safetensors")),
            log: dir.join(format!("{stem}.train.csv")),
            checkpoint: dir.join(format!("{stem}.ckpt.safetensors")),
            stem,
        }
    }
}

/// What a finished run reports.
pub struct Summary {
    pub iterations: u64,
    pub seconds: f64,
    pub last: Option<LogRow>,
    pub params: Vec<(Tensor, Tensor)>,
}

fn read_log(path: &Path, upto: u64) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter(|l| {
            l.split(',')
                .next()
                .and_then(|i| i.parse::<u64>().ok())
                .is_some_and(|i| i <= upto)
        })
        .map(str::to_string)
        .collect()
}

const LOG_HEADER: &str = "iteration,td_loss,hjb_loss,lr,seconds";

/// Trains; writes the checkpoint every `cfg.checkpoint_every` iterations and the log; returns
/// the final parameters. `resume`: continue from the checkpoint if there is one.
pub fn train(
    task: &Task,
    cfg: &TrainConfig,
    paths: &RunPaths,
    resume: bool,
    progress: &dyn Fn(&LogRow),
) -> anyhow::Result<Summary> {
    if cfg.batch == 0 || cfg.hidden.is_empty() || cfg.hidden.contains(&0) {
        bail!("--config: batch and every hidden width must be positive");
    }
    let dev = Device::Cpu;
    let mut s = if resume && paths.checkpoint.exists() {
        load_checkpoint(&paths.checkpoint, cfg, &dev)?
    } else {
        fresh(task, cfg, &dev)?
    };
    let mut log_lines = if s.iteration > 0 {
        read_log(&paths.log, s.iteration)
    } else {
        Vec::new()
    };
    let widths = siren::widths(task.dim, &cfg.hidden);
    let groups = [&s.net, &s.target, &s.moments.m, &s.moments.v];
    if !groups.iter().all(|p| p.has_widths(&widths)) {
        bail!(
            "{}: the checkpoint's tensors do not have the widths {widths:?}",
            paths.checkpoint.display()
        );
    }
    let mut passes = Passes::new(&s.net, cfg.w0);
    let start = std::time::Instant::now();
    let (d, n) = (task.dim, cfg.batch);
    let mut x = vec![0.0f64; n * d];
    let mut last = None;
    while s.iteration < cfg.iterations {
        let it = s.iteration + 1;
        // 1. iid uniform batch over the ROI
        for i in 0..n {
            for k in 0..d {
                x[i * d + k] = s.rng.random_range(task.lo[k]..=task.hi[k]);
            }
        }
        let losses = td_step(task, cfg, &mut s, &mut passes, &x);
        s.iteration = it;
        let row = LogRow {
            iteration: it,
            td_loss: losses.td,
            hjb_loss: losses.hjb,
            lr: losses.lr,
            seconds: start.elapsed().as_secs_f64(),
        };
        log_lines.push(format!(
            "{},{:e},{:e},{:e},{:.3}",
            row.iteration, row.td_loss, row.hjb_loss, row.lr, row.seconds
        ));
        progress(&row);
        last = Some(row);
        if it % cfg.checkpoint_every.max(1) == 0 || it == cfg.iterations {
            save_checkpoint(&paths.checkpoint, &s, cfg)?;
            let text = format!("{LOG_HEADER}\n{}\n", log_lines.join("\n"));
            crate::solve::write_cert::write_atomic(&paths.log, text.as_bytes())
                .with_context(|| format!("cannot write {}", paths.log.display()))?;
        }
    }
    Ok(Summary {
        iterations: s.iteration,
        seconds: start.elapsed().as_secs_f64(),
        last,
        params: s.net.to_tensors(&dev)?,
    })
}

/// Points (x, y) of a curve.
pub type Curve = Vec<(f64, f64)>;

/// (iteration, TD loss) and (iteration, HJB loss) of a training log (STEM.train.csv).
pub fn read_curves(log: &Path) -> anyhow::Result<(Curve, Curve)> {
    let text =
        std::fs::read_to_string(log).with_context(|| format!("cannot read {}", log.display()))?;
    let (mut td, mut hjb) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line.split(',').filter_map(|c| c.parse().ok()).collect();
        let [it, a, b, ..] = v[..] else {
            bail!(
                "{}: line {}: expected iteration,td_loss,hjb_loss,...",
                log.display(),
                i + 1
            );
        };
        td.push((it, a));
        hjb.push((it, b));
    }
    Ok((td, hjb))
}
