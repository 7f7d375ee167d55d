//! The partial result of one shard (`hjrl/partial/v1`, written by `hjrl-verify CERT --shard
//! I/N --partial OUT`) and the merge of all N of them for `hjrl-verify combine`
//! (proofs-notes/sharding.md).
//!
//! A partial binds the sha256 of every input (as the report does), the options that change a
//! row, the checker that wrote it and its slice; `combine` refuses partials that differ in
//! any of these, and a set of slices that is not exactly 0..N once each.

use super::measure::Measured;
use super::shard::Shard;
use super::{Options, Thresholds};
use crate::format::decimal::Dec;
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::format::problem_v1::Problem;
use crate::format::report_v1::Inputs;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The wire format's name.
pub const FORMAT: &str = "hjrl/partial/v1";

/// The checker that writes and reads partials: its version and the trusted tree's hash
/// (the last line of proofs-notes/TRUSTED_BASE.md), so that partials of another build of
/// the trusted crate are refused.
pub fn checker_id() -> String {
    let base = include_str!("../../../../proofs-notes/TRUSTED_BASE.md");
    let hash = base
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("trusted-tree sha256: "))
        .unwrap_or("unknown");
    format!(
        "hjrl-verify {} trusted-tree {hash}",
        env!("CARGO_PKG_VERSION")
    )
}

/// The options a row depends on (the rest: threads, progress, do not change one); the
/// limits too, which the `budget` row prints and `combine` admits the certificate under.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartialOptions {
    pub max_nodes: u64,
    pub max_bytes: u64,
    pub max_work: u64,
    pub max_residual: Option<Dec>,
    pub zero_tolerance: Option<Dec>,
    pub max_sign_mismatches: Option<u64>,
    pub allow_undecided: bool,
    pub classify_all: bool,
    /// `--problem`
    pub problem: Option<Problem>,
}

/// One shard's partial result.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Partial {
    pub format: String,
    pub checker: String,
    pub inputs: Inputs,
    pub shard: Shard,
    pub options: PartialOptions,
    /// wall time of the shard's sweeps (informational)
    pub sweep_nanos: u64,
    pub measured: Measured,
}

impl Partial {
    pub fn new(
        inputs: &Inputs,
        opts: &Options,
        shard: Shard,
        measured: Measured,
        sweeps: Duration,
    ) -> Partial {
        Partial {
            format: FORMAT.into(),
            checker: checker_id(),
            inputs: inputs.clone(),
            shard,
            options: PartialOptions {
                max_nodes: opts.limits.max_nodes,
                max_bytes: opts.limits.max_bytes,
                max_work: opts.limits.max_work,
                max_residual: opts.thresholds.bellman_residual.clone(),
                zero_tolerance: opts.thresholds.zero_tolerance.clone(),
                max_sign_mismatches: opts.thresholds.max_sign_mismatches,
                allow_undecided: opts.allow_undecided,
                classify_all: opts.classify_all,
                problem: opts.expected_problem.clone(),
            },
            sweep_nanos: u64::try_from(sweeps.as_nanos()).unwrap_or(u64::MAX),
            measured,
        }
    }
}

/// Reads every partial (each within the byte limit, each of this format and checker).
pub fn read_all(paths: &[PathBuf], limits: &Limits) -> Result<Vec<(PathBuf, Partial)>, InputError> {
    if paths.is_empty() {
        return Err(InputError::invalid(
            "combine",
            "no partial results given (hjrl-verify combine OUT.*.partial.json)",
        ));
    }
    paths
        .iter()
        .map(|path| {
            let bytes = crate::format::read_file(path, limits.max_bytes)?;
            let p: Partial = crate::format::parse_json(&bytes).map_err(|e| e.in_file(path))?;
            if p.format != FORMAT {
                return Err(InputError::invalid(
                    "format",
                    format!("`{}` is not {FORMAT}", p.format),
                )
                .in_file(path));
            }
            if p.checker != checker_id() {
                return Err(InputError::invalid(
                    "checker",
                    format!(
                        "written by `{}`; this is `{}` (partials of another checker build are not combined)",
                        p.checker,
                        checker_id()
                    ),
                )
                .in_file(path));
            }
            Ok((path.clone(), p))
        })
        .collect()
}

