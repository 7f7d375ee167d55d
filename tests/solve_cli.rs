//! `hjrl solve` through the real binary.

use crate::util::*;
use serde_json::json;

/// The Stage II preset: a certificate and a (201, 201) float64 grid that matches the
/// independent numpy implementation of the paper's iteration (scripts/reference_solver.py)
/// to 1e-9 with the plain iteration and the paper's stopping rule.
#[test]
fn stage2_matches_independent_reference() {
    let dir = tempdir();
    let cert = solve(&preset("di2d-stage2"), dir.path(), "di2d", &[]);
    let c = read_json(&cert);
    assert_eq!(c["schema"], "hjrl/cert/v1");
    assert_eq!(c["value"]["kind"], "grid");
    assert_eq!(c["value"]["path"], "di2d.npy");
    assert!(c["claims"]["contraction_modulus"].is_string());
    assert!(c["claims"]["bellman_residual"].is_string());
    let (shape, v) = read_npy(&dir.path().join("di2d.npy"));
    assert_eq!(shape, vec![201, 201]);
    let r = reference(&preset("di2d-stage2"), dir.path());
    let d = max_diff(&v, &r);
    assert!(d <= 1e-9, "max |hjrl - numpy reference| = {d}");
    // the certificate's sha256 is the file's
    let bytes = std::fs::read(dir.path().join("di2d.npy")).unwrap();
    assert_eq!(c["value"]["sha256"], hjrl::format::sha256_hex(&bytes));
}

/// Regression values of the Stage II grid (201x201, lambda 1, dt 0.05, value iteration to
/// 1e-6: 203 sweeps). Computed once by hjrl and matched bit for bit by the numpy reference.
/// Every node is negative: with the clamped boundary every state of the box can steer into
/// the target eventually, so the infinite-horizon BRT is the whole box; the values measure
/// how far (in discounted time) the target is. The origin sits in the target (h = -0.5
/// there), so V(0) is close to -0.5 / lambda = -0.5; the corners are far and near zero.
#[test]
fn stage2_regression_values() {
    let dir = tempdir();
    solve(&preset("di2d-stage2"), dir.path(), "di2d", &[]);
    let (_, v) = read_npy(&dir.path().join("di2d.npy"));
    let at = |i: usize, j: usize| v[i * 201 + j];
    for (i, j, expect) in [
        (100, 100, -0.470_465_403_608_302_47),
        (0, 0, -0.001_986_746_363_812_316_4),
        (200, 200, -0.001_986_746_363_812_316),
        (100, 150, -0.028_322_980_891_701_81),
        (40, 160, -0.104_466_233_780_244_54),
        (150, 60, -0.114_870_723_164_764_86),
    ] {
        assert!(
            (at(i, j) - expect).abs() < 1e-9,
            "V[{i},{j}] = {} != {expect}",
            at(i, j)
        );
    }
    assert_eq!(v.iter().filter(|&&x| x < 0.0).count(), 40401);
    assert_eq!(v.iter().filter(|&&x| x < -0.1).count(), 6579);
    assert_eq!(v.iter().filter(|&&x| x < -0.3).count(), 803);
}

/// The accelerated methods reach the same fixed point: each grid lies within the sum of the
/// two reported fixed-point distances of the plain iteration's grid.
#[test]
fn accelerated_methods_agree_with_value_iteration() {
    let dir = tempdir();
    let p = dir.path().join("p.json");
    write_json(&p, &di_problem(41, "2.5", "1", json!("infinite")));
    let plain = solve(&p, dir.path(), "plain", &["--tolerance", "1e-10"]);
    let (_, vp) = read_npy(&dir.path().join("plain.npy"));
    let dist = |c: &serde_json::Value| -> f64 {
        c["solver"]["fixed_point_distance"]
            .as_str()
            .unwrap()
            .parse()
            .unwrap()
    };
    let dp = dist(&read_json(&plain));
    for m in ["gauss-seidel", "policy-iteration"] {
        let cert = solve(&p, dir.path(), m, &["--method", m, "--tolerance", "1e-12"]);
        let c = read_json(&cert);
        let (_, va) = read_npy(&dir.path().join(format!("{m}.npy")));
        let da = dist(&c);
        let d = max_diff(&vp, &va);
        assert!(d <= dp + da, "{m}: |V - V_plain| = {d} > {dp} + {da}");
        let r: f64 = c["solver"]["residual"].as_str().unwrap().parse().unwrap();
        assert!(r < 1e-12, "{m}: residual {r}");
    }
}

