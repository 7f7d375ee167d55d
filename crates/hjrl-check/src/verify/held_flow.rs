//! The exact flow over one step of the nonlinear systems with the input held constant
//! (`discretization.step: "exact"`), as index-space foot rows (proofs-notes/semantics.md,
//! "Foot points").
//!
//! With (u, d) held over [0, dt] the heading moves linearly and both systems integrate in
//! closed form. With S(w) = int_0^dt cos(w s) ds = sin(w dt)/w and C(w) = int_0^dt sin(w s) ds
//! = 2 sin^2(w dt/2)/w (S(0) = dt, C(0) = 0):
//!
//! - Dubins (th(s) = th + u s): x(dt) = x + v (S(u) cos th - C(u) sin th),
//!   y(dt) = y + v (S(u) sin th + C(u) cos th), th(dt) = th + u dt.
//! - Air3D, z = x + i y: z' = -i u z - v_e + v_p e^{i psi}, psi(s) = psi + (d - u) s, so
//!   z(dt) = e^{-i u dt} z - v_e (S(u) - i C(u)) + v_p e^{i psi} P with
//!   P = e^{-i u dt} (S(d) + i C(d)) = P_r + i P_i:
//!   x(dt) = x + (cos(u dt) - 1) x + sin(u dt) y - v_e S(u) + v_p (P_r cos psi - P_i sin psi),
//!   y(dt) = y + (cos(u dt) - 1) y - sin(u dt) x + v_e C(u) + v_p (P_r sin psi + P_i cos psi),
//!   psi(dt) = psi + (d - u) dt.
//!
//! Each row is its own index i_k (exact) plus terms table(one coordinate) x scale(pair) plus
//! a per-pair shift, so it has the shape of [`super::system::FootRow`]. Every scale is an
//! interval expression of enclosures of exact rationals (u dt, d dt, the speeds, 1/h) and of
//! MPFR-backed sin (inari), so it encloses the exact real; cos(u dt) - 1 is computed as
//! -2 sin^2(u dt / 2), with no cancellation.

use super::exact::enclose;
use super::ival::{self, Ival};
use super::system::{coordinates, first, heading_shifts, own, pairs, FootRow, IndexFeet, Term};
use crate::format::problem_model::ProblemModel;
use num_rational::BigRational;
use num_traits::Zero;

/// Enclosures of (S(w), C(w)) over [0, dt] (module docs).
fn sine_integrals(w: &BigRational, dt: &BigRational) -> (Ival, Ival) {
    if w.is_zero() {
        return (enclose(dt), ival::ZERO);
    }
    let two = BigRational::from_integer(2.into());
    let (s, _) = ival::sin_cos(enclose(&(w * dt)));
    let (half, _) = ival::sin_cos(enclose(&(w * dt / &two)));
    let ew = enclose(w);
    (s / ew, enclose(&two) * ival::sqr(half) / ew)
}

/// Enclosures of (cos(w dt) - 1, sin(w dt)).
fn rotation(w: &BigRational, dt: &BigRational) -> (Ival, Ival) {
    let two = BigRational::from_integer(2.into());
    let (half, _) = ival::sin_cos(enclose(&(w * dt / &two)));
    let (s, _) = ival::sin_cos(enclose(&(w * dt)));
    (-(enclose(&two) * ival::sqr(half)), s)
}

/// The table over axis `j` (the coordinates when `trig` is `None`, else their cos or sin),
/// scaled per pair by `scale`.
fn term(p: &ProblemModel, j: usize, trig: Option<bool>, scale: Vec<Ival>) -> Term {
    let table = coordinates(p, j)
        .into_iter()
        .map(|x| match trig {
            None => x,
            Some(cos) => {
                let (s, c) = ival::sin_cos(x);
                if cos {
                    c
                } else {
                    s
                }
            }
        })
        .collect();
    Term {
        j,
        table,
        scale: Some(scale),
    }
}

/// One scale per pair: `f(u, d)` divided by h_k.
fn per_pair(
    p: &ProblemModel,
    k: usize,
    f: impl Fn(&BigRational, &BigRational) -> Ival,
) -> Vec<Ival> {
    let h = enclose(&p.axes[k].spacing());
    pairs(p)
        .iter()
        .map(|(u, d)| f(&first(u), &first(d)) / h)
        .collect()
}

