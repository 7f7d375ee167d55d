//! The dynamics over a box for the network checks: models of f(x, u, d) and of the next state
//! of one scheme step, clamped or wrapped to the ROI, for every (control, disturbance) pair
//! (proofs-notes/network_residual.md, "Next states").
//!
//! - Linear systems: y = M x + N u with (M, N) from `system::step_map` (Euler or the exact
//!   step), f = A x + B u.
//! - Dubins and Air3D (Euler only; `verify::network_supported` refuses their exact step):
//!   y = x + dt f(x, u, d), with sin and cos of the heading's model from
//!   [`ITm::sin_cos`].
//!
//! Clamped axes clamp y_k to [lo_k, hi_k] (the relaxation of `ITm::relax`); periodic axes
//! wrap it into [lo_k, lo_k + P_k). A model whose range crosses one seam lo_k + m P_k gives
//! two variants, min(y_k - (m - 1) P_k, hi_k) and max(y_k - m P_k, lo_k): at every point of
//! the box the wrapped coordinate equals one of them (at most [`MAX_SEAM_SPLITS`] axes split
//! per box; a further one takes the constant [lo_k, hi_k]).

// `!(a <= b)` is deliberate: a NaN must take the safe branch.
#![allow(clippy::float_arithmetic, clippy::neg_cmp_op_on_partial_ord)]

use super::taylor::{ITm, Layout};
use crate::format::problem_model::{ProblemModel, SystemModel};
use crate::verify::exact::enclose;
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};
use crate::verify::system;

/// Most periodic axes of one box whose seam splits the next state in two variants (so at
/// most 2^MAX_SEAM_SPLITS variants per pair, what the work budget counts); a further axis
/// crossing its seam takes the constant [lo, hi].
pub const MAX_SEAM_SPLITS: usize = 2;

/// f(x, u, d) of one system, per pair where it depends on the pair.
enum Field {
    /// f = A x + B u (`bu` per pair); y = M x + N u (`nu` per pair).
    Linear {
        a: Vec<Vec<Ival>>,
        bu: Vec<Vec<Ival>>,
        m: Vec<Vec<Ival>>,
        nu: Vec<Vec<Ival>>,
    },
    /// (v cos th, v sin th, u)
    Dubins { v: Ival, u: Vec<Ival> },
    /// (-v_e + v_p cos psi + u y, v_p sin psi - u x, d - u)
    Air3d {
        ve: Ival,
        vp: Ival,
        u: Vec<Ival>,
        d: Vec<Ival>,
    },
}

/// The next states of one box for one pair: the variants of the clamped and wrapped state.
pub struct Next {
    /// At every point of the box the next state equals one variant's (never empty).
    pub variants: Vec<Vec<ITm>>,
    /// Whether the map from the box's point to its next state is the step map followed by
    /// clamps and one fixed shift per periodic axis (no seam inside the box), so that
    /// `step_lipschitz` bounds its Lipschitz constant.
    pub seamless: bool,
}

/// The dynamics of a problem, enclosed (module docs).
pub struct Dynamics {
    field: Field,
    dt: Ival,
    lo: Vec<Ival>,
    hi: Vec<Ival>,
    /// the period of each periodic axis
    period: Vec<Option<Ival>>,
    /// (control, disturbance) pairs, a = u * nd + d
    pairs: usize,
    nd: usize,
    /// a proved Lipschitz constant of the step map in the inf-norm (`system::step_norm`)
    step_norm: Ival,
}

fn rows(q: &[Vec<num_rational::BigRational>]) -> Vec<Vec<Ival>> {
    q.iter().map(|r| r.iter().map(enclose).collect()).collect()
}

/// `mat u` per pair's control.
fn times_controls(mat: &[Vec<Ival>], p: &ProblemModel) -> Vec<Vec<Ival>> {
    system::pairs(p)
        .iter()
        .map(|(u, _)| {
            mat.iter()
                .map(|row| {
                    row.iter()
                        .zip(u.iter())
                        .fold(ival::ZERO, |s, (&a, b)| a.mul_add(enclose(b), s))
                })
                .collect()
        })
        .collect()
}