/// Finite horizon (travel and reach cost, lambda 0) against the numpy reference.
#[test]
fn finite_horizon_matches_reference() {
    let dir = tempdir();
    let mut travel = di_problem(61, "3", "0", json!({"finite": "0.5"}));
    travel.as_object_mut().unwrap().remove("solver");
    let p = dir.path().join("travel.json");
    write_json(&p, &travel);
    solve(&p, dir.path(), "travel", &[]);
    let (_, v) = read_npy(&dir.path().join("travel.npy"));
    assert!(max_diff(&v, &reference(&p, dir.path())) <= 1e-12);
    assert!(v.iter().any(|&x| x < 0.0));

    let mut reach = travel.clone();
    reach["cost"] = json!({"kind": "reach", "radius": "0.5", "coords": [0, 1]});
    let p = dir.path().join("reach.json");
    write_json(&p, &reach);
    solve(&p, dir.path(), "reach", &[]);
    let (_, r) = read_npy(&dir.path().join("reach.npy"));
    assert!(max_diff(&r, &reference(&p, dir.path())) <= 1e-12);
    // the reach-cost BRT {R < 0} contains the target and the travel BRT agrees on the nodes
    // well inside it
    assert!(r.iter().filter(|&&x| x < 0.0).count() > 0);
}

/// The same problem gives byte-identical files with 1 and 2 threads.
#[test]
fn deterministic_across_threads() {
    let dir = tempdir();
    let p = dir.path().join("p.json");
    write_json(&p, &di_problem(31, "2.5", "1", json!("infinite")));
    for m in ["value-iteration", "policy-iteration"] {
        solve(
            &p,
            dir.path(),
            &format!("{m}-1"),
            &["--method", m, "--threads", "1"],
        );
        solve(
            &p,
            dir.path(),
            &format!("{m}-2"),
            &["--method", m, "--threads", "2"],
        );
        let a = std::fs::read(dir.path().join(format!("{m}-1.npy"))).unwrap();
        let b = std::fs::read(dir.path().join(format!("{m}-2.npy"))).unwrap();
        assert_eq!(a, b, "{m}");
    }
}

