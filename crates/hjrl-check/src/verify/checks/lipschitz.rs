//! `lipschitz`: the Lipschitz constant of the certificate's value for the inf-norm on states
//! (proofs-notes/lipschitz.md), with the problem's L_f, L_h and the paper's Gamma_lambda
//! (Lemma "Lipschitz in state") and its discrete analogue beside it.
//!
//! A grid's multilinear interpolant: the exact constant, max over cells and cell vertices of
//! sum_i |edge difference_i| / h_i, which is max over nodes of sum_i of the larger incident
//! edge difference over h_i; bounded in intervals at every node and computed in exact
//! rationals at the nodes that can attain the maximum. A network: a bound over the
//! ROI of ||grad W||_1 ([`crate::verify::network::gradient`]) on the partition of the hint
//! `hints.lipschitz`, by the Taylor-model Jacobian and, on the leaves the hint marks, the LP
//! relaxation bounded from the hint's dual vectors.

use crate::format::box_hint::BoxHint;
use crate::format::decimal::Dec;
use crate::format::network::NetworkModel;
use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::report_v1::CheckReport;
use crate::verify::checks::bellman_residual::partition_text;
use crate::verify::checks::bellman_residual::{histogram_bins, histogram_slot, histogram_with};
use crate::verify::exact::{enclose, le_f64_rat, print_lower, print_upper, rat};
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};
use crate::verify::network::forward::NetEval;
use crate::verify::network::gradient::Gradient;
use crate::verify::network::partition::{bound_hint_slice, CellBox, Outcome, RoiCells};
use crate::verify::report;
use crate::verify::system;
use num_rational::BigRational;
use num_traits::{Signed, Zero};
use rayon::prelude::*;

#[doc = include_str!("../../../../../proofs-notes/lipschitz.md")]
pub mod note {}

/// Upper ends of the histogram's bins (per node for a grid, per leaf for a network): 1, 2, 5 per decade from 1e-3 to 1e4.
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

/// Most nodes evaluated in exact rationals (those whose interval bound can attain the max).
const EXACT_CANDIDATES: usize = 4096;

/// The problem's constants and the theoretical bounds on the value's Lipschitz constant.
#[derive(Clone, Debug)]
pub struct Theory {
    /// L_f (exact; ||A||_inf for a linear system, verify/system.rs):
    /// ||f(x,u) - f(y,u)||_inf <= L_f ||x - y||_inf
    pub l_f: BigRational,
    /// whether the system is linear (then L_f = ||A||_inf and ||M|| is the step map's norm)
    pub linear: bool,
    /// L_h >= the cost's Lipschitz constant for the inf-norm: alpha sqrt(|D|) (travel),
    /// sqrt(|D|) (reach)
    pub l_h: Ival,
    /// Gamma_lambda(0) = L_h int_0^T e^{(L_f - lambda) r} dr; `None`: unbounded (infinite
    /// horizon with L_f >= lambda)
    pub gamma_lambda: Option<Ival>,
    /// a Lipschitz constant of the step map in the inf-norm (exact; ||M||_inf of x -> M x + N u
    /// for a linear system)
    pub step_norm: BigRational,
    /// the discrete analogue: w L_h sum_{k < K} (gamma ||M||)^k, or w L_h / (1 - gamma ||M||)
    /// for an infinite horizon (`None` when gamma ||M|| is not certainly < 1 there)
    pub discrete: Option<Ival>,
}

