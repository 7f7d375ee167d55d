//! Helpers shared by the integration tests.
#![allow(dead_code)]

use hjrl::format::npy;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `hjrl` binary.
pub fn hjrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hjrl"))
}

/// `hjrl check`: the trusted checker with the producer's extras (LP duals, pictures).
pub fn hjrl_check() -> Command {
    let mut c = hjrl();
    c.arg("check");
    c
}

/// The `hjrl-verify` binary of this build. It belongs to the workspace member `hjrl-check`,
/// so Cargo does not name it to this package's tests: it lies beside `hjrl`, in the same
/// target folder, and `cargo test` of the workspace (the default members are all of it)
/// builds it, since `hjrl-check` has integration tests of its own.
pub fn hjrl_verify_bin() -> PathBuf {
    let hjrl = PathBuf::from(env!("CARGO_BIN_EXE_hjrl"));
    let bin = hjrl.with_file_name(format!("hjrl-verify{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.is_file(),
        "{} is not built: run the tests of the whole workspace (`cargo test --release`)",
        bin.display()
    );
    bin
}

/// The `hjrl-verify` binary.
pub fn hjrl_verify() -> Command {
    Command::new(hjrl_verify_bin())
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A preset problem file.
pub fn preset(name: &str) -> PathBuf {
    root()
        .join("certificates/problems")
        .join(format!("{name}.json"))
}

/// A fresh temporary directory (removed on drop).
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Runs a command, returning its output.
pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("binary runs")
}

/// Exit code of an output (panics on a signal: a crash is a test failure).
pub fn code(o: &Output) -> i32 {
    o.status
        .code()
        .unwrap_or_else(|| panic!("killed by a signal: {o:?}"))
}

/// stdout + stderr as text.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `hjrl solve PROBLEM -o DIR/NAME.cert.json --quiet EXTRA...`, asserting success.
pub fn solve(problem: &Path, dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(hjrl()
        .arg("solve")
        .arg(problem)
        .arg("-o")
        .arg(&cert)
        .arg("--quiet")
        .args(extra));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

/// Reads a `.npy` value grid: (shape, values as f64).
pub fn read_npy(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let bytes = std::fs::read(path).expect("npy exists");
    let n = npy::parse(&bytes, u64::MAX).expect("valid npy");
    (n.shape.clone(), n.to_f64())
}

/// The certificate as JSON.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("file exists")).expect("valid JSON")
}

/// Writes JSON to a file.
pub fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).expect("serializes")).expect("writes");
}

/// A Python with numpy: `$HJRL_PYTHON`, else `.venv/bin/python` (made by .ci/run), else
/// `python3`. The tests that use it fail (they do not skip) when numpy is missing.
pub fn python() -> Command {
    let p = std::env::var("HJRL_PYTHON")
        .ok()
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let venv = root().join(".venv/bin/python");
            if venv.exists() {
                venv
            } else {
                PathBuf::from("python3")
            }
        });
    Command::new(p)
}

/// Runs scripts/reference_solver.py on a problem; returns its grid.
pub fn reference(problem: &Path, dir: &Path) -> Vec<f64> {
    let out = dir.join("reference.npy");
    let o = run(python()
        .arg(root().join("scripts/reference_solver.py"))
        .arg(problem)
        .arg(&out));
    assert_eq!(
        code(&o),
        0,
        "reference solver failed (is numpy installed? see .ci/run): {}",
        text(&o)
    );
    read_npy(&out).1
}

/// max_i |a_i - b_i|.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A small double-integrator problem as JSON (travel cost, r 0.5, alpha 1, actions {-1,1}).
pub fn di_problem(
    nodes: u64,
    half_width: &str,
    lambda: &str,
    horizon: serde_json::Value,
) -> serde_json::Value {
    let lo = format!("-{half_width}");
    serde_json::json!({
        "schema": "hjrl/problem/v1",
        "system": {"kind": "double_integrator"},
        "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": [["-1"], ["1"]]},
        "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
        "mode": "reach",
        "lambda": lambda,
        "dt": "0.05",
        "horizon": horizon,
        "grid": {"axes": [{"lo": lo, "hi": half_width, "nodes": nodes},
                          {"lo": lo, "hi": half_width, "nodes": nodes}], "boundary": "clamp"},
        "solver": {"tolerance": "1e-6", "max_iterations": 2000}
    })
}

/// A coarse finite-horizon double integrator (41 x 41 nodes over [-10, 10]^2, T = 2,
/// lambda = 0, target radius 1.5): inside and outside cells, solved in a fraction of a second.
pub fn coarse_di(dir: &Path) -> PathBuf {
    let mut p = di_problem(41, "10", "0", serde_json::json!({"finite": "2"}));
    p["cost"]["radius"] = serde_json::json!("1.5");
    p.as_object_mut().unwrap().remove("solver");
    let path = dir.join("coarse.json");
    write_json(&path, &p);
    path
}

/// A seeded random SIREN of the given widths in the DeepReach key layout, saved as .npz by
/// numpy at `npz`.
pub fn siren_npz(npz: &Path, widths: &[usize], seed: u64) {
    let script = format!(
        "import numpy as np\n\
         rng = np.random.default_rng({seed})\n\
         sizes = {widths:?}\n\
         d = {{}}\n\
         for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):\n\
         \x20   lim = 1 / a if i == 0 else np.sqrt(6 / a) / 30\n\
         \x20   d[f'net.net.{{i}}.0.weight'] = rng.uniform(-lim, lim, (b, a)).astype(np.float32)\n\
         \x20   d[f'net.net.{{i}}.0.bias'] = rng.uniform(-lim, lim, (b,)).astype(np.float32)\n\
         np.savez(r'{}', **d)\n",
        npz.display()
    );
    let o = run(python().arg("-c").arg(script));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

/// Runs `hjrl prove CERT` (the sign hint, and the claims of its decided areas when the
/// certificate makes sign claims; for a network value the box partitions of its residual,
/// Lipschitz and HJB checks); the checker never searches, so a certificate built by hand
/// needs it before those claims can be checked.
pub fn prove(cert: &Path) {
    prove_with(cert, &[]);
}

/// [`prove`] with `hjrl prove` flags (the searches' settings).
pub fn prove_with(cert: &Path, flags: &[&str]) {
    let o = hjrl()
        .arg("prove")
        .arg(cert)
        .arg("--quiet")
        .args(flags)
        .output()
        .expect("hjrl runs");
    assert_eq!(
        o.status.code(),
        Some(0),
        "hjrl prove {}: {}",
        cert.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}
