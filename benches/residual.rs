//! `cargo bench --bench residual`: the continuum residual of a network value.
//!
//! 1. Milliseconds per box bound (W over the box and at both next states, the cost, the
//!    residual) for a 2-256-256-1 SIREN (w0 = 30, Sitzmann initialization, seeded) on the
//!    Stage II problem, one thread.
//! 2. With `HJRL_BENCH_CERT=PATH` (a network certificate, e.g. the one `hjrl experiment
//!    stage2` writes): the whole `hjrl-verify` run on it, all cores, with the proved bound.

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::network::residual::BoxResidual;

mod common;
use common::siren;

fn main() -> anyhow::Result<()> {
    let text = std::fs::read_to_string("certificates/problems/di2d-stage2.json")?;
    let problem = hjrl::format::parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let im = IntervalModel::new(&model);
    let op = BoxResidual::new(&model, &im, &siren(256));
    let boxes = 2000;
    let t = std::time::Instant::now();
    let mut worst = 0.0f64;
    for i in 0..boxes {
        let c = [
            -2.4 + 4.8 * (i % 50) as f64 / 50.0,
            -2.4 + 4.8 * (i / 50) as f64 / 40.0,
        ];
        let b = op.bound_box(&c, &[0.0125, 0.0125]);
        worst = worst.max(b.upper);
    }
    let ms = t.elapsed().as_secs_f64() * 1e3 / boxes as f64;
    println!(
        "box bound, 2-256-256-1 SIREN (untrained), cell 0.025 x 0.025: {ms:.3} ms per box, one thread ({boxes} boxes; 40,000 cells would take {:.1} s on one thread); largest bound {worst:.3e}",
        ms * 40.0
    );
    if let Ok(cert) = std::env::var("HJRL_BENCH_CERT") {
        let opts = hjrl::verify::Options {
            classify_all: true,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let r = hjrl::verify::run(std::path::Path::new(&cert), &opts)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let secs = t.elapsed().as_secs_f64();
        for c in &r.checks {
            if c.name == "bellman_residual" {
                println!(
                    "{cert}: hjrl-verify {secs:.1} s wall; bellman_residual {} (proved {})",
                    if c.status == hjrl::format::report_v1::Status::Pass {
                        "pass"
                    } else {
                        "FAIL"
                    },
                    c.proved.as_deref().unwrap_or("-")
                );
            }
        }
    }
    Ok(())
}
