//! Soundness of `hjrl::verify::run` under arbitrary mutations of certificates that verify.
//!
//! Sixteen tiny base certificates (5x5 to 9x9 double integrators, a 1D linear system, integrator
//! chains of dimensions 3 to 8 on 2 or 3 nodes per axis, a Dubins car and an Air3D game with
//! a periodic heading, that game with the exact flow as its step, the double integrator on a
//! ring with the exact step; infinite
//! horizon with irrational gamma, finite horizon with lambda = 0 where everything is rational,
//! finite horizon with lambda > 0, the reach cost) are solved once by `hjrl::solve` and
//! written to a per-process temporary folder. Each input picks a base and applies 1 to 6
//! mutations: a grid value nudged or replaced (NaN, inf, any bits), a claim tightened,
//! loosened, removed or replaced, a problem parameter changed (lambda, dt, T, radius, alpha,
//! actions, axes, node counts, mode, coordinates, the system), the value path replaced
//! (`./`, `..`, absolute, symlinks in and out of the folder, a missing file, the policy file,
//! a folder), the grid re-encoded as float32, an unknown claim added, bytes of the JSON or of
//! the `.npy` flipped, the JSON truncated, bytes of the sign hint (`hjrl prove`'s, rehashed)
//! flipped. Then `hjrl::verify::run` is called.
//!
//! Properties:
//! - never a panic (a panic is a finding); the other claims (`zero_tolerance`,
//!   `max_sign_mismatches`, `lipschitz`, `hjb_residual`) are set too, true or false;
//! - bounded cost: a checked run takes at most 1 us per unit of its stated work plus 2 s
//!   (proofs-notes/budget.md);
//! - a mutated sign hint never proves a cell inside that the prover's search (`hjrl prove`
//!   on the same value) proves outside, or the reverse (the hint may only reject or weaken);
//! - mutations that must be refused are refused (when no JSON byte was flipped, which could
//!   undo them): a flipped `.npy` byte without a new sha256, a truncated JSON, an escaping or
//!   broken path give `Err`; an unknown claim is never verified;
//! - **soundness**: when the verdict is `verified`, the certificate's claims are checked
//!   independently of the checker. Linear systems on clamped grids without disturbances go
//!   through the exact-rational brute force below; the nonlinear systems, periodic axes and
//!   games (sin, cos and wraps are not rational) through `f64_oracle`, the operator in f64
//!   with a slack computed per problem taken off its residual (1e-9 (1 + max|V| + max|TV|)
//!   plus the feet's error times the interpolant's Lipschitz bound, summed over the steps;
//!   that module's docs), and gamma from the rational enclosure below. The certificate is re-read from its bytes with
//!   `serde_json::Value` and a decimal parser written here (no `hjrl::format` type), the
//!   value file with a `.npy` decoder written here, and the operator is recomputed by brute
//!   force in exact rational arithmetic (num-rational): exact foot points, clamping, cells and
//!   multilinear weights; sqrt and gamma = e^{-lambda dt} enclosed by rational bounds (integer
//!   square roots; an alternating Taylor series with argument reduction and squaring, rounded
//!   outward to 2^-128), w = (1 - gamma)/lambda from them; all values are rational intervals,
//!   points when everything is rational (lambda = 0 and a one-coordinate or square-norm
//!   target). The claims must then hold against these bounds: bellman_residual >= the proved
//!   lower bound on max_i |V_i - (TV)_i| (finite horizon: on max_i |V_i - (T^K V_0)_i|),
//!   contraction_modulus >= the lower bound on gamma (< 1 for an infinite horizon, >= 1 when
//!   lambda = 0), and every number the report says it proved (residual, gamma, the
//!   fixed-point distance B >= ||V - V*|| >= eps_lo / (1 + gamma_hi)) is above the
//!   corresponding lower bound; B is also >= eps_lo / (1 - gamma_lo), which the Banach
//!   formula eps_hi / (1 - gamma_hi) is when its inputs are right.
#![no_main]

use hjrl::format::limits::Limits;
use hjrl::format::npy;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::{Method, Problem};
use hjrl::format::report_v1::{CheckReport, Verdict};
use hjrl::format::sha256_hex;
use hjrl::solve::{self, write_cert, SolveOptions};
use hjrl::verify::{self, Options};
use libfuzzer_sys::arbitrary::{Result as AResult, Unstructured};
use libfuzzer_sys::fuzz_target;
use num_bigint::BigInt;
use num_rational::BigRational as Q;
use num_traits::{One, Signed, ToPrimitive, Zero};
use serde_json::{json, Value};

#[path = "f64_oracle/mod.rs"]
mod f64_oracle;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

// ------------------------------------------------------------------ bases

struct Base {
    cert: Value,
    values: Vec<f64>,
    shape: Vec<usize>,
    policy: Vec<u8>,
    /// the sign hint `hjrl prove` wrote (empty when the classification does not apply)
    sign_hint: Vec<u8>,
    /// the solver's f64 residual (0 for a finite horizon) and gamma: mutations aim near them
    residual: f64,
    gamma: f64,
}

struct World {
    bases: Vec<Base>,
    dir: PathBuf,
    outside: PathBuf,
}

fn di(nodes: u64, lo: &str, hi: &str) -> Value {
    json!({"axes": [{"lo": lo, "hi": hi, "nodes": nodes}, {"lo": lo, "hi": hi, "nodes": nodes}],
           "boundary": "clamp"})
}

