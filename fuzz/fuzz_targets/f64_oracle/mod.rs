//! The soundness oracle for the bases the exact-rational brute force cannot take (sin, cos,
//! periodic wraps, games): the operator recomputed here in f64, from the certificate's JSON
//! (`serde_json::Value`, no `hjrl` type), independently of `src/solve` and `src/verify`:
//! Euler feet or the exact flow by RK4 (no closed form), clamped or wrapped multilinear
//! interpolation, opt_u opp_d, the travel or reach cost, the finite-horizon recursion. Its
//! residual is an approximation, not a bound; the lower bound returned is it minus a slack
//! computed per problem:
//!
//! - **foot error** delta: for the exact flow, RK4 with 200 and with 400 sub-steps, the 400
//!   one used and 2 |y_200 - y_400|_inf taken as its error (Richardson: RK4's error falls
//!   16-fold when the sub-step halves, so the 400 one's error is about |y_200 - y_400| / 15);
//!   plus 1e-14 (1 + |y|_inf) of rounding for both steps;
//! - a foot moved by delta moves the interpolant of a grid W by at most
//!   dim (delta / h_min) 2 max|W| (in index units the multilinear interpolant is Lipschitz in
//!   each coordinate with the largest vertex difference of a cell, <= 2 max|W|; clamping and
//!   the wrap are 1-Lipschitz; opt and opp are 1-Lipschitz; gamma <= 1), once per step of the
//!   recursion (K steps, 1 for the residual of an infinite horizon);
//! - and `SLACK (1 + max|V| + max|target|)` for the arithmetic of the sums.

use num_rational::BigRational as Q;
use num_traits::Zero;
use serde_json::Value;

/// The oracle's relative slack (module docs).
pub const SLACK: f64 = 1e-9;

/// The problem as the oracle reads it.
pub struct Problem {
    kind: String,
    /// linear systems: A and B (row-major)
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    speeds: [f64; 2],
    controls: Vec<Vec<f64>>,
    /// one empty disturbance without a game
    disturbances: Vec<Vec<f64>>,
    exact: bool,
    travel: bool,
    alpha: f64,
    radius: f64,
    coords: Vec<usize>,
    avoid: bool,
    lambda: f64,
    dt: f64,
    /// None: infinite horizon
    pub steps: Option<u64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    pub n: Vec<usize>,
    periodic: Vec<bool>,
}

fn num(v: &Value, what: &str) -> Result<f64, String> {
    v.as_str()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("{what}: not a decimal"))
}

fn rows(v: &Value, what: &str) -> Result<Vec<Vec<f64>>, String> {
    v.as_array()
        .ok_or_else(|| format!("{what}: not an array"))?
        .iter()
        .map(|r| {
            r.as_array()
                .ok_or_else(|| format!("{what}: row"))?
                .iter()
                .map(|x| num(x, what))
                .collect()
        })
        .collect()
}

/// (A, B) of the named linear systems (`system.kind`), as the problem format defines them.
fn pattern(
    n: usize,
    m: usize,
    a1: &[(usize, usize)],
    b1: &[(usize, usize)],
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut a = vec![vec![0.0; n]; n];
    let mut b = vec![vec![0.0; m]; n];
    for &(i, j) in a1 {
        a[i][j] = 1.0;
    }
    for &(i, j) in b1 {
        b[i][j] = 1.0;
    }
    (a, b)
}

