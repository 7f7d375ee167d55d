//! `hjrl experiment stage1`: the paper's Stage I (travel cost vs reach cost, 501x501 on
//! [-10,10]^2, T = 2), solved, verified, compared, and drawn.

use super::plot;
use crate::format::limits::Limits;
use crate::format::model::ProblemModel;
use crate::format::problem_v1::{Horizon, Problem};
use crate::format::report_v1::Report as WireReport;
use crate::format::{decimal::Dec, parse_json};
use crate::solve::{self, write_cert, SolveOptions};
use crate::verify;
use anyhow::Context;
use serde_json::json;
use std::path::PathBuf;

const TRAVEL: &str = include_str!("../../certificates/problems/di2d-stage1-T2.json");
const REACH: &str = include_str!("../../certificates/problems/di2d-stage1-T2-reach.json");

/// Options of the experiment.
pub struct Options {
    pub out: PathBuf,
    /// Override T (a decimal); dt must divide it.
    pub horizon: Option<String>,
    pub sign_depth: u32,
}

struct Run {
    values: Vec<f64>,
    report: WireReport,
    classes: Vec<i8>,
    seconds_solve: f64,
    seconds_verify: f64,
}

fn solve_and_verify(name: &str, text: &str, o: &Options) -> anyhow::Result<(Problem, Run)> {
    let mut problem: Problem =
        parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("preset {name}: {e}"))?;
    if let Some(t) = &o.horizon {
        problem.horizon =
            Horizon::Finite(Dec::parse(t).map_err(|e| anyhow::anyhow!("--horizon: {e}"))?);
    }
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let sol = solve::solve(&model, &SolveOptions::from_model(&model), &|_, _| {})?;
    let cert = o.out.join(format!("{name}.cert.json"));
    write_cert::write_certificate(&cert, &problem, &sol, &write_cert::ClaimOptions::default())
        .with_context(|| format!("cannot write {}", cert.display()))?;
    let t = std::time::Instant::now();
    let opts = verify::Options {
        limits: Limits::default(),
        threads: None,
        expected_problem: None,
        progress: false,
        sign_depth: o.sign_depth,
    };
    let report = verify::run(&cert, &opts).map_err(|e| anyhow::anyhow!("{e}"))?;
    let seconds_verify = t.elapsed().as_secs_f64();
    let wire = report.to_wire();
    write_cert::write_atomic(
        &o.out.join(format!("{name}.report.json")),
        (serde_json::to_string_pretty(&wire)? + "\n").as_bytes(),
    )?;
    let classes = report
        .cells
        .as_ref()
        .map(|c| c.1.clone())
        .unwrap_or_default();
    Ok((
        problem,
        Run {
            values: sol.values,
            report: wire,
            classes,
            seconds_solve: sol.seconds,
            seconds_verify,
        },
    ))
}

fn sign_counts(r: &WireReport) -> serde_json::Value {
    r.checks
        .iter()
        .find(|c| c.name == "sign")
        .map(|c| json!({"cells": c.cells, "area_fraction": c.area_fraction, "status": c.status}))
        .unwrap_or(serde_json::Value::Null)
}

