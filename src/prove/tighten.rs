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

/// One claim set by `--tighten`: its name, its value before (if any) and after. The new
/// value is below the old one unless the old one could not be proved.
#[derive(Clone, Debug)]
pub struct Change {
    pub name: &'static str,
    pub old: Option<String>,
    pub new: String,
}

/// The claims of `claims` tightened to what the checker proves for the certificate at
/// `cert_path`; returns what changed.
pub fn tighten(
    cert_path: &Path,
    claims: &mut Claims,
    limits: &Limits,
) -> Result<Vec<Change>, InputError> {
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
            changed.push(Change {
                name,
                old: claim.as_ref().map(|d| d.to_string()),
                new: p.to_string(),
            });
            *claim = Some(p);
        }
        if row.name == "sign" {
            if let (Some(old), Some(&m)) = (
                claims.max_sign_mismatches,
                row.cells.as_ref().and_then(|c| c.get("mismatched")),
            ) {
                claims.max_sign_mismatches = Some(m);
                changed.push(Change {
                    name: "max_sign_mismatches",
                    old: Some(old.to_string()),
                    new: m.to_string(),
                });
            }
        }
    }
    Ok(changed)
}
