//! Nonlinear systems, games and periodic axes (issue 18, first part): the checker's node
//! enclosure against a naive f64 evaluation written here (independent of `src/solve` and of
//! `src/verify`), and `hjrl solve` + `hjrl-verify` end to end on small Dubins and Air3D
//! grids, with every claim made false once.

use crate::util::*;
use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::Problem;
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::operator::enclose_parts;
use proptest::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

const PI: &str = "3.14159265358979323846";

/// A small Dubins or Air3D problem: (x, y) on a clamped box, the heading periodic.
#[derive(Clone, Debug)]
struct P {
    air: bool,
    n: [usize; 3],
    speed: [String; 2],
    actions: Vec<String>,
    disturbances: Vec<String>,
    dt: String,
    reach_cost: bool,
    avoid: bool,
    /// `discretization.step: exact` (the closed-form flow with the input held)
    exact: bool,
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

const LO: [f64; 3] = [-2.0, -1.5, -std::f64::consts::PI];
const HI: [f64; 3] = [2.0, 2.5, std::f64::consts::PI];

impl P {
    fn doc(&self) -> Value {
        let axes = json!([
            {"lo": "-2", "hi": "2", "nodes": self.n[0]},
            {"lo": "-1.5", "hi": "2.5", "nodes": self.n[1]},
            {"lo": format!("-{PI}"), "hi": PI, "nodes": self.n[2], "boundary": "periodic"}
        ]);
        let (system, cost, lambda, horizon) = (
            if self.air {
                json!({"kind": "air3d", "evader_speed": self.speed[0], "pursuer_speed": self.speed[1]})
            } else {
                json!({"kind": "dubins3d", "speed": self.speed[0]})
            },
            if self.reach_cost {
                json!({"kind": "reach", "radius": "0.7", "coords": [0, 1]})
            } else {
                json!({"kind": "travel", "alpha": "1", "radius": "0.7", "coords": [0, 1]})
            },
            if self.reach_cost { "0" } else { "1" },
            if self.reach_cost {
                json!({"finite": self.dt})
            } else {
                json!("infinite")
            },
        );
        let set = |v: &[String]| json!({"box": {"lo": ["-1"], "hi": ["1"]}, "actions": v.iter().map(|a| vec![a.clone()]).collect::<Vec<_>>()});
        let mut doc = json!({
            "schema": "hjrl/problem/v1",
            "system": system,
            "controls": set(&self.actions),
            "cost": cost,
            "mode": if self.avoid { "avoid" } else { "reach" },
            "lambda": lambda,
            "dt": self.dt,
            "horizon": horizon,
            "grid": {"axes": axes}
        });
        if self.air {
            doc["disturbances"] = set(&self.disturbances);
        }
        if self.exact {
            doc["discretization"] = json!({"step": "exact"});
        }
        doc
    }

    fn h(&self, k: usize) -> f64 {
        let cells = if k == 2 { self.n[2] } else { self.n[k] - 1 };
        (HI[k] - LO[k]) / cells as f64
    }

    fn x(&self, k: usize, i: usize) -> f64 {
        LO[k] + i as f64 * self.h(k)
    }

    /// The trilinear interpolant, clamped on axes 0 and 1, periodic on axis 2.
    fn interp(&self, v: &[f64], y: [f64; 3]) -> f64 {
        let mut c = [0usize; 3];
        let mut next = [0usize; 3];
        let mut t = [0.0; 3];
        for k in 0..3 {
            if k == 2 {
                let s = (y[2] - LO[2]) / self.h(2);
                let fl = s.floor();
                t[2] = s - fl;
                let n = self.n[2] as i64;
                c[2] = (fl as i64).rem_euclid(n) as usize;
                next[2] = (c[2] + 1) % self.n[2];
            } else {
                let s = (y[k].clamp(LO[k], HI[k]) - LO[k]) / self.h(k);
                c[k] = (s.floor() as usize).min(self.n[k] - 2);
                next[k] = c[k] + 1;
                t[k] = s - c[k] as f64;
            }
        }
        let at = |i: usize, j: usize, l: usize| v[(i * self.n[1] + j) * self.n[2] + l];
        let mut acc = 0.0;
        for corner in 0..8 {
            let pick = |k: usize| (corner >> (2 - k)) & 1 == 1;
            let idx: Vec<usize> = (0..3)
                .map(|k| if pick(k) { next[k] } else { c[k] })
                .collect();
            let w: f64 = (0..3)
                .map(|k| if pick(k) { t[k] } else { 1.0 - t[k] })
                .product();
            acc += w * at(idx[0], idx[1], idx[2]);
        }
        acc
    }

