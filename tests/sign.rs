//! The `sign` check: cell classification against the true continuous dynamics, with known
//! answers that do not depend on the solver, planted mismatches, and dense sampling.

use crate::util::*;
use serde_json::json;
use std::path::{Path, PathBuf};

/// A Stage I-like problem on a coarse grid: [-10,10]^2 with 41 nodes per axis (h = 0.5),
/// target disc of radius 1.5, T = 2, dt 0.05, u in [-1, 1].
fn coarse(dir: &Path) -> PathBuf {
    coarse_di(dir)
}

const N: usize = 41;
const H: f64 = 0.5;
const R: f64 = 1.5;
const T: f64 = 2.0;

/// (exit code, report, cell classes (40 x 40, row-major)).
fn classify(cert: &Path, extra: &[&str]) -> (i32, serde_json::Value, Vec<i8>) {
    let dir = cert.parent().unwrap();
    let (report, cells) = (dir.join("r.json"), dir.join("cells.npy"));
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--quiet")
        .arg("--json")
        .arg(&report)
        .arg("--cells-out")
        .arg(&cells)
        .args(extra));
    let bytes = std::fs::read(&cells).unwrap_or_default();
    let classes = if bytes.len() > 128 {
        bytes[bytes.len() - (N - 1) * (N - 1)..]
            .iter()
            .map(|&b| b as i8)
            .collect()
    } else {
        vec![]
    };
    (code(&o), read_json(&report), classes)
}

fn sign_check(r: &serde_json::Value) -> &serde_json::Value {
    r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "sign")
        .expect("sign check")
}

/// Closed form of the double integrator under a constant u: (x1 + x2 t + u t^2/2, x2 + u t).
fn flow(x: [f64; 2], u: f64, t: f64) -> [f64; 2] {
    [x[0] + x[1] * t + 0.5 * u * t * t, x[1] + u * t]
}

fn cell_corners(i: usize, j: usize) -> [[f64; 2]; 4] {
    let (a, b) = (-10.0 + i as f64 * H, -10.0 + j as f64 * H);
    [[a, b], [a + H, b], [a, b + H], [a + H, b + H]]
}

fn norm(x: [f64; 2]) -> f64 {
    (x[0] * x[0] + x[1] * x[1]).sqrt()
}

#[test]
fn known_answers_inside_and_outside() {
    let dir = tempdir();
    let cert = solve(
        &coarse(dir.path()),
        dir.path(),
        "c",
        &["--max-sign-mismatches", "100000"],
    );
    let (exit, r, classes) = classify(&cert, &[]);
    assert_eq!(exit, 0, "{r}");
    assert_eq!(classes.len(), 40 * 40);
    let class = |i: usize, j: usize| classes[i * 40 + j];
    let mut checked_inside = 0;
    let mut checked_outside = 0;
    for i in 0..40 {
        for j in 0..40 {
            let corners = cell_corners(i, j);
            // inside: every corner in the disc (with margin) at a common step time k dt < T
            // under one constant control: closed form, independent of the solver
            let inside = [-1.0, 1.0].iter().any(|&u| {
                (0..40).any(|k| {
                    corners
                        .iter()
                        .all(|&c| norm(flow(c, u, k as f64 * 0.05)) < 0.95 * R)
                })
            });
            if inside {
                assert_eq!(
                    class(i, j),
                    1,
                    "cell ({i},{j}) reaches the target under a constant control"
                );
                checked_inside += 1;
            }
            // outside: x1 >= 4 and x2 >= 0 at the lower corner: for any |u| <= 1,
            // x1(t) >= x1 + x2 t - t^2/2 >= 4 - 2 = 2 > r on [0, 2]; mirror for x1 <= -4
            let (a, b) = (corners[0][0], corners[0][1]);
            let far = (a >= 4.0 && b >= 0.0) || (a + H <= -4.0 && b + H <= 0.0);
            if far {
                assert_eq!(class(i, j), 2, "cell ({i},{j}) cannot reach the target");
                checked_outside += 1;
            }
        }
    }
    assert!(
        checked_inside >= 10 && checked_outside >= 200,
        "{checked_inside} {checked_outside}"
    );
    // the far corner cell near (9, 9) moving away is proved outside
    assert_eq!(class(38, 38), 2);
    // `hjrl check --plot` draws the verdict map as a PNG; hjrl-verify links no picture code
    // and says where the flag went
    let png = dir.path().join("cells.png");
    let o = run(hjrl_verify().arg(&cert).arg("--plot").arg(&png));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--plot") && text(&o).contains("hjrl check"));
    assert!(!png.exists());
    let o = run(hjrl_check()
        .arg(&cert)
        .arg("--quiet")
        .arg("--plot")
        .arg(&png));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    let s = sign_check(&r);
    assert!(s["cells"]["inside"].as_u64().unwrap() > 0);
    assert!(s["cells"]["outside"].as_u64().unwrap() > 1000);
}

