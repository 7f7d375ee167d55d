//! `lipschitz`: the Lipschitz constant of the certificate's value for the inf-norm on states
//! (proofs-notes/lipschitz.md), with the problem's L_f, L_h and the paper's Gamma_lambda
//! (Lemma "Lipschitz in state") and its discrete analogue beside it.
//!
//! A grid's multilinear interpolant: the exact constant, max over cells and cell vertices of
//! sum_i |edge difference_i| / h_i, bounded in intervals on every cell and computed in exact
//! rationals on the cells that can attain the maximum. A network: a bound over the
//! ROI of ||grad W||_1 ([`crate::verify::network::gradient`]) on the partition of the hint
//! `hints.lipschitz`, by the Taylor-model Jacobian and, on the leaves the hint marks, the LP
//! relaxation bounded from the hint's dual vectors.

use crate::format::box_hint::BoxHint;
use crate::format::decimal::Dec;
use crate::format::network::NetworkModel;
use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::report_v1::CheckReport;
use crate::verify::checks::bellman_residual::histogram_with;
use crate::verify::checks::bellman_residual::partition_text;
use crate::verify::exact::{enclose, le_f64_rat, print_lower, print_upper, rat};
use crate::verify::interval_model::{step_map, IntervalModel};
use crate::verify::ival::{self, Ival};
use crate::verify::network::forward::NetEval;
use crate::verify::network::gradient::Gradient;
use crate::verify::network::partition::{bound_hint_slice, CellBox, Outcome, RoiCells};
use crate::verify::report;
use num_rational::BigRational;
use num_traits::{Signed, Zero};
use rayon::prelude::*;

#[doc = include_str!("../../../../../proofs-notes/lipschitz.md")]
pub mod note {}

/// Upper ends of the per-cell histogram's bins: 1, 2, 5 per decade from 1e-3 to 1e4.
const EDGES: [(f64, &str); 22] = [
    (1e-3, "1e-3"),
    (2e-3, "2e-3"),
    (5e-3, "5e-3"),
    (1e-2, "1e-2"),
    (2e-2, "2e-2"),
    (5e-2, "5e-2"),
    (1e-1, "1e-1"),
    (2e-1, "2e-1"),
    (5e-1, "5e-1"),
    (1.0, "1"),
    (2.0, "2"),
    (5.0, "5"),
    (1e1, "10"),
    (2e1, "20"),
    (5e1, "50"),
    (1e2, "100"),
    (2e2, "200"),
    (5e2, "500"),
    (1e3, "1000"),
    (2e3, "2000"),
    (5e3, "5000"),
    (1e4, "10000"),
];

/// Most cells evaluated in exact rationals (those whose interval bound can attain the max).
const EXACT_CANDIDATES: usize = 4096;

/// The problem's constants and the theoretical bounds on the value's Lipschitz constant.
#[derive(Clone, Debug)]
pub struct Theory {
    /// L_f = ||A||_inf (exact): ||f(x,u) - f(y,u)||_inf <= L_f ||x - y||_inf
    pub l_f: BigRational,
    /// L_h >= the cost's Lipschitz constant for the inf-norm: alpha sqrt(|D|) (travel),
    /// sqrt(|D|) (reach)
    pub l_h: Ival,
    /// Gamma_lambda(0) = L_h int_0^T e^{(L_f - lambda) r} dr; `None`: unbounded (infinite
    /// horizon with L_f >= lambda)
    pub gamma_lambda: Option<Ival>,
    /// ||M||_inf of the step map x -> M x + N u (exact)
    pub step_norm: BigRational,
    /// the discrete analogue: w L_h sum_{k < K} (gamma ||M||)^k, or w L_h / (1 - gamma ||M||)
    /// for an infinite horizon (`None` when gamma ||M|| is not certainly < 1 there)
    pub discrete: Option<Ival>,
}

