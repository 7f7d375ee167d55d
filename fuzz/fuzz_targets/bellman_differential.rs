//! The solver's f64 operator against the checker's interval enclosure, on arbitrary small
//! problems: 1-2D linear systems with small decimal parameters, 2..=8 nodes per axis, 1-4
//! actions, travel or reach cost, reach or avoid mode, arbitrary finite values; and the
//! nonlinear systems (`dubins3d`, `air3d`, a game with 1-3 disturbances) on 2..=5 x 2..=5 x
//! 2..=6 nodes with a periodic heading, Euler steps or the exact flow (decimal mode).
//!
//! Properties, at every node i:
//! - **containment**: the solver's (TV)_i (`hjrl::solve::build_operator`, `Operator::backup`)
//!   lies in the checker's enclosure (`hjrl::verify::operator::enclose_parts`). In *dyadic*
//!   mode (every parameter and value a dyadic rational with few bits, spacings powers of 2,
//!   lambda = 0) each f64 step of the solver is the nearest float of an exact operation on the
//!   previous steps, which the interval ops enclose, so containment is required exactly; in
//!   *decimal* mode the solver's own rounding (decimal parsing, e^x, the foot point) is
//!   allowed a tolerance of 1e-9 (1 + max|V|), and the enclosure must be that tight too;
//! - the parallel sweep (`enclose_all`) gives bit for bit the sequential enclosure;
//! - **monotone**: V1 <= V2 pointwise implies lo(T V1)_i <= lo(T V2)_i and hi ends likewise;
//! - **contraction**: |lo(T V1)_i - lo(T V2)_i| and |hi(T V1)_i - hi(T V2)_i| are at most
//!   gamma_hi ||V1 - V2|| + wid(T V1)_i + wid(T V2)_i (the exact values lie in the
//!   enclosures and the exact operator is a gamma-contraction, 1 for the reach cost),
//!   compared exactly in rationals.
#![no_main]

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::Problem;
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::operator::{enclose_all, enclose_parts};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use num_rational::BigRational;
use num_traits::Signed;
use serde_json::{json, Value};

/// `m / 10^k` as a decimal string.
fn dec(m: i64, k: u32) -> String {
    if m == 0 {
        "0".into()
    } else {
        format!("{m}e-{k}")
    }
}

/// `m / 2^k` as an exact decimal string (m 5^k / 10^k).
fn dyadic(m: i64, k: u32) -> String {
    dec(m * 5i64.pow(k), k)
}

fn int_in(u: &mut Unstructured<'_>, lo: i64, hi: i64) -> Result<i64> {
    u.int_in_range(lo..=hi)
}

/// A generated problem and its two value grids.
struct Case {
    problem: Value,
    dim: usize,
    dyadic: bool,
    v1: Vec<f64>,
    v2: Vec<f64>,
}

