//! `hjrl/cert/v1`: a certificate, exactly as it is written on disk.
//!
//! A certificate names a problem (embedded verbatim), a value (a grid file referenced by
//! relative path and sha256) and claims. Claims are the only statements a checker verifies;
//! everything under `solver` and `hints` is untrusted information it never relies on.

use super::decimal::Dec;
use super::problem_v1::Problem;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Schema identifier of this format.
pub const CERT_SCHEMA: &str = "hjrl/cert/v1";

/// A certificate.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Certificate {
    /// Always `"hjrl/cert/v1"`.
    pub schema: String,
    /// The problem the value is claimed to solve, verbatim.
    pub problem: Problem,
    /// The value function.
    pub value: ValueRef,
    /// Untrusted hints a checker may use to find proofs (never to accept a claim).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hints: Option<Hints>,
    /// What the producer claims; every claim is checked or the verdict fails.
    pub claims: Claims,
    /// Producer statistics (method, iterations, timings); never read by a check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<serde_json::Value>,
}

/// A referenced file: a path relative to the certificate's folder and its sha256.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct FileRef {
    /// Relative path, inside the certificate's folder (no `..`, not absolute).
    pub path: String,
    /// Lower-case hex sha256 of the file's bytes.
    pub sha256: String,
}

/// The value function of a certificate.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct ValueRef {
    /// `grid`: a `.npy` array of node values (float64 or float32, little-endian, C order,
    /// axis k = state coordinate k).
    pub kind: ValueKind,
    pub path: String,
    pub sha256: String,
}

/// Kinds of value functions.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ValueKind {
    Grid,
}

/// Untrusted hints.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct Hints {
    /// The solver's greedy policy: a `.npy` of `<u2` action indices, one per node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<FileRef>,
}

/// The claims. Known claims are typed; any other key is kept so that a checker can refuse
/// it by name (`unchecked claim: NAME`) instead of silently ignoring it.
#[derive(Serialize, Deserialize, JsonSchema, Clone, Debug, PartialEq, Default)]
pub struct Claims {
    /// An upper bound on gamma = e^{-lambda dt}.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contraction_modulus: Option<Dec>,
    /// Infinite horizon: an upper bound on max_i |V_i - (T V)_i|. Finite horizon: an upper
    /// bound on max_i |V_i - (T^K 0)_i|.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bellman_residual: Option<Dec>,
    /// The value is within this of 0 on every cell proved outside the backward reachable
    /// tube (travel cost: |V| <= zero_tolerance; reach cost: V >= -zero_tolerance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_tolerance: Option<Dec>,
    /// At most this many cells whose proved classification contradicts the value's sign.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_sign_mismatches: Option<u64>,
    /// Claims this version does not know.
    #[serde(flatten)]
    pub other: BTreeMap<String, serde_json::Value>,
}
