//! The `sign` proofs of the unicycle systems (Dubins car, Air3D) against simulation written
//! here (RK4 on the relative dynamics, independent of `src/solve` and of the checker): on
//! small grids in every role assignment (reach and avoid mode, with and without a game,
//! finite and infinite horizon), every cell the hint decides is sampled at its corners and
//! inside, the hinted player follows its witness and the other player an adversarial input
//! (bang-bang and random, switching between the scheme's steps); an inside cell must enter
//! the open target before its witness ends, an outside cell must stay out of it on [0, T].

use crate::util::*;
use hjrl::format::sign_hint::{self, INSIDE, OUTSIDE};
use serde_json::{json, Value};
use std::path::Path;

fn f(v: &Value) -> f64 {
    v.as_str().unwrap().parse().unwrap()
}

/// A tiny deterministic generator (splitmix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

struct Sys {
    air: bool,
    v: f64,
    ve: f64,
    vp: f64,
}

impl Sys {
    fn f(&self, x: [f64; 3], u: f64, d: f64) -> [f64; 3] {
        if self.air {
            [
                -self.ve + self.vp * x[2].cos() + u * x[1],
                self.vp * x[2].sin() - u * x[0],
                d - u,
            ]
        } else {
            [self.v * x[2].cos(), self.v * x[2].sin(), u]
        }
    }