/// A Dubins or Air3D problem, the heading periodic on [-pi, pi) (20 digits), 1-3 actions
/// and (Air3D) 1-3 disturbances, travel cost with an infinite horizon or the reach cost.
fn nonlinear_case(u: &mut Unstructured<'_>) -> Result<Case> {
    let air = u.arbitrary::<bool>()?;
    let pi = "3.14159265358979323846";
    let shape = [
        int_in(u, 2, 5)? as usize,
        int_in(u, 2, 5)? as usize,
        int_in(u, 2, 6)? as usize,
    ];
    let axes = json!([
        {"lo": dec(-int_in(u, 1, 30)?, 1), "hi": dec(int_in(u, 1, 30)?, 1), "nodes": shape[0]},
        {"lo": dec(-int_in(u, 1, 30)?, 1), "hi": dec(int_in(u, 1, 30)?, 1), "nodes": shape[1]},
        {"lo": format!("-{pi}"), "hi": pi, "nodes": shape[2], "boundary": "periodic"}
    ]);
    let set = |u: &mut Unstructured<'_>| -> Result<Value> {
        let n = int_in(u, 1, 3)?;
        let acts: Vec<Vec<String>> = (0..n)
            .map(|_| Ok(vec![dec(int_in(u, -10, 10)?, 1)]))
            .collect::<Result<_>>()?;
        Ok(json!({"box": {"lo": ["-1"], "hi": ["1"]}, "actions": acts}))
    };
    let controls = set(u)?;
    let system = if air {
        json!({"kind": "air3d", "evader_speed": dec(int_in(u, 1, 30)?, 1), "pursuer_speed": dec(int_in(u, 1, 30)?, 1)})
    } else {
        json!({"kind": "dubins3d", "speed": dec(int_in(u, 1, 30)?, 1)})
    };
    let reach_cost = u.arbitrary::<bool>()?;
    let dt = dec(int_in(u, 1, 30)?, 2);
    let radius = dec(int_in(u, 1, 20)?, 1);
    let mut problem = json!({
        "schema": "hjrl/problem/v1",
        "system": system,
        "controls": controls,
        "cost": if reach_cost {
            json!({"kind": "reach", "radius": radius, "coords": [0, 1]})
        } else {
            json!({"kind": "travel", "alpha": "1", "radius": radius, "coords": [0, 1]})
        },
        "mode": if u.arbitrary::<bool>()? { "avoid" } else { "reach" },
        "lambda": if reach_cost { "0".to_string() } else { dec(int_in(u, 1, 30)?, 1) },
        "dt": dt,
        "horizon": if reach_cost { json!({"finite": dt}) } else { json!("infinite") },
        "grid": {"axes": axes},
    });
    if air {
        problem["disturbances"] = set(u)?;
    }
    if u.arbitrary::<bool>()? {
        // the closed-form flow with the input held (src/solve/held_flow.rs against the
        // checker's verify/held_flow.rs)
        problem["discretization"] = json!({"step": "exact"});
    }
    let count: usize = shape.iter().product();
    let (mut v1, mut v2) = (Vec::with_capacity(count), Vec::with_capacity(count));
    for _ in 0..count {
        let x = f64::from(u.arbitrary::<i32>()?) / f64::from(i32::MAX) * 10.0;
        v1.push(x);
        v2.push(x + f64::from(u.arbitrary::<u16>()?) / 65536.0);
    }
    Ok(Case {
        problem,
        dim: 3,
        dyadic: false,
        v1,
        v2,
    })
}

