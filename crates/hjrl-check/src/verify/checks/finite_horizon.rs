//! `finite_horizon`: the shipped grid lies within the claimed distance of the K-step
//! recursion from V_0 = 0 (travel cost) or R_0 = l (reach cost), recomputed in interval
//! arithmetic.

use crate::format::decimal::Dec;
use crate::format::problem_v1::{CostKind, SignGate};
use crate::format::report_v1::CheckReport;
use crate::verify::exact::{le_f64_rat, print_lower, print_upper};
use crate::verify::interval_model::{index_text, IntervalModel};
use crate::verify::ival::{self, Ival};
use crate::verify::operator::{self, Structure};
use crate::verify::report::{self, Progress};

#[doc = include_str!("../../../../../proofs-notes/finite_horizon.md")]
pub mod note {}

/// What the recursion proved.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FiniteResult {
    /// K.
    pub steps: u64,
    /// >= max_i max(|V_i - lo_i|, |V_i - hi_i|) where [lo_i, hi_i] encloses (T^K 0)_i.
    #[serde(with = "crate::verify::shard::bits")]
    pub distance_hi: f64,
    pub node: usize,
    /// A lower bound on the distance from V_node to the true value (for messages).
    #[serde(with = "crate::verify::shard::bits")]
    pub lo_at_node: f64,
    /// The widest final enclosure (rounded up) and where.
    #[serde(with = "crate::verify::shard::bits")]
    pub widest: f64,
    pub widest_node: usize,
    /// What the sweeps saw (for `contraction`).
    pub structure: Structure,
}

/// Runs the K-step interval recursion and compares with the shipped point values `v`.
pub fn compute(m: &IntervalModel, v: &[Ival], steps: u64, progress: &Progress) -> FiniteResult {
    let costs = operator::all_costs(m);
    // V_0 = 0 (travel); R_0 = l (reach)
    let mut cur = match m.cost {
        CostKind::Travel => vec![ival::ZERO; m.node_count],
        CostKind::Reach => costs.clone(),
    };
    let mut next = vec![ival::EMPTY; m.node_count];
    let mut structure = Structure::default();
    if m.sign_gate == SignGate::Reach && m.cost == CostKind::Travel {
        // the gated travel recursion with its reach companion R_0 = l, R_k = R R_{k-1}
        // (semantics.md, "Discretizations"): both step from the same k - 1
        let mut mr = m.clone();
        mr.cost = CostKind::Reach;
        let costs_r = operator::all_costs(&mr);
        let mut cur_r = costs_r.clone();
        let mut next_r = vec![ival::EMPTY; m.node_count];
        for _ in 0..steps {
            let st = operator::sweep_gated(m, &cur, &cur_r, &costs, &mut next, progress);
            structure = structure.merge(st);
            operator::sweep(
                &mr,
                &cur_r,
                Some(&costs_r),
                &mut next_r,
                &Progress::hidden(),
            );
            std::mem::swap(&mut cur, &mut next);
            std::mem::swap(&mut cur_r, &mut next_r);
        }
    } else {
        for _ in 0..steps {
            let st = operator::sweep(m, &cur, Some(&costs), &mut next, progress);
            structure = structure.merge(st);
            std::mem::swap(&mut cur, &mut next);
        }
    }
    let (distance_hi, node) = operator::max_distance(v, &cur);
    let lo_at_node = match (v.get(node), cur.get(node)) {
        (Some(&a), Some(&b)) => ival::mig(a - b),
        _ => 0.0,
    };
    let (widest, widest_node) = operator::argmax(cur.len(), |i| {
        cur.get(i).map_or(f64::INFINITY, |&x| ival::wid(x))
    });
    FiniteResult {
        steps,
        distance_hi,
        node,
        lo_at_node,
        widest,
        widest_node,
        structure,
    }
}

/// The check (it verifies `claims.bellman_residual` for a finite-horizon certificate).
pub fn check(m: &IntervalModel, claim: Option<&Dec>, r: &FiniteResult) -> CheckReport {
    let at = |n: usize| {
        let idx = m.multi_index(n);
        format!("node {} x = {}", index_text(&idx), m.coordinates_text(&idx))
    };
    let what = match m.cost {
        CostKind::Travel if m.sign_gate == SignGate::Reach => {
            format!("(T_gated^{} 0)_i", r.steps)
        }
        CostKind::Travel => format!("(T^{} 0)_i", r.steps),
        CostKind::Reach => format!("(R^{} l)_i", r.steps),
    };
    let widest = format!(
        "widest final enclosure {} at {}",
        print_upper(r.widest),
        at(r.widest_node)
    );
    let proved = Some(print_upper(r.distance_hi));
    let Some(claim) = claim else {
        return report::check(
            "finite_horizon",
            false,
            None,
            proved,
            format!(
                "claims.bellman_residual: missing; proved max_i |V_i - {what}| <= {} ({widest})",
                print_upper(r.distance_hi)
            ) + report::SCHEME_GAP,
        );
    };
    let claimed_residual = claim.to_rational();
    let pass = le_f64_rat(r.distance_hi, &claimed_residual);
    let detail = if pass {
        format!(
            "max_i |V_i - {what}| <= {} <= claimed {claim} (K = {} steps); maximum at {}; {widest}",
            print_upper(r.distance_hi),
            r.steps,
            at(r.node)
        )
    } else if !le_f64_rat(r.lo_at_node, &claimed_residual) {
        format!(
            "{}: |V - {what}| >= {} > claimed {claim} (the claim is false); {widest}",
            at(r.node),
            print_lower(r.lo_at_node)
        )
    } else {
        format!(
            "{}: |V - {what}| <= {} exceeds the claimed {claim} (the claim cannot be proved); {widest}",
            at(r.node),
            print_upper(r.distance_hi)
        )
    };
    report::check(
        "finite_horizon",
        pass,
        Some(claim.to_string()),
        proved,
        detail + report::SCHEME_GAP,
    )
}
