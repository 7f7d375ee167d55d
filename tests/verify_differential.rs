//! Differential proptest of the checker's node enclosure against a naive f64 evaluation of
//! the operator written here (independent of `src/solve` and of `src/verify`).
//!
//! - `dyadic_continuation_is_contained_exactly`: all parameters and values are dyadic with
//!   few bits, so the f64 evaluation of opt_u I[V](y_i(u)) is exact; it must lie inside the
//!   checker's enclosure with no tolerance at all.
//! - `decimal_value_is_contained`: general decimal parameters, random linear 2D systems,
//!   travel and reach costs, reach and avoid modes. The f64 evaluation has its own rounding
//!   error (decimal parsing, e^x, sqrt, the foot point), so it is compared with a tolerance
//!   of 1e-9 (1 + max|V|); the enclosure must also be that tight, so a coarse fallback (a
//!   wrong cell, the global hull) would be caught.

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::Problem;
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::operator::{enclose_parts, NodeParts};
use proptest::prelude::*;
use serde_json::{json, Value};

/// A 2D linear problem, parameters as decimal strings and as f64.
#[derive(Clone, Debug)]
struct P {
    n: [usize; 2],
    lo: [String; 2],
    hi: [String; 2],
    a: [[String; 2]; 2],
    b: [[String; 2]; 2],
    actions: Vec<[String; 2]>,
    dt: String,
    lambda: String,
    radius: String,
    alpha: String,
    coords: Vec<usize>,
    reach_cost: bool,
    avoid: bool,
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

impl P {
    fn problem(&self) -> Problem {
        let axes: Vec<Value> = (0..2)
            .map(|k| json!({"lo": self.lo[k], "hi": self.hi[k], "nodes": self.n[k]}))
            .collect();
        let mut cost = json!({"kind": "travel", "alpha": self.alpha, "radius": self.radius, "coords": self.coords});
        let horizon = if f(&self.lambda) > 0.0 && !self.reach_cost {
            json!("infinite")
        } else {
            json!({"finite": self.dt}) // K = 1: the operator does not depend on K
        };
        if self.reach_cost {
            cost = json!({"kind": "reach", "radius": self.radius, "coords": self.coords});
        }
        let doc = json!({
            "schema": "hjrl/problem/v1",
            "system": {"kind": "linear", "a": self.a, "b": self.b},
            "controls": {"box": {"lo": ["-1", "-1"], "hi": ["1", "1"]}, "actions": self.actions},
            "cost": cost,
            "mode": if self.avoid { "avoid" } else { "reach" },
            "lambda": if self.reach_cost { "0".to_string() } else { self.lambda.clone() },
            "dt": self.dt,
            "horizon": horizon,
            "grid": {"axes": axes, "boundary": "clamp"}
        });
        serde_json::from_value(doc).unwrap()
    }

