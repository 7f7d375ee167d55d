//! `hjrl train`, `hjrl compare` and `hjrl plot-losses` (the binary parses arguments only).

use super::config::TrainConfig;
use super::eval::Net;
use super::train::{self, NetClaims, RunPaths, Task};
use crate::experiment::plot;
use crate::format::limits::Limits;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Problem;
use crate::solve::write_cert::{dec_above, write_atomic};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Options of `hjrl train`.
pub struct TrainOptions {
    pub output: PathBuf,
    pub config: TrainConfig,
    pub resume: bool,
    pub quiet: bool,
    pub zero_tolerance: Option<crate::format::decimal::Dec>,
    pub max_sign_mismatches: Option<u64>,
    /// Run `hjrl prove` on the written certificate (its hints); off for runs that only
    /// record losses (`hjrl experiment lambda-sweep`, `highdim`) or `hjrl train --no-prove`.
    pub prove: bool,
}

/// States sampled for the trainer's residual estimate (2D; 4,000 above 2D, where each
/// evaluation is far costlier).
const RESIDUAL_SAMPLES: usize = 20_000;
const RESIDUAL_SAMPLES_HIGHDIM: usize = 4_000;

/// Grids with at most this many nodes are sampled node by node too (the residual of a
/// network often peaks at the cost's kinks, e.g. the target's center, which are nodes).
const GRID_SAMPLE_CAP: usize = 250_000;

/// The problem grid's nodes as flat states (none when there are more than `cap`).
fn grid_nodes(model: &ProblemModel, cap: usize) -> Vec<f64> {
    use num_traits::ToPrimitive;
    let axes: Vec<Vec<f64>> = model
        .axes
        .iter()
        .map(|a| {
            let (lo, hi) = (a.lo.to_f64().unwrap_or(0.0), a.hi.to_f64().unwrap_or(0.0));
            let n = a.nodes.max(2);
            (0..n)
                .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
                .collect()
        })
        .collect();
    let count = axes
        .iter()
        .try_fold(1usize, |acc, a| acc.checked_mul(a.len()));
    if count.is_none_or(|c| c > cap) {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut idx = vec![0usize; axes.len()];
    'all: loop {
        out.extend(idx.iter().zip(&axes).map(|(&i, a)| a[i]));
        for k in (0..axes.len()).rev() {
            idx[k] += 1;
            if idx[k] < axes[k].len() {
                continue 'all;
            }
            idx[k] = 0;
        }
        break;
    }
    out
}

/// Trains a network for `problem` and writes its certificate. Returns a one-line summary.
pub fn run_train(
    problem: &Problem,
    model: &ProblemModel,
    o: &TrainOptions,
) -> anyhow::Result<String> {
    let task = Task::new(model)?;
    let paths = RunPaths::new(&o.output);
    if let Some(dir) = o.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let bar = if o.quiet || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(o.config.iterations);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} train [{bar:30}] {pos}/{len} it  {msg}  {elapsed}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    let progress = |r: &train::LogRow| {
        bar.set_position(r.iteration);
        bar.set_message(format!("TD {:.3e}  HJB {:.3e}", r.td_loss, r.hjb_loss));
    };
    let summary = train::train(&task, &o.config, &paths, o.resume, &progress)?;
    bar.finish_and_clear();
    // the trained network through the same description the certificate gives it
    let claims_stub = NetClaims {
        modulus: modulus(task.gamma),
        residual: dec_above(0.0),
        sampled_residual: 0.0,
        zero_tolerance: o.zero_tolerance.clone(),
        max_sign_mismatches: o.max_sign_mismatches,
        lipschitz: None,
        hjb_residual: None,
    };
    let stats = |claims: &NetClaims| {
        serde_json::json!({
            "method": "td_siren", "config": o.config, "iterations": summary.iterations,
            "train_seconds": summary.seconds,
            "final_td_loss": summary.last.as_ref().map(|r| r.td_loss),
            "final_hjb_loss": summary.last.as_ref().map(|r| r.hjb_loss),
            "sampled_residual": claims.sampled_residual,
            "residual_samples": if task.dim <= 2 { RESIDUAL_SAMPLES } else { RESIDUAL_SAMPLES_HIGHDIM },
            "residual_samples_plus_grid_nodes": true,
        })
    };
    train::write_certificate(
        problem,
        &task,
        &o.config,
        &summary.params,
        &paths,
        &claims_stub,
        stats(&claims_stub),
    )?;
    let net = load_net(&paths.cert)?;
    let samples = if task.dim <= 2 {
        RESIDUAL_SAMPLES
    } else {
        RESIDUAL_SAMPLES_HIGHDIM
    };
    let mut states = train::uniform_states(&task, samples, o.config.seed ^ 0x5eed);
    states.extend(grid_nodes(model, GRID_SAMPLE_CAP));
    let sampled = train::sampled_residual(&task, &net, &states);
    // the gradient terms at the uniform samples only (a backward pass each)
    let uniform = samples * task.dim;
    let (lip, hjb) =
        train::sampled_gradient_terms(&task, &net, &states[..uniform.min(states.len())]);
    let claims = NetClaims {
        residual: dec_above(1.5 * sampled),
        sampled_residual: sampled,
        lipschitz: Some(dec_above(1.25 * lip)),
        hjb_residual: (model.cost.kind == crate::format::problem_v1::CostKind::Travel)
            .then(|| dec_above(2.0 * hjb)),
        ..claims_stub
    };
    train::write_certificate(
        problem,
        &task,
        &o.config,
        &summary.params,
        &paths,
        &claims,
        stats(&claims),
    )?;
    // the hints of every claim (the checker never searches for them)
    // a claim the searches stop short of is raised to what they prove, and said so
    let mut raised = String::new();
    if o.prove {
        let opts = crate::prove::ProveOptions {
            raise_unreached: true,
            ..Default::default()
        };
        let proved = crate::prove::prove(
            &paths.cert,
            &opts,
            &crate::format::limits::Limits::default(),
        )
        .map_err(|e| anyhow::anyhow!("hjrl prove {}: {e}", paths.cert.display()))?;
        for u in &proved.unreached {
            let c = &u.change;
            raised.push_str(&format!(
                "\nraised: {} {} -> {} (the sampled estimate's claim was not reached: {}; the bound its hint proves)",
                c.name,
                c.old.as_deref().unwrap_or("(none)"),
                c.new,
                u.reason()
            ));
        }
    }
    Ok(format!(
        "trained {} iterations in {:.1} s ({}); sampled residual {:.3e}, max ||grad W||_1 {lip:.4}, HJB residual {hjb:.3e}; wrote {} ({}, {}){raised}",
        summary.iterations,
        summary.seconds,
        summary.last.as_ref().map_or(
            "no step this run: resumed at the last iteration".to_string(),
            |r| format!("TD loss {:.3e}, HJB loss {:.3e}", r.td_loss, r.hjb_loss)
        ),
        sampled,
        paths.cert.display(),
        paths.weights.display(),
        paths.log.display()
    ))
}

