//! One TD step of the paper's Algorithm 1 on a given batch: for every state and action the
//! Euler step x+ = x + dt f(x, u) (clamped to the ROI, as the grid baseline clamps its feet),
//! the one-step cost w h(x), the TD target opt_u { w h(x) + gamma W_target(x+) } (opt = min,
//! or max in avoid mode), the MSE loss, Adam, the soft (or periodic hard) target update with
//! rate tau, and the HJB monitor mean (lambda W - opt_u { h + grad W . f })^2 on a prefix of
//! the batch, from the parameters of the TD loss. [`Replay`] runs steps on batches the caller
//! gives (the side-by-side bench replays them in PyTorch).

use super::backprop::Passes;
use super::checkpoint::{fresh, State};
use super::config::TrainConfig;
use super::optimizer::{adam_update, soft_update};
use super::task::Task;
use candle_core::{Device, Tensor};

/// States of the HJB monitor per iteration (a prefix of the batch).
pub const HJB_SAMPLES: usize = 1024;

/// What one step logs.
pub(super) struct StepLosses {
    pub(super) td: f64,
    pub(super) hjb: f64,
    pub(super) lr: f64,
}

/// One TD step on the batch `x` (row-major states); advances `s.iteration`'s successor's
/// parameters, moments and target (the caller sets `s.iteration`).
pub(super) fn td_step(
    task: &Task,
    cfg: &TrainConfig,
    s: &mut State,
    passes: &mut Passes,
    x: &[f64],
) -> StepLosses {
    let it = s.iteration + 1;
    let d = task.dim;
    let n = x.len() / d;
    let mut z = Vec::with_capacity(n * d);
    for xi in x.chunks_exact(d) {
        task.map_in(xi, &mut z);
    }
    // W_target at the next states of every action, in one batch (actions stacked)
    let wt = passes.values(&s.target, &next_states(task, x));
    let mut targets = vec![0.0f32; n];
    for (i, t) in targets.iter_mut().enumerate() {
        let wh = task.w * task.h(&x[i * d..(i + 1) * d]);
        *t = task.game(|a| wh + task.gamma * f64::from(wt[a * n + i])) as f32;
    }
    // the loss, its gradient, and W and grad_z W at the HJB prefix, from one forward pass
    let step = passes.td_gradient(&s.net, &z, &targets, HJB_SAMPLES);
    let hjb = hjb_monitor(task, x, &step.values, &step.input_grad);
    let lr = cfg.lr
        * cfg
            .lr_decay
            .powi(i32::try_from(it / cfg.lr_decay_every.max(1)).unwrap_or(i32::MAX));
    adam_update(&mut s.net, &step.grad, &mut s.moments, lr, it, cfg.adam);
    let hard = cfg.hard_update_every.is_some_and(|h| h > 0 && it % h == 0);
    soft_update(&mut s.target, &s.net, if hard { 1.0 } else { cfg.tau });
    StepLosses {
        td: step.loss,
        hjb,
        lr,
    }
}

/// A fresh network of `cfg`, trained step by step on batches the caller draws (no files, no
/// log): the arithmetic of [`super::train::train`] without its sampling.
pub struct Replay {
    task: Task,
    cfg: TrainConfig,
    s: State,
    passes: Passes,
}

impl Replay {
    /// The network `train` would start from with these settings.
    pub fn new(task: &Task, cfg: &TrainConfig) -> anyhow::Result<Replay> {
        let s = fresh(task, cfg, &Device::Cpu)?;
        let passes = Passes::new(&s.net, cfg.w0);
        Ok(Replay {
            task: task.clone(),
            cfg: cfg.clone(),
            s,
            passes,
        })
    }

    /// The current parameters, (weight `[out, in]`, bias) per layer.
    pub fn params(&self) -> candle_core::Result<Vec<(Tensor, Tensor)>> {
        self.s.net.to_tensors(&Device::Cpu)
    }

    /// One step on the batch `x` (row-major states of the ROI): its (TD loss, HJB loss).
    pub fn step(&mut self, x: &[f64]) -> (f64, f64) {
        let l = td_step(&self.task, &self.cfg, &mut self.s, &mut self.passes, x);
        self.s.iteration += 1;
        (l.td, l.hjb)
    }
}

/// The network inputs of the Euler step x + dt f(x, u, d) (clamped, or wrapped on periodic
/// axes) of every state `x` (row-major) and every (control, disturbance) pair, pairs stacked
/// (`[pairs * n, dim]`).
fn next_states(task: &Task, x: &[f64]) -> Vec<f32> {
    let d = task.dim;
    let mut next = Vec::with_capacity(task.pairs.len() * x.len());
    let (mut fx, mut y) = (vec![0.0; d], vec![0.0; d]);
    for a in 0..task.pairs.len() {
        for xi in x.chunks_exact(d) {
            task.step(xi, a, &mut fx, &mut y);
            task.map_in(&y, &mut next);
        }
    }
    next
}

/// mean over the states of `values` (a prefix of the batch `x`) of
/// (lambda W - opt_u opp_d { h + grad W . f })^2, from W and grad_z W there.
fn hjb_monitor(task: &Task, x: &[f64], values: &[f32], grad_z: &[f32]) -> f64 {
    let d = task.dim;
    let n = values.len();
    let mut fx = vec![0.0; d];
    let mut acc = 0.0;
    for i in 0..n {
        let xi = &x[i * d..(i + 1) * d];
        let h = task.h(xi);
        let best = task.game(|a| {
            task.field(xi, a, &mut fx);
            // grad_x W = grad_z W * scale (z = scale x + offset)
            let dot: f64 = (0..d)
                .map(|k| f64::from(grad_z[i * d + k]) * task.in_scale[k] * fx[k])
                .sum();
            h + dot
        });
        let r = task.lambda * f64::from(values[i]) - best;
        acc += r * r;
    }
    acc / n.max(1) as f64
}