    fn h(&self, k: usize) -> f64 {
        (f(&self.hi[k]) - f(&self.lo[k])) / (self.n[k] - 1) as f64
    }
    fn x(&self, k: usize, i: usize) -> f64 {
        f(&self.lo[k]) + i as f64 * self.h(k)
    }
    fn interp(&self, v: &[f64], y: [f64; 2]) -> f64 {
        let mut c = [0usize; 2];
        let mut t = [0.0; 2];
        for k in 0..2 {
            let yk = y[k].max(f(&self.lo[k])).min(f(&self.hi[k]));
            let s = (yk - f(&self.lo[k])) / self.h(k);
            c[k] = (s.floor() as usize).min(self.n[k] - 2);
            t[k] = s - c[k] as f64;
        }
        let at = |i: usize, j: usize| v[i * self.n[1] + j];
        (1.0 - t[0]) * ((1.0 - t[1]) * at(c[0], c[1]) + t[1] * at(c[0], c[1] + 1))
            + t[0] * ((1.0 - t[1]) * at(c[0] + 1, c[1]) + t[1] * at(c[0] + 1, c[1] + 1))
    }
    fn continuation(&self, v: &[f64], i: usize, j: usize) -> f64 {
        let x = [self.x(0, i), self.x(1, j)];
        let dt = f(&self.dt);
        let mut best = if self.avoid {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        };
        for u in &self.actions {
            let u = [f(&u[0]), f(&u[1])];
            let mut y = [0.0; 2];
            for k in 0..2 {
                let fx = f(&self.a[k][0]) * x[0]
                    + f(&self.a[k][1]) * x[1]
                    + f(&self.b[k][0]) * u[0]
                    + f(&self.b[k][1]) * u[1];
                y[k] = x[k] + dt * fx;
            }
            let val = self.interp(v, y);
            best = if self.avoid {
                best.max(val)
            } else {
                best.min(val)
            };
        }
        best
    }
    fn value(&self, v: &[f64], i: usize, j: usize) -> f64 {
        let x = [self.x(0, i), self.x(1, j)];
        let norm = self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
        let cont = self.continuation(v, i, j);
        if self.reach_cost {
            return (norm - f(&self.radius)).min(cont);
        }
        let (lambda, dt) = (f(&self.lambda), f(&self.dt));
        let (gamma, w) = if lambda > 0.0 {
            let g = (-lambda * dt).exp();
            (g, (1.0 - g) / lambda)
        } else {
            (1.0, dt)
        };
        w * f(&self.alpha) * (norm - f(&self.radius)).min(0.0) + gamma * cont
    }
}

fn parts(p: &P, v: &[f64]) -> Vec<NodeParts> {
    let model = ProblemModel::from_format(&p.problem(), &Limits::default()).unwrap();
    let m = IntervalModel::new(&model);
    enclose_parts(&m, v).unwrap()
}

/// `m / d` as the shortest decimal string of that exact value (d a power of 2 or 10).
fn ratio(m: i64, d: i64) -> String {
    let s = format!("{}", m as f64 / d as f64);
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

fn square(s: impl Strategy<Value = String> + Clone) -> impl Strategy<Value = [[String; 2]; 2]> {
    (s.clone(), s.clone(), s.clone(), s).prop_map(|(a, b, c, d)| [[a, b], [c, d]])
}

/// A matrix whose diagonal is 0 half of the time (the integrator rows, where the checker
/// uses its shifted tables).
fn system(s: impl Strategy<Value = String> + Clone) -> impl Strategy<Value = [[String; 2]; 2]> {
    let diag = prop_oneof![Just("0".to_string()), s.clone()];
    (diag.clone(), s.clone(), s, diag).prop_map(|(a, b, c, d)| [[a, b], [c, d]])
}

fn decimal_problem() -> impl Strategy<Value = P> {
    let entry = (-8i64..=8).prop_map(|m| ratio(m, 4));
    let act = (-4i64..=4).prop_map(|m| ratio(m, 4));
    (
        (2usize..12, 2usize..12),
        (1i64..12, 1i64..12, 1i64..16, 1i64..16),
        system(entry),
        square((-4i64..=4).prop_map(|m| ratio(m, 4))),
        prop::collection::vec((act.clone(), act), 1..4),
        (1i64..8, 0i64..12, 1i64..8, 1i64..6),
        prop_oneof![Just(vec![0]), Just(vec![1]), Just(vec![0, 1])],
        (any::<bool>(), any::<bool>()),
    )
        .prop_map(
            |(n, (l0, l1, w0, w1), a, b, acts, (dt, lam, r, al), coords, (reach_cost, avoid))| P {
                n: [n.0, n.1],
                lo: [ratio(-l0, 4), ratio(-l1, 4)],
                hi: [ratio(-l0 + w0, 4), ratio(-l1 + w1, 4)],
                a,
                b,
                actions: acts.into_iter().map(|(x, y)| [x, y]).collect(),
                dt: format!("{}e-3", 25 * dt),
                lambda: format!("{lam}e-1"),
                radius: ratio(r, 4),
                alpha: ratio(al, 2),
                coords,
                reach_cost,
                avoid,
            },
        )
}

fn dyadic_problem() -> impl Strategy<Value = P> {
    let unit = (-1i64..=1).prop_map(|m| ratio(m, 1));
    let act = (-2i64..=2).prop_map(|m| ratio(m, 2));
    (
        (
            prop_oneof![Just(3usize), Just(5), Just(9)],
            prop_oneof![Just(3usize), Just(5), Just(9)],
        ),
        system(unit.clone()),
        square(unit),
        prop::collection::vec((act.clone(), act), 1..4),
        prop_oneof![Just("0.125"), Just("0.25"), Just("0.5")],
        any::<bool>(),
    )
        .prop_map(|(n, a, b, acts, dt, avoid)| P {
            n: [n.0, n.1],
            lo: ["-2".into(), "-2".into()],
            hi: ["2".into(), "2".into()],
            a,
            b,
            actions: acts.into_iter().map(|(x, y)| [x, y]).collect(),
            dt: dt.into(),
            lambda: "1".into(),
            radius: "0.5".into(),
            alpha: "1".into(),
            coords: vec![0, 1],
            reach_cost: false,
            avoid,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn dyadic_continuation_is_contained_exactly(
        p in dyadic_problem(),
        seed in prop::collection::vec(-640i64..=640, 81),
    ) {
        let count = p.n[0] * p.n[1];
        let v: Vec<f64> = (0..count).map(|i| seed[i % seed.len()] as f64 / 64.0).collect();
        let enc = parts(&p, &v);
        for i in 0..p.n[0] {
            for j in 0..p.n[1] {
                let c = p.continuation(&v, i, j);
                let (lo, hi) = enc[i * p.n[1] + j].continuation;
                prop_assert!(lo <= c && c <= hi, "node ({i}, {j}): {c} not in [{lo}, {hi}]");
            }
        }
    }

    #[test]
    fn decimal_value_is_contained(
        p in decimal_problem(),
        seed in prop::collection::vec(-5.0f64..5.0, 53),
    ) {
        let count = p.n[0] * p.n[1];
        let v: Vec<f64> = (0..count).map(|i| seed[i % seed.len()]).collect();
        let scale = 1.0 + v.iter().fold(0.0f64, |a, x| a.max(x.abs())) + 4.0;
        let tol = 1e-9 * scale;
        let enc = parts(&p, &v);
        for i in 0..p.n[0] {
            for j in 0..p.n[1] {
                let want = p.value(&v, i, j);
                let (lo, hi) = enc[i * p.n[1] + j].value;
                prop_assert!(lo - tol <= want && want <= hi + tol,
                    "node ({i}, {j}): {want} not in [{lo}, {hi}] (+-{tol})");
                prop_assert!(hi - lo <= tol, "node ({i}, {j}): enclosure [{lo}, {hi}] too wide");
            }
        }
    }
}
