//! `bellman_residual` (infinite horizon): max_i |V_i - (TV)_i| <= the claimed residual.

use crate::format::cert_v1::Claims;
use crate::format::report_v1::CheckReport;
use crate::verify::exact::{le_f64_rat, print_lower, print_upper};
use crate::verify::ival::{self, Ival};
use crate::verify::model::{index_text, IntervalModel};
use crate::verify::operator::{self, Structure};
use crate::verify::report::{self, Progress};

#[doc = include_str!("../../../proofs-notes/bellman_residual.md")]
pub mod note {}

/// The proved residual.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Residual {
    /// eps_hi >= max_i |V_i - (TV)_i| (an exact f64 bound).
    pub hi: f64,
    /// The smallest flat index attaining `hi`.
    pub node: usize,
    /// A lower bound on |V_node - (TV)_node| (for messages: it can refute a claim).
    pub lo_at_node: f64,
    /// What the sweep saw (for `contraction`).
    pub structure: Structure,
}

/// One interval sweep of T over the point values `v`, and the largest distance.
pub fn compute(m: &IntervalModel, v: &[Ival], progress: &Progress) -> Residual {
    let mut tv = vec![ival::EMPTY; m.node_count];
    let structure = operator::sweep(m, v, None, &mut tv, progress);
    let (hi, node) = operator::max_distance(v, &tv);
    let lo_at_node = match (v.get(node), tv.get(node)) {
        (Some(&a), Some(&b)) => ival::mig(a - b),
        _ => 0.0,
    };
    Residual {
        hi,
        node,
        lo_at_node,
        structure,
    }
}

/// The check.
pub fn check(m: &IntervalModel, claims: &Claims, r: &Residual) -> CheckReport {
    let idx = m.multi_index(r.node);
    let at = format!("node {} x = {}", index_text(&idx), m.coordinates_text(&idx));
    let proved = Some(print_upper(r.hi));
    let Some(claim) = &claims.bellman_residual else {
        return report::check(
            "bellman_residual",
            false,
            None,
            proved,
            format!(
                "claims.bellman_residual: missing; proved max_i |V_i - (TV)_i| <= {} (at {at})",
                print_upper(r.hi)
            ),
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
        detail,
    )
}
