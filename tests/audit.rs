//! Regression tests of the soundness/robustness audit (issue 13), through the real binaries:
//! every claim is consumed, no vacuous pass, no finite-horizon network, complete
//! `--show-problem`, failed outputs are errors, and no input panics, aborts or hangs.

use crate::util::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// An n-D linear problem: x_i' = x_{i+1} (a nilpotent chain) or, with `rotate`, a
/// rotation in the first two coordinates; the last coordinate is driven by `actions`
/// evenly spaced controls in [-1, 1]; the target is the disc of radius 0.5 in the first
/// min(n, 2) coordinates.
fn linear_problem(n: usize, nodes: u64, actions: usize, horizon: Value, rotate: bool) -> Value {
    let mut a = vec![vec!["0".to_string(); n]; n];
    for (i, row) in a.iter_mut().enumerate().take(n.saturating_sub(1)) {
        row[i + 1] = "1".into();
    }
    if rotate && n >= 2 {
        a[1][0] = "-1".into();
    }
    let b: Vec<Vec<String>> = (0..n)
        .map(|i| vec![if i + 1 == n { "1" } else { "0" }.to_string()])
        .collect();
    let acts: Vec<Value> = (0..actions)
        .map(|k| {
            let q = if actions == 1 {
                0.0
            } else {
                -1.0 + 2.0 * k as f64 / (actions - 1) as f64
            };
            json!([format!("{q}")])
        })
        .collect();
    let axes: Vec<Value> = (0..n)
        .map(|_| json!({"lo": "-1", "hi": "1", "nodes": nodes}))
        .collect();
    json!({
        "schema": "hjrl/problem/v1",
        "system": {"kind": "linear", "a": a, "b": b},
        "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": acts},
        "cost": {"kind": "travel", "alpha": "1", "radius": "0.5",
                 "coords": (0..n.min(2)).collect::<Vec<_>>()},
        "mode": "reach", "lambda": "1", "dt": "0.05", "horizon": horizon,
        "grid": {"axes": axes, "boundary": "clamp"},
        "solver": {"tolerance": "1e-6", "max_iterations": 400}
    })
}

/// The Air3D preset as a discounted travel-cost game (lambda 1, infinite horizon: a value a
/// network can have), on a grid of `nodes`.
pub(crate) fn air3d_discounted(nodes: &[u64]) -> Value {
    let mut p = read_json(&preset("air3d"));
    p["lambda"] = json!("1");
    p["horizon"] = json!("infinite");
    p["cost"] = json!({"kind": "travel", "alpha": "1", "radius": "5", "coords": [0, 1]});
    p["solver"] = json!({"tolerance": "1e-6", "max_iterations": 400});
    for (k, &n) in nodes.iter().enumerate() {
        p["grid"]["axes"][k]["nodes"] = json!(n);
    }
    p
}

/// Writes `problem` and solves it: the certificate.
fn grid_cert(dir: &Path, problem: &Value, name: &str) -> PathBuf {
    let p = dir.join(format!("{name}.problem.json"));
    write_json(&p, problem);
    solve(&p, dir, name, &[])
}