/// Dubins, exact flow (module docs): rows x and y read (own, cos th, sin th).
pub fn dubins_feet(p: &ProblemModel, v: &BigRational) -> IndexFeet {
    let (ev, dt) = (enclose(v), &p.dt);
    let s = |u: &BigRational| sine_integrals(u, dt);
    let rows = vec![
        FootRow {
            terms: vec![
                own(p, 0),
                term(p, 2, Some(true), per_pair(p, 0, |u, _| ev * s(u).0)),
                term(p, 2, Some(false), per_pair(p, 0, |u, _| -(ev * s(u).1))),
            ],
        },
        FootRow {
            terms: vec![
                own(p, 1),
                term(p, 2, Some(false), per_pair(p, 1, |u, _| ev * s(u).0)),
                term(p, 2, Some(true), per_pair(p, 1, |u, _| ev * s(u).1)),
            ],
        },
        FootRow {
            terms: vec![own(p, 2)],
        },
    ];
    IndexFeet {
        rows,
        shift: heading_shifts(p, 2, |u, _| first(u)),
        exact: None,
    }
}

/// (P_r, P_i) of Air3D's pursuer term (module docs).
fn pursuer(u: &BigRational, d: &BigRational, dt: &BigRational) -> (Ival, Ival) {
    let (cm1, su) = rotation(u, dt);
    let cu = cm1 + ival::ONE;
    let (sd, cd) = sine_integrals(d, dt);
    (cu * sd + su * cd, cu * cd - su * sd)
}

/// Air3D, exact flow (module docs).
pub fn air3d_feet(p: &ProblemModel, ve: &BigRational, vp: &BigRational) -> IndexFeet {
    let (eve, evp, dt) = (enclose(ve), enclose(vp), &p.dt);
    let rot = |u: &BigRational| rotation(u, dt);
    let pur = |u: &BigRational, d: &BigRational| pursuer(u, d, dt);
    let rows = vec![
        FootRow {
            terms: vec![
                own(p, 0),
                term(p, 0, None, per_pair(p, 0, |u, _| rot(u).0)),
                term(p, 1, None, per_pair(p, 0, |u, _| rot(u).1)),
                term(p, 2, Some(true), per_pair(p, 0, |u, d| evp * pur(u, d).0)),
                term(
                    p,
                    2,
                    Some(false),
                    per_pair(p, 0, |u, d| -(evp * pur(u, d).1)),
                ),
            ],
        },
        FootRow {
            terms: vec![
                own(p, 1),
                term(p, 1, None, per_pair(p, 1, |u, _| rot(u).0)),
                term(p, 0, None, per_pair(p, 1, |u, _| -rot(u).1)),
                term(p, 2, Some(false), per_pair(p, 1, |u, d| evp * pur(u, d).0)),
                term(p, 2, Some(true), per_pair(p, 1, |u, d| evp * pur(u, d).1)),
            ],
        },
        FootRow {
            terms: vec![own(p, 2)],
        },
    ];
    let mut shift = heading_shifts(p, 2, |u, d| first(d) - first(u));
    let (h0, h1) = (enclose(&p.axes[0].spacing()), enclose(&p.axes[1].spacing()));
    for ((u, _), row) in pairs(p).iter().zip(shift.iter_mut()) {
        let (su, cu) = sine_integrals(&first(u), dt);
        row[0] = Some(-(eve * su) / h0);
        row[1] = Some(eve * cu / h1);
    }
    IndexFeet {
        rows,
        shift,
        exact: None,
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::float_arithmetic,
    clippy::float_cmp,
    clippy::panic,
    clippy::needless_range_loop
)]
mod tests {
    use super::*;