fn inf_norm(a: &[Vec<BigRational>]) -> BigRational {
    a.iter()
        .map(|row| row.iter().fold(BigRational::zero(), |s, v| s + v.abs()))
        .fold(BigRational::zero(), |m, v| if v > m { v } else { m })
}

/// The problem's L_f, L_h, Gamma_lambda and the discrete bound.
pub fn theory(p: &ProblemModel, m: &IntervalModel) -> Theory {
    let (a, _) = p.linear();
    let l_f = inf_norm(a);
    let d = ival::point_u64(p.cost.coords.len() as u64).unwrap_or(ival::ENTIRE);
    let alpha = match p.cost.kind {
        crate::format::problem_v1::CostKind::Travel => enclose(&p.cost.alpha),
        crate::format::problem_v1::CostKind::Reach => ival::ONE,
    };
    let l_h = alpha * ival::sqrt(d);
    let lf = enclose(&l_f);
    let rate = lf - m.lambda;
    let gamma_lambda = match &p.horizon {
        HorizonModel::Infinite => (l_f < p.lambda).then(|| l_h / (ival::ZERO - rate)),
        HorizonModel::Finite { t, .. } => {
            let t = enclose(t);
            Some(if l_f == p.lambda {
                l_h * t
            } else {
                l_h * (ival::exp(rate * t) - ival::ONE) / rate
            })
        }
    };
    let (mq, _) = step_map(p);
    let step_norm = inf_norm(&mq);
    let kappa = m.gamma * enclose(&step_norm);
    let discrete = match m.horizon {
        crate::verify::interval_model::HorizonSteps::Infinite => {
            ival::certainly_lt(kappa, ival::ONE).then(|| m.w * l_h / (ival::ONE - kappa))
        }
        crate::verify::interval_model::HorizonSteps::Finite { steps } => {
            // sum_{k < K} kappa^k, by Horner (K is at most the node limit's sweeps)
            let mut s = ival::ZERO;
            for _ in 0..steps.min(1_000_000) {
                s = s * kappa + ival::ONE;
            }
            (steps <= 1_000_000).then(|| m.w * l_h * s)
        }
    };
    Theory {
        l_f,
        l_h,
        gamma_lambda,
        step_norm,
        discrete,
    }
}

/// The theory's sentence for the report, and a warning when the value's constant is above
/// the discrete bound.
fn theory_text(t: &Theory, value_constant: f64) -> String {
    let gl = t.gamma_lambda.map_or(
        "unbounded (L_f >= lambda, infinite horizon)".to_string(),
        |g| format!("<= {}", print_upper(g.sup())),
    );
    let disc = t
        .discrete
        .map_or("none (gamma ||M|| not < 1)".to_string(), |g| {
            format!("<= {}", print_upper(g.sup()))
        });
    let mut s = format!(
        "theory: L_f = ||A||_inf = {}, L_h <= {}, Gamma_lambda {gl} (paper, Lemma Lipschitz in state); discrete analogue w L_h / (1 - gamma ||M||_inf) with ||M||_inf = {}: {disc}",
        crate::verify::exact::fmt_rational(&t.l_f),
        print_upper(t.l_h.sup()),
        crate::verify::exact::fmt_rational(&t.step_norm),
    );
    if let Some(g) = t.discrete {
        if value_constant > g.sup() {
            s.push_str(&format!(
                "; WARNING: the value's constant is {:.3}x the discrete bound (the fixed point's own constant is below it)",
                (ival::point(value_constant).unwrap_or(ival::ENTIRE) / g).inf()
            ));
        }
    }
    s
}

fn claim_row(
    claim: Option<&Dec>,
    pass_upper: impl Fn(&BigRational) -> bool,
    lower: f64,
    proved: String,
    how: String,
) -> CheckReport {
    match claim {
        None => report::check(
            "lipschitz",
            true,
            None,
            Some(proved),
            format!("{how} (no claim)"),
        ),
        Some(c) => super::bound_row(
            "lipschitz",
            c,
            pass_upper(&c.to_rational()),
            lower,
            proved,
            &how,
        ),
    }
}

