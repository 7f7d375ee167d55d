//! The paper's Algorithm 1 ("Sample-based RL training loop"): iid uniform batches over the
//! ROI, for every state and action the Euler step x+ = x + dt f(x, u) (clamped to the ROI, as
//! the grid baseline clamps its feet), the one-step cost w h(x), the TD target
//! opt_u { w h(x) + gamma W_target(x+) } (opt = min, or max in avoid mode), the MSE loss, Adam,
//! and a soft target update with rate tau. Every iteration logs the TD loss and the HJB loss
//! mean (lambda W - opt_u { h + grad W . f })^2 at (a sub-batch of) the batch, the gradient by
//! candle's autodiff. Checkpoints hold everything the loop needs to continue bit for bit.

use super::config::TrainConfig;
use super::siren::{self, Siren};
use crate::format::model::HorizonModel;
use crate::format::model::ProblemModel;
use crate::format::problem_v1::{CostKind, Mode};
use anyhow::{bail, Context};
use candle_core::{Device, Tensor, Var};
use num_traits::ToPrimitive;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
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

/// The problem data the loop needs, in f64.
#[derive(Clone, Debug)]
pub struct Task {
    pub dim: usize,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub m: usize,
    pub actions: Vec<Vec<f64>>,
    pub dt: f64,
    pub lambda: f64,
    pub gamma: f64,
    pub w: f64,
    pub alpha: f64,
    pub radius: f64,
    pub coords: Vec<usize>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub avoid: bool,
    /// z = scale x + offset: the ROI mapped to [-1, 1]
    pub in_scale: Vec<f64>,
    pub in_offset: Vec<f64>,
}

fn f(q: &num_rational::BigRational) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

impl Task {
    /// The task of a validated problem: travel cost, infinite horizon.
    pub fn new(p: &ProblemModel) -> anyhow::Result<Task> {
        if p.cost.kind != CostKind::Travel {
            bail!("cost.kind: the TD trainer learns the travel-cost value");
        }
        if p.horizon != HorizonModel::Infinite {
            bail!("horizon: the TD trainer learns the stationary (infinite-horizon) value");
        }
        let (a, b) = p.linear();
        let lo: Vec<f64> = p.axes.iter().map(|x| f(&x.lo)).collect();
        let hi: Vec<f64> = p.axes.iter().map(|x| f(&x.hi)).collect();
        let (gamma, w) = crate::solve::discount(p);
        Ok(Task {
            dim: p.dim,
            a: a.iter().flatten().map(f).collect(),
            b: b.iter().flatten().map(f).collect(),
            m: p.control_dim,
            actions: p
                .actions
                .iter()
                .map(|u| u.iter().map(f).collect())
                .collect(),
            dt: f(&p.dt),
            lambda: f(&p.lambda),
            gamma,
            w,
            alpha: f(&p.cost.alpha),
            radius: f(&p.cost.radius),
            coords: p.cost.coords.clone(),
            in_scale: lo.iter().zip(&hi).map(|(l, h)| 2.0 / (h - l)).collect(),
            in_offset: lo
                .iter()
                .zip(&hi)
                .map(|(l, h)| -(h + l) / (h - l))
                .collect(),
            lo,
            hi,
            avoid: p.mode == Mode::Avoid,
        })
    }

    /// f(x, u) = A x + B u.
    pub fn field(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.dim) {
            let ax: f64 = (0..self.dim).map(|j| self.a[i * self.dim + j] * x[j]).sum();
            let bu: f64 = (0..self.m).map(|j| self.b[i * self.m + j] * u[j]).sum();
            *o = ax + bu;
        }
    }

    /// h(x) = alpha min(0, ||x_D|| - r).
    pub fn h(&self, x: &[f64]) -> f64 {
        let n = self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
        self.alpha * (n - self.radius).min(0.0)
    }

    fn better(&self, c: f64, best: f64) -> bool {
        if self.avoid {
            c > best
        } else {
            c < best
        }
    }

    fn map_in(&self, x: &[f64], out: &mut Vec<f32>) {
        for ((s, o), xk) in self.in_scale.iter().zip(&self.in_offset).zip(x) {
            out.push((s * xk + o) as f32);
        }
    }
}

/// Adam moments of one parameter tensor.
struct Moments {
    m: Tensor,
    v: Tensor,
}

/// Everything the loop carries from one iteration to the next.
struct State {
    net: Siren,
    target: Vec<(Tensor, Tensor)>,
    moments: Vec<(Moments, Moments)>,
    rng: ChaCha8Rng,
    iteration: u64,
}

fn zeros_like(t: &Tensor) -> candle_core::Result<Tensor> {
    t.zeros_like()
}

