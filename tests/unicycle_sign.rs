//! The `sign` proofs of the unicycle systems (Dubins car, Air3D) against simulation written
//! here (RK4 on the relative dynamics, independent of `src/solve` and of the checker): on
//! small grids in every role assignment (reach and avoid mode, with and without a game,
//! finite and infinite horizon), every cell the hint decides is sampled at its corners and
//! inside, the hinted player follows its witness and the other player an adversarial input
//! (bang-bang and random, switching between the scheme's steps); an inside cell must enter
//! the open target before its witness ends, an outside cell must stay out of it on [0, T].

use crate::util::*;
use hjrl::format::sign_hint::{self, COVERED, COVERED_OUTSIDE, INSIDE, OUTSIDE, UNDECIDED};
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
/// and the decided cells on the seam of a periodic heading (node n - 1 to node 0); sets
/// `covered` to the cells proved by feedback (token 4).
fn check_by_simulation(
    dir: &Path,
    name: &str,
    doc: &Value,
    covered_out: &mut usize,
) -> (usize, usize, usize) {
    simulate(dir, name, doc, covered_out, false)
}

/// [`check_by_simulation`], of the covered cells only when `only_covered`.
fn simulate(
    dir: &Path,
    name: &str,
    doc: &Value,
    covered_out: &mut usize,
    only_covered: bool,
) -> (usize, usize, usize) {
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
    let records = cell_records(&h);
    let mut rng = Rng(7);
    let (mut inside, mut outside) = (0, 0);
    let heading_periodic = axes[2].get("boundary").is_some_and(|b| b == "periodic");
    let mut seam_decided = 0usize;
    let sub = 20; // RK4 steps per scheme step
    let flat_of = |idx: [usize; 3]| (idx[0] * cells[1] + idx[1]) * cells[2] + idx[2];
    // the cells holding a state (within 1e-7 index units of it), the heading wrapped
    let cells_at = |x: [f64; 3]| -> Vec<usize> {
        let per_axis: Vec<Vec<usize>> = (0..3)
            .map(|k| {
                let t = (x[k] - geom[k].0) / geom[k].1;
                let mut v: Vec<usize> = [t - 1e-7, t + 1e-7]
                    .iter()
                    .filter_map(|&e| {
                        let j = e.floor() as i64;
                        let n = cells[k] as i64;
                        if k == 2 && heading_periodic {
                            Some(j.rem_euclid(n) as usize)
                        } else {
                            (0..n).contains(&j).then_some(j as usize)
                        }
                    })
                    .collect();
                v.dedup();
                v
            })
            .collect();
        let mut out = Vec::new();
        for &a in &per_axis[0] {
            for &b in &per_axis[1] {
                for &c in &per_axis[2] {
                    out.push(flat_of([a, b, c]));
                }
            }
        }
        out
    };
    let steps_k = horizon.map(|t| (t / dt).round() as usize);
    let covered = records
        .iter()
        .filter(|r| matches!(r.0, COVERED | COVERED_OUTSIDE))
        .count();
    for (flat, (tok, n, seq)) in records.iter().enumerate() {
        let tok = *tok;
        let is_covered = matches!(tok, COVERED | COVERED_OUTSIDE);
        let decided = is_covered || matches!(tok, INSIDE | OUTSIDE);
        if !decided || (only_covered && !is_covered) {
            continue;
        }
        let idx = [
            flat / (cells[1] * cells[2]),
            flat / cells[2] % cells[1],
            flat % cells[2],
        ];
        seam_decided += usize::from(idx[2] + 1 == cells[2] && heading_periodic);
        let is_inside = matches!(tok, INSIDE | COVERED);
        // who follows the witness: inside the reaching player (reach: u, avoid: d)
        let hinted_is_u = is_inside != avoid;
        if is_inside {
            inside += 1;
        } else {
            outside += 1;
            if tok == OUTSIDE {
                assert_eq!(Some(seq.len()), steps_k);
            }
        }
        // the kinds a covered leaf of this verdict may continue with
        let (link, next_ok): (u8, &[u8]) = if is_inside {
            (COVERED, &[INSIDE, COVERED])
        } else {
            (COVERED_OUTSIDE, &[OUTSIDE, COVERED_OUTSIDE])
        };
        // an inside cell's strategy: its witness, or a covered cell's prefix and then the
        // strategy of a decided cell holding the state (the feedback the proof rests on)
        let budget = n.unwrap_or(seq.len());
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
                let (mut current, mut k) = (flat, 0usize);
                let total = if is_inside { budget } else { steps_k.unwrap() };
                loop {
                    let (ctok, _, cseq) = &records[current];
                    for &hinted in cseq.iter() {
                        if !is_inside && k == total {
                            break;
                        }
                        for j in 0..4 {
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
                        k += 1;
                    }
                    if *ctok != link || (!is_inside && k == total) {
                        break;
                    }
                    let next = cells_at(x)
                        .into_iter()
                        .find(|&c| next_ok.contains(&records[c].0));
                    current = next.unwrap_or_else(|| panic!("{name}: cell {idx:?} covered (token {tok}), sample {x0:?} under adversary {kind} reaches {x:?} after {k} steps, in no cell of the same verdict"));
                }
                if !is_inside {
                    assert_eq!(k, total, "{name}: cell {idx:?}: the strategy ends before T");
                }
                assert!(
                    k <= total,
                    "{name}: cell {idx:?}: {k} steps, more than the {total} it claims"
                );
                if is_inside {
                    assert!(min_dist < r + 1e-7, "{name}: cell {idx:?} proved inside, sample {x0:?} under adversary {kind} stays at distance {min_dist}");
                } else {
                    assert!(min_dist >= r - 1e-7, "{name}: cell {idx:?} proved outside, sample {x0:?} under adversary {kind} comes to {min_dist}");
                }
            }
        }
    }
    eprintln!("{name}: {inside} inside ({covered} covered), {outside} outside");
    *covered_out = covered;
    (inside, outside, seam_decided)
}

