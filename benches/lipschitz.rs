//! `cargo bench --bench lipschitz`: bounds on the gradient of a 2-256-256-1 SIREN.
//!
//! The network: the one of `HJRL_BENCH_CERT=PATH` (a network certificate, e.g. the Stage II
//! one) or else an untrained SIREN (w0 = 30, Sitzmann initialization, seeded). Reports, on
//! one thread: the interval Jacobian per box, the LP relaxation over the whole ROI (build,
//! solve, safe bound: the "global LP under 10 s") and over one small box.

use hjrl::format::limits::Limits;
use hjrl::format::network::NetworkModel;
use hjrl::format::problem_model::ProblemModel;
use hjrl::verify::network::forward::NetEval;
use hjrl::verify::network::gradient::Gradient;
use std::time::Instant;

mod common;
use common::siren;

fn load() -> anyhow::Result<(ProblemModel, NetworkModel, String)> {
    if let Ok(cert) = std::env::var("HJRL_BENCH_CERT") {
        let l =
            hjrl::verify::checks::integrity::load(std::path::Path::new(&cert), &Limits::default())
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        let net = l
            .network
            .ok_or_else(|| anyhow::anyhow!("{cert}: not a network certificate"))?;
        return Ok((l.problem, net, cert));
    }
    let text = std::fs::read_to_string("certificates/problems/di2d-stage2.json")?;
    let problem = hjrl::format::parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((model, siren(256), "untrained SIREN".into()))
}