/// Runs the experiment; writes everything into `o.out`.
pub fn run(o: &Options) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let (tp, travel) = solve_and_verify("travel", TRAVEL, o)?;
    let (_, reach) = solve_and_verify("reach", REACH, o)?;
    let axes = &tp.grid.axes;
    let (nx, ny) = (axes[0].nodes as usize, axes[1].nodes as usize);
    let f = |d: &Dec| d.as_str().parse::<f64>().unwrap_or(0.0);
    let extent = (
        f(&axes[0].lo),
        f(&axes[0].hi),
        f(&axes[1].lo),
        f(&axes[1].hi),
    );
    let horizon = match &tp.horizon {
        Horizon::Finite(t) => t.to_string(),
        Horizon::Infinite => "inf".into(),
    };
    // node sets
    let count = |p: &dyn Fn(usize) -> bool| (0..nx * ny).filter(|&i| p(i)).count();
    let v_neg = |i: usize| travel.values[i] < 0.0;
    let v_neg9 = |i: usize| travel.values[i] < -1e-9;
    let r_neg = |i: usize| reach.values[i] < 0.0;
    let iou = |a: &dyn Fn(usize) -> bool| {
        let inter = count(&|i| a(i) && r_neg(i));
        let union = count(&|i| a(i) || r_neg(i));
        (
            inter,
            union,
            inter as f64 / union.max(1) as f64,
            union - inter,
        )
    };
    let (i0, u0, iou0, sd0) = iou(&v_neg);
    let (i9, u9, iou9, sd9) = iou(&v_neg9);
    let summary = json!({
        "grid": [nx, ny], "roi": [extent.0, extent.1, extent.2, extent.3], "horizon": horizon,
        "nodes_travel_negative": count(&v_neg),
        "nodes_travel_below_minus_1e-9": count(&v_neg9),
        "nodes_reach_negative": count(&r_neg),
        "travel_negative_vs_reach_negative": {"intersection": i0, "union": u0, "iou": iou0, "symmetric_difference": sd0},
        "travel_below_minus_1e-9_vs_reach_negative": {"intersection": i9, "union": u9, "iou": iou9, "symmetric_difference": sd9},
        "checker": {"travel": sign_counts(&travel.report), "reach": sign_counts(&reach.report)},
        "verdicts": {"travel": travel.report.verdict, "reach": reach.report.verdict},
        "seconds": {"solve_travel": travel.seconds_solve, "solve_reach": reach.seconds_solve,
                     "verify_travel": travel.seconds_verify, "verify_reach": reach.seconds_verify},
    });
    write_cert::write_atomic(
        &o.out.join("stage1.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    let md = format!(
        "# Stage I: travel cost vs reach cost\n\nDouble integrator, {nx}x{ny} on [{}, {}] x [{}, {}], T = {horizon}, dt 0.05, r 0.5, alpha 1.\n\n\
| set | nodes |\n|---|---|\n| V < 0 (travel) | {} |\n| V < -1e-9 (travel) | {} |\n| R < 0 (reach) | {} |\n\n\
| comparison with R < 0 | intersection | union | IoU | symmetric difference |\n|---|---|---|---|---|\n\
| V < 0 | {i0} | {u0} | {iou0:.4} | {sd0} |\n| V < -1e-9 | {i9} | {u9} | {iou9:.4} | {sd9} |\n\n\
Checker (`sign`, cells of the grid): travel {}; reach {}.\n\nVerdicts: travel `{:?}`, reach `{:?}`.\n\n\
Pictures: reach_value.png, travel_value.png, travel_hist.png, cells_travel.png, cells_reach.png.\n",
        extent.0, extent.1, extent.2, extent.3,
        count(&v_neg), count(&v_neg9), count(&r_neg),
        sign_counts(&travel.report), sign_counts(&reach.report),
        travel.report.verdict, reach.report.verdict,
    );
    write_cert::write_atomic(&o.out.join("stage1.md"), md.as_bytes())?;
    // pictures
    let mut contour = Vec::new();
    let (hx, hy) = (
        (extent.1 - extent.0) / (nx - 1) as f64,
        (extent.3 - extent.2) / (ny - 1) as f64,
    );
    for i in 0..nx - 1 {
        for j in 0..ny - 1 {
            let c = [
                i * ny + j,
                (i + 1) * ny + j,
                i * ny + j + 1,
                (i + 1) * ny + j + 1,
            ];
            let neg = c.iter().filter(|&&k| reach.values[k] < 0.0).count();
            if neg > 0 && neg < 4 {
                contour.push((
                    extent.0 + (i as f64 + 0.5) * hx,
                    extent.2 + (j as f64 + 0.5) * hy,
                ));
            }
        }
    }
    let labels = ("x1 (position)", "x2 (velocity)");
    plot::heatmap(
        &o.out.join("reach_value.png"),
        &format!("reach-cost value R, T = {horizon} (black: R = 0)"),
        (nx, ny),
        &reach.values,
        extent,
        labels,
        &contour,
    )?;
    plot::heatmap(
        &o.out.join("travel_value.png"),
        &format!("travel-cost value V, T = {horizon} (black: R = 0)"),
        (nx, ny),
        &travel.values,
        extent,
        labels,
        &contour,
    )?;
    let inside: Vec<f64> = (0..nx * ny)
        .filter(|&i| r_neg(i))
        .map(|i| travel.values[i])
        .collect();
    plot::histogram(
        &o.out.join("travel_hist.png"),
        "travel-cost values where R < 0",
        &inside,
        60,
        "V",
    )?;
    for (name, run) in [("travel", &travel), ("reach", &reach)] {
        if run.classes.len() == (nx - 1) * (ny - 1) {
            plot::cell_map(
                &o.out.join(format!("cells_{name}.png")),
                &format!("hjrl-verify cell verdicts, {name} cost (dots: mismatches)"),
                (nx - 1, ny - 1),
                &run.classes,
                extent,
                &plot::mismatched_cells(&run.report),
            )?;
        }
    }
    Ok(o.out.join("stage1.md"))
}
