//! `hjrl experiment air3d` (issue 18): Air3D solved, its sign proofs searched, the
//! certificate's claims tightened to what the checker proves, verified, and drawn: the
//! value's slices at four headings beside the checker's cell verdicts on the same slices;
//! DIR/air3d.json and DIR/air3d.md. Any 3D problem with the heading on axis 2 may replace
//! the preset (`--problem`, what the tests use at a small size). Then a network: the same
//! game made a discounted travel-cost problem (a stationary value, which a network without
//! a time input can be) is solved on the grid and learned by TD, the network's hints are
//! proved with `--tighten`, it is verified and compared node by node with that grid
//! (DIR/net/).

use super::plot;
use crate::format::limits::Limits;
use crate::format::parse_json;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Problem;
use crate::format::report_v1::Report as WireReport;
use crate::solve::{self, write_cert, SolveOptions};
use crate::verify;
use crate::verify::interval_model::IntervalModel;
use anyhow::Context;
use serde_json::json;
use std::path::{Path, PathBuf};

const AIR3D: &str = include_str!("../../certificates/problems/air3d.json");

/// Options of the experiment.
pub struct Options {
    pub out: PathBuf,
    /// A problem to run instead of the preset (3D, heading on axis 2).
    pub problem: Option<PathBuf>,
    /// The sign search's depth (`None`: `hjrl prove`'s default for the problem).
    pub sign_depth: Option<u32>,
    /// The network's training settings; `None`: no network.
    pub network: Option<crate::learn::config::TrainConfig>,
}

/// The network settings of the experiment unless told otherwise: the paper's reduced 4D
/// budget's shape ((64, 64), batch 4096, 2000 iterations).
pub fn default_network_config() -> crate::learn::config::TrainConfig {
    crate::learn::config::TrainConfig {
        hidden: vec![64, 64],
        batch: 4096,
        iterations: 2000,
        ..Default::default()
    }
}

/// The problem the experiment runs, parsed and modelled.
fn load(o: &Options) -> anyhow::Result<(Problem, ProblemModel)> {
    let text = match &o.problem {
        Some(p) => std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?,
        None => AIR3D.as_bytes().to_vec(),
    };
    let name = o
        .problem
        .as_ref()
        .map_or("the air3d preset".into(), |p| p.display().to_string());
    let problem: Problem = parse_json(&text).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    if model.dim != 3 {
        anyhow::bail!(
            "{name}: the experiment draws heading slices of a 3D problem, not {}D",
            model.dim
        );
    }
    Ok((problem, model))
}

/// Seconds of `f`.
fn timed<T>(f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let t = std::time::Instant::now();
    let v = f()?;
    Ok((v, t.elapsed().as_secs_f64()))
}

/// Solves `model` and writes its certificate (no proofs) to `cert`: the solution and the
/// solve's seconds.
fn solve_to(
    cert: &Path,
    problem: &Problem,
    model: &ProblemModel,
) -> anyhow::Result<(solve::Solution, f64)> {
    let (sol, secs) = timed(|| {
        Ok(solve::solve(
            model,
            &SolveOptions::from_model(model),
            &|_, _| {},
        )?)
    })?;
    write_cert::write_certificate(cert, problem, &sol, &write_cert::ClaimOptions::default())
        .with_context(|| format!("cannot write {}", cert.display()))?;
    Ok((sol, secs))
}

/// One heading slice: node k (the value) and cell k (the verdicts), the cells of the
/// slice the report lists as mismatched.
struct Slice<'a> {
    k: usize,
    theta: f64,
    marks: &'a [(usize, usize)],
}

/// The (x, y) cells of heading cell `k` with a mismatched piece (the report's list).
fn mismatched_on(r: &WireReport, k: usize) -> Vec<(usize, usize)> {
    let mut v: Vec<(usize, usize)> = r
        .checks
        .iter()
        .filter_map(|c| c.mismatches.as_ref())
        .flatten()
        .filter(|m| m.cell.get(2) == Some(&k))
        .filter_map(|m| Some((*m.cell.first()?, *m.cell.get(1)?)))
        .collect();
    v.dedup();
    v
}

/// Draws heading slice `s`: the value beside the cell verdicts.
fn draw_slice(
    out: &Path,
    s: &Slice<'_>,
    values: &[f64],
    shape: &[usize],
    cells: &(Vec<usize>, Vec<i8>),
    extent: (f64, f64, f64, f64),
) -> anyhow::Result<Vec<String>> {
    let (k, theta) = (s.k, s.theta);
    let (nx, ny, nz) = (shape[0], shape[1], shape[2]);
    let at = |i: usize, j: usize| values[(i * ny + j) * nz + k];
    let plane: Vec<f64> = (0..nx * ny).map(|f| at(f / ny, f % ny)).collect();
    // the zero level of the slice: its cells with vertices of both signs
    let contour = plot::zero_contour((nx, ny), extent, at);
    let value_png = format!("value_slice{k}.png");
    plot::heatmap(
        &out.join(&value_png),
        &format!("value V at heading node {k} (theta {theta:.3}; black: V = 0)"),
        (nx, ny),
        &plane,
        extent,
        ("x (pursuer relative, evader frame)", "y"),
        &contour,
    )?;
    let (cs, classes) = cells;
    let (cx, cy, cz) = (cs[0], cs[1], cs[2]);
    let cplane: Vec<i8> = (0..cx * cy)
        .map(|f| classes.get(f * cz + k).copied().unwrap_or(0))
        .collect();
    let cells_png = format!("cells_slice{k}.png");
    plot::cell_map(
        &out.join(&cells_png),
        &format!("hjrl-verify cell verdicts, heading cell {k} (from theta {theta:.3})"),
        (cx, cy),
        &cplane,
        extent,
        s.marks,
    )?;
    Ok(vec![value_png, cells_png])
}

