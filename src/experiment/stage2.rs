//! `hjrl experiment stage2`: the paper's Stage II (section "Stage II: HJB vs TD learning"):
//! the semi-Lagrangian grid and a TD-trained SIREN on the 201x201 double integrator
//! (dt 0.05, lambda 1), both certified and verified, compared node by node, and drawn.

use crate::format::limits::Limits;
use crate::format::parse_json;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Problem;
use crate::learn::commands::{self, TrainOptions};
use crate::learn::config::TrainConfig;
use crate::solve::{self, write_cert, SolveOptions};
use crate::verify;
use anyhow::Context;
use serde_json::json;
use std::path::PathBuf;

const STAGE2: &str = include_str!("../../certificates/problems/di2d-stage2.json");

/// Options of the experiment.
pub struct Options {
    pub out: PathBuf,
    pub config: TrainConfig,
}

fn verify_to(cert: &std::path::Path, report: &std::path::Path) -> anyhow::Result<String> {
    crate::prove::prove(cert, &Default::default(), &Limits::default())
        .map_err(|e| anyhow::anyhow!("hjrl prove {}: {e}", cert.display()))?;
    let opts = verify::Options {
        classify_all: true,
        ..Default::default()
    };
    let r = verify::run(cert, &opts).map_err(|e| anyhow::anyhow!("{e}"))?;
    let wire = r.to_wire();
    write_cert::write_atomic(
        report,
        (serde_json::to_string_pretty(&wire)? + "\n").as_bytes(),
    )?;
    Ok(format!("{:?}", wire.verdict))
}

/// Runs the experiment; writes everything into `o.out`; returns the path of stage2.json.
pub fn run(o: &Options) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let problem: Problem =
        parse_json(STAGE2.as_bytes()).map_err(|e| anyhow::anyhow!("preset: {e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    // the PDE grid (the paper's value iteration)
    let sol = solve::solve(&model, &SolveOptions::from_model(&model), &|_, _| {})?;
    let grid = o.out.join("grid.cert.json");
    write_cert::write_certificate(&grid, &problem, &sol, &write_cert::ClaimOptions::default())?;
    // the learned network
    let net = o.out.join("net.cert.json");
    let t = std::time::Instant::now();
    let line = commands::run_train(
        &problem,
        &model,
        &TrainOptions {
            output: net.clone(),
            config: o.config.clone(),
            resume: true,
            quiet: true,
            zero_tolerance: None,
            max_sign_mismatches: None,
            // `verify_to` proves it (once) before checking it
            prove: false,
        },
    )?;
    let train_wall = t.elapsed().as_secs_f64();
    let grid_verdict = verify_to(&grid, &o.out.join("grid.report.json"))?;
    let net_verdict = verify_to(&net, &o.out.join("net.report.json"))?;
    let cmp = o.out.join("compare.json");
    commands::run_compare(&net, &grid, Some(&cmp), Some(&o.out))?;
    commands::run_plot_losses(&o.out.join("net.train.csv"), &o.out.join("losses.png"))?;
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&cmp)?)?;
    let cert: serde_json::Value = serde_json::from_slice(&std::fs::read(&net)?)?;
    let summary = json!({
        "max_abs_err": c["max_abs_err"], "mean_abs_err": c["mean_abs_err"], "nodes": c["nodes"],
        "train_seconds": cert["solver"]["train_seconds"], "train_wall_seconds": train_wall,
        "iterations": cert["solver"]["iterations"], "config": o.config,
        "final_td_loss": cert["solver"]["final_td_loss"], "final_hjb_loss": cert["solver"]["final_hjb_loss"],
        "sampled_residual": cert["solver"]["sampled_residual"],
        "paper": {"max_abs_err": 0.1006, "mean_abs_err": 0.0215},
        "verdicts": {"grid": grid_verdict, "net": net_verdict},
        "train": line,
    });
    let path = o.out.join("stage2.json");
    write_cert::write_atomic(
        &path,
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    Ok(path)
}
