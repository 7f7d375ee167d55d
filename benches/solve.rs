//! `cargo bench --bench solve`: solver throughput on the paper's presets.
//!
//! Prints one row per run: problem, method, tolerance, nodes, iterations, sweeps, seconds,
//! ns per node-update (seconds / (sweeps x nodes x actions)), final residual. With
//! `HJRL_BENCH_NUMPY=1` (and numpy in `.venv` or `$HJRL_PYTHON`) it also times, in the same
//! run, the loop of the straightforward numpy implementation (scripts/reference_solver.py) on
//! the Stage II preset and whole `hjrl solve` processes on it, and prints their ratio.
//! `HJRL_BENCH_QUICK=1` skips the 4D and 6D rows.

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::Method;
use hjrl::format::read_problem;
use hjrl::solve::{self, SolveOptions};
use std::path::Path;
use std::time::Instant;

fn row(name: &str, method: Method, tol: f64, max_iter: u64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("certificates/problems")
        .join(format!("{name}.json"));
    let problem = read_problem(&path, 1 << 20).expect("preset parses");
    let model = ProblemModel::from_format(&problem, &Limits::default()).expect("preset is valid");
    let opts = SolveOptions {
        method,
        tolerance: tol,
        max_iterations: max_iter,
        f32_output: false,
    };
    let t = Instant::now();
    let sol = solve::solve(&model, &opts, &|_, _| {}).expect("solves");
    let secs = t.elapsed().as_secs_f64();
    let updates = sol.sweeps as f64 * sol.values.len() as f64 * model.actions.len() as f64;
    println!(
        "{:<16} {:<17} {:>7.0e} {:>9} {:>6} {:>6} {:>9.4} {:>8.2} {:>10.2e}",
        name,
        sol.method,
        tol,
        sol.values.len(),
        sol.iterations,
        sol.sweeps,
        secs,
        secs * 1e9 / updates,
        sol.residual.unwrap_or(f64::NAN)
    );
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments
    println!(
        "threads: {}\n{:<16} {:<17} {:>7} {:>9} {:>6} {:>6} {:>9} {:>8} {:>10}",
        rayon::current_num_threads(),
        "problem",
        "method",
        "tol",
        "nodes",
        "iter",
        "sweeps",
        "seconds",
        "ns/upd",
        "residual"
    );
    row("di2d-stage2", Method::ValueIteration, 1e-6, 2000);
    row("di2d-stage2", Method::ValueIteration, 1e-12, 5000);
    row("di2d-stage2", Method::GaussSeidel, 1e-12, 5000);
    row("di2d-stage2", Method::PolicyIteration, 1e-6, 5000);
    row("di2d-stage2", Method::PolicyIteration, 1e-12, 5000);
    // finite horizon: 40 steps whatever the method
    row("di2d-stage1-T2", Method::ValueIteration, 0.0, 40);
    row("di2d-stage1-T2-sharp", Method::ValueIteration, 0.0, 40);
    if std::env::var("HJRL_BENCH_QUICK").is_err() {
        row("pdi4d", Method::ValueIteration, 1e-6, 2000);
        row("pdi4d", Method::PolicyIteration, 1e-6, 2000);
        row("ci6d", Method::ValueIteration, 1e-6, 2000);
        row("ci6d", Method::PolicyIteration, 1e-6, 2000);
    }
    sweep_timing();
    if std::env::var("HJRL_BENCH_NUMPY").is_ok() {
        numpy_comparison();
    }
}

/// One sweep of the Stage II operator (best of 20 batches of 50, after a warm-up batch),
/// called from outside rayon's pool and from one of its workers (as `solve` runs it).
fn sweep_timing() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("certificates/problems/di2d-stage2.json");
    let problem = read_problem(&path, 1 << 20).expect("preset parses");
    let model = ProblemModel::from_format(&problem, &Limits::default()).expect("preset is valid");
    let op = solve::build_operator::<2>(&model);
    let n = op.grid.len;
    let best = || {
        let mut v: Vec<f64> = (0..n).map(|i| -((i * 7919 % 1000) as f64) / 1e3).collect();
        let (mut o, mut p) = (vec![0.0; n], vec![0u16; n]);
        let mut best = f64::INFINITY;
        for batch in 0..21 {
            let t = Instant::now();
            for _ in 0..50 {
                op.apply(&v, &mut o, &mut p);
                std::mem::swap(&mut v, &mut o);
            }
            if batch > 0 {
                best = best.min(t.elapsed().as_secs_f64() / 50.0);
            }
        }
        best
    };
    let (outside, inside) = (best(), rayon::scope(|_| best()));
    let per = |s: f64| s * 1e9 / (n as f64 * op.actions() as f64);
    println!(
        "Stage II sweep (best of 20 x 50): from outside the pool {:.1} us ({:.3} ns/upd), \
         from a worker {:.1} us ({:.3} ns/upd)",
        outside * 1e6,
        per(outside),
        inside * 1e6,
        per(inside)
    );
}

/// Best wall time of `runs` runs of `cmd`, in seconds (`None` when it cannot run or fails).
fn best_of(runs: usize, cmd: &mut dyn FnMut() -> std::process::Command) -> Option<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let t = Instant::now();
        let ok = cmd().output().ok()?.status.success();
        if !ok {
            return None;
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    Some(best)
}

/// The Stage II preset, side by side in this run: the numpy reference's loop (its own
/// `--time` line, best of 3) against whole `hjrl solve` processes (best of 5), with and
/// without the sign proof `hjrl solve` runs by default.
fn numpy_comparison() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let problem = root.join("certificates/problems/di2d-stage2.json");
    let py = std::env::var("HJRL_PYTHON")
        .unwrap_or_else(|_| root.join(".venv/bin/python").display().to_string());
    let out = std::env::temp_dir().join("hjrl-bench-reference.npy");
    let mut numpy = f64::INFINITY;
    for _ in 0..3 {
        let o = std::process::Command::new(&py)
            .arg(root.join("scripts/reference_solver.py"))
            .arg(&problem)
            .arg(&out)
            .arg("--time")
            .output();
        let text = match o {
            Ok(o) => String::from_utf8_lossy(&o.stdout).to_string(),
            Err(e) => {
                println!("numpy reference not run: {e}");
                return;
            }
        };
        // "numpy loop: 203 iterations, 0.2266 s"
        let secs = text
            .split(", ")
            .nth(1)
            .and_then(|t| t.trim().trim_end_matches(" s").parse::<f64>().ok());
        match secs {
            Some(s) => numpy = numpy.min(s),
            None => {
                println!("numpy reference printed no time: {text}");
                return;
            }
        }
    }
    let dir = std::env::temp_dir().join("hjrl-bench-solve");
    let _ = std::fs::create_dir_all(&dir);
    let hjrl = |extra: &'static [&'static str]| {
        let (problem, cert) = (problem.clone(), dir.join("c.cert.json"));
        move || {
            let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_hjrl"));
            c.arg("solve").arg(&problem).arg("-o").arg(&cert).arg("-q");
            c.args(extra);
            c
        }
    };
    println!("numpy loop (Stage II, best of 3): {numpy:.4} s");
    for (label, extra) in [
        ("hjrl solve --no-prove", &["--no-prove"][..]),
        ("hjrl solve (with the sign proof)", &[][..]),
    ] {
        match best_of(5, &mut hjrl(extra)) {
            Some(t) => println!(
                "{label:<34} whole process {t:.4} s: {:.1}x the numpy loop",
                numpy / t
            ),
            None => println!("{label}: did not run"),
        }
    }
}