fn case(u: &mut Unstructured<'_>) -> Result<Case> {
    if int_in(u, 0, 3)? == 0 {
        return nonlinear_case(u);
    }
    let dyadic_mode = u.arbitrary::<bool>()?;
    let dim = if u.arbitrary::<bool>()? { 2 } else { 1 };
    let cdim = if u.arbitrary::<bool>()? { 2 } else { 1 };
    let mut axes = Vec::new();
    let mut shape = Vec::new();
    for _ in 0..dim {
        let (n, lo, hi) = if dyadic_mode {
            // n - 1 a power of 2 and h = 2^-j: every node coordinate and foot index exact
            let n = [2usize, 3, 5][int_in(u, 0, 2)? as usize];
            let j = int_in(u, 0, 3)? as u32;
            let lo = -int_in(u, 0, 12)?; // lo = lo / 4
            let lo_q = lo * (1 << j); // in units of 2^-(j+2)
            let hi_q = lo_q + 4 * (n as i64 - 1);
            (n, dyadic(lo_q, j + 2), dyadic(hi_q, j + 2))
        } else {
            let n = int_in(u, 2, 8)? as usize;
            let lo = -int_in(u, 0, 30)?;
            let w = int_in(u, 1, 40)?;
            (n, dec(lo, 1), dec(lo + w, 1))
        };
        shape.push(n);
        axes.push(json!({"lo": lo, "hi": hi, "nodes": n}));
    }
    let entry = |u: &mut Unstructured<'_>| -> Result<String> {
        Ok(if dyadic_mode {
            dyadic(int_in(u, -8, 8)?, 2)
        } else {
            dec(int_in(u, -20, 20)?, 1)
        })
    };
    let zero_diag = u.arbitrary::<bool>()?;
    let mut a = vec![vec![String::new(); dim]; dim];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, slot) in row.iter_mut().enumerate() {
            *slot = if r == c && zero_diag {
                "0".into()
            } else {
                entry(u)?
            };
        }
    }
    let mut b = vec![vec![String::new(); cdim]; dim];
    for row in b.iter_mut() {
        for slot in row.iter_mut() {
            *slot = entry(u)?;
        }
    }
    let n_actions = int_in(u, 1, 4)? as usize;
    let mut actions = Vec::new();
    for _ in 0..n_actions {
        let mut act = Vec::new();
        for _ in 0..cdim {
            act.push(if dyadic_mode {
                dyadic(int_in(u, -4, 4)?, 2)
            } else {
                dec(int_in(u, -10, 10)?, 1)
            });
        }
        actions.push(act);
    }
    let dt = if dyadic_mode {
        dyadic(1, int_in(u, 1, 4)? as u32)
    } else {
        dec(int_in(u, 1, 30)?, 2)
    };
    let lambda = if dyadic_mode || u.arbitrary::<bool>()? {
        "0".to_string()
    } else {
        dec(int_in(u, 1, 30)?, 1)
    };
    let reach_cost = lambda == "0" && u.arbitrary::<bool>()?;
    let mut coords: Vec<usize> = Vec::new();
    for k in 0..dim {
        if u.arbitrary::<bool>()? {
            coords.push(k);
        }
    }
    if coords.is_empty() {
        coords.push(0);
    }
    let radius = if dyadic_mode {
        dyadic(int_in(u, 1, 8)?, 2)
    } else {
        dec(int_in(u, 1, 20)?, 1)
    };
    let cost = if reach_cost {
        json!({"kind": "reach", "radius": radius, "coords": coords})
    } else {
        let alpha = if dyadic_mode {
            dyadic(int_in(u, 1, 8)?, 2)
        } else {
            dec(int_in(u, 1, 20)?, 1)
        };
        json!({"kind": "travel", "alpha": alpha, "radius": radius, "coords": coords})
    };
    let horizon = if lambda != "0" && !reach_cost {
        json!("infinite")
    } else {
        json!({ "finite": dt })
    };
    let problem = json!({
        "schema": "hjrl/problem/v1",
        "system": {"kind": "linear", "a": a, "b": b},
        "controls": {"box": {"lo": vec!["-1"; cdim], "hi": vec!["1"; cdim]}, "actions": actions},
        "cost": cost,
        "mode": if u.arbitrary::<bool>()? { "avoid" } else { "reach" },
        "lambda": lambda,
        "dt": dt,
        "horizon": horizon,
        "grid": {"axes": axes, "boundary": "clamp"},
    });
    let count: usize = shape.iter().product();
    let mut v1 = Vec::with_capacity(count);
    let mut v2 = Vec::with_capacity(count);
    for _ in 0..count {
        let (x, bump) = if dyadic_mode {
            (
                int_in(u, -640, 640)? as f64 / 64.0,
                int_in(u, 0, 64)? as f64 / 64.0,
            )
        } else {
            let scale = [1.0, 1e-3, 1e3, 1e-12][int_in(u, 0, 3)? as usize];
            let x = f64::from(u.arbitrary::<i32>()?) / f64::from(i32::MAX) * 10.0 * scale;
            let bump = f64::from(u.arbitrary::<u16>()?) / 65536.0 * scale;
            (x, bump)
        };
        v1.push(x);
        v2.push(x + bump);
    }
    Ok(Case {
        problem,
        dim,
        dyadic: dyadic_mode,
        v1,
        v2,
    })
}

