//! The certificate's claims as a ledger: a check *takes* the claims it verifies, and what
//! is left when the checks are done fails the verdict, one `unchecked_claim` row per claim.
//!
//! This is what makes "every parsed claim is consumed by a check" hold by construction:
//! [`Ledger::finish`] destructures [`Claims`] exhaustively (a new claim field does not
//! compile until it is listed there), and a claim reaches a check only by being taken.

use crate::format::cert_v1::Claims;
use crate::format::decimal::Dec;
use crate::format::report_v1::CheckReport;
use crate::verify::checks::unchecked_claim;

/// The claims the `sign` check verifies together.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SignClaim {
    pub zero_tolerance: Option<Dec>,
    pub max_sign_mismatches: Option<u64>,
    /// lower bounds on the proved inside and outside areas, in grid cells
    pub min_inside_cells: Option<Dec>,
    pub min_outside_cells: Option<Dec>,
}

impl SignClaim {
    /// The names of the claims made, in the certificate's spelling.
    pub fn names(&self) -> Vec<&'static str> {
        [
            self.zero_tolerance.as_ref().map(|_| "zero_tolerance"),
            self.max_sign_mismatches.map(|_| "max_sign_mismatches"),
            self.min_inside_cells
                .as_ref()
                .map(|_| "min_sign_inside_cells"),
            self.min_outside_cells
                .as_ref()
                .map(|_| "min_sign_outside_cells"),
        ]
        .into_iter()
        .flatten()
        .collect()
    }
}

/// The claims not yet taken by a check, and the rows of those declined on the way.
#[derive(Debug)]
pub struct Ledger {
    left: Claims,
    declined: Vec<CheckReport>,
}

impl Ledger {
    /// A ledger holding every claim of a certificate.
    pub fn new(claims: Claims) -> Ledger {
        Ledger {
            left: claims,
            declined: Vec::new(),
        }
    }

    /// Takes `claims.contraction_modulus`.
    pub fn contraction_modulus(&mut self) -> Option<Dec> {
        self.left.contraction_modulus.take()
    }

    /// Takes `claims.bellman_residual`.
    pub fn bellman_residual(&mut self) -> Option<Dec> {
        self.left.bellman_residual.take()
    }

    /// Takes `claims.lipschitz`.
    pub fn lipschitz(&mut self) -> Option<Dec> {
        self.left.lipschitz.take()
    }

    /// Takes `claims.hjb_residual`.
    pub fn hjb_residual(&mut self) -> Option<Dec> {
        self.left.hjb_residual.take()
    }

    /// Takes the sign claims (`zero_tolerance`, `max_sign_mismatches`,
    /// `min_sign_inside_cells`, `min_sign_outside_cells`); `None` when the certificate makes
    /// none of them.
    pub fn sign(&mut self) -> Option<SignClaim> {
        let s = SignClaim {
            zero_tolerance: self.left.zero_tolerance.take(),
            max_sign_mismatches: self.left.max_sign_mismatches.take(),
            min_inside_cells: self.left.min_sign_inside_cells.take(),
            min_outside_cells: self.left.min_sign_outside_cells.take(),
        };
        (s != SignClaim::default()).then_some(s)
    }

    /// Takes claim `name` (if present) without checking it: it becomes a failed
    /// `unchecked_claim` row saying `why`.
    pub fn decline(&mut self, name: &str, why: &str) {
        let present = match name {
            "contraction_modulus" => self.contraction_modulus().is_some(),
            "bellman_residual" => self.bellman_residual().is_some(),
            "lipschitz" => self.lipschitz().is_some(),
            "hjb_residual" => self.hjb_residual().is_some(),
            "zero_tolerance" => self.left.zero_tolerance.take().is_some(),
            "max_sign_mismatches" => self.left.max_sign_mismatches.take().is_some(),
            "min_sign_inside_cells" => self.left.min_sign_inside_cells.take().is_some(),
            "min_sign_outside_cells" => self.left.min_sign_outside_cells.take().is_some(),
            other => self.left.other.remove(other).is_some(),
        };
        if present {
            self.declined.push(unchecked_claim(name, why));
        }
    }

    /// The failed rows: every declined claim, then one per claim no check took.
    pub fn finish(self) -> Vec<CheckReport> {
        let Claims {
            contraction_modulus,
            bellman_residual,
            zero_tolerance,
            max_sign_mismatches,
            min_sign_inside_cells,
            min_sign_outside_cells,
            lipschitz,
            hjb_residual,
            other,
        } = self.left;
        let why = "no check of this value kind and horizon looks at it";
        let typed = [
            ("contraction_modulus", contraction_modulus.is_some()),
            ("bellman_residual", bellman_residual.is_some()),
            ("zero_tolerance", zero_tolerance.is_some()),
            ("max_sign_mismatches", max_sign_mismatches.is_some()),
            ("min_sign_inside_cells", min_sign_inside_cells.is_some()),
            ("min_sign_outside_cells", min_sign_outside_cells.is_some()),
            ("lipschitz", lipschitz.is_some()),
            ("hjb_residual", hjb_residual.is_some()),
        ];
        let mut out = self.declined;
        out.extend(
            typed
                .iter()
                .filter(|(_, present)| *present)
                .map(|(name, _)| unchecked_claim(name, why)),
        );
        out.extend(
            other
                .keys()
                .map(|name| unchecked_claim(name, "this checker has no check for it")),
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::report_v1::Status;

    fn all() -> Claims {
        let d = |s: &'static str| Some(Dec::literal(s));
        let mut c = Claims {
            contraction_modulus: d("0.9"),
            bellman_residual: d("1"),
            zero_tolerance: d("0"),
            max_sign_mismatches: Some(0),
            min_sign_inside_cells: d("1"),
            min_sign_outside_cells: d("1"),
            lipschitz: d("1"),
            hjb_residual: d("1"),
            ..Default::default()
        };
        c.other.insert("future".into(), serde_json::json!("1"));
        c
    }

    #[test]
    fn every_claim_left_fails() {
        let rows = Ledger::new(all()).finish();
        assert_eq!(rows.len(), 9);
        assert!(rows.iter().all(|r| r.status == Status::Fail));
    }

    #[test]
    fn taken_claims_leave_the_ledger() {
        let mut l = Ledger::new(all());
        assert!(l.contraction_modulus().is_some());
        assert!(l.bellman_residual().is_some());
        assert!(l.sign().is_some());
        assert!(l.sign().is_none());
        assert!(l.lipschitz().is_some());
        l.decline("hjb_residual", "not here");
        l.decline("bellman_residual", "already taken: no row");
        let rows = l.finish();
        let names: Vec<&str> = rows.iter().map(|r| r.detail.as_str()).collect();
        assert_eq!(rows.len(), 2, "{names:?}");
        assert!(names[0].contains("hjb_residual") && names[0].contains("not here"));
        assert!(names[1].contains("future"));
    }
}