/// Runs the experiment; writes everything into `o.out`; returns the path of air3d.md.
pub fn run(o: &Options) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let (problem, model) = load(o)?;
    let cert = o.out.join("air3d.cert.json");
    let (sol, solve_s) = solve_to(&cert, &problem, &model)?;
    let prove_opts = crate::prove::ProveOptions {
        sign_depth: o.sign_depth,
        tighten: true,
        ..Default::default()
    };
    let (_, prove_s) = timed(|| {
        crate::prove::prove(&cert, &prove_opts, &Limits::default())
            .map_err(|e| anyhow::anyhow!("hjrl prove {}: {e}", cert.display()))
    })?;
    let opts = verify::Options {
        classify_all: true,
        ..Default::default()
    };
    let (report, verify_s) =
        timed(|| verify::run(&cert, &opts).map_err(|e| anyhow::anyhow!("{e}")))?;
    let wire = report.to_wire();
    write_cert::write_atomic(
        &o.out.join("air3d.report.json"),
        (serde_json::to_string_pretty(&wire)? + "\n").as_bytes(),
    )?;
    let cells = report.cells.clone().ok_or_else(|| {
        anyhow::anyhow!("the checker classified no cells (see the sign row of air3d.report.json)")
    })?;
    let payload: Vec<u8> = cells.1.iter().map(|&c| c.to_le_bytes()[0]).collect();
    write_cert::write_atomic(
        &o.out.join("cells.npy"),
        &crate::format::npy::encode(crate::format::npy::Dtype::I8, &cells.0, &payload),
    )?;
    let im = IntervalModel::new(&model);
    let f = |q: &num_rational::BigRational| num_traits::ToPrimitive::to_f64(q).unwrap_or(0.0);
    let extent = (
        f(&model.axes[0].lo),
        f(&model.axes[0].hi),
        f(&model.axes[1].lo),
        f(&model.axes[1].hi),
    );
    let (lo2, h2) = (f(&model.axes[2].lo), f(&im.h_exact[2]));
    let nz = im.shape[2];
    let mut pictures = Vec::new();
    let mut slices: Vec<usize> = [0, nz / 4, nz / 2, 3 * nz / 4]
        .into_iter()
        .filter(|&k| k < cells.0[2])
        .collect();
    slices.dedup();
    for k in slices {
        let theta = lo2 + h2 * k as f64;
        let marks = mismatched_on(&wire, k);
        let s = Slice {
            k,
            theta,
            marks: &marks,
        };
        pictures.extend(draw_slice(
            &o.out,
            &s,
            &sol.values,
            &im.shape,
            &cells,
            extent,
        )?);
    }
    let network = match &o.network {
        Some(cfg) => learned(&o.out.join("net"), &problem, &model, cfg)?,
        None => json!(null),
    };
    let summary = json!({
        "problem": problem.name, "grid": im.shape, "cells": cells.0,
        "verdict": wire.verdict, "sign": super::stage1::sign_counts(&wire),
        "seconds": {"solve": solve_s, "prove": prove_s, "verify": verify_s},
        "sign_depth": o.sign_depth.unwrap_or(crate::prove::default_depth(&model)),
        "network": network,
        "pictures": pictures,
    });
    write_cert::write_atomic(
        &o.out.join("air3d.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    let md = format!(
        "# {}\n\nGrid {:?} (cells {:?}); solve {solve_s:.2} s, prove (sign proofs and `--tighten`) {prove_s:.1} s, verify {verify_s:.1} s; verdict `{:?}`.\n\n\
Sign row: {}\n\nPictures (value slice beside the cell verdicts of the same heading): {}.\n\n\
Network: {}\n",
        problem.name.as_deref().unwrap_or("air3d"),
        im.shape,
        cells.0,
        wire.verdict,
        super::stage1::sign_counts(&wire),
        pictures.join(", "),
        network_line(&network),
    );
    let path = o.out.join("air3d.md");
    write_cert::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

/// The problem as a discounted travel-cost one (lambda 1, alpha 1, infinite horizon, value
/// iteration; the same dynamics, game, target and grid). One that is already stationary
/// with the travel cost is kept.
fn stationary(problem: &Problem, model: &ProblemModel) -> anyhow::Result<Problem> {
    use crate::format::problem_model::HorizonModel;
    use crate::format::problem_v1::CostKind;
    if model.horizon == HorizonModel::Infinite && model.cost.kind == CostKind::Travel {
        return Ok(problem.clone());
    }
    let mut v = serde_json::to_value(problem)?;
    v["name"] = json!(format!(
        "{}-discounted",
        problem.name.as_deref().unwrap_or("problem")
    ));
    v["lambda"] = json!("1");
    v["horizon"] = json!("infinite");
    let (radius, coords) = (v["cost"]["radius"].clone(), v["cost"]["coords"].clone());
    v["cost"] = json!({"kind": "travel", "alpha": "1", "radius": radius, "coords": coords});
    v["solver"] = json!({"method": "value_iteration", "tolerance": "1e-6", "max_iterations": 2000});
    Ok(serde_json::from_value(v)?)
}

/// The network part (module docs) in `dir`: its summary.
fn learned(
    dir: &Path,
    problem: &Problem,
    model: &ProblemModel,
    cfg: &crate::learn::config::TrainConfig,
) -> anyhow::Result<serde_json::Value> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let problem = stationary(problem, model)?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("the discounted problem: {e}"))?;
    let grid = dir.join("grid.cert.json");
    let (_, solve_s) = solve_to(&grid, &problem, &model)?;
    let net = dir.join("net.cert.json");
    let (line, train_s) = timed(|| {
        crate::learn::commands::run_train(
            &problem,
            &model,
            &crate::learn::commands::TrainOptions {
                output: net.clone(),
                config: cfg.clone(),
                resume: false,
                quiet: true,
                zero_tolerance: None,
                max_sign_mismatches: None,
                prove: false,
            },
        )
    })?;
    let prove_opts = crate::prove::ProveOptions {
        tighten: true,
        network: network_search(model.axes.iter().map(|a| a.nodes).product()),
        ..Default::default()
    };
    let (_, prove_s) = timed(|| {
        crate::prove::prove(&net, &prove_opts, &Limits::default())
            .map_err(|e| anyhow::anyhow!("hjrl prove {}: {e}", net.display()))
    })?;
    let (report, verify_s) = timed(|| {
        verify::run(&net, &verify::Options::default()).map_err(|e| anyhow::anyhow!("{e}"))
    })?;
    let wire = report.to_wire();
    write_cert::write_atomic(
        &dir.join("net.report.json"),
        (serde_json::to_string_pretty(&wire)? + "\n").as_bytes(),
    )?;
    let cmp = dir.join("compare.json");
    crate::learn::commands::run_compare(&net, &grid, Some(&cmp), None)?;
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&cmp)?)?;
    let proved = |name: &str| {
        wire.checks
            .iter()
            .find(|k| k.name == name)
            .and_then(|k| k.proved.clone())
    };
    Ok(json!({
        "problem": problem.name, "config": cfg, "train": line,
        "verdict": wire.verdict,
        "proved": {"bellman_residual": proved("bellman_residual"),
                   "fixed_point_distance": proved("fixed_point_distance"),
                   "lipschitz": proved("lipschitz"), "hjb_residual": proved("hjb_residual")},
        "against_the_grid": {"max_abs_err": c["max_abs_err"], "mean_abs_err": c["mean_abs_err"],
                             "nodes": c["nodes"]},
        "seconds": {"grid_solve": solve_s, "train": train_s, "prove": prove_s, "verify": verify_s},
    }))
}