/// Every level-0 cell's token, a covered cell's n, and its witness or prefix, one action
/// per step (the default unicycle depth is 0: no splits).
fn cell_records(h: &sign_hint::SignHint) -> Vec<(u8, Option<usize>, Vec<usize>)> {
    let mut w = 0usize;
    let out = h
        .tokens
        .iter()
        .map(|&tok| {
            assert!(tok != sign_hint::SPLIT, "the unicycle default depth is 0");
            if !matches!(tok, INSIDE | OUTSIDE | COVERED | COVERED_OUTSIDE) {
                return (tok, None, Vec::new());
            }
            let n = (tok == COVERED).then(|| {
                w += 1;
                h.words[w - 1] as usize
            });
            let len = h.words[w] as usize;
            let seq = h.words[w + 1..w + 1 + len]
                .iter()
                .flat_map(|&run| std::iter::repeat_n((run >> 16) as usize, (run & 0xffff) as usize))
                .collect();
            w += 1 + len;
            (tok, n, seq)
        })
        .collect();
    assert_eq!((h.tokens.len() as u64, w), (h.cells, h.words.len()));
    out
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

/// The Air3D grid of the covered-leaf tests (fine enough that the passes cover cells: 10
/// of them at depth 0).
const COVER_NODES: [u64; 3] = [27, 21, 25];

#[test]
fn air3d_sign_proofs_hold_under_sampled_inputs() {
    let dir = tempdir();
    // the preset (avoid: the evader is the control) and the reach-mode game
    for mode in ["avoid", "reach"] {
        let mut doc = shrunk("air3d", [14, 11, 13]);
        doc["mode"] = json!(mode);
        let (i, o, seam) = check_by_simulation(dir.path(), &format!("air-{mode}"), &doc, &mut 0);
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
        let (i, o, _) = check_by_simulation(dir.path(), name, &doc, &mut 0);
        assert!(i > 0, "{name}: no inside cell");
        if name != "dub-inf" {
            assert!(o > 0, "{name}: no outside cell");
        }
    }
}

/// The hint of per-cell records (depth 0), the inverse of [`cell_records`].
fn encode_records(h: &sign_hint::SignHint, records: &[(u8, Option<usize>, Vec<usize>)]) -> Vec<u8> {
    let mut m = sign_hint::SignHint {
        dim: h.dim,
        cells: h.cells,
        ..Default::default()
    };
    for (tok, n, seq) in records {
        m.tokens.push(*tok);
        if *tok == UNDECIDED {
            continue;
        }
        if let Some(n) = n {
            m.words.push(*n as u32);
        }
        let runs = hjrl::verify::sign::runs_of(seq).unwrap();
        m.words.push(runs.len() as u32);
        m.words.extend(runs);
    }
    sign_hint::encode(&m)
}

/// Covered leaves hold in simulation and are checked as given: a smaller n, a prefix of 0
/// steps, an n below the prefix or beyond the horizon, and the inside leaves they rest on
/// made undecided are each rejected; the untouched hint verifies.
#[test]
fn air3d_covered_leaves_are_checked_as_given() {
    let dir = tempdir();
    // the feedback strategies hold in simulation (the prefix, then the strategy of a cell
    // holding the state)
    let mut covered = 0;
    simulate(
        dir.path(),
        "air",
        &shrunk("air3d", COVER_NODES),
        &mut covered,
        true,
    );
    assert!(covered > 0, "no covered cell to test");
    let cert = dir.path().join("air.cert.json");
    let c = read_json(&cert);
    let hint = dir
        .path()
        .join(c["hints"]["sign"]["path"].as_str().unwrap());
    let good = std::fs::read(&hint).unwrap();
    let h = sign_hint::parse(&good).unwrap();
    let records = cell_records(&h);
    let covered = records
        .iter()
        .position(|r| r.0 == COVERED && r.1.unwrap() > r.2.len())
        .expect("a covered cell that relies on leaves of at least one step");
    let verify = |bytes: &[u8]| {
        std::fs::write(&hint, bytes).unwrap();
        let mut j = c.clone();
        j["hints"]["sign"]["sha256"] = json!(hjrl::format::sha256_hex(bytes));
        write_json(&cert, &j);
        let o = run(hjrl_verify().arg(&cert));
        (code(&o), text(&o))
    };
    let (ok, out) = verify(&good);
    assert_eq!(ok, 0, "{out}");
    let rejected = |name: &str, recs: &[(u8, Option<usize>, Vec<usize>)], why: &str| {
        let (code, out) = verify(&encode_records(&h, recs));
        assert_eq!(code, 1, "{name}: {out}");
        assert!(
            out.contains("hints.sign is rejected") && out.contains(why),
            "{name}: {out}"
        );
    };
    let (_, n, prefix) = records[covered].clone();
    let n = n.unwrap();
    let mut m = records.clone();
    m[covered].1 = Some(n - 1);
    rejected("n one less", &m, "covered proof does not hold");
    let mut m = records.clone();
    m[covered].1 = Some(prefix.len() - 1);
    rejected("n below the prefix", &m, "covered piece");
    let mut m = records.clone();
    m[covered].1 = Some(100_000);
    rejected("n beyond the horizon", &m, "covered piece");
    let mut m = records.clone();
    m[covered].2.clear();
    rejected("empty prefix", &m, "covered piece");
    // the open-loop inside cells undecided: nothing is left to cover with
    let m: Vec<_> = records
        .iter()
        .map(|r| {
            if r.0 == INSIDE {
                (UNDECIDED, None, Vec::new())
            } else {
                r.clone()
            }
        })
        .collect();
    rejected("no inside leaves", &m, "covered proof does not hold");
    let escape = records
        .iter()
        .position(|r| r.0 == COVERED_OUTSIDE)
        .expect("a covered outside cell");
    let mut m = records.clone();
    m[escape].2.clear();
    rejected("empty escape prefix", &m, "covered outside piece");
    let mut m = records.clone();
    m[escape].2 = vec![0; 100_000];
    rejected(
        "escape prefix beyond the horizon",
        &m,
        "witness of 100000 steps",
    );
    // the open-loop outside cells undecided: nothing is left to land in
    let m: Vec<_> = records
        .iter()
        .map(|r| {
            if r.0 == OUTSIDE {
                (UNDECIDED, None, Vec::new())
            } else {
                r.clone()
            }
        })
        .collect();
    rejected(
        "no outside leaves",
        &m,
        "covered outside proof does not hold",
    );
    assert_eq!(verify(&good).0, 0);
}

/// `hjrl prove --sign --progress` reports each stage of the search on stderr: the open
/// loop by twentieths of the cells (counts rising to every cell), then one line per cover
/// pass (the first covers pieces on this grid); the hint it writes verifies.
#[test]
fn prove_progress_reports_the_open_loop_and_each_cover_pass() {
    let dir = tempdir();
    let problem = dir.path().join("air.json");
    write_json(&problem, &shrunk("air3d", COVER_NODES));
    // the coarse grid's value is not negative on every cell proved inside
    let cert = solve(
        &problem,
        dir.path(),
        "air",
        &["--max-sign-mismatches", "1000000"],
    );
    let o = run(hjrl()
        .arg("prove")
        .arg(&cert)
        .args(["--sign", "--progress"]));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    let cells: u64 = COVER_NODES[0..2].iter().map(|n| n - 1).product::<u64>() * COVER_NODES[2];
    let open: Vec<(u64, u64)> = err
        .lines()
        .filter_map(|l| l.strip_prefix("sign open loop: "))
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (w[0].parse().unwrap(), w[2].parse().unwrap())
        })
        .collect();
    assert!(open.len() >= 20, "{err}");
    assert!(open.windows(2).all(|p| p[0].0 < p[1].0), "{err}");
    assert_eq!(*open.last().unwrap(), (cells, cells), "{err}");
    let passes: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("sign cover pass "))
        .collect();
    assert!(!passes.is_empty(), "{err}");
    let covered = |l: &str| -> u64 {
        let w: Vec<&str> = l.split(", ").collect();
        w[w.len() - 2].trim_end_matches(" covered").parse().unwrap()
    };
    assert!(covered(passes[0]) > 0, "{err}");
    // the search stops at the first pass that covers nothing more
    assert_eq!(covered(passes[passes.len() - 1]), 0, "{err}");
    let v = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&v), 0, "{}", text(&v));
}
