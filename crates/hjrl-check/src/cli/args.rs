//! `hjrl-verify`'s command line (shared with the producer binary's `hjrl check`).

use crate::format::limits::{DEFAULT_MAX_BYTES, DEFAULT_MAX_NODES, DEFAULT_MAX_WORK};
use crate::verify;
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
    /// Network values: cells per axis of the partition the continuum residual starts from
    /// (default: the cells of the problem's grid).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub residual_cells: Option<u64>,
    /// Network values: most bisections of a cell in the continuum residual search.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().depth, value_parser = clap::value_parser!(u32).range(0..=20))]
    pub residual_depth: u32,
    /// Network values: most boxes the continuum residual search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().budget as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub residual_budget: u64,
    /// Network values: most boxes of the continuum residual search on which the Lipschitz
    /// fallback bound (local gradient bounds of W on the box and at its next states) is tried
    /// before the box is bisected; 0 never tries it.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().fallback as u64)]
    pub residual_fallback: u64,
    /// Network values: how the Lipschitz constant is bounded: `interval` (Jacobian enclosures
    /// by Taylor models, branch and bound), `lp` (also the LipLP relaxation over the ROI and on
    /// the first boxes the search would split), `both` (both searches, side by side). The LP
    /// needs an LP solver, which the trusted crate does not link: `hjrl check` takes `lp` and
    /// `both`, `hjrl-verify` refuses them (exit 2) until LP duals are certificate hints.
    #[arg(long, value_name = "METHOD", default_value = "interval", value_parser = ["interval", "lp", "both"])]
    pub lipschitz_method: String,
    /// Network values: cells per axis of the partition the Lipschitz search starts from.
    #[arg(long, value_name = "N", default_value_t = verify::checks::lipschitz::NETWORK_CELLS as u64, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub lipschitz_cells: u64,
    /// Network values: most boxes the Lipschitz search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::checks::lipschitz::NetworkOptions::default().budget as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub lipschitz_budget: u64,
    /// Network values: cells per axis of the partition the HJB residual search starts from.
    #[arg(long, value_name = "N", default_value_t = verify::checks::hjb_residual::CELLS as u64, value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub hjb_cells: u64,
    /// Network values: most boxes the HJB residual search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::checks::hjb_residual::BUDGET as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub hjb_budget: u64,
    /// Network values, 2D: draw the proved per-cell bound of `hjb_residual` as a PNG heat map
    /// (log10 scale; `hjrl check` only, like `--plot`).
    #[arg(long, value_name = "FILE.png")]
    pub hjb_plot: Option<PathBuf>,
    /// Network values: write the proved per-cell bound of `hjb_residual` as a float64 `.npy`
    /// of the HJB partition's cell shape (what `--hjb-plot` draws).
    #[arg(long, value_name = "FILE.npy")]
    pub hjb_cells_out: Option<PathBuf>,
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
