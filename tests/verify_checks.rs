//! `hjrl-verify` end to end: tiny certificates built here (values from a naive f64 value
//! iteration written in this file, independent of `src/solve`), checked by the real binary.
//! Every run also asserts that `verdict: verified` reaches stdout exactly when the exit
//! code is 0.

use hjrl::format::cert_v1::{Certificate, Claims, FileRef, Hints, ValueKind, ValueRef};
use hjrl::format::decimal::Dec;
use hjrl::format::npy;
use hjrl::format::report_v1::{Report, Status, Verdict};
use hjrl::format::sha256_hex;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

// ---------------------------------------------------------------- reference (f64, naive)

/// The 2D double integrator x0' = x1, x1' = u on [lo, hi]^2 with n x n nodes.
#[derive(Clone, Debug)]
pub struct Ref {
    pub n: usize,
    pub lo: f64,
    pub hi: f64,
    pub lambda: f64,
    pub dt: f64,
    pub r: f64,
    pub alpha: f64,
    pub actions: Vec<f64>,
    pub avoid: bool,
    /// The reach cost l(x) = ||x|| - r with R <- min(l, opt_u R(foot)) (lambda = 0).
    pub reach_cost: bool,
}

impl Ref {
    pub fn canonical() -> Ref {
        Ref {
            n: 21,
            lo: -2.5,
            hi: 2.5,
            lambda: 1.0,
            dt: 0.05,
            r: 0.5,
            alpha: 1.0,
            actions: vec![-1.0, 1.0],
            avoid: false,
            reach_cost: false,
        }
    }
    fn h(&self) -> f64 {
        (self.hi - self.lo) / (self.n - 1) as f64
    }
    fn gamma(&self) -> f64 {
        if self.lambda > 0.0 {
            (-self.lambda * self.dt).exp()
        } else {
            1.0
        }
    }
    fn w(&self) -> f64 {
        if self.lambda > 0.0 {
            (1.0 - self.gamma()) / self.lambda
        } else {
            self.dt
        }
    }
    fn x(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.h()
    }
    /// Bilinear interpolation with clamping (semantics.md).
    pub fn interp(&self, v: &[f64], y: [f64; 2]) -> f64 {
        let n = self.n;
        let mut c = [0usize; 2];
        let mut t = [0.0; 2];
        for k in 0..2 {
            let yk = y[k].max(self.lo).min(self.hi);
            let s = (yk - self.lo) / self.h();
            c[k] = (s.floor() as usize).min(n - 2);
            t[k] = s - c[k] as f64;
        }
        let at = |i: usize, j: usize| v[i * n + j];
        (1.0 - t[0]) * ((1.0 - t[1]) * at(c[0], c[1]) + t[1] * at(c[0], c[1] + 1))
            + t[0] * ((1.0 - t[1]) * at(c[0] + 1, c[1]) + t[1] * at(c[0] + 1, c[1] + 1))
    }
    /// (T v) on every node.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let (x0, x1) = (self.x(i), self.x(j));
                let cost = self.alpha * ((x0 * x0 + x1 * x1).sqrt() - self.r).min(0.0);
                let mut best = if self.avoid {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                };
                for &u in &self.actions {
                    let val = self.interp(v, [x0 + self.dt * x1, x1 + self.dt * u]);
                    best = if self.avoid {
                        best.max(val)
                    } else {
                        best.min(val)
                    };
                }
                out[i * n + j] = if self.reach_cost {
                    ((x0 * x0 + x1 * x1).sqrt() - self.r).min(best)
                } else {
                    self.w() * cost + self.gamma() * best
                };
            }
        }
        out
    }
    pub fn residual(&self, v: &[f64]) -> f64 {
        let tv = self.apply(v);
        v.iter()
            .zip(&tv)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }
    /// Value iteration from 0 until the update stops changing (or `cap` sweeps).
    pub fn solve(&self, cap: usize) -> Vec<f64> {
        let mut v = vec![0.0; self.n * self.n];
        for _ in 0..cap {
            let next = self.apply(&v);
            let d = v
                .iter()
                .zip(&next)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            v = next;
            if d < 1e-17 {
                break;
            }
        }
        v
    }
    /// K steps from V_0 = 0 (travel) or R_0 = l (reach cost).
    pub fn finite(&self, steps: usize) -> Vec<f64> {
        let n = self.n;
        let mut v: Vec<f64> = (0..n * n)
            .map(|f| {
                let (x0, x1) = (self.x(f / n), self.x(f % n));
                if self.reach_cost {
                    (x0 * x0 + x1 * x1).sqrt() - self.r
                } else {
                    0.0
                }
            })
            .collect();
        for _ in 0..steps {
            v = self.apply(&v);
        }
        v
    }
    /// The problem document (decimal strings written from the f64 parameters, which are
    /// chosen with short exact decimal forms).
    pub fn problem(&self, horizon: Value) -> Value {
        let d = |x: f64| format!("{x}");
        let axis = json!({"lo": d(self.lo), "hi": d(self.hi), "nodes": self.n});
        let actions: Vec<Value> = self.actions.iter().map(|&u| json!([d(u)])).collect();
        let cost = if self.reach_cost {
            json!({"kind": "reach", "radius": d(self.r), "coords": [0, 1]})
        } else {
            json!({"kind": "travel", "alpha": d(self.alpha), "radius": d(self.r), "coords": [0, 1]})
        };
        json!({
            "schema": "hjrl/problem/v1",
            "name": "test double integrator",
            "system": {"kind": "double_integrator"},
            "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": actions},
            "cost": cost,
            "mode": if self.avoid { "avoid" } else { "reach" },
            "lambda": d(self.lambda),
            "dt": d(self.dt),
            "horizon": horizon,
            "grid": {"axes": [axis.clone(), axis], "boundary": "clamp"}
        })
    }
}

