//! UNTRUSTED: `hjrl experiment scaling --out DIR`: wall time and peak memory of `hjrl solve`,
//! `hjrl prove` and `hjrl-verify` against the node count, for the 2-D, 4-D and 6-D presets
//! at several grid sizes, each phase a separate process of the real binaries; a table
//! (`scaling.md`, `scaling.csv`), the fitted power laws, and log-log plots
//! (`scaling_time.png`, `scaling_memory.png`), so that a user can predict the cost of a grid
//! and how many shards it needs.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What to run.
#[derive(Clone, Debug)]
pub struct Options {
    pub out: PathBuf,
    /// small sizes only (seconds in all; for tests)
    pub quick: bool,
    /// a process running longer is stopped; its row records the time as a lower bound
    /// (exit `timeout`) and the size's later phases are skipped
    pub max_seconds: f64,
}

/// One family of grids: a preset and the nodes per axis to run it at.
struct Family {
    name: &'static str,
    preset: &'static str,
    text: &'static str,
    nodes: &'static [u64],
}

fn families(quick: bool) -> [Family; 3] {
    let pick = |q: &'static [u64], full: &'static [u64]| if quick { q } else { full };
    [
        Family {
            name: "2D",
            preset: "di2d-stage2",
            text: include_str!("../../certificates/problems/di2d-stage2.json"),
            nodes: pick(&[11, 21, 31], &[51, 101, 201, 401]),
        },
        Family {
            name: "4D",
            preset: "pdi4d",
            text: include_str!("../../certificates/problems/pdi4d.json"),
            nodes: pick(&[5, 7], &[11, 15, 21, 31]),
        },
        Family {
            name: "6D",
            preset: "ci6d",
            text: include_str!("../../certificates/problems/ci6d.json"),
            nodes: pick(&[3, 4], &[5, 7, 9]),
        },
    ]
}

/// The phases, in order.
const PHASES: [&str; 3] = ["solve", "prove", "verify"];

/// One measured process.
#[derive(Clone, Debug)]
pub struct Row {
    pub family: &'static str,
    pub axis_nodes: u64,
    pub nodes: u64,
    pub phase: &'static str,
    pub seconds: f64,
    /// the process's peak resident memory (VmHWM), MiB
    pub peak_mib: f64,
    /// the exit code, or -9 when it was stopped at `max_seconds`
    pub exit: i32,
}

/// The exit code of a process stopped at the time limit.
const TIMED_OUT: i32 = -9;

/// The process's VmHWM in KiB, while it runs.
fn vm_hwm(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Runs `cmd` to its end or for `limit` seconds: wall seconds, peak memory (the last VmHWM
/// seen, polled every 5 ms: the high-water mark is monotone, so only the last 5 ms can be
/// missed), exit code ([`TIMED_OUT`] when stopped).
fn measure(cmd: &mut Command, limit: f64) -> anyhow::Result<(f64, f64, i32, String)> {
    let start = Instant::now();
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn()?;
    let pid = child.id();
    let mut peak = 0u64;
    let status = loop {
        if let Some(kib) = vm_hwm(pid) {
            peak = peak.max(kib);
        }
        if let Some(s) = child.try_wait()? {
            break s.code().unwrap_or(-1);
        }
        if start.elapsed().as_secs_f64() > limit {
            child.kill().ok();
            child.wait().ok();
            break TIMED_OUT;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        e.read_to_string(&mut err).ok();
    }
    let secs = start.elapsed().as_secs_f64();
    Ok((secs, peak as f64 / 1024.0, status, err))
}

/// The preset `text` with `nodes` per axis, written to `path`; returns the node count.
fn sized_problem(text: &str, preset: &str, nodes: u64, path: &Path) -> anyhow::Result<u64> {
    let mut p: serde_json::Value = serde_json::from_str(text)?;
    let axes = p["grid"]["axes"]
        .as_array_mut()
        .ok_or_else(|| anyhow::anyhow!("{preset}: no grid.axes"))?;
    for a in axes.iter_mut() {
        a["nodes"] = serde_json::json!(nodes);
    }
    let total = nodes.pow(axes.len() as u32);
    p["name"] = serde_json::json!(format!("{preset}-{nodes}"));
    crate::solve::write_cert::write_atomic(path, serde_json::to_string_pretty(&p)?.as_bytes())?;
    Ok(total)
}

/// Least-squares slope and intercept of log10 y against log10 x (points with x, y > 0).
pub fn power_fit(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.log10(), y.log10()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    (sxx > 0.0).then(|| {
        let b = sxy / sxx;
        (b, my - b * mx)
    })
}

/// Runs every family at every size, writes the table, the fits and the plots; returns the
/// path of `scaling.md`.
pub fn run(o: &Options) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let verify = exe.with_file_name("hjrl-verify");
    anyhow::ensure!(
        verify.exists(),
        "{} is missing: build the workspace (cargo build --release)",
        verify.display()
    );
    std::fs::create_dir_all(&o.out)?;
    let mut rows = Vec::new();
    for f in families(o.quick) {
        for &k in f.nodes {
            let dir = o.out.join(format!("{}-{k}", f.preset));
            std::fs::create_dir_all(&dir)?;
            let problem = dir.join("problem.json");
            let nodes = sized_problem(f.text, f.preset, k, &problem)?;
            let cert = dir.join("c.cert.json");
            for phase in PHASES {
                let mut cmd = match phase {
                    "solve" => {
                        let mut c = Command::new(&exe);
                        c.arg("solve")
                            .arg(&problem)
                            .arg("-o")
                            .arg(&cert)
                            .args(["--no-prove", "--quiet"]);
                        c
                    }
                    "prove" => {
                        let mut c = Command::new(&exe);
                        c.arg("prove").arg(&cert).arg("--quiet");
                        c
                    }
                    _ => {
                        let mut c = Command::new(&verify);
                        c.arg(&cert).arg("--quiet");
                        c
                    }
                };
                let (seconds, peak_mib, exit, err) = measure(&mut cmd, o.max_seconds)?;
                anyhow::ensure!(
                    exit == 0 || exit == TIMED_OUT || (phase == "verify" && exit == 1),
                    "{} {phase} {}: exit {exit}: {err}",
                    f.name,
                    problem.display()
                );
                rows.push(Row {
                    family: f.name,
                    axis_nodes: k,
                    nodes,
                    phase,
                    seconds,
                    peak_mib,
                    exit,
                });
                // the table so far, so that a long run can be read while it goes on
                write_outputs(&o.out, &rows)?;
                if exit == TIMED_OUT {
                    break;
                }
            }
        }
    }
    write_outputs(&o.out, &rows)?;
    Ok(o.out.join("scaling.md"))
}

/// The fitted exponent of (family, phase) for time (`mem` false) or memory.
fn exponent(rows: &[Row], family: &str, phase: &str, mem: bool) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.family == family && r.phase == phase && r.exit != TIMED_OUT)
        .map(|r| (r.nodes as f64, if mem { r.peak_mib } else { r.seconds }))
        .collect();
    power_fit(&pts)
}