fn base_problems() -> Vec<Value> {
    let s = "hjrl/problem/v1";
    let di_sys = json!({"kind": "double_integrator"});
    let box1 = json!({"lo": ["-1"], "hi": ["1"]});
    let mut v = vec![
        // 0: infinite horizon, irrational gamma, sqrt norm, h = 1/3
        json!({"schema": s, "system": di_sys, "controls": {"box": box1, "actions": [["-1"], ["1"]]},
               "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
               "mode": "reach", "lambda": "1", "dt": "0.05", "horizon": "infinite",
               "grid": di(7, "-1", "1")}),
        // 1: infinite horizon, avoid, one-coordinate target, three actions
        json!({"schema": s, "system": di_sys, "controls": {"box": box1, "actions": [["-1"], ["0"], ["1"]]},
               "cost": {"kind": "travel", "alpha": "2", "radius": "0.75", "coords": [0]},
               "mode": "avoid", "lambda": "0.5", "dt": "0.1", "horizon": "infinite",
               "grid": di(5, "-2", "2")}),
        // 2: finite horizon, lambda = 0, one-coordinate target: everything rational
        json!({"schema": s, "system": di_sys, "controls": {"box": box1, "actions": [["-1"], ["1"]]},
               "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0]},
               "mode": "reach", "lambda": "0", "dt": "0.05", "horizon": {"finite": "0.4"},
               "grid": di(9, "-1", "1")}),
        // 3: the reach cost recursion
        json!({"schema": s, "system": di_sys, "controls": {"box": box1, "actions": [["-1"], ["1"]]},
               "cost": {"kind": "reach", "radius": "0.5", "coords": [0, 1]},
               "mode": "reach", "lambda": "0", "dt": "0.05", "horizon": {"finite": "0.25"},
               "grid": di(6, "-1.25", "1.25")}),
        // 4: 1D linear system x' = -x + u
        json!({"schema": s, "system": {"kind": "linear", "a": [["-1"]], "b": [["1"]]},
               "controls": {"box": box1, "actions": [["-1"], ["0.5"], ["1"]]},
               "cost": {"kind": "travel", "alpha": "1", "radius": "0.3", "coords": [0]},
               "mode": "reach", "lambda": "2", "dt": "0.1", "horizon": "infinite",
               "grid": {"axes": [{"lo": "-2", "hi": "1.5", "nodes": 8}], "boundary": "clamp"}}),
        // 6..=11: dimensions 3 to 8, integrator chains on 2 or 3 nodes per axis
        // (appended below)
        // 5: finite horizon with lambda > 0 (irrational gamma in every step)
        json!({"schema": s, "system": di_sys, "controls": {"box": box1, "actions": [["-1"], ["1"]]},
               "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
               "mode": "reach", "lambda": "1", "dt": "0.1", "horizon": {"finite": "0.5"},
               "grid": di(5, "-1", "1")}),
    ];
    v.extend((3..=8).map(|n: usize| chain(n, if n <= 5 { 3 } else { 2 })));
    // 12: a Dubins car, heading periodic on [-pi, pi), infinite horizon
    let heading = json!({"lo": "-3.14159265358979323846", "hi": "3.14159265358979323846",
                         "nodes": 6, "boundary": "periodic"});
    v.push(
        json!({"schema": s, "system": {"kind": "dubins3d", "speed": "1"},
        "controls": {"box": box1, "actions": [["-1"], ["0"], ["1"]]},
        "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
        "mode": "reach", "lambda": "1", "dt": "0.1", "horizon": "infinite",
        "grid": {"axes": [{"lo": "-1", "hi": "1", "nodes": 6}, {"lo": "-1", "hi": "1", "nodes": 5},
                          heading]}}),
    );
    // 13: Air3D, a game, the reach cost over a finite horizon
    v.push(json!({"schema": s, "system": {"kind": "air3d", "evader_speed": "1", "pursuer_speed": "1"},
        "controls": {"box": box1, "actions": [["-1"], ["1"]]},
        "disturbances": {"box": box1, "actions": [["-1"], ["1"]]},
        "cost": {"kind": "reach", "radius": "0.5", "coords": [0, 1]},
        "mode": "avoid", "lambda": "0", "dt": "0.05", "horizon": {"finite": "0.2"},
        "grid": {"axes": [{"lo": "-1", "hi": "2", "nodes": 6}, {"lo": "-1.5", "hi": "1.5", "nodes": 5},
                          {"lo": "0", "hi": "6.28318530717958647693", "nodes": 6, "boundary": "periodic"}]}}));
    // 14: the same game with the exact flow as its step
    let mut exact = v[13].clone();
    exact["discretization"] = json!({"step": "exact"});
    v.push(exact);
    // 15: the double integrator on a ring (position periodic), the exact step: linear but
    // not brute-forceable (a wrap), so through the f64 oracle's RK4
    let mut ring = v[0].clone();
    ring["grid"]["axes"][0]["boundary"] = json!("periodic");
    ring["discretization"] = json!({"step": "exact"});
    v.push(ring);
    v
}

/// Whether the exact-rational brute force applies: a linear system on clamped axes without
/// disturbances (it knows no sin, cos or wrap).
fn brute_forceable(problem: &Value) -> bool {
    let linear = matches!(
        problem["system"]["kind"].as_str(),
        Some("double_integrator" | "planar_double_integrator" | "chained_integrator" | "linear")
    );
    let periodic = |b: &Value| b.as_str() == Some("periodic");
    let any_periodic = periodic(&problem["grid"]["boundary"])
        || problem["grid"]["axes"]
            .as_array()
            .is_some_and(|a| a.iter().any(|ax| periodic(&ax["boundary"])));
    linear && !any_periodic && problem.get("disturbances").is_none()
}

/// An n-D integrator chain x_i' = x_{i+1}, u driving the last coordinate, the disc of radius
/// 0.5 in the first two coordinates as target, `nodes` per axis on [-1, 1]; infinite horizon
/// for odd n, a finite one for even n.
fn chain(n: usize, nodes: u64) -> Value {
    let a: Vec<Vec<&str>> = (0..n)
        .map(|i| (0..n).map(|j| if j == i + 1 { "1" } else { "0" }).collect())
        .collect();
    let b: Vec<Vec<&str>> = (0..n)
        .map(|i| vec![if i + 1 == n { "1" } else { "0" }])
        .collect();
    let axes: Vec<Value> = (0..n)
        .map(|_| json!({"lo": "-1", "hi": "1", "nodes": nodes}))
        .collect();
    let horizon = if n % 2 == 1 {
        json!("infinite")
    } else {
        json!({"finite": "0.2"})
    };
    json!({"schema": "hjrl/problem/v1", "system": {"kind": "linear", "a": a, "b": b},
           "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": [["-1"], ["1"]]},
           "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
           "mode": "reach", "lambda": "1", "dt": "0.1", "horizon": horizon,
           "grid": {"axes": axes, "boundary": "clamp"}})
}

fn limits() -> Limits {
    Limits {
        max_nodes: 1 << 12,
        max_bytes: 1 << 20,
        max_work: 2_000_000_000,
    }
}

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build_global();
        let tmp = std::env::temp_dir();
        let dir = tmp.join(format!("hjrl-fuzz-soundness-{}", std::process::id()));
        let outside = tmp.join(format!(
            "hjrl-fuzz-soundness-{}-outside",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::fs::create_dir_all(&outside).expect("temp dir");
        let mut bases = Vec::new();
        for p in base_problems() {
            let problem: Problem = serde_json::from_value(p).expect("base problem parses");
            let model = ProblemModel::from_format(&problem, &limits()).expect("base problem valid");
            let opts = SolveOptions {
                method: Method::PolicyIteration,
                tolerance: 1e-13,
                max_iterations: 100_000,
                f32_output: false,
            };
            let sol = solve::solve(&model, &opts, &|_, _| {}).expect("base solves");
            let cert_path = dir.join("base.cert.json");
            write_cert::write_certificate(&cert_path, &problem, &sol, &Default::default())
                .expect("base written");
            let proved = hjrl::prove::prove(
                &cert_path,
                &hjrl::prove::ProveOptions {
                    sign_depth: Some(0),
                    ..Default::default()
                },
                &limits(),
            )
            .expect("base proved");
            let sign_hint = proved
                .sign
                .map(|p| std::fs::read(p).expect("hint"))
                .unwrap_or_default();
            // only the claims checked here (the solver may add others, e.g. for `sign`)
            let mut cert: Value =
                serde_json::from_slice(&std::fs::read(&cert_path).expect("read")).expect("json");
            cert["claims"]
                .as_object_mut()
                .expect("claims")
                .retain(|k, _| k == "contraction_modulus" || k == "bellman_residual");
            write(&cert_path, &serde_json::to_vec_pretty(&cert).expect("json"));
            let r = verify::run(&cert_path, &options()).expect("base checks");
            assert_eq!(r.verdict(), Verdict::Verified, "a base must verify: {r:?}");
            let policy = std::fs::read(dir.join("base.policy.npy")).expect("policy");
            self_test(&dir, &cert, &sol.values, &sol.shape);
            bases.push(Base {
                cert,
                values: sol.values.clone(),
                shape: sol.shape.clone(),
                policy,
                sign_hint,
                residual: sol.residual.unwrap_or(0.0),
                gamma: sol.gamma,
            });
        }
        World {
            bases,
            dir,
            outside,
        }
    })
}

