//! The enclosure of the discrete operator at one node, and sweeps over all nodes.
//!
//! `(TV)_i = opt_u { w h(x_i) + gamma I[V](y_i(u)) }` (travel cost, paper eq.
//! bellman-discrete-stationary), and `(RV)_i = min( l(x_i), opt_u I[V](y_i(u)) )` (reach
//! cost), with opt = min for mode `reach` and max for mode `avoid` (semantics.md).
//!
//! Because gamma > 0 and w h(x_i) does not depend on u, opt_u {w h + gamma I_u} =
//! w h + gamma opt_u I_u exactly; the checker encloses the right-hand side. Interval `min`
//! and `max` enclose the min and max of any reals taken from their arguments, so the
//! enclosure of opt_u I_u contains the real opt_u I_u.

use super::interp::{self, AxisPieces, PieceError, MAX_DIM};
use super::interval_model::{IntervalModel, RowPlan};
use super::ival::{self, Ival};
use super::report::Progress;
use crate::format::problem_v1::{CostKind, Mode};
use rayon::prelude::*;

/// Nodes per parallel work item. Results do not depend on it or on the thread count:
/// every node is computed independently and the reductions are order-independent.
pub const CHUNK: usize = 2048;

/// What the structural checks saw during a sweep (reported by `contraction`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Structure {
    /// Foot boxes examined (nodes x actions).
    pub feet: u64,
    /// Foot boxes that failed a structural property.
    pub bad: u64,
    /// The first (smallest node, then action) failure.
    #[serde(with = "why_serde")]
    pub first_bad: Option<(usize, usize, &'static str)>,
    /// Foot boxes that met more than two cells on an axis (enclosed by the hull of all
    /// values instead; sound, only coarse).
    pub wide: u64,
}

/// Every reason a foot box can fail a structural property (the texts of
/// `PieceError::Structure`), so that a partial's reason reads back as one of them.
pub const STRUCTURE_FAILURES: [&str; 13] = [
    "empty foot box",
    "clamped foot box outside the grid box",
    "foot box misses a cell it was found to touch",
    "interpolation weights do not sum to 1",
    "foot box not in index range",
    "foot box meets no cell",
    "cell index too large",
    "interpolation weight outside [0, 1]",
    "exact foot coordinate too large",
    "dimension mismatch",
    "exact foot outside index range",
    "table index out of range",
    "unknown structural failure",
];