// ---------------------------------------------------------------- certificate files

pub struct Case {
    pub dir: tempfile::TempDir,
    pub cert: PathBuf,
}

pub fn dec(s: &str) -> Option<Dec> {
    Some(Dec::parse(s).unwrap())
}

/// A decimal string above `x` (for claims).
pub fn above(x: f64) -> String {
    format!("{:e}", x + 1e-12)
}

pub fn claims(modulus: &str, residual: &str) -> Claims {
    Claims {
        contraction_modulus: dec(modulus),
        bellman_residual: dec(residual),
        ..Default::default()
    }
}

/// Writes `value.npy` (the given bytes) and `cert.json` into a fresh folder.
pub fn write_case(problem: &Value, npy_bytes: &[u8], claims: Claims) -> Case {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("value.npy"), npy_bytes).unwrap();
    let cert = Certificate {
        schema: "hjrl/cert/v1".into(),
        problem: serde_json::from_value(problem.clone()).unwrap(),
        value: ValueRef {
            kind: ValueKind::Grid,
            path: "value.npy".into(),
            sha256: sha256_hex(npy_bytes),
            input: None,
            layers: None,
            output: None,
        },
        hints: None,
        claims,
        solver: Some(json!({"method": "test reference"})),
    };
    let path = dir.path().join("cert.json");
    std::fs::write(&path, serde_json::to_string_pretty(&cert).unwrap()).unwrap();
    Case { dir, cert: path }
}

/// Edits the certificate JSON in place.
pub fn edit_cert(case: &Case, f: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&case.cert).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&case.cert, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

pub fn npy_f64(r: &Ref, v: &[f64]) -> Vec<u8> {
    npy::encode_f64(&[r.n, r.n], v)
}

/// The canonical infinite-horizon case: a converged grid and honest claims.
pub fn good_case(r: &Ref) -> (Case, Vec<f64>) {
    let v = r.solve(5000);
    let res = r.residual(&v);
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(r, &v),
        claims("0.9512295", &above(res)),
    );
    (case, v)
}