    fn field(&self, x: [f64; 3], u: f64, d: f64) -> [f64; 3] {
        let (s, c) = x[2].sin_cos();
        if self.air {
            let (ve, vp) = (f(&self.speed[0]), f(&self.speed[1]));
            [-ve + vp * c + u * x[1], vp * s - u * x[0], d - u]
        } else {
            let v = f(&self.speed[0]);
            [v * c, v * s, u]
        }
    }

    /// The Euler step, or the exact flow by 400 RK4 sub-steps (independent of the closed
    /// forms of `src/solve/held_flow.rs` and the checker's `verify/held_flow.rs`).
    fn step(&self, x: [f64; 3], u: f64, d: f64, dt: f64) -> [f64; 3] {
        let add =
            |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
        if !self.exact {
            return add(x, self.field(x, u, d), dt);
        }
        let h = dt / 400.0;
        let mut z = x;
        for _ in 0..400 {
            let k1 = self.field(z, u, d);
            let k2 = self.field(add(z, k1, h / 2.0), u, d);
            let k3 = self.field(add(z, k2, h / 2.0), u, d);
            let k4 = self.field(add(z, k3, h), u, d);
            for i in 0..3 {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        z
    }

    /// opt_u opp_d I[V](y(x, u, d)), y the problem's step.
    fn continuation(&self, v: &[f64], node: [usize; 3]) -> f64 {
        let x = [self.x(0, node[0]), self.x(1, node[1]), self.x(2, node[2])];
        let dt = f(&self.dt);
        let ds: Vec<f64> = if self.air {
            self.disturbances.iter().map(|d| f(d)).collect()
        } else {
            vec![0.0]
        };
        let (opt, opp): (Op, Op) = if self.avoid {
            (f64::max, f64::min)
        } else {
            (f64::min, f64::max)
        };
        let mut best: Option<f64> = None;
        for u in &self.actions {
            let mut inner: Option<f64> = None;
            for &d in &ds {
                let y = self.step(x, f(u), d, dt);
                let val = self.interp(v, y);
                inner = Some(inner.map_or(val, |b| opp(b, val)));
            }
            let inner = inner.unwrap();
            best = Some(best.map_or(inner, |b| opt(b, inner)));
        }
        best.unwrap()
    }
}

/// min or max.
type Op = fn(f64, f64) -> f64;

/// An edit of a problem document.
type Edit = Box<dyn Fn(&mut Value)>;

fn decimal(lo: i32, hi: i32, scale: f64) -> impl Strategy<Value = String> {
    (lo..=hi).prop_map(move |k| format!("{}", k as f64 * scale))
}

fn problems() -> impl Strategy<Value = P> {
    (
        any::<bool>(),
        (3usize..7, 3usize..6, 4usize..9),
        (decimal(1, 30, 0.1), decimal(1, 30, 0.1)),
        prop::collection::vec(decimal(-10, 10, 0.1), 1..4),
        prop::collection::vec(decimal(-10, 10, 0.1), 1..4),
        decimal(1, 8, 0.05),
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(
            |(air, n, speed, actions, disturbances, dt, reach_cost, avoid, exact)| P {
                air,
                n: [n.0, n.1, n.2],
                speed: [speed.0, speed.1],
                actions,
                disturbances,
                dt,
                reach_cost,
                avoid,
                exact,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// At every node the checker's enclosure of opt_u opp_d I[V](y) contains the naive f64
    /// value to 1e-9 (1 + max|V|) and is that tight: a wrong cell, a wrong seam, a wrong
    /// order of the optima or the hull fallback would be caught.
    #[test]
    fn the_enclosure_holds_the_naive_nonlinear_operator(
        p in problems(),
        vals in prop::collection::vec(-1.0f64..1.0, 16),
    ) {
        let problem: Problem = serde_json::from_value(p.doc()).unwrap();
        let m = ProblemModel::from_format(&problem, &Limits::default()).unwrap();
        let im = IntervalModel::new(&m);
        let count = p.n[0] * p.n[1] * p.n[2];
        let v: Vec<f64> = (0..count).map(|i| vals[i % vals.len()] * (1.0 + (i % 7) as f64 / 3.0)).collect();
        let vmax = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let tol = 1e-9 * (1.0 + vmax);
        let parts = enclose_parts(&im, &v).unwrap();
        for (flat, part) in parts.iter().enumerate() {
            let node = [flat / (p.n[1] * p.n[2]), (flat / p.n[2]) % p.n[1], flat % p.n[2]];
            let want = p.continuation(&v, node);
            let (lo, hi) = part.continuation;
            prop_assert!(lo - tol <= want && want <= hi + tol, "node {:?}: {} not in [{}, {}]", node, want, lo, hi);
            prop_assert!(hi - lo <= tol, "node {:?}: enclosure [{}, {}] too wide", node, lo, hi);
        }
    }
}

/// Solves a small Dubins (travel cost, infinite horizon) or Air3D (reach cost, finite
/// horizon, a game) problem into `dir`, with Euler steps or the exact flow.
fn small(dir: &Path, air: bool, exact: bool) -> PathBuf {
    let name = if air { "air3d" } else { "dubins3d" };
    let mut doc = read_json(&preset(name));
    if exact {
        doc["discretization"] = json!({"step": "exact"});
    }
    let axes = doc["grid"]["axes"].as_array_mut().unwrap();
    for (ax, n) in axes.iter_mut().zip([13, 11, 12]) {
        ax["nodes"] = json!(n);
    }
    let problem = dir.join(format!("{name}.json"));
    write_json(&problem, &doc);
    // the coarse grids' boundary cells are mismatched (intrinsic to a multilinear
    // interpolant of a value whose sign changes in a cell: proofs-notes/sign.md)
    solve(&problem, dir, name, &["--max-sign-mismatches", "100000"])
}

fn verify_json(cert: &Path) -> (i32, Value, String) {
    let report = cert.with_extension("report.json");
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--json")
        .arg(&report)
        .arg("--quiet"));
    let r = if report.exists() {
        read_json(&report)
    } else {
        Value::Null
    };
    (code(&o), r, text(&o))
}

fn status<'a>(r: &'a Value, name: &str) -> &'a str {
    r["checks"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == name))
        .and_then(|c| c["status"].as_str())
        .unwrap_or("absent")
}

/// Both presets, shrunk, verify with every claim the solver makes, the sign claims among
/// them (the unicycle proofs, proofs-notes/sign.md), with both steps.
#[test]
fn small_dubins_and_air3d_verify() {
    for (air, exact) in [(false, false), (true, false), (false, true), (true, true)] {
        let dir = tempdir();
        let cert = small(dir.path(), air, exact);
        let (c, r, t) = verify_json(&cert);
        assert_eq!(c, 0, "{t}");
        assert_eq!(r["verdict"], "verified", "{t}");
        let claims = &read_json(&cert)["claims"];
        assert!(claims.get("max_sign_mismatches").is_some(), "{claims}");
        let rows = ["contraction", "lipschitz", "sign"];
        for row in rows {
            assert_eq!(status(&r, row), "pass", "{row}: {t}");
        }
        let horizon_row = if air {
            "finite_horizon"
        } else {
            "bellman_residual"
        };
        assert_eq!(status(&r, horizon_row), "pass", "{t}");
    }
}

/// Each claim made false (a little below what is proved), one at a time, on both systems:
/// the right row fails and the verdict is `refuted` with exit 1; the sign claims too (one
/// more cell inside or outside than proved), with both steps.
#[test]
fn every_false_claim_on_a_nonlinear_certificate_fails() {
    for (air, exact) in [(false, false), (true, false), (false, true), (true, true)] {
        let dir = tempdir();
        let cert = small(dir.path(), air, exact);
        let good = read_json(&cert);
        let residual_row = if air {
            "finite_horizon"
        } else {
            "bellman_residual"
        };
        let more = |name: &str| {
            let proved: f64 = good["claims"][name].as_str().unwrap().parse().unwrap();
            json!(format!("{}", proved + 1.0))
        };
        let mut edits: Vec<(&str, &str, Value)> = vec![
            ("bellman_residual", residual_row, json!("1e-30")),
            ("lipschitz", "lipschitz", json!("1e-3")),
            (
                "min_sign_inside_cells",
                "sign",
                more("min_sign_inside_cells"),
            ),
            (
                "min_sign_outside_cells",
                "sign",
                more("min_sign_outside_cells"),
            ),
        ];
        // the proved mismatch count: claiming fewer fails
        let (_, report, _) = verify_json(&cert);
        let row = report["checks"]
            .as_array()
            .and_then(|c| c.iter().find(|c| c["name"] == "sign"))
            .cloned()
            .unwrap_or(Value::Null);
        let proved = row["proved"].as_str().unwrap_or("").to_string();
        let mismatched: u64 = proved
            .split_whitespace()
            .next()
            .and_then(|w| w.parse().ok())
            .unwrap_or_else(|| panic!("sign row {row}"));
        if mismatched > 0 {
            edits.push(("max_sign_mismatches", "sign", json!(mismatched - 1)));
        }
        if !air {
            edits.push(("contraction_modulus", "contraction", json!("0.9")));
        } else {
            edits.push(("contraction_modulus", "contraction", json!("0.999")));
        }
        for (claim, row, value) in edits {
            let mut c = good.clone();
            c["claims"][claim] = value;
            let bad = dir.path().join(format!("bad-{claim}.cert.json"));
            write_json(&bad, &c);
            let (code, r, t) = verify_json(&bad);
            assert_eq!(code, 1, "{claim}: {t}");
            assert_eq!(r["verdict"], "refuted", "{claim}: {t}");
            assert_eq!(status(&r, row), "fail", "{claim} -> {row}: {t}");
        }
    }
}

/// The old form (`grid.boundary` for every axis) and the new one (per axis) read alike;
/// fields of the wrong system kind, a missing or unwanted disturbance set, and a game
/// with policy iteration are refused with exit 2 naming the field.
#[test]
fn nonlinear_problem_fields_are_validated() {
    let dir = tempdir();
    let base = read_json(&preset("air3d"));
    let cases: Vec<(&str, Edit)> = vec![
        (
            "system.speed",
            Box::new(|d| d["system"]["speed"] = json!("1")),
        ),
        (
            "system.pursuer_speed",
            Box::new(|d| d["system"]["pursuer_speed"] = json!("0")),
        ),
        (
            "disturbances",
            Box::new(|d| {
                d.as_object_mut().unwrap().remove("disturbances");
            }),
        ),
        (
            "disturbances.actions[0][0]",
            Box::new(|d| d["disturbances"]["actions"][0][0] = json!("2")),
        ),
        (
            "system.a",
            Box::new(|d| d["system"] = json!({"kind": "dubins3d", "speed": "1", "a": [["0"]]})),
        ),
    ];
    for (field, edit) in cases {
        let mut doc = base.clone();
        edit(&mut doc);
        let path = dir.path().join("p.json");
        write_json(&path, &doc);
        let o = run(hjrl()
            .arg("solve")
            .arg(&path)
            .arg("-o")
            .arg(dir.path().join("x.cert.json"))
            .arg("--quiet"));
        assert_eq!(code(&o), 2, "{field}: {}", text(&o));
        assert!(text(&o).contains(field), "{field}: {}", text(&o));
    }
    // Dubins with a disturbance set
    let mut doc = read_json(&preset("dubins3d"));
    doc["disturbances"] = base["disturbances"].clone();
    let path = dir.path().join("d.json");
    write_json(&path, &doc);
    let o = run(hjrl()
        .arg("solve")
        .arg(&path)
        .arg("-o")
        .arg(dir.path().join("y.cert.json"))
        .arg("--quiet"));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("disturbances"), "{}", text(&o));
}

/// A periodic axis whose cost and dynamics are not periodic (the double integrator's
/// position on [0, 2) with the target disk in it): the solver's ghost node takes node 0's
/// coordinate, so value iteration, Gauss-Seidel and policy iteration all write certificates
/// that verify (before, the ghost had its own cost at x = 2 and the residual was refuted).
#[test]
fn a_periodic_position_verifies_with_every_method() {
    let dir = tempdir();
    let doc = json!({"schema": "hjrl/problem/v1", "system": {"kind": "double_integrator"},
        "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": [["-1"], ["1"]]},
        "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
        "mode": "reach", "lambda": "1", "dt": "0.05", "horizon": "infinite",
        "grid": {"axes": [{"lo": "0", "hi": "2", "nodes": 21, "boundary": "periodic"},
                          {"lo": "-1", "hi": "1", "nodes": 21}]},
        "solver": {"tolerance": "1e-9", "max_iterations": 5000}});
    let problem = dir.path().join("p.json");
    write_json(&problem, &doc);
    for method in ["value-iteration", "gauss-seidel", "policy-iteration"] {
        let cert = solve(
            &problem,
            dir.path(),
            method,
            &["--method", method, "--no-prove"],
        );
        let (c, r, t) = verify_json(&cert);
        assert_eq!(
            (c, r["verdict"].as_str()),
            (0, Some("verified")),
            "{method}: {t}"
        );
    }
}

