//! `hjrl experiment stage1`: the paper's Stage I (travel cost vs reach cost, 501x501 on
//! [-10,10]^2, T = 2), solved, verified, compared, and drawn.

use super::plot;
use crate::format::limits::Limits;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::{Horizon, Problem};
use crate::format::report_v1::Report as WireReport;
use crate::format::{decimal::Dec, parse_json};
use crate::prove::sign::{SignProver, Verdict};
use crate::solve::{self, write_cert, SolveOptions};
use crate::verify;
use crate::verify::interval_model::IntervalModel;
use anyhow::Context;
use serde_json::json;
use std::path::PathBuf;

const TRAVEL: &str = include_str!("../../certificates/problems/di2d-stage1-T2.json");
const REACH: &str = include_str!("../../certificates/problems/di2d-stage1-T2-reach.json");
const SHARP: &str = include_str!("../../certificates/problems/di2d-stage1-T2-sharp.json");

/// The witness step of the node-by-node classification of the true BRT.
const TRUTH_DT: &str = "0.005";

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
    crate::prove::prove(
        &cert,
        &crate::prove::ProveOptions {
            sign_depth: Some(o.sign_depth),
            ..Default::default()
        },
        &Limits::default(),
    )
    .map_err(|e| anyhow::anyhow!("hjrl prove {}: {e}", cert.display()))?;
    let t = std::time::Instant::now();
    let opts = verify::Options {
        classify_all: true,
        ..Default::default()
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

/// The sign row's counts, areas and status, or null.
pub(super) fn sign_counts(r: &WireReport) -> serde_json::Value {
    r.checks
        .iter()
        .find(|c| c.name == "sign")
        .map(|c| json!({"cells": c.cells, "area_fraction": c.area_fraction, "status": c.status}))
        .unwrap_or(serde_json::Value::Null)
}

/// Mismatched cells and area fraction at a zero tolerance `zeta` >= the certificate's own
/// (1e-9), from the report's list of mismatched pieces: an inside piece always counts, an
/// outside piece when its value bounds leave [-zeta, zeta] (travel) or go below -zeta
/// (reach). Display arithmetic (f64 on printed decimals), not a proof.
fn mismatches_at(r: &WireReport, zeta: f64, reach_cost: bool, region_area: f64) -> (usize, f64) {
    let Some(list) = r
        .checks
        .iter()
        .find(|c| c.name == "sign")
        .and_then(|c| c.mismatches.as_ref())
    else {
        return (0, 0.0);
    };
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let mut cells = std::collections::BTreeSet::new();
    let mut area = 0.0;
    for m in list {
        let (lo, hi) = (num(&m.value[0]), num(&m.value[1]));
        let counts = m.proved == "inside"
            || if reach_cost {
                lo < -zeta
            } else {
                lo < -zeta || hi > zeta
            };
        if counts {
            cells.insert(m.cell.clone());
            area += m
                .piece
                .iter()
                .map(|[a, b]| num(b) - num(a))
                .product::<f64>();
        }
    }
    (cells.len(), area / region_area)
}

/// Bounds on the intersection over union of the node set `neg` with the true strict BRT,
/// when the nodes proved inside are in it, those proved outside are not, and the undecided
/// ones may be either: (lowest, highest) over every possible truth.
fn iou_bracket(neg: &[bool], truth: &[Verdict]) -> (f64, f64) {
    let (mut n_in, mut n_und, mut t_in, mut und, mut n_any) = (0usize, 0, 0, 0, 0);
    for (&n, &t) in neg.iter().zip(truth) {
        n_any += usize::from(n);
        match t {
            Verdict::Inside => {
                t_in += 1;
                n_in += usize::from(n);
            }
            Verdict::Undecided => {
                und += 1;
                n_und += usize::from(n);
            }
            Verdict::Outside => {}
        }
    }
    // worst: the undecided nodes outside N are in the BRT, those in N are not
    let low = n_in as f64 / (n_any + t_in + und - n_in - n_und) as f64;
    // best: the undecided nodes in N are in the BRT, the others are not
    let high = (n_in + n_und) as f64 / (n_any + t_in - n_in) as f64;
    (low, high)
}

/// Runs the experiment; writes everything into `o.out`.
pub fn run(o: &Options) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let (tp, travel) = solve_and_verify("travel", TRAVEL, o)?;
    let (_, reach) = solve_and_verify("reach", REACH, o)?;
    let (sp, sharp) = solve_and_verify("travel-sharp", SHARP, o)?;
    let axes = &tp.grid.axes;
    let (nx, ny) = (axes[0].nodes as usize, axes[1].nodes as usize);
    let f = |d: &Dec| d.as_str().parse::<f64>().unwrap_or(0.0);
    let extent = (
        f(&axes[0].lo),
        f(&axes[0].hi),
        f(&axes[1].lo),
        f(&axes[1].hi),
    );
    let region_area = (extent.1 - extent.0) * (extent.3 - extent.2);
    let horizon = match &tp.horizon {
        Horizon::Finite(t) => t.to_string(),
        Horizon::Infinite => "inf".into(),
    };
    // the true BRT at the nodes, proved by the prover with the checker's proof obligations (points, not cells)
    let t0 = std::time::Instant::now();
    let truth = {
        // the truth does not depend on the scheme's dt: a finer step gives the witnesses
        // more switching times
        let mut fine = sp.clone();
        fine.dt = Dec::parse(TRUTH_DT).map_err(|e| anyhow::anyhow!("{e}"))?;
        let pm = ProblemModel::from_format(&fine, &Limits::default())
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let im = IntervalModel::new(&pm);
        let c = SignProver::new(&pm, &im, &sharp.values, 0, None)
            .map_err(|e| anyhow::anyhow!("node classification: {e:?}"))?;
        c.classify_nodes(&im)
    };
    let seconds_truth = t0.elapsed().as_secs_f64();
    // 0 undecided, 1 inside, 2 outside (as --cells-out)
    let payload: Vec<u8> = truth
        .iter()
        .map(|t| match t {
            Verdict::Undecided => 0u8,
            Verdict::Inside => 1,
            Verdict::Outside => 2,
        })
        .collect();
    write_cert::write_atomic(
        &o.out.join("true_brt_nodes.npy"),
        &crate::format::npy::encode(crate::format::npy::Dtype::I8, &[nx, ny], &payload),
    )?;
    let count_truth = |v: Verdict| truth.iter().filter(|&&t| t == v).count();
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
    // the discretization table
    let rows = [
        (
            "travel, paper scheme (Euler, no gate)",
            "di2d-stage1-T2.json",
            &travel,
            false,
        ),
        (
            "travel, sharp (exact step, reach gate)",
            "di2d-stage1-T2-sharp.json",
            &sharp,
            false,
        ),
        (
            "reach cost (level set, Euler)",
            "di2d-stage1-T2-reach.json",
            &reach,
            true,
        ),
    ];
    let mut table = Vec::new();
    let mut md_rows = String::new();
    for (label, preset, run, is_reach) in rows {
        let neg: Vec<bool> = run.values.iter().map(|&v| v < 0.0).collect();
        let neg9: Vec<bool> = run.values.iter().map(|&v| v < -1e-9).collect();
        let set = if is_reach { &neg } else { &neg9 };
        let (lo, hi) = iou_bracket(set, &truth);
        let (c9, a9) = mismatches_at(&run.report, 1e-9, is_reach, region_area);
        let (c6, a6) = mismatches_at(&run.report, 1e-6, is_reach, region_area);
        let n_neg = neg.iter().filter(|&&b| b).count();
        let n_neg9 = neg9.iter().filter(|&&b| b).count();
        md_rows.push_str(&format!(
            "| {label} | 0.05 | {nx}x{ny} | {n_neg} | {n_neg9} | {c9} / {:.4}% | {c6} / {:.4}% | {lo:.4} to {hi:.4} | {:.2} |\n",
            100.0 * a9,
            100.0 * a6,
            run.seconds_solve
        ));
        table.push(json!({
            "discretization": label, "preset": preset, "dt": "0.05", "grid": [nx, ny],
            "nodes_negative": n_neg, "nodes_below_minus_1e-9": n_neg9,
            "mismatched_at_1e-9": {"cells": c9, "area_fraction": a9},
            "mismatched_at_1e-6": {"cells": c6, "area_fraction": a6},
            "iou_with_true_brt": {"low": lo, "high": hi,
                "set": if is_reach { "R < 0" } else { "V < -1e-9" }},
            "seconds_solve": run.seconds_solve, "seconds_verify": run.seconds_verify,
        }));
    }
    let summary = json!({
        "grid": [nx, ny], "roi": [extent.0, extent.1, extent.2, extent.3], "horizon": horizon,
        "nodes_travel_negative": count(&v_neg),
        "nodes_travel_below_minus_1e-9": count(&v_neg9),
        "nodes_reach_negative": count(&r_neg),
        "travel_negative_vs_reach_negative": {"intersection": i0, "union": u0, "iou": iou0, "symmetric_difference": sd0},
        "travel_below_minus_1e-9_vs_reach_negative": {"intersection": i9, "union": u9, "iou": iou9, "symmetric_difference": sd9},
        "checker": {"travel": sign_counts(&travel.report), "reach": sign_counts(&reach.report),
                    "travel_sharp": sign_counts(&sharp.report)},
        "verdicts": {"travel": travel.report.verdict, "reach": reach.report.verdict,
                     "travel_sharp": sharp.report.verdict},
        "true_brt_nodes": {"inside": count_truth(Verdict::Inside), "outside": count_truth(Verdict::Outside),
                           "undecided": count_truth(Verdict::Undecided), "seconds": seconds_truth},
        "discretizations": table,
        "seconds": {"solve_travel": travel.seconds_solve, "solve_reach": reach.seconds_solve,
                     "solve_travel_sharp": sharp.seconds_solve,
                     "verify_travel": travel.seconds_verify, "verify_reach": reach.seconds_verify,
                     "verify_travel_sharp": sharp.seconds_verify},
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
## Discretizations\n\n\
The true strict BRT at the nodes, proved node by node by the checker's classifier: {} inside, {} outside, {} undecided ({seconds_truth:.1} s). \
IoU is bracketed over every truth the undecided nodes allow. Mismatches: cells (and area of the region) where the checker proved a piece inside or outside and the grid's interpolant disagrees.\n\n\
| discretization | dt | grid | nodes < 0 | nodes < -1e-9 | mismatched at 1e-9 (cells / area) | at 1e-6 | IoU with true BRT | solve s |\n|---|---|---|---|---|---|---|---|---|\n{md_rows}\n\
Checker (`sign`, cells of the grid): travel {}; travel-sharp {}; reach {}.\n\nVerdicts: travel `{:?}`, travel-sharp `{:?}`, reach `{:?}`.\n\n\
Pictures: reach_value.png, travel_value.png, travel_sharp_value.png, travel_hist.png, cells_travel.png, cells_travel-sharp.png, cells_reach.png.\n",
        extent.0, extent.1, extent.2, extent.3,
        count(&v_neg), count(&v_neg9), count(&r_neg),
        count_truth(Verdict::Inside), count_truth(Verdict::Outside), count_truth(Verdict::Undecided),
        sign_counts(&travel.report), sign_counts(&sharp.report), sign_counts(&reach.report),
        travel.report.verdict, sharp.report.verdict, reach.report.verdict,
    );
    write_cert::write_atomic(&o.out.join("stage1.md"), md.as_bytes())?;
    // pictures
    let contour = plot::zero_contour((nx, ny), extent, |i, j| reach.values[i * ny + j]);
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
        &o.out.join("travel_sharp_value.png"),
        &format!("travel-cost value V, sharp discretization, T = {horizon} (black: R = 0)"),
        (nx, ny),
        &sharp.values,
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
    for (name, run) in [
        ("travel", &travel),
        ("travel-sharp", &sharp),
        ("reach", &reach),
    ] {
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