fn fresh(task: &Task, cfg: &TrainConfig, dev: &Device) -> anyhow::Result<State> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let net = Siren::init(&siren::widths(task.dim, &cfg.hidden), cfg.w0, &mut rng, dev)?;
    let target = net.snapshot()?;
    let moments = net
        .params
        .iter()
        .map(|(w, b)| {
            Ok((
                Moments {
                    m: zeros_like(w)?,
                    v: zeros_like(w)?,
                },
                Moments {
                    m: zeros_like(b)?,
                    v: zeros_like(b)?,
                },
            ))
        })
        .collect::<candle_core::Result<Vec<_>>>()?;
    Ok(State {
        net,
        target,
        moments,
        rng,
        iteration: 0,
    })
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

fn save_checkpoint(path: &Path, s: &State, cfg: &TrainConfig) -> anyhow::Result<()> {
    let mut named = Vec::new();
    for (k, ((w, b), (t, (mw, mb)))) in s
        .net
        .params
        .iter()
        .zip(s.target.iter().zip(&s.moments))
        .enumerate()
    {
        named.push((format!("value.{k}.weight"), w.as_tensor().clone()));
        named.push((format!("value.{k}.bias"), b.as_tensor().clone()));
        named.push((format!("target.{k}.weight"), t.0.clone()));
        named.push((format!("target.{k}.bias"), t.1.clone()));
        named.push((format!("m.{k}.weight"), mw.m.clone()));
        named.push((format!("v.{k}.weight"), mw.v.clone()));
        named.push((format!("m.{k}.bias"), mb.m.clone()));
        named.push((format!("v.{k}.bias"), mb.v.clone()));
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

fn load_checkpoint(path: &Path, cfg: &TrainConfig, dev: &Device) -> anyhow::Result<State> {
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
    let mut params = Vec::new();
    let mut target = Vec::new();
    let mut moments = Vec::new();
    for k in 0..layers {
        params.push((
            Var::from_tensor(&get(format!("value.{k}.weight"))?)?,
            Var::from_tensor(&get(format!("value.{k}.bias"))?)?,
        ));
        target.push((
            get(format!("target.{k}.weight"))?,
            get(format!("target.{k}.bias"))?,
        ));
        moments.push((
            Moments {
                m: get(format!("m.{k}.weight"))?,
                v: get(format!("v.{k}.weight"))?,
            },
            Moments {
                m: get(format!("m.{k}.bias"))?,
                v: get(format!("v.{k}.bias"))?,
            },
        ));
    }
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
        net: Siren { params, w0: cfg.w0 },
        target,
        moments,
        rng,
        iteration,
    })
}

fn adam_update(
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
    let start = std::time::Instant::now();
    let (d, na, n) = (task.dim, task.actions.len(), cfg.batch);
    let mut x = vec![0.0f64; n * d];
    let mut fx = vec![0.0f64; d];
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
        let zt = Tensor::from_vec(z, (n, d), &dev)?;
        // 2-3. for every action: x+ = clamp(x + dt f(x, u)); W_target at all of them in one
        //      batch (actions stacked)
        let mut next = Vec::with_capacity(na * n * d);
        let mut y = vec![0.0; d];
        for u in &task.actions {
            for i in 0..n {
                let xi = &x[i * d..(i + 1) * d];
                task.field(xi, u, &mut fx);
                for k in 0..d {
                    y[k] = (xi[k] + task.dt * fx[k]).clamp(task.lo[k], task.hi[k]);
                }
                task.map_in(&y, &mut next);
            }
        }
        let nt = Tensor::from_vec(next, (na * n, d), &dev)?;
        let wt = siren::to_vec(&siren::forward(&s.target, cfg.w0, &nt)?)?;
        let mut targets = vec![0.0f64; n];
        for a in 0..na {
            for i in 0..n {
                let c =
                    task.w * task.h(&x[i * d..(i + 1) * d]) + task.gamma * f64::from(wt[a * n + i]);
                if a == 0 || task.better(c, targets[i]) {
                    targets[i] = c;
                }
            }
        }
        let target: Vec<f32> = targets.iter().map(|&t| t as f32).collect();
        let target = Tensor::from_vec(target, (n, 1), &dev)?;
        // 4. MSE loss, Adam
        let pred = s.net.forward(&zt)?;
        let loss = (&pred - &target)?.sqr()?.mean_all()?;
        let td_loss = f64::from(loss.to_scalar::<f32>()?);
        let grads = loss.backward()?;
        let lr = cfg.lr
            * cfg
                .lr_decay
                .powi(i32::try_from(it / cfg.lr_decay_every.max(1)).unwrap_or(i32::MAX));
        for ((w, b), (mw, mb)) in s.net.params.iter().zip(s.moments.iter_mut()) {
            if let Some(g) = grads.get(w.as_tensor()) {
                adam_update(w, g, mw, lr, it, cfg.adam)?;
            }
            if let Some(g) = grads.get(b.as_tensor()) {
                adam_update(b, g, mb, lr, it, cfg.adam)?;
            }
        }
        // 5. the HJB monitor on a prefix of the batch (before this step's update of W is
        //    visible: pred belongs to the same parameters as the TD loss)
        let hjb_loss = hjb_monitor(task, &s.net, &x, &zt, &pred)?;
        // 6. target update
        let hard = cfg.hard_update_every.is_some_and(|h| h > 0 && it % h == 0);
        for ((tw, tb), (w, b)) in s.target.iter_mut().zip(&s.net.params) {
            if hard {
                *tw = w.as_tensor().copy()?;
                *tb = b.as_tensor().copy()?;
            } else {
                *tw = ((w.as_tensor() * cfg.tau)? + (&*tw * (1.0 - cfg.tau))?)?;
                *tb = ((b.as_tensor() * cfg.tau)? + (&*tb * (1.0 - cfg.tau))?)?;
            }
        }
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
        params: s.net.snapshot()?,
    })
}