/// The work bound counts one foot per node and (control, disturbance) pair: eight
/// disturbances state about eight times the operator work of one.
#[test]
fn the_budget_counts_every_disturbance() {
    let dir = tempdir();
    let mut works = Vec::new();
    for n in [1usize, 8] {
        let mut doc = read_json(&preset("air3d"));
        for (ax, nodes) in doc["grid"]["axes"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .zip([9, 8, 8])
        {
            ax["nodes"] = json!(nodes);
        }
        doc["controls"]["actions"] = json!([["1"]]);
        let ds: Vec<Vec<String>> = (0..n)
            .map(|k| vec![format!("{}", k as f64 / 8.0)])
            .collect();
        doc["disturbances"]["actions"] = json!(ds);
        doc["horizon"] = json!({"finite": "0.1"});
        let problem = dir.path().join(format!("d{n}.json"));
        write_json(&problem, &doc);
        let cert = solve(
            &problem,
            dir.path(),
            &format!("d{n}"),
            &["--max-sign-mismatches", "100000"],
        );
        let (c, r, t) = verify_json(&cert);
        assert_eq!(c, 0, "{t}");
        let row = r["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == "budget")
            .unwrap();
        let how = row["how"]
            .as_str()
            .or(row["detail"].as_str())
            .unwrap_or_default()
            .to_string();
        let op: u64 = how
            .split("grid operator ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no operator work in {row}"));
        works.push(op);
    }
    assert!(works[1] >= 7 * works[0], "{works:?}");
}

/// `hjrl experiment air3d` on a shrunk preset: the certificate it writes verifies (its claims
/// tightened to what the checker proves, `max_sign_mismatches` among them), and so does the
/// network it trains on the discounted game; its summary's
/// cell counts are the report's and cover every cell (the heading's seam included), and the
/// pictures and the cell map exist.
#[test]
fn experiment_air3d_solves_proves_verifies_and_draws() {
    let dir = tempdir();
    let mut doc = read_json(&preset("air3d"));
    for (ax, n) in doc["grid"]["axes"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .zip([12, 9, 10])
    {
        ax["nodes"] = json!(n);
    }
    let problem = dir.path().join("air.json");
    write_json(&problem, &doc);
    let out = dir.path().join("exp");
    let cfg = dir.path().join("tiny.json");
    std::fs::write(
        &cfg,
        r#"{"hidden": [16, 16], "batch": 256, "iterations": 24, "seed": 5}"#,
    )
    .unwrap();
    let o = run(hjrl()
        .args(["experiment", "air3d", "--out"])
        .arg(&out)
        .arg("--problem")
        .arg(&problem)
        .arg("--network-config")
        .arg(&cfg));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let s = read_json(&out.join("air3d.json"));
    assert_eq!(s["verdict"], "verified", "{s}");
    // the network of the discounted game: trained, its claims tightened, verified, and
    // compared with the discounted grid at every node
    let net = &s["network"];
    assert_eq!(net["verdict"], "verified", "{net}");
    assert_eq!(
        net["against_the_grid"]["nodes"],
        json!(12 * 9 * 10),
        "{net}"
    );
    assert!(net["proved"]["bellman_residual"].is_string(), "{net}");
    let (c, _, t) = verify_json(&out.join("net/net.cert.json"));
    assert_eq!(c, 0, "{t}");
    assert_eq!(
        s["cells"],
        json!([11, 8, 10]),
        "the periodic heading has 10 cells"
    );
    let counts = &s["sign"]["cells"];
    let total: u64 = ["inside", "outside", "undecided", "mixed"]
        .iter()
        .map(|k| counts[k].as_u64().unwrap())
        .sum();
    assert_eq!(total, 11 * 8 * 10, "{counts}");
    assert!(counts["inside"].as_u64().unwrap() > 0 && counts["outside"].as_u64().unwrap() > 0);
    // the certificate verifies on its own, through the binary
    let (c, r, t) = verify_json(&out.join("air3d.cert.json"));
    assert_eq!(c, 0, "{t}");
    let row = r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "sign")
        .unwrap();
    assert_eq!(&row["cells"], counts, "the summary is the report's");
    // cells.npy: int8, one byte per cell after the header (C order)
    let bytes = std::fs::read(out.join("cells.npy")).unwrap();
    let header = String::from_utf8_lossy(&bytes[..bytes.len().min(128)]).to_string();
    assert!(
        header.contains("'|i1'") && header.contains("(11, 8, 10)"),
        "{header}"
    );
    let classes = &bytes[bytes.len() - 11 * 8 * 10..];
    assert_eq!(
        classes.iter().filter(|&&c| c == 1).count() as u64,
        counts["inside"].as_u64().unwrap()
    );
    for k in [0, 2, 5, 7] {
        for png in [format!("value_slice{k}.png"), format!("cells_slice{k}.png")] {
            assert!(out.join(&png).exists(), "{png}");
        }
    }
}