/// serde of a structural failure by its text (read back as one of [`STRUCTURE_FAILURES`]).
mod why_serde {
    use super::STRUCTURE_FAILURES;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    type Bad = Option<(usize, usize, &'static str)>;

    pub fn serialize<S: Serializer>(x: &Bad, s: S) -> Result<S::Ok, S::Error> {
        x.map(|(n, a, w)| (n, a, w.to_string())).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Bad, D::Error> {
        let x = Option::<(usize, usize, String)>::deserialize(d)?;
        Ok(x.map(|(n, a, w)| {
            let known = STRUCTURE_FAILURES.iter().find(|k| **k == w);
            (n, a, known.copied().unwrap_or(STRUCTURE_FAILURES[12]))
        }))
    }
}

impl Structure {
    fn note_bad(&mut self, node: usize, action: usize, why: &'static str) {
        self.bad += 1;
        let earlier = match self.first_bad {
            None => true,
            Some((n, a, _)) => (node, action) < (n, a),
        };
        if earlier {
            self.first_bad = Some((node, action, why));
        }
    }

    /// Merges two partial results (associative and commutative, so the result does not
    /// depend on how rayon splits the work).
    pub fn merge(self, o: Structure) -> Structure {
        let first_bad = match (self.first_bad, o.first_bad) {
            (Some(x), Some(y)) => Some(if (y.0, y.1) < (x.0, x.1) { y } else { x }),
            (x, None) => x,
            (None, y) => y,
        };
        Structure {
            feet: self.feet.saturating_add(o.feet),
            bad: self.bad.saturating_add(o.bad),
            first_bad,
            wide: self.wide.saturating_add(o.wide),
        }
    }
}

/// The running-cost part at node `idx`: w h(x_i) for the travel cost, l(x_i) for the reach
/// cost (semantics.md, "Costs").
pub fn node_cost(m: &IntervalModel, idx: &[usize]) -> Ival {
    // ||x_D||^2 = sum over D of x_k^2, each x_k an enclosure of lo_k + i_k h_k
    let mut norm_sq = ival::EMPTY;
    for (n, &k) in m.coords.iter().enumerate() {
        let sq = m
            .x_sq
            .get(k)
            .and_then(|t| t.get(idx.get(k).copied().unwrap_or(usize::MAX)));
        let sq = sq.copied().unwrap_or(ival::ENTIRE);
        norm_sq = if n == 0 { sq } else { norm_sq + sq };
    }
    match m.cost {
        CostKind::Travel => {
            // Off target (||x_D||^2 >= r^2 certainly): min(0, ||x_D|| - r) = 0 exactly.
            if ival::certainly_le(m.radius_sq, norm_sq) {
                return ival::ZERO;
            }
            // h = alpha min(0, ||x_D|| - r); the cost part is w h.
            let dist = ival::sqrt(norm_sq) - m.radius;
            m.w * (m.alpha * ival::min(ival::ZERO, dist))
        }
        CostKind::Reach => ival::sqrt(norm_sq) - m.radius,
    }
}

/// The interpolation pieces of the foot of node `idx` under action `u` on every axis, in
/// `axes`; `false` when the foot box is wide or failed a structural property (recorded in
/// `st`), and the caller must fall back to the hull of all values.
fn foot_pieces(
    m: &IntervalModel,
    idx: &[usize],
    u: usize,
    flat: usize,
    axes: &mut [AxisPieces; MAX_DIM],
    st: &mut Structure,
) -> bool {
    for k in 0..m.dim {
        // The pieces of the clamped foot on axis k (in index units): exact (RowPlan::Exact)
        // or from an interval box that contains it (RowPlan::PerNode).
        let done = match m.plans.get(k) {
            Some(RowPlan::Exact {
                j,
                own,
                n_j,
                entries,
            }) => {
                let i = idx.get(*j).copied().unwrap_or(usize::MAX);
                let offset = if *own { idx[k] } else { 0 };
                match entries.get(u * n_j + i) {
                    Some(Ok(e)) => interp::place(e, offset, m.shape[k], &mut axes[k])
                        .ok_or(PieceError::Structure("exact foot outside index range")),
                    Some(Err(e)) => Err(*e),
                    None => Err(PieceError::Structure("table index out of range")),
                }
            }
            // s_k = the row's terms + its shift, clamped or wrapped: each term an enclosure
            // of an exact real (system.rs), so the box contains the exact foot coordinate.
            _ => m.foot_axis(k, u, |j| idx[j]).map(|p| axes[k] = p),
        };
        match done {
            Ok(()) => {}
            Err(PieceError::Wide) => {
                st.wide += 1;
                return false;
            }
            Err(PieceError::Structure(why)) => {
                st.note_bad(flat, u, why);
                return false;
            }
        }
    }
    true
}

/// The enclosure of the interpolant of `values` on the pieces in `axes`.
fn eval_pieces(m: &IntervalModel, values: &[Ival], axes: &[AxisPieces; MAX_DIM]) -> Ival {
    let axes = &axes[..m.dim];
    interp::eval_simple(values, &m.strides, axes)
        .unwrap_or_else(|| interp::eval(values, &m.strides, axes, 0, 0))
}

/// The enclosure of I[V] at the foot of node `idx` under action `u`; `global` is the hull of
/// all values (the fallback for a wide box). Structural failures are recorded in `st`.
#[allow(clippy::too_many_arguments)]
fn foot_value(
    m: &IntervalModel,
    values: &[Ival],
    global: Ival,
    idx: &[usize],
    u: usize,
    flat: usize,
    axes: &mut [AxisPieces; MAX_DIM],
    st: &mut Structure,
) -> Ival {
    if foot_pieces(m, idx, u, flat, axes, st) {
        eval_pieces(m, values, axes)
    } else {
        global
    }
}

/// The optimum over actions (min for `reach`, max for `avoid`) of two enclosures.
fn opt(m: &IntervalModel, best: Ival, v: Ival) -> Ival {
    match m.mode {
        Mode::Reach => ival::min(best, v),
        Mode::Avoid => ival::max(best, v),
    }
}

/// The disturbances' optimum, opposite to the controls' (max for `reach`, min for `avoid`).
fn opp(m: &IntervalModel, best: Ival, v: Ival) -> Ival {
    match m.mode {
        Mode::Reach => ival::max(best, v),
        Mode::Avoid => ival::min(best, v),
    }
}

/// `opt_u opp_d g(a)` over the pairs a = u * nd + d (without a game nd = 1 and this is
/// `opt_u g(u)`). Interval min and max enclose the min and max of any reals from their
/// arguments, so the nested result encloses the exact nested optimum.
fn game(m: &IntervalModel, mut g: impl FnMut(usize) -> Ival) -> Ival {
    let nd = m.nd();
    let pairs = m.shift.len();
    let mut best = ival::EMPTY;
    for (u, first) in (0..pairs).step_by(nd).enumerate() {
        let mut inner = ival::EMPTY;
        for a in first..(first + nd).min(pairs) {
            let v = g(a);
            inner = if a == first { v } else { opp(m, inner, v) };
        }
        best = if u == 0 { inner } else { opt(m, best, inner) };
    }
    best
}

/// The enclosure of `opt_u opp_d I[V](y_i(u, d))` at node `flat` with multi-index `idx`.
#[allow(clippy::too_many_arguments)]
pub fn continuation(
    m: &IntervalModel,
    values: &[Ival],
    global: Ival,
    idx: &[usize],
    flat: usize,
    axes: &mut [AxisPieces; MAX_DIM],
    st: &mut Structure,
) -> Ival {
    game(m, |a| {
        st.feet += 1;
        foot_value(m, values, global, idx, a, flat, axes, st)
    })
}

/// A grid and the hull of its values.
#[derive(Clone, Copy)]
pub struct Field<'a> {
    pub values: &'a [Ival],
    pub global: Ival,
}

impl<'a> Field<'a> {
    /// The field of `values` (computes the hull).
    pub fn new(values: &'a [Ival]) -> Field<'a> {
        Field {
            values,
            global: global_hull(values),
        }
    }
}

/// The gated continuation `opt_u g_u` with g_u = I[V](y_u) where I[R](y_u) < 0 and 0 where
/// I[R](y_u) >= 0 (semantics.md, "Discretizations"): the enclosure is the enclosure of
/// I[V] when the one of I[R] is certainly negative, 0 when it is certainly >= 0, and their
/// hull otherwise (the true g_u is one of the two).
#[allow(clippy::too_many_arguments)]
pub fn continuation_gated(
    m: &IntervalModel,
    v: Field<'_>,
    r: Field<'_>,
    idx: &[usize],
    flat: usize,
    axes: &mut [AxisPieces; MAX_DIM],
    st: &mut Structure,
) -> Ival {
    game(m, |a| {
        let (iv, ir) = if foot_pieces(m, idx, a, flat, axes, st) {
            (
                eval_pieces(m, v.values, axes),
                eval_pieces(m, r.values, axes),
            )
        } else {
            (v.global, r.global)
        };
        st.feet += 1;
        if ival::certainly_lt(ir, ival::ZERO) {
            iv
        } else if ival::certainly_le(ival::ZERO, ir) {
            ival::ZERO
        } else {
            ival::hull(iv, ival::ZERO)
        }
    })
}

/// One gated travel step for all nodes: `out[i]` encloses w h(x_i) + gamma opt_u g_u with
/// the gate of [`continuation_gated`] from the companion `r`.
pub fn sweep_gated(
    m: &IntervalModel,
    src: &[Ival],
    companion: &[Ival],
    costs: &[Ival],
    out: &mut [Ival],
    progress: &Progress,
) -> Structure {
    let (v, r) = (Field::new(src), Field::new(companion));
    for_each_node(m, 0, out, progress, |idx, flat, axes, st| {
        let cost = costs.get(flat).copied().unwrap_or(ival::ENTIRE);
        combine(m, cost, continuation_gated(m, v, r, idx, flat, axes, st))
    })
}

/// Fills `out[i]` with `node(idx, first + i, axes, st)` for the nodes `first..first +
/// out.len()`, in parallel chunks (each node independent; the structure counts merged
/// order-independently).
fn for_each_node(
    m: &IntervalModel,
    first: usize,
    out: &mut [Ival],
    progress: &Progress,
    node: impl Fn(&[usize], usize, &mut [AxisPieces; MAX_DIM], &mut Structure) -> Ival + Sync,
) -> Structure {
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(ci, chunk)| {
            let start = first + ci * CHUNK;
            let mut idx = m.multi_index(start);
            let mut axes = [AxisPieces::default(); MAX_DIM];
            let mut st = Structure::default();
            for (o, slot) in chunk.iter_mut().enumerate() {
                *slot = node(&idx, start + o, &mut axes, &mut st);
                advance(&mut idx, &m.shape);
            }
            progress.inc(chunk.len());
            st
        })
        .reduce(Structure::default, Structure::merge)
}

/// Combines the cost part and the continuation: w h + gamma opt_u I_u (travel; gamma > 0,
/// so gamma opt_u = opt_u gamma) or min(l, opt_u I_u) (reach).
pub fn combine(m: &IntervalModel, cost: Ival, cont: Ival) -> Ival {
    match m.cost {
        CostKind::Travel => m.gamma.mul_add(cont, cost),
        CostKind::Reach => ival::min(cost, cont),
    }
}

/// The enclosure of (TV)_i (travel) or (RV)_i (reach) at node `flat` with multi-index
/// `idx`, given its cost part `cost` ([`node_cost`]).
#[allow(clippy::too_many_arguments)]
pub fn enclose_node(
    m: &IntervalModel,
    values: &[Ival],
    global: Ival,
    cost: Ival,
    idx: &[usize],
    flat: usize,
    axes: &mut [AxisPieces; MAX_DIM],
    st: &mut Structure,
) -> Ival {
    let cont = continuation(m, values, global, idx, flat, axes, st);
    combine(m, cost, cont)
}

/// Hull of all values (exact; order-independent).
pub fn global_hull(values: &[Ival]) -> Ival {
    values
        .par_chunks(CHUNK)
        .map(|c| c.iter().fold(ival::EMPTY, |a, &v| ival::hull(a, v)))
        .reduce(|| ival::EMPTY, ival::hull)
}

/// Advances a C-order multi-index by one node.
fn advance(idx: &mut [usize], shape: &[usize]) {
    for k in (0..idx.len()).rev() {
        idx[k] += 1;
        if idx[k] < shape[k] {
            return;
        }
        idx[k] = 0;
    }
}

/// The cost parts of all nodes.
pub fn all_costs(m: &IntervalModel) -> Vec<Ival> {
    let mut out = vec![ival::ZERO; m.node_count];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(ci, chunk)| {
            let mut idx = m.multi_index(ci * CHUNK);
            for slot in chunk.iter_mut() {
                *slot = node_cost(m, &idx);
                advance(&mut idx, &m.shape);
            }
        });
    out
}