/// Reads the problem; `Err` for what the oracle does not know (then it is not applied).
pub fn read(p: &Value) -> Result<Problem, String> {
    let kind = p["system"]["kind"]
        .as_str()
        .ok_or("system.kind")?
        .to_string();
    let (a, b) = match kind.as_str() {
        "double_integrator" => pattern(2, 1, &[(0, 1)], &[(1, 0)]),
        "planar_double_integrator" => pattern(4, 2, &[(0, 2), (1, 3)], &[(2, 0), (3, 1)]),
        "chained_integrator" => pattern(6, 2, &[(0, 2), (1, 3), (2, 4), (3, 5)], &[(4, 0), (5, 1)]),
        "linear" => (
            rows(&p["system"]["a"], "system.a")?,
            rows(&p["system"]["b"], "system.b")?,
        ),
        _ => (Vec::new(), Vec::new()),
    };
    let speeds = match kind.as_str() {
        "dubins3d" => [num(&p["system"]["speed"], "system.speed")?, 0.0],
        "air3d" => [
            num(&p["system"]["evader_speed"], "system.evader_speed")?,
            num(&p["system"]["pursuer_speed"], "system.pursuer_speed")?,
        ],
        _ if !a.is_empty() => [0.0; 2],
        k => return Err(format!("system.kind {k}")),
    };
    let disturbances = if p.get("disturbances").is_some() {
        rows(&p["disturbances"]["actions"], "disturbances.actions")?
    } else {
        vec![Vec::new()]
    };
    let exact = match p["discretization"]["step"].as_str() {
        None | Some("euler") => false,
        // the held-input flow of any system, linear ones included (RK4 on Ax + Bu)
        Some("exact") => true,
        Some(s) => return Err(format!("discretization.step {s} (not in the oracle)")),
    };
    if p["discretization"]["sign_gate"]
        .as_str()
        .is_some_and(|g| g != "none")
    {
        return Err("sign_gate (not in the oracle)".into());
    }
    let travel = p["cost"]["kind"].as_str() == Some("travel");
    let dt = num(&p["dt"], "dt")?;
    let steps = match &p["horizon"] {
        Value::String(s) if s == "infinite" => None,
        h => {
            let k = (num(&h["finite"], "horizon.finite")? / dt).round();
            if !(0.0..=2000.0).contains(&k) {
                return Err("horizon out of the oracle's budget".into());
            }
            Some(k as u64)
        }
    };
    let grid_periodic = p["grid"]["boundary"].as_str() == Some("periodic");
    let axes = p["grid"]["axes"].as_array().ok_or("grid.axes")?;
    let (mut lo, mut hi, mut n, mut periodic) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for ax in axes {
        lo.push(num(&ax["lo"], "lo")?);
        hi.push(num(&ax["hi"], "hi")?);
        n.push(ax["nodes"].as_u64().ok_or("nodes")? as usize);
        periodic.push(match ax["boundary"].as_str() {
            Some(b) => b == "periodic",
            None => grid_periodic,
        });
    }
    Ok(Problem {
        kind,
        a,
        b,
        speeds,
        controls: rows(&p["controls"]["actions"], "controls.actions")?,
        disturbances,
        exact,
        travel,
        alpha: if travel {
            num(&p["cost"]["alpha"], "cost.alpha")?
        } else {
            1.0
        },
        radius: num(&p["cost"]["radius"], "cost.radius")?,
        coords: p["cost"]["coords"]
            .as_array()
            .ok_or("cost.coords")?
            .iter()
            .map(|c| c.as_u64().map(|c| c as usize).ok_or("cost.coords entry"))
            .collect::<Result<_, _>>()?,
        avoid: p["mode"].as_str() == Some("avoid"),
        lambda: num(&p["lambda"], "lambda")?,
        dt,
        steps,
        lo,
        hi,
        n,
        periodic,
    })
}

impl Problem {
    fn field(&self, x: &[f64], u: &[f64], d: &[f64]) -> Vec<f64> {
        let first = |v: &[f64]| v.first().copied().unwrap_or(0.0);
        match self.kind.as_str() {
            "dubins3d" => vec![
                self.speeds[0] * x[2].cos(),
                self.speeds[0] * x[2].sin(),
                first(u),
            ],
            "air3d" => {
                let (ve, vp, w, e) = (self.speeds[0], self.speeds[1], first(u), first(d));
                vec![
                    -ve + vp * x[2].cos() + w * x[1],
                    vp * x[2].sin() - w * x[0],
                    e - w,
                ]
            }
            _ => (0..x.len())
                .map(|k| {
                    let ax: f64 = self.a[k].iter().zip(x).map(|(a, x)| a * x).sum();
                    ax + self.b[k].iter().zip(u).map(|(b, u)| b * u).sum::<f64>()
                })
                .collect(),
        }
    }