/// A seeded random SIREN of the given widths exported for `problem` by
/// scripts/export_siren.py (`extra`: its flags, e.g. `--claim`).
fn network_cert(
    dir: &Path,
    problem: &Value,
    widths: &[usize],
    name: &str,
    extra: &[&str],
) -> PathBuf {
    let p = dir.join(format!("{name}.problem.json"));
    write_json(&p, problem);
    let npz = dir.join(format!("{name}.npz"));
    siren_npz(&npz, widths, 7);
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(python()
        .arg(root().join("scripts/export_siren.py"))
        .arg("--problem")
        .arg(&p)
        .arg("--weights")
        .arg(&npz)
        .arg("--out")
        .arg(&cert)
        .args(extra));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

/// Sets (or with `None` removes) claim `key` of a certificate file.
fn set_claim(cert: &Path, key: &str, v: Option<Value>) {
    let mut c = read_json(cert);
    match v {
        Some(v) => c["claims"][key] = v,
        None => {
            c["claims"].as_object_mut().unwrap().remove(key);
        }
    }
    write_json(cert, &c);
}

/// Gives a certificate a value grid of its own, `f(flat index, shape, old values)` node by
/// node, in a new file beside it (hashed; the old file is left alone), then proved again
/// (`hjrl prove`: the sign hint of the new value).
fn rewrite_grid(cert: &Path, f: impl Fn(usize, &[usize], &[f64]) -> f64) {
    let mut c = read_json(cert);
    let dir = cert.parent().unwrap();
    let (shape, v) = read_npy(&dir.join(c["value"]["path"].as_str().unwrap()));
    let new: Vec<f64> = (0..v.len()).map(|i| f(i, &shape, &v)).collect();
    let bytes: Vec<u8> = new.iter().flat_map(|x| x.to_le_bytes()).collect();
    let npy = hjrl::format::npy::encode(hjrl::format::npy::Dtype::F64, &shape, &bytes);
    let name = format!(
        "{}.rewritten.npy",
        cert.file_name().unwrap().to_string_lossy()
    );
    std::fs::write(dir.join(&name), &npy).unwrap();
    c["value"]["path"] = json!(name);
    c["value"]["sha256"] = json!(hjrl::format::sha256_hex(&npy));
    c.as_object_mut().unwrap().remove("hints");
    write_json(cert, &c);
    prove(cert);
}

fn verify(cert: &Path, extra: &[&str]) -> std::process::Output {
    run(hjrl_verify().arg(cert).arg("--quiet").args(extra))
}

/// The small network search flags of `hjrl prove`: the searches stay small (the verdicts do
/// not need more).
const SMALL_SEARCH: &[&str] = &[
    "--residual-budget",
    "4000",
    "--lipschitz-cells",
    "2",
    "--hjb-cells",
    "2",
];

/// Item 1, by construction: for every claim of the schema and every value kind, a false
/// value of that claim (with a true contraction modulus beside it) never verifies.
#[test]
fn a_false_value_of_every_claim_never_verifies() {
    let dir = tempdir();
    let d = dir.path();
    let schema: Value =
        serde_json::from_slice(&run(hjrl().args(["schema", "cert"])).stdout).unwrap();
    let claims = schema["$defs"]["Claims"]["properties"]
        .as_object()
        .or_else(|| schema["definitions"]["Claims"]["properties"].as_object())
        .expect("the schema lists the claims");
    let mut names: Vec<String> = claims.keys().cloned().collect();
    names.push("future_claim".into());
    let false_value = |name: &str| -> Value {
        match name {
            "contraction_modulus" => json!("0"),
            "max_sign_mismatches" => json!(0),
            "lipschitz" => json!("0"),
            "zero_tolerance" => json!("-1"),
            // more cells than the grid has
            "min_sign_inside_cells" | "min_sign_outside_cells" => json!("1000000"),
            _ => json!("-1"),
        }
    };
    let inf = di_problem(11, "1.5", "1", json!("infinite"));
    let fin = di_problem(11, "1.5", "1", json!({"finite": "0.5"}));
    let game = air3d_discounted(&[11, 9, 10]);
    let kinds: Vec<(&str, PathBuf)> = vec![
        ("grid infinite", grid_cert(d, &inf, "gi")),
        (
            "network of the Air3D game (nonlinear, periodic heading)",
            network_cert(d, &game, &[3, 8, 1], "ng", &[]),
        ),
        ("grid finite", grid_cert(d, &fin, "gf")),
        (
            "network infinite",
            network_cert(d, &inf, &[2, 8, 1], "ni", &[]),
        ),
        (
            "network finite",
            network_cert(d, &fin, &[2, 8, 1], "nf", &[]),
        ),
    ];
    for (kind, cert) in &kinds {
        for name in &names {
            let c = d.join(format!(
                "case.{}",
                cert.file_name().unwrap().to_string_lossy()
            ));
            let mut j = read_json(cert);
            let keep = j["claims"]["contraction_modulus"].clone();
            j["claims"] = json!({"contraction_modulus": keep});
            j["claims"][name.as_str()] = false_value(name);
            write_json(&c, &j);
            if name == "max_sign_mismatches" && kind.starts_with("grid") {
                // the sign claim's false value needs a value that contradicts the tube
                rewrite_grid(&c, |_, _, _| 1.0);
            }
            if name == "max_sign_mismatches" && kind.starts_with("network") {
                let mut j = read_json(&c);
                j["value"]["output"] = json!({"scale": "0.000001", "offset": "1"});
                write_json(&c, &j);
            }
            if kind.starts_with("network") {
                // the hints of every network check, so that each claim is looked at
                prove_with(&c, SMALL_SEARCH);
            }
            let o = verify(&c, &[]);
            assert_ne!(
                code(&o),
                0,
                "{kind}: claims.{name} = {} verified: {}",
                false_value(name),
                text(&o)
            );
        }
    }
}

/// Item 1: `hjb_residual` on a grid certificate is an unchecked claim, not ignored.
#[test]
fn hjb_residual_on_a_grid_fails_as_unchecked() {
    let dir = tempdir();
    let cert = grid_cert(
        dir.path(),
        &di_problem(11, "1.5", "1", json!("infinite")),
        "g",
    );
    set_claim(&cert, "hjb_residual", Some(json!("-1")));
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("unchecked claim: hjb_residual"),
        "{}",
        text(&o)
    );
}

