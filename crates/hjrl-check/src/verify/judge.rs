//! Judging: the report's rows from what the checks measured ([`super::measure`]), the claims
//! taken from the ledger in the order the rows appear. The same for an unsharded run and
//! for `combine`; nothing here measures anything but the cheap ROI bounds of a hint.

use super::checks::{
    self, bellman_residual, contraction, finite_horizon, fixed_point_distance, hjb_residual,
    integrity::{Loaded, Parsed},
    lipschitz,
};
use super::claims::Ledger;
use super::interval_model::IntervalModel;
use super::measure::{usable, GridMeasured, NetMeasured};
use super::network::partition::{Outcome, RoiCells};
use super::report;
use crate::format::box_hint::BoxHint;
use crate::format::problem_v1::CostKind;
use crate::format::report_v1::{CheckReport, Status};

/// A row for a measurement a merged partial lacks (`measure::validate` refuses such
/// partials first; this keeps a bug from passing silently).
fn not_measured(name: &str) -> CheckReport {
    report::check(
        name,
        false,
        None,
        None,
        "not measured: no shard's partial result holds this check",
    )
}

/// The rows of a grid value's checks.
pub fn grid(
    loaded: &Loaded,
    m: &IntervalModel,
    allow_undecided: bool,
    g: &GridMeasured,
    ledger: &mut Ledger,
    out: &mut Vec<CheckReport>,
) {
    let modulus = ledger.contraction_modulus();
    let residual_claim = ledger.bellman_residual();
    match (&g.residual, &g.finite) {
        (Some(r), _) => {
            out.push(contraction::check(m, modulus.as_ref(), &r.structure));
            let residual = bellman_residual::check(m, residual_claim.as_ref(), r);
            let passed = residual.status == Status::Pass;
            out.push(residual);
            out.push(fixed_point_distance::check(m, r, passed));
        }
        (None, Some(f)) => {
            out.push(contraction::check(m, modulus.as_ref(), &f.structure));
            out.push(finite_horizon::check(m, residual_claim.as_ref(), f));
        }
        (None, None) => out.push(not_measured("bellman_residual")),
    }
    let lip_claim = ledger.lipschitz();
    out.push(match &g.lipschitz {
        Some(l) => lipschitz::check_grid(&loaded.problem, m, l, lip_claim.as_ref()),
        None => not_measured("lipschitz"),
    });
    if m.cost == CostKind::Travel {
        ledger.decline(
            "hjb_residual",
            "a grid value's interpolant is not differentiable across cells; the HJB residual is checked for network values only",
        );
    } else {
        ledger.decline(
            "hjb_residual",
            "the HJB residual is defined for the travel cost of a network value",
        );
    }
    sign(loaded, m, allow_undecided, g.sign.as_ref(), ledger, out);
}

/// The `sign` row (when claimed): from the tally, or saying why the hint is missing or
/// malformed.
fn sign(
    loaded: &Loaded,
    m: &IntervalModel,
    allow_undecided: bool,
    tally: Option<&checks::sign::SignTally>,
    ledger: &mut Ledger,
    out: &mut Vec<CheckReport>,
) {
    let Some(claim) = ledger.sign() else { return };
    out.push(match (&loaded.hints.sign, tally) {
        (Some(Err(why)), _) => checks::sign::malformed_hint_row(why),
        (None, _) => checks::sign::missing_hint_row(&loaded.problem, m, &claim, allow_undecided),
        (Some(Ok(_)), Some(t)) => checks::sign::check(m, &claim, t, allow_undecided),
        (Some(Ok(_)), None) => not_measured("sign"),
    });
}

/// A partition's outcome as measured, with the hint's start cells (`Err`: why not).
fn partition(
    loaded: &Loaded,
    measured: &Result<Outcome, String>,
    hint: &Parsed<BoxHint>,
) -> Result<(Outcome, RoiCells), String> {
    let out = measured.clone()?.finished();
    let roi = RoiCells::of_hint(&loaded.problem, usable(hint)?)?;
    Ok((out, roi))
}

/// The failed row of a check without a usable hint; a check that is neither claimed nor
/// hinted has no row (nothing was claimed and nothing could be looked at).
fn hint_failure(
    out: &mut Vec<CheckReport>,
    name: &str,
    claim: Option<&crate::format::decimal::Dec>,
    role: &str,
    why: &str,
    hint: &Parsed<BoxHint>,
) {
    if claim.is_some() || hint.is_some() {
        out.push(checks::hint_row(name, claim, role, why));
    }
}

/// The rows of a network value's checks (infinite horizon); returns the HJB check's
/// per-cell bounds for `--hjb-cells-out`.
pub fn network(
    loaded: &Loaded,
    m: &IntervalModel,
    allow_undecided: bool,
    nm: &NetMeasured,
    ledger: &mut Ledger,
    out: &mut Vec<CheckReport>,
) -> Option<(Vec<usize>, Vec<f64>)> {
    out.push(contraction::check_network(
        m,
        ledger.contraction_modulus().as_ref(),
    ));
    let residual_claim = ledger.bellman_residual();
    let (row, sup) = match partition(loaded, &nm.residual, &loaded.hints.residual) {
        Ok((out, roi)) => {
            let r = bellman_residual::NetworkResidual { out, roi };
            (
                bellman_residual::check_network(residual_claim.as_ref(), &r),
                r.out.sup,
            )
        }
        Err(why) => (
            checks::hint_row(
                "bellman_residual",
                residual_claim.as_ref(),
                "hints.residual",
                &why,
            ),
            f64::INFINITY,
        ),
    };
    let passed = row.status == Status::Pass;
    out.push(row);
    out.push(fixed_point_distance::check_network(m, sup, passed));
    let lip_claim = ledger.lipschitz();
    let lip = match (&nm.lipschitz, usable(&loaded.hints.lipschitz)) {
        (Ok(parts), Ok(h)) => lipschitz::assemble_network(&loaded.problem, m, h, parts.clone()),
        (Err(why), _) => Err(why.clone()),
        (Ok(_), Err(why)) => Err(why),
    };
    match lip {
        Ok(r) => out.push(lipschitz::check_network(lip_claim.as_ref(), &r)),
        Err(why) => hint_failure(
            out,
            "lipschitz",
            lip_claim.as_ref(),
            "hints.lipschitz",
            &why,
            &loaded.hints.lipschitz,
        ),
    }
    let mut hjb_cells = None;
    if m.cost == CostKind::Travel {
        let hjb_claim = ledger.hjb_residual();
        let measured = nm.hjb.clone().unwrap_or_else(|| Err("not measured".into()));
        match partition(loaded, &measured, &loaded.hints.hjb_residual) {
            Ok((out_, roi)) => {
                let r = hjb_residual::HjbResidual { out: out_, roi };
                out.push(hjb_residual::check(hjb_claim.as_ref(), &r));
                hjb_cells = Some((r.roi.cells.clone(), r.out.per_cell.clone()));
            }
            Err(why) => hint_failure(
                out,
                "hjb_residual",
                hjb_claim.as_ref(),
                "hints.hjb_residual",
                &why,
                &loaded.hints.hjb_residual,
            ),
        }
    } else {
        ledger.decline(
            "hjb_residual",
            "the HJB residual is defined for the travel cost (the reach cost has no such HJB equation here)",
        );
    }
    sign(loaded, m, allow_undecided, nm.sign.as_ref(), ledger, out);
    hjb_cells
}