    /// The foot point and a bound on its error (module docs): Euler, or the exact flow by RK4.
    fn foot(&self, x: &[f64], u: &[f64], d: &[f64]) -> (Vec<f64>, f64) {
        let big = |y: &[f64]| y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if !self.exact {
            let f = self.field(x, u, d);
            let y: Vec<f64> = x.iter().zip(&f).map(|(a, b)| a + self.dt * b).collect();
            let round = 1e-14 * (1.0 + big(&y));
            return (y, round);
        }
        let (coarse, fine) = (self.rk4(x, u, d, 200), self.rk4(x, u, d, 400));
        let diff = coarse
            .iter()
            .zip(&fine)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let err = 2.0 * diff + 1e-14 * (1.0 + big(&fine));
        (fine, err)
    }

    /// `subs` RK4 steps over dt with the input held.
    fn rk4(&self, x: &[f64], u: &[f64], d: &[f64], subs: u32) -> Vec<f64> {
        let add = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(a, b)| a + s * b).collect()
        };
        let h = self.dt / f64::from(subs);
        let mut z = x.to_vec();
        for _ in 0..subs {
            let k1 = self.field(&z, u, d);
            let k2 = self.field(&add(&z, &k1, h / 2.0), u, d);
            let k3 = self.field(&add(&z, &k2, h / 2.0), u, d);
            let k4 = self.field(&add(&z, &k3, h), u, d);
            for i in 0..z.len() {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        z
    }

    fn spacing(&self, k: usize) -> f64 {
        let cells = if self.periodic[k] {
            self.n[k]
        } else {
            self.n[k] - 1
        };
        (self.hi[k] - self.lo[k]) / cells as f64
    }

    /// The interpolation corners (flat index, weight) at y: clamped or wrapped per axis.
    fn stencil(&self, y: &[f64], strides: &[usize]) -> Vec<(usize, f64)> {
        let dim = self.n.len();
        let (mut c, mut next, mut t) = (vec![0usize; dim], vec![0usize; dim], vec![0.0; dim]);
        for k in 0..dim {
            let h = self.spacing(k);
            if self.periodic[k] {
                let s = (y[k] - self.lo[k]) / h;
                let fl = s.floor();
                t[k] = s - fl;
                c[k] = (fl as i64).rem_euclid(self.n[k] as i64) as usize;
                next[k] = (c[k] + 1) % self.n[k];
            } else {
                let s = (y[k].clamp(self.lo[k], self.hi[k]) - self.lo[k]) / h;
                c[k] = (s.floor().max(0.0) as usize).min(self.n[k] - 2);
                next[k] = c[k] + 1;
                t[k] = (s - c[k] as f64).clamp(0.0, 1.0);
            }
        }
        (0..1usize << dim)
            .map(|mask| {
                let mut w = 1.0;
                let mut idx = 0;
                for k in 0..dim {
                    let bit = (mask >> (dim - 1 - k)) & 1 == 1;
                    w *= if bit { t[k] } else { 1.0 - t[k] };
                    idx += if bit { next[k] } else { c[k] } * strides[k];
                }
                (idx, w)
            })
            .collect()
    }
}

/// The operator's fixed data: per node, per (u, d) pair, the corners; and the cost.
struct Op {
    stencils: Vec<Vec<Vec<(usize, f64)>>>,
    cost: Vec<f64>,
    /// the largest foot error (module docs)
    delta: f64,
    /// e^{-lambda dt} in f64 (the operator's discount; the claims are compared with the
    /// rational enclosure of the caller)
    gamma: f64,
}