/// The problem's L_f, L_h, Gamma_lambda and the discrete bound.
pub fn theory(p: &ProblemModel, m: &IntervalModel) -> Theory {
    let l_f = system::lipschitz_f(p);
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
    let step_norm = system::step_norm(p);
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
        linear: system::is_linear(p),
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
        "theory: L_f = {}{}, L_h <= {}, Gamma_lambda {gl} (paper, Lemma Lipschitz in state); discrete analogue w L_h / (1 - gamma ||M||_inf) with ||M||_inf = {}: {disc}",
        if t.linear {
            "||A||_inf = "
        } else {
            "a bound of ||Df||_inf over the control and disturbance boxes = "
        },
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

/// The neighbours of node `flat` (multi-index `idx`) along axis k, below and above: none
/// past a clamped end; across the seam of a periodic axis (node n - 1 and node 0 share the
/// seam cell, so their difference is an edge of the interpolant).
fn neighbours(m: &IntervalModel, k: usize, idx: &[usize], flat: usize) -> [Option<usize>; 2] {
    let (st, n, i) = (m.strides[k], m.shape[k], idx[k]);
    let periodic = m.periodic.get(k).copied().unwrap_or(false);
    let span = (n - 1) * st;
    let below = if i > 0 {
        Some(flat - st)
    } else {
        periodic.then(|| flat + span)
    };
    let above = if i + 1 < n {
        Some(flat + st)
    } else {
        periodic.then(|| flat - span)
    };
    [below, above]
}

/// The incident edges of node `flat` (multi-index `idx`) along axis k, |dV| / h_k in
/// intervals: the one below and the one above, where they exist.
fn edge_pair(
    m: &IntervalModel,
    v: &[Ival],
    hv: Ival,
    k: usize,
    idx: &[usize],
    flat: usize,
) -> (Option<Ival>, Option<Ival>) {
    let here = v[flat];
    let [below, above] = neighbours(m, k, idx, flat);
    let below = below.map(|j| ival::abs(here - v[j]) * hv);
    let above = above.map(|j| ival::abs(v[j] - here) * hv);
    (below, above)
}

/// One node's bound: the enclosure of max over the cells at the node of the cell's vertex
/// sum at it, which is sum over axes of the larger incident edge (a cell picks its side on
/// every axis independently). Its sup and inf are the per-cell vertex sums' extremes, bit for
/// bit: interval max takes the larger end on each side, and rounding is monotone.
fn node_bound(m: &IntervalModel, v: &[Ival], hinv: &[Ival], idx: &[usize], flat: usize) -> Ival {
    let mut s = ival::ZERO;
    for (k, &hv) in hinv.iter().enumerate() {
        s += match edge_pair(m, v, hv, k, idx, flat) {
            (Some(a), Some(b)) => ival::max(a, b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => ival::ZERO,
        };
    }
    s
}

/// Visits every node of the grid row by row (rows along the last axis, in parallel), with
/// its multi-index, folding `f` into one accumulator per row and merging them by `merge`.
fn fold_nodes<A: Send>(
    m: &IntervalModel,
    init: impl Fn() -> A + Sync + Send,
    f: impl Fn(&mut A, &[usize], usize) + Sync + Send,
    merge: impl Fn(A, A) -> A + Sync + Send,
) -> A {
    let last = m.dim.saturating_sub(1);
    let row = m.shape.get(last).copied().unwrap_or(1).max(1);
    (0..m.node_count / row)
        .into_par_iter()
        .map(|r| {
            let mut idx = node_index(m, r * row);
            let mut acc = init();
            for j in 0..row {
                idx[last] = j;
                f(&mut acc, &idx, r * row + j);
            }
            acc
        })
        .reduce(&init, &merge)
}

/// The multi-index of a node from its flat number (C order).
fn node_index(m: &IntervalModel, flat: usize) -> Vec<usize> {
    let mut idx = vec![0; m.dim];
    let mut r = flat;
    for k in (0..m.dim).rev() {
        let c = m.shape[k].max(1);
        idx[k] = r % c;
        r /= c;
    }
    idx
}

/// The exact constant at one node (flat index), in rationals: sum over axes of the larger
/// incident |dV| / h.
fn exact_node(m: &IntervalModel, values: &[f64], h: &[BigRational], flat: usize) -> BigRational {
    let idx = node_index(m, flat);
    let val = |i: usize| rat(values[i]).unwrap_or_default();
    let here = val(flat);
    let mut s = BigRational::zero();
    for (k, hk) in h.iter().enumerate() {
        let mut best = BigRational::zero();
        for j in neighbours(m, k, &idx, flat).into_iter().flatten() {
            let d = (val(j) - &here).abs();
            if d > best {
                best = d;
            }
        }
        s += best / hk;
    }
    s
}

/// Whether a claimed constant is proved.
type ClaimTest = Box<dyn Fn(&BigRational) -> bool>;

/// What the grid check measured: the interval bounds over all nodes and, when few nodes
/// can attain the maximum, the exact constant (as `p/q`) and its node.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridLipschitz {
    pub exact: Option<(String, usize)>,
    #[serde(with = "crate::verify::shard::bits")]
    pub upper: f64,
    #[serde(with = "crate::verify::shard::bits")]
    pub lower: f64,
    pub nodes: usize,
    pub candidates: usize,
    pub histogram: Vec<crate::format::report_v1::HistogramBin>,
}

/// Pass 1 over the nodes: the largest sup and inf of the node bounds, and the histogram
/// counts of the sups.
#[derive(Clone)]
struct Extremes {
    upper: f64,
    lower: f64,
    counts: Vec<u64>,
}

/// The Lipschitz constant of a grid value's interpolant (all nodes; two passes, memory
/// independent of the grid beyond `v`).
pub fn compute_grid(
    p: &ProblemModel,
    m: &IntervalModel,
    values: &[f64],
    v: &[Ival],
) -> GridLipschitz {
    let h: Vec<BigRational> = p.axes.iter().map(|a| a.spacing()).collect();
    compute_with_spacing(m, values, v, &h)
}

/// [`compute_grid`] with the spacings given (exact, one per axis).
fn compute_with_spacing(
    m: &IntervalModel,
    values: &[f64],
    v: &[Ival],
    h: &[BigRational],
) -> GridLipschitz {
    let hinv: Vec<Ival> = h.iter().map(|x| ival::ONE / enclose(x)).collect();
    let bound = |idx: &[usize], flat: usize| node_bound(m, v, &hinv, idx, flat);
    let ext = fold_nodes(
        m,
        || Extremes {
            upper: 0.0,
            lower: 0.0,
            counts: vec![0; EDGES.len() + 1],
        },
        |e, idx, flat| {
            let b = bound(idx, flat);
            e.upper = e.upper.max(b.sup());
            e.lower = e.lower.max(b.inf());
            e.counts[histogram_slot(b.sup(), &EDGES)] += 1;
        },
        |mut a, b| {
            a.upper = a.upper.max(b.upper);
            a.lower = a.lower.max(b.lower);
            a.counts
                .iter_mut()
                .zip(&b.counts)
                .for_each(|(x, y)| *x += y);
            a
        },
    );
    let lower = ext.lower;
    // pass 2: the nodes that can attain the maximum (kept only while few enough)
    let (count, nodes) = fold_nodes(
        m,
        || (0usize, Vec::new()),
        |(c, list), idx, flat| {
            if bound(idx, flat).sup() >= lower {
                *c += 1;
                if list.len() <= EXACT_CANDIDATES {
                    list.push(flat);
                }
            }
        },
        |(c1, mut l1), (c2, l2)| {
            l1.extend(l2);
            l1.truncate(EXACT_CANDIDATES + 1);
            (c1 + c2, l1)
        },
    );
    let exact = (count <= EXACT_CANDIDATES).then(|| {
        let (q, node) = nodes
            .par_iter()
            .map(|&c| (exact_node(m, values, h, c), c))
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
        (q.to_string(), node)
    });
    GridLipschitz {
        exact,
        upper: ext.upper,
        lower,
        nodes: m.node_count,
        candidates: count,
        histogram: histogram_bins(&ext.counts, &EDGES),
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
        .map(|(q, node)| (q.parse::<BigRational>().ok(), *node));
    let (proved, how, pass): (String, String, ClaimTest) = match exact {
        Some((Some(q), node)) => {
            let e = enclose(&q);
            let qq = q.clone();
            (
                print_upper(e.sup()),
                format!(
                    "the multilinear interpolant is L-Lipschitz for the inf-norm on states with L = max over cells and vertices of sum_i |dV_i| / h_i = max over nodes of sum_i max(incident |dV_i|) / h_i = {} exactly (~{}), attained at node {} ({} nodes, {} candidate nodes evaluated in rationals)",
                    crate::verify::exact::fmt_rational(&q),
                    print_upper(e.sup()),
                    crate::verify::interval_model::index_text(&node_index(m, node)),
                    g.nodes,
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
                "the multilinear interpolant is L-Lipschitz for the inf-norm on states with L <= {} (interval bound over {} nodes; {} nodes could attain it, too many to evaluate exactly)",
                print_upper(upper),
                g.nodes,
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

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::format::limits::Limits;
    use num_bigint::BigInt;

    /// The per-cell definition (the checker's former kernel): per cell, (max over vertices
    /// of the sup, of the inf) of the interval vertex sums, and the exact constant.
    fn per_cell(
        m: &IntervalModel,
        values: &[f64],
        v: &[Ival],
        h: &[BigRational],
    ) -> (f64, f64, BigRational) {
        let n = m.dim;
        let hinv: Vec<Ival> = h.iter().map(|x| ival::ONE / enclose(x)).collect();
        let cells: Vec<usize> = m.shape.iter().map(|s| s - 1).collect();
        let (mut hi, mut lo, mut ex) = (0.0f64, 0.0f64, BigRational::zero());
        for flat in 0..cells.iter().product::<usize>() {
            let mut r = flat;
            let mut base = 0;
            for k in (0..n).rev() {
                base += (r % cells[k]) * m.strides[k];
                r /= cells[k];
            }
            let at = |e: usize| {
                base + (0..n)
                    .filter(|k| (e >> k) & 1 == 1)
                    .map(|k| m.strides[k])
                    .sum::<usize>()
            };
            for e in 0..(1usize << n) {
                let (mut s, mut q) = (ival::ZERO, BigRational::zero());
                for i in 0..n {
                    let (a, b) = (at(e & !(1 << i)), at(e | (1 << i)));
                    s += ival::abs(v[b] - v[a]) * hinv[i];
                    q += (rat(values[b]).unwrap() - rat(values[a]).unwrap()).abs() / &h[i];
                }
                hi = hi.max(s.sup());
                lo = lo.max(s.inf());
                if q > ex {
                    ex = q;
                }
            }
        }
        (hi, lo, ex)
    }

    /// A model with the given shape (only its dimension, shape and strides are read here).
    fn model(shape: &[usize]) -> IntervalModel {
        let p = crate::verify::interval_model::tests::di_problem(3);
        let mut m = IntervalModel::new(&ProblemModel::from_format(&p, &Limits::default()).unwrap());
        m.dim = shape.len();
        m.shape = shape.to_vec();
        m.strides = vec![1; shape.len()];
        for k in (0..shape.len().saturating_sub(1)).rev() {
            m.strides[k] = m.strides[k + 1] * shape[k + 1];
        }
        m.node_count = shape.iter().product();
        m
    }

    #[test]
    fn per_node_equals_the_per_cell_definition() {
        let shapes: [&[usize]; 7] = [
            &[2],
            &[9],
            &[5, 2],
            &[4, 7],
            &[3, 4, 5],
            &[2, 3, 2, 4],
            &[3, 3, 3, 3],
        ];
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for (t, shape) in shapes.iter().enumerate() {
            let m = model(shape);
            for trial in 0..4 {
                // few distinct values in some trials, so that ties and zero edges occur
                let distinct = if trial % 2 == 0 { 3 } else { 1 << 20 };
                let values: Vec<f64> = (0..m.node_count)
                    .map(|_| ((next() % distinct) as f64 - 1.5) * 0.37 / (1 + t) as f64)
                    .collect();
                let v: Vec<Ival> = values.iter().map(|&x| ival::point(x).unwrap()).collect();
                let h: Vec<BigRational> = (0..m.dim)
                    .map(|k| {
                        BigRational::new(
                            BigInt::from(1 + (next() % 9) as i64),
                            BigInt::from(3 + k as i64),
                        )
                    })
                    .collect();
                let g = compute_with_spacing(&m, &values, &v, &h);
                let (hi, lo, ex) = per_cell(&m, &values, &v, &h);
                assert_eq!(g.upper.to_bits(), hi.to_bits(), "{shape:?} trial {trial}");
                assert_eq!(g.lower.to_bits(), lo.to_bits(), "{shape:?} trial {trial}");
                let (q, node) = g.exact.clone().unwrap();
                assert_eq!(
                    q.parse::<BigRational>().unwrap(),
                    ex,
                    "{shape:?} trial {trial}"
                );
                assert_eq!(exact_node(&m, &values, &h, node), ex);
                assert!(g.candidates >= 1 && g.candidates <= m.node_count);
                let counted: u64 = g.histogram.iter().map(|b| b.cells).sum();
                assert_eq!(counted, m.node_count as u64);
            }
        }
    }
}