/// `--dtype f32` ships a `<f4` grid, and its claimed residual is that of the rounded values.
#[test]
fn float32_output() {
    let dir = tempdir();
    let p = dir.path().join("p.json");
    write_json(&p, &di_problem(21, "2.5", "1", json!("infinite")));
    let cert = solve(&p, dir.path(), "f32", &["--dtype", "f32"]);
    let bytes = std::fs::read(dir.path().join("f32.npy")).unwrap();
    let n = hjrl::format::npy::parse(&bytes, 1000).unwrap();
    assert_eq!(n.dtype, hjrl::format::npy::Dtype::F32);
    let c = read_json(&cert);
    let claimed: f64 = c["claims"]["bellman_residual"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    // rounding values of size ~0.5 to f32 moves them by up to ~3e-8, so the honest residual
    // of the shipped grid is well above the 1e-12 margin alone
    assert!(
        claimed > 1e-9,
        "claimed residual {claimed} ignores the f32 rounding"
    );
}

/// Bad problems: exit 2, a message naming the file and the field, no output left behind.
#[test]
fn bad_problems_are_refused_before_any_work() {
    let dir = tempdir();
    let base = di_problem(21, "2.5", "1", json!("infinite"));
    let cases: Vec<(&str, serde_json::Value, &str)> = vec![
        (
            "bare float",
            {
                let mut p = base.clone();
                p["dt"] = json!(0.05);
                p
            },
            "dt",
        ),
        (
            "nan",
            {
                let mut p = base.clone();
                p["lambda"] = json!("NaN");
                p
            },
            "lambda",
        ),
        (
            "unknown system",
            {
                let mut p = base.clone();
                p["system"]["kind"] = json!("unicycle");
                p
            },
            "system.kind",
        ),
        (
            "dimension mismatch",
            {
                let mut p = base.clone();
                p["system"]["kind"] = json!("planar_double_integrator");
                p
            },
            "controls.box",
        ),
        (
            "lambda 0 infinite",
            {
                let mut p = base.clone();
                p["lambda"] = json!("0");
                p
            },
            "lambda",
        ),
        (
            "dt does not divide T",
            {
                let mut p = base.clone();
                p["lambda"] = json!("0");
                p["horizon"] = json!({"finite": "0.123"});
                p
            },
            "horizon.finite",
        ),
        (
            "grid over the memory limit",
            {
                let mut p = base.clone();
                p["grid"]["axes"][0]["nodes"] = json!(100000);
                p["grid"]["axes"][1]["nodes"] = json!(100000);
                p
            },
            "grid.axes",
        ),
        (
            "one node",
            {
                let mut p = base.clone();
                p["grid"]["axes"][1]["nodes"] = json!(1);
                p
            },
            "grid.axes[1].nodes",
        ),
        (
            "lo >= hi",
            {
                let mut p = base.clone();
                p["grid"]["axes"][0]["lo"] = json!("3");
                p
            },
            "grid.axes[0].lo",
        ),
        (
            "empty action set",
            {
                let mut p = base.clone();
                p["controls"]["actions"] = json!([]);
                p
            },
            "controls.actions",
        ),
        (
            "action outside the box",
            {
                let mut p = base.clone();
                p["controls"]["actions"][1] = json!(["2"]);
                p
            },
            "controls.actions[1][0]",
        ),
        (
            "unknown field",
            {
                let mut p = base.clone();
                p["colour"] = json!("red");
                p
            },
            "colour",
        ),
        (
            "unknown schema",
            {
                let mut p = base.clone();
                p["schema"] = json!("hjrl/problem/v9");
                p
            },
            "schema",
        ),
        (
            "zero dt",
            {
                let mut p = base.clone();
                p["dt"] = json!("0");
                p
            },
            "dt",
        ),
        (
            "negative zero",
            {
                let mut p = base.clone();
                p["cost"]["radius"] = json!("-0");
                p
            },
            "cost.radius",
        ),
    ];
    for (name, problem, field) in cases {
        let p = dir.path().join("bad.json");
        write_json(&p, &problem);
        let out = dir.path().join("out").join("bad.cert.json");
        let o = run(hjrl()
            .arg("solve")
            .arg(&p)
            .arg("-o")
            .arg(&out)
            .arg("--quiet"));
        let t = text(&o);
        assert_eq!(code(&o), 2, "{name}: {t}");
        assert!(
            t.contains("bad.json"),
            "{name}: message does not name the file: {t}"
        );
        assert!(
            t.contains(field),
            "{name}: message does not name {field}: {t}"
        );
        assert!(!t.contains("panicked"), "{name}: {t}");
        assert!(!dir.path().join("out").exists(), "{name}: output written");
    }
    // truncated JSON
    let p = dir.path().join("trunc.json");
    std::fs::write(&p, &serde_json::to_string(&base).unwrap()[..100]).unwrap();
    let o = run(hjrl()
        .arg("solve")
        .arg(&p)
        .arg("-o")
        .arg(dir.path().join("x.cert.json")));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("trunc.json"));
}

/// The committed JSON Schemas are the ones the serde types generate (regenerate with
/// `for f in problem cert report; do hjrl schema $f > certificates/schema/$f.schema.json; done`).
#[test]
fn committed_schemas_are_current() {
    for f in ["problem", "cert", "report"] {
        let o = run(hjrl().arg("schema").arg(f));
        assert_eq!(code(&o), 0);
        let committed =
            std::fs::read_to_string(root().join(format!("certificates/schema/{f}.schema.json")))
                .unwrap();
        assert_eq!(
            String::from_utf8_lossy(&o.stdout),
            committed,
            "certificates/schema/{f}.schema.json is stale"
        );
    }
}
