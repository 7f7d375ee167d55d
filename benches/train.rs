//! `cargo bench --bench train`: milliseconds per TD training step (the paper's Stage II
//! settings: SIREN (256, 256), batch 8192; sampling, the target network on every action,
//! forward, backward, Adam, the HJB monitor on 1024 states, the target update).
//! `HJRL_BENCH_STEPS` (default 20) steps after 3 warm-up steps.
//!
//! `HJRL_BENCH_REPLAY=DIR` instead writes what PyTorch needs to replay the first
//! `HJRL_BENCH_STEPS` steps of the (256, 256) network (`scripts/bench_train.sh`): the initial
//! weights (`DIR/init.safetensors`), the batches (`DIR/batches.f64`, little-endian, row-major
//! `[steps, 8192, 2]`) and hjrl's TD and HJB losses of every step (`DIR/hjrl.json`).

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::learn::config::TrainConfig;
use hjrl::learn::siren;
use hjrl::learn::train::{self, Replay, RunPaths, Task};

/// See the module doc (`HJRL_BENCH_REPLAY`).
fn write_replay(dir: &std::path::Path, task: &Task, steps: u64) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let cfg = TrainConfig::default();
    let mut run = Replay::new(task, &cfg)?;
    let named: Vec<(String, candle_core::Tensor)> = run
        .params()?
        .into_iter()
        .enumerate()
        .flat_map(|(k, (w, b))| [(siren::weight_name(k), w), (siren::bias_name(k), b)])
        .collect();
    std::fs::write(
        dir.join("init.safetensors"),
        train::safetensors_bytes(&named, None)?,
    )?;
    let (mut batches, mut td, mut hjb) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..steps {
        let x = train::uniform_states(task, cfg.batch, 1000 + i);
        let (a, b) = run.step(&x);
        td.push(a);
        hjb.push(b);
        batches.extend(x.iter().flat_map(|v| v.to_le_bytes()));
    }
    std::fs::write(dir.join("batches.f64"), batches)?;
    let report = serde_json::json!({
        "steps": steps, "batch": cfg.batch, "hidden": cfg.hidden, "td_loss": td, "hjb_loss": hjb,
    });
    std::fs::write(dir.join("hjrl.json"), serde_json::to_vec_pretty(&report)?)?;
    println!("replay: {steps} steps written to {}", dir.display());
    Ok(())
}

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
    if let Some(dir) = std::env::var_os("HJRL_BENCH_REPLAY") {
        return write_replay(std::path::Path::new(&dir), &task, steps);
    }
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