    /// RK4 with many sub-steps of the ODE (an independent f64 reference).
    fn rk4(f: impl Fn(&[f64; 3]) -> [f64; 3], x: [f64; 3], t: f64) -> [f64; 3] {
        let n = 2000;
        let h = t / f64::from(n);
        let mut x = x;
        let add = |a: &[f64; 3], b: &[f64; 3], s: f64| {
            [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
        };
        for _ in 0..n {
            let k1 = f(&x);
            let k2 = f(&add(&x, &k1, h / 2.0));
            let k3 = f(&add(&x, &k2, h / 2.0));
            let k4 = f(&add(&x, &k3, h));
            for i in 0..3 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        x
    }

    fn fl(q: &BigRational) -> f64 {
        ival::mid(enclose(q))
    }

    fn q(s: &'static str) -> BigRational {
        crate::format::decimal::Dec::literal(s).to_rational()
    }

    #[test]
    fn sine_integrals_enclose_their_values() {
        for (w, dt) in [
            ("0", "0.1"),
            ("1.5", "0.1"),
            ("-2", "0.25"),
            ("1e-9", "0.1"),
        ] {
            let (wf, dtf): (f64, f64) = (w.parse().unwrap(), dt.parse().unwrap());
            let (s, c) = sine_integrals(&q(w), &q(dt));
            let (se, ce) = if wf == 0.0 {
                (dtf, 0.0)
            } else {
                (
                    (wf * dtf).sin() / wf,
                    2.0 * (wf * dtf / 2.0).sin().powi(2) / wf,
                )
            };
            let tol = 1e-12;
            assert!(s.inf() - tol <= se && se <= s.sup() + tol, "{w} {s:?}");
            assert!(c.inf() - tol <= ce && ce <= c.sup() + tol, "{w} {c:?}");
            assert!(ival::wid(s) < 1e-15 && ival::wid(c) < 1e-15);
        }
    }

    fn row_value(feet: &IndexFeet, k: usize, a: usize, node: &[usize]) -> Ival {
        let row = &feet.rows[k];
        let mut s = ival::ZERO;
        for t in &row.terms {
            let mut v = t.table[node[t.j]];
            if let Some(sc) = &t.scale {
                v *= sc[a];
            }
            s += v;
        }
        feet.shift[a][k].map_or(s, |b| s + b)
    }

    /// A vector field f(x, u, d).
    type Field<'a> = dyn Fn(&[f64; 3], f64, f64) -> [f64; 3] + 'a;

    /// The rows at a node, mapped back to coordinates, hold the ODE's flow (to RK4's error).
    fn check_against_rk4(p: &ProblemModel, feet: &IndexFeet, f: &Field<'_>) {
        let dt = fl(&p.dt);
        for (a, (u, d)) in pairs(p).iter().enumerate() {
            let (uf, df) = (fl(&first(u)), fl(&first(d)));
            for node in [[0usize, 0, 0], [3, 2, 1], [5, 6, 7], [7, 1, 4]] {
                let x: Vec<f64> = (0..3)
                    .map(|k| {
                        fl(&(&p.axes[k].lo
                            + &p.axes[k].spacing() * BigRational::from_integer(node[k].into())))
                    })
                    .collect();
                let want = rk4(|z| f(z, uf, df), [x[0], x[1], x[2]], dt);
                for k in 0..3 {
                    let s = row_value(feet, k, a, &node);
                    let lo = fl(&p.axes[k].lo);
                    let h = fl(&p.axes[k].spacing());
                    let got = (want[k] - lo) / h;
                    assert!(ival::wid(s) < 1e-12, "row {k} width {s:?}");
                    assert!(
                        s.inf() - 1e-9 <= got && got <= s.sup() + 1e-9,
                        "row {k} pair {a} node {node:?}: {s:?} vs {got}"
                    );
                }
            }
        }
    }

    fn problem(json: &str) -> ProblemModel {
        let prob: crate::format::problem_v1::Problem = serde_json::from_str(json).unwrap();
        ProblemModel::from_format(&prob, &crate::format::limits::Limits::default()).unwrap()
    }

    fn preset(name: &str) -> String {
        let path = format!(
            "{}/../../certificates/problems/{name}.json",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(path).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["discretization"] = serde_json::json!({"step": "exact"});
        v["dt"] = serde_json::json!("0.2");
        // the w = 0 branches of S and C too
        v["controls"]["actions"] = serde_json::json!([["-1"], ["0"], ["0.7"]]);
        if v.get("disturbances").is_some() {
            v["disturbances"]["actions"] = serde_json::json!([["0"], ["1"]]);
        }
        for ax in v["grid"]["axes"].as_array_mut().unwrap() {
            ax["nodes"] = serde_json::json!(9);
        }
        v.to_string()
    }

    #[test]
    fn dubins_exact_rows_hold_the_flow() {
        let p = problem(&preset("dubins3d"));
        let v = 1.0_f64; // checked below against the preset's speed
        let crate::format::problem_model::SystemModel::Dubins3d { speed } = &p.system else {
            panic!("dubins3d preset");
        };
        assert_eq!(fl(speed), v);
        let feet = dubins_feet(&p, speed);
        check_against_rk4(&p, &feet, &|z, u, _| [v * z[2].cos(), v * z[2].sin(), u]);
    }

    #[test]
    fn air3d_exact_rows_hold_the_flow() {
        let p = problem(&preset("air3d"));
        let crate::format::problem_model::SystemModel::Air3d {
            evader_speed,
            pursuer_speed,
        } = &p.system
        else {
            panic!("air3d preset");
        };
        let (ve, vp) = (fl(evader_speed), fl(pursuer_speed));
        let feet = air3d_feet(&p, evader_speed, pursuer_speed);
        check_against_rk4(&p, &feet, &|z, u, d| {
            [
                -ve + vp * z[2].cos() + u * z[1],
                vp * z[2].sin() - u * z[0],
                d - u,
            ]
        });
    }
}
