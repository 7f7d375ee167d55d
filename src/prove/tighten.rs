//! UNTRUSTED: `hjrl prove --tighten`: the tightest claims the hints support. The trusted
//! checker is run on the proved certificate and each upper-bound claim
//! (`contraction_modulus`, `bellman_residual`, `lipschitz`, `hjb_residual`) is replaced by
//! (or set to) the number the checker proved for it, an outward-rounded decimal, so the
//! claim holds by the same computation; `max_sign_mismatches` becomes the mismatched cells
//! counted over every cell. Claims the checker proves nothing for are left as they are.

use crate::format::cert_v1::Claims;
use crate::format::decimal::Dec;
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::verify;
use std::path::Path;

/// The claims of `claims` tightened to what the checker proves for the certificate at
/// `cert_path`; returns the names changed.
pub fn tighten(
    cert_path: &Path,
    claims: &mut Claims,
    limits: &Limits,
) -> Result<Vec<&'static str>, InputError> {
    let opts = verify::Options {
        limits: *limits,
        classify_all: true,
        ..Default::default()
    };
    let report = verify::run(cert_path, &opts)?;
    let mut changed = Vec::new();
    for row in &report.checks {
        let proved = row.proved.as_deref().and_then(|t| Dec::parse(t).ok());
        let slot = match row.name.as_str() {
            "contraction" => Some((&mut claims.contraction_modulus, "contraction_modulus")),
            "bellman_residual" => Some((&mut claims.bellman_residual, "bellman_residual")),
            "lipschitz" => Some((&mut claims.lipschitz, "lipschitz")),
            "hjb_residual" => Some((&mut claims.hjb_residual, "hjb_residual")),
            _ => None,
        };
        if let (Some((claim, name)), Some(p)) = (slot, proved) {
            *claim = Some(p);
            changed.push(name);
        }
        if row.name == "sign" && claims.max_sign_mismatches.is_some() {
            if let Some(m) = row.cells.as_ref().and_then(|c| c.get("mismatched")) {
                claims.max_sign_mismatches = Some(*m);
                changed.push("max_sign_mismatches");
            }
        }
    }
    Ok(changed)
}