pub struct Out {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs hjrl-verify and checks the verdict-line invariant.
pub fn verify(args: &[&str]) -> Out {
    let out = Command::new(crate::util::hjrl_verify_bin())
        .args(args)
        .output()
        .unwrap();
    let o = Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    let says_verified = o.stdout.lines().any(|l| l == "verdict: verified");
    assert_eq!(
        says_verified,
        o.code == 0,
        "verdict line and exit code disagree:\n{}\n{}",
        o.stdout,
        o.stderr
    );
    assert_eq!(o.stdout.matches("verdict: ").count(), 1, "{}", o.stdout);
    o
}

pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The report row of a check.
fn row<'a>(stdout: &'a str, check: &str) -> &'a str {
    stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(check))
        .unwrap_or_else(|| panic!("no row {check} in\n{stdout}"))
}

fn detail_of<'a>(stdout: &'a str, check: &str) -> &'a str {
    let mut lines = stdout.lines();
    while let Some(l) = lines.next() {
        if l.split_whitespace().next() == Some(check) {
            return lines.next().unwrap_or("");
        }
    }
    ""
}

fn read_report(path: &Path) -> Report {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

// ---------------------------------------------------------------- tests

#[test]
fn honest_certificate_verifies() {
    let r = Ref::canonical();
    let (case, _) = good_case(&r);
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}\n{}", o.stdout, o.stderr);
    for check in [
        "integrity",
        "contraction",
        "bellman_residual",
        "fixed_point_distance",
    ] {
        assert!(
            row(&o.stdout, check).contains("pass"),
            "{check}: {}",
            o.stdout
        );
    }
    assert!(detail_of(&o.stdout, "fixed_point_distance").contains("unique fixed point"));
    assert!(o.stdout.contains("ns per node-check"));
}

#[test]
fn avoid_mode_verifies() {
    let mut r = Ref::canonical();
    r.avoid = true;
    let (case, _) = good_case(&r);
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}\n{}", o.stdout, o.stderr);
}

#[test]
fn raised_node_fails_bellman_residual_at_that_node() {
    // h = 0.1 and dt = 0.1: feet move exactly one cell on axis 1, so no interior node's
    // foot touches the node itself and the raised node carries the largest residual.
    let r = Ref {
        n: 51,
        dt: 0.1,
        ..Ref::canonical()
    };
    let mut v = r.solve(5000);
    let res = r.residual(&v);
    v[25 * 51 + 30] += 1e-3;
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        claims("0.905", &above(res)),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1, "{}", o.stdout);
    assert!(row(&o.stdout, "bellman_residual").contains("FAIL"));
    let d = detail_of(&o.stdout, "bellman_residual");
    assert!(d.contains("node (25, 30)"), "{d}");
    assert!(d.contains("the claim is false"), "{d}");
    assert!(o
        .stdout
        .contains("verdict: refuted (bellman_residual, fixed_point_distance)"));
}

#[test]
fn claimed_residual_below_proved_fails() {
    let r = Ref::canonical();
    let v = r.solve(5000);
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        claims("0.9512295", "1e-30"),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(row(&o.stdout, "bellman_residual").contains("FAIL"));
    assert!(detail_of(&o.stdout, "bellman_residual").contains("claimed 1e-30"));
}

#[test]
fn modulus_below_gamma_fails_contraction() {
    let r = Ref::canonical();
    let v = r.solve(5000);
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        claims("0.95", &above(r.residual(&v))),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(row(&o.stdout, "contraction").contains("FAIL"));
    assert!(detail_of(&o.stdout, "contraction").contains("below gamma"));
    assert!(row(&o.stdout, "bellman_residual").contains("pass"));
}

#[test]
fn missing_claims_fail() {
    let r = Ref::canonical();
    let v = r.solve(5000);
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        Claims::default(),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(detail_of(&o.stdout, "contraction").contains("claims.contraction_modulus: missing"));
    assert!(detail_of(&o.stdout, "bellman_residual").contains("claims.bellman_residual: missing"));
}

#[test]
fn edited_npy_byte_is_a_sha256_mismatch() {
    let (case, _) = good_case(&Ref::canonical());
    let path = case.dir.path().join("value.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 3;
    bytes[last] ^= 0x01;
    std::fs::write(&path, &bytes).unwrap();
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("value.sha256"), "{}", o.stdout);
    assert!(o.stdout.contains("sha256 mismatch"));
    assert!(o.stdout.contains("value.npy"));
}

