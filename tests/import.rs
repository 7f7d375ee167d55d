//! `hjrl import grid` through the real binary, on files written by the tools' own writers
//! (`np.save`, `scipy.io.savemat`) in each tool's layout: the imported grid equals the source
//! array node for node, a foreign level set gets a `sign` verdict from `hjrl-verify`, and a
//! level set with its sign flipped is refuted. The bad foreign files are in the catalogue
//! (certificates/bad/import-*, tests/golden.rs).

use crate::util::*;
use serde_json::json;
use std::path::{Path, PathBuf};

/// A reach-cost double integrator, T = 2, r = 1.5, 41 x 31 nodes over [-10, 10] x [-6, 6]
/// (not square: a transposition shows in the shape).
fn reach_problem(dir: &Path) -> PathBuf {
    let mut p = di_problem(41, "10", "0", json!({"finite": "2"}));
    p["cost"] = json!({"kind": "reach", "radius": "1.5", "coords": [0, 1]});
    p["grid"]["axes"][1] = json!({"lo": "-6", "hi": "6", "nodes": 31});
    p.as_object_mut().unwrap().remove("solver");
    let path = dir.join("reach.json");
    write_json(&path, &p);
    path
}

/// Runs a Python snippet with numpy (and scipy) in `dir`.
fn py(dir: &Path, script: &str) {
    let o = run(python().current_dir(dir).arg("-c").arg(script));
    assert_eq!(
        code(&o),
        0,
        "python failed (numpy/scipy in .venv? scripts/setup.sh): {}",
        text(&o)
    );
}

/// `hjrl import grid --problem P --values V -o DIR/NAME.cert.json EXTRA...`.
fn import(problem: &Path, values: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    run(hjrl()
        .args(["import", "grid", "--quiet", "--problem"])
        .arg(problem)
        .arg("--values")
        .arg(values)
        .arg("-o")
        .arg(out)
        .args(extra))
}

