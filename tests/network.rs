//! Network certificates written by `scripts/export_siren.py` from arrays made in Python.

use crate::util::*;
use std::path::Path;

/// A seeded 2-16-16-1 SIREN in the DeepReach key layout, saved as .npz by numpy.
fn siren_npz(dir: &Path) -> std::path::PathBuf {
    let npz = dir.join("siren.npz");
    crate::util::siren_npz(&npz, &[2, 16, 16, 1], 3);
    npz
}

fn export(dir: &Path, npz: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(python()
        .arg(root().join("scripts/export_siren.py"))
        .arg("--problem")
        .arg(preset("di2d-stage2"))
        .arg("--weights")
        .arg(npz)
        .arg("--out")
        .arg(&cert)
        .args(extra));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

#[test]
fn python_export_round_trips_and_verifies_its_modulus() {
    let dir = tempdir();
    let npz = siren_npz(dir.path());
    let cert = export(dir.path(), &npz, "net", &[]);
    let c = read_json(&cert);
    assert_eq!(c["value"]["kind"], "network");
    assert_eq!(c["value"]["layers"][0]["weight"], "net.net.0.0.weight");
    assert_eq!(c["value"]["layers"][2]["activation"], "identity");
    // [-2.5, 2.5] scaled to [-1, 1]: 0.4 exactly
    assert_eq!(c["value"]["input"]["scale"][0], "0.4");
    // without hints every network check fails, naming the hint (the checker does not
    // search for the partition)
    let o = run(hjrl_verify().arg(&cert));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(t.contains("hints.residual: missing"), "{t}");
    prove(&cert);
    // no residual claim: the check says so, and the proved number; a flag supplies one
    let o = run(hjrl_verify().arg(&cert));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(
        t.contains("a safetensors network 2-16-16-1 (337 parameters"),
        "{t}"
    );
    assert!(
        t.contains("claims.bellman_residual: missing; proved sup"),
        "{t}"
    );
    let o = run(hjrl_verify().arg(&cert).args(["--max-residual", "1"]));
    assert_eq!(code(&o), 0, "{}", text(&o));
    // a residual claim is checked over the continuum: a loose one holds, a tiny one is
    // refuted at a proved point
    let cert2 = export(dir.path(), &npz, "net2", &["--claim", "bellman_residual=1"]);
    prove(&cert2);
    let o = run(hjrl_verify().arg(&cert2));
    let t = text(&o);
    assert_eq!(code(&o), 0, "{t}");
    assert!(t.contains("bellman_residual       pass"), "{t}");
    assert!(t.contains("sup over the ROI of |W(x) - (TW)(x)| <="), "{t}");
    let o = run(hjrl_verify().arg(&cert2).args(["--max-residual", "1e-6"]));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(t.contains("(the claim is false)"), "{t}");
    // --tighten: every upper-bound claim becomes what the checker proves, which verifies
    let o = run(hjrl()
        .args([
            "prove",
            "--tighten",
            "--lipschitz-cells",
            "4",
            "--hjb-cells",
            "8",
        ])
        .arg(&cert2));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(
        text(&o).contains("tightened: bellman_residual 1 -> "),
        "{}",
        text(&o)
    );
    let claims = read_json(&cert2)["claims"].clone();
    let residual: f64 = claims["bellman_residual"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        residual < 1.0 && claims["lipschitz"].is_string() && claims["hjb_residual"].is_string(),
        "{claims}"
    );
    let json = dir.path().join("tight.json");
    let o = run(hjrl_verify().arg(&cert2).arg("--json").arg(&json));
    assert_eq!(code(&o), 0, "{}", text(&o));
    for row in read_json(&json)["checks"].as_array().unwrap() {
        if ["bellman_residual", "lipschitz", "hjb_residual"]
            .contains(&row["name"].as_str().unwrap())
        {
            assert_eq!(row["claimed"], row["proved"], "{row}");
        }
    }
}

#[test]
fn a_changed_weights_file_is_an_input_error() {
    let dir = tempdir();
    let npz = siren_npz(dir.path());
    let cert = export(dir.path(), &npz, "net", &[]);
    let st = dir.path().join("net.safetensors");
    let mut bytes = std::fs::read(&st).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0x40; // one weight changed
    std::fs::write(&st, &bytes).unwrap();
    let o = run(hjrl_verify().arg(&cert).arg("--quiet"));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(
        text(&o).contains("value.sha256: sha256 mismatch"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("net.safetensors"), "{}", text(&o));
}

/// Adds `delta` to the first entry of tensor `name` of the certificate's weights file and
/// writes the new sha256 into the certificate: a network that differs in one weight and
/// passes `integrity`.
fn change_one_weight(cert: &Path, name: &str, delta: f32) {
    let st = cert.parent().unwrap().join("net.safetensors");
    let mut bytes = std::fs::read(&st).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let off = 8 + n + header[name]["data_offsets"][0].as_u64().unwrap() as usize;
    let v = f32::from_le_bytes(bytes[off..off + 4].try_into().unwrap()) + delta;
    bytes[off..off + 4].copy_from_slice(&v.to_le_bytes());
    std::fs::write(&st, &bytes).unwrap();
    let mut c = read_json(cert);
    c["value"]["sha256"] = serde_json::Value::String(hjrl::format::sha256_hex(&bytes));
    std::fs::write(cert, serde_json::to_string_pretty(&c).unwrap()).unwrap();
}

/// A tiny training configuration (seconds in CI).
fn tiny_config(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("tiny.json");
    std::fs::write(
        &p,
        r#"{"hidden": [16, 16], "batch": 256, "iterations": 24, "checkpoint_every": 8, "seed": 5}"#,
    )
    .unwrap();
    p
}

fn train(dir: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(hjrl()
        .arg("train")
        .arg(preset("di2d-stage2"))
        .arg("-o")
        .arg(&cert)
        .arg("--config")
        .arg(tiny_config(dir))
        .arg("--quiet")
        .args(extra));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

/// `hjrl train` writes a certificate the checker verifies (integrity, the modulus and the
/// continuum residual claim), which fails the gate once one weight is changed; a loss log with both losses for every iteration, and
/// the same network twice for the same seed; a run stopped at a checkpoint and resumed ends
/// with the same weights as an uninterrupted one.
#[test]
fn training_is_deterministic_resumable_and_certified() {
    let dir = tempdir();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let c = dir.path().join("c");
    for d in [&a, &b, &c] {
        std::fs::create_dir_all(d).unwrap();
    }
    let cert = train(&a, "net", &[]);
    train(&b, "net", &[]);
    train(&c, "net", &["--iterations", "16"]);
    train(&c, "net", &["--resume"]);
    let bytes = |d: &Path| std::fs::read(d.join("net.safetensors")).unwrap();
    assert_eq!(bytes(&a), bytes(&b), "same seed, same network");
    assert_eq!(bytes(&a), bytes(&c), "resumed run = uninterrupted run");
    let log = std::fs::read_to_string(a.join("net.train.csv")).unwrap();
    let rows: Vec<&str> = log.lines().collect();
    assert_eq!(rows[0], "iteration,td_loss,hjb_loss,lr,seconds");
    assert_eq!(rows.len(), 25);
    let resumed = std::fs::read_to_string(c.join("net.train.csv")).unwrap();
    assert_eq!(
        resumed.lines().count(),
        25,
        "the resumed log has every iteration once"
    );
    for r in &rows[1..] {
        let v: Vec<f64> = r.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(
            v[1].is_finite() && v[1] >= 0.0 && v[2].is_finite() && v[2] >= 0.0,
            "{r}"
        );
    }
    let o = run(hjrl_verify().arg(&cert));
    let t = text(&o);
    assert_eq!(code(&o), 0, "{t}");
    assert!(t.contains("integrity              pass"), "{t}");
    assert!(t.contains("contraction            pass"), "{t}");
    assert!(t.contains("bellman_residual       pass"), "{t}");
    assert!(t.contains("a safetensors network 2-16-16-1"), "{t}");
    // the gate: one weight changed (and the hash updated, so integrity passes) fails it
    change_one_weight(&cert, "layers.2.weight", 0.25);
    let o = run(hjrl_verify().arg(&cert));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(t.contains("integrity              pass"), "{t}");
    assert!(t.contains("bellman_residual       FAIL"), "{t}");
    // another seed gives another network
    let d = dir.path().join("d");
    std::fs::create_dir_all(&d).unwrap();
    train(&d, "net", &["--seed", "6"]);
    assert_ne!(bytes(&a), bytes(&d));
}

/// `hjrl compare` against a grid (max/mean |W - V|, JSON, three heatmaps) and
/// `hjrl plot-losses`.
#[test]
fn compare_and_plot_losses() {
    let dir = tempdir();
    let net = train(dir.path(), "net", &[]);
    let grid = solve(&preset("di2d-51"), dir.path(), "grid", &[]);
    let json = dir.path().join("cmp.json");
    let plots = dir.path().join("plots");
    let o = run(hjrl()
        .arg("compare")
        .arg(&net)
        .arg(&grid)
        .arg("--json")
        .arg(&json)
        .arg("--plots")
        .arg(&plots));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let v = read_json(&json);
    assert_eq!(v["nodes"], 51 * 51);
    let (max, mean) = (
        v["max_abs_err"].as_f64().unwrap(),
        v["mean_abs_err"].as_f64().unwrap(),
    );
    assert!(max.is_finite() && mean <= max && mean > 0.0, "{v}");
    for f in ["pde_value.png", "learned_value.png", "error.png"] {
        assert!(plots.join(f).exists(), "{f}");
    }
    let png = dir.path().join("losses.png");
    let o = run(hjrl()
        .arg("plot-losses")
        .arg(dir.path().join("net.train.csv"))
        .arg("-o")
        .arg(&png));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
}

/// `hjrl experiment stage2` end to end with a tiny training budget: both certificates, both
/// reports, the comparison and the pictures.
#[test]
fn stage2_experiment_writes_everything() {
    let dir = tempdir();
    let out = dir.path().join("s2");
    let o = run(hjrl()
        .args(["experiment", "stage2", "--out"])
        .arg(&out)
        .arg("--config")
        .arg(tiny_config(dir.path())));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let s = read_json(&out.join("stage2.json"));
    assert_eq!(s["iterations"], 24);
    assert_eq!(s["nodes"], 201 * 201);
    assert!(s["max_abs_err"].as_f64().unwrap() >= s["mean_abs_err"].as_f64().unwrap());
    assert_eq!(s["verdicts"]["grid"], "Verified");
    for f in [
        "grid.report.json",
        "net.report.json",
        "pde_value.png",
        "learned_value.png",
        "error.png",
        "losses.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
}

/// `hjrl experiment lambda-sweep` with a tiny budget: one run per lambda, the overlaid
/// curves, and lambda_sweep.json with all 5 runs.
#[test]
fn lambda_sweep_experiment() {
    let dir = tempdir();
    let out = dir.path().join("ls");
    let o = run(hjrl()
        .args(["experiment", "lambda-sweep", "--out"])
        .arg(&out)
        .arg("--config")
        .arg(tiny_config(dir.path()))
        .args(["--iterations", "6"]));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let s = read_json(&out.join("lambda_sweep.json"));
    let runs = s["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 5);
    assert_eq!(runs[4]["lambda"], "3");
    assert!(runs.iter().all(|r| r["iterations"] == 6));
    assert!(out.join("lambda_td_loss.png").exists() && out.join("lambda_hjb_loss.png").exists());
}

/// Bad training inputs are input errors (exit 2) naming the file and the field, and leave
/// no output behind.
#[test]
fn bad_training_inputs_are_refused() {
    let dir = tempdir();
    let out = dir.path().join("x.cert.json");
    let cases: [(&str, Option<&str>, &str); 4] = [
        ("di2d-stage2", Some(r#"{"batch": 0}"#), "batch: must be > 0"),
        (
            "di2d-stage2",
            Some(r#"{"tau": 2}"#),
            "tau: 2 must be in (0, 1]",
        ),
        (
            "di2d-stage2",
            Some(r#"{"bogus": 1}"#),
            "unknown field `bogus`",
        ),
        (
            "di2d-stage1-T2",
            None,
            "horizon: the TD trainer learns the stationary",
        ),
    ];
    for (problem, config, message) in cases {
        let mut cmd = hjrl();
        cmd.arg("train")
            .arg(preset(problem))
            .arg("-o")
            .arg(&out)
            .arg("--quiet");
        if let Some(c) = config {
            let p = dir.path().join("bad.json");
            std::fs::write(&p, c).unwrap();
            cmd.arg("--config").arg(&p);
        }
        let o = run(&mut cmd);
        assert_eq!(code(&o), 2, "{message}: {}", text(&o));
        assert!(text(&o).contains(message), "{message}: {}", text(&o));
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with('x'))
            .collect();
        assert!(left.is_empty(), "{message}: files left behind");
    }
}

/// The network checks on a coarse copy of the Stage II problem (41 x 41 nodes): the sign
/// check counts the cells where W < 0 is not proved, the residual row carries its histogram
/// and the box where the bound is attained, and `--junit` lists every check.
#[test]
fn network_sign_and_residual_report() {
    let dir = tempdir();
    let mut p = read_json(&preset("di2d-stage2"));
    for k in 0..2 {
        p["grid"]["axes"][k]["nodes"] = serde_json::json!(41);
    }
    let problem = dir.path().join("coarse.json");
    std::fs::write(&problem, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    let cert = dir.path().join("net.cert.json");
    let o = run(hjrl()
        .arg("train")
        .arg(&problem)
        .arg("-o")
        .arg(&cert)
        .arg("--config")
        .arg(tiny_config(dir.path()))
        .arg("--quiet"));
    assert_eq!(code(&o), 0, "{}", text(&o));
    // the sign threshold below needs the sign hint, which `hjrl prove` writes for sign claims
    // or when asked (`hjrl train` claims none here)
    prove_with(&cert, &["--sign"]);
    let report = dir.path().join("r.json");
    let junit = dir.path().join("j.xml");
    let o = run(hjrl_verify()
        .arg(&cert)
        .args(["--max-sign-mismatches", "0", "--json"])
        .arg(&report)
        .arg("--junit")
        .arg(&junit));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(t.contains("sign                   FAIL"), "{t}");
    let r = read_json(&report);
    let checks = r["checks"].as_array().unwrap();
    let row = |name: &str| checks.iter().find(|c| c["name"] == name).unwrap().clone();
    let sign = row("sign");
    let mismatched = sign["cells"]["mismatched"].as_u64().unwrap();
    assert!(mismatched > 0 && mismatched <= 1600, "{sign}");
    let res = row("bellman_residual");
    assert_eq!(res["status"], "pass", "{res}");
    let hist = res["histogram"].as_array().unwrap();
    let total: u64 = hist.iter().map(|b| b["cells"].as_u64().unwrap()).sum();
    assert_eq!(total, 1600, "one entry per starting cell: {res}");
    assert_eq!(res["attained_at"].as_array().unwrap().len(), 2);
    let xml = std::fs::read_to_string(&junit).unwrap();
    for name in ["integrity", "contraction", "bellman_residual", "sign"] {
        assert!(xml.contains(&format!("name=\"{name}\"")), "{xml}");
    }
    // allowing every cell to mismatch passes the gate
    let o = run(hjrl_verify()
        .arg(&cert)
        .args(["--max-sign-mismatches", "1600"]));
    assert_eq!(code(&o), 0, "{}", text(&o));
    // the search flags are the prover's: a starting partition beyond the box budget is
    // refused before allocating; `hjrl-verify` still parses them and ignores them
    let o = run(hjrl()
        .args(["prove", "--quiet"])
        .arg(&cert)
        .args(["--residual-cells", "100000"]));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--residual-cells"), "{}", text(&o));
    let o = run(hjrl_verify().arg(&cert).args([
        "--residual-cells",
        "100000",
        "--max-sign-mismatches",
        "1600",
    ]));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

/// The number after `key` in `detail` (up to the next ';', ',' or space).
fn number_after(detail: &str, key: &str) -> f64 {
    let at = detail
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {detail}"))
        + key.len();
    let rest = &detail[at..];
    let end = rest.find([';', ',', ' ']).unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("not a number after `{key}` in {detail}"))
}

/// `lipschitz` and `hjb_residual` of a network: loose claims pass; the bounds are ordered
/// (lower <= proved <= the naive product); `hjrl prove --lipschitz-method lp` writes LP dual
/// vectors that the checker uses on the leaves it marks; claims below the proved lower
/// bounds are refuted; `hjrl-verify` ignores the old search flags but refuses a bad value.
#[test]
fn network_lipschitz_and_hjb_rows() {
    let dir = tempdir();
    let npz = siren_npz(dir.path());
    let cert = export(
        dir.path(),
        &npz,
        "net",
        &[
            "--claim",
            "bellman_residual=1",
            "--claim",
            "hjb_residual=1000",
        ],
    );
    let small = ["--lipschitz-cells", "8", "--hjb-cells", "16"];
    let json = dir.path().join("r.json");
    let find = |rep: &serde_json::Value, name: &str| {
        rep["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap_or_else(|| panic!("no {name} in {rep}"))
            .clone()
    };
    let mut proved_by = Vec::new();
    // the LP run: the ROI as one box, not split (depth 0), where the LP beats the interval
    // and Taylor-model Jacobians; the hint marks it and carries its dual vectors
    for (method, cells, depth) in [("interval", "8", "12"), ("lp", "1", "0")] {
        prove_with(
            &cert,
            &[
                "--lipschitz-method",
                method,
                "--lipschitz-cells",
                cells,
                "--lipschitz-depth",
                depth,
                "--hjb-cells",
                "16",
            ],
        );
        let o = run(hjrl_verify()
            .arg(&cert)
            .args(["--lipschitz-method", "both", "--json"])
            .arg(&json));
        let t = text(&o);
        assert_eq!(code(&o), 0, "{t}");
        let lip = find(&read_json(&json), "lipschitz");
        let d = lip["detail"].as_str().unwrap().to_string();
        let proved: f64 = lip["proved"].as_str().unwrap().parse().unwrap();
        let naive = number_after(&d, "naive product of layer norms ");
        let lower = number_after(&d, "||grad W||_1 >= ");
        assert!(0.0 < lower && lower <= proved && proved <= naive, "{d}");
        assert_eq!(d.contains("(1 with the LP bound)"), method == "lp", "{d}");
        proved_by.push((proved, lower, d));
    }
    let roi_interval = number_after(&proved_by[1].2, "ROI as one box: interval Jacobian ");
    assert!(proved_by[1].0 < roi_interval, "{proved_by:?}");
    let rep = read_json(&json);
    let lower = proved_by[0].1;
    let hjb = find(&rep, "hjb_residual");
    assert_eq!(hjb["status"], "pass", "{hjb}");
    assert!(hjb["histogram"].as_array().is_some_and(|h| !h.is_empty()));
    let hjb_lower = number_after(hjb["detail"].as_str().unwrap(), ">= ");
    // claims below the proved lower bounds are false
    let bad = export(
        dir.path(),
        &npz,
        "bad",
        &[
            "--claim",
            "bellman_residual=1",
            "--claim",
            &format!("lipschitz={:e}", 0.5 * lower),
            "--claim",
            &format!("hjb_residual={:e}", 0.5 * hjb_lower),
        ],
    );
    prove_with(&bad, &small);
    let hjb_npy = dir.path().join("hjb.npy");
    let o = run(hjrl_verify().arg(&bad).arg("--hjb-cells-out").arg(&hjb_npy));
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    // --hjb-cells-out: one proved bound per cell of the 16 x 16 partition, each at least the
    // proved lower bound's cell and all of them positive
    let (shape, bounds) = read_npy(&hjb_npy);
    assert_eq!(shape, [16, 16]);
    assert!(bounds.iter().all(|b| *b > 0.0), "{bounds:?}");
    let top = bounds.iter().copied().fold(0.0f64, f64::max);
    assert!(
        top >= hjb_lower * (1.0 - 1e-9),
        "max cell bound {top} < lower {hjb_lower}"
    );
    let lines: Vec<&str> = t.lines().collect();
    for name in ["lipschitz", "hjb_residual"] {
        let i = lines
            .iter()
            .position(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no {name} row in {t}"));
        assert!(lines[i].contains("FAIL"), "{t}");
        assert!(lines[i + 1].contains("(the claim is false)"), "{t}");
    }
    let o = run(hjrl_verify()
        .arg(&cert)
        .args(["--lipschitz-method", "simplex"]));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--lipschitz-method"), "{}", text(&o));
}

/// A shrunk Dubins preset and the Air3D preset as a discounted travel-cost game (a
/// stationary value), with dt 0.1 so that next states cross the heading's seam.
fn unicycle_problems(dir: &Path) -> Vec<(&'static str, std::path::PathBuf)> {
    let mut dubins = read_json(&preset("dubins3d"));
    for (k, n) in [9, 9, 8].iter().enumerate() {
        dubins["grid"]["axes"][k]["nodes"] = serde_json::json!(n);
    }
    dubins["dt"] = serde_json::json!("0.1");
    let mut game = crate::audit::air3d_discounted(&[9, 8, 8]);
    game["dt"] = serde_json::json!("0.1");
    [("dubins", dubins), ("air3d-game", game)]
        .into_iter()
        .map(|(name, p)| {
            let path = dir.join(format!("{name}.problem.json"));
            write_json(&path, &p);
            (name, path)
        })
        .collect()
}

/// `hjrl train PROBLEM` with the tiny configuration and no proofs: DIR/NAME.cert.json.
fn train_unproved(dir: &Path, problem: &Path, name: &str) -> std::path::PathBuf {
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(hjrl()
        .arg("train")
        .arg(problem)
        .arg("-o")
        .arg(&cert)
        .arg("--config")
        .arg(tiny_config(dir))
        .args(["--quiet", "--no-prove"]));
    assert_eq!(code(&o), 0, "{name}: {}", text(&o));
    cert
}

/// Networks of the nonlinear systems (issue 18): `hjrl train` learns Dubins (periodic
/// heading) and the Air3D game (the TD target's max over the pursuer inside the evader's
/// optimum), `hjrl prove --tighten` finds every network proof, and the checker verifies the
/// result; a Bellman residual claim of half the sampled residual is refuted.
#[test]
fn networks_of_nonlinear_systems_and_games_verify() {
    let dir = tempdir();
    let small = [
        "--tighten",
        "--residual-budget",
        "10000",
        "--lipschitz-cells",
        "4",
        "--lipschitz-budget",
        "4000",
        "--hjb-cells",
        "4",
        "--hjb-budget",
        "10000",
    ];
    for (name, problem) in unicycle_problems(dir.path()) {
        let cert = train_unproved(dir.path(), &problem, name);
        prove_with(&cert, &small);
        let json = dir.path().join(format!("{name}.report.json"));
        let o = run(hjrl_verify().arg(&cert).arg("--json").arg(&json));
        let t = text(&o);
        assert_eq!(code(&o), 0, "{name}: {t}");
        let rep = read_json(&json);
        let residual = rep["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "bellman_residual")
            .unwrap()
            .clone();
        assert_eq!(residual["status"], "pass", "{name}: {residual}");
        // half the residual sampled at states of the ROI (in f64) is a false claim
        let mut c = read_json(&cert);
        let sampled = c["solver"]["sampled_residual"].as_f64().unwrap();
        assert!(sampled > 0.0, "{name}: {c}");
        c["claims"]["bellman_residual"] = serde_json::json!(format!("{:e}", 0.5 * sampled));
        write_json(&cert, &c);
        let o = run(hjrl_verify().arg(&cert));
        assert_eq!(code(&o), 1, "{name}: {}", text(&o));
        assert!(
            text(&o).contains("bellman_residual       FAIL"),
            "{}",
            text(&o)
        );
    }
}

/// A claim whose search stops short of it (a 3-D Lipschitz search of 16 boxes, far from
/// 1.25x the sampled gradient) is reported by `hjrl prove` (`short:`), left as it is and
/// refuted by the checker; with `--raise-unreached` (what `hjrl train` does) it is set to the
/// bound its hint proves, and the certificate verifies.
#[test]
fn claims_the_searches_stop_short_of_are_reported_or_raised() {
    let dir = tempdir();
    let (_, problem) = unicycle_problems(dir.path()).remove(0);
    let cert = train_unproved(dir.path(), &problem, "short");
    let small = [
        "--residual-budget",
        "10000",
        "--lipschitz-cells",
        "1",
        "--lipschitz-budget",
        "16",
        "--hjb-cells",
        "4",
        "--hjb-budget",
        "10000",
    ];
    let prove = |extra: &[&str]| {
        let o = run(hjrl().arg("prove").arg(&cert).args(small).args(extra));
        assert_eq!(code(&o), 0, "{}", text(&o));
        text(&o)
    };
    let claim = || {
        read_json(&cert)["claims"]["lipschitz"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let failed = |out: &str, name: &str| {
        out.lines()
            .any(|l| l.starts_with(name) && l.split_whitespace().nth(1) == Some("FAIL"))
    };
    let sampled = claim();
    let out = prove(&[]);
    assert!(out.contains("short: lipschitz claimed"), "{out}");
    assert_eq!(claim(), sampled);
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(failed(&text(&o), "lipschitz"), "{}", text(&o));
    let out = prove(&["--raise-unreached"]);
    assert!(out.contains("raised: lipschitz"), "{out}");
    let raised = claim();
    assert!(
        raised.parse::<f64>().unwrap() > sampled.parse::<f64>().unwrap(),
        "{sampled} -> {raised}"
    );
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(!failed(&text(&o), "lipschitz"), "{}", text(&o));
}

/// A network certificate of a nonlinear system with the exact held-input step (no Taylor
/// model of that flow: one predicate, `verify::network_supported`) is refused with exit 2 by
/// the checker and by `hjrl prove` alike, naming the field; `hjrl train` refuses the
/// problem too.
#[test]
fn network_values_of_unsupported_problems_are_refused_everywhere() {
    let dir = tempdir();
    let (_, problem) = unicycle_problems(dir.path()).remove(0);
    let cert = train_unproved(dir.path(), &problem, "exact");
    let mut c = read_json(&cert);
    c["problem"]["discretization"] = serde_json::json!({"step": "exact"});
    write_json(&cert, &c);
    for o in [
        run(hjrl_verify().arg(&cert)),
        run(hjrl().arg("prove").arg(&cert)),
    ] {
        let t = text(&o);
        assert_eq!(code(&o), 2, "{t}");
        assert!(
            t.contains("discretization.step") && t.contains("Euler step only"),
            "{t}"
        );
    }
    let mut p = read_json(&problem);
    p["discretization"] = serde_json::json!({"step": "exact"});
    write_json(&problem, &p);
    let o = run(hjrl()
        .arg("train")
        .arg(&problem)
        .arg("-o")
        .arg(dir.path().join("refused.cert.json"))
        .arg("--quiet"));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("discretization.step"), "{}", text(&o));
}