/// The brute force is not vacuous: it accepts the base and refutes the base with one value
/// moved by 1e-3 (a residual or distance far above the claimed ~1e-12).
fn self_test(dir: &Path, cert: &Value, values: &[f64], shape: &[usize]) {
    if !brute_forceable(&cert["problem"]) && f64_oracle::read(&cert["problem"]).is_err() {
        return;
    }
    let mut c = cert.clone();
    let npy = npy::encode_f64(shape, values);
    write(&dir.join("self.npy"), &npy);
    c["value"]["path"] = json!("self.npy");
    let text = serde_json::to_vec(&c).expect("json");
    if let Err(e) = brute_force(&text, dir, &[]) {
        panic!("the brute force refutes a base: {e}");
    }
    let mut moved = values.to_vec();
    moved[values.len() / 2] += 1e-3;
    write(&dir.join("self.npy"), &npy::encode_f64(shape, &moved));
    assert!(
        brute_force(&text, dir, &[]).is_err(),
        "the brute force accepts a moved value"
    );
}

fn options() -> Options {
    Options {
        limits: limits(),
        ..Default::default()
    }
}

// ------------------------------------------------------------------ mutations

/// What the mutations did, for the properties that follow from them alone.
#[derive(Default, Debug)]
struct Done {
    /// a `.npy` byte flipped and the sha256 not updated
    hash_broken: bool,
    /// the JSON text flipped or truncated after serialization (facts above may be void)
    json_bytes: bool,
    truncated: bool,
    /// the value path replaced by one that must be refused
    bad_path: bool,
    unknown_claim: bool,
    /// byte flips of the sign hint (with a new sha256)
    hint_flips: Vec<(usize, u8)>,
    log: Vec<String>,
}

fn small_dec(u: &mut Unstructured<'_>, positive: bool) -> AResult<String> {
    let m: i64 = if positive {
        u.int_in_range(1..=400)?
    } else {
        u.int_in_range(-400..=400)?
    };
    let e: u32 = u.int_in_range(0..=3)?;
    Ok(if m == 0 {
        "0".into()
    } else {
        format!("{m}e-{e}")
    })
}

/// A decimal near `x` (x (1 + k 2^-50), k in -128..=127), as the shortest round-trip text.
fn near(u: &mut Unstructured<'_>, x: f64) -> AResult<String> {
    let k: i8 = u.arbitrary()?;
    let y = x * (1.0 + f64::from(k) * 2f64.powi(-50));
    Ok(if y == 0.0 || !y.is_finite() {
        "0".into()
    } else {
        format!("{y:e}")
    })
}

fn set_claim(cert: &mut Value, key: &str, v: Option<String>) {
    let claims = cert["claims"].as_object_mut().expect("claims object");
    match v {
        Some(s) => {
            claims.insert(key.into(), Value::String(s));
        }
        None => {
            claims.remove(key);
        }
    }
}

fn claim_f64(cert: &Value, key: &str) -> f64 {
    cert["claims"][key]
        .as_str()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0)
}

#[allow(clippy::too_many_arguments)]
fn mutate(
    u: &mut Unstructured<'_>,
    b: &Base,
    cert: &mut Value,
    values: &mut [f64],
    f32_out: &mut bool,
    path_variant: &mut usize,
    done: &mut Done,
) -> AResult<()> {
    let op: u8 = u.int_in_range(0..=13)?;
    match op {
        0 => {
            // nudge one value by k 2^-e
            let i = u.choose_index(values.len())?;
            let e: i32 = u.int_in_range(0..=64)?;
            let k: i8 = u.arbitrary()?;
            values[i] += f64::from(k) * 2f64.powi(-e);
            done.log.push(format!("value[{i}] += {k} 2^-{e}"));
        }
        1 => {
            let i = u.choose_index(values.len())?;
            let bits: u64 = u.arbitrary()?;
            values[i] = f64::from_bits(bits);
            done.log.push(format!("value[{i}] = {:e}", values[i]));
        }
        2 => {
            let which: u8 = u.int_in_range(0..=5)?;
            let cur = claim_f64(cert, "bellman_residual");
            let v = match which {
                0 => Some(near(u, b.residual.max(1e-300))?),
                1 => Some(near(u, cur)?),
                2 => {
                    let m: u8 = u.arbitrary()?;
                    Some(format!("{:e}", cur * f64::from(m) / 64.0))
                }
                3 => Some("0".into()),
                4 => None,
                _ => Some(small_dec(u, true)?),
            };
            done.log.push(format!("bellman_residual = {v:?}"));
            set_claim(cert, "bellman_residual", v);
        }
        3 => {
            let which: u8 = u.int_in_range(0..=4)?;
            let v = match which {
                0 => Some(near(u, b.gamma)?),
                1 => Some("1".into()),
                2 => None,
                3 => Some(format!("{:e}", b.gamma.next_down())),
                _ => Some(small_dec(u, true)?),
            };
            done.log.push(format!("contraction_modulus = {v:?}"));
            set_claim(cert, "contraction_modulus", v);
        }
        4 => {
            let p = &mut cert["problem"];
            let which: u8 = u.int_in_range(0..=11)?;
            match which {
                0 => p["lambda"] = Value::String(small_dec(u, false)?),
                1 => {
                    // dt >= 0.01 keeps K = T/dt small
                    let m: i64 = u.int_in_range(1..=50)?;
                    p["dt"] = Value::String(format!("{m}e-2"));
                }
                2 => {
                    let k: i64 = u.int_in_range(1..=40)?;
                    let dt: f64 = p["dt"]
                        .as_str()
                        .and_then(|s| s.parse().ok())
                        .unwrap_or(0.05);
                    p["horizon"] = if u.arbitrary::<bool>()? {
                        json!({ "finite": format!("{:e}", dt * k as f64) })
                    } else {
                        json!("infinite")
                    };
                }
                3 => p["cost"]["radius"] = Value::String(small_dec(u, false)?),
                4 => p["cost"]["alpha"] = Value::String(small_dec(u, false)?),
                5 => {
                    let acts = p["controls"]["actions"].as_array_mut().expect("actions");
                    let i = u.choose_index(acts.len())?;
                    acts[i] = json!([small_dec(u, false)?]);
                }
                6 => {
                    let axes = p["grid"]["axes"].as_array_mut().expect("axes");
                    let k = u.choose_index(axes.len())?;
                    let end = if u.arbitrary::<bool>()? { "lo" } else { "hi" };
                    axes[k][end] = Value::String(small_dec(u, false)?);
                }
                7 => {
                    let axes = p["grid"]["axes"].as_array_mut().expect("axes");
                    let k = u.choose_index(axes.len())?;
                    axes[k]["nodes"] = json!(u.int_in_range(0u64..=12)?);
                }
                8 => {
                    let m = if p["mode"] == "reach" {
                        "avoid"
                    } else {
                        "reach"
                    };
                    p["mode"] = json!(m);
                }
                9 => {
                    let c: u8 = u.int_in_range(0..=3)?;
                    p["cost"]["coords"] = match c {
                        0 => json!([0]),
                        1 => json!([1]),
                        2 => json!([1, 0]),
                        _ => json!([0, 0]),
                    };
                }
                10 => {
                    // the system replaced by an explicit linear one of the grid's dimension
                    let n = p["grid"]["axes"].as_array().map_or(1, |a| a.len());
                    let mut a = vec![vec![String::new(); n]; n];
                    for row in a.iter_mut() {
                        for x in row.iter_mut() {
                            *x = small_dec(u, false)?;
                        }
                    }
                    let mut bm = vec![vec![String::new(); 1]; n];
                    for row in bm.iter_mut() {
                        row[0] = small_dec(u, false)?;
                    }
                    p["system"] = json!({"kind": "linear", "a": a, "b": bm});
                }
                _ => {
                    let kinds = [
                        "double_integrator",
                        "planar_double_integrator",
                        "chained_integrator",
                    ];
                    p["system"] = json!({"kind": kinds[u.choose_index(3)?]});
                }
            }
            done.log.push(format!("problem mutation {which}"));
        }
        5 => {
            *path_variant = u.int_in_range(0..=10)?;
            done.log.push(format!("path variant {path_variant}"));
        }
        6 => {
            *f32_out = true;
            done.log.push("float32".into());
        }
        7 => {
            let name = [
                "sign_of_v",
                "fixed_point_distance",
                "bellman_residual_",
                "x",
            ][u.choose_index(4)?];
            cert["claims"][name] = json!("0.5");
            done.unknown_claim = true;
            done.log.push(format!("unknown claim {name}"));
        }
        8 => {
            // statistics and hints never matter
            if u.arbitrary::<bool>()? {
                cert.as_object_mut().expect("object").remove("hints");
            } else {
                cert["solver"] = json!({"residual": "0", "converged": true});
            }
            done.log.push("solver/hints".into());
        }
        12 => {
            // the other claims, true or false: never a panic, never more than the budget
            let name = [
                "zero_tolerance",
                "max_sign_mismatches",
                "lipschitz",
                "hjb_residual",
            ][u.choose_index(4)?];
            let v = match name {
                "max_sign_mismatches" => json!(u.int_in_range(0..=3u64)?),
                _ if u.arbitrary::<bool>()? => json!("-1"),
                _ => json!(small_dec(u, true)?),
            };
            done.log.push(format!("{name} = {v}"));
            cert["claims"][name] = v;
        }
        13 => {
            // the sign hint: bytes flipped (rehashed), with a sign claim that counts every
            // mismatch, so the run classifies every cell
            for _ in 0..u.int_in_range(1..=4)? {
                let pos: usize = u.arbitrary()?;
                let x: u8 = u.int_in_range(1..=255)?;
                done.hint_flips.push((pos, x));
            }
            cert["claims"]["max_sign_mismatches"] = json!(1_000_000u64);
            done.log
                .push(format!("sign hint flips {:?}", done.hint_flips));
        }
        // 9..=11: byte-level mutations are applied after serialization (see `bytes_ops`)
        _ => {}
    }
    Ok(())
}