/// mean over the first [`HJB_SAMPLES`] states of (lambda W - opt_u { h + grad W . f })^2.
fn hjb_monitor(
    task: &Task,
    net: &Siren,
    x: &[f64],
    zt: &Tensor,
    pred: &Tensor,
) -> anyhow::Result<f64> {
    let d = task.dim;
    let n = zt.dims()[0].min(HJB_SAMPLES);
    let zs = Var::from_tensor(&zt.narrow(0, 0, n)?)?;
    let out = net.forward(zs.as_tensor())?.sum_all()?;
    let g = out.backward()?;
    let Some(gz) = g.get(zs.as_tensor()) else {
        bail!("no input gradient");
    };
    let gz = siren::to_vec(gz)?;
    let wv = siren::to_vec(&pred.narrow(0, 0, n)?)?;
    let mut fx = vec![0.0; d];
    let mut acc = 0.0;
    for i in 0..n {
        let xi = &x[i * d..(i + 1) * d];
        let mut best = 0.0;
        for (a, u) in task.actions.iter().enumerate() {
            task.field(xi, u, &mut fx);
            // grad_x W = grad_z W * scale (z = scale x + offset)
            let dot: f64 = (0..d)
                .map(|k| f64::from(gz[i * d + k]) * task.in_scale[k] * fx[k])
                .sum();
            let c = task.h(xi) + dot;
            if a == 0 || task.better(c, best) {
                best = c;
            }
        }
        let r = task.lambda * f64::from(wv[i]) - best;
        acc += r * r;
    }
    Ok(acc / n as f64)
}

/// Draws an iid uniform sample of `n` states of the ROI (for dense residual estimates).
pub fn uniform_states(task: &Task, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * task.dim)
        .map(|j| {
            let k = j % task.dim;
            rng.random_range(task.lo[k]..=task.hi[k])
        })
        .collect()
}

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
/// |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }| (f64).
pub fn sampled_gradient_terms(task: &Task, net: &super::eval::Net, states: &[f64]) -> (f64, f64) {
    let d = task.dim;
    let mut fx = vec![0.0; d];
    let (mut lip, mut hjb) = (0.0f64, 0.0f64);
    for x in states.chunks_exact(d) {
        let (v, g) = net.value_grad(x);
        lip = lip.max(g.iter().map(|v| v.abs()).sum());
        let mut best = 0.0;
        for (a, u) in task.actions.iter().enumerate() {
            task.field(x, u, &mut fx);
            let c = task.h(x) + g.iter().zip(&fx).map(|(a, b)| a * b).sum::<f64>();
            if a == 0 || task.better(c, best) {
                best = c;
            }
        }
        hjb = hjb.max((task.lambda * v - best).abs());
    }
    (lip, hjb)
}

/// max over `states` of |W(x) - opt_u { w h(x) + gamma W(clamp(x + dt f(x, u))) }| (f64).
pub fn sampled_residual(task: &Task, net: &super::eval::Net, states: &[f64]) -> f64 {
    let d = task.dim;
    let mut fx = vec![0.0; d];
    let mut y = vec![0.0; d];
    let mut worst: f64 = 0.0;
    for x in states.chunks_exact(d) {
        let mut best = 0.0;
        for (a, u) in task.actions.iter().enumerate() {
            task.field(x, u, &mut fx);
            for k in 0..d {
                y[k] = (x[k] + task.dt * fx[k]).clamp(task.lo[k], task.hi[k]);
            }
            let c = task.w * task.h(x) + task.gamma * net.value(&y);
            if a == 0 || task.better(c, best) {
                best = c;
            }
        }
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
