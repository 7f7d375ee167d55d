//! `contraction`: the claimed modulus bounds gamma = e^{-lambda dt}, and the scheme has the
//! structure the contraction argument needs (paper, thm:contraction_fnl and
//! rem:num_contraction): clamped feet inside the grid box, interpolation weights in [0, 1]
//! summing to 1.

use crate::format::decimal::Dec;
use crate::format::report_v1::CheckReport;
use crate::verify::exact::{le_f64_rat, lt_rat_one, one_le_rat, print_lower, print_upper};
use crate::verify::interval_model::{index_text, HorizonSteps, IntervalModel};
use crate::verify::operator::Structure;
use crate::verify::report;

#[doc = include_str!("../../../../../proofs-notes/contraction.md")]
pub mod note {}

/// The check. `st` is what the sweeps saw (see [`crate::verify::interp::axis_pieces`]).
pub fn check(m: &IntervalModel, claim: Option<&Dec>, st: &Structure) -> CheckReport {
    let proved = Some(print_upper(m.gamma.sup()));
    let Some(claim) = claim else {
        return missing(proved);
    };
    let (modulus_ok, modulus_text) = modulus(m, claim);
    let claimed = Some(claim.to_string());
    let structure_text = structure(m, st);
    let pass = modulus_ok && st.bad == 0 && st.feet > 0;
    report::check(
        "contraction",
        pass,
        claimed,
        proved,
        format!("{modulus_text}; {structure_text}"),
    )
}

/// The check for a network value: only the modulus. The operator acts on functions of the
/// continuous state, (T W)(x) = opt_u { w h(x) + gamma W(x + dt f(x, u)) }, with no
/// interpolation, so its modulus in the sup norm is gamma (contraction.md).
pub fn check_network(m: &IntervalModel, claim: Option<&Dec>) -> CheckReport {
    let proved = Some(print_upper(m.gamma.sup()));
    let Some(claim) = claim else {
        return missing(proved);
    };
    let (ok, text) = modulus(m, claim);
    report::check(
        "contraction",
        ok,
        Some(claim.to_string()),
        proved,
        format!("{text}; network value: the operator on functions of the state, no interpolation"),
    )
}

/// The failed row of a certificate that claims no modulus.
fn missing(proved: Option<String>) -> CheckReport {
    report::check(
        "contraction",
        false,
        None,
        proved,
        "claims.contraction_modulus: missing; a certificate must claim a modulus",
    )
}

/// Whether gamma is proved <= the claimed modulus (and < 1 for an infinite horizon), with
/// the sentence saying so.
fn modulus(m: &IntervalModel, claim: &Dec) -> (bool, String) {
    let gamma_lo = m.gamma.inf();
    let gamma_hi = m.gamma.sup();
    let claimed_modulus = claim.to_rational();
    match m.horizon {
        HorizonSteps::Infinite => {
            let ok = le_f64_rat(gamma_hi, &claimed_modulus) && lt_rat_one(&claimed_modulus);
            let text = if ok {
                format!(
                    "gamma = e^(-lambda dt) <= {} <= claimed {claim} < 1: T is a contraction of modulus {claim} in the sup norm",
                    print_upper(gamma_hi)
                )
            } else if !lt_rat_one(&claimed_modulus) {
                format!("claimed modulus {claim} is not below 1")
            } else if !le_f64_rat(gamma_lo, &claimed_modulus) {
                format!(
                    "claimed modulus {claim} is below gamma = e^(-lambda dt) >= {}",
                    print_lower(gamma_lo)
                )
            } else {
                format!(
                    "cannot prove gamma <= claimed {claim}: gamma lies in [{}, {}]",
                    print_lower(gamma_lo),
                    print_upper(gamma_hi)
                )
            };
            (ok, text)
        }
        HorizonSteps::Finite { .. } if m.lambda_zero => {
            let ok = one_le_rat(&claimed_modulus);
            let text = if ok {
                format!("non-expansive (lambda = 0, finite horizon): gamma = 1 <= claimed {claim}")
            } else {
                format!(
                    "claimed modulus {claim} is below gamma = 1 (lambda = 0: the step is only non-expansive)"
                )
            };
            (ok, text)
        }
        HorizonSteps::Finite { .. } => {
            let ok = le_f64_rat(gamma_hi, &claimed_modulus);
            let text = if ok {
                format!(
                    "gamma = e^(-lambda dt) <= {} <= claimed {claim} (finite horizon)",
                    print_upper(gamma_hi)
                )
            } else {
                format!(
                    "cannot prove gamma <= claimed {claim}: gamma lies in [{}, {}]",
                    print_lower(gamma_lo),
                    print_upper(gamma_hi)
                )
            };
            (ok, text)
        }
    }
}