/// `Ok` when two runs are about the same inputs: the same certificate, problem and files
/// by sha256 (paths may differ between machines).
pub fn same_inputs(a: &Inputs, b: &Inputs) -> Result<(), String> {
    let files = |i: &Inputs| -> Vec<(String, String)> {
        i.files
            .iter()
            .map(|f| (f.role.clone(), f.sha256.clone()))
            .collect()
    };
    if a.certificate_sha256 != b.certificate_sha256 {
        return Err(format!(
            "certificate sha256 {} differs from {}",
            a.certificate_sha256, b.certificate_sha256
        ));
    }
    if a.problem_sha256 != b.problem_sha256 || files(a) != files(b) {
        return Err("the problem or a referenced file differs (sha256)".into());
    }
    Ok(())
}

/// The merge of all shards' partials.
#[derive(Debug)]
pub struct Merged {
    pub inputs: Inputs,
    pub options: PartialOptions,
    pub measured: Measured,
    /// the sum of the shards' sweep times
    pub sweeps: Duration,
}

impl Merged {
    /// The checker's options of the sharded run (threads from `combine`'s own).
    pub fn options(&self, threads: Option<usize>) -> Options {
        let o = &self.options;
        Options {
            limits: Limits {
                max_nodes: o.max_nodes,
                max_bytes: o.max_bytes,
                max_work: o.max_work,
            },
            threads,
            expected_problem: o.problem.clone(),
            progress: false,
            thresholds: Thresholds {
                bellman_residual: o.max_residual.clone(),
                zero_tolerance: o.zero_tolerance.clone(),
                max_sign_mismatches: o.max_sign_mismatches,
            },
            allow_undecided: o.allow_undecided,
            classify_all: o.classify_all,
        }
    }
}

/// The refusal of partial `path`: field `field`, why.
fn refuse(path: &Path, field: &str, why: String) -> InputError {
    InputError::invalid(field, why).in_file(path)
}

/// Merges the partials of one sharded run: all of the same inputs, options and N, with
/// every index 0..N exactly once; the measurements merged in index order.
pub fn merge(mut parts: Vec<(PathBuf, Partial)>) -> Result<Merged, InputError> {
    parts.sort_by_key(|(_, p)| p.shard.index);
    let (first_path, first) = match parts.first() {
        Some((path, p)) => (path.clone(), p.clone()),
        None => return Err(InputError::invalid("combine", "no partial results given")),
    };
    let n = first.shard.count;
    for (path, p) in &parts {
        if p.shard.count != n {
            return Err(refuse(
                path,
                "shard.count",
                format!("{} shards; {} has {n}", p.shard.count, first_path.display()),
            ));
        }
        same_inputs(&first.inputs, &p.inputs).map_err(|why| {
            refuse(
                path,
                "inputs",
                format!("{why} (against {})", first_path.display()),
            )
        })?;
        if p.options != first.options {
            return Err(refuse(
                path,
                "options",
                format!("checked with other options than {}", first_path.display()),
            ));
        }
    }
    let indices: Vec<u64> = parts.iter().map(|(_, p)| p.shard.index).collect();
    if let Some(w) = indices.windows(2).find(|w| w[0] == w[1]) {
        let path = parts
            .iter()
            .filter(|(_, p)| p.shard.index == w[0])
            .nth(1)
            .map(|(p, _)| p.clone())
            .unwrap_or_default();
        return Err(refuse(
            &path,
            "shard.index",
            format!("shard {} of {n} is given twice", w[0]),
        ));
    }
    if indices.len() as u64 != n || indices.iter().any(|&i| i >= n) {
        let missing: Vec<String> = (0..n)
            .filter(|i| !indices.contains(i))
            .take(10)
            .map(|i| i.to_string())
            .collect();
        return Err(InputError::invalid(
            "combine",
            format!(
                "{} partials of {n} shards: missing shard(s) {}",
                indices.len(),
                missing.join(", ")
            ),
        ));
    }
    let mut sweeps = Duration::ZERO;
    let mut measured: Option<Measured> = None;
    for (path, p) in parts {
        sweeps = sweeps.saturating_add(Duration::from_nanos(p.sweep_nanos));
        measured = Some(match measured {
            None => p.measured,
            Some(m) => m
                .merge(p.measured)
                .map_err(|why| refuse(&path, "measured", why))?,
        });
    }
    let measured =
        measured.ok_or_else(|| InputError::invalid("combine", "no partial results given"))?;
    Ok(Merged {
        inputs: first.inputs,
        options: first.options,
        measured,
        sweeps,
    })
}
