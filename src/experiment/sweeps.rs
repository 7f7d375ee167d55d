//! `hjrl experiment lambda-sweep` and `hjrl experiment highdim`: TD training runs whose loss
//! curves the paper shows (the lambda sensitivity of Stage II; the 4D and 6D integrators).

use super::plot;
use crate::format::decimal::Dec;
use crate::format::limits::Limits;
use crate::format::parse_json;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Problem;
use crate::learn::commands::{self, TrainOptions};
use crate::learn::config::TrainConfig;
use crate::learn::train::read_curves;
use crate::solve::write_cert;
use anyhow::Context;
use serde_json::json;
use std::path::{Path, PathBuf};

const STAGE2: &str = include_str!("../../certificates/problems/di2d-stage2.json");
const PDI4D: &str = include_str!("../../certificates/problems/pdi4d.json");
const CI6D: &str = include_str!("../../certificates/problems/ci6d.json");
const TRAIN_2D: &str = include_str!("../../certificates/training/stage2.json");
const TRAIN_4D: &str = include_str!("../../certificates/training/pdi4d.json");
const TRAIN_6D: &str = include_str!("../../certificates/training/ci6d.json");

/// The lambdas of the paper's sweep (appendix table "Reproducibility details for the 2D
/// lambda-sweep experiments").
pub const LAMBDAS: [&str; 5] = ["1", "1.5", "2", "2.5", "3"];

/// Iterations `highdim` runs by default (the paper's 10000 / 30000 take hours here: about
/// 0.5 s (4D) and 2.4 s (6D) per iteration on this 2-core machine).
pub const HIGHDIM_DEFAULT_ITERATIONS: u64 = 100;

fn preset(text: &str, what: &str) -> anyhow::Result<Problem> {
    parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("{what}: {e}"))
}

/// A training preset of certificates/training/.
pub fn training_preset(text: &str) -> anyhow::Result<TrainConfig> {
    parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("training preset: {e}"))
}

fn train_one(
    problem: &Problem,
    cfg: &TrainConfig,
    cert: &Path,
) -> anyhow::Result<serde_json::Value> {
    let model = ProblemModel::from_format(problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let t = std::time::Instant::now();
    commands::run_train(
        problem,
        &model,
        &TrainOptions {
            output: cert.to_path_buf(),
            config: cfg.clone(),
            resume: true,
            quiet: true,
            zero_tolerance: None,
            max_sign_mismatches: None,
            // only the loss curves are used
            prove: false,
        },
    )?;
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(cert)?)?;
    Ok(json!({
        "iterations": c["solver"]["iterations"], "train_seconds": c["solver"]["train_seconds"],
        "wall_seconds": t.elapsed().as_secs_f64(),
        "final_td_loss": c["solver"]["final_td_loss"], "final_hjb_loss": c["solver"]["final_hjb_loss"],
        "sampled_residual": c["solver"]["sampled_residual"],
    }))
}

fn write_json(path: &Path, v: &serde_json::Value) -> anyhow::Result<()> {
    write_cert::write_atomic(path, (serde_json::to_string_pretty(v)? + "\n").as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The lambda sweep: one Stage II training per lambda; TD-loss curves in one picture
/// (lambda_td_loss.png), HJB-loss curves in another, lambda_sweep.json.
pub fn lambda_sweep(
    out: &Path,
    cfg: Option<TrainConfig>,
    iterations: Option<u64>,
) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut cfg = match cfg {
        Some(c) => c,
        None => training_preset(TRAIN_2D)?,
    };
    if let Some(k) = iterations {
        cfg.iterations = k;
    }
    let mut runs = Vec::new();
    let (mut td_series, mut hjb_series) = (Vec::new(), Vec::new());
    for l in LAMBDAS {
        let mut p = preset(STAGE2, "di2d-stage2")?;
        p.lambda = Dec::parse(l).map_err(|e| anyhow::anyhow!("{e}"))?;
        let cert = out.join(format!("lambda-{l}.cert.json"));
        let mut r = train_one(&p, &cfg, &cert)?;
        r["lambda"] = json!(l);
        runs.push(r);
        let (td, hjb) = read_curves(&out.join(format!("lambda-{l}.train.csv")))?;
        td_series.push((format!("lambda = {l}"), td));
        hjb_series.push((format!("lambda = {l}"), hjb));
    }
    fn as_refs(s: &[(String, Vec<(f64, f64)>)]) -> Vec<(&str, Vec<(f64, f64)>)> {
        s.iter().map(|(n, v)| (n.as_str(), v.clone())).collect()
    }
    plot::loss_curves(
        &out.join("lambda_td_loss.png"),
        "TD loss, Stage II, lambda sweep",
        &as_refs(&td_series),
    )?;
    plot::loss_curves(
        &out.join("lambda_hjb_loss.png"),
        "HJB loss, Stage II, lambda sweep",
        &as_refs(&hjb_series),
    )?;
    let path = out.join("lambda_sweep.json");
    write_json(&path, &json!({"config": cfg, "runs": runs}))?;
    Ok(path)
}

/// The 4D and 6D integrators: TD and HJB loss curves (highdim_4d.png, highdim_6d.png) and
/// highdim.json. `paper_budget`: the appendix tables' iterations (10000 / 30000) instead of
/// [`HIGHDIM_DEFAULT_ITERATIONS`].
pub fn highdim(out: &Path, paper_budget: bool, iterations: Option<u64>) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut runs = Vec::new();
    for (name, problem, train) in [("4d", PDI4D, TRAIN_4D), ("6d", CI6D, TRAIN_6D)] {
        let p = preset(problem, name)?;
        let mut cfg = training_preset(train)?;
        if !paper_budget {
            cfg.iterations = HIGHDIM_DEFAULT_ITERATIONS;
        }
        if let Some(k) = iterations {
            cfg.iterations = k;
        }
        let cert = out.join(format!("highdim-{name}.cert.json"));
        let mut r = train_one(&p, &cfg, &cert)?;
        r["system"] = json!(name);
        r["config"] = json!(cfg);
        runs.push(r);
        let (td, hjb) = read_curves(&out.join(format!("highdim-{name}.train.csv")))?;
        plot::loss_curves(
            &out.join(format!("highdim_{name}.png")),
            &format!("{name} integrator: TD and HJB loss"),
            &[("TD loss", td), ("HJB loss", hjb)],
        )?;
    }
    let path = out.join("highdim.json");
    write_json(&path, &json!({"paper_budget": paper_budget, "runs": runs}))?;
    Ok(path)
}