/// Byte-level mutations of the written files: (json flips, json truncation, npy payload
/// flips with a new sha256, npy flips without one).
struct ByteOps {
    json_flips: Vec<(usize, u8)>,
    truncate: Option<usize>,
    npy_payload_flips: Vec<(usize, u8)>,
    npy_raw_flips: Vec<(usize, u8)>,
}

fn byte_ops(u: &mut Unstructured<'_>) -> AResult<ByteOps> {
    let mut ops = ByteOps {
        json_flips: Vec::new(),
        truncate: None,
        npy_payload_flips: Vec::new(),
        npy_raw_flips: Vec::new(),
    };
    let count: u8 = u.int_in_range(0..=3)?;
    for _ in 0..count {
        let kind: u8 = u.int_in_range(0..=7)?;
        let pos: u32 = u.arbitrary()?;
        let x: u8 = u.int_in_range(1..=255)?;
        match kind {
            0 => ops.json_flips.push((pos as usize, x)),
            1 => ops.truncate = Some(pos as usize),
            2 | 3 => ops.npy_payload_flips.push((pos as usize, x)),
            4 => ops.npy_raw_flips.push((pos as usize, x)),
            _ => {}
        }
    }
    Ok(ops)
}

// ------------------------------------------------------------------ the run

fn npy_bytes(shape: &[usize], values: &[f64], f32_out: bool) -> Vec<u8> {
    if f32_out {
        let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        npy::encode_f32(shape, &v)
    } else {
        npy::encode_f64(shape, values)
    }
}

fn write(p: &Path, bytes: &[u8]) {
    std::fs::write(p, bytes).expect("write temp file");
}