fn sign_row(report: &serde_json::Value) -> &serde_json::Value {
    report["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .find(|c| c["name"] == "sign")
        .expect("a sign row")
}

/// The source array A[i, j] = x_i + 100 v_j (f64) and the same array in the layouts of the
/// tools: each import equals A (float32 files: A rounded to f32) entry for entry.
#[test]
fn every_layout_imports_equal_to_the_source() {
    let dir = tempdir();
    let d = dir.path();
    let problem = reach_problem(d);
    py(
        d,
        "import numpy as np, scipy.io\n\
         x, v = np.linspace(-10, 10, 41), np.linspace(-6, 6, 31)\n\
         A = np.add.outer(x, 100 * v)\n\
         np.save('a.npy', A)\n\
         np.save('c32.npy', A.astype(np.float32))\n\
         np.save('f64.npy', np.asfortranarray(A))\n\
         assert np.asfortranarray(A).flags.f_contiguous\n\
         np.save('first.npy', np.stack([A - 1, A + 1, A]).astype(np.float32))\n\
         scipy.io.savemat('last.mat', {'data': np.stack([A + 1, A], axis=-1), 'tau': [0, 2]})\n\
         scipy.io.savemat('one.mat', {'V': A[:, :, None]})\n",
    );
    let (_, a) = read_npy(&d.join("a.npy"));
    let f32_of = |x: &[f64]| x.iter().map(|&y| y as f32 as f64).collect::<Vec<_>>();
    let cases: [(&str, &[&str], bool); 5] = [
        ("c32.npy", &[], true),
        ("f64.npy", &[], false),
        ("first.npy", &[], true),
        ("last.mat:data", &[], false),
        ("one.mat", &[], false),
    ];
    for (k, (values, extra, single)) in cases.into_iter().enumerate() {
        let cert = d.join(format!("out/i{k}.cert.json"));
        let mut args = vec!["--claim", "sign", "--no-prove"];
        args.extend_from_slice(extra);
        let o = import(&problem, &d.join(values).to_string_lossy(), &cert, &args);
        assert_eq!(code(&o), 0, "{values}: {}", text(&o));
        let (shape, got) = read_npy(&d.join(format!("out/i{k}.npy")));
        assert_eq!(shape, vec![41, 31], "{values}");
        let want = if single { f32_of(&a) } else { a.clone() };
        assert_eq!(
            got, want,
            "{values}: the imported grid differs from the source"
        );
        let c = read_json(&cert);
        assert_eq!(c["claims"]["zero_tolerance"], "0", "{values}");
        assert_eq!(c["claims"]["max_sign_mismatches"], 0, "{values}");
    }
    // the first slice of the time-first stack, by index
    let cert = d.join("out/t0.cert.json");
    let o = import(
        &problem,
        &d.join("first.npy").to_string_lossy(),
        &cert,
        &["--claim", "sign", "--no-prove", "--time-index", "0"],
    );
    assert_eq!(code(&o), 0, "{}", text(&o));
    let (_, got) = read_npy(&d.join("out/t0.npy"));
    let minus_one: Vec<f64> = a.iter().map(|x| x - 1.0).collect();
    assert_eq!(got, f32_of(&minus_one));
    let c = read_json(&cert);
    assert_eq!(
        c["solver"]["time_slice"],
        json!({"axis": "first", "index": 0})
    );
}

/// A level set from an outside scheme (scripts/foreign_levelset.py: upwind / Lax-Friedrichs,
/// not hjrl's operator), imported and proved, gets a `sign` row that decided cells on both
/// sides; claiming its own mismatch count verifies, and the same level set with its sign
/// flipped is refuted by `sign` with more mismatches.
#[test]
fn a_foreign_level_set_gets_a_sign_verdict() {
    let dir = tempdir();
    let d = dir.path();
    let problem = reach_problem(d);
    let o = run(python()
        .arg(root().join("scripts/foreign_levelset.py"))
        .arg(&problem)
        .arg("--npy")
        .arg(d.join("ls.npy"))
        .arg("--mat")
        .arg(d.join("ls.mat")));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let verify = |cert: &Path| {
        let report = cert.with_extension("report.json");
        let o = run(hjrl_verify().arg(cert).arg("--json").arg(&report));
        (code(&o), read_json(&report), text(&o))
    };
    let cert = d.join("out/ls.cert.json");
    let o = import(
        &problem,
        &d.join("ls.npy").to_string_lossy(),
        &cert,
        &["--claim", "sign"],
    );
    assert_eq!(code(&o), 0, "{}", text(&o));
    let (c0, r0, t0) = verify(&cert);
    let row = sign_row(&r0);
    let cells = &row["cells"];
    let (inside, outside) = (
        cells["inside"].as_u64().unwrap(),
        cells["outside"].as_u64().unwrap(),
    );
    assert!(inside > 0 && outside > 0, "{row}");
    let mism = cells["mismatched"].as_u64().unwrap();
    assert_eq!(c0 == 0, mism == 0, "{t0}");
    assert_eq!(row["status"] == "pass", mism == 0, "{row}");

    // the same tube from the time-last .mat (helperOC's layout) is the same grid up to f32
    // rounding, with the same verdict
    let cert_mat = d.join("out/lsm.cert.json");
    let o = import(
        &problem,
        &format!("{}:data", d.join("ls.mat").display()),
        &cert_mat,
        &[
            "--claim",
            "sign",
            &format!("--claim=max_sign_mismatches={mism}"),
        ],
    );
    assert_eq!(code(&o), 0, "{}", text(&o));
    let (_, ls) = read_npy(&d.join("out/ls.npy"));
    let (_, lsm) = read_npy(&d.join("out/lsm.npy"));
    assert!(max_diff(&ls, &lsm) < 1e-5, "{}", max_diff(&ls, &lsm));
    let (c1, r1, t1) = verify(&cert_mat);
    assert_eq!(c1, 0, "claiming its own mismatch count verifies: {t1}");
    assert_eq!(sign_row(&r1)["status"], "pass");

    // flipped: V -> -V says the whole outside is inside
    py(
        d,
        "import numpy as np\nnp.save('neg.npy', -np.load('ls.npy'))\n",
    );
    let cert_neg = d.join("out/neg.cert.json");
    let o = import(
        &problem,
        &d.join("neg.npy").to_string_lossy(),
        &cert_neg,
        &["--claim", "sign"],
    );
    assert_eq!(code(&o), 0, "{}", text(&o));
    let (c2, r2, t2) = verify(&cert_neg);
    assert_eq!(c2, 1, "{t2}");
    let neg = sign_row(&r2)["cells"]["mismatched"].as_u64().unwrap();
    assert!(neg > mism && neg >= outside.min(inside), "{neg} vs {mism}");
}

/// A `bellman_residual` claim brings a `contraction_modulus` (finite horizon: 1) so the row
/// can be proved; an unknown claim name is exit 2 naming `--claim`.
#[test]
fn claims_are_parsed_or_refused() {
    let dir = tempdir();
    let d = dir.path();
    let problem = reach_problem(d);
    py(
        d,
        "import numpy as np\nnp.save('z.npy', np.zeros((41, 31)))\n",
    );
    let z = d.join("z.npy").to_string_lossy().into_owned();
    let cert = d.join("out/z.cert.json");
    let o = import(
        &problem,
        &z,
        &cert,
        &["--claim", "bellman_residual=1e3", "--no-prove"],
    );
    assert_eq!(code(&o), 0, "{}", text(&o));
    let c = read_json(&cert);
    assert_eq!(c["claims"]["bellman_residual"], "1e3");
    assert!(c["claims"]["contraction_modulus"].is_string(), "{c}");
    assert!(c["claims"]["zero_tolerance"].is_null(), "{c}");
    let o = import(
        &problem,
        &z,
        &d.join("out/y.cert.json"),
        &["--claim", "residual=1"],
    );
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(
        text(&o).contains("--claim") && text(&o).contains("unknown claim"),
        "{}",
        text(&o)
    );
    assert!(!d.join("out/y.cert.json").exists() && !d.join("out/y.npy").exists());
}
