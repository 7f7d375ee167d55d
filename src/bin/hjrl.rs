//! `hjrl`: the untrusted producer. `hjrl solve PROBLEM.json -o CERT.json` solves a problem
//! with the semi-Lagrangian scheme and writes a certificate for `hjrl-verify` to check.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use hjrl::format::error::InputError;
use hjrl::format::limits::{Limits, DEFAULT_MAX_BYTES, DEFAULT_MAX_NODES};
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::Method;
use hjrl::format::{decimal::Dec, read_problem};
use hjrl::solve::{self, write_cert, SolveOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hjrl",
    version,
    about = "Hamilton-Jacobi reachability: solve problems and write certificates for hjrl-verify"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Solve a problem (hjrl/problem/v1) and write a certificate (hjrl/cert/v1).
    ///
    /// The value grid is written beside the certificate as STEM.npy (float64, C order, axis k =
    /// state coordinate k) and the greedy policy as STEM.policy.npy (<u2 action indices), where
    /// STEM is the certificate's name without `.cert.json`. All files are written atomically.
    Solve(SolveArgs),
    /// Search the proofs of a certificate's claims and write them as hint files beside it
    /// (`STEM.sign.hint`, and for a network value `STEM.residual.hint`,
    /// `STEM.lipschitz.hint`, `STEM.hjb.hint`, named in `hints`): `hjrl-verify` then checks
    /// them as given. `hjrl solve` and `hjrl train` run it unless `--no-prove`.
    Prove {
        cert: PathBuf,
        #[command(flatten)]
        search: ProveFlags,
        /// Search one slice only: shard I of N (the sign cells and every box partition's
        /// start cells, with that share of each budget); writes partial hints and the
        /// manifest `--partial`, and leaves the certificate as it is.
        #[arg(long, value_name = "I/N", requires = "partial")]
        shard: Option<String>,
        /// With `--shard`: the manifest to write (`hjrl/prove-partial/v1`; the partial hint
        /// files go beside it).
        #[arg(long, value_name = "OUT.json", requires = "shard")]
        partial: Option<PathBuf>,
        /// Do not search: merge the manifests of all N shards of a `--shard` run into the
        /// certificate's hint files and name them in it.
        #[arg(long, value_name = "MANIFEST.json", num_args = 1.., conflicts_with = "shard")]
        merge: Vec<PathBuf>,
        /// Refuse input files larger than this many bytes.
        #[arg(long, default_value_t = DEFAULT_MAX_BYTES)]
        max_bytes: u64,
        /// Most grid nodes accepted.
        #[arg(long, default_value_t = DEFAULT_MAX_NODES)]
        max_nodes: u64,
        #[arg(short, long)]
        quiet: bool,
    },
    /// Run the trusted checker with what `hjrl-verify` does not link: the pictures of
    /// `--plot` / `--hjb-plot`. It takes every `hjrl-verify` argument and gives the same exit
    /// codes.
    Check(Box<hjrl_check::cli::Args>),
    /// Turn a value computed by another tool into a certificate with the claims asked for,
    /// then prove it (proofs-notes/foreign_values.md says what each check means for it).
    Import {
        #[command(subcommand)]
        which: ImportCmd,
    },
    /// Run one of the paper's experiments (solve, verify, compare, draw).
    Experiment {
        #[command(subcommand)]
        which: ExperimentCmd,
    },
    /// Train a SIREN value network by TD learning (the paper's Algorithm 1) and write a
    /// network certificate: STEM.cert.json, STEM.safetensors (the weights), STEM.train.csv
    /// (TD and HJB loss per iteration), STEM.ckpt.safetensors (the checkpoint).
    Train(TrainArgs),
    /// Compare a network certificate with a grid certificate: max and mean |W - V| over the
    /// grid's nodes; with --plots DIR, the PDE value, the learned value and the error as PNG.
    Compare {
        net: PathBuf,
        grid: PathBuf,
        /// Write {"max_abs_err", "mean_abs_err", "nodes"} here.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Folder for pde_value.png, learned_value.png, error.png (2D grids).
        #[arg(long, value_name = "DIR")]
        plots: Option<PathBuf>,
    },
    /// Draw the TD and HJB loss curves of a training log (STEM.train.csv) as a PNG.
    PlotLosses {
        log: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Print the JSON Schema of a format.
    Schema {
        /// Which format.
        #[arg(value_enum)]
        format: SchemaKind,
    },
}

#[derive(Subcommand)]
enum ImportCmd {
    /// A value grid from numpy, hj_reachability or OptimizedDP (`.npy`, float32 or float64,
    /// C or Fortran order) or helperOC/ToolboxLS (`.mat` v5/v7): its shape must be the
    /// problem's grid (nodes per axis, in the problem's axis order: both ends of a clamped
    /// axis included, a periodic axis's n nodes without its upper end), optionally with one time axis first or last. Writes DIR/NAME.npy and the
    /// certificate, then runs `hjrl prove` unless `--no-prove`.
    Grid(ImportGridArgs),
    /// A SIREN-like MLP from an ONNX file (Gemm or MatMul + Add layers, each with an optional
    /// Mul by a scalar constant and a Sin, the last linear; anything else is refused by node
    /// name and op type). Writes DIR/NAME.safetensors (the weights as stored) and the
    /// certificate, then runs `hjrl prove` (with `--tighten` when no residual is claimed: the
    /// certificate then claims what the checker proves).
    Onnx(ImportOnnxArgs),
}

#[derive(clap::Args, Debug)]
struct ImportOnnxArgs {
    /// The ONNX model: one state input, one value output.
    model: PathBuf,
    /// The problem the network is a value of (hjrl/problem/v1, infinite horizon).
    #[arg(long)]
    problem: PathBuf,
    /// Where to write the certificate (DIR/NAME.cert.json; the weights go to
    /// DIR/NAME.safetensors).
    #[arg(short, long, value_name = "DIR/NAME.cert.json")]
    output: PathBuf,
    /// A claim NAME=VALUE (bellman_residual, lipschitz, hjb_residual, ...). Repeatable. With
    /// none, the certificate claims what `hjrl prove --tighten` proves; with any, it must
    /// include bellman_residual.
    #[arg(long = "claim", value_name = "NAME=VALUE")]
    claims: Vec<String>,
    /// The input map z = scale x + offset the network's first layer sees, one decimal per
    /// state coordinate, comma-separated [default: 1 each].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    input_scale: Option<Vec<String>>,
    /// See `--input-scale` [default: 0 each].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    input_offset: Option<Vec<String>>,
    #[command(flatten)]
    common: ImportCommon,
}

/// The flags every `hjrl import` takes.
#[derive(clap::Args, Debug)]
struct ImportCommon {
    /// Write the certificate only (run `hjrl prove` on it later).
    #[arg(long)]
    no_prove: bool,
    /// Refuse input files larger than this many bytes.
    #[arg(long, default_value_t = DEFAULT_MAX_BYTES)]
    max_bytes: u64,
    #[arg(short, long)]
    quiet: bool,
}

/// An importer's error at the binary's edge: input errors exit 2 with their file and field.
fn import_failure(e: hjrl::import::ImportError) -> Failure {
    match e {
        hjrl::import::ImportError::Input(e) => Failure::Input(e),
        e => Failure::Other(anyhow::anyhow!(e)),
    }
}

fn run_import_onnx(a: ImportOnnxArgs) -> Result<(), Failure> {
    let c = a.common;
    let limits = Limits {
        max_bytes: c.max_bytes,
        ..Default::default()
    };
    let job = hjrl::import::network::OnnxImport {
        problem: a.problem,
        model: a.model,
        out: a.output,
        claims: a.claims,
        prove: !c.no_prove,
        input_scale: a.input_scale,
        input_offset: a.input_offset,
        limits,
    };
    let done = hjrl::import::network::import_onnx(&job).map_err(import_failure)?;
    if !c.quiet {
        println!(
            "imported: {} (SIREN {:?}) and {}",
            done.weights.display(),
            done.widths,
            done.certificate.display()
        );
    }
    let opts = hjrl::prove::ProveOptions {
        tighten: done.tighten,
        ..Default::default()
    };
    prove_imported(&done.certificate, &opts, !c.no_prove, &limits, c.quiet)
}

/// `hjrl prove` on a certificate `hjrl import` wrote, unless `--no-prove`.
fn prove_imported(
    cert: &std::path::Path,
    opts: &hjrl::prove::ProveOptions,
    prove: bool,
    limits: &Limits,
    quiet: bool,
) -> Result<(), Failure> {
    if !prove {
        return Ok(());
    }
    run_prove(cert, opts, None, limits.max_bytes, limits.max_nodes, quiet)
}

#[derive(clap::Args, Debug)]
struct ImportGridArgs {
    /// The problem the values solve (hjrl/problem/v1): its grid fixes the shape.
    #[arg(long)]
    problem: PathBuf,
    /// The values: `V.npy`, or `V.mat` / `V.mat:VAR` (VAR needed when the file has several).
    #[arg(long, value_name = "V.npy|V.mat[:VAR]")]
    values: String,
    /// Where to write the certificate (DIR/NAME.cert.json; the grid goes to DIR/NAME.npy).
    #[arg(short, long, value_name = "DIR/NAME.cert.json")]
    output: PathBuf,
    /// A claim: `sign` (every cell proved inside the true BRT has V < 0, every cell proved
    /// outside has V >= 0: zero_tolerance 0 and max_sign_mismatches 0 unless given too), or
    /// NAME=VALUE (bellman_residual, contraction_modulus, lipschitz, zero_tolerance,
    /// max_sign_mismatches, min_sign_inside_cells, min_sign_outside_cells). Repeatable.
    #[arg(long = "claim", value_name = "sign|NAME=VALUE", required = true)]
    claims: Vec<String>,
    /// With one axis more than the grid: which is time [default: the one that fits].
    #[arg(long, value_enum)]
    time_axis: Option<hjrl::import::layout::TimeAxis>,
    /// The time slice to take (negative from the end; -1, the last, is the final tube of
    /// helperOC's and hj_reachability's arrays; OptimizedDP's `HJSolver` stores the initial
    /// value last and the final tube at 0: pass `--time-index 0`).
    #[arg(long, default_value_t = -1, allow_negative_numbers = true)]
    time_index: i64,
    /// Bisection depth of undecided cells in the `sign` search (see `hjrl prove`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=8))]
    sign_depth: Option<u32>,
    /// Most grid nodes accepted.
    #[arg(long, default_value_t = DEFAULT_MAX_NODES)]
    max_nodes: u64,
    #[command(flatten)]
    common: ImportCommon,
}

fn run_import_grid(a: ImportGridArgs) -> Result<(), Failure> {
    let c = a.common;
    let limits = Limits {
        max_nodes: a.max_nodes,
        max_bytes: c.max_bytes,
        ..Default::default()
    };
    let job = hjrl::import::GridImport {
        problem: a.problem,
        values: a.values,
        out: a.output,
        claims: a.claims,
        time: hjrl::import::layout::TimeSlice {
            axis: a.time_axis,
            index: a.time_index,
        },
        limits,
    };
    let done = hjrl::import::import_grid(&job).map_err(import_failure)?;
    if !c.quiet {
        let time = done
            .time
            .map(|(axis, i)| format!(", time slice {i} of the {axis:?} axis").to_lowercase())
            .unwrap_or_default();
        println!(
            "imported: {} ({} grid {:?}{time}) and {}",
            done.value.display(),
            done.dtype,
            done.shape,
            done.certificate.display()
        );
    }
    let opts = hjrl::prove::ProveOptions {
        sign_depth: a.sign_depth,
        ..Default::default()
    };
    prove_imported(&done.certificate, &opts, !c.no_prove, &limits, c.quiet)
}

#[derive(Subcommand)]
enum ExperimentCmd {
    /// Stage I: travel cost vs reach cost on 501x501 over [-10,10]^2 (T = 2): both
    /// certificates and reports, stage1.json, stage1.md and PNG pictures in DIR.
    Stage1 {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Horizon T (decimal; dt = 0.05 must divide it) [default: 2].
        #[arg(long)]
        horizon: Option<String>,
        /// Bisection depth of the `sign` proofs `hjrl prove` searches.
        #[arg(long, default_value_t = hjrl::prove::DEFAULT_SIGN_DEPTH)]
        sign_depth: u32,
    },
    /// Air3D (issue 18): solved, sign proofs searched, claims tightened to what the checker
    /// proves, verified, and drawn (the value at four headings beside the cell verdicts);
    /// DIR/air3d.json, DIR/air3d.md, DIR/cells.npy; then the same game as a discounted
    /// travel-cost problem solved on the grid and learned by TD, the network proved
    /// (`--tighten`), verified and compared with that grid (DIR/net/).
    Air3d {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// A 3D problem to run instead of the preset (heading on axis 2).
        #[arg(long)]
        problem: Option<PathBuf>,
        /// Bisection depth of the `sign` proofs [default: `hjrl prove`'s for the problem, 0].
        #[arg(long)]
        sign_depth: Option<u32>,
        /// The network's training settings (JSON, as `hjrl train --config`) [default:
        /// hidden (64, 64), batch 4096, 2000 iterations, the rest as `hjrl train`'s].
        #[arg(long)]
        network_config: Option<PathBuf>,
        /// Override the network's iteration count.
        #[arg(long)]
        network_iterations: Option<u64>,
        /// Train no network.
        #[arg(long)]
        no_network: bool,
    },
    /// Stage II: the 201x201 grid and a TD-trained SIREN (the paper's budget by default),
    /// both certified and verified, compared (max/mean |W - V|), drawn (the three heatmaps,
    /// the loss curves); DIR/stage2.json. Resumes an interrupted training in DIR.
    Stage2 {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Training settings (JSON, as `hjrl train --config`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override the iteration count.
        #[arg(long)]
        iterations: Option<u64>,
    },
    /// The lambda sweep of Stage II (lambda in {1, 1.5, 2, 2.5, 3}): one training each, the
    /// TD-loss curves overlaid (lambda_td_loss.png), lambda_sweep.json.
    LambdaSweep {
        #[arg(long)]
        out: PathBuf,
        /// Training settings [default: certificates/training/stage2.json].
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long)]
        iterations: Option<u64>,
    },
    /// Wall time and peak memory of solve, prove and verify against the node count for the
    /// 2D, 4D and 6D presets at several sizes (scaling.md, scaling.csv, log-log PNGs).
    Scaling {
        #[arg(long)]
        out: PathBuf,
        /// Small sizes only (seconds; what the tests run).
        #[arg(long)]
        quick: bool,
        /// Stop a process after this many seconds (its row records a lower bound).
        #[arg(long, default_value_t = 600.0)]
        max_seconds: f64,
    },
    /// The 4D and 6D integrators: TD and HJB loss curves, highdim.json. Default budget:
    /// 100 iterations each (the paper's 10000 / 30000 take hours here: --paper-budget).
    Highdim {
        #[arg(long)]
        out: PathBuf,
        /// The appendix tables' iterations.
        #[arg(long)]
        paper_budget: bool,
        #[arg(long)]
        iterations: Option<u64>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum SchemaKind {
    Problem,
    Cert,
    Report,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    /// Synchronous value iteration V <- T V, stopping when the sup change is below the
    /// tolerance (the paper's method).
    ValueIteration,
    /// In-place alternating Gauss-Seidel sweeps, stopping when the Bellman residual is
    /// below the tolerance.
    GaussSeidel,
    /// Howard's policy iteration with exact policy evaluation (strongly connected
    /// components in dependency order), stopping when the Bellman residual is below the
    /// tolerance.
    PolicyIteration,
}

#[derive(Clone, Copy, ValueEnum)]
enum DtypeArg {
    F64,
    F32,
}

#[derive(clap::Args)]
struct SolveArgs {
    /// The problem file (hjrl/problem/v1).
    problem: PathBuf,
    /// Where to write the certificate (e.g. out/di2d.cert.json).
    #[arg(short, long)]
    output: PathBuf,
    /// Fixed-point method for infinite horizons [default: the problem's solver.method, else
    /// value-iteration]. Finite horizons always run the K-step recursion.
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Stopping tolerance, a decimal [default: the problem's solver.tolerance, else 1e-6].
    #[arg(long)]
    tolerance: Option<String>,
    /// Iteration cap [default: the problem's solver.max_iterations, else 2000].
    #[arg(long)]
    max_iterations: Option<u64>,
    /// Added to the computed f64 residual before it is claimed (absorbs rounding).
    #[arg(long, default_value = "1e-12")]
    residual_margin: String,
    /// The claimed `zero_tolerance`: |V| is at most this on every cell outside the
    /// backward reachable tube (checked by hjrl-verify's `sign`; no sign claim is made for
    /// problems out of its scope: a linear system with a periodic axis or a game, a periodic
    /// position axis, avoid mode with an infinite horizon).
    #[arg(long, default_value = "1e-9")]
    zero_tolerance: String,
    /// The claimed `max_sign_mismatches`: at most this many cells whose proved
    /// classification contradicts the value's sign (not made where `--zero-tolerance` is not).
    #[arg(long, default_value_t = 0)]
    max_sign_mismatches: u64,
    /// Element type of the value grid written.
    #[arg(long, value_enum, default_value = "f64")]
    dtype: DtypeArg,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Refuse grids with more nodes than this.
    #[arg(long, default_value_t = DEFAULT_MAX_NODES)]
    max_nodes: u64,
    /// Refuse input files larger than this many bytes.
    #[arg(long, default_value_t = DEFAULT_MAX_BYTES)]
    max_bytes: u64,
    /// Do not run `hjrl prove` on the certificate (no `hints.sign`: `hjrl-verify` then
    /// fails the sign claims until `hjrl prove` is run on it).
    #[arg(long)]
    no_prove: bool,
    /// Bisection depth of the `sign` search `hjrl prove` runs (default: 3 up to 3
    /// dimensions, 0 above; 0 for `dubins3d` and `air3d`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=8))]
    sign_depth: Option<u32>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The problem file (hjrl/problem/v1; travel cost, infinite horizon).
    problem: PathBuf,
    /// Where to write the certificate (e.g. out/net.cert.json).
    #[arg(short, long)]
    output: PathBuf,
    /// Training settings (JSON; every field optional: hidden, w0, batch, lr, lr_decay,
    /// lr_decay_every, iterations, tau, hard_update_every, seed, checkpoint_every, adam).
    #[arg(long, value_name = "TRAIN.json")]
    config: Option<PathBuf>,
    /// Override the config's iteration count.
    #[arg(long)]
    iterations: Option<u64>,
    /// Override the config's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Continue from STEM.ckpt.safetensors if it exists (same settings required).
    #[arg(long)]
    resume: bool,
    /// Also claim this zero tolerance (a decimal) for the sign check.
    #[arg(long)]
    zero_tolerance: Option<String>,
    /// Also claim at most this many sign mismatches.
    #[arg(long)]
    max_sign_mismatches: Option<u64>,
    /// Do not run `hjrl prove` on the certificate (no hints: `hjrl-verify` then fails the
    /// network checks until `hjrl prove` is run).
    #[arg(long)]
    no_prove: bool,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

/// The training settings of `--config` (every field optional), or the defaults.
fn read_config(
    path: Option<&std::path::Path>,
) -> Result<hjrl::learn::config::TrainConfig, Failure> {
    let Some(p) = path else {
        return Ok(hjrl::learn::config::TrainConfig::default());
    };
    let bytes = hjrl::format::read_file(p, DEFAULT_MAX_BYTES).map_err(Failure::Input)?;
    let cfg = hjrl::format::parse_json::<hjrl::learn::config::TrainConfig>(&bytes)
        .map_err(|e| Failure::Input(e.in_file(p)))?;
    cfg.validate()
        .map_err(|(field, msg)| Failure::Input(InputError::invalid(field, msg).in_file(p)))?;
    Ok(cfg)
}

fn run_train(a: TrainArgs) -> Result<(), Failure> {
    let limits = Limits::default();
    let problem = read_problem(&a.problem, limits.max_bytes).map_err(Failure::Input)?;
    let model = ProblemModel::from_format(&problem, &limits)
        .map_err(|e| Failure::Input(e.in_file(&a.problem)))?;
    let mut config = read_config(a.config.as_deref())?;
    if let Some(k) = a.iterations {
        config.iterations = k;
    }
    if let Some(s) = a.seed {
        config.seed = s;
    }
    hjrl::learn::train::Task::new(&model).map_err(|e| {
        let text = e.to_string();
        let (field, msg) = text.split_once(": ").unwrap_or(("", &text));
        Failure::Input(InputError::invalid(field, msg).in_file(&a.problem))
    })?;
    let zero_tolerance = a
        .zero_tolerance
        .as_deref()
        .map(Dec::parse)
        .transpose()
        .map_err(|e| cli_error("--zero-tolerance", e.to_string()))?;
    let o = hjrl::learn::commands::TrainOptions {
        output: a.output,
        config,
        resume: a.resume,
        quiet: a.quiet,
        zero_tolerance,
        max_sign_mismatches: a.max_sign_mismatches,
        prove: !a.no_prove,
    };
    let line = hjrl::learn::commands::run_train(&problem, &model, &o)?;
    if !a.quiet {
        println!("{line}");
    }
    Ok(())
}

/// An error with the exit code it maps to: 2 for bad input, 1 otherwise.
enum Failure {
    Input(InputError),
    Other(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Other(e)
    }
}

fn cli_error(field: &str, msg: String) -> Failure {
    Failure::Input(InputError::invalid(field, msg))
}

/// The searches of `hjrl prove` (the flags `hjrl-verify` took before its checks used hints).
#[derive(clap::Args, Debug, Clone, Default)]
struct ProveFlags {
    /// Write the `sign` hint even when the certificate makes no sign claim (for a sign
    /// threshold such as `hjrl-verify --max-sign-mismatches` given on the command line).
    #[arg(long)]
    sign: bool,
    /// Then set every upper-bound claim (`contraction_modulus`, `bellman_residual`,
    /// `lipschitz`, `hjb_residual`; `max_sign_mismatches` when made) to what the checker
    /// proves with the hints (the network searches then run to their target ratios instead
    /// of stopping at the claims).
    #[arg(long)]
    tighten: bool,
    /// Network values: set each claim (`bellman_residual`, `lipschitz`, `hjb_residual`)
    /// whose search stops at its budget or depth above it to the bound its hint proves,
    /// without a checking run (what `hjrl train` does); without it such a claim is only
    /// reported (`short:`), and `hjrl-verify` refutes it.
    #[arg(long, conflicts_with = "tighten")]
    raise_unreached: bool,
    /// Print a line on stderr per twentieth of the sign search's cells and per pass of its
    /// covered (feedback) proofs, with the seconds so far.
    #[arg(long)]
    progress: bool,
    /// Bisection depth of undecided cells in the `sign` search (default: 3 up to 3
    /// dimensions, 0 above, where each level costs 2^n children; 0 for `dubins3d` and
    /// `air3d`, whose searches cost more per piece).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=8))]
    sign_depth: Option<u32>,
    /// Network values: cells per axis of the partition the continuum residual search starts
    /// from (default: the cells of the problem's grid, lowered to fit the budget).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    residual_cells: Option<u64>,
    /// Network values: most bisections of a cell in the residual search [default: 8].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(0..=20))]
    residual_depth: Option<u32>,
    /// Network values: most boxes the residual search bounds [default: 500000].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    residual_budget: Option<u64>,
    /// Network values: most boxes of the residual search on which the Lipschitz bound is
    /// tried before the box is bisected [default: 0].
    #[arg(long, value_name = "N")]
    residual_fallback: Option<u64>,
    /// Network values: how the Lipschitz search bounds a box: `interval` (Taylor-model
    /// Jacobian), `lp` (also the LipLP relaxation, Clarabel's duals, on the first boxes it
    /// would split), `both` (both searches; the hint keeps the tighter) [default: interval].
    #[arg(long, value_name = "METHOD", value_parser = ["interval", "lp", "both"])]
    lipschitz_method: Option<String>,
    /// Network values: cells per axis the Lipschitz search starts from [default: 16].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=4096))]
    lipschitz_cells: Option<u64>,
    /// Network values: most bisections of a cell in the Lipschitz search [default: 12].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(0..=20))]
    lipschitz_depth: Option<u32>,
    /// Network values: most boxes the Lipschitz search bounds [default: 200000].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    lipschitz_budget: Option<u64>,
    /// Network values: cells per axis the HJB residual search starts from [default: 64].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=4096))]
    hjb_cells: Option<u64>,
    /// Network values: most boxes the HJB residual search bounds [default: 400000].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    hjb_budget: Option<u64>,
}

impl ProveFlags {
    fn options(&self) -> hjrl::prove::ProveOptions {
        use hjrl::prove::network::{LipschitzMethod, NetworkSearch};
        let size = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        let d = NetworkSearch::default();
        hjrl::prove::ProveOptions {
            sign_depth: self.sign_depth,
            sign: self.sign,
            tighten: self.tighten,
            raise_unreached: self.raise_unreached,
            progress: self.progress,
            network: NetworkSearch {
                residual_cells: self.residual_cells.map(size),
                residual_depth: self.residual_depth.unwrap_or(d.residual_depth),
                residual_budget: self.residual_budget.map_or(d.residual_budget, size),
                residual_fallback: self.residual_fallback.map_or(d.residual_fallback, size),
                lipschitz_method: match self.lipschitz_method.as_deref() {
                    Some("lp") => LipschitzMethod::Lp,
                    Some("both") => LipschitzMethod::Both,
                    _ => LipschitzMethod::Interval,
                },
                lipschitz_cells: self.lipschitz_cells.map_or(d.lipschitz_cells, size),
                lipschitz_depth: self.lipschitz_depth.unwrap_or(d.lipschitz_depth),
                lipschitz_budget: self.lipschitz_budget.map_or(d.lipschitz_budget, size),
                hjb_cells: self.hjb_cells.map_or(d.hjb_cells, size),
                hjb_budget: self.hjb_budget.map_or(d.hjb_budget, size),
                ..d
            },
        }
    }
}

/// `hjrl prove --shard I/N --partial OUT` or `hjrl prove --merge MANIFESTS...`.
enum ProveHow {
    Shard(String, PathBuf),
    Merge(Vec<PathBuf>),
}

fn run_prove(
    cert: &std::path::Path,
    opts: &hjrl::prove::ProveOptions,
    how: Option<ProveHow>,
    max_bytes: u64,
    max_nodes: u64,
    quiet: bool,
) -> Result<(), Failure> {
    let limits = Limits {
        max_nodes,
        max_bytes,
        ..Default::default()
    };
    let done = match how {
        None => hjrl::prove::prove(cert, opts, &limits),
        Some(ProveHow::Merge(parts)) => hjrl::prove::shard::merge(cert, &parts, &limits),
        Some(ProveHow::Shard(s, out)) => {
            let shard =
                hjrl::verify::shard::Shard::parse(&s).map_err(|why| cli_error("--shard", why))?;
            if opts.tighten {
                return Err(cli_error(
                    "--tighten",
                    "a shard cannot tighten the claims (that needs every hint): give --tighten to `hjrl prove --merge`'s follow-up `hjrl prove CERT --tighten`, or run unsharded".into(),
                ));
            }
            let m = hjrl::prove::shard::prove_slice(cert, opts, &limits, shard, &out);
            return match m {
                Ok(m) => {
                    if !quiet {
                        println!(
                            "proved shard {}/{}: {} partial hint file(s) beside {} (merge with `hjrl prove CERT --merge ...`)",
                            m.shard.index,
                            m.shard.count,
                            m.parts.len(),
                            out.display()
                        );
                    }
                    Ok(())
                }
                Err(hjrl::prove::ProveError::Input(e)) => Err(Failure::Input(e)),
                Err(e) => Err(Failure::Other(anyhow::anyhow!(e))),
            };
        }
    };
    let proved = match done {
        Ok(p) => p,
        Err(hjrl::prove::ProveError::Input(e)) => return Err(Failure::Input(e)),
        Err(e) => return Err(Failure::Other(anyhow::anyhow!(e))),
    };
    if !quiet {
        match &proved.sign {
            Some(path) => {
                let [inside, outside] = proved
                    .sign_cells
                    .clone()
                    .map(|c| c.map(|d| d.as_str().to_string()))
                    .unwrap_or_default();
                println!(
                    "proved: {} ({} tree tokens, {} witness words; decided: inside {inside} cells, outside {outside} cells), {:.3} s",
                    path.display(),
                    proved.sign_tokens,
                    proved.sign_words,
                    proved.seconds
                );
                if proved.cover_passes > 0 {
                    println!(
                        "covered: {} undecided pieces by feedback proofs ({} passes)",
                        proved.sign_covered, proved.cover_passes
                    );
                }
            }
            None if proved.sign_searched => println!(
                "proved: no sign hint (the classification does not apply to this problem), {:.3} s",
                proved.seconds
            ),
            None => println!(
                "proved: no sign hint (no sign claim; `--sign` asks for one), {:.3} s",
                proved.seconds
            ),
        }
        for c in &proved.tightened {
            println!(
                "tightened: {} {} -> {} (what hjrl-verify proves with the hints)",
                c.name,
                c.old.as_deref().unwrap_or("(none)"),
                c.new
            );
        }
        for u in &proved.unreached {
            let (c, why) = (&u.change, u.reason());
            let old = c.old.as_deref().unwrap_or("(none)");
            if proved.raised {
                println!(
                    "raised: {} {old} -> {} (the bound its hint proves; {why})",
                    c.name, c.new
                );
            } else {
                let fix = if u.looks_false {
                    "use --tighten or --raise-unreached"
                } else {
                    "raise the search's budget, or use --tighten"
                };
                println!(
                    "short: {} claimed {old}, but its search's bound is {} ({why}; hjrl-verify will refute the claim: {fix})",
                    c.name, c.new
                );
            }
        }
        for b in proved.boxes.iter().filter(|b| b.sup.is_nan()) {
            println!(
                "merged: {} ({}: {} leaves, {} with a second bound, from the shards' partitions)",
                b.path.display(),
                b.role,
                b.leaves,
                b.second
            );
        }
        for b in proved.boxes.iter().filter(|b| !b.sup.is_nan()) {
            println!(
                "proved: {} ({}: sup <= {:.4e}, >= {:.4e} at a box center; {} leaves, {} with a second bound, {} boxes bounded, stopped: {:?}), {:.3} s",
                b.path.display(),
                b.role,
                b.sup,
                b.lower,
                b.leaves,
                b.second,
                b.bounded,
                b.stop,
                b.seconds
            );
        }
    }
    Ok(())
}

fn run_solve(a: SolveArgs) -> Result<(), Failure> {
    let limits = Limits {
        max_nodes: a.max_nodes,
        max_bytes: a.max_bytes,
        ..Default::default()
    };
    let problem = read_problem(&a.problem, limits.max_bytes).map_err(Failure::Input)?;
    let model = ProblemModel::from_format(&problem, &limits)
        .map_err(|e| Failure::Input(e.in_file(&a.problem)))?;
    let mut opts = SolveOptions::from_model(&model);
    if let Some(m) = a.method {
        opts.method = match m {
            MethodArg::ValueIteration => Method::ValueIteration,
            MethodArg::GaussSeidel => Method::GaussSeidel,
            MethodArg::PolicyIteration => Method::PolicyIteration,
        };
    }
    if let Some(t) = &a.tolerance {
        let d = Dec::parse(t).map_err(|e| cli_error("--tolerance", e.to_string()))?;
        opts.tolerance = d.as_str().parse().unwrap_or(f64::NAN);
        if opts.tolerance.is_nan() || opts.tolerance <= 0.0 {
            return Err(cli_error("--tolerance", format!("{t} must be > 0")));
        }
    }
    if let Some(k) = a.max_iterations {
        if k == 0 {
            return Err(cli_error("--max-iterations", "must be at least 1".into()));
        }
        opts.max_iterations = k;
    }
    let margin: f64 = Dec::parse(&a.residual_margin)
        .map_err(|e| cli_error("--residual-margin", e.to_string()))?
        .as_str()
        .parse()
        .unwrap_or(f64::NAN);
    if margin.is_nan() || margin < 0.0 {
        return Err(cli_error("--residual-margin", "must be >= 0".into()));
    }
    opts.f32_output = matches!(a.dtype, DtypeArg::F32);
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build_global()
            .context("cannot start the thread pool")?;
    }

    let show = !a.quiet && std::io::stderr().is_terminal();
    let bar = if show {
        let len = match model.horizon {
            hjrl::format::problem_model::HorizonModel::Finite { steps, .. } => steps,
            hjrl::format::problem_model::HorizonModel::Infinite => opts.max_iterations,
        };
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} solve [{bar:30}] {pos}/{len} it  {msg}  {elapsed}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    // (a hidden bar is not fed: no message formatted per sweep)
    let progress = |k: u64, change: f64| {
        if show {
            bar.set_position(k);
            bar.set_message(format!("change {change:.3e}"));
        }
    };
    let sol = solve::solve(&model, &opts, &progress)
        .map_err(|e| Failure::Input(InputError::invalid("", e.to_string()).in_file(&a.problem)))?;
    bar.finish_and_clear();
    let zero_tolerance =
        Dec::parse(&a.zero_tolerance).map_err(|e| cli_error("--zero-tolerance", e.to_string()))?;
    if zero_tolerance.to_rational() < num_rational::BigRational::from_integer(0.into()) {
        return Err(cli_error("--zero-tolerance", "must be >= 0".into()));
    }
    let claim_opts = write_cert::ClaimOptions {
        residual_margin: margin,
        f32_output: opts.f32_output,
        zero_tolerance,
        max_sign_mismatches: a.max_sign_mismatches,
    };
    let written = write_cert::write_certificate(&a.output, &problem, &sol, &claim_opts)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    if !a.no_prove {
        let opts = hjrl::prove::ProveOptions {
            sign_depth: a.sign_depth,
            sign: true,
            ..Default::default()
        };
        run_prove(&a.output, &opts, None, a.max_bytes, a.max_nodes, true)?;
    }
    if !a.quiet {
        let claims = &written.claims;
        println!(
            "solved {} nodes by {} in {} iterations ({} sweeps), {:.3} s{}",
            sol.values.len(),
            sol.method,
            sol.iterations,
            sol.sweeps,
            sol.seconds,
            if sol.converged {
                ""
            } else {
                " (iteration cap reached before the tolerance)"
            }
        );
        if let Some(r) = sol.residual {
            println!(
                "residual max|TV - V| = {r:.3e}, fixed-point distance <= {:.3e} (f64 estimate)",
                r / (1.0 - sol.gamma)
            );
        }
        let show = |d: &Option<Dec>| d.as_ref().map_or("-".to_string(), |d| d.to_string());
        println!(
            "claims: contraction_modulus {}, bellman_residual {}, zero_tolerance {}, max_sign_mismatches {}",
            show(&claims.contraction_modulus),
            show(&claims.bellman_residual),
            show(&claims.zero_tolerance),
            claims
                .max_sign_mismatches
                .map_or("-".to_string(), |m| m.to_string())
        );
        println!(
            "wrote {} ({}, {})",
            written.certificate.display(),
            written.value.display(),
            written.policy.display()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Solve(a) => run_solve(a),
        Cmd::Check(a) => return hjrl::check::run(&a),
        Cmd::Import {
            which: ImportCmd::Grid(a),
        } => run_import_grid(a),
        Cmd::Import {
            which: ImportCmd::Onnx(a),
        } => run_import_onnx(a),
        Cmd::Prove {
            cert,
            search,
            shard,
            partial,
            merge,
            max_bytes,
            max_nodes,
            quiet,
        } => {
            let how = match (shard, partial) {
                (Some(s), Some(out)) => Some(ProveHow::Shard(s, out)),
                _ if !merge.is_empty() => Some(ProveHow::Merge(merge)),
                _ => None,
            };
            run_prove(&cert, &search.options(), how, max_bytes, max_nodes, quiet)
        }
        Cmd::Experiment {
            which:
                ExperimentCmd::Stage1 {
                    out,
                    horizon,
                    sign_depth,
                },
        } => {
            let o = hjrl::experiment::stage1::Options {
                out,
                horizon,
                sign_depth,
            };
            hjrl::experiment::stage1::run(&o)
                .map(|md| println!("wrote {}", md.display()))
                .map_err(Failure::Other)
        }
        Cmd::Experiment {
            which:
                ExperimentCmd::Air3d {
                    out,
                    problem,
                    sign_depth,
                    network_config,
                    network_iterations,
                    no_network,
                },
        } => (|| {
            let mut cfg = match network_config {
                Some(p) => read_config(Some(&p))?,
                None => hjrl::experiment::air3d::default_network_config(),
            };
            if let Some(n) = network_iterations {
                cfg.iterations = n;
            }
            let o = hjrl::experiment::air3d::Options {
                out,
                problem,
                sign_depth,
                network: (!no_network).then_some(cfg),
            };
            hjrl::experiment::air3d::run(&o)
                .map(|md| println!("wrote {}", md.display()))
                .map_err(Failure::Other)
        })(),
        Cmd::Experiment {
            which:
                ExperimentCmd::Stage2 {
                    out,
                    config,
                    iterations,
                },
        } => (|| {
            let mut cfg = read_config(config.as_deref())?;
            if let Some(k) = iterations {
                cfg.iterations = k;
            }
            let o = hjrl::experiment::stage2::Options { out, config: cfg };
            hjrl::experiment::stage2::run(&o)
                .map(|p| println!("wrote {}", p.display()))
                .map_err(Failure::Other)
        })(),
        Cmd::Experiment {
            which:
                ExperimentCmd::LambdaSweep {
                    out,
                    config,
                    iterations,
                },
        } => (|| {
            let cfg = match &config {
                Some(p) => Some(read_config(Some(p))?),
                None => None,
            };
            hjrl::experiment::sweeps::lambda_sweep(&out, cfg, iterations)
                .map(|p| println!("wrote {}", p.display()))
                .map_err(Failure::Other)
        })(),
        Cmd::Experiment {
            which:
                ExperimentCmd::Highdim {
                    out,
                    paper_budget,
                    iterations,
                },
        } => hjrl::experiment::sweeps::highdim(&out, paper_budget, iterations)
            .map(|p| println!("wrote {}", p.display()))
            .map_err(Failure::Other),
        Cmd::Experiment {
            which:
                ExperimentCmd::Scaling {
                    out,
                    quick,
                    max_seconds,
                },
        } => hjrl::experiment::scaling::run(&hjrl::experiment::scaling::Options {
            out,
            quick,
            max_seconds,
        })
        .map(|p| println!("wrote {}", p.display()))
        .map_err(Failure::Other),
        Cmd::Train(a) => run_train(a),
        Cmd::Compare {
            net,
            grid,
            json,
            plots,
        } => hjrl::learn::commands::run_compare(&net, &grid, json.as_deref(), plots.as_deref())
            .map(|l| println!("{l}"))
            .map_err(Failure::Other),
        Cmd::PlotLosses { log, output } => hjrl::learn::commands::run_plot_losses(&log, &output)
            .map(|l| println!("{l}"))
            .map_err(Failure::Other),
        Cmd::Schema { format } => {
            let schema = match format {
                SchemaKind::Problem => schemars::schema_for!(hjrl::format::problem_v1::Problem),
                SchemaKind::Cert => schemars::schema_for!(hjrl::format::cert_v1::Certificate),
                SchemaKind::Report => schemars::schema_for!(hjrl::format::report_v1::Report),
            };
            println!(
                "{}",
                serde_json::to_string_pretty(&schema).unwrap_or_default()
            );
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("hjrl: error: {e}");
            ExitCode::from(2)
        }
        Err(Failure::Other(e)) => {
            eprintln!("hjrl: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
