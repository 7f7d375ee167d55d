//! `cargo bench --bench lipschitz`: bounds on the gradient of a 2-256-256-1 SIREN.
//!
//! The network: the one of `HJRL_BENCH_CERT=PATH` (a network certificate, e.g. the Stage II
//! one) or else an untrained SIREN (w0 = 30, Sitzmann initialization, seeded). Reports, on
//! one thread: the interval Jacobian per box, the LP relaxation over the whole ROI (build,
//! solve, safe bound: the "global LP under 10 s") and over one small box.

use hjrl::format::limits::Limits;
use hjrl::format::model::ProblemModel;
use hjrl::format::network::NetworkModel;
use hjrl::verify::network::forward::NetEval;
use hjrl::verify::network::gradient::{Gradient, Method};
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

fn main() -> anyhow::Result<()> {
    let (p, net, what) = load()?;
    let g = Gradient::new(NetEval::new(&net, p.dim), Method::Lp);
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
        let bound = g.lp_bound(&b);
        println!(
            "{name}: interval Jacobian {interval:.4e}; LP ({} variables, {} rows) {bound:.4e}: build {build:.3} s, 4 LPs + safe bounds {:.2} s",
            lp.c.len(),
            lp.rows.len(),
            t.elapsed().as_secs_f64()
        );
    }
    for r in [0.1, 0.03, 0.01, 0.003, 0.001, 0.0003, 0.0001] {
        let b = g.backward(&[0.225, 0.425], &[r, r]);
        let t = Instant::now();
        let lp = if std::env::var("HJRL_BENCH_LP").is_ok() {
            g.lp_bound(&b)
        } else {
            f64::NAN
        };
        let secs = t.elapsed().as_secs_f64();
        let tm = g.model_norm(&g.models(&[0.225, 0.425], &[r, r])).sup();
        let lp2 = if std::env::var("HJRL_BENCH_LP").is_ok() {
            g.lp_bound(&g.lp_boxes(&[0.225, 0.425], &[r, r]))
        } else {
            f64::NAN
        };
        println!("radius {r}: interval Jacobian {:.4e}, LP {lp:.4e} ({secs:.2} s), Taylor-model Jacobian {tm:.4e}, LP on the intersected boxes {lp2:.4e}", g.norm(&b).sup());
    }
    Ok(())
}