#[test]
fn planted_mismatches_fail_sign() {
    let dir = tempdir();
    let cert = solve(
        &coarse(dir.path()),
        dir.path(),
        "c",
        &["--max-sign-mismatches", "100000"],
    );
    let (_, r0, classes) = classify(&cert, &[]);
    let base = sign_check(&r0)["cells"]["mismatched"].as_u64().unwrap();
    let npy = dir.path().join("c.npy");
    let (shape, v) = read_npy(&npy);
    let mut c = read_json(&cert);
    // the claim is now exactly the baseline count; the residual claim is relaxed (the edits
    // break the recursion on purpose) so that only `sign` is at stake
    c["claims"]["max_sign_mismatches"] = json!(base);
    c["claims"]["bellman_residual"] = json!("1e9");
    let planted =
        |cell: (usize, usize), value: f64, c: &mut serde_json::Value| -> serde_json::Value {
            let mut w = v.clone();
            for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                w[(cell.0 + di) * N + cell.1 + dj] = value;
            }
            let bytes = hjrl::format::npy::encode_f64(&shape, &w);
            std::fs::write(&npy, &bytes).unwrap();
            c["value"]["sha256"] = json!(hjrl::format::sha256_hex(&bytes));
            write_json(&cert, c);
            classify(&cert, &[]).1
        };
    let listed = |s: &serde_json::Value, cell: (usize, usize), proved: &str| {
        s["mismatches"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m["cell"] == json!([cell.0, cell.1]) && m["proved"] == proved)
    };
    // unchanged grid: passes at the baseline claim
    let s = planted((0, 0), v[0], &mut c);
    assert_eq!(sign_check(&s)["status"], "pass");
    // zero on a cell proved inside
    let inside = (0..1600)
        .map(|f| (f / 40, f % 40))
        .find(|&(i, j)| classes[i * 40 + j] == 1)
        .unwrap();
    let r = planted(inside, 0.0, &mut c);
    let s = sign_check(&r);
    assert_eq!(s["status"], "fail");
    assert!(listed(s, inside, "inside"), "cell {inside:?} not listed");
    // -1e-3 on a cell proved outside, far from the tube
    assert_eq!(classes[38 * 40 + 38], 2);
    let r = planted((38, 38), -1e-3, &mut c);
    let s = sign_check(&r);
    assert_eq!(s["status"], "fail");
    assert!(listed(s, (38, 38), "outside"), "cell (38, 38) not listed");
}

/// Dense sampling of the true dynamics against every decided cell: bang-bang controls with
/// at most one switch (time-optimal for the double integrator and a convex target), switch
/// times on a fine grid. A sampled control reaching the target before T from a point of an
/// "outside" cell contradicts it; an "inside" cell's center must be reachable.
#[test]
fn decided_cells_agree_with_sampled_trajectories() {
    let dir = tempdir();
    let cert = solve(
        &coarse(dir.path()),
        dir.path(),
        "c",
        &["--max-sign-mismatches", "100000"],
    );
    let (_, _, classes) = classify(&cert, &["--sign-depth", "0"]);
    let reaches = |x: [f64; 2], horizon: f64| -> bool {
        for u1 in [-1.0, 1.0] {
            for s in 0..=200 {
                let ts = horizon * s as f64 / 200.0;
                let y = flow(x, u1, ts);
                for k in 0..=400 {
                    let t = horizon * k as f64 / 400.0;
                    let z = if t <= ts {
                        flow(x, u1, t)
                    } else {
                        flow(y, -u1, t - ts)
                    };
                    if norm(z) < R - 1e-9 {
                        return true;
                    }
                }
            }
        }
        false
    };
    for i in 0..40 {
        for j in 0..40 {
            let c = classes[i * 40 + j];
            let corners = cell_corners(i, j);
            if c == 2 {
                for p in corners.iter().chain(std::iter::once(&[
                    corners[0][0] + H / 2.0,
                    corners[0][1] + H / 2.0,
                ])) {
                    assert!(
                        !reaches(*p, T),
                        "cell ({i},{j}) proved outside, but {p:?} reaches the target"
                    );
                }
            }
            if c == 1 {
                let center = [corners[0][0] + H / 2.0, corners[0][1] + H / 2.0];
                assert!(
                    reaches(center, T),
                    "cell ({i},{j}) proved inside, center not reachable"
                );
            }
        }
    }
}

