//! `cargo bench --bench train`: milliseconds per TD training step (the paper's Stage II
//! settings: SIREN (256, 256), batch 8192; sampling, the target network on every action,
//! forward, backward, Adam, the HJB monitor on 1024 states, the target update).
//! `HJRL_BENCH_STEPS` (default 20) steps after 3 warm-up steps.

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::learn::config::TrainConfig;
use hjrl::learn::train::{self, RunPaths, Task};

fn main() -> anyhow::Result<()> {
    let text = std::fs::read_to_string("certificates/problems/di2d-stage2.json")?;
    let problem = hjrl::format::parse_json(text.as_bytes()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let model = ProblemModel::from_format(&problem, &Limits::default())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let task = Task::new(&model)?;
    let steps: u64 = std::env::var("HJRL_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let dir = tempfile::tempdir()?;
    let paths = RunPaths::new(&dir.path().join("bench.cert.json"));
    for (label, hidden) in [
        ("(256, 256)", vec![256, 256]),
        ("(128, 128)", vec![128, 128]),
    ] {
        let warm = TrainConfig {
            hidden: hidden.clone(),
            iterations: 3,
            checkpoint_every: 1_000_000,
            ..TrainConfig::default()
        };
        train::train(&task, &warm, &paths, false, &|_| {})?;
        let cfg = TrainConfig {
            hidden,
            iterations: steps,
            checkpoint_every: 1_000_000,
            ..TrainConfig::default()
        };
        let t = std::time::Instant::now();
        train::train(&task, &cfg, &paths, false, &|_| {})?;
        let ms = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
        println!(
            "train step, SIREN {label}, batch 8192, {} threads: {ms:.1} ms/step ({steps} steps)",
            rayon::current_num_threads()
        );
    }
    Ok(())
}