fuzz_target!(|data: &[u8]| {
    let w = world();
    let mut u = Unstructured::new(data);
    let Ok(bi) = u.choose_index(w.bases.len()) else {
        return;
    };
    let b = &w.bases[bi];
    let mut cert = b.cert.clone();
    let mut values = b.values.clone();
    let mut f32_out = false;
    let mut path_variant = 0usize;
    let mut done = Done::default();
    let n_ops: u8 = u.int_in_range(1..=6).unwrap_or(1);
    for _ in 0..n_ops {
        if mutate(
            &mut u,
            b,
            &mut cert,
            &mut values,
            &mut f32_out,
            &mut path_variant,
            &mut done,
        )
        .is_err()
        {
            break;
        }
    }
    let bops = byte_ops(&mut u).unwrap_or(ByteOps {
        json_flips: Vec::new(),
        truncate: None,
        npy_payload_flips: Vec::new(),
        npy_raw_flips: Vec::new(),
    });

    // the value file
    let mut npy = npy_bytes(&b.shape, &values, f32_out);
    let header_end = 10 + usize::from(u16::from_le_bytes([npy[8], npy[9]]));
    let payload = npy.len() - header_end;
    for &(pos, x) in &bops.npy_payload_flips {
        if payload > 0 {
            npy[header_end + pos % payload] ^= x;
        }
    }
    cert["value"]["sha256"] = json!(sha256_hex(&npy));
    let mut on_disk = npy.clone();
    for &(pos, x) in &bops.npy_raw_flips {
        let n = on_disk.len();
        on_disk[pos % n] ^= x;
    }
    // (two flips of the same byte by the same mask cancel)
    done.hash_broken = on_disk != npy;
    let dir = &w.dir;
    write(&dir.join("c.npy"), &on_disk);
    write(&dir.join("c.policy.npy"), &b.policy);
    let mut hint = b.sign_hint.clone();
    for &(pos, x) in &done.hint_flips {
        if !hint.is_empty() {
            let n = hint.len();
            hint[pos % n] ^= x;
        }
    }
    write(&dir.join("c.sign.hint"), &hint);
    if let Some(h) = cert.get_mut("hints") {
        h["policy"]["path"] = json!("c.policy.npy");
        if h.get("sign").is_some() {
            h["sign"] = json!({"path": "c.sign.hint", "sha256": sha256_hex(&hint)});
        }
    }
    let value_path = match path_variant {
        0 => "c.npy".to_string(),
        1 => "./c.npy".to_string(),
        2 => format!(
            "../{}/c.npy",
            dir.file_name().expect("name").to_string_lossy()
        ),
        3 => dir.join("c.npy").display().to_string(),
        4 => {
            write(&w.outside.join("c.npy"), &on_disk);
            let link = dir.join("link_out.npy");
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink(w.outside.join("c.npy"), &link).expect("symlink");
            "link_out.npy".to_string()
        }
        5 => {
            let link = dir.join("link_in.npy");
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink("c.npy", &link).expect("symlink");
            "link_in.npy".to_string()
        }
        6 => "sub/../c.npy".to_string(),
        7 => String::new(),
        8 => "missing.npy".to_string(),
        9 => "c.policy.npy".to_string(),
        _ => ".".to_string(),
    };
    done.bad_path = !matches!(path_variant, 0 | 1 | 5);
    cert["value"]["path"] = json!(value_path);

    // the certificate
    let mut text = serde_json::to_vec_pretty(&cert).expect("serializes");
    for &(pos, x) in &bops.json_flips {
        let n = text.len();
        text[pos % n] ^= x;
        done.json_bytes = true;
    }
    let flipped = done.json_bytes;
    if let Some(t) = bops.truncate {
        let n = text.len();
        text.truncate(t % n);
        done.json_bytes = true;
        done.truncated = true;
    }
    let cert_path = dir.join("c.cert.json");
    write(&cert_path, &text);

    let started = std::time::Instant::now();
    let result = verify::run(&cert_path, &options());
    if !done.hint_flips.is_empty() && !done.json_bytes {
        hint_agrees_with_search(&cert_path, &text, &result, &done);
    }
    // bounded cost: within 1 us per unit of the stated work, plus 2 s (budget.md)
    if let Ok(r) = &result {
        let work: u64 = r
            .checks
            .iter()
            .find(|c| c.name == "budget")
            .and_then(|c| c.proved.as_deref())
            .and_then(|p| p.split(' ').next())
            .and_then(|w| w.parse().ok())
            .expect("every checked run has a budget row");
        let secs = started.elapsed().as_secs_f64();
        assert!(
            secs <= work as f64 * 1e-6 + 2.0,
            "{secs} s for a stated work of {work}: {:?}",
            done.log
        );
    }

    // mutations that must be refused (a truncated certificate is never read, unless flips
    // made a prefix of it a complete document)
    if done.truncated && !flipped {
        assert!(
            result.is_err(),
            "a truncated certificate was read: {:?}",
            done.log
        );
    }
    if !done.json_bytes {
        if done.hash_broken && !done.bad_path {
            assert!(
                result.is_err(),
                "a flipped .npy byte was not noticed: {:?}",
                done.log
            );
        }
        if done.bad_path {
            assert!(
                result.is_err(),
                "value path {value_path:?} was not refused: {:?}",
                done.log
            );
        }
        if done.unknown_claim {
            if let Ok(r) = &result {
                assert_ne!(
                    r.verdict(),
                    Verdict::Verified,
                    "an unknown claim was accepted"
                );
            }
        }
    }
    let Ok(report) = result else { return };
    if report.verdict() != Verdict::Verified {
        return;
    }
    if let Err(why) = brute_force(&text, dir, &report.checks) {
        panic!(
            "verified, but the independent check says: {why}\nmutations: {:?}",
            done.log
        );
    }
});

/// A mutated sign hint never proves a cell the prover's search (`hjrl prove` on the same
/// value) proves the opposite of:
/// the true tube is one set, so an inside / outside disagreement would expose an unsound
/// proof path. (Both runs classify every cell of the same value.)
fn hint_agrees_with_search(
    cert_path: &Path,
    text: &[u8],
    hinted: &Result<verify::Report, hjrl::format::error::InputError>,
    done: &Done,
) {
    let Ok(hinted) = hinted else { return };
    let Some((_, with_hint)) = &hinted.cells else {
        return;
    };
    let Ok(mut cert) = serde_json::from_slice::<Value>(text) else {
        return;
    };
    if let Some(h) = cert.get_mut("hints").and_then(|h| h.as_object_mut()) {
        h.remove("sign");
    }
    let plain = cert_path.with_file_name("c.nohint.cert.json");
    write(&plain, &serde_json::to_vec_pretty(&cert).expect("json"));
    // the prover's own search of the same value (the checker never searches)
    if hjrl::prove::prove(&plain, &Default::default(), &limits()).is_err() {
        return;
    }
    let mut opts = options();
    opts.classify_all = true;
    let Ok(searched) = verify::run(&plain, &opts) else {
        return;
    };
    let Some((_, by_search)) = &searched.cells else {
        return;
    };
    for (i, (&a, &b)) in with_hint.iter().zip(by_search).enumerate() {
        assert!(
            !matches!((a, b), (1, 2) | (2, 1)),
            "cell {i}: the mutated hint proves class {a}, the search class {b}: {:?}",
            done.log
        );
    }
}

// ------------------------------------------------------------------ independent reading

/// An exact decimal: `-? digits (. digits)? ((e|E) (+|-)? digits)?`.
fn parse_dec(s: &str) -> Result<Q, String> {
    let bad = || format!("`{s}` is not a decimal");
    let (neg, rest) = match s.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, s),
    };
    let (mant, exp) = match rest.find(['e', 'E']) {
        Some(i) => (&rest[..i], Some(&rest[i + 1..])),
        None => (rest, None),
    };
    let exp: i64 = match exp {
        None => 0,
        Some(e) => {
            let d = e.strip_prefix(['+', '-']).unwrap_or(e);
            if d.is_empty() || d.len() > 6 || !d.bytes().all(|c| c.is_ascii_digit()) {
                return Err(bad());
            }
            let v: i64 = d.parse().map_err(|_| bad())?;
            if e.starts_with('-') {
                -v
            } else {
                v
            }
        }
    };
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let digits_ok = |t: &str| !t.is_empty() && t.bytes().all(|c| c.is_ascii_digit());
    if !digits_ok(int) || (mant.contains('.') && !digits_ok(frac)) {
        return Err(bad());
    }
    if exp.abs() > 400 {
        return Err(format!("`{s}`: exponent too large"));
    }
    let m: BigInt = format!("{int}{frac}").parse().map_err(|_| bad())?;
    let m = if neg { -m } else { m };
    let scale = exp - frac.len() as i64;
    let ten = BigInt::from(10);
    Ok(if scale >= 0 {
        Q::from_integer(m * num_traits::pow(ten, scale as usize))
    } else {
        Q::new(m, num_traits::pow(ten, (-scale) as usize))
    })
}

fn dec_at(v: &Value, what: &str) -> Result<Q, String> {
    parse_dec(
        v.as_str()
            .ok_or_else(|| format!("{what}: not a string: {v}"))?,
    )
    .map_err(|e| format!("{what}: {e}"))
}

fn matrix(v: &Value, what: &str) -> Result<Vec<Vec<Q>>, String> {
    v.as_array()
        .ok_or_else(|| format!("{what}: not an array"))?
        .iter()
        .map(|r| {
            r.as_array()
                .ok_or_else(|| format!("{what}: row not an array"))?
                .iter()
                .map(|x| dec_at(x, what))
                .collect()
        })
        .collect()
}

