//! The paper's Algorithm 1 ("Sample-based RL training loop"): iid uniform batches over the
//! ROI, for every state and action the Euler step x+ = x + dt f(x, u) (clamped to the ROI, as
//! the grid baseline clamps its feet), the one-step cost w h(x), the TD target
//! opt_u { w h(x) + gamma W_target(x+) } (opt = min, or max in avoid mode), the MSE loss, Adam,
//! and a soft target update with rate tau. Every iteration logs the TD loss and the HJB loss
//! mean (lambda W - opt_u { h + grad W . f })^2 at (a sub-batch of) the batch, the gradient by
//! candle's autodiff. Checkpoints hold everything the loop needs to continue bit for bit.

use super::backprop::Passes;
pub use super::certify::{sampled_gradient_terms, sampled_residual, write_certificate, NetClaims};
pub use super::checkpoint::safetensors_bytes;
use super::checkpoint::{fresh, load_checkpoint, save_checkpoint};
use super::config::TrainConfig;
use super::optimizer::{adam_update, soft_update};
use super::siren;
pub use super::task::{uniform_states, Task};
use anyhow::{bail, Context};
use candle_core::{Device, Tensor};
use rand::Rng;
use std::path::{Path, PathBuf};

/// States of the HJB monitor per iteration (a prefix of the batch).
pub const HJB_SAMPLES: usize = 1024;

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
    let (d, na, n) = (task.dim, task.actions.len(), cfg.batch);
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
        let mut z = Vec::with_capacity(n * d);
        for i in 0..n {
            task.map_in(&x[i * d..(i + 1) * d], &mut z);
        }
        // 2-3. for every action: x+ = clamp(x + dt f(x, u)); W_target at all of them in one
        //      batch (actions stacked)
        let wt = passes.values(&s.target, &next_states(task, &x));
        let mut targets = vec![0.0f32; n];
        for (i, t) in targets.iter_mut().enumerate() {
            let wh = task.w * task.h(&x[i * d..(i + 1) * d]);
            let mut best = 0.0;
            for a in 0..na {
                let c = wh + task.gamma * f64::from(wt[a * n + i]);
                if a == 0 || task.better(c, best) {
                    best = c;
                }
            }
            *t = best as f32;
        }
        // 4. MSE loss, Adam; 5. the HJB monitor on a prefix of the batch (W and its input
        //    gradient before this step's update, from the same forward pass)
        let step = passes.td_gradient(&s.net, &z, &targets, HJB_SAMPLES);
        let td_loss = step.loss;
        let hjb_loss = hjb_monitor(task, &x, &step.values, &step.input_grad);
        let lr = cfg.lr
            * cfg
                .lr_decay
                .powi(i32::try_from(it / cfg.lr_decay_every.max(1)).unwrap_or(i32::MAX));
        adam_update(&mut s.net, &step.grad, &mut s.moments, lr, it, cfg.adam);
        // 6. target update
        let hard = cfg.hard_update_every.is_some_and(|h| h > 0 && it % h == 0);
        soft_update(&mut s.target, &s.net, if hard { 1.0 } else { cfg.tau });
        s.iteration = it;
        let row = LogRow {
            iteration: it,
            td_loss,
            hjb_loss,
            lr,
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

/// The network inputs of the clamped Euler step x + dt f(x, u) of every state `x` (row-major)
/// and every action, actions stacked (`[actions * n, dim]`).
fn next_states(task: &Task, x: &[f64]) -> Vec<f32> {
    let d = task.dim;
    let mut next = Vec::with_capacity(task.actions.len() * x.len());
    let (mut fx, mut y) = (vec![0.0; d], vec![0.0; d]);
    for u in &task.actions {
        for xi in x.chunks_exact(d) {
            task.field(xi, u, &mut fx);
            for k in 0..d {
                y[k] = (xi[k] + task.dt * fx[k]).clamp(task.lo[k], task.hi[k]);
            }
            task.map_in(&y, &mut next);
        }
    }
    next
}

/// mean over the states of `values` (a prefix of the batch `x`) of
/// (lambda W - opt_u { h + grad W . f })^2, from W and grad_z W there.
fn hjb_monitor(task: &Task, x: &[f64], values: &[f32], grad_z: &[f32]) -> f64 {
    let d = task.dim;
    let n = values.len();
    let mut fx = vec![0.0; d];
    let mut acc = 0.0;
    for i in 0..n {
        let xi = &x[i * d..(i + 1) * d];
        let mut best = 0.0;
        for (a, u) in task.actions.iter().enumerate() {
            task.field(xi, u, &mut fx);
            // grad_x W = grad_z W * scale (z = scale x + offset)
            let dot: f64 = (0..d)
                .map(|k| f64::from(grad_z[i * d + k]) * task.in_scale[k] * fx[k])
                .sum();
            let c = task.h(xi) + dot;
            if a == 0 || task.better(c, best) {
                best = c;
            }
        }
        let r = task.lambda * f64::from(values[i]) - best;
        acc += r * r;
    }
    acc / n.max(1) as f64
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