/// Would a Lipschitz bound help the Bellman residual search? On cells of the residual's
/// default partition (200 x 200, half width 0.0125), compares the residual's Taylor-model box
/// bound with |r(c)| + (L_B + gamma ||M|| max_u L_{Y_u} + w L_h) rho, the local Lipschitz
/// constants from the Taylor-model Jacobian (and, on a few cells, from the LP).
fn residual_fallback(p: &ProblemModel, net: &NetworkModel, g: &Gradient) -> anyhow::Result<()> {
    use hjrl::verify::interval_model::{step_map, IntervalModel};
    use hjrl::verify::network::residual::BoxResidual;
    use num_traits::ToPrimitive;
    let im = IntervalModel::new(p);
    let op = BoxResidual::new(p, &im, net);
    let (mq, nq) = step_map(p).expect("a linear system");
    let m: Vec<Vec<f64>> = mq
        .iter()
        .map(|r| r.iter().map(|v| v.to_f64().unwrap_or(f64::NAN)).collect())
        .collect();
    let nm: Vec<Vec<f64>> = nq
        .iter()
        .map(|r| r.iter().map(|v| v.to_f64().unwrap_or(f64::NAN)).collect())
        .collect();
    let gamma = (-p.lambda.to_f64().unwrap_or(1.0) * p.dt.to_f64().unwrap_or(0.05)).exp();
    let w = (1.0 - gamma) / p.lambda.to_f64().unwrap_or(1.0);
    let lh = p.cost.alpha.to_f64().unwrap_or(1.0) * (p.cost.coords.len() as f64).sqrt();
    let mnorm = m
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let rho = 0.0125;
    let (mut better, mut ratios, mut count) = (0usize, Vec::new(), 0usize);
    let t = Instant::now();
    let lipschitz_bound = |c: [f64; 2], lp: bool| -> f64 {
        let local = |x: &[f64], r: &[f64]| {
            if lp {
                hjrl::search::lp::gradient_lp_bound(g, &g.lp_boxes(x, r))
            } else {
                g.model_norm(&g.models(x, r)).sup()
            }
        };
        let lb = local(&c, &[rho, rho]);
        let mut ly = 0.0f64;
        for u in &p.actions {
            let uf: Vec<f64> = u.iter().map(|v| v.to_f64().unwrap_or(f64::NAN)).collect();
            let yc: Vec<f64> = (0..2)
                .map(|i| {
                    m[i][0] * c[0]
                        + m[i][1] * c[1]
                        + nm[i].iter().zip(&uf).map(|(a, b)| a * b).sum::<f64>()
                })
                .collect();
            let ry: Vec<f64> = (0..2)
                .map(|i| (m[i][0].abs() + m[i][1].abs()) * rho)
                .collect();
            ly = ly.max(local(&yc, &ry));
        }
        let rc = op.bound_box(&c, &[0.0, 0.0]).upper;
        rc + (lb + gamma * mnorm * ly + w * lh) * rho
    };
    for cell in (0..40_000).step_by(97) {
        let c = [
            -2.5 + rho * (2 * (cell % 200) + 1) as f64,
            -2.5 + rho * (2 * (cell / 200) + 1) as f64,
        ];
        let taylor = op.bound_box(&c, &[rho, rho]).upper;
        let lip = lipschitz_bound(c, false);
        count += 1;
        if lip < taylor {
            better += 1;
        }
        ratios.push(lip / taylor);
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "residual fallback, {count} cells of 0.025 x 0.025: the Lipschitz bound (Taylor-model Jacobian) is tighter than the residual's own box bound on {better}; ratio Lipschitz / Taylor: min {:.2}, median {:.2}, max {:.2} ({:.1} s)",
        ratios[0],
        ratios[ratios.len() / 2],
        ratios[ratios.len() - 1],
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let mut lp_ratios = Vec::new();
    for cell in [20_100usize, 5_050, 33_333] {
        let c = [
            -2.5 + rho * (2 * (cell % 200) + 1) as f64,
            -2.5 + rho * (2 * (cell / 200) + 1) as f64,
        ];
        lp_ratios.push(lipschitz_bound(c, true) / op.bound_box(&c, &[rho, rho]).upper);
    }
    println!(
        "  with LP-tightened local constants on 3 cells: ratios {:?} ({:.1} s)",
        lp_ratios
            .iter()
            .map(|r| format!("{r:.2}"))
            .collect::<Vec<_>>(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let (p, net, what) = load()?;
    let g = Gradient::new(NetEval::new(&net, p.dim));
    println!("{what}: naive product of layer norms {:.4e}", g.naive());
    let boxes = 200;
    let t = Instant::now();
    let mut worst = 0.0f64;
    for i in 0..boxes {
        let c = [
            -2.3 + 4.6 * (i % 20) as f64 / 20.0,
            -2.3 + 4.6 * (i / 20) as f64 / 10.0,
        ];
        let b = g.backward(&c, &[0.15625, 0.15625]);
        worst = worst.max(g.norm(&b).sup());
    }
    println!(
        "interval Jacobian, box 0.3125 x 0.3125: {:.3} ms per box, one thread; largest {worst:.4e}",
        t.elapsed().as_secs_f64() * 1e3 / boxes as f64
    );
    for (c, r, name) in [
        ([0.0, 0.0], [2.5, 2.5], "the ROI as one box"),
        ([1.0, -0.5], [0.15625, 0.15625], "box 0.3125 x 0.3125"),
    ] {
        let t = Instant::now();
        let b = g.backward(&c, &r);
        let interval = g.norm(&b).sup();
        let lp = g.relaxation(&b);
        let build = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let bound = hjrl::search::lp::gradient_lp_bound(&g, &b);
        println!(
            "{name}: interval Jacobian {interval:.4e}; LP ({} variables, {} rows) {bound:.4e}: build {build:.3} s, 4 LPs + safe bounds {:.2} s",
            lp.c.len(),
            lp.rows.len(),
            t.elapsed().as_secs_f64()
        );
    }
    residual_fallback(&p, &net, &g)?;
    for r in [0.1, 0.03, 0.01, 0.003, 0.001, 0.0003, 0.0001] {
        let b = g.backward(&[0.225, 0.425], &[r, r]);
        let t = Instant::now();
        let lp = if std::env::var("HJRL_BENCH_LP").is_ok() {
            hjrl::search::lp::gradient_lp_bound(&g, &b)
        } else {
            f64::NAN
        };
        let secs = t.elapsed().as_secs_f64();
        let tm = g.model_norm(&g.models(&[0.225, 0.425], &[r, r])).sup();
        let lp2 = if std::env::var("HJRL_BENCH_LP").is_ok() {
            hjrl::search::lp::gradient_lp_bound(&g, &g.lp_boxes(&[0.225, 0.425], &[r, r]))
        } else {
            f64::NAN
        };
        println!("radius {r}: interval Jacobian {:.4e}, LP {lp:.4e} ({secs:.2} s), Taylor-model Jacobian {tm:.4e}, LP on the intersected boxes {lp2:.4e}", g.norm(&b).sup());
    }
    Ok(())
}
