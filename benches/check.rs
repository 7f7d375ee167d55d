//! `cargo bench --bench check`: checked items per second for each check of `hjrl-verify` on
//! solved and proved grid certificates (issue 14: the checker's work is linear in the
//! certificate; this prints the rate per check).
//!
//! Presets: `HJRL_BENCH_PRESETS=di2d-stage2,di2d-stage1-T2` (the default; add `pdi4d` for
//! the 4-D grid, about 70 s of solving and proving first). For each preset it solves, proves
//! (`hjrl prove`'s default depth) and then runs the checker (all cores) on copies of the
//! certificate that keep one check's claims each, best of 3 runs:
//! - `operator`: `contraction_modulus` and `bellman_residual` (the node sweep every run does;
//!   items = nodes x actions, or x K steps for a finite horizon);
//! - `lipschitz`: items = cells (the run's time minus the operator run's);
//! - `sign`: items = hint tokens, i.e. pieces (the run's time minus the operator run's).
//!
//! `HJRL_BENCH_NET=CERT` (a network certificate, e.g. one `hjrl train` wrote) adds the
//! network checks: the certificate is proved (`hjrl prove`'s defaults) into a copy, then each
//! of `bellman_residual`, `lipschitz`, `hjb_residual` is checked alone (the other box hints
//! removed), best of 3; items = the hint's leaves.

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::{HorizonModel, ProblemModel};
use hjrl::format::problem_v1::Problem;
use hjrl::solve::{self, write_cert, SolveOptions};
use hjrl::verify;
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

fn options() -> verify::Options {
    verify::Options {
        classify_all: true,
        ..Default::default()
    }
}

/// Best wall time of 3 checker runs on `cert` with only the claims `keep`.
fn timed(cert: &Path, full: &Value, keep: &[&str]) -> anyhow::Result<f64> {
    let mut j = full.clone();
    let claims = j["claims"].as_object_mut().expect("claims");
    claims.retain(|k, _| keep.contains(&k.as_str()));
    let path = cert.with_file_name("bench.cert.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&j)?)?;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        verify::run(&path, &options()).map_err(|e| anyhow::anyhow!("{e}"))?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

fn bench(preset: &str, dir: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(format!("certificates/problems/{preset}.json"))?;
    let problem: Problem =
        hjrl::format::parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let sol = solve::solve(&model, &SolveOptions::from_model(&model), &|_, _| {})?;
    let cert = dir.join(format!("{preset}.cert.json"));
    write_cert::write_certificate(&cert, &problem, &sol, &write_cert::ClaimOptions::default())?;
    let t = Instant::now();
    let opts = hjrl::prove::ProveOptions {
        sign: true,
        ..Default::default()
    };
    let proved = hjrl::prove::prove(&cert, &opts, &Limits::default())?;
    let prove_s = t.elapsed().as_secs_f64();
    let full: Value = serde_json::from_slice(&std::fs::read(&cert)?)?;
    let nodes = model.node_count as u64;
    let cells: u64 = model.axes.iter().map(|a| a.nodes as u64 - 1).product();
    let sweeps = match model.horizon {
        HorizonModel::Finite { steps, .. } => steps,
        HorizonModel::Infinite => 1,
    };
    let node_checks = nodes * model.actions.len() as u64 * sweeps;
    let base = timed(&cert, &full, &["contraction_modulus", "bellman_residual"])?;
    let lip = (timed(&cert, &full, &["contraction_modulus", "lipschitz"])? - base).max(0.0);
    let sign_claims = [
        "contraction_modulus",
        "zero_tolerance",
        "max_sign_mismatches",
        "min_sign_inside_cells",
        "min_sign_outside_cells",
    ];
    let sign = (timed(&cert, &full, &sign_claims)? - base).max(0.0);
    let rate = |items: u64, s: f64| {
        if s > 1e-4 {
            format!("{:.3e} items/s", items as f64 / s)
        } else {
            "below timer resolution".to_string()
        }
    };
    println!(
        "{preset}: operator {node_checks} node-checks in {base:.3} s ({}); lipschitz {cells} cells in {lip:.3} s ({}); sign {} pieces ({} witness words) in {sign:.3} s ({}); prove {prove_s:.2} s",
        rate(node_checks, base),
        rate(cells, lip),
        proved.sign_tokens,
        proved.sign_words,
        rate(proved.sign_tokens as u64, sign),
    );
    Ok(())
}

/// The network checks of the certificate at `src`, one at a time.
fn bench_network(src: &Path, dir: &Path) -> anyhow::Result<()> {
    let full: Value = serde_json::from_slice(&std::fs::read(src)?)?;
    let from = src.parent().unwrap_or(Path::new("."));
    let weights = full["value"]["path"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    std::fs::copy(from.join(&weights), dir.join(&weights))?;
    let cert = dir.join("net.cert.json");
    let mut j = full.clone();
    j.as_object_mut().map(|o| o.remove("hints"));
    std::fs::write(&cert, serde_json::to_vec_pretty(&j)?)?;
    let t = Instant::now();
    let proved = hjrl::prove::prove(&cert, &Default::default(), &Limits::default())?;
    let prove_s = t.elapsed().as_secs_f64();
    let full: Value = serde_json::from_slice(&std::fs::read(&cert)?)?;
    for b in &proved.boxes {
        let role = b.role.trim_start_matches("hints.");
        let mut j = full.clone();
        let hints = j["hints"].as_object_mut().expect("hints");
        hints.retain(|k, _| k == role);
        let claim = if role == "residual" {
            "bellman_residual"
        } else {
            role
        };
        let s = timed(&cert, &j, &["contraction_modulus", claim])?;
        println!(
            "network {role}: {} leaves ({} marked) in {s:.3} s ({:.3e} leaves/s); searched in {:.3} s",
            b.leaves,
            b.second,
            b.leaves as f64 / s.max(1e-9),
            b.seconds
        );
    }
    println!("network: prove {prove_s:.2} s in all (with its sign search when claimed)");
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let presets = std::env::var("HJRL_BENCH_PRESETS")
        .unwrap_or_else(|_| "di2d-stage2,di2d-stage1-T2".to_string());
    let dir = tempfile::tempdir()?;
    for p in presets.split(',').filter(|p| !p.is_empty()) {
        bench(p, dir.path())?;
    }
    if let Ok(net) = std::env::var("HJRL_BENCH_NET") {
        bench_network(Path::new(&net), dir.path())?;
    }
    Ok(())
}
