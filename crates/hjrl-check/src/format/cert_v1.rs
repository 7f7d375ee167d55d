//! `hjrl/cert/v1`: a certificate, exactly as it is written on disk.
//!
//! A certificate names a problem (embedded verbatim), a value (a grid file referenced by
//! relative path and sha256) and claims. Claims are the only statements a checker verifies;
//! everything under `solver` and `hints` is untrusted information it never relies on.

use super::decimal::Dec;
use super::problem_v1::Problem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Schema identifier of this format.
pub const CERT_SCHEMA: &str = "hjrl/cert/v1";

/// A certificate.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct FileRef {
    /// Relative path, inside the certificate's folder (no `..`, not absolute).
    pub path: String,
    /// Lower-case hex sha256 of the file's bytes.
    pub sha256: String,
}

/// The value function of a certificate.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ValueRef {
    /// `grid`: a `.npy` array of node values (float64 or float32, little-endian, C order,
    /// axis k = state coordinate k). `network`: a safetensors file of weights, described by
    /// `input`, `layers` and `output`.
    pub kind: ValueKind,
    pub path: String,
    pub sha256: String,
    /// `network` only: z = scale * x + offset per state coordinate, the network's input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<InputMap>,
    /// `network` only: the layers in order, each y = act(frequency (W z + b)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layers: Option<Vec<Layer>>,
    /// `network` only: V(x) = scale * y + offset for the last layer's single output y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<OutputMap>,
}

/// Kinds of value functions.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum ValueKind {
    Grid,
    Network,
}

/// The per-coordinate input affine map of a network (e.g. the ROI scaled to [-1, 1]).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct InputMap {
    pub scale: Vec<Dec>,
    pub offset: Vec<Dec>,
}

/// The scalar output affine map of a network.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct OutputMap {
    pub scale: Dec,
    pub offset: Dec,
}

/// One fully connected layer, PyTorch `nn.Linear` layout: the weight tensor has shape
/// [out, in], the bias [out].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Name of the weight tensor in the safetensors file.
    pub weight: String,
    /// Name of the bias tensor (absent: no bias).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias: Option<String>,
    pub activation: Activation,
    /// `sine` only: w0 in sin(w0 (W z + b)) (SIREN; DeepReach uses 30 in every layer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency: Option<Dec>,
}

/// Activation functions.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// sin(frequency * t)
    Sine,
    /// t (the last layer)
    Identity,
}

/// Untrusted hints.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Hints {
    /// The solver's greedy policy: a `.npy` of `<u2` action indices, one per node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<FileRef>,
    /// The `sign` check's proof hints (`hjrl/sign-hint/v1`, format/sign_hint.rs): per cell,
    /// its piece tree and each leaf's proof. Written by `hjrl prove` (and `hjrl solve`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sign: Option<FileRef>,
    /// Network values: the box partition of the ROI on which `bellman_residual` is bounded
    /// (`hjrl/box-hint/v1`, format/box_hint.rs; a leaf marked 2 also gets the Lipschitz
    /// bound). Written by `hjrl prove` (and `hjrl train`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual: Option<FileRef>,
    /// Network values: the box partition on which `lipschitz` is bounded, with the LP dual
    /// vectors of the leaves marked 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lipschitz: Option<FileRef>,
    /// Network values, travel cost: the box partition on which `hjb_residual` is bounded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hjb_residual: Option<FileRef>,
}

/// The claims. Known claims are typed; any other key is kept so that a checker can refuse
/// it by name (`unchecked claim: NAME`) instead of silently ignoring it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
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
    /// `sign`: at least this area, in grid cells (a piece at bisection level l counts
    /// 2^(-n l)), is proved inside the tube. A lower bound on what the proofs decide, so
    /// that a hint that leaves pieces undecided cannot pass unnoticed. `hjrl prove` writes
    /// the area its hint proves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_sign_inside_cells: Option<Dec>,
    /// `sign`: at least this area, in grid cells, is proved outside the tube.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_sign_outside_cells: Option<Dec>,
    /// An upper bound on the value's Lipschitz constant for the inf-norm on states (grid:
    /// of its multilinear interpolant; network: sup over the ROI of ||grad W||_1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lipschitz: Option<Dec>,
    /// Network values: an upper bound on sup over the ROI of
    /// |lambda W(x) - opt_u { h(x) + grad W(x) . f(x, u) }| (opt = min for reach, max for avoid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hjb_residual: Option<Dec>,
    /// Claims this version does not know.
    #[serde(flatten)]
    pub other: BTreeMap<String, serde_json::Value>,
}

impl Claims {
    /// Whether any of the claims the `sign` check verifies is made.
    pub fn has_sign(&self) -> bool {
        self.zero_tolerance.is_some()
            || self.max_sign_mismatches.is_some()
            || self.min_sign_inside_cells.is_some()
            || self.min_sign_outside_cells.is_some()
    }
}
