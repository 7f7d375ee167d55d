//! `bellman_residual` (infinite horizon): max_i |V_i - (TV)_i| <= the claimed residual.

use crate::format::box_hint::BoxHint;
use crate::format::decimal::Dec;
use crate::format::report_v1::CheckReport;
use crate::verify::exact::{le_f64_rat, print_lower, print_upper};
use crate::verify::interval_model::{index_text, IntervalModel};
use crate::verify::ival::{self, Ival};
use crate::verify::network::partition::{bound_hint_slice, CellBox, RoiCells};
use crate::verify::operator::{self, Structure};
use crate::verify::report::{self, Progress};

#[doc = include_str!("../../../../../proofs-notes/bellman_residual.md")]
pub mod note {}

/// The proved residual.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Residual {
    /// eps_hi >= max_i |V_i - (TV)_i| (an exact f64 bound).
    #[serde(with = "crate::verify::shard::bits")]
    pub hi: f64,
    /// The smallest flat index attaining `hi`.
    pub node: usize,
    /// A lower bound on |V_node - (TV)_node| (for messages: it can refute a claim).
    #[serde(with = "crate::verify::shard::bits")]
    pub lo_at_node: f64,
    /// What the sweep saw (for `contraction`).
    pub structure: Structure,
}

/// One interval sweep of T over the point values `v`, and the largest distance.
pub fn compute(m: &IntervalModel, v: &[Ival], progress: &Progress) -> Residual {
    compute_slice(m, v, 0..m.node_count, progress)
}

/// [`compute`] on the nodes `nodes` only (a shard's slice; T still reads every node's
/// value). An empty slice has `hi` = -inf ([`Residual::merge`]'s identity).
pub fn compute_slice(
    m: &IntervalModel,
    v: &[Ival],
    nodes: std::ops::Range<usize>,
    progress: &Progress,
) -> Residual {
    let nodes = nodes.start.min(v.len())..nodes.end.min(v.len());
    let mut tv = vec![ival::EMPTY; nodes.len()];
    let structure = operator::sweep_slice(m, v, nodes.start, &mut tv, progress);
    let own = v.get(nodes.clone()).unwrap_or(&[]);
    let (hi, local) = operator::max_distance(own, &tv);
    let lo_at_node = match (own.get(local), tv.get(local)) {
        (Some(&a), Some(&b)) => ival::mig(a - b),
        _ => 0.0,
    };
    Residual {
        hi,
        node: nodes.start.saturating_add(local),
        lo_at_node,
        structure,
    }
}

impl Residual {
    /// The residual of `self`'s nodes and `next`'s together: the larger bound, the smaller
    /// node on a tie (as [`operator::argmax`]).
    pub fn merge(self, next: Residual) -> Residual {
        let structure = self.structure.merge(next.structure);
        let take_next = match next.hi.total_cmp(&self.hi) {
            std::cmp::Ordering::Greater => true,
            std::cmp::Ordering::Less => false,
            std::cmp::Ordering::Equal => next.node < self.node,
        };
        let best = if take_next { next } else { self };
        Residual { structure, ..best }
    }
}

/// The check.
pub fn check(m: &IntervalModel, claim: Option<&Dec>, r: &Residual) -> CheckReport {
    let idx = m.multi_index(r.node);
    let at = format!("node {} x = {}", index_text(&idx), m.coordinates_text(&idx));
    let proved = Some(print_upper(r.hi));
    let Some(claim) = claim else {
        return report::check(
            "bellman_residual",
            false,
            None,
            proved,
            format!(
                "claims.bellman_residual: missing; proved max_i |V_i - (TV)_i| <= {} (at {at})",
                print_upper(r.hi)
            ) + report::SCHEME_GAP,
        );
    };
    let claimed_residual = claim.to_rational();
    let pass = le_f64_rat(r.hi, &claimed_residual);
    let detail = if pass {
        format!(
            "max_i |V_i - (TV)_i| <= {} <= claimed {claim}; maximum at {at}",
            print_upper(r.hi)
        )
    } else if le_f64_rat(r.lo_at_node, &claimed_residual) {
        format!(
            "{at}: |V - TV| <= {} exceeds the claimed {claim} (the claim cannot be proved)",
            print_upper(r.hi)
        )
    } else {
        format!(
            "{at}: |V - TV| >= {} > claimed {claim} (the claim is false)",
            print_lower(r.lo_at_node)
        )
    };
    report::check(
        "bellman_residual",
        pass,
        Some(claim.to_string()),
        proved,
        detail + report::SCHEME_GAP,
    )
}

/// The continuum residual of a network value on the hint's partition
/// (proofs-notes/network_residual.md, proofs-notes/box_hints.md).
pub struct NetworkResidual {
    pub out: crate::verify::network::partition::Outcome,
    pub roi: RoiCells,
}

/// Upper ends of the histogram's bins: 1, 2, 5 per decade from 1e-9 to 1 (the last bin is
/// [1, inf)).
const EDGES: [(f64, &str); 28] = [
    (1e-9, "1e-9"),
    (2e-9, "2e-9"),
    (5e-9, "5e-9"),
    (1e-8, "1e-8"),
    (2e-8, "2e-8"),
    (5e-8, "5e-8"),
    (1e-7, "1e-7"),
    (2e-7, "2e-7"),
    (5e-7, "5e-7"),
    (1e-6, "1e-6"),
    (2e-6, "2e-6"),
    (5e-6, "5e-6"),
    (1e-5, "1e-5"),
    (2e-5, "2e-5"),
    (5e-5, "5e-5"),
    (1e-4, "1e-4"),
    (2e-4, "2e-4"),
    (5e-4, "5e-4"),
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
];