fn status<'a>(r: &'a serde_json::Value, name: &str) -> &'a str {
    r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .and_then(|c| c["status"].as_str())
        .unwrap_or("missing")
}

/// The sharp discretization (exact step flow, reach-cost sign gate): its recursion is
/// recomputed and accepted by the checker, and its sign agrees with the proved BRT on more
/// cells than the paper's scheme on the same grid.
#[test]
fn sharp_discretization_verifies_and_has_fewer_mismatches() {
    let dir = tempdir();
    let paper = coarse(dir.path());
    let mut p = read_json(&paper);
    p["discretization"] = json!({"step": "exact", "sign_gate": "reach"});
    let sharp = dir.path().join("sharp.json");
    write_json(&sharp, &p);
    let c_paper = solve(&paper, dir.path(), "paper", &[]);
    let c_sharp = solve(&sharp, dir.path(), "sharp", &[]);
    let (_, r_paper, _) = classify(&c_paper, &[]);
    let (_, r_sharp, _) = classify(&c_sharp, &[]);
    assert_eq!(status(&r_sharp, "finite_horizon"), "pass", "{r_sharp}");
    assert_eq!(status(&r_paper, "finite_horizon"), "pass", "{r_paper}");
    let mism = |r: &serde_json::Value| sign_check(r)["cells"]["mismatched"].as_u64().unwrap();
    let (m_paper, m_sharp) = (mism(&r_paper), mism(&r_sharp));
    assert!(m_paper > 0, "the paper's scheme creeps on this grid");
    assert!(m_sharp < m_paper, "sharp {m_sharp} vs paper {m_paper}");
    // the gate can only remove negativity: the sharp grid is >= the exact-step ungated one
    let (_, v_sharp) = read_npy(&dir.path().join("sharp.npy"));
    let (_, v_paper) = read_npy(&dir.path().join("paper.npy"));
    let neg = |v: &[f64]| v.iter().filter(|&&x| x < -1e-9).count();
    assert!(neg(&v_sharp) < neg(&v_paper));
}

/// The checker recomputes the gated recursion itself: an ungated grid under a problem that
/// declares the gate (and the other way round) is refuted by `finite_horizon`.
#[test]
fn gate_and_step_are_part_of_the_checked_operator() {
    let dir = tempdir();
    let mut p = read_json(&coarse(dir.path()));
    p["discretization"] = json!({"step": "exact"});
    let ungated = dir.path().join("ungated.json");
    write_json(&ungated, &p);
    let cert = solve(&ungated, dir.path(), "ungated", &[]);
    let (code_ok, r_ok, _) = classify(&cert, &[]);
    assert_eq!(status(&r_ok, "finite_horizon"), "pass", "{code_ok} {r_ok}");
    for disc in [
        json!({"step": "exact", "sign_gate": "reach"}),
        json!({"step": "euler"}),
    ] {
        let mut c = read_json(&cert);
        c["problem"]["discretization"] = disc.clone();
        let edited = dir.path().join("edited.cert.json");
        write_json(&edited, &c);
        let (code, r, _) = classify(&edited, &[]);
        assert_eq!(code, 1, "{disc}: {r}");
        assert_eq!(status(&r, "finite_horizon"), "fail", "{disc}: {r}");
    }
}

/// `hjrl check --plot` draws a 2D slice of a 4D certificate (`--slice`), and a bad slice is
/// an input error that names `--slice`.
#[test]
fn plot_slices_of_a_4d_certificate() {
    let dir = tempdir();
    let mut p = read_json(&preset("pdi4d"));
    for ax in p["grid"]["axes"].as_array_mut().unwrap() {
        ax["nodes"] = json!(5);
    }
    p["lambda"] = json!("0");
    p["horizon"] = json!({"finite": "0.25"});
    p.as_object_mut().unwrap().remove("solver");
    let path = dir.path().join("p4.json");
    write_json(&path, &p);
    let cert = solve(&path, dir.path(), "p4", &[]);
    let png = dir.path().join("slice.png");
    let o = run(hjrl_check()
        .arg(&cert)
        .args(["--quiet", "--sign-depth", "0", "--plot"])
        .arg(&png)
        .arg("--slice")
        .arg("x,2,y,3"));
    assert!(code(&o) <= 1, "{}", text(&o));
    let bytes = std::fs::read(&png).expect("the slice picture");
    assert_eq!(&bytes[1..4], b"PNG");
    // default slice (axes 0 and 1, middle cells) also works
    let o = run(hjrl_check()
        .arg(&cert)
        .args(["--quiet", "--sign-depth", "0", "--plot"])
        .arg(&png));
    assert!(code(&o) <= 1, "{}", text(&o));
    for bad in ["x,y", "x,x,1,1", "x,y,9,1", "x,y,a,1", "1,2,3,4"] {
        let out = dir.path().join("bad.png");
        let o = run(hjrl_check()
            .arg(&cert)
            .args(["--quiet", "--sign-depth", "0", "--plot"])
            .arg(&out)
            .arg("--slice")
            .arg(bad));
        assert_eq!(code(&o), 2, "{bad}: {}", text(&o));
        assert!(text(&o).contains("--slice"), "{bad}: {}", text(&o));
        assert!(!out.exists(), "{bad}: no picture is left behind");
    }
}