fn write_outputs(out: &Path, rows: &[Row]) -> anyhow::Result<()> {
    let mut csv = String::from("family,axis_nodes,nodes,phase,seconds,peak_mib,exit\n");
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},{},{:.4},{:.1},{}\n",
            r.family, r.axis_nodes, r.nodes, r.phase, r.seconds, r.peak_mib, r.exit
        ));
    }
    crate::solve::write_cert::write_atomic(&out.join("scaling.csv"), csv.as_bytes())?;
    let mut md = String::from(
        "# Scaling: solve, prove and verify against the node count\n\n\
         Each phase is one process of the real binaries (`hjrl solve --no-prove`, `hjrl prove`, \
         `hjrl-verify`) on the preset with the given nodes per axis; peak memory is the \
         process's VmHWM; a process past the time limit is stopped (its time is a lower bound, \
         left out of the fits) and the size's later phases are skipped. Written by \
         `hjrl experiment scaling`.\n\n\
         | family | nodes per axis | nodes | phase | seconds | peak MiB | exit |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        // a process that ends before the first 5 ms poll has no VmHWM reading
        let peak = if r.peak_mib > 0.0 {
            format!("{:.1}", r.peak_mib)
        } else {
            "n/a".into()
        };
        let (secs, exit) = if r.exit == TIMED_OUT {
            (
                format!("> {:.0} (stopped)", r.seconds),
                "timeout".to_string(),
            )
        } else {
            (format!("{:.3}", r.seconds), r.exit.to_string())
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {secs} | {peak} | {exit} |\n",
            r.family, r.axis_nodes, r.nodes, r.phase
        ));
    }
    md.push_str(
        "\n## Fitted power laws (seconds or MiB = c * nodes^b, least squares in log-log)\n\n\
         | family | phase | time exponent b | time c | memory exponent b |\n|---|---|---|---|---|\n",
    );
    let mut series_t = Vec::new();
    let mut series_m = Vec::new();
    for family in ["2D", "4D", "6D"] {
        for phase in PHASES {
            let t = exponent(rows, family, phase, false);
            let m = exponent(rows, family, phase, true);
            let show = |f: Option<(f64, f64)>, i: usize| {
                f.map_or("-".to_string(), |x| {
                    if i == 0 {
                        format!("{:.2}", x.0)
                    } else {
                        format!("{:.3e}", 10f64.powf(x.1))
                    }
                })
            };
            md.push_str(&format!(
                "| {family} | {phase} | {} | {} | {} |\n",
                show(t, 0),
                show(t, 1),
                show(m, 0)
            ));
            let pick = |mem: bool| -> Vec<(f64, f64)> {
                rows.iter()
                    .filter(|r| r.family == family && r.phase == phase)
                    .map(|r| (r.nodes as f64, if mem { r.peak_mib } else { r.seconds }))
                    .collect()
            };
            series_t.push((format!("{family} {phase}"), pick(false)));
            series_m.push((format!("{family} {phase}"), pick(true)));
        }
    }
    md.push_str(
        "\nPredicting a grid: seconds ~ c * nodes^b for its family and phase. With `--shard I/N` \
         (`deploy/`), the residual sweep and the sign walk of `hjrl-verify` and the sign search \
         of `hjrl prove` divide by N; a finite-horizon recursion does not (shard 0 runs it).\n",
    );
    crate::solve::write_cert::write_atomic(&out.join("scaling.md"), md.as_bytes())?;
    let named = |s: &[(String, Vec<(f64, f64)>)]| -> Vec<(String, Vec<(f64, f64)>)> { s.to_vec() };
    super::plot::loglog(
        &out.join("scaling_time.png"),
        "wall time against nodes",
        ("nodes", "log10 seconds"),
        &named(&series_t),
    )?;
    super::plot::loglog(
        &out.join("scaling_memory.png"),
        "peak memory against nodes",
        ("nodes", "log10 MiB"),
        &named(&series_m),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_fit_recovers_an_exponent() {
        let pts: Vec<(f64, f64)> = [10.0, 100.0, 1000.0]
            .iter()
            .map(|&x: &f64| (x, 3.0 * x.powf(1.5)))
            .collect();
        let (b, a) = power_fit(&pts).unwrap();
        assert!(
            (b - 1.5).abs() < 1e-12 && (10f64.powf(a) - 3.0).abs() < 1e-9,
            "{b} {a}"
        );
        assert!(power_fit(&pts[..1]).is_none());
    }
}
