//! Soundness of `hjrl-verify` on certificates written by the solver in the test itself: the
//! Stage II certificate verifies, and each tampered variant fails the right check, where
//! the tampering happened, with the right exit code.

use crate::util::*;
use std::path::{Path, PathBuf};

/// Solves the Stage II preset into a fresh folder.
fn stage2(dir: &Path) -> PathBuf {
    solve(&preset("di2d-stage2"), dir, "di2d", &[])
}

/// Runs `hjrl-verify CERT --json REPORT`; returns (exit code, report, text).
fn verify(cert: &Path, extra: &[&str]) -> (i32, serde_json::Value, String) {
    let report = cert.with_extension("report.json");
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--json")
        .arg(&report)
        .arg("--quiet")
        .args(extra));
    let r = if report.exists() {
        read_json(&report)
    } else {
        serde_json::Value::Null
    };
    (code(&o), r, text(&o))
}

fn check<'a>(r: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    r["checks"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == name))
        .unwrap_or_else(|| panic!("no check {name} in {r}"))
}

/// Rewrites the value grid with `edit` applied and fixes the certificate's sha256, so only
/// the edited claim can fail.
fn edit_grid(cert: &Path, edit: impl FnOnce(&mut Vec<f64>)) {
    let dir = cert.parent().unwrap();
    let mut c = read_json(cert);
    let npy = dir.join(c["value"]["path"].as_str().unwrap());
    let (shape, mut v) = read_npy(&npy);
    edit(&mut v);
    let bytes = hjrl::format::npy::encode_f64(&shape, &v);
    std::fs::write(&npy, &bytes).unwrap();
    c["value"]["sha256"] = serde_json::json!(hjrl::format::sha256_hex(&bytes));
    write_json(cert, &c);
}

#[test]
fn stage2_certificate_verifies() {
    let dir = tempdir();
    let cert = stage2(dir.path());
    let (code, r, t) = verify(
        &cert,
        &["--problem", preset("di2d-stage2").to_str().unwrap()],
    );
    assert_eq!(code, 0, "{t}");
    assert_eq!(r["verdict"], "verified");
    for name in [
        "integrity",
        "contraction",
        "bellman_residual",
        "fixed_point_distance",
    ] {
        assert_eq!(check(&r, name)["status"], "pass", "{name}: {r}");
    }
    // the proved residual is at most the claim, and the claim is the solver's f64 residual
    // plus 1e-12: the proof is tight
    let proved: f64 = check(&r, "bellman_residual")["proved"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    let claimed: f64 = check(&r, "bellman_residual")["claimed"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        proved <= claimed && claimed - proved < 2e-12,
        "proved {proved}, claimed {claimed}"
    );
}

#[test]
fn bellman_residual_raised_node_fails_at_that_node() {
    let dir = tempdir();
    let cert = stage2(dir.path());
    // node (37, 112): flat index 37 * 201 + 112
    edit_grid(&cert, |v| v[37 * 201 + 112] += 1e-3);
    let (code, r, t) = verify(&cert, &[]);
    assert_eq!(code, 1, "{t}");
    assert_eq!(r["verdict"], "refuted");
    let c = check(&r, "bellman_residual");
    assert_eq!(c["status"], "fail");
    let detail = c["detail"].as_str().unwrap();
    assert!(detail.contains("37") && detail.contains("112"), "{detail}");
    let proved: f64 = c["proved"].as_str().unwrap().parse().unwrap();
    assert!(proved >= 9e-4, "proved {proved}");
}

#[test]
fn bellman_residual_claim_below_proved_fails() {
    let dir = tempdir();
    let cert = stage2(dir.path());
    let mut c = read_json(&cert);
    c["claims"]["bellman_residual"] = serde_json::json!("1e-8");
    write_json(&cert, &c);
    let (code, r, t) = verify(&cert, &[]);
    assert_eq!(code, 1, "{t}");
    assert_eq!(check(&r, "bellman_residual")["status"], "fail");
}

#[test]
fn contraction_modulus_below_gamma_fails() {
    let dir = tempdir();
    let cert = stage2(dir.path());
    let mut c = read_json(&cert);
    c["claims"]["contraction_modulus"] = serde_json::json!("0.95");
    write_json(&cert, &c);
    let (code, r, t) = verify(&cert, &[]);
    assert_eq!(code, 1, "{t}");
    assert_eq!(check(&r, "contraction")["status"], "fail");
    // just below e^{-0.05} = 0.951229424500714009... also fails; just above passes
    c["claims"]["contraction_modulus"] = serde_json::json!("0.951229424500714");
    write_json(&cert, &c);
    assert_eq!(verify(&cert, &[]).0, 1);
    c["claims"]["contraction_modulus"] = serde_json::json!("0.9512294245007141");
    write_json(&cert, &c);
    assert_eq!(verify(&cert, &[]).0, 0);
}

#[test]
fn one_byte_of_the_npy_edited_fails_integrity() {
    let dir = tempdir();
    let cert = stage2(dir.path());
    let npy = dir.path().join("di2d.npy");
    let mut bytes = std::fs::read(&npy).unwrap();
    let k = bytes.len() - 1000;
    bytes[k] ^= 0x01;
    std::fs::write(&npy, &bytes).unwrap();
    let (code, r, t) = verify(&cert, &[]);
    assert_eq!(code, 2, "{t}");
    assert_eq!(r["verdict"], "error");
    assert!(t.contains("sha256") && t.contains("value.sha256"), "{t}");
}

#[test]
fn finite_horizon_stage1_style_certificates_verify() {
    // the Stage I presets on a coarser grid (same ROI, T = 2, travel and reach cost)
    let dir = tempdir();
    for name in ["di2d-stage1-T2", "di2d-stage1-T2-reach"] {
        let mut p = read_json(&preset(name));
        for k in 0..2 {
            p["grid"]["axes"][k]["nodes"] = serde_json::json!(101);
        }
        let path = dir.path().join(format!("{name}.json"));
        write_json(&path, &p);
        // the paper's scheme smears tiny negative values outside the tube (tests/sign.rs):
        // allow those sign mismatches here, this test is about the recursion
        let cert = solve(
            &path,
            dir.path(),
            name,
            &["--max-sign-mismatches", "100000"],
        );
        let (code, r, t) = verify(&cert, &[]);
        assert_eq!(code, 0, "{name}: {t}");
        assert_eq!(check(&r, "finite_horizon")["status"], "pass");
        // tampering with one value of the final slice is caught
        edit_grid(&cert, |v| v[50 * 101 + 50] += 1e-6);
        let (code, r, _) = verify(&cert, &[]);
        assert_eq!(code, 1, "{name}");
        assert_eq!(check(&r, "finite_horizon")["status"], "fail");
    }
}