impl Dynamics {
    pub fn new(p: &ProblemModel, im: &IntervalModel) -> Dynamics {
        let pairs = system::pairs(p);
        let first = |v: &[num_rational::BigRational]| enclose(&system::first(v));
        let field = match &p.system {
            SystemModel::Linear { a, b, .. } => {
                let (mq, nq) = system::step_map(p).unwrap_or_default();
                let (m, n) = (rows(&mq), rows(&nq));
                Field::Linear {
                    a: rows(a),
                    bu: times_controls(&rows(b), p),
                    m,
                    nu: times_controls(&n, p),
                }
            }
            SystemModel::Dubins3d { speed } => Field::Dubins {
                v: enclose(speed),
                u: pairs.iter().map(|(u, _)| first(u)).collect(),
            },
            SystemModel::Air3d {
                evader_speed,
                pursuer_speed,
            } => Field::Air3d {
                ve: enclose(evader_speed),
                vp: enclose(pursuer_speed),
                u: pairs.iter().map(|(u, _)| first(u)).collect(),
                d: pairs.iter().map(|(_, d)| first(d)).collect(),
            },
        };
        Dynamics {
            field,
            dt: enclose(&p.dt),
            lo: im.lo.clone(),
            hi: im.hi.clone(),
            period: p
                .axes
                .iter()
                .map(|ax| ax.periodic().then(|| enclose(&(&ax.hi - &ax.lo))))
                .collect(),
            pairs: pairs.len(),
            nd: im.nd(),
            step_norm: enclose(&system::step_norm(p)),
        }
    }

    /// The (control, disturbance) pairs.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// Disturbances per control (1 without a game).
    pub fn nd(&self) -> usize {
        self.nd
    }

    /// A proved Lipschitz constant of the unclamped step map x -> y(x, u, d) in the inf-norm.
    pub fn step_lipschitz(&self) -> Ival {
        self.step_norm
    }

    /// Models of f(x, u_a, d_a) over the box, from the models `x` of its coordinates.
    ///
    /// Guarantee: if each x[i] models coordinate i, model k models f_k(x(d), u_a, d_a)
    /// (linear combinations, products and `sin_cos` of models).
    pub fn field(&self, lay: Layout, a: usize, x: &[ITm]) -> Vec<ITm> {
        let c = |v: Ival| ITm::constant(lay, v);
        match &self.field {
            Field::Linear { a: am, bu, .. } => affine(lay, am, &bu[a], x),
            Field::Dubins { v, u } => {
                let (s, co) = x[2].sin_cos(lay);
                vec![
                    ITm::lin_comb(*v, &co, ival::ZERO, &co),
                    ITm::lin_comb(*v, &s, ival::ZERO, &s),
                    c(u[a]),
                ]
            }
            Field::Air3d { ve, vp, u, d } => {
                let (s, co) = x[2].sin_cos(lay);
                let mut f0 = ITm::lin_comb(*vp, &co, u[a], &x[1]);
                f0.coef[0] -= *ve;
                let f1 = ITm::lin_comb(*vp, &s, ival::ZERO - u[a], &x[0]);
                vec![f0, f1, c(d[a] - u[a])]
            }
        }
    }

    /// Models of the step's next state before clamping and wrapping.
    fn raw(&self, lay: Layout, a: usize, x: &[ITm]) -> Vec<ITm> {
        match &self.field {
            Field::Linear { m, nu, .. } => affine(lay, m, &nu[a], x),
            _ => self
                .field(lay, a, x)
                .iter()
                .zip(x)
                .map(|(f, xi)| ITm::lin_comb(ival::ONE, xi, self.dt, f))
                .collect(),
        }
    }

    /// The next states of pair `a` over the box of the models `x`, clamped and wrapped.
    ///
    /// Guarantee: for every point of the box, the clamped and wrapped next state is, in each
    /// coordinate, modelled by that coordinate of one variant (module docs).
    pub fn next(&self, lay: Layout, a: usize, x: &[ITm]) -> Next {
        let mut variants = vec![Vec::with_capacity(x.len())];
        let mut seamless = true;
        let mut splits = 0;
        for (k, t) in self.raw(lay, a, x).into_iter().enumerate() {
            let options = match self.period[k] {
                None => vec![self.clamp(lay, k, t)],
                Some(p) => {
                    let w = self.wrap(lay, k, p, t);
                    seamless &= w.len() == 1 && w[0].1;
                    if w.len() > 1 && splits == MAX_SEAM_SPLITS {
                        // the whole circle: one variant (bounds the product)
                        vec![ITm::constant(lay, self.lo[k].convex_hull(self.hi[k]))]
                    } else {
                        splits += usize::from(w.len() > 1);
                        w.into_iter().map(|(m, _)| m).collect()
                    }
                }
            };
            let mut out = Vec::with_capacity(variants.len() * options.len());
            for v in &variants {
                for o in &options {
                    let mut v = v.clone();
                    v.push(o.clone());
                    out.push(v);
                }
            }
            variants = out;
        }
        Next { variants, seamless }
    }

    fn clamp(&self, lay: Layout, k: usize, t: ITm) -> ITm {
        let (lo, hi) = (self.lo[k], self.hi[k]);
        let r = t.range(lay);
        if ival::certainly_le(lo, r) && ival::certainly_le(r, hi) {
            t
        } else if ival::certainly_le(hi, r) {
            ITm::constant(lay, hi)
        } else if ival::certainly_le(r, lo) {
            ITm::constant(lay, lo)
        } else {
            t.relax(lay, |v| ival::min(ival::max(v, lo), hi), &[lo, hi])
        }
    }

