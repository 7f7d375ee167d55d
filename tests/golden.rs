//! The bad-input catalogue and the golden certificate, through the real binaries.
//!
//! - every case of `certificates/bad/` (made by `scripts/make_bad_catalogue.py`, described in
//!   `certificates/README.md`): the exit code, the message naming the field, the file name,
//!   no panic text, nothing left behind (`hjrl solve`: no `-o` target and no `.npy`
//!   siblings; `hjrl import grid` / `hjrl import onnx` of a foreign file: nothing under
//!   `-o`'s folder;
//!   `hjrl-verify --json`: the report is the only file written, with verdict
//!   `error` or `refuted`), and the catalogue folder itself unchanged;
//! - the cases that need the file system at run time: symlinks out of (refused) and inside
//!   (allowed) the certificate's folder;
//! - resource limits: `--max-nodes` and `--max-bytes` on both binaries, a 10^12-node problem
//!   refused within a second;
//! - determinism: the JSON report (minus `elapsed_s`) is identical for `--threads 1`,
//!   `--threads 2` and a second run, on the golden certificate and on a finite-horizon one.

use crate::util::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn certificates() -> PathBuf {
    root().join("certificates")
}

fn good() -> PathBuf {
    certificates().join("good/di2d-51.cert.json")
}

/// One sidecar: `NAME.expect.json`.
#[derive(Debug)]
struct Expect {
    name: String,
    command: String,
    exit: i32,
    message: String,
    file: String,
    /// `hjrl import grid --values`: the foreign file, with `:VAR` for a `.mat` variable.
    values: Option<String>,
}