/// Per cell of a grid: (sup, inf) of the interval enclosure of its constant, max over its
/// vertices v of sum_i |d_i V(v)| (d_i the edge difference along axis i at v over h_i).
fn grid_cells(m: &IntervalModel, v: &[Ival], hinv: &[Ival]) -> Vec<(f64, f64)> {
    let n = m.dim;
    let cells: Vec<usize> = m.shape.iter().map(|&s| s.saturating_sub(1)).collect();
    let count: usize = cells.iter().product();
    (0..count)
        .into_par_iter()
        .map(|flat| {
            let corners = corners(m, flat);
            let vert = |e: usize| v[corners[e]];
            let (mut hi, mut lo) = (0.0f64, 0.0f64);
            for e in 0..(1usize << n) {
                let mut s = ival::ZERO;
                for (i, &hv) in hinv.iter().enumerate() {
                    let (a, b) = (vert(e & !(1 << i)), vert(e | (1 << i)));
                    s += ival::abs(b - a) * hv;
                }
                hi = hi.max(s.sup());
                lo = lo.max(s.inf());
            }
            (hi, lo)
        })
        .collect()
}

/// The flat node indices of a cell's 2^n vertices (vertex e: +1 on axis k where bit k of e
/// is set), from its flat cell number (C order over the cells).
fn corners(m: &IntervalModel, flat: usize) -> Vec<usize> {
    let base: usize = cell_index(m, flat)
        .iter()
        .zip(&m.strides)
        .map(|(i, s)| i * s)
        .sum();
    (0..(1usize << m.dim))
        .map(|e| {
            base + (0..m.dim)
                .filter(|k| (e >> k) & 1 == 1)
                .map(|k| m.strides[k])
                .sum::<usize>()
        })
        .collect()
}

/// The multi-index of a cell's lower corner node from its flat cell number (C order).
fn cell_index(m: &IntervalModel, flat: usize) -> Vec<usize> {
    let mut idx = vec![0; m.dim];
    let mut r = flat;
    for k in (0..m.dim).rev() {
        let c = m.shape[k].saturating_sub(1).max(1);
        idx[k] = r % c;
        r /= c;
    }
    idx
}

/// The exact constant of one cell (flat index), in rationals.
fn exact_cell(m: &IntervalModel, values: &[f64], h: &[BigRational], flat: usize) -> BigRational {
    let n = m.dim;
    let corners = corners(m, flat);
    let vert = |e: usize| rat(values[corners[e]]).unwrap_or_default();
    let mut best = BigRational::zero();
    for e in 0..(1usize << n) {
        let mut s = BigRational::zero();
        for (i, hi) in h.iter().enumerate() {
            s += (vert(e | (1 << i)) - vert(e & !(1 << i))).abs() / hi;
        }
        if s > best {
            best = s;
        }
    }
    best
}

/// Whether a claimed constant is proved.
type ClaimTest = Box<dyn Fn(&BigRational) -> bool>;

/// What the grid check measured: the interval bounds over all cells and, when few cells
/// can attain the maximum, the exact constant (as `p/q`) and its cell.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridLipschitz {
    pub exact: Option<(String, usize)>,
    #[serde(with = "crate::verify::shard::bits")]
    pub upper: f64,
    #[serde(with = "crate::verify::shard::bits")]
    pub lower: f64,
    pub cells: usize,
    pub candidates: usize,
    pub histogram: Vec<crate::format::report_v1::HistogramBin>,
}