fn build(p: &Problem) -> Result<Op, String> {
    let dim = p.n.len();
    if dim == 0 || p.n.iter().any(|&n| n < 2) {
        return Err("grid".into());
    }
    let mut strides = vec![1usize; dim];
    for k in (0..dim - 1).rev() {
        strides[k] = strides[k + 1] * p.n[k + 1];
    }
    let count: usize = p.n.iter().product();
    let gamma = (-p.lambda * p.dt).exp();
    let w = if p.lambda == 0.0 {
        p.dt
    } else {
        (1.0 - gamma) / p.lambda
    };
    let (mut stencils, mut cost) = (Vec::with_capacity(count), Vec::with_capacity(count));
    let mut delta = 0.0f64;
    for flat in 0..count {
        let x: Vec<f64> = (0..dim)
            .map(|k| p.lo[k] + ((flat / strides[k]) % p.n[k]) as f64 * p.spacing(k))
            .collect();
        let norm = p.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
        cost.push(if p.travel {
            w * p.alpha * (norm - p.radius).min(0.0)
        } else {
            norm - p.radius
        });
        let mut per_pair = Vec::new();
        for u in &p.controls {
            for d in &p.disturbances {
                let (y, err) = p.foot(&x, u, d);
                delta = delta.max(err);
                per_pair.push(p.stencil(&y, &strides));
            }
        }
        stencils.push(per_pair);
    }
    Ok(Op {
        stencils,
        cost,
        delta,
        gamma,
    })
}

fn apply(p: &Problem, op: &Op, v: &[f64]) -> Vec<f64> {
    let nd = p.disturbances.len();
    let (opt, opp): (fn(f64, f64) -> f64, fn(f64, f64) -> f64) = if p.avoid {
        (f64::max, f64::min)
    } else {
        (f64::min, f64::max)
    };
    op.stencils
        .iter()
        .zip(&op.cost)
        .map(|(pairs, &cost)| {
            let cont = pairs
                .chunks(nd)
                .map(|ds| {
                    ds.iter()
                        .map(|st| st.iter().map(|&(i, w)| w * v[i]).sum::<f64>())
                        .reduce(opp)
                        .unwrap_or(0.0)
                })
                .reduce(opt)
                .unwrap_or(0.0);
            if p.travel {
                cost + op.gamma * cont
            } else {
                cost.min(cont)
            }
        })
        .collect()
}

/// A lower bound on max_i |V_i - (TV)_i| (finite horizon: |V_i - (T^K V_0)_i|), the
/// approximation minus the slack (module docs), as a rational.
pub fn residual_lower_bound(p: &Problem, values: &[f64]) -> Result<Q, String> {
    let count: usize = p.n.iter().product();
    if values.len() != count || count > 4096 || values.iter().any(|v| !v.is_finite()) {
        return Err("values out of the oracle's scope".into());
    }
    let op = build(p)?;
    let big = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // the sum over the steps of max|W| of each grid the interpolant is applied to
    let mut interpolated = 0.0;
    let target = match p.steps {
        None => {
            interpolated = big(values);
            apply(p, &op, values)
        }
        Some(k) => {
            let mut cur = if p.travel {
                vec![0.0; count]
            } else {
                op.cost.clone()
            };
            for _ in 0..k {
                interpolated += big(&cur);
                cur = apply(p, &op, &cur);
            }
            cur
        }
    };
    let h_min = (0..p.n.len())
        .map(|k| p.spacing(k))
        .fold(f64::INFINITY, f64::min);
    let feet = p.n.len() as f64 * (op.delta / h_min) * 2.0 * interpolated;
    let slack = SLACK * (1.0 + big(values) + big(&target)) + feet;
    let eps = values
        .iter()
        .zip(&target)
        .fold(0.0f64, |m, (v, t)| m.max((v - t).abs()));
    let lower = (eps - slack).max(0.0);
    Ok(Q::from_float(lower).unwrap_or_else(Q::zero))
}