/// Item 2: a sign check that decides no cell does not pass, unless asked for.
#[test]
fn a_sign_check_that_decides_nothing_does_not_pass() {
    let dir = tempdir();
    let d = dir.path();
    // a rotation: A is not nilpotent, so the classifier has no exact flow
    let cert = grid_cert(d, &linear_problem(2, 9, 2, json!("infinite"), true), "rot");
    set_claim(&cert, "zero_tolerance", Some(json!("0.001")));
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("unchecked claim: zero_tolerance"),
        "{}",
        text(&o)
    );
    let o = run(hjrl_verify().arg(&cert).arg("--allow-undecided"));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(text(&o).contains("allow_undecided"), "{}", text(&o));
    assert!(text(&o).contains("vacuously"), "{}", text(&o));
    // a claimed positive decided area is false when nothing is decided, flag or not
    set_claim(&cert, "min_sign_inside_cells", Some(json!("1")));
    let o = run(hjrl_verify().arg(&cert).arg("--allow-undecided"));
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("below the claimed min_sign_inside_cells"),
        "{}",
        text(&o)
    );
    set_claim(&cert, "min_sign_inside_cells", None);
    // avoid mode with an infinite horizon
    let mut p = di_problem(9, "1.5", "1", json!("infinite"));
    p["mode"] = json!("avoid");
    let cert = grid_cert(d, &p, "avoid");
    set_claim(&cert, "max_sign_mismatches", Some(json!(0)));
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 1, "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("max_sign_mismatches") && t.contains("decided no cell"),
        "{t}"
    );
    // a negative zero tolerance is an input error naming the field
    set_claim(&cert, "zero_tolerance", Some(json!("-1")));
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("claims.zero_tolerance"), "{}", text(&o));
    let o = run(hjrl_verify().arg(&cert).args(["--zero-tolerance=-0.5"]));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--zero-tolerance"), "{}", text(&o));
}

/// Item 3: a finite-horizon network certificate is refused, naming problem.horizon.
#[test]
fn a_finite_horizon_network_is_refused() {
    let dir = tempdir();
    let p = di_problem(11, "1.5", "1", json!({"finite": "0.5"}));
    let cert = network_cert(dir.path(), &p, &[2, 8, 1], "nf", &[]);
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("problem.horizon"), "{}", text(&o));
}

/// Item 4: `--show-problem` prints the discretization, and its canonical JSON round-trips
/// every field of the embedded problem.
#[test]
fn show_problem_prints_every_field() {
    let dir = tempdir();
    let mut p = di_problem(9, "1.5", "0", json!({"finite": "0.5"}));
    p["discretization"] = json!({"step": "exact", "sign_gate": "reach"});
    let cert = grid_cert(dir.path(), &p, "disc");
    let o = run(hjrl_verify().arg(&cert).arg("--show-problem"));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("step = exact") && t.contains("sign gate = reach"),
        "{t}"
    );
    let line = t
        .lines()
        .find_map(|l| l.trim().strip_prefix("canonical problem JSON: "))
        .expect("the canonical JSON is printed");
    let printed: Value = serde_json::from_str(line).unwrap();
    let mut embedded = read_json(&cert)["problem"].clone();
    let obj = embedded.as_object_mut().unwrap();
    for k in ["name", "description", "solver"] {
        obj.remove(k);
    }
    assert_eq!(printed, embedded);
}