fn modulus(gamma: f64) -> crate::format::decimal::Dec {
    if gamma >= 1.0 {
        crate::format::decimal::Dec::literal("1")
    } else {
        dec_above(gamma.next_up())
    }
}

/// Reads a network certificate through the checker's integrity path (hash, shapes).
pub fn load_net(cert: &Path) -> anyhow::Result<Net> {
    let loaded = crate::verify::checks::integrity::load(cert, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let net = loaded
        .network
        .as_ref()
        .with_context(|| format!("{}: not a network certificate", cert.display()))?;
    Ok(Net::new(net))
}

/// `hjrl compare`: max and mean |W - V| over the grid's nodes, and the three heatmaps.
pub fn run_compare(
    net_cert: &Path,
    grid_cert: &Path,
    json: Option<&Path>,
    plots: Option<&Path>,
) -> anyhow::Result<String> {
    let net = load_net(net_cert)?;
    let grid = crate::verify::checks::integrity::load(grid_cert, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    if grid.network.is_some() {
        anyhow::bail!(
            "{}: the second certificate must hold a grid",
            grid_cert.display()
        );
    }
    let shape = grid.problem.shape();
    let f = |q: &num_rational::BigRational| num_traits::ToPrimitive::to_f64(q).unwrap_or(f64::NAN);
    let lo: Vec<f64> = grid.problem.axes.iter().map(|a| f(&a.lo)).collect();
    let h: Vec<f64> = grid.problem.axes.iter().map(|a| f(&a.spacing())).collect();
    let n = grid.values.len();
    let mut learned = Vec::with_capacity(n);
    let mut x = vec![0.0; shape.len()];
    for flat in 0..n {
        let mut r = flat;
        for k in (0..shape.len()).rev() {
            x[k] = lo[k] + (r % shape[k]) as f64 * h[k];
            r /= shape[k];
        }
        learned.push(net.value(&x));
    }
    let err: Vec<f64> = learned
        .iter()
        .zip(&grid.values)
        .map(|(w, v)| (w - v).abs())
        .collect();
    let max = err.iter().fold(0.0f64, |a, &b| a.max(b));
    let mean = err.iter().sum::<f64>() / n.max(1) as f64;
    if let Some(p) = json {
        let v = serde_json::json!({"max_abs_err": max, "mean_abs_err": mean, "nodes": n});
        write_atomic(p, (serde_json::to_string_pretty(&v)? + "\n").as_bytes())
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let (Some(dir), 2) = (plots, shape.len()) {
        std::fs::create_dir_all(dir)?;
        let ext = (
            lo[0],
            lo[0] + h[0] * (shape[0] - 1) as f64,
            lo[1],
            lo[1] + h[1] * (shape[1] - 1) as f64,
        );
        let labels = ("x1", "x2");
        plot::heatmap(
            &dir.join("pde_value.png"),
            "PDE value V (grid)",
            (shape[0], shape[1]),
            &grid.values,
            ext,
            labels,
            &[],
        )?;
        plot::heatmap(
            &dir.join("learned_value.png"),
            "learned value W (network)",
            (shape[0], shape[1]),
            &learned,
            ext,
            labels,
            &[],
        )?;
        plot::heatmap(
            &dir.join("error.png"),
            &format!("|W - V| (max {max:.4}, mean {mean:.4})"),
            (shape[0], shape[1]),
            &err,
            ext,
            labels,
            &[],
        )?;
    }
    Ok(format!(
        "max |W - V| = {max:.4}, mean |W - V| = {mean:.4} over {n} nodes"
    ))
}

/// `hjrl plot-losses`: the TD and HJB loss curves of a training log as a PNG.
pub fn run_plot_losses(log: &Path, out: &Path) -> anyhow::Result<String> {
    let (td, hjb) = train::read_curves(log)?;
    plot::loss_curves(
        out,
        &format!("training losses: {}", log.display()),
        &[("TD loss", td), ("HJB loss", hjb)],
    )?;
    Ok(format!("wrote {}", out.display()))
}
