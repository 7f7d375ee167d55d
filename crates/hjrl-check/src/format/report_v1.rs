//! `hjrl/report/v1`: the checker's JSON report (`hjrl-verify --json`).

use serde::{Deserialize, Serialize};

/// Schema identifier of this format.
pub const REPORT_SCHEMA: &str = "hjrl/report/v1";

/// The report of one verification run.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Report {
    pub schema: String,
    /// `verified` (exit 0), `refuted` (exit 1) or `error` (exit 2).
    pub verdict: Verdict,
    pub checks: Vec<CheckReport>,
    /// What the verdict is about: the hashes of every input.
    pub inputs: Inputs,
    /// Wall-clock seconds of the check.
    pub elapsed_s: f64,
    /// Present when the verdict is `error`: why the input could not be checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The overall verdict.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Verified,
    Refuted,
    Error,
}

/// One check.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct CheckReport {
    pub name: String,
    pub status: Status,
    /// The claimed number (decimal string), if the check has one.
    pub claimed: Option<String>,
    /// The proved number (decimal string, rounded outward), if the check has one.
    pub proved: Option<String>,
    /// What exactly was proved, or why the check failed and where.
    pub detail: String,
    /// `sign` only: counts of top-level cells by verdict (inside, outside, undecided,
    /// mixed, mismatched).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<std::collections::BTreeMap<String, u64>>,
    /// `sign` only: the fraction of the grid's area in each verdict (pieces of bisected
    /// cells count with their area).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area_fraction: Option<std::collections::BTreeMap<String, f64>>,
    /// `sign` only: every mismatched piece.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mismatches: Option<Vec<Mismatch>>,
    /// `bellman_residual` of a network: the box where the proved supremum is attained, as
    /// [lo, hi] per coordinate (decimal strings, rounded outward).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attained_at: Option<Vec<[String; 2]>>,
    /// `bellman_residual` of a network: how many starting cells have their proved bound in
    /// each range (1-2-5 bins per decade; empty bins left out).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub histogram: Option<Vec<HistogramBin>>,
}

/// Cells whose proved bound b lies in lo <= b < hi.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct HistogramBin {
    /// lower end (decimal string; "0" for the first bin)
    pub lo: String,
    /// upper end (decimal string; "inf" for the last bin)
    pub hi: String,
    pub cells: u64,
}

/// A piece of a cell whose proved classification contradicts the value's sign.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Mismatch {
    /// Multi-index of the cell (its lowest node).
    pub cell: Vec<usize>,
    /// `inside` or `outside`: what was proved.
    pub proved: String,
    /// The piece as [lo, hi] per coordinate (decimal strings, rounded outward).
    pub piece: Vec<[String; 2]>,
    /// Bounds of the value on the piece: [lower, upper] (decimal strings, outward).
    pub value: [String; 2],
}

/// Pass or fail of one check.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Pass,
    Fail,
}

/// The inputs the verdict is bound to.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct Inputs {
    pub certificate: String,
    pub certificate_sha256: String,
    /// sha256 of the canonical JSON of the embedded problem.
    pub problem_sha256: String,
    pub files: Vec<InputFile>,
}

/// One referenced file.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
pub struct InputFile {
    pub role: String,
    pub path: String,
    pub sha256: String,
}