/// Item 5: an output that cannot be written is exit 2, whatever is written after it.
#[test]
fn a_failed_output_is_an_error_even_when_a_later_one_succeeds() {
    let dir = tempdir();
    let cert = grid_cert(
        dir.path(),
        &di_problem(11, "1.5", "1", json!("infinite")),
        "g",
    );
    set_claim(&cert, "zero_tolerance", Some(json!("0.001")));
    let r = dir.path().join("r.json");
    let o = run(hjrl_verify()
        .arg(&cert)
        .args(["--cells-out", "/nonexistent/dir/cells.npy", "--json"])
        .arg(&r));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--cells-out"), "{}", text(&o));
    assert_eq!(read_json(&r)["verdict"], "error");
}

/// The `budget` row's stated work.
fn stated_work(report: &Path) -> u64 {
    let r = read_json(report);
    let row = r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "budget")
        .unwrap_or_else(|| panic!("no budget row: {r}"))
        .clone();
    row["proved"]
        .as_str()
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap()
}

/// Runs the checker; asserts no crash, an exit code in {0, 1, 2}, and, when it checked,
/// a time within 1 us per stated unit of work plus 5 s (a hang detector, not a speed test).
fn bounded_run(cert: &Path, extra: &[&str]) -> (i32, String, f64) {
    let report = cert.with_extension("report.json");
    let t = Instant::now();
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--quiet")
        .arg("--json")
        .arg(&report)
        .args(extra));
    let secs = t.elapsed().as_secs_f64();
    let c = code(&o);
    assert!((0..=2).contains(&c), "{}", text(&o));
    if c != 2 {
        let work = stated_work(&report);
        assert!(
            secs <= work as f64 * 1e-6 + 5.0,
            "{secs} s for {work} units: {}",
            text(&o)
        );
    }
    (c, text(&o), secs)
}

/// The network searches' box budgets kept small (`hjrl prove`): the default start partitions
/// (16^n and 64^n cells asked for) are still fitted to them, which is what items 6 and 7
/// exercise.
const SMALL_BUDGETS: &[&str] = &[
    "--residual-budget",
    "2000",
    "--lipschitz-budget",
    "2000",
    "--hjb-budget",
    "2000",
];