/// One application of the operator to all nodes: `out[i]` encloses (T src)_i, or (R src)_i.
/// `costs` are the cost parts ([`all_costs`]); `None` computes them on the fly.
pub fn sweep(
    m: &IntervalModel,
    src: &[Ival],
    costs: Option<&[Ival]>,
    out: &mut [Ival],
    progress: &Progress,
) -> Structure {
    sweep_from(m, src, costs, 0, out, progress)
}

/// [`sweep`] of the nodes `first..first + out.len()` only (a shard's slice), with the cost
/// parts computed on the fly: `out[i]` encloses (T src)_{first + i}.
pub fn sweep_slice(
    m: &IntervalModel,
    src: &[Ival],
    first: usize,
    out: &mut [Ival],
    progress: &Progress,
) -> Structure {
    sweep_from(m, src, None, first, out, progress)
}

fn sweep_from(
    m: &IntervalModel,
    src: &[Ival],
    costs: Option<&[Ival]>,
    first: usize,
    out: &mut [Ival],
    progress: &Progress,
) -> Structure {
    let global = global_hull(src);
    for_each_node(m, first, out, progress, |idx, flat, axes, st| {
        let cost = match costs {
            Some(c) => c.get(flat).copied().unwrap_or(ival::ENTIRE),
            None => node_cost(m, idx),
        };
        enclose_node(m, src, global, cost, idx, flat, axes, st)
    })
}