/// The network searches of the experiment: 8 and 16 start cells per axis for the Lipschitz
/// and HJB partitions (`hjrl prove`'s 16 and 64 are sized for 2D: 64^3 start cells would be
/// 262,144 in 3D), and budgets of 40 boxes per grid node (20 for the Lipschitz search), at
/// most `hjrl prove`'s defaults.
fn network_search(nodes: usize) -> crate::prove::network::NetworkSearch {
    let d = crate::prove::network::NetworkSearch::default();
    crate::prove::network::NetworkSearch {
        lipschitz_cells: 8,
        hjb_cells: 16,
        residual_budget: d.residual_budget.min(nodes.saturating_mul(40)),
        lipschitz_budget: d.lipschitz_budget.min(nodes.saturating_mul(20)),
        hjb_budget: d.hjb_budget.min(nodes.saturating_mul(40)),
        ..d
    }
}

/// The network's line of air3d.md.
fn network_line(n: &serde_json::Value) -> String {
    if n.is_null() {
        return "not trained (`--no-network`).".into();
    }
    format!(
        "`{}` learned by TD (`net/`): verdict `{}`; proved sup |W - TW| <= {}, sup |W - V*| <= {}; against the discounted grid: max |W - V| {}, mean {}; seconds {}.",
        n["problem"].as_str().unwrap_or("?"),
        n["verdict"],
        n["proved"]["bellman_residual"],
        n["proved"]["fixed_point_distance"],
        n["against_the_grid"]["max_abs_err"],
        n["against_the_grid"]["mean_abs_err"],
        n["seconds"],
    )
}
