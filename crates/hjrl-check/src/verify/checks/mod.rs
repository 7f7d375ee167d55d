//! The reported checks: one file per check, file name == check name == note name.
//!
//! Two small checks live here: `unchecked_claim` (a claim nobody looked at fails the
//! verdict; see [`crate::verify::claims`]) and `problem_match` (`--problem`: the embedded problem is the one the user
//! holds).

pub mod bellman_residual;
pub mod contraction;
pub mod finite_horizon;
pub mod fixed_point_distance;
pub mod hjb_residual;
pub mod integrity;
pub mod lipschitz;
pub mod sign;

use crate::format::problem_v1::Problem;
use crate::format::report_v1::CheckReport;
use crate::format::{canonical_problem_json, sha256_hex};
use crate::verify::report;
use serde_json::Value;

/// The row of a claimed upper bound: `pass` (the proved bound is <= the claim, compared
/// exactly by the caller) or, when it is not, "cannot be proved" unless the proved lower
/// bound `lower` exceeds the claim: "the claim is false".
pub fn bound_row(
    name: &str,
    claim: &crate::format::decimal::Dec,
    pass: bool,
    lower: f64,
    proved: String,
    how: &str,
) -> CheckReport {
    let verdict = if pass {
        format!("<= claimed {claim}")
    } else if crate::verify::exact::le_f64_rat(lower, &claim.to_rational()) {
        format!("exceeds the claimed {claim} (the claim cannot be proved)")
    } else {
        format!("> claimed {claim} (the claim is false)")
    };
    report::check(
        name,
        pass,
        Some(claim.to_string()),
        Some(proved),
        format!("{how}; {verdict}"),
    )
}

/// The failed row of check `name` whose hint file `role` is missing or rejected (`why`):
/// nothing is bounded without it, and the checker does not search for one.
pub fn hint_row(
    name: &str,
    claim: Option<&crate::format::decimal::Dec>,
    role: &str,
    why: &str,
) -> CheckReport {
    report::check(
        name,
        false,
        claim.map(|c| c.to_string()),
        None,
        format!("{role}: {why}; the check bounds the partition a hint gives and does not search for one (`hjrl prove CERT` writes it)"),
    )
}

/// A failed `unchecked_claim` row for claim `name`, saying why.
pub fn unchecked_claim(name: &str, why: &str) -> CheckReport {
    report::check(
        "unchecked_claim",
        false,
        None,
        None,
        format!("unchecked claim: {name} (claims.{name}: {why})"),
    )
}

/// `problem_match`: the canonical JSON of the embedded problem equals that of `expected`.
pub fn problem_match(embedded: &Problem, expected: &Problem) -> CheckReport {
    let a = canonical_problem_json(embedded);
    let b = canonical_problem_json(expected);
    let (ha, hb) = (sha256_hex(a.as_bytes()), sha256_hex(b.as_bytes()));
    if a == b {
        return report::check(
            "problem_match",
            true,
            None,
            None,
            format!("the embedded problem equals the --problem file (canonical sha256 {ha})"),
        );
    }
    let where_ = match (
        serde_json::from_str::<Value>(&a),
        serde_json::from_str::<Value>(&b),
    ) {
        (Ok(va), Ok(vb)) => first_difference(&va, &vb, "problem").unwrap_or_default(),
        _ => String::new(),
    };
    report::check(
        "problem_match",
        false,
        None,
        None,
        format!(
            "the embedded problem differs from the --problem file at {where_} (canonical sha256 {ha} vs {hb})"
        ),
    )
}

fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!(
            "{}...",
            &s[..s.char_indices().nth(57).map_or(s.len(), |(i, _)| i)]
        )
    } else {
        s
    }
}

/// The first JSON path where `a` and `b` differ, with both values.
fn first_difference(a: &Value, b: &Value, path: &str) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(va, vb, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some(format!("{p} (only in the certificate)")),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| format!("{path}.{k} (only in the --problem file)"))
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                if let Some(d) = first_difference(va, vb, &format!("{path}[{i}]")) {
                    return Some(d);
                }
            }
            (x.len() != y.len()).then(|| format!("{path} (length {} vs {})", x.len(), y.len()))
        }
        _ if a == b => None,
        _ => Some(format!("{path}: {} vs {}", show(a), show(b))),
    }
}