fn pattern(
    n: usize,
    m: usize,
    a1: &[(usize, usize)],
    b1: &[(usize, usize)],
) -> (Vec<Vec<Q>>, Vec<Vec<Q>>) {
    let mut a = vec![vec![Q::zero(); n]; n];
    let mut b = vec![vec![Q::zero(); m]; n];
    for &(i, j) in a1 {
        a[i][j] = Q::one();
    }
    for &(i, j) in b1 {
        b[i][j] = Q::one();
    }
    (a, b)
}

/// The problem as read here.
struct Exact {
    a: Vec<Vec<Q>>,
    b: Vec<Vec<Q>>,
    actions: Vec<Vec<Q>>,
    travel: bool,
    alpha: Q,
    radius: Q,
    coords: Vec<usize>,
    avoid: bool,
    lambda: Q,
    dt: Q,
    /// None: infinite horizon; Some(K)
    steps: Option<u64>,
    lo: Vec<Q>,
    hi: Vec<Q>,
    n: Vec<usize>,
}

fn read_problem(p: &Value) -> Result<Exact, String> {
    let (a, b) = match p["system"]["kind"].as_str() {
        Some("double_integrator") => pattern(2, 1, &[(0, 1)], &[(1, 0)]),
        Some("planar_double_integrator") => pattern(4, 2, &[(0, 2), (1, 3)], &[(2, 0), (3, 1)]),
        Some("chained_integrator") => {
            pattern(6, 2, &[(0, 2), (1, 3), (2, 4), (3, 5)], &[(4, 0), (5, 1)])
        }
        Some("linear") => (
            matrix(&p["system"]["a"], "system.a")?,
            matrix(&p["system"]["b"], "system.b")?,
        ),
        k => return Err(format!("system.kind {k:?}")),
    };
    let actions = matrix(&p["controls"]["actions"], "controls.actions")?;
    let travel = match p["cost"]["kind"].as_str() {
        Some("travel") => true,
        Some("reach") => false,
        k => return Err(format!("cost.kind {k:?}")),
    };
    let alpha = if travel {
        dec_at(&p["cost"]["alpha"], "cost.alpha")?
    } else {
        Q::one()
    };
    let radius = dec_at(&p["cost"]["radius"], "cost.radius")?;
    let coords = p["cost"]["coords"]
        .as_array()
        .ok_or("cost.coords")?
        .iter()
        .map(|c| c.as_u64().map(|c| c as usize).ok_or("cost.coords entry"))
        .collect::<Result<Vec<_>, _>>()?;
    let avoid = match p["mode"].as_str() {
        Some("avoid") => true,
        Some("reach") => false,
        m => return Err(format!("mode {m:?}")),
    };
    let lambda = dec_at(&p["lambda"], "lambda")?;
    let dt = dec_at(&p["dt"], "dt")?;
    let steps = match &p["horizon"] {
        Value::String(s) if s == "infinite" => None,
        h => {
            let t = dec_at(&h["finite"], "horizon.finite")?;
            let k = t / &dt;
            if !k.is_integer() {
                return Err("T/dt not an integer".into());
            }
            Some(k.to_integer().to_u64().ok_or("K")?)
        }
    };
    let axes = p["grid"]["axes"].as_array().ok_or("grid.axes")?;
    let (mut lo, mut hi, mut n) = (Vec::new(), Vec::new(), Vec::new());
    for ax in axes {
        lo.push(dec_at(&ax["lo"], "lo")?);
        hi.push(dec_at(&ax["hi"], "hi")?);
        n.push(ax["nodes"].as_u64().ok_or("nodes")? as usize);
    }
    Ok(Exact {
        a,
        b,
        actions,
        travel,
        alpha,
        radius,
        coords,
        avoid,
        lambda,
        dt,
        steps,
        lo,
        hi,
        n,
    })
}

/// A `.npy` reader written here: version 1.0, '<f8' or '<f4', C order; (shape, values).
fn read_npy(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>), String> {
    if bytes.len() < 10 || &bytes[..8] != b"\x93NUMPY\x01\x00" {
        return Err("npy: magic/version".into());
    }
    let hl = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = std::str::from_utf8(bytes.get(10..10 + hl).ok_or("npy: short")?)
        .map_err(|_| "npy: header text")?;
    let descr = if header.contains("'descr': '<f8'") {
        8
    } else if header.contains("'descr': '<f4'") {
        4
    } else {
        return Err(format!("npy: dtype in {header}"));
    };
    if !header.contains("'fortran_order': False") {
        return Err("npy: fortran order".into());
    }
    let s = header.find("'shape': (").ok_or("npy: shape")? + 10;
    let e = s + header[s..].find(')').ok_or("npy: shape end")?;
    let shape = header[s..e]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<usize>()
                .map_err(|_| "npy: shape entry".to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;
    let data = &bytes[10 + hl..];
    let count: usize = shape.iter().product();
    if data.len() != count * descr {
        return Err("npy: payload length".into());
    }
    let values = if descr == 8 {
        data.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    } else {
        data.chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes(c.try_into().expect("4 bytes"))))
            .collect()
    };
    Ok((shape, values))
}

// ------------------------------------------------------------------ rational intervals

const PREC: usize = 128;

fn pow2(k: usize) -> BigInt {
    BigInt::one() << k
}

fn floor_to(x: &Q) -> Q {
    Q::new(
        (x * Q::from_integer(pow2(PREC))).floor().to_integer(),
        pow2(PREC),
    )
}

fn ceil_to(x: &Q) -> Q {
    Q::new(
        (x * Q::from_integer(pow2(PREC))).ceil().to_integer(),
        pow2(PREC),
    )
}

/// A closed interval of rationals, lo <= hi.
#[derive(Clone, Debug)]
struct RI {
    lo: Q,
    hi: Q,
}

impl RI {
    fn point(x: Q) -> RI {
        RI {
            lo: x.clone(),
            hi: x,
        }
    }
    fn add(&self, o: &RI) -> RI {
        RI {
            lo: &self.lo + &o.lo,
            hi: &self.hi + &o.hi,
        }
    }
    fn mul(&self, o: &RI) -> RI {
        let p = [
            &self.lo * &o.lo,
            &self.lo * &o.hi,
            &self.hi * &o.lo,
            &self.hi * &o.hi,
        ];
        let lo = p.iter().min().expect("4").clone();
        let hi = p.iter().max().expect("4").clone();
        RI { lo, hi }
    }
    fn min(&self, o: &RI) -> RI {
        RI {
            lo: self.lo.clone().min(o.lo.clone()),
            hi: self.hi.clone().min(o.hi.clone()),
        }
    }
    fn max(&self, o: &RI) -> RI {
        RI {
            lo: self.lo.clone().max(o.lo.clone()),
            hi: self.hi.clone().max(o.hi.clone()),
        }
    }
    /// Outward rounding to multiples of 2^-PREC once the numbers get long.
    fn tame(self) -> RI {
        let long = |x: &Q| x.denom().bits() > 256 || x.numer().bits() > 512;
        if long(&self.lo) || long(&self.hi) {
            RI {
                lo: floor_to(&self.lo),
                hi: ceil_to(&self.hi),
            }
        } else {
            self
        }
    }
    /// Distance from a point to the interval.
    fn dist(&self, v: &Q) -> Q {
        if *v < self.lo {
            &self.lo - v
        } else if *v > self.hi {
            v - &self.hi
        } else {
            Q::zero()
        }
    }
}