    fn rk4(&self, x: [f64; 3], u: f64, d: f64, h: f64) -> [f64; 3] {
        let add =
            |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
        let k1 = self.f(x, u, d);
        let k2 = self.f(add(x, k1, h / 2.0), u, d);
        let k3 = self.f(add(x, k2, h / 2.0), u, d);
        let k4 = self.f(add(x, k3, h), u, d);
        std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

/// The adversary's input on sub-interval `j` (four per step): bang-bang patterns and random.
fn adversary(kind: usize, j: usize, lo: f64, hi: f64, rng: &mut Rng) -> f64 {
    match kind {
        0 => lo,
        1 => hi,
        2 => {
            if (j / 8) % 2 == 0 {
                lo
            } else {
                hi
            }
        }
        _ => lo + (hi - lo) * rng.next(),
    }
}

/// Solves `doc` and checks its decided cells by simulation; returns (inside, outside) cells
/// and the decided cells on the seam of a periodic heading (node n - 1 to node 0).
fn check_by_simulation(dir: &Path, name: &str, doc: &Value) -> (usize, usize, usize) {
    let problem = dir.join(format!("{name}.json"));
    write_json(&problem, doc);
    let cert = solve(&problem, dir, name, &["--max-sign-mismatches", "1000000"]);
    let c = read_json(&cert);
    let hint_path = dir.join(c["hints"]["sign"]["path"].as_str().expect("a sign hint"));
    let h = sign_hint::parse(&std::fs::read(hint_path).unwrap()).unwrap();
    let air = doc["system"]["kind"] == "air3d";
    let sys = Sys {
        air,
        v: doc["system"].get("speed").map_or(0.0, f),
        ve: doc["system"].get("evader_speed").map_or(0.0, f),
        vp: doc["system"].get("pursuer_speed").map_or(0.0, f),
    };
    let rates = |set: &Value| -> Vec<f64> {
        set["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| f(&a[0]))
            .collect()
    };
    let boxed = |set: &Value| (f(&set["box"]["lo"][0]), f(&set["box"]["hi"][0]));
    let u_rates = rates(&doc["controls"]);
    let u_box = boxed(&doc["controls"]);
    let (d_rates, d_box) = if air {
        (rates(&doc["disturbances"]), boxed(&doc["disturbances"]))
    } else {
        (vec![0.0], (0.0, 0.0))
    };
    let avoid = doc["mode"] == "avoid";
    let dt = f(&doc["dt"]);
    let horizon = doc["horizon"].get("finite").map(f);
    let r = f(&doc["cost"]["radius"]);
    let axes = doc["grid"]["axes"].as_array().unwrap();
    let geom: Vec<(f64, f64, usize)> = axes
        .iter()
        .map(|a| {
            let (lo, hi, n) = (
                f(&a["lo"]),
                f(&a["hi"]),
                a["nodes"].as_u64().unwrap() as usize,
            );
            let periodic = a.get("boundary").is_some_and(|b| b == "periodic");
            // a periodic axis has n cells (the seam cell joins node n - 1 to node 0)
            if periodic {
                (lo, (hi - lo) / n as f64, n)
            } else {
                (lo, (hi - lo) / (n - 1) as f64, n - 1)
            }
        })
        .collect();
    let cells: Vec<usize> = geom.iter().map(|g| g.2).collect();
    assert_eq!(h.cells as usize, cells.iter().product::<usize>());
    let (mut t, mut w) = (0usize, 0usize);
    let mut rng = Rng(7);
    let (mut inside, mut outside) = (0, 0);
    let heading_periodic = axes[2].get("boundary").is_some_and(|b| b == "periodic");
    let mut seam_decided = 0usize;
    let sub = 20; // RK4 steps per scheme step
    for flat in 0..h.cells as usize {
        let tok = h.tokens[t];
        t += 1;
        assert!(tok != sign_hint::SPLIT, "the unicycle default depth is 0");
        if tok != INSIDE && tok != OUTSIDE {
            continue;
        }
        let len = h.words[w] as usize;
        let seq: Vec<usize> = h.words[w + 1..w + 1 + len]
            .iter()
            .flat_map(|&run| std::iter::repeat_n((run >> 16) as usize, (run & 0xffff) as usize))
            .collect();
        w += 1 + len;
        let idx = [
            flat / (cells[1] * cells[2]),
            flat / cells[2] % cells[1],
            flat % cells[2],
        ];
        seam_decided += usize::from(idx[2] + 1 == cells[2] && heading_periodic);
        let is_inside = tok == INSIDE;
        // who follows the witness: inside the reaching player (reach: u, avoid: d)
        let hinted_is_u = is_inside != avoid;
        let steps = if is_inside {
            seq.len()
        } else {
            (horizon.unwrap() / dt).round() as usize
        };
        if is_inside {
            inside += 1;
        } else {
            outside += 1;
            assert_eq!(seq.len(), steps);
        }
        for sample in 0..10 {
            let x0: [f64; 3] = std::array::from_fn(|k| {
                let frac = if sample < 8 {
                    (sample >> k & 1) as f64
                } else {
                    rng.next()
                };
                geom[k].0 + geom[k].1 * (idx[k] as f64 + frac)
            });
            for kind in 0..4 {
                let mut x = x0;
                let mut min_dist = (x[0] * x[0] + x[1] * x[1]).sqrt();
                for (k, j) in (0..steps).flat_map(|k| (0..4).map(move |j| (k, j))) {
                    let hinted = seq.get(k).copied().unwrap_or(0);
                    let (lo, hi) = if hinted_is_u { d_box } else { u_box };
                    let other = adversary(kind, 4 * k + j, lo, hi, &mut rng);
                    let (u, d) = if hinted_is_u {
                        (u_rates[hinted], other)
                    } else {
                        (other, d_rates[hinted])
                    };
                    for _ in 0..sub / 4 {
                        x = sys.rk4(x, u, d, dt / sub as f64);
                        min_dist = min_dist.min((x[0] * x[0] + x[1] * x[1]).sqrt());
                    }
                }
                if is_inside {
                    assert!(min_dist < r + 1e-7, "{name}: cell {idx:?} proved inside, sample {x0:?} under adversary {kind} stays at distance {min_dist}");
                } else {
                    assert!(min_dist >= r - 1e-7, "{name}: cell {idx:?} proved outside, sample {x0:?} under adversary {kind} comes to {min_dist}");
                }
            }
        }
    }
    assert_eq!((t, w), (h.tokens.len(), h.words.len()));
    (inside, outside, seam_decided)
}

fn shrunk(name: &str, nodes: [u64; 3]) -> Value {
    let mut doc = read_json(&preset(name));
    for (ax, n) in doc["grid"]["axes"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .zip(nodes)
    {
        ax["nodes"] = json!(n);
    }
    doc
}

#[test]
fn air3d_sign_proofs_hold_under_sampled_inputs() {
    let dir = tempdir();
    // the preset (avoid: the evader is the control) and the reach-mode game
    for mode in ["avoid", "reach"] {
        let mut doc = shrunk("air3d", [14, 11, 13]);
        doc["mode"] = json!(mode);
        let (i, o, seam) = check_by_simulation(dir.path(), &format!("air-{mode}"), &doc);
        assert!(i > 0 && o > 0, "{mode}: inside {i}, outside {o}");
        // the periodic heading's seam cells are classified too (and were simulated)
        assert!(seam > 0, "{mode}: no seam cell decided");
    }
}

#[test]
fn dubins_sign_proofs_hold_under_sampled_inputs() {
    let dir = tempdir();
    // the preset (reach, infinite horizon: inside only), and reach and avoid mode with a
    // finite horizon (both verdicts, the control hinted or bounded)
    let mut cases = vec![("dub-inf", shrunk("dubins3d", [9, 9, 10]))];
    for mode in ["reach", "avoid"] {
        let mut doc = shrunk("dubins3d", [9, 9, 10]);
        doc["mode"] = json!(mode);
        doc["horizon"] = json!({"finite": "1.5"});
        doc["lambda"] = json!("0");
        // avoid: a radius that holds whole cells (every control is then in the target)
        let radius = if mode == "avoid" { "1" } else { "0.5" };
        doc["cost"] = json!({"kind": "reach", "radius": radius, "coords": [0, 1]});
        cases.push((
            if mode == "reach" {
                "dub-reach"
            } else {
                "dub-avoid"
            },
            doc,
        ));
    }
    for (name, doc) in cases {
        let (i, o, _) = check_by_simulation(dir.path(), name, &doc);
        assert!(i > 0, "{name}: no inside cell");
        if name != "dub-inf" {
            assert!(o > 0, "{name}: no outside cell");
        }
    }
}