/// The Lipschitz constant of a grid value's interpolant (all cells).
pub fn compute_grid(
    p: &ProblemModel,
    m: &IntervalModel,
    values: &[f64],
    v: &[Ival],
) -> GridLipschitz {
    let h: Vec<BigRational> = p.axes.iter().map(|a| a.spacing()).collect();
    let hinv: Vec<Ival> = h.iter().map(|x| ival::ONE / enclose(x)).collect();
    let per = grid_cells(m, v, &hinv);
    let lower = per.iter().map(|c| c.1).fold(0.0f64, f64::max);
    let upper = per.iter().map(|c| c.0).fold(0.0f64, f64::max);
    let candidates: Vec<usize> = (0..per.len()).filter(|&i| per[i].0 >= lower).collect();
    let exact = (candidates.len() <= EXACT_CANDIDATES).then(|| {
        let (q, cell) = candidates
            .par_iter()
            .map(|&c| (exact_cell(m, values, &h, c), c))
            .reduce(
                || (BigRational::zero(), 0),
                |a, b| {
                    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                        b
                    } else {
                        a
                    }
                },
            );
        (q.to_string(), cell)
    });
    let per_cell: Vec<f64> = per.iter().map(|c| c.0).collect();
    GridLipschitz {
        exact,
        upper,
        lower,
        cells: per.len(),
        candidates: candidates.len(),
        histogram: histogram_with(&per_cell, &EDGES),
    }
}

/// The row of a grid value's Lipschitz check (a malformed `exact` of a partial fails it).
pub fn check_grid(
    p: &ProblemModel,
    m: &IntervalModel,
    g: &GridLipschitz,
    claim: Option<&Dec>,
) -> CheckReport {
    let upper = g.upper;
    let exact = g
        .exact
        .as_ref()
        .map(|(q, cell)| (q.parse::<BigRational>().ok(), *cell));
    let (proved, how, pass): (String, String, ClaimTest) = match exact {
        Some((Some(q), cell)) => {
            let e = enclose(&q);
            let qq = q.clone();
            (
                print_upper(e.sup()),
                format!(
                    "the multilinear interpolant is L-Lipschitz for the inf-norm on states with L = max over cells and vertices of sum_i |dV_i| / h_i = {} exactly (~{}), attained on the cell with lower corner node {} ({} cells, {} candidate cells evaluated in rationals)",
                    crate::verify::exact::fmt_rational(&q),
                    print_upper(e.sup()),
                    crate::verify::interval_model::index_text(&cell_index(m, cell)),
                    g.cells,
                    g.candidates,
                ),
                Box::new(move |c: &BigRational| qq <= *c),
            )
        }
        Some((None, _)) => (
            "unreadable".into(),
            "the measured exact constant is not a rational p/q".into(),
            Box::new(|_: &BigRational| false),
        ),
        None => (
            print_upper(upper),
            format!(
                "the multilinear interpolant is L-Lipschitz for the inf-norm on states with L <= {} (interval bound over {} cells; {} cells could attain it, too many to evaluate exactly)",
                print_upper(upper),
                g.cells,
                g.candidates
            ),
            Box::new(move |c: &BigRational| le_f64_rat(upper, c)),
        ),
    };
    let th = theory(p, m);
    let how = format!("{how}; {}", theory_text(&th, upper));
    let mut row = claim_row(claim, pass, g.lower, proved, how);
    row.histogram = Some(g.histogram.clone());
    row
}

/// The network's bounds: the ROI as one box, and the hint's partition.
#[derive(Clone, Debug)]
pub struct NetworkLipschitz {
    /// the naive product of layer norms (valid on all of R^n)
    pub naive: f64,
    /// the ROI as one box: interval Jacobian, Taylor-model Jacobian
    pub roi_interval: f64,
    pub roi_taylor: f64,
    pub out: Outcome,
    pub roi: RoiCells,
    pub theory: Theory,
}

impl NetworkLipschitz {
    /// The best proved bound (the partition's, or a ROI bound where it is smaller).
    pub fn proved(&self) -> f64 {
        self.roi_interval
            .min(self.naive)
            .min(self.roi_taylor)
            .min(self.out.sup)
    }
}

/// What a network's Lipschitz check measured on a slice of the hint's start cells: the
/// ROI bounds (the same in every slice) and the partition's raw outcome.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NetLipParts {
    #[serde(with = "crate::verify::shard::bits")]
    pub naive: f64,
    #[serde(with = "crate::verify::shard::bits")]
    pub roi_interval: f64,
    #[serde(with = "crate::verify::shard::bits")]
    pub roi_taylor: f64,
    pub out: Outcome,
}