/// [lo, hi] around sqrt(q), q >= 0, exact when q is the square of a rational.
fn sqrt_bounds(q: &Q) -> RI {
    let (a, b) = (q.numer().clone(), q.denom().clone());
    // sqrt(a/b) = sqrt(a b) / b
    let p = &a * &b;
    let k = PREC / 2;
    let scaled = &p << (2 * k);
    let s = scaled.sqrt();
    let den = &b << k;
    if &s * &s == scaled {
        RI::point(Q::new(s, den))
    } else {
        RI {
            lo: Q::new(s.clone(), den.clone()),
            hi: Q::new(s + 1, den),
        }
    }
}

/// [lo, hi] around e^{-x} for a rational x >= 0.
fn exp_neg(x: &Q) -> RI {
    if x.is_zero() {
        return RI::point(Q::one());
    }
    // argument reduction: y = x / 2^j <= 1/2
    let mut j = 0usize;
    let mut y = x.clone();
    let half = Q::new(1.into(), 2.into());
    while y > half {
        y /= Q::from_integer(2.into());
        j += 1;
    }
    // alternating series with decreasing terms: S_31 <= e^{-y} <= S_30
    let mut term = Q::one();
    let mut sum = Q::one();
    let mut s30 = Q::one();
    for k in 1..=31u32 {
        term = -term * &y / Q::from_integer(k.into());
        sum += &term;
        if k == 30 {
            s30 = sum.clone();
        }
    }
    let mut r = RI {
        lo: floor_to(&sum),
        hi: ceil_to(&s30),
    };
    for _ in 0..j {
        r = RI {
            lo: floor_to(&(&r.lo * &r.lo)),
            hi: ceil_to(&(&r.hi * &r.hi)),
        };
    }
    if r.lo.is_negative() {
        r.lo = Q::zero();
    }
    r
}

// ------------------------------------------------------------------ brute force

/// The corners (flat index, weight) of the multilinear interpolant at the clamped foot.
fn stencil(e: &Exact, strides: &[usize], x: &[Q], u: &[Q]) -> Vec<(usize, Q)> {
    let d = e.n.len();
    let mut c = vec![0usize; d];
    let mut t = vec![Q::zero(); d];
    for k in 0..d {
        let mut f = Q::zero();
        for (akj, xj) in e.a[k].iter().zip(x) {
            f += akj * xj;
        }
        for (bkl, ul) in e.b[k].iter().zip(u) {
            f += bkl * ul;
        }
        let mut y = &x[k] + &e.dt * f;
        if y < e.lo[k] {
            y = e.lo[k].clone();
        }
        if y > e.hi[k] {
            y = e.hi[k].clone();
        }
        let h = (&e.hi[k] - &e.lo[k]) / Q::from_integer(BigInt::from(e.n[k] - 1));
        let s = (y - &e.lo[k]) / h;
        let fl = s.floor().to_integer().to_usize().unwrap_or(0);
        c[k] = fl.min(e.n[k] - 2);
        t[k] = s - Q::from_integer(BigInt::from(c[k]));
    }
    let mut out = Vec::new();
    for mask in 0..(1usize << d) {
        let mut w = Q::one();
        let mut idx = 0usize;
        for k in 0..d {
            let bit = (mask >> (d - 1 - k)) & 1;
            w *= if bit == 1 {
                t[k].clone()
            } else {
                Q::one() - &t[k]
            };
            idx += (c[k] + bit) * strides[k];
        }
        if !w.is_zero() {
            out.push((idx, w));
        }
    }
    out
}

struct Op {
    /// per node, per action: the interpolation corners
    stencils: Vec<Vec<Vec<(usize, Q)>>>,
    /// per node: w h(x_i) (travel) or l(x_i) (reach)
    cost: Vec<RI>,
    gamma: RI,
    gamma_is_one: bool,
    travel: bool,
    avoid: bool,
}

fn build(e: &Exact) -> Result<Op, String> {
    let d = e.n.len();
    if d == 0 || d != e.a.len() {
        return Err("dimension".into());
    }
    let count: usize = e.n.iter().product();
    let mut strides = vec![1usize; d];
    for k in (0..d - 1).rev() {
        strides[k] = strides[k + 1] * e.n[k + 1];
    }
    let gamma = if e.lambda.is_zero() {
        RI::point(Q::one())
    } else {
        exp_neg(&(&e.lambda * &e.dt))
    };
    let w = if e.lambda.is_zero() {
        RI::point(e.dt.clone())
    } else {
        RI {
            lo: (Q::one() - &gamma.hi) / &e.lambda,
            hi: (Q::one() - &gamma.lo) / &e.lambda,
        }
    };
    let mut stencils = Vec::with_capacity(count);
    let mut cost = Vec::with_capacity(count);
    for flat in 0..count {
        let mut x = Vec::with_capacity(d);
        let mut rest = flat;
        for (k, &stride) in strides.iter().enumerate() {
            let i = rest / stride;
            rest %= stride;
            let h = (&e.hi[k] - &e.lo[k]) / Q::from_integer(BigInt::from(e.n[k] - 1));
            x.push(&e.lo[k] + h * Q::from_integer(BigInt::from(i)));
        }
        let mut sq = Q::zero();
        for &k in &e.coords {
            sq += &x[k] * &x[k];
        }
        let norm = sqrt_bounds(&sq);
        let dist = RI {
            lo: &norm.lo - &e.radius,
            hi: &norm.hi - &e.radius,
        };
        cost.push(if e.travel {
            let z = Q::zero();
            let hx = RI {
                lo: &e.alpha * dist.lo.clone().min(z.clone()),
                hi: &e.alpha * dist.hi.clone().min(z),
            };
            w.mul(&hx)
        } else {
            dist
        });
        stencils.push(
            e.actions
                .iter()
                .map(|u| stencil(e, &strides, &x, u))
                .collect(),
        );
    }
    Ok(Op {
        stencils,
        cost,
        gamma_is_one: e.lambda.is_zero(),
        gamma,
        travel: e.travel,
        avoid: e.avoid,
    })
}

fn apply(op: &Op, v: &[RI]) -> Vec<RI> {
    op.stencils
        .iter()
        .zip(&op.cost)
        .map(|(acts, cost)| {
            let mut best: Option<RI> = None;
            for st in acts {
                let mut lo = Q::zero();
                let mut hi = Q::zero();
                for (i, wt) in st {
                    lo += wt * &v[*i].lo;
                    hi += wt * &v[*i].hi;
                }
                let val = RI { lo, hi };
                best = Some(match best {
                    None => val,
                    Some(b) if op.avoid => b.max(&val),
                    Some(b) => b.min(&val),
                });
            }
            let cont = best.expect("at least one action");
            if op.travel && op.gamma_is_one {
                cost.add(&cont).tame()
            } else if op.travel {
                cost.add(&op.gamma.mul(&cont)).tame()
            } else {
                cost.min(&cont).tame()
            }
        })
        .collect()
}

fn check_ge(what: &str, have: &Q, need: &Q) -> Result<(), String> {
    if have >= need {
        Ok(())
    } else {
        Err(format!(
            "{what}: {} < the proved lower bound {} (~{:e} < ~{:e})",
            have,
            need,
            have.to_f64().unwrap_or(f64::NAN),
            need.to_f64().unwrap_or(f64::NAN)
        ))
    }
}