/// The sentence on the foot boxes' structure.
fn structure(m: &IntervalModel, st: &Structure) -> String {
    match st.first_bad {
        None if st.bad == 0 => format!(
            "structure: {} foot boxes, each clamped inside the grid box{}, interpolation weights in [0, 1] summing to 1{}",
            st.feet,
            if m.periodic.iter().any(|&p| p) {
                " (wrapped around its periodic axes)"
            } else {
                ""
            },
            if st.wide > 0 {
                format!(" ({} wide boxes enclosed by the hull of all values)", st.wide)
            } else {
                String::new()
            }
        ),
        None => format!("structure: {} foot boxes failed", st.bad),
        Some((node, pair, why)) => format!(
            "structure: {} foot box(es) failed; first at node {} x = {}, {}: {why}",
            st.bad,
            index_text(&m.multi_index(node)),
            m.coordinates_text(&m.multi_index(node)),
            if m.nd() > 1 {
                format!("action {} against disturbance {}", pair / m.nd(), pair % m.nd())
            } else {
                format!("action {pair}")
            }
        ),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::format::decimal::Dec;
    use crate::format::limits::Limits;
    use crate::format::problem_model::ProblemModel;
    use crate::format::report_v1::Status;

    fn model(lambda: &str, horizon: &str) -> IntervalModel {
        let text = format!(
            r#"{{"schema":"hjrl/problem/v1","system":{{"kind":"double_integrator"}},
            "controls":{{"box":{{"lo":["-1"],"hi":["1"]}},"actions":[["-1"],["1"]]}},
            "cost":{{"kind":"travel","alpha":"1","radius":"0.5","coords":[0,1]}},
            "mode":"reach","lambda":"{lambda}","dt":"0.05","horizon":{horizon},
            "grid":{{"axes":[{{"lo":"-1","hi":"1","nodes":5}},{{"lo":"-1","hi":"1","nodes":5}}],"boundary":"clamp"}}}}"#
        );
        let p = serde_json::from_str(&text).unwrap();
        IntervalModel::new(&ProblemModel::from_format(&p, &Limits::default()).unwrap())
    }

    fn claims(modulus: &str) -> Option<Dec> {
        Some(Dec::parse(modulus).unwrap())
    }

    fn ok_structure() -> Structure {
        Structure {
            feet: 50,
            ..Structure::default()
        }
    }

    #[test]
    fn modulus_against_gamma() {
        let m = model("1", "\"infinite\"");
        let pass = |c: &str| check(&m, claims(c).as_ref(), &ok_structure()).status == Status::Pass;
        assert!(pass("0.9512295"));
        assert!(pass("0.95122942450071402")); // the printed upper end itself
        assert!(!pass("0.951229424500714")); // below the upper end: not provable
        assert!(!pass("0.95"));
        assert!(!pass("1"));
        let m = model("0", "{\"finite\": \"0.5\"}");
        let r = check(&m, claims("1").as_ref(), &ok_structure());
        assert_eq!(r.status, Status::Pass);
        assert!(r
            .detail
            .contains("non-expansive (lambda = 0, finite horizon)"));
        assert_eq!(
            check(&m, claims("0.999").as_ref(), &ok_structure()).status,
            Status::Fail
        );
    }

    #[test]
    fn a_structural_failure_fails_the_check() {
        let m = model("1", "\"infinite\"");
        let st = Structure {
            feet: 50,
            bad: 2,
            first_bad: Some((7, 1, "interpolation weight outside [0, 1]")),
            wide: 0,
        };
        let r = check(&m, claims("0.96").as_ref(), &st);
        assert_eq!(r.status, Status::Fail);
        assert!(r.detail.contains("node (1, 2)"), "{}", r.detail);
        assert!(r.detail.contains("weight outside"), "{}", r.detail);
    }
}