/// Avoid mode: inside = every control reaches the target before T, outside = some control
/// keeps out of it. Known answers (cells in the disc are inside, a far cell is outside) and
/// dense sampling: from every point of a proved-inside cell, random controls with values in U
/// enter the target at a step time before T.
#[test]
fn avoid_mode_classification() {
    let dir = tempdir();
    let mut p = di_problem(41, "4", "0", json!({"finite": "1"}));
    p["cost"]["radius"] = json!("1");
    p["mode"] = json!("avoid");
    p.as_object_mut().unwrap().remove("solver");
    let path = dir.path().join("avoid.json");
    write_json(&path, &p);
    let cert = solve(&path, dir.path(), "avoid", &[]);
    let (_, report, classes) = classify(&cert, &[]);
    assert_eq!(classes.len(), 40 * 40, "{report}");
    let detail = sign_check(&report)["detail"].as_str().unwrap().to_string();
    assert!(detail.contains("avoid mode"), "{detail}");
    let (h, r, t_end, dt) = (0.2, 1.0, 1.0, 0.05);
    let corners = |i: usize, j: usize| {
        let (x0, y0) = (-4.0 + i as f64 * h, -4.0 + j as f64 * h);
        [[x0, y0], [x0 + h, y0], [x0, y0 + h], [x0 + h, y0 + h]]
    };
    let mut inside = 0;
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..40 {
        for j in 0..40 {
            let class = classes[i * 40 + j];
            let c = corners(i, j);
            if c.iter().all(|&x| norm(x) < 0.95 * r) {
                assert_eq!(class, 1, "cell ({i}, {j}) lies in the disc: inside");
            }
            if c.iter().all(|&x| x[0] > 3.0 && x[1] > 3.0) {
                assert_eq!(class, 2, "cell ({i}, {j}) is far away: outside");
            }
            if class != 1 {
                continue;
            }
            inside += 1;
            for s in 0..4 {
                let mut x = [
                    c[0][0] + h * (0.1 + 0.8 * rnd()),
                    c[0][1] + h * (0.1 + 0.8 * rnd()),
                ];
                let steps = (t_end / dt) as usize;
                let mut entered = norm(x) < r;
                for _ in 0..steps - 1 {
                    let u = match s {
                        0 => -1.0,
                        1 => 1.0,
                        _ => 2.0 * rnd() - 1.0,
                    };
                    x = flow(x, u, dt);
                    entered |= norm(x) < r;
                }
                assert!(
                    entered,
                    "cell ({i}, {j}) proved inside, a sampled control avoids"
                );
            }
        }
    }
    assert!(inside > 20, "{inside} inside cells");
    // a planted mismatch: the value 0 on the inside cells fails `sign`
    let (_, mut values) = read_npy(&dir.path().join("avoid.npy"));
    for v in values.iter_mut() {
        *v = 0.0;
    }
    let mut c = read_json(&cert);
    let bytes = hjrl::format::npy::encode_f64(&[41, 41], &values);
    std::fs::write(dir.path().join("zero.npy"), &bytes).unwrap();
    c["value"]["path"] = json!("zero.npy");
    c["value"]["sha256"] = json!(hjrl::format::sha256_hex(&bytes));
    c.as_object_mut().unwrap().remove("hints");
    let zero = dir.path().join("zero.cert.json");
    write_json(&zero, &c);
    prove(&zero);
    let (code, r0, _) = classify(&zero, &[]);
    assert_eq!(code, 1, "{r0}");
    assert!(sign_check(&r0)["cells"]["mismatched"].as_u64().unwrap() >= inside as u64);
}