/// The largest `f(i)` over `i < n` and the smallest index attaining it; NaN counts as
/// +inf. The answer is the same for every thread count: each chunk keeps its first
/// maximum, and the merge prefers the larger value, then the smaller index.
pub fn argmax(n: usize, f: impl Fn(usize) -> f64 + Sync) -> (f64, usize) {
    let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    let best = |x: (f64, usize), y: (f64, usize)| match x.0.total_cmp(&y.0) {
        std::cmp::Ordering::Greater => x,
        std::cmp::Ordering::Less => y,
        std::cmp::Ordering::Equal => {
            if x.1 <= y.1 {
                x
            } else {
                y
            }
        }
    };
    let chunks = n.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .map(|ci| {
            let (start, end) = (ci * CHUNK, ((ci + 1) * CHUNK).min(n));
            (start..end).fold((f64::NEG_INFINITY, usize::MAX), |r, i| {
                best(r, (key(f(i)), i))
            })
        })
        .reduce(|| (f64::NEG_INFINITY, usize::MAX), best)
}

/// max_i sup |a_i - b_i| (exact: `mag` of an outward-rounded difference) and the smallest
/// index where it is attained.
pub fn max_distance(a: &[Ival], b: &[Ival]) -> (f64, usize) {
    let n = a.len().min(b.len());
    argmax(n, |i| match (a.get(i), b.get(i)) {
        (Some(&x), Some(&y)) => ival::mag(x - y),
        _ => f64::INFINITY,
    })
}