/// Items 6 and 7: a 16-D and a 6-D network neither panic nor abort: with the default cells
/// per axis (16^16 Lipschitz, 64^6 HJB start cells asked for) the prover's start partitions
/// are fitted to the budgets; the checker's stated work follows from the hints and is
/// admitted or refused before any check runs (`--max-work` low here, so that the refusal is
/// what is tested).
#[test]
fn high_dimensional_networks_end_in_bounded_time() {
    let dir = tempdir();
    let p16 = linear_problem(16, 2, 2, json!("infinite"), false);
    let cert = network_cert(dir.path(), &p16, &[16, 2, 1], "n16", &[]);
    prove_with(&cert, SMALL_BUDGETS);
    let (c, t, _) = bounded_run(&cert, &[]);
    assert!(c == 0 || c == 1, "{t}");
    let o = verify(&cert, &["--max-work", "1000"]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--max-work"), "{}", text(&o));
    let ci6d = read_json(&preset("ci6d"));
    let cert = network_cert(dir.path(), &ci6d, &[6, 4, 1], "n6", &[]);
    let mut flags = vec!["--residual-cells", "1", "--lipschitz-cells", "1"];
    flags.extend_from_slice(SMALL_BUDGETS);
    prove_with(&cert, &flags);
    let (c, t, _) = bounded_run(&cert, &[]);
    assert!(c == 0 || c == 1, "{t}");
}

/// Item 8: a 16-D grid with a sign claim stays within the memory and work budgets.
#[test]
fn a_16d_grid_with_a_sign_claim_is_bounded() {
    let dir = tempdir();
    // the solver stops at 8 dimensions: the certificate is written here, V = -0.1 everywhere
    let p = linear_problem(16, 2, 2, json!("infinite"), false);
    let npy = hjrl::format::npy::encode_f64(&[2; 16], &vec![-0.1; 1 << 16]);
    std::fs::write(dir.path().join("g16.npy"), &npy).unwrap();
    let cert = dir.path().join("g16.cert.json");
    write_json(
        &cert,
        &json!({"schema": "hjrl/cert/v1", "problem": p,
                "value": {"kind": "grid", "path": "g16.npy", "sha256": hjrl::format::sha256_hex(&npy)},
                "claims": {"contraction_modulus": "0.96", "zero_tolerance": "0.001"}}),
    );
    let (c, t, _) = bounded_run(&cert, &[]);
    assert!(
        c == 0 || c == 1 || t.contains("--max-work") || t.contains("--max-bytes"),
        "{t}"
    );
}

/// Items 9 and 10: a wrong Stage II grid costs about what the right one costs, and the
/// two-phase search is no longer quadratic (a 5x5 grid, 16 actions, K = 400).
#[test]
fn a_wrong_grid_costs_what_a_right_one_costs() {
    let dir = tempdir();
    let d = dir.path();
    let good = solve(&preset("di2d-stage2"), d, "good", &[]);
    set_claim(&good, "zero_tolerance", Some(json!("1e-9")));
    set_claim(&good, "max_sign_mismatches", Some(json!(0)));
    let (_, _, sg) = bounded_run(&good, &[]);
    let bad = d.join("bad.cert.json");
    std::fs::copy(&good, &bad).unwrap();
    // shift by one node along x1
    rewrite_grid(&bad, |i, shape, v| {
        let (r, c) = (i / shape[1], i % shape[1]);
        v[r * shape[1] + (c + 1).min(shape[1] - 1)]
    });
    let (cb, tb, sb) = bounded_run(&bad, &[]);
    assert_eq!(cb, 1, "{tb}");
    assert!(
        sb <= 10.0 * sg + 5.0,
        "wrong grid {sb} s, right grid {sg} s"
    );
    // 16 actions, K = 400
    let p = linear_problem(2, 5, 16, json!({"finite": "20"}), false);
    let cert = grid_cert(d, &p, "k400");
    set_claim(&cert, "max_sign_mismatches", Some(json!(0)));
    let (c, t, _) = bounded_run(&cert, &[]);
    assert!(c == 0 || c == 1, "{t}");
}

/// Item 9's early stop: a grid whose sign is wrong almost everywhere stops classifying after
/// the chunk that decides the verdict, and classifies every cell when the map is asked for.
#[test]
fn a_decided_sign_check_stops_unless_the_map_is_wanted() {
    let dir = tempdir();
    let p = linear_problem(2, 41, 2, json!({"finite": "0.5"}), false);
    let cert = grid_cert(dir.path(), &p, "wrong");
    rewrite_grid(&cert, |_, _, _| -0.5);
    set_claim(&cert, "max_sign_mismatches", Some(json!(0)));
    let row = |extra: &[&str]| {
        let r = dir.path().join("r.json");
        let mut args = vec!["--json", r.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = verify(&cert, &args);
        assert_eq!(code(&o), 1, "{}", text(&o));
        let rep = read_json(&r);
        rep["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "sign")
            .unwrap()
            .clone()
    };
    let stopped = row(&[]);
    assert_eq!(stopped["status"], "fail");
    assert!(
        stopped["detail"].as_str().unwrap().contains("stopped once"),
        "{stopped}"
    );
    let cells = dir.path().join("cells.npy");
    let all = row(&["--cells-out", cells.to_str().unwrap()]);
    assert_eq!(all["status"], "fail");
    assert!(
        !all["detail"].as_str().unwrap().contains("stopped once"),
        "{all}"
    );
    let mismatched = |r: &Value| -> u64 {
        r["proved"]
            .as_str()
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(mismatched(&all) > mismatched(&stopped), "{stopped} {all}");
}