thread_local! {
    static CACHE: std::cell::RefCell<std::collections::HashMap<String, (Q, RI)>> =
        std::cell::RefCell::new(std::collections::HashMap::new());
}

/// (a lower bound on the residual or the finite-horizon distance, the gamma enclosure).
fn lower_bounds(e: &Exact, values: &[f64]) -> Result<(Q, RI), String> {
    let count: usize = e.n.iter().product();
    let op = build(e)?;
    let v: Vec<Q> = values
        .iter()
        .map(|&x| Q::from_float(x).ok_or("non-finite value"))
        .collect::<Result<_, _>>()?;
    let target: Vec<RI> = match e.steps {
        None => apply(&op, &v.iter().cloned().map(RI::point).collect::<Vec<_>>()),
        Some(k) => {
            let mut cur: Vec<RI> = if e.travel {
                vec![RI::point(Q::zero()); count]
            } else {
                op.cost.clone()
            };
            for _ in 0..k {
                cur = apply(&op, &cur);
            }
            cur
        }
    };
    let eps_lo = v
        .iter()
        .zip(&target)
        .map(|(x, t)| t.dist(x))
        .max()
        .unwrap_or_default();
    Ok((eps_lo, op.gamma))
}

/// What the claims are compared with: (a lower bound on the residual or the finite-horizon
/// distance, the gamma enclosure, K, lambda); `None` when neither oracle applies.
type Bounds = Option<(Q, RI, Option<u64>, Q)>;

/// The horizon fields the comparisons read.
struct Horizon {
    steps: Option<u64>,
    lambda: Q,
}

/// The exact-rational brute force where it applies (linear, clamped, no game), else the f64
/// oracle with its stated slack (`f64_oracle`: nonlinear systems, periodic axes, games).
fn lower_bound_of(problem: &Value, shape: &[usize], values: &[f64]) -> Result<Bounds, String> {
    // (problem, values) -> (eps_lo, gamma): most verified mutants share them
    let key = format!(
        "{}|{}",
        problem,
        values
            .iter()
            .map(|v| format!("{:x}", v.to_bits()))
            .collect::<Vec<_>>()
            .join(",")
    );
    if !brute_forceable(problem) {
        let Ok(p) = f64_oracle::read(problem) else {
            return Ok(None);
        };
        if shape != p.n.as_slice() {
            return Err(format!("shape {shape:?} vs grid {:?}", p.n));
        }
        let lambda = dec_at(&problem["lambda"], "lambda")?;
        let dt = dec_at(&problem["dt"], "dt")?;
        let gamma = exp_neg(&(&lambda * &dt));
        let cached = CACHE.with(|c| c.borrow().get(&key).map(|x| x.0.clone()));
        let eps_lo = match cached {
            Some(x) => x,
            None => {
                let Ok(x) = f64_oracle::residual_lower_bound(&p, values) else {
                    return Ok(None);
                };
                cache(key, (x.clone(), gamma.clone()));
                x
            }
        };
        return Ok(Some((eps_lo, gamma, p.steps, lambda)));
    }
    let e = read_problem(problem)?;
    if shape != e.n.as_slice() {
        return Err(format!("shape {shape:?} vs grid {:?}", e.n));
    }
    let count: usize = e.n.iter().product();
    if count > 4096 || e.steps.is_some_and(|k| k > 2000) {
        return Ok(None); // out of the brute-force budget (not reached by the mutations above)
    }
    let cached = CACHE.with(|c| c.borrow().get(&key).cloned());
    let (eps_lo, gamma) = match cached {
        Some(x) => x,
        None => {
            let x = lower_bounds(&e, values)?;
            cache(key, x.clone());
            x
        }
    };
    Ok(Some((eps_lo, gamma, e.steps, e.lambda)))
}

fn cache(key: String, x: (Q, RI)) {
    CACHE.with(|c| {
        let mut c = c.borrow_mut();
        if c.len() > 4096 {
            c.clear();
        }
        c.insert(key, x);
    });
}

fn brute_force(text: &[u8], dir: &Path, checks: &[CheckReport]) -> Result<(), String> {
    let cert: Value = serde_json::from_slice(text).map_err(|e| format!("JSON: {e}"))?;
    if cert["schema"] != "hjrl/cert/v1" || cert["problem"]["schema"] != "hjrl/problem/v1" {
        return Err("schema".into());
    }
    let path = cert["value"]["path"].as_str().ok_or("value.path")?;
    let bytes = std::fs::read(dir.join(path)).map_err(|e| format!("value file: {e}"))?;
    let (shape, values) = read_npy(&bytes)?;
    let Some((eps_lo, gamma, steps, lambda)) = lower_bound_of(&cert["problem"], &shape, &values)?
    else {
        return Ok(()); // out of both oracles' scope or budget (module docs)
    };
    let e = Horizon { steps, lambda };
    let op_gamma = gamma;
    let claims = &cert["claims"];
    let res = dec_at(&claims["bellman_residual"], "claims.bellman_residual")?;
    check_ge("claims.bellman_residual", &res, &eps_lo)?;
    let modulus = dec_at(&claims["contraction_modulus"], "claims.contraction_modulus")?;
    check_ge("claims.contraction_modulus", &modulus, &op_gamma.lo)?;
    if e.steps.is_none() && modulus >= Q::one() {
        return Err("an infinite-horizon modulus >= 1 was accepted".into());
    }
    if e.steps.is_some() && e.lambda.is_zero() && modulus < Q::one() {
        return Err("a modulus below 1 was accepted for lambda = 0".into());
    }
    // every proved number is an upper bound of what it bounds
    // (the rows whose `proved` is a count, `sign` and `budget`, are not re-derived here:
    // that would need the tube; tests/sign.rs checks the classifier against known answers)
    const NUMERIC: [&str; 4] = [
        "bellman_residual",
        "finite_horizon",
        "contraction",
        "fixed_point_distance",
    ];
    for c in checks.iter().filter(|c| NUMERIC.contains(&c.name.as_str())) {
        let Some(p) = &c.proved else { continue };
        let proved = parse_dec(p).map_err(|e| format!("report {}: {e}", c.name))?;
        match c.name.as_str() {
            "bellman_residual" | "finite_horizon" => {
                check_ge(&format!("report {} proved", c.name), &proved, &eps_lo)?
            }
            "contraction" => check_ge("report contraction proved", &proved, &op_gamma.lo)?,
            "fixed_point_distance" => {
                // the truth: ||V - V*|| >= ||V - TV|| / (1 + gamma)
                let lb = &eps_lo / (Q::one() + &op_gamma.hi);
                check_ge("report fixed_point_distance proved", &proved, &lb)?;
                // the Banach formula B = eps_hi / (1 - gamma_hi) with eps_hi >= eps and
                // gamma_hi >= gamma is >= eps_lo / (1 - gamma_lo)
                if op_gamma.lo < Q::one() {
                    let banach = &eps_lo / (Q::one() - &op_gamma.lo);
                    check_ge(
                        "report fixed_point_distance vs eps/(1 - gamma)",
                        &proved,
                        &banach,
                    )?
                }
            }
            _ => {}
        }
    }
    Ok(())
}