fn catalogue() -> Vec<Expect> {
    let dir = certificates().join("bad");
    let mut out: Vec<Expect> = std::fs::read_dir(&dir)
        .expect("certificates/bad exists")
        .flatten()
        .filter_map(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            let name = f.strip_suffix(".expect.json")?.to_string();
            let v = read_json(&e.path());
            let s = |k: &str| {
                v[k].as_str()
                    .unwrap_or_else(|| panic!("{f}: {k}"))
                    .to_string()
            };
            Some(Expect {
                name,
                command: s("command"),
                exit: v["exit"].as_i64().expect("exit") as i32,
                message: s("message"),
                file: s("file"),
                values: v["values"].as_str().map(str::to_string),
            })
        })
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// The names of the files under `dir` (recursively, relative), sorted.
fn listing(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push(p.strip_prefix(base).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Text that means a crash rather than a message.
fn assert_no_panic(what: &str, t: &str) -> Result<(), String> {
    for bad in ["panicked", "RUST_BACKTRACE", "stack backtrace", "thread '"] {
        if t.contains(bad) {
            return Err(format!("{what}: output mentions `{bad}`:\n{t}"));
        }
    }
    Ok(())
}

/// `verdict: verified` appears exactly when the exit code is 0.
fn assert_verdict_line(what: &str, code: i32, t: &str) -> Result<(), String> {
    if t.contains("verdict: verified") != (code == 0) {
        return Err(format!(
            "{what}: exit {code} but the verdict line disagrees:\n{t}"
        ));
    }
    Ok(())
}

/// Runs one catalogue case; `Err` describes what went wrong.
fn run_case(e: &Expect) -> Result<(), String> {
    let bad = certificates().join("bad");
    let tmp = tempdir();
    let what = &e.name;
    let (o, leftovers) = match e.command.as_str() {
        "verify" => {
            let report = tmp.path().join("report.json");
            let o = run(hjrl_verify()
                .arg(bad.join(format!("{}.cert.json", e.name)))
                .arg("--json")
                .arg(&report));
            // the report is the only file written, and it says why
            if listing(tmp.path()) != ["report.json"] {
                return Err(format!("{what}: files written: {:?}", listing(tmp.path())));
            }
            let r = read_json(&report);
            let verdict = match e.exit {
                2 => "error",
                1 => "refuted",
                _ => "verified",
            };
            if r["verdict"] != verdict {
                return Err(format!(
                    "{what}: report verdict {} != {verdict}",
                    r["verdict"]
                ));
            }
            if e.exit == 2 && !r["error"].as_str().unwrap_or("").contains(&e.message) {
                return Err(format!(
                    "{what}: report error {} lacks `{}`",
                    r["error"], e.message
                ));
            }
            (o, Vec::new())
        }
        "solve" => {
            let out = tmp.path().join("out");
            let cert = out.join("o.cert.json");
            let o = run(hjrl()
                .arg("solve")
                .arg(bad.join(format!("{}.problem.json", e.name)))
                .arg("-o")
                .arg(&cert)
                .arg("--quiet"));
            (o, listing(tmp.path()))
        }
        "import" => {
            let values = e.values.as_deref().ok_or(format!("{what}: no `values`"))?;
            let out = tmp.path().join("out");
            let o = run(hjrl()
                .args(["import", "grid", "--claim", "sign", "--quiet", "--problem"])
                .arg(bad.join("import.problem.json"))
                .arg("--values")
                .arg(bad.join(values))
                .arg("-o")
                .arg(out.join("o.cert.json")));
            (o, listing(tmp.path()))
        }
        "import-onnx" => {
            let out = tmp.path().join("out");
            let o = run(hjrl()
                .args(["import", "onnx", "--quiet", "--no-prove"])
                .arg(bad.join(&e.file))
                .arg("--problem")
                .arg(root().join("certificates/problems/di2d-stage2.json"))
                .arg("-o")
                .arg(out.join("o.cert.json")));
            (o, listing(tmp.path()))
        }
        c => return Err(format!("{what}: unknown command {c}")),
    };
    let t = text(&o);
    let c = code(&o);
    if c != e.exit {
        return Err(format!("{what}: exit {c}, expected {}:\n{t}", e.exit));
    }
    if !t.contains(&e.message) {
        return Err(format!("{what}: output lacks `{}`:\n{t}", e.message));
    }
    if !t.contains(&e.file) {
        return Err(format!(
            "{what}: output does not name the file {}:\n{t}",
            e.file
        ));
    }
    assert_no_panic(what, &t)?;
    if e.command == "verify" {
        assert_verdict_line(what, c, &t)?;
    }
    if !leftovers.is_empty() {
        return Err(format!(
            "{what}: hjrl {} left files behind: {leftovers:?}",
            e.command
        ));
    }
    Ok(())
}

#[test]
fn bad_input_catalogue() {
    let cases = catalogue();
    assert!(cases.len() >= 30, "only {} cases", cases.len());
    let before = listing(&certificates().join("bad"));
    // every input file named by a sidecar exists (value-missing names a missing one)
    for e in &cases {
        let input = match e.command.as_str() {
            "verify" => format!("{}.cert.json", e.name),
            "import" | "import-onnx" => e.file.clone(),
            _ => format!("{}.problem.json", e.name),
        };
        assert!(before.contains(&input), "{}: no {input}", e.name);
    }
    let failures: Vec<String> = std::thread::scope(|s| {
        let (a, b) = cases.split_at(cases.len() / 2);
        let ha = s.spawn(|| {
            a.iter()
                .filter_map(|e| run_case(e).err())
                .collect::<Vec<_>>()
        });
        let hb = s.spawn(|| {
            b.iter()
                .filter_map(|e| run_case(e).err())
                .collect::<Vec<_>>()
        });
        let mut f = ha.join().expect("thread");
        f.extend(hb.join().expect("thread"));
        f
    });
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
    assert_eq!(
        listing(&certificates().join("bad")),
        before,
        "the catalogue folder changed"
    );
}

/// The golden certificate verifies against its committed problem.
#[test]
fn golden_certificate_verifies() {
    let o = run(hjrl_verify()
        .arg(good())
        .arg("--problem")
        .arg(certificates().join("problems/di2d-51.json")));
    let t = text(&o);
    assert_eq!(code(&o), 0, "{t}");
    assert!(t.contains("verdict: verified"), "{t}");
    assert_no_panic("golden", &t).unwrap();
}

/// A copy of the golden certificate's folder in `dir`, with the certificate as JSON.
fn copy_good(dir: &Path) -> (PathBuf, Value) {
    std::fs::create_dir_all(dir).unwrap();
    for f in [
        "di2d-51.cert.json",
        "di2d-51.npy",
        "di2d-51.policy.npy",
        "di2d-51.sign.hint",
    ] {
        std::fs::copy(certificates().join("good").join(f), dir.join(f)).unwrap();
    }
    let cert = dir.join("di2d-51.cert.json");
    let v = read_json(&cert);
    (cert, v)
}

#[test]
fn symlinks_out_of_the_folder_are_refused_and_inside_allowed() {
    let tmp = tempdir();
    let (cert, mut v) = copy_good(&tmp.path().join("cert"));
    let outside = tmp.path().join("elsewhere");
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::copy(cert.with_file_name("di2d-51.npy"), outside.join("v.npy")).unwrap();
    std::os::unix::fs::symlink(outside.join("v.npy"), cert.with_file_name("out.npy")).unwrap();
    std::os::unix::fs::symlink("di2d-51.npy", cert.with_file_name("in.npy")).unwrap();

    v["value"]["path"] = json!("out.npy");
    write_json(&cert, &v);
    let report = tmp.path().join("r.json");
    let o = run(hjrl_verify().arg(&cert).arg("--json").arg(&report));
    let t = text(&o);
    assert_eq!(code(&o), 2, "{t}");
    for want in [
        "value.path: refused path: `out.npy`",
        "outside the certificate's folder",
        "di2d-51.cert.json",
    ] {
        assert!(t.contains(want), "lacks `{want}`:\n{t}");
    }
    assert_no_panic("symlink out", &t).unwrap();
    assert_eq!(read_json(&report)["verdict"], "error");

    v["value"]["path"] = json!("in.npy");
    write_json(&cert, &v);
    let o = run(hjrl_verify().arg(&cert).arg("--quiet"));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

#[test]
fn max_bytes_is_enforced_on_every_file() {
    let tmp = tempdir();
    let out = tmp.path().join("out/o.cert.json");
    let problem = certificates().join("problems/di2d-51.json");
    let cases: [(std::process::Output, &[&str]); 3] = [
        // the certificate itself
        (
            run(hjrl_verify().arg(good()).args(["--max-bytes", "1000"])),
            &[
                "di2d-51.cert.json: limit exceeded: file is",
                "over the limit of 1000 (--max-bytes)",
            ],
        ),
        // the value file: the certificate (about 2 KB) fits, the grid (20936 bytes) does not
        (
            run(hjrl_verify().arg(good()).args(["--max-bytes", "4096"])),
            &["di2d-51.npy: value.path: limit exceeded: file is 20936 bytes"],
        ),
        // the problem file of `hjrl solve`
        (
            run(hjrl()
                .arg("solve")
                .arg(&problem)
                .args(["--max-bytes", "100", "-o"])
                .arg(&out)),
            &["di2d-51.json: limit exceeded: file is", "(--max-bytes)"],
        ),
    ];
    for (o, wants) in &cases {
        let t = text(o);
        assert_eq!(code(o), 2, "{t}");
        for want in *wants {
            assert!(t.contains(want), "lacks `{want}`:\n{t}");
        }
        assert_no_panic("max-bytes", &t).unwrap();
    }
    assert!(listing(tmp.path()).is_empty(), "{:?}", listing(tmp.path()));
}

#[test]
fn max_nodes_is_enforced_before_allocating() {
    let tmp = tempdir();
    // the golden grid has 51 x 51 = 2601 nodes
    let o = run(hjrl_verify().arg(good()).args(["--max-nodes", "2600"]));
    let t = text(&o);
    assert_eq!(code(&o), 2, "{t}");
    assert!(
        t.contains(
            "problem.grid.axes: limit exceeded: the grid has more than 2600 nodes (--max-nodes)"
        ),
        "{t}"
    );
    let o = run(hjrl_verify()
        .arg(good())
        .args(["--max-nodes", "2601", "--quiet"]));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let out = tmp.path().join("out/o.cert.json");
    let o = run(hjrl()
        .arg("solve")
        .arg(certificates().join("problems/di2d-51.json"))
        .args(["--max-nodes", "2600", "-o"])
        .arg(&out));
    let t = text(&o);
    assert_eq!(code(&o), 2, "{t}");
    assert!(t.contains("(--max-nodes)"), "{t}");
    assert!(listing(tmp.path()).is_empty(), "{:?}", listing(tmp.path()));

    // 10^12 nodes: refused instantly by both binaries
    let huge_problem = certificates().join("bad/solve-too-many-nodes.problem.json");
    let huge_cert = certificates().join("bad/too-many-nodes.cert.json");
    let start = Instant::now();
    let o = run(hjrl().arg("solve").arg(&huge_problem).arg("-o").arg(&out));
    assert_eq!(code(&o), 2, "{}", text(&o));
    let o2 = run(hjrl_verify().arg(&huge_cert).arg("--quiet"));
    assert_eq!(code(&o2), 2, "{}", text(&o2));
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(2),
        "10^12-node inputs took {took:?}"
    );
    assert!(listing(tmp.path()).is_empty());
}

/// The report without its timing.
fn report_without_time(cert: &Path, dir: &Path, threads: &str, tag: &str) -> Value {
    let report = dir.join(format!("report-{tag}.json"));
    let o = run(hjrl_verify()
        .arg(cert)
        .args(["--threads", threads, "--quiet", "--json"])
        .arg(&report));
    assert!(code(&o) <= 1, "{}", text(&o));
    let mut r = read_json(&report);
    r.as_object_mut().unwrap().remove("elapsed_s");
    r
}

fn assert_deterministic(cert: &Path, dir: &Path) {
    let one = report_without_time(cert, dir, "1", "t1");
    let two = report_without_time(cert, dir, "2", "t2");
    let again = report_without_time(cert, dir, "2", "t2-again");
    assert_eq!(one["verdict"], "verified", "{one}");
    assert_eq!(one, two, "--threads 1 and --threads 2 differ");
    assert_eq!(two, again, "two runs differ");
    let proved: Vec<&Value> = one["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| &c["proved"])
        .collect();
    assert!(
        proved.iter().any(|p| p.is_string()),
        "no proved numbers: {one}"
    );
}

#[test]
fn verdicts_and_numbers_do_not_depend_on_threads_or_runs() {
    let tmp = tempdir();
    assert_deterministic(&good(), tmp.path());
    // a finite-horizon certificate (T = 1, K = 20 steps), solved here
    let problem = tmp.path().join("finite.json");
    write_json(
        &problem,
        &di_problem(31, "2.5", "0.5", json!({"finite": "1"})),
    );
    let cert = solve(&problem, tmp.path(), "finite", &[]);
    // only the residual and modulus claims: the solver's sign claims do not hold on this
    // coarse finite-horizon grid (numerical diffusion makes V slightly negative outside)
    let mut c = read_json(&cert);
    let claims = c["claims"].as_object_mut().unwrap();
    claims.retain(|k, _| k == "contraction_modulus" || k == "bellman_residual");
    write_json(&cert, &c);
    assert_deterministic(&cert, tmp.path());
}