    /// The wrapped coordinate's variants, each with whether it is t minus one fixed multiple
    /// of the period (see [`Next::seamless`]).
    // the casts take integral f64 values of magnitude <= 4 (checked first)
    #[allow(clippy::cast_possible_truncation)]
    fn wrap(&self, lay: Layout, k: usize, period: Ival, t: ITm) -> Vec<(ITm, bool)> {
        let lo = self.lo[k];
        let r = t.range(lay);
        let shifted = |m: i64| {
            let mp = ival::point_i64(m).unwrap_or(ival::ENTIRE) * period;
            let mut s = t.clone();
            s.coef[0] -= mp;
            s
        };
        // the branch of each end of the range (a guess; every use below is proved)
        let branch = |v: f64| ((v - lo.inf()) / period.inf()).floor();
        let (b0, b1) = (branch(r.inf()), branch(r.sup()));
        if !(b0.abs() <= 4.0 && b1.abs() <= 4.0) {
            return vec![(ITm::constant(lay, lo.convex_hull(self.hi[k])), false)];
        }
        let (m0, m1) = (b0 as i64, b1 as i64);
        let start = |m: i64| lo + ival::point_i64(m).unwrap_or(ival::ENTIRE) * period;
        // t in [lo + m P, lo + (m + 1) P): the wrapped value is t - m P
        let inside =
            |m: i64| ival::certainly_le(start(m), r) && ival::certainly_lt(r, start(m + 1));
        if m0 == m1 && inside(m0) {
            return vec![(shifted(m0), true)];
        }
        if m1 == m0 + 1 && ival::certainly_le(start(m0), r) && ival::certainly_lt(r, start(m1 + 1))
        {
            // one seam s = lo + m1 P inside the range: where t < s the wrapped value is
            // t - m0 P < hi, so min(t - m0 P, hi); where t >= s it is t - m1 P >= lo, so
            // max(t - m1 P, lo)
            let hi = self.hi[k];
            let below = shifted(m0).relax(lay, |v| ival::min(v, hi), &[hi]);
            let from = shifted(m1).relax(lay, |v| ival::max(v, lo), &[lo]);
            return vec![(below, false), (from, false)];
        }
        vec![(ITm::constant(lay, lo.convex_hull(self.hi[k])), false)]
    }
}

