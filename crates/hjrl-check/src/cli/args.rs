//! `hjrl-verify`'s command line (shared with the producer binary's `hjrl check`).

use crate::format::limits::{DEFAULT_MAX_BYTES, DEFAULT_MAX_NODES, DEFAULT_MAX_WORK};
use clap::Parser;
use std::path::PathBuf;

/// Verify an hjrl certificate (`hjrl/cert/v1`) in outward-rounded interval arithmetic.
#[derive(Parser, Debug, Clone)]
#[command(name = "hjrl-verify", version)]
pub struct Args {
    /// The certificate (JSON); referenced files are resolved inside its folder.
    pub cert: PathBuf,
    /// Also write the report (`hjrl/report/v1`) to this file (atomically).
    #[arg(long, value_name = "REPORT.json")]
    pub json: Option<PathBuf>,
    /// Refuse (check `problem_match`) unless the embedded problem equals this one.
    #[arg(long, value_name = "PROBLEM.json")]
    pub problem: Option<PathBuf>,
    /// Print the embedded problem as the checker understood it, and exit.
    #[arg(long)]
    pub show_problem: bool,
    /// Worker threads (default: one per core). Results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
    /// No progress bar and no table: only the verdict line.
    #[arg(long)]
    pub quiet: bool,
    /// Ignored (kept for one version so that old command lines still parse): the pieces
    /// come from `hints.sign`, whose depth `hjrl prove --sign-depth` chooses.
    #[arg(long, value_name = "N", hide = true)]
    pub sign_depth: Option<u32>,
    /// Write the `sign` check's top-level verdict of every cell as an int8 `.npy` of shape
    /// (n_1 - 1, ..., n_d - 1): 0 undecided, 1 inside, 2 outside, 3 mixed.
    #[arg(long, value_name = "FILE.npy")]
    pub cells_out: Option<PathBuf>,
    /// Draw the `sign` check's cell verdicts as a PNG (a 2D slice for higher dimensions).
    /// Pictures are drawn by the producer binary: `hjrl check` takes this flag, `hjrl-verify`
    /// refuses it (exit 2) and says so.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// The slice `--plot` draws: one entry per axis, `x` and `y` for the two drawn axes and
    /// a cell index for every other axis, e.g. `x,y,15,15` (default: axes 0 and 1, the middle
    /// cell of every other axis).
    #[arg(long, value_name = "SPEC")]
    pub slice: Option<String>,
    /// CI gate: check this residual bound instead of the certificate's `bellman_residual`.
    #[arg(long, value_name = "DECIMAL")]
    pub max_residual: Option<String>,
    /// CI gate: check this zero tolerance instead of the certificate's.
    #[arg(long, value_name = "DECIMAL")]
    pub zero_tolerance: Option<String>,
    /// CI gate: allow this many sign mismatches instead of the certificate's claim.
    #[arg(long, value_name = "N")]
    pub max_sign_mismatches: Option<u64>,
    /// Accept the weaker statement of a sign claim whose check decides no cell (it then
    /// passes vacuously, and a row `allow_undecided` says so); without it such a claim
    /// fails as an unchecked claim.
    #[arg(long)]
    pub allow_undecided: bool,
    /// Also write the checks as JUnit XML (one test case per check), for CI systems.
    #[arg(long, value_name = "FILE.xml")]
    pub junit: Option<PathBuf>,
    /// Ignored, like the flags below (kept for one version so that old command lines still
    /// parse): the box partitions of the network checks come from `hints.residual`,
    /// `hints.lipschitz` and `hints.hjb_residual`, which `hjrl prove` writes and whose search
    /// these flags now tune there.
    #[arg(long, value_name = "N", hide = true)]
    pub residual_cells: Option<u64>,
    #[arg(long, value_name = "N", hide = true)]
    pub residual_depth: Option<u32>,
    #[arg(long, value_name = "N", hide = true)]
    pub residual_budget: Option<u64>,
    #[arg(long, value_name = "N", hide = true)]
    pub residual_fallback: Option<u64>,
    #[arg(long, value_name = "METHOD", hide = true, value_parser = ["interval", "lp", "both"])]
    pub lipschitz_method: Option<String>,
    #[arg(long, value_name = "N", hide = true)]
    pub lipschitz_cells: Option<u64>,
    #[arg(long, value_name = "N", hide = true)]
    pub lipschitz_budget: Option<u64>,
    #[arg(long, value_name = "N", hide = true)]
    pub hjb_cells: Option<u64>,
    #[arg(long, value_name = "N", hide = true)]
    pub hjb_budget: Option<u64>,
    /// Network values, 2D: draw the proved per-cell bound of `hjb_residual` as a PNG heat map
    /// (log10 scale; `hjrl check` only, like `--plot`).
    #[arg(long, value_name = "FILE.png")]
    pub hjb_plot: Option<PathBuf>,
    /// Network values: write the proved per-cell bound of `hjb_residual` as a float64 `.npy`
    /// of the HJB partition's cell shape (what `--hjb-plot` draws).
    #[arg(long, value_name = "FILE.npy")]
    pub hjb_cells_out: Option<PathBuf>,
    /// Check one slice of the work only: shard I of N (0 <= I < N; the slices are fixed by
    /// the certificate and its hints). Writes the shard's partial result to `--partial`
    /// instead of a verdict; `hjrl-verify combine` judges all N (proofs-notes/sharding.md).
    #[arg(long, value_name = "I/N", requires = "partial")]
    pub shard: Option<String>,
    /// With `--shard`: where the partial result (`hjrl/partial/v1`) is written (atomically).
    #[arg(long, value_name = "OUT.partial.json", requires = "shard")]
    pub partial: Option<PathBuf>,
    /// Classify every cell of the `sign` check even once its mismatches decide the verdict
    /// (as `--cells-out` does), so that the counts cover the whole grid.
    #[arg(long)]
    pub classify_all: bool,
    /// Most grid nodes accepted.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_NODES)]
    pub max_nodes: u64,
    /// Largest file read, and the largest allocation a check is admitted with, in bytes.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_BYTES)]
    pub max_bytes: u64,
    /// Most work a check is admitted with, in interval operations (its stated bound is
    /// computed before it starts; proofs-notes/budget.md).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_WORK)]
    pub max_work: u64,
}

/// `hjrl-verify combine`: the verdict of a sharded run from the partial results of all its
/// shards, exactly as one unsharded run would give it.
#[derive(Parser, Debug, Clone)]
#[command(name = "hjrl-verify combine", version)]
pub struct CombineArgs {
    /// The partial results of shards 0..N-1 (`--shard I/N --partial FILE`), in any order.
    #[arg(required = true, value_name = "PARTIAL.json")]
    pub partials: Vec<PathBuf>,
    /// The certificate (default: the path the partials name); its sha256 and its files'
    /// must be those the partials were measured on.
    #[arg(long, value_name = "CERT.json")]
    pub cert: Option<PathBuf>,
    /// Also write the report (`hjrl/report/v1`) to this file (atomically).
    #[arg(long, value_name = "REPORT.json")]
    pub json: Option<PathBuf>,
    /// Also write the checks as JUnit XML.
    #[arg(long, value_name = "FILE.xml")]
    pub junit: Option<PathBuf>,
    /// No table: only the verdict line.
    #[arg(long)]
    pub quiet: bool,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
    /// Largest partial result read, in bytes (the certificate is checked under the limits
    /// the shards ran with, which their partials record).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_BYTES)]
    pub max_bytes: u64,
}