/// Point intervals of finite values; `Err(flat index)` of the first non-finite value.
pub fn points(values: &[f64]) -> Result<Vec<Ival>, usize> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| ival::point(v).ok_or(i))
        .collect()
}

/// The enclosures (inf, sup) of (TV)_i (or (RV)_i) for every node, for the grid `values`
/// (differential tests). `None` if a value is not finite or the length is wrong.
pub fn enclose_all(m: &IntervalModel, values: &[f64]) -> Option<Vec<(f64, f64)>> {
    if values.len() != m.node_count {
        return None;
    }
    let src = points(values).ok()?;
    let mut out = vec![ival::EMPTY; m.node_count];
    sweep(m, &src, None, &mut out, &Progress::hidden());
    Some(out.iter().map(|x| (x.inf(), x.sup())).collect())
}

/// The enclosures of one node's parts, as (inf, sup) pairs (differential tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeParts {
    /// w h(x_i) (travel) or l(x_i) (reach).
    pub cost: (f64, f64),
    /// `opt_u I[V](y_i(u))`.
    pub continuation: (f64, f64),
    /// (TV)_i or (RV)_i.
    pub value: (f64, f64),
}

/// [`NodeParts`] for every node (sequential; for tests). `None` if a value is not finite
/// or the length is wrong.
pub fn enclose_parts(m: &IntervalModel, values: &[f64]) -> Option<Vec<NodeParts>> {
    if values.len() != m.node_count {
        return None;
    }
    let src = points(values).ok()?;
    let global = global_hull(&src);
    let mut axes = [AxisPieces::default(); MAX_DIM];
    let mut st = Structure::default();
    let mut idx = m.multi_index(0);
    let pair = |x: Ival| (x.inf(), x.sup());
    let mut out = Vec::with_capacity(m.node_count);
    for flat in 0..m.node_count {
        let cost = node_cost(m, &idx);
        let cont = continuation(m, &src, global, &idx, flat, &mut axes, &mut st);
        out.push(NodeParts {
            cost: pair(cost),
            continuation: pair(cont),
            value: pair(combine(m, cost, cont)),
        });
        advance(&mut idx, &m.shape);
    }
    Some(out)
}

#[cfg(test)]
mod structure_tests {
    use super::STRUCTURE_FAILURES;

    /// Every `PieceError::Structure` text in the sources is in the list a partial's reason is
    /// read back against (else a combined `contraction` row would read "unknown").
    #[test]
    fn every_structural_failure_text_is_listed() {
        let sources = [include_str!("interp.rs"), include_str!("operator.rs")];
        let mut seen = 0;
        for src in sources {
            for part in src.split("PieceError::Structure(").skip(1) {
                let Some(open) = part.find('"') else { continue };
                if !part[..open].trim().is_empty() {
                    continue; // a pattern such as `Structure(why)` or `Structure(_)`
                }
                let rest = &part[open + 1..];
                let Some(close) = rest.find('"') else {
                    continue;
                };
                let text = &rest[..close];
                if text.contains('\n') {
                    continue; // this test's own split pattern
                }
                assert!(STRUCTURE_FAILURES.contains(&text), "not listed: {text}");
                seen += 1;
            }
        }
        assert!(seen >= 12, "{seen}");
    }
}