/// Bounds the Lipschitz constant of a network over the ROI on every leaf of the hint
/// `hints.lipschitz` (a leaf marked 2 also gets the LP bound from its dual vectors, the
/// hint's next `lp_count * lp_rows` dual words); `Err` says why the hint is rejected.
pub fn compute_network(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &NetworkModel,
    hint: &BoxHint,
) -> Result<NetworkLipschitz, String> {
    let parts = compute_network_slice(p, net, hint, 0..usize::MAX)?;
    assemble_network(p, m, hint, parts)
}

/// [`compute_network`] on the start cells `cells` of the hint only (a shard's slice).
pub fn compute_network_slice(
    p: &ProblemModel,
    net: &NetworkModel,
    hint: &BoxHint,
    cells: std::ops::Range<usize>,
) -> Result<NetLipParts, String> {
    let n = p.dim;
    let g = Gradient::new(NetEval::new(net, n));
    let roi = RoiCells::of_hint(p, hint)?;
    let per_leaf = g.lp_count().saturating_mul(g.lp_rows());
    let (_, seconds) = hint.leaf_counts();
    if (hint.duals.len() as u64) != (per_leaf as u64).saturating_mul(seconds) {
        return Err(format!(
            "{seconds} LP leaves need {} dual words each ({} LPs of {} rows), the hint has {} in all",
            per_leaf,
            g.lp_count(),
            g.lp_rows(),
            hint.duals.len()
        ));
    }
    let second = |k: usize, xc: &[f64], r: &[f64]| {
        let y = hint.duals.get(k * per_leaf..(k + 1) * per_leaf)?;
        Some(g.lp_bound_with(&g.lp_boxes(xc, r), y))
    };
    let cells = cells.start.min(roi.count())..cells.end.min(roi.count());
    let out = bound_hint_slice(&g, &roi, &hint.tokens, Some(&second), cells)?;
    let (c, r) = RoiCells::new(p, &vec![1; n]).center_radius(&CellBox::root(0, n));
    Ok(NetLipParts {
        naive: g.naive(),
        roi_interval: g.norm(&g.backward(&c, &r)).sup(),
        roi_taylor: g.model_norm(&g.models(&c, &r)).sup(),
        out,
    })
}

/// The check's input from measured parts (all slices merged).
pub fn assemble_network(
    p: &ProblemModel,
    m: &IntervalModel,
    hint: &BoxHint,
    parts: NetLipParts,
) -> Result<NetworkLipschitz, String> {
    Ok(NetworkLipschitz {
        naive: parts.naive,
        roi_interval: parts.roi_interval,
        roi_taylor: parts.roi_taylor,
        out: parts.out.finished(),
        roi: RoiCells::of_hint(p, hint)?,
        theory: theory(p, m),
    })
}

/// The check of a network value.
pub fn check_network(claim: Option<&Dec>, r: &NetworkLipschitz) -> CheckReport {
    let proved = r.proved();
    let how = format!(
        "sup over the ROI of ||grad W||_1 (W is L-Lipschitz for the inf-norm on states) <= {}; naive product of layer norms {}; ROI as one box: interval Jacobian {}, Taylor-model Jacobian {}; Taylor-model Jacobian on {}: {}; ||grad W||_1 >= {} at a box center; {}",
        print_upper(proved),
        print_upper(r.naive),
        print_upper(r.roi_interval),
        print_upper(r.roi_taylor),
        partition_text(&r.roi, &r.out, "the LP bound"),
        print_upper(r.out.sup),
        print_lower(r.out.lower),
        theory_text(&r.theory, proved),
    );
    let mut row = claim_row(
        claim,
        |q| le_f64_rat(proved, q),
        r.out.lower,
        print_upper(proved),
        how,
    );
    row.histogram = Some(histogram_with(&r.out.per_cell, &EDGES));
    row
}