#[test]
fn unknown_claim_is_unchecked() {
    let r = Ref::canonical();
    let v = r.solve(5000);
    let mut c = claims("0.9512295", &above(r.residual(&v)));
    c.other.insert("monotonicity".into(), json!("3"));
    let case = write_case(&r.problem(json!("infinite")), &npy_f64(&r, &v), c);
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(row(&o.stdout, "unchecked_claim").contains("FAIL"));
    assert!(o.stdout.contains("unchecked claim: monotonicity"));
}

/// The grid's Lipschitz constant is exact: a claim 0.1% above it passes, 0.1% below it is
/// refuted ("the claim is false", exit 1).
#[test]
fn grid_lipschitz_claim_is_decided_exactly() {
    let r = Ref::canonical();
    let v = r.solve(5000);
    let c = claims("0.9512295", &above(r.residual(&v)));
    let case = write_case(&r.problem(json!("infinite")), &npy_f64(&r, &v), c.clone());
    let json_path = case.dir.path().join("r.json");
    let o = verify(&[p(&case.cert), "--json", p(&json_path)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    let lip = rep["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "lipschitz")
        .unwrap();
    assert!(lip["detail"].as_str().unwrap().contains("exactly"), "{lip}");
    let l: f64 = lip["proved"].as_str().unwrap().parse().unwrap();
    assert!(l > 0.0 && l.is_finite());
    for (factor, code, text) in [(1.001, 0, "<= claimed"), (0.999, 1, "the claim is false")] {
        let mut c = c.clone();
        c.lipschitz = Some(Dec::parse(&format!("{:e}", l * factor)).unwrap());
        let case = write_case(&r.problem(json!("infinite")), &npy_f64(&r, &v), c);
        let o = verify(&[p(&case.cert)]);
        assert_eq!(o.code, code, "{}", o.stdout);
        assert!(
            row(&o.stdout, "lipschitz").contains(text) || o.stdout.contains(text),
            "{}",
            o.stdout
        );
    }
}

#[test]
fn paths_outside_the_folder_are_refused() {
    let (case, _) = good_case(&Ref::canonical());
    for bad in ["../x.npy", "sub/../value.npy"] {
        edit_cert(&case, |c| c["value"]["path"] = json!(bad));
        let o = verify(&[p(&case.cert)]);
        assert_eq!(o.code, 2, "{bad}");
        assert!(
            o.stdout.contains("value.path") && o.stdout.contains(".."),
            "{}",
            o.stdout
        );
    }
    let abs = case.dir.path().join("value.npy");
    edit_cert(&case, |c| c["value"]["path"] = json!(p(&abs)));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("absolute path"), "{}", o.stdout);
}

#[cfg(unix)]
#[test]
fn symlink_escaping_the_folder_is_refused() {
    let (case, _) = good_case(&Ref::canonical());
    let outside = tempfile::tempdir().unwrap();
    let target = outside.path().join("v.npy");
    std::fs::copy(case.dir.path().join("value.npy"), &target).unwrap();
    std::os::unix::fs::symlink(&target, case.dir.path().join("link.npy")).unwrap();
    edit_cert(&case, |c| c["value"]["path"] = json!("link.npy"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(
        o.stdout.contains("outside the certificate's folder"),
        "{}",
        o.stdout
    );
}

#[test]
fn finite_horizon_undiscounted_verifies_and_its_tampered_twin_fails() {
    let r = Ref {
        lambda: 0.0,
        ..Ref::canonical()
    };
    let steps = 10; // T = 0.5, dt = 0.05
    let v = r.finite(steps);
    let problem = r.problem(json!({"finite": "0.5"}));
    let case = write_case(&problem, &npy_f64(&r, &v), claims("1", "1e-12"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    assert!(row(&o.stdout, "finite_horizon").contains("pass"));
    assert!(
        detail_of(&o.stdout, "contraction").contains("non-expansive (lambda = 0, finite horizon)")
    );
    assert!(detail_of(&o.stdout, "finite_horizon").contains("widest final enclosure"));
    assert!(!o.stdout.contains("bellman_residual "));

    let mut t = v.clone();
    t[7 * 21 + 11] += 1e-3;
    let case = write_case(&problem, &npy_f64(&r, &t), claims("1", "1e-12"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(row(&o.stdout, "finite_horizon").contains("FAIL"));
    assert!(detail_of(&o.stdout, "finite_horizon").contains("node (7, 11)"));

    // a modulus below 1 cannot be claimed without discount
    let case = write_case(&problem, &npy_f64(&r, &v), claims("0.99", "1e-12"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(row(&o.stdout, "contraction").contains("FAIL"));
}

#[test]
fn reach_cost_finite_horizon_verifies_and_its_tampered_twin_fails() {
    let r = Ref {
        lambda: 0.0,
        reach_cost: true,
        ..Ref::canonical()
    };
    let v = r.finite(20); // T = 1
    let problem = r.problem(json!({"finite": "1"}));
    let case = write_case(&problem, &npy_f64(&r, &v), claims("1", "1e-12"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    assert!(detail_of(&o.stdout, "finite_horizon").contains("(R^20 l)_i"));
    let mut t = v.clone();
    t[0] -= 1e-6;
    let case = write_case(&problem, &npy_f64(&r, &t), claims("1", "1e-12"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert!(detail_of(&o.stdout, "finite_horizon").contains("node (0, 0)"));
}

#[test]
fn finite_horizon_discounted_verifies() {
    let r = Ref::canonical();
    let v = r.finite(20); // T = 1
    let case = write_case(
        &r.problem(json!({"finite": "1"})),
        &npy_f64(&r, &v),
        claims("0.9512295", "1e-12"),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
}

#[test]
fn float32_grid_is_accepted() {
    let r = Ref::canonical();
    let v32: Vec<f32> = r.solve(5000).iter().map(|&x| x as f32).collect();
    let widened: Vec<f64> = v32.iter().map(|&x| f64::from(x)).collect();
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy::encode_f32(&[r.n, r.n], &v32),
        claims("0.9512295", &above(r.residual(&widened))),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    assert!(detail_of(&o.stdout, "integrity").contains("<f4"));
}

/// A version-1.0 .npy with a hand-written header.
fn raw_npy(header: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(payload);
    out
}

#[test]
fn fortran_order_and_other_dtypes_are_refused() {
    let r = Ref::canonical();
    let problem = r.problem(json!("infinite"));
    let payload = vec![0u8; 21 * 21 * 8];
    let cases = [
        (
            raw_npy(
                "{'descr': '<f8', 'fortran_order': True, 'shape': (21, 21), }\n",
                &payload,
            ),
            "fortran_order",
        ),
        (
            raw_npy(
                "{'descr': '<i8', 'fortran_order': False, 'shape': (21, 21), }\n",
                &payload,
            ),
            "dtype '<i8'",
        ),
        (npy::encode_u16(&[21, 21], &[0u16; 441]), "dtype '<u2'"),
        (npy::encode_f64(&[21, 20], &[0.0; 420]), "shape"),
    ];
    for (bytes, what) in cases {
        let case = write_case(&problem, &bytes, claims("0.9512295", "1"));
        let o = verify(&[p(&case.cert)]);
        assert_eq!(o.code, 2, "{what}: {}", o.stdout);
        assert!(o.stdout.contains(what), "{what}: {}", o.stdout);
        assert!(o.stdout.contains("value.npy"), "{}", o.stdout);
    }
}

#[test]
fn nan_in_grid_is_refused_naming_the_node() {
    let r = Ref::canonical();
    let mut v = r.solve(5000);
    v[3 * 21 + 4] = f64::NAN;
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        claims("0.96", "1"),
    );
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(
        o.stdout.contains("node (3, 4)") && o.stdout.contains("NaN"),
        "{}",
        o.stdout
    );
}

#[test]
fn invalid_problem_and_schema_are_input_errors() {
    let (case, _) = good_case(&Ref::canonical());
    edit_cert(&case, |c| c["problem"]["lambda"] = json!("0"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("problem.lambda"), "{}", o.stdout);
    edit_cert(&case, |c| {
        c["problem"]["lambda"] = json!("1");
        c["schema"] = json!("hjrl/cert/v0");
    });
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("schema"), "{}", o.stdout);
    edit_cert(&case, |c| {
        c["schema"] = json!("hjrl/cert/v1");
        c["claims"]["bellman_residual"] = json!(1e-6);
    });
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("claims"), "{}", o.stdout);
}

#[test]
fn problem_flag_refuses_a_different_problem() {
    let r = Ref::canonical();
    let (case, _) = good_case(&r);
    let same = case.dir.path().join("same.json");
    let mut doc = r.problem(json!("infinite"));
    doc["name"] = json!("a different name does not matter");
    std::fs::write(&same, doc.to_string()).unwrap();
    let o = verify(&["--problem", p(&same), p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    assert!(row(&o.stdout, "problem_match").contains("pass"));

    let other = case.dir.path().join("other.json");
    doc["cost"]["radius"] = json!("0.75");
    std::fs::write(&other, doc.to_string()).unwrap();
    let o = verify(&["--problem", p(&other), p(&case.cert)]);
    assert_eq!(o.code, 1, "{}", o.stdout);
    assert!(row(&o.stdout, "problem_match").contains("FAIL"));
    assert!(detail_of(&o.stdout, "problem_match").contains("problem.cost.radius"));

    let invalid = case.dir.path().join("invalid.json");
    doc["cost"]["radius"] = json!("-1");
    std::fs::write(&invalid, doc.to_string()).unwrap();
    let o = verify(&["--problem", p(&invalid), p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("invalid.json") && o.stdout.contains("cost.radius"));
}

#[test]
fn json_report_has_the_verdict() {
    let r = Ref::canonical();
    let (case, _) = good_case(&r);
    let out = case.dir.path().join("report.json");
    let o = verify(&["--json", p(&out), "--quiet", p(&case.cert)]);
    assert_eq!(o.code, 0);
    assert_eq!(o.stdout.trim(), "verdict: verified");
    let rep = read_report(&out);
    assert_eq!(rep.verdict, Verdict::Verified);
    assert!(rep.checks.iter().all(|c| c.status == Status::Pass));
    assert_eq!(rep.inputs.files[0].role, "value");
    assert_eq!(rep.inputs.certificate_sha256.len(), 64);

    edit_cert(&case, |c| c["claims"]["contraction_modulus"] = json!("0.9"));
    let o = verify(&["--json", p(&out), p(&case.cert)]);
    assert_eq!(o.code, 1);
    assert_eq!(read_report(&out).verdict, Verdict::Refuted);

    edit_cert(&case, |c| c["value"]["sha256"] = json!("00"));
    let o = verify(&["--json", p(&out), p(&case.cert)]);
    assert_eq!(o.code, 2);
    let rep = read_report(&out);
    assert_eq!(rep.verdict, Verdict::Error);
    assert!(rep.error.unwrap().contains("value.sha256"));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let r = Ref {
        n: 81,
        ..Ref::canonical()
    };
    let (case, _) = good_case(&r);
    let (a, b) = (
        case.dir.path().join("a.json"),
        case.dir.path().join("b.json"),
    );
    let o1 = verify(&["--threads", "1", "--json", p(&a), p(&case.cert)]);
    let o2 = verify(&["--threads", "2", "--json", p(&b), p(&case.cert)]);
    assert_eq!(o1.code, o2.code);
    let (ra, rb) = (read_report(&a), read_report(&b));
    assert_eq!(ra.checks, rb.checks);
    // and a failing one (the maximum must be found at the same node)
    let mut v = r.solve(5000);
    v[40 * 81 + 3] += 1e-9;
    v[2 * 81 + 70] += 1e-9;
    let case = write_case(
        &r.problem(json!("infinite")),
        &npy_f64(&r, &v),
        claims("0.9512295", "1e-12"),
    );
    let o1 = verify(&["--threads", "1", "--json", p(&a), p(&case.cert)]);
    let o2 = verify(&["--threads", "2", "--json", p(&b), p(&case.cert)]);
    assert_eq!((o1.code, o2.code), (1, 1));
    assert_eq!(read_report(&a).checks, read_report(&b).checks);
}

#[test]
fn show_problem_prints_the_validated_values() {
    let (case, _) = good_case(&Ref::canonical());
    let o = Command::new(crate::util::hjrl_verify_bin())
        .args(["--show-problem", p(&case.cert)])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("r = 0.5") && s.contains("dt = 0.05") && s.contains("spacing = 0.25"),
        "{s}"
    );
    assert!(s.contains("canonical problem sha256"));
    edit_cert(&case, |c| c["problem"]["dt"] = json!("0"));
    let o = Command::new(crate::util::hjrl_verify_bin())
        .args(["--show-problem", p(&case.cert)])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn policy_hint_is_hashed_but_not_needed() {
    let (case, _) = good_case(&Ref::canonical());
    let pol = npy::encode_u16(&[21, 21], &[0u16; 441]);
    std::fs::write(case.dir.path().join("policy.npy"), &pol).unwrap();
    let hint = Hints {
        policy: Some(FileRef {
            path: "policy.npy".into(),
            sha256: sha256_hex(&pol),
        }),
        ..Default::default()
    };
    edit_cert(&case, |c| c["hints"] = serde_json::to_value(&hint).unwrap());
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 0, "{}", o.stdout);
    edit_cert(&case, |c| c["hints"]["policy"]["sha256"] = json!("ab"));
    let o = verify(&[p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("hints.policy.sha256"));
}

#[test]
fn limits_are_enforced() {
    let (case, _) = good_case(&Ref::canonical());
    let o = verify(&["--max-nodes", "100", p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("--max-nodes"), "{}", o.stdout);
    let o = verify(&["--max-bytes", "2000", p(&case.cert)]);
    assert_eq!(o.code, 2);
    assert!(o.stdout.contains("--max-bytes"), "{}", o.stdout);
}

/// CI-gate flags: a threshold from the command line replaces the certificate's claim (a
/// tighter residual than the truth fails, the certificate's own passes), and `--junit`
/// writes one test case per check, failures marked.
#[test]
fn gate_thresholds_and_junit() {
    let dir = tempfile::tempdir().unwrap();
    let cert = crate::util::root().join("certificates/good/di2d-51.cert.json");
    let junit = dir.path().join("checks.xml");
    let o = crate::util::run(
        crate::util::hjrl_verify()
            .arg(&cert)
            .args(["--quiet", "--max-residual", "1e-15", "--junit"])
            .arg(&junit),
    );
    assert_eq!(crate::util::code(&o), 1, "{}", crate::util::text(&o));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.starts_with("<?xml"), "{xml}");
    assert!(xml.contains(r#"name="bellman_residual"><failure"#), "{xml}");
    assert!(xml.contains(r#"name="thresholds""#), "{xml}");
    assert!(xml.contains(r#"name="integrity"><system-out>"#), "{xml}");
    let o = crate::util::run(
        crate::util::hjrl_verify()
            .arg(&cert)
            .args(["--quiet", "--junit"])
            .arg(&junit),
    );
    assert_eq!(crate::util::code(&o), 0, "{}", crate::util::text(&o));
    assert!(std::fs::read_to_string(&junit)
        .unwrap()
        .contains(r#"failures="0""#));
    // an input error is one <error> test case
    let o = crate::util::run(
        crate::util::hjrl_verify()
            .arg(dir.path().join("missing.cert.json"))
            .args(["--quiet", "--junit"])
            .arg(&junit),
    );
    assert_eq!(crate::util::code(&o), 2);
    assert!(std::fs::read_to_string(&junit)
        .unwrap()
        .contains(r#"name="input"><error"#));
}