/// Bounds the residual on every leaf of the hint `hints.residual` (a leaf marked 2 also gets
/// the Lipschitz bound); `Err` says why the hint is rejected.
pub fn compute_network(
    p: &crate::format::problem_model::ProblemModel,
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
    hint: &BoxHint,
) -> Result<NetworkResidual, String> {
    let out = compute_network_slice(p, m, net, hint, 0..usize::MAX)?.finished();
    Ok(NetworkResidual {
        out,
        roi: RoiCells::of_hint(p, hint)?,
    })
}

/// [`compute_network`] on the start cells `cells` of the hint only (a shard's slice): the
/// raw outcome ([`crate::verify::network::partition::Outcome::merge`]).
pub fn compute_network_slice(
    p: &crate::format::problem_model::ProblemModel,
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
    hint: &BoxHint,
    cells: std::ops::Range<usize>,
) -> Result<crate::verify::network::partition::Outcome, String> {
    use crate::verify::network::residual::BoxResidual;
    if !hint.duals.is_empty() {
        return Err("a residual hint carries no dual words".into());
    }
    let op = BoxResidual::new(p, m, net);
    let roi = RoiCells::of_hint(p, hint)?;
    let second = |_: usize, xc: &[f64], r: &[f64]| Some(op.lipschitz_bound(xc, r));
    let cells = cells.start.min(roi.count())..cells.end.min(roi.count());
    bound_hint_slice(&op, &roi, &hint.tokens, Some(&second), cells)
}

/// "on the box [a, b] x [c, d]".
pub fn box_text(roi: &RoiCells, piece: &CellBox) -> String {
    piece_text(roi, piece)
        .iter()
        .map(|[a, b]| format!("[{a}, {b}]"))
        .collect::<Vec<_>>()
        .join(" x ")
}

/// "K start cells of AxB, L leaves (S with the second bound), depth <= D".
pub fn partition_text(
    roi: &RoiCells,
    o: &crate::verify::network::partition::Outcome,
    second: &str,
) -> String {
    format!(
        "the hint's partition: {} start cells of {}, {} leaves{}, depth <= {}",
        roi.count(),
        roi.cells
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join("x"),
        o.leaves,
        if o.second > 0 {
            format!(" ({} with {second})", o.second)
        } else {
            String::new()
        },
        o.deepest
    )
}

pub fn piece_text(roi: &RoiCells, piece: &CellBox) -> Vec<[String; 2]> {
    roi.bounds(piece)
        .iter()
        .map(|b| [print_lower(b.inf()), print_upper(b.sup())])
        .collect()
}

/// The histogram of the per-cell bounds (1-2-5 bins; empty bins left out).
pub fn histogram(per_cell: &[f64]) -> Vec<crate::format::report_v1::HistogramBin> {
    histogram_with(per_cell, &EDGES)
}

/// The histogram of per-cell bounds over bins with the given upper ends (the last bin is
/// [last edge, inf); empty bins left out).
pub fn histogram_with(
    per_cell: &[f64],
    edges: &[(f64, &str)],
) -> Vec<crate::format::report_v1::HistogramBin> {
    let mut counts = vec![0u64; edges.len() + 1];
    for &b in per_cell {
        counts[histogram_slot(b, edges)] += 1;
    }
    histogram_bins(&counts, edges)
}

/// The bin of one bound: the first whose upper end is above it (the last bin past them all).
pub fn histogram_slot(b: f64, edges: &[(f64, &str)]) -> usize {
    edges
        .iter()
        .position(|&(edge, _)| b < edge)
        .unwrap_or(edges.len())
}

/// The report's bins from counts per slot (`edges.len() + 1` of them; empty bins left out).
pub fn histogram_bins(
    counts: &[u64],
    edges: &[(f64, &str)],
) -> Vec<crate::format::report_v1::HistogramBin> {
    counts
        .iter()
        .enumerate()
        .filter(|(_, &cells)| cells > 0)
        .map(|(i, &cells)| crate::format::report_v1::HistogramBin {
            lo: if i == 0 {
                "0".into()
            } else {
                edges[i - 1].1.into()
            },
            hi: edges.get(i).map_or("inf".into(), |d| d.1.into()),
            cells,
        })
        .collect()
}

/// The check of a network's residual claim.
pub fn check_network(claim: Option<&Dec>, r: &NetworkResidual) -> CheckReport {
    let o = &r.out;
    let how = format!(
        "sup over the ROI of |W(x) - (TW)(x)| <= {} (T with next states clamped to the ROI, or wrapped around its periodic axes), attained on the box {}; {}; |W - TW| >= {} at the center of {}",
        print_upper(o.sup),
        box_text(&r.roi, &o.worst),
        partition_text(&r.roi, o, "the Lipschitz bound"),
        print_lower(o.lower),
        box_text(&r.roi, &o.lower_at),
    );
    let proved = Some(print_upper(o.sup));
    let mut row = match claim {
        None => report::check(
            "bellman_residual",
            false,
            None,
            proved,
            format!("claims.bellman_residual: missing; proved {how}"),
        ),
        Some(claim) => super::bound_row(
            "bellman_residual",
            claim,
            le_f64_rat(o.sup, &claim.to_rational()),
            o.lower,
            print_upper(o.sup),
            &how,
        ),
    };
    row.attained_at = Some(piece_text(&r.roi, &o.worst));
    row.histogram = Some(histogram(&o.per_cell));
    row
}