fn solver_values(model: &ProblemModel, dim: usize, v: &[f64]) -> Vec<f64> {
    fn run<const D: usize>(m: &ProblemModel, v: &[f64]) -> Vec<f64> {
        // the solver's lattice has a ghost node at the end of a periodic axis
        let op = hjrl::solve::build_operator::<D>(m);
        let padded = hjrl::solve::add_ghosts(m, v);
        let out: Vec<f64> = (0..padded.len()).map(|i| op.backup(&padded, i).0).collect();
        hjrl::solve::strip_ghosts(m, &out)
    }
    match dim {
        1 => run::<1>(model, v),
        2 => run::<2>(model, v),
        _ => run::<3>(model, v),
    }
}

fn q(v: f64) -> BigRational {
    BigRational::from_float(v).expect("finite enclosure end")
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(c) = case(&mut u) else { return };
    let problem: Problem =
        serde_json::from_value(c.problem.clone()).expect("generated problem parses");
    let model = match ProblemModel::from_format(&problem, &Limits::default()) {
        Ok(m) => m,
        Err(e) => panic!("generated problem refused: {e}\n{}", c.problem),
    };
    let m = IntervalModel::new(&model);
    let p1 = enclose_parts(&m, &c.v1).expect("finite values");
    let p2 = enclose_parts(&m, &c.v2).expect("finite values");

    // the parallel sweep equals the sequential one, bit for bit
    let all = enclose_all(&m, &c.v1).expect("finite values");
    for (i, (x, y)) in all.iter().zip(&p1).enumerate() {
        assert!(
            x.0.to_bits() == y.value.0.to_bits() && x.1.to_bits() == y.value.1.to_bits(),
            "node {i}: enclose_all {x:?} != enclose_parts {:?}",
            y.value
        );
    }

    // containment of the solver's f64 value
    let s1 = solver_values(&model, c.dim, &c.v1);
    let vmax = c.v1.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let tol = if c.dyadic { 0.0 } else { 1e-9 * (1.0 + vmax) };
    for (i, (s, p)) in s1.iter().zip(&p1).enumerate() {
        let (lo, hi) = p.value;
        assert!(
            lo - tol <= *s && *s <= hi + tol,
            "node {i}: solver {s:e} not in the enclosure [{lo:e}, {hi:e}] (tol {tol:e})\n{}\nV = {:?}",
            c.problem,
            c.v1
        );
        if !c.dyadic {
            assert!(
                hi - lo <= tol.max(1e-9),
                "node {i}: enclosure [{lo:e}, {hi:e}] wider than {tol:e}\n{}",
                c.problem
            );
        }
    }

    // monotone: V1 <= V2 gives ordered ends
    for (i, (a, b)) in p1.iter().zip(&p2).enumerate() {
        assert!(
            a.value.0 <= b.value.0 && a.value.1 <= b.value.1,
            "node {i}: not monotone: T V1 in {:?}, T V2 in {:?}\n{}",
            a.value,
            b.value,
            c.problem
        );
    }

    // contraction, compared exactly
    let gamma_hi = q(m.gamma.sup());
    let dist =
        c.v1.iter()
            .zip(&c.v2)
            .map(|(a, b)| (q(*a) - q(*b)).abs())
            .max()
            .unwrap_or_default();
    for (i, (a, b)) in p1.iter().zip(&p2).enumerate() {
        let (l1, h1, l2, h2) = (q(a.value.0), q(a.value.1), q(b.value.0), q(b.value.1));
        let slack = &gamma_hi * &dist + (&h1 - &l1) + (&h2 - &l2);
        let dl = (&l1 - &l2).abs();
        let dh = (&h1 - &h2).abs();
        assert!(
            dl <= slack && dh <= slack,
            "node {i}: ends move by {dl} / {dh} > gamma ||V1 - V2|| + widths = {slack}\n{}",
            c.problem
        );
    }
});