/// Models of `m x + c` (rows of `m`, constants `c`).
fn affine(lay: Layout, m: &[Vec<Ival>], c: &[Ival], x: &[ITm]) -> Vec<ITm> {
    m.iter()
        .zip(c)
        .map(|(row, &ci)| {
            let mut t = ITm::constant(lay, ci);
            for (&mij, xj) in row.iter().zip(x) {
                t = ITm::lin_comb(ival::ONE, &t, mij, xj);
            }
            t
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::needless_range_loop)]
pub(crate) mod tests {
    use super::*;
    use crate::format::limits::Limits;
    use proptest::prelude::*;

    /// A preset problem, with `edit` applied to its JSON first.
    pub(crate) fn preset(name: &str, edit: impl Fn(&mut serde_json::Value)) -> ProblemModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../certificates/problems")
            .join(format!("{name}.json"));
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        edit(&mut v);
        let p = serde_json::from_value(v).unwrap();
        ProblemModel::from_format(&p, &Limits::default()).unwrap()
    }

    /// The value of a model at the box point d, as an interval.
    pub(crate) fn at(lay: Layout, t: &ITm, d: &[f64]) -> Ival {
        let mut v = t.coef[0] + ival::from_bounds(-t.e, t.e).unwrap();
        for i in 0..lay.n {
            let di = ival::point(d[i]).unwrap();
            v += t.coef[1 + i] * di;
            for j in i..lay.n {
                v += t.coef[lay.quad(i, j)] * di * ival::point(d[j]).unwrap();
            }
        }
        v
    }

    fn near(v: Ival, y: f64) -> bool {
        v.inf() - 1e-9 <= y && y <= v.sup() + 1e-9
    }

    /// f(x, u, d) and the wrapped (or clamped) Euler step in f64 (the reference).
    pub(crate) fn reference(p: &ProblemModel, a: usize, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let fl = |q: &num_rational::BigRational| ival::mid(enclose(q));
        let (u, d) = system::pairs(p)[a];
        let (u, d) = (fl(&system::first(u)), fl(&system::first(d)));
        let f = match &p.system {
            SystemModel::Dubins3d { speed } => {
                let v = fl(speed);
                vec![v * x[2].cos(), v * x[2].sin(), u]
            }
            SystemModel::Air3d {
                evader_speed,
                pursuer_speed,
            } => {
                let (ve, vp) = (fl(evader_speed), fl(pursuer_speed));
                vec![
                    -ve + vp * x[2].cos() + u * x[1],
                    vp * x[2].sin() - u * x[0],
                    d - u,
                ]
            }
            SystemModel::Linear { .. } => unreachable!(),
        };
        let dt = fl(&p.dt);
        let y = (0..3)
            .map(|k| {
                let (lo, hi) = (fl(&p.axes[k].lo), fl(&p.axes[k].hi));
                let v = x[k] + dt * f[k];
                if p.axes[k].periodic() {
                    lo + (v - lo).rem_euclid(hi - lo)
                } else {
                    v.clamp(lo, hi)
                }
            })
            .collect();
        (f, y)
    }

    fn game(v: &mut serde_json::Value) {
        v["dt"] = serde_json::json!("0.1");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// On random boxes of Dubins and Air3D (near the ROI's clamped edges and across the
        /// heading's seam, with a coarse step so that next states cross it), f and the next
        /// state at sampled points lie in the models (the next state in one variant, every
        /// coordinate of it); a box whose variants are several is never called seamless.
        #[test]
        fn models_enclose_the_field_and_the_wrapped_step(
            air in any::<bool>(),
            fx in -1.0f64..1.0,
            fy in prop_oneof![-1.0f64..1.0, 0.97f64..1.0],
            th in prop_oneof![-1.0f64..1.0, 0.95f64..1.0, -1.0f64..-0.95],
            r in prop_oneof![1e-3f64..0.02, 0.02f64..0.3],
        ) {
            let p = if air { preset("air3d", game) } else { preset("dubins3d", game) };
            let im = IntervalModel::new(&p);
            let dynamics = Dynamics::new(&p, &im);
            let lay = Layout::new(3);
            let mid = |k: usize, s: f64| {
                let (lo, hi) = (ival::mid(im.lo[k]), ival::mid(im.hi[k]));
                0.5 * (lo + hi) + 0.5 * s * (hi - lo)
            };
            let xc = [mid(0, fx), mid(1, fy), mid(2, th)];
            let rr = [r, r, r];
            let x = crate::verify::network::taylor::box_coordinates(lay, &xc, &rr);
            for a in 0..dynamics.pairs() {
                let f = dynamics.field(lay, a, &x);
                let next = dynamics.next(lay, a, &x);
                prop_assert!(next.variants.iter().all(|v| v.len() == 3));
                if next.variants.len() > 1 {
                    prop_assert!(!next.seamless);
                }
                for i in 0..5 {
                    for j in 0..5 {
                        for k in 0..5 {
                            let d = [f64::from(i) / 2.0 - 1.0, f64::from(j) / 2.0 - 1.0, f64::from(k) / 2.0 - 1.0];
                            let xs: Vec<f64> = (0..3).map(|q| xc[q] + rr[q] * d[q]).collect();
                            let (fr, yr) = reference(&p, a, &xs);
                            for q in 0..3 {
                                prop_assert!(near(at(lay, &f[q], &d), fr[q]), "f_{q} at {xs:?}");
                            }
                            let held = next.variants.iter().any(|v| {
                                (0..3).all(|q| near(at(lay, &v[q], &d), yr[q]))
                            });
                            prop_assert!(held, "pair {a}: next state {yr:?} of {xs:?} in no variant");
                        }
                    }
                }
            }
        }
    }

    /// A box whose headings all step across the seam gets one shifted variant (seamless);
    /// one whose headings straddle it gets two.
    #[test]
    fn the_seam_gives_one_or_two_variants() {
        let p = preset("dubins3d", game);
        let im = IntervalModel::new(&p);
        let dynamics = Dynamics::new(&p, &im);
        let lay = Layout::new(3);
        let hi = ival::mid(im.hi[2]);
        // u = 1 (pair 2): the heading moves by dt = 0.1
        let across = [0.0, 0.0, hi - 0.05];
        let x = crate::verify::network::taylor::box_coordinates(lay, &across, &[0.1, 0.1, 0.01]);
        let n = dynamics.next(lay, 2, &x);
        assert!(n.seamless && n.variants.len() == 1);
        let straddle = [0.0, 0.0, hi - 0.1];
        let x = crate::verify::network::taylor::box_coordinates(lay, &straddle, &[0.1, 0.1, 0.01]);
        let n = dynamics.next(lay, 2, &x);
        assert!(!n.seamless && n.variants.len() == 2);
        // u = 0 (pair 1) keeps the heading inside
        let n = dynamics.next(lay, 1, &x);
        assert!(n.seamless && n.variants.len() == 1);
    }
}
