//! TRUSTED: the checker behind `hjrl-verify` (see `proofs-notes/`).
//!
//! [`run`] reads a certificate, verifies its integrity, builds the interval model of its
//! problem, recomputes the discrete operator in outward-rounded interval arithmetic, and
//! reports one check per claim. A failed check is a value (`Status::Fail`); an input that
//! cannot be checked is an `Err(InputError)` (exit 2).
//!
//! Layout: [`exact`] (rationals in and out), [`ival`] (the interval primitive, the only
//! file naming inari), [`model`] (the interval model), [`interp`] (the hull over touched
//! cells), [`operator`] (the node enclosure and sweeps), [`checks`] (one file per check),
//! [`report`] (table, verdict line).
//!
//! **Architecture Invariant:** nothing here names the solver module; no f64 arithmetic (the
//! lint wall below); claims are compared with bounds exactly, in rationals.

#![forbid(unsafe_code)]
#![deny(
    clippy::float_arithmetic,
    clippy::float_cmp,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::cast_possible_truncation
)]

pub mod budget;
pub mod checks;
pub mod claims;
pub mod exact;
pub mod flow;
pub mod held_flow;
pub mod interp;
pub mod interval_model;
pub mod ival;
pub mod judge;
pub mod lp;
pub mod measure;
pub mod network;
pub mod operator;
pub mod partial;
pub mod report;
pub mod shard;
pub mod sign;
pub mod system;

#[doc = include_str!("../../../../proofs-notes/README.md")]
pub mod notes {}

use crate::format::error::{InputError, InputErrorKind};
use crate::format::limits::Limits;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Problem;
use crate::format::report_v1::Inputs;
use crate::format::sign_hint::SignHint;
use interval_model::{HorizonSteps, IntervalModel};
use report::Progress;
pub use report::Report;
use std::path::Path;
use std::time::Instant;

/// How to check (`Default`: default limits, rayon's threads, no progress bar, no thresholds,
/// a sign check that stops once its verdict is decided). Nothing here changes what is
/// proved: the partitions, pieces and witnesses come from the certificate's hints.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Size limits (nodes, bytes), checked before allocating.
    pub limits: Limits,
    /// Worker threads; `None`: rayon's default (one per core). Results do not depend on it.
    pub threads: Option<usize>,
    /// `--problem`: the problem the user holds; the check `problem_match` compares it with
    /// the embedded one.
    pub expected_problem: Option<Problem>,
    /// Draw a progress bar on stderr (only when stderr is a terminal).
    pub progress: bool,
    /// CI-gate thresholds from flags: each replaces (or supplies) the certificate's claim.
    pub thresholds: Thresholds,
    /// `--allow-undecided`: a sign claim whose check decides no cell passes (vacuously)
    /// instead of failing as an unchecked claim.
    pub allow_undecided: bool,
    /// Classify every cell of the `sign` check even once its mismatches decide the verdict
    /// (set when a cell map is wanted: `--cells-out`, `--plot`); otherwise a grid's
    /// classification stops after the chunk of cells that decides it.
    pub classify_all: bool,
}

/// Thresholds given on the command line (`--max-residual`, `--zero-tolerance`,
/// `--max-sign-mismatches`); a set one is checked in place of the certificate's claim.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Thresholds {
    pub bellman_residual: Option<crate::format::decimal::Dec>,
    pub zero_tolerance: Option<crate::format::decimal::Dec>,
    pub max_sign_mismatches: Option<u64>,
}

impl Thresholds {
    /// Applies the thresholds to `claims`; returns the report row saying what was replaced,
    /// if anything was.
    fn apply(
        &self,
        claims: &mut crate::format::cert_v1::Claims,
    ) -> Option<crate::format::report_v1::CheckReport> {
        let mut said = Vec::new();
        if let Some(r) = &self.bellman_residual {
            said.push(format!("bellman_residual {r} (--max-residual)"));
            claims.bellman_residual = Some(r.clone());
        }
        if let Some(z) = &self.zero_tolerance {
            said.push(format!("zero_tolerance {z} (--zero-tolerance)"));
            claims.zero_tolerance = Some(z.clone());
        }
        if let Some(k) = self.max_sign_mismatches {
            said.push(format!("max_sign_mismatches {k} (--max-sign-mismatches)"));
            claims.max_sign_mismatches = Some(k);
        }
        (!said.is_empty()).then(|| {
            report::check(
                "thresholds",
                true,
                None,
                None,
                format!(
                    "checked against the command line instead of the certificate: {}",
                    said.join(", ")
                ),
            )
        })
    }
}

/// Checks the certificate at `cert_path`.
pub fn run(cert_path: &Path, opts: &Options) -> Result<Report, InputError> {
    let start = Instant::now();
    with_threads(opts, || run_inner(cert_path, opts, start))
}

/// A certificate read, its thresholds applied, its model built and its checks admitted.
struct Prepared {
    loaded: checks::integrity::Loaded,
    m: IntervalModel,
    gate: Option<crate::format::report_v1::CheckReport>,
    work: budget::Admitted,
}

fn prepare(cert_path: &Path, opts: &Options) -> Result<Prepared, InputError> {
    let mut loaded = checks::integrity::load(cert_path, &opts.limits)?;
    let gate = opts.thresholds.apply(&mut loaded.cert.claims);
    check_zero_tolerance(&loaded.cert.claims, opts).map_err(|e| e.in_file(cert_path))?;
    let m = IntervalModel::new(&loaded.problem);
    let work = match &loaded.network {
        Some(_) if m.horizon != HorizonSteps::Infinite => {
            return Err(InputError::invalid(
                "problem.horizon",
                "a network value is stationary (it has no time input), so it cannot be the value of a finite horizon; finite-horizon network certificates are refused",
            )
            .in_file(cert_path));
        }
        Some(net) => network_supported(&loaded.problem)
            .and_then(|()| admit_network(&m, net, opts, &loaded)),
        None => admit_grid(
            &loaded.problem,
            &m,
            opts,
            &loaded.cert.claims,
            ok_hint(&loaded),
        ),
    }
    .map_err(|e| e.in_file(cert_path))?;
    Ok(Prepared {
        loaded,
        m,
        gate,
        work,
    })
}

/// What one shard (or the whole run) measured, with the sign classes of a whole run and
/// the wall time of the measurement.
struct Measurement {
    measured: measure::Measured,
    cells: Option<measure::CellClasses>,
    /// wall time of the operator sweeps (of all measurements for a network value)
    sweeps: std::time::Duration,
}

/// Measures every check of `p` on `shard`'s slice.
fn measure_all(
    cert_path: &Path,
    p: &Prepared,
    opts: &Options,
    shard: shard::Shard,
) -> Result<Measurement, InputError> {
    let t0 = Instant::now();
    let (measured, cells, sweeps) = match &p.loaded.network {
        Some(net) => {
            let (n, c) = measure::network(&p.loaded, net, &p.m, shard);
            (measure::Measured::Network(n), c, t0.elapsed())
        }
        None => {
            // the shipped grid as exact point intervals (integrity checked finiteness)
            let v = operator::points(&p.loaded.values).map_err(|i| {
                InputError::invalid("value", format!("non-finite value at flat index {i}"))
                    .in_file(cert_path)
            })?;
            let sweeps = match p.m.horizon {
                HorizonSteps::Infinite => 1,
                HorizonSteps::Finite { steps } => steps,
            };
            let nodes = shard.range(p.m.node_count).len() as u64;
            let progress = Progress::new(opts.progress, nodes.saturating_mul(sweeps));
            let (g, c, sweeps) = measure::grid(&p.loaded, &p.m, &v, opts, shard, &progress);
            progress.finish();
            (measure::Measured::Grid(g), c, sweeps)
        }
    };
    Ok(Measurement {
        measured,
        cells,
        sweeps,
    })
}

/// The report of `p` from what was measured (an unsharded run, or the merge of all shards).
fn judge_all(p: Prepared, opts: &Options, me: Measurement, start: Instant) -> Report {
    let Prepared {
        loaded,
        m,
        gate,
        work,
    } = p;
    let mut ledger = claims::Ledger::new(loaded.cert.claims.clone());
    let mut out = vec![loaded.check.clone()];
    out.extend(gate);
    if opts.allow_undecided {
        out.push(report::check(
            "allow_undecided",
            true,
            None,
            None,
            "--allow-undecided: a sign claim whose check decides no cell passes vacuously instead of failing as unchecked",
        ));
    }
    if let Some(e) = &opts.expected_problem {
        out.push(checks::problem_match(&loaded.cert.problem, e));
    }
    let (mut nodes, mut actions, mut sweeps) = (0, 0, 0);
    let mut hjb_cells = None;
    match &me.measured {
        measure::Measured::Network(nm) => {
            hjb_cells =
                judge::network(&loaded, &m, opts.allow_undecided, nm, &mut ledger, &mut out);
        }
        measure::Measured::Grid(g) => {
            nodes = u64::try_from(m.node_count).unwrap_or(u64::MAX);
            // every (control, disturbance) pair is one foot per node
            actions = u64::try_from(m.shift.len()).unwrap_or(u64::MAX);
            sweeps = match m.horizon {
                HorizonSteps::Infinite => 1,
                HorizonSteps::Finite { steps } => steps,
            };
            judge::grid(&loaded, &m, opts.allow_undecided, g, &mut ledger, &mut out);
        }
    }
    out.extend(ledger.finish());
    out.push(work.row());
    let mut r = finish(
        me.cells,
        out,
        loaded.inputs,
        start,
        me.sweeps,
        nodes,
        actions,
        sweeps,
    );
    r.hjb_cells = hjb_cells;
    r
}

fn run_inner(cert_path: &Path, opts: &Options, start: Instant) -> Result<Report, InputError> {
    let p = prepare(cert_path, opts)?;
    let me = measure_all(cert_path, &p, opts, shard::Shard::WHOLE)?;
    Ok(judge_all(p, opts, me, start))
}

/// `--shard I/N`: measures shard I's slice of every check and returns the partial result
/// (no verdict: `combine` judges the merge of all N).
pub fn run_shard(
    cert_path: &Path,
    opts: &Options,
    shard: shard::Shard,
) -> Result<partial::Partial, InputError> {
    with_threads(opts, || {
        let p = prepare(cert_path, opts)?;
        let me = measure_all(cert_path, &p, opts, shard)?;
        Ok(partial::Partial::new(
            &p.loaded.inputs,
            opts,
            shard,
            me.measured,
            me.sweeps,
        ))
    })
}

/// `hjrl-verify combine`: the report of the certificate the partials were measured on (its
/// path from the partials unless `cert` is given), judged from their merge under the
/// shards' options and limits (`read`: the limits for reading the partials). Refuses
/// (exit 2) partials of different inputs, options, checker builds or shard counts, and
/// missing or repeated shards.
pub fn combine(
    partial_paths: &[std::path::PathBuf],
    cert: Option<&Path>,
    read: &Limits,
    threads: Option<usize>,
) -> Result<Report, InputError> {
    let start = Instant::now();
    let parts = partial::read_all(partial_paths, read)?;
    let merged = partial::merge(parts)?;
    let cert_path = cert
        .map(Path::to_path_buf)
        .unwrap_or_else(|| std::path::PathBuf::from(&merged.inputs.certificate));
    let opts = merged.options(threads);
    with_threads(&opts, || {
        let p = prepare(&cert_path, &opts)?;
        partial::same_inputs(&merged.inputs, &p.loaded.inputs)
            .map_err(|why| InputError::invalid("inputs", why).in_file(&cert_path))?;
        measure::validate(&merged.measured, &p.loaded, &p.m)
            .map_err(|why| InputError::invalid("measured", why).in_file(&partial_paths[0]))?;
        let me = Measurement {
            measured: merged.measured,
            cells: None,
            sweeps: merged.sweeps,
        };
        Ok(judge_all(p, &opts, me, start))
    })
}

/// Runs `f` on `opts.threads` worker threads (rayon's default when unset).
fn with_threads<T: Send>(
    opts: &Options,
    f: impl FnOnce() -> Result<T, InputError> + Send,
) -> Result<T, InputError> {
    match opts.threads {
        None => f(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| InputError::new("--threads", InputErrorKind::Invalid(e.to_string())))?
            .install(f),
    }
}

/// The grid's cells ([`IntervalModel::cell_shape`]), saturating.
fn cell_count(m: &IntervalModel) -> u64 {
    m.cell_shape()
        .iter()
        .fold(1u64, |c, &s| c.saturating_mul(s as u64))
}

/// The size of the sign check of `m` (`piece_bound`: the work of one bound of the value).
fn sign_size(
    p: &crate::format::problem_model::ProblemModel,
    m: &IntervalModel,
    finite_steps: Option<u64>,
    piece_bound: u64,
) -> budget::SignSize {
    budget::SignSize {
        unicycle_units: sign::unicycle_units(p),
        dim: m.dim,
        cells: cell_count(m),
        depth: sign::effective_depth(m.dim, 8),
        actions: m.actions.len(),
        target_dim: m.coords.len(),
        finite_steps,
        piece_bound,
    }
}

/// Whether network values of this problem can be checked: every system with the Euler step,
/// and linear systems with the exact step too (the Taylor models of the next state use the
/// exact flow's matrices); clamped and periodic axes, with or without a game. The closed-form
/// flow of the nonlinear systems (`discretization.step: "exact"`) has no Taylor model here.
/// Every path that bounds a network over a problem (the checker, `hjrl prove`, `hjrl import
/// onnx`) asks this first.
pub fn network_supported(p: &crate::format::problem_model::ProblemModel) -> Result<(), InputError> {
    if system::is_linear(p) || p.step == crate::format::problem_v1::Step::Euler {
        return Ok(());
    }
    Err(InputError::invalid(
        "discretization.step",
        "network values of dubins3d and air3d are checked with the Euler step only (the exact held-input flow of the nonlinear systems has no Taylor model in the network checks yet)",
    ))
}

/// Admits the checks of a grid value against the work budget before any of them starts.
fn admit_grid(
    problem: &crate::format::problem_model::ProblemModel,
    m: &IntervalModel,
    opts: &Options,
    claims: &crate::format::cert_v1::Claims,
    hint: Option<&SignHint>,
) -> Result<budget::Admitted, InputError> {
    let mut a = budget::Admitted::new(&opts.limits);
    let (sweeps, finite) = match m.horizon {
        HorizonSteps::Infinite => (1, None),
        HorizonSteps::Finite { steps } => (steps, Some(steps)),
    };
    let gated = m.sign_gate == crate::format::problem_v1::SignGate::Reach;
    // one foot per node and (control, disturbance) pair
    a.admit(budget::grid_sweeps(
        m.dim,
        m.node_count,
        m.shift.len(),
        sweeps,
        gated,
    ))?;
    a.admit(budget::grid_lipschitz(m.dim, m.node_count as u64))?;
    // a problem out of the classifier's scope never reads its sign hint
    let classified = sign::Classifier::scope(problem).is_ok();
    if let (true, true, Some(h)) = (classified, claims.has_sign(), hint) {
        let piece = budget::grid_piece_bound(m.dim, sign::effective_depth(m.dim, 8));
        a.admit(hinted_sign_cost(&sign_size(problem, m, finite, piece), h))?;
    }
    Ok(a)
}

/// The certificate's sign hint when it parsed (a malformed one fails the claim unchecked).
fn ok_hint(loaded: &checks::integrity::Loaded) -> Option<&SignHint> {
    loaded.hints.sign.as_ref().and_then(|h| h.as_ref().ok())
}

/// The sign check's cost from its hint's size: its tokens, and the witness steps bounded by
/// the sum of the low 16 bits of every word (each run's steps, overcounting the length words).
fn hinted_sign_cost(size: &budget::SignSize, h: &SignHint) -> budget::Cost {
    let steps = h
        .words
        .iter()
        .fold(0u64, |s, &w| s.saturating_add(u64::from(w & 0xffff)));
    budget::sign_hinted(size, h.tokens.len() as u64, steps)
}

/// Admits the checks of a network value against the work budget before any of them starts,
/// from the sizes of their hints (a check without a usable hint costs nothing: it fails).
fn admit_network(
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
    opts: &Options,
    loaded: &checks::integrity::Loaded,
) -> Result<budget::Admitted, InputError> {
    let mut a = budget::Admitted::new(&opts.limits);
    let widths = net.widths();
    let eval = budget::network_eval(&widths);
    let n = m.dim as u64;
    // one network evaluation per next-state variant of every (control, disturbance) pair
    let pairs = m.shift.len() as u64;
    let splits = m.periodic.iter().filter(|&&p| p).count();
    let variants = 1u64 << splits.min(network::next_state::MAX_SEAM_SPLITS);
    let actions = pairs.saturating_mul(variants);
    let widest = widths.iter().copied().max().unwrap_or(0) as u64;
    fn ok(
        h: &Option<Result<crate::format::box_hint::BoxHint, String>>,
    ) -> Option<&crate::format::box_hint::BoxHint> {
        h.as_ref().and_then(|h| h.as_ref().ok())
    }
    let travel = m.cost == crate::format::problem_v1::CostKind::Travel;
    // (check, hint, work per box, work per second bound): the residual bounds W and its A
    // next states (its second bound: A + 1 gradient passes and a point bound); a gradient
    // pass carries n + 2 models per evaluation and the Lipschitz box bound makes two (the
    // box and its center); the HJB bound one pass plus n model products per action; an LP
    // leaf adds its dual words times a row's width
    let grad = eval.saturating_mul(n.saturating_add(2));
    let t = n.saturating_add(1).saturating_mul(n.saturating_add(2)) / 2;
    let products = actions
        .saturating_mul(n)
        .saturating_mul(t.saturating_mul(t));
    let residual_box = eval.saturating_mul(actions.saturating_add(1));
    let checks = [
        (
            "bellman_residual",
            ok(&loaded.hints.residual),
            residual_box,
            grad.saturating_mul(actions.saturating_add(1))
                .saturating_add(residual_box),
        ),
        (
            "lipschitz",
            ok(&loaded.hints.lipschitz),
            grad.saturating_mul(2),
            grad.saturating_mul(2),
        ),
        (
            "hjb_residual",
            ok(&loaded.hints.hjb_residual).filter(|_| travel),
            grad.saturating_mul(2).saturating_add(products),
            0,
        ),
    ];
    for (what, hint, per_box, per_second) in checks {
        let Some(h) = hint else { continue };
        let (leaves, seconds) = h.leaf_counts();
        let extra = seconds
            .saturating_mul(per_second)
            .saturating_add((h.duals.len() as u64).saturating_mul(widest.saturating_add(3)));
        let cells = h.cells.iter().fold(1u64, |c, &k| c.saturating_mul(k));
        a.admit(budget::partition(
            what, leaves, per_box, extra, cells, m.dim,
        ))?;
    }
    if let (true, Some(h)) = (loaded.cert.claims.has_sign(), ok_hint(loaded)) {
        let levels = checks::sign::network_refine(m.dim) as usize;
        let refine = budget::pow2_saturating(m.dim.saturating_mul(levels)).saturating_mul(2);
        let piece = eval.saturating_mul(refine);
        a.admit(hinted_sign_cost(
            &sign_size(&loaded.problem, m, None, piece),
            h,
        ))?;
    }
    Ok(a)
}

/// A zero tolerance below 0 is an input error (it would make every outside cell fail,
/// or with the reach cost demand V >= a positive number): exit 2 naming where it came from.
fn check_zero_tolerance(
    claims: &crate::format::cert_v1::Claims,
    opts: &Options,
) -> Result<(), InputError> {
    use num_traits::Signed;
    match &claims.zero_tolerance {
        Some(z) if z.to_rational().is_negative() => Err(InputError::invalid(
            if opts.thresholds.zero_tolerance.is_some() {
                "--zero-tolerance"
            } else {
                "claims.zero_tolerance"
            },
            format!("zero_tolerance {z} is below 0 (a tolerance is >= 0)"),
        )),
        _ => Ok(()),
    }
}

#[allow(clippy::too_many_arguments)]
fn finish(
    cells: Option<(Vec<usize>, Vec<i8>)>,
    checks: Vec<crate::format::report_v1::CheckReport>,
    inputs: Inputs,
    start: Instant,
    sweep_time: std::time::Duration,
    nodes: u64,
    actions: u64,
    sweeps: u64,
) -> Report {
    Report {
        cells,
        hjb_cells: None,
        checks,
        inputs,
        elapsed: start.elapsed(),
        sweep_time,
        node_checks: nodes.saturating_mul(actions).saturating_mul(sweeps),
    }
}

/// `--show-problem`: the embedded problem as the checker understood it.
pub fn show_problem(cert_path: &Path, limits: &Limits) -> Result<String, InputError> {
    let (cert, problem, _) = checks::integrity::read_certificate(cert_path, limits)?;
    let m = IntervalModel::new(&problem);
    let canonical = crate::format::canonical_problem_json(&cert.problem);
    Ok(report::render_problem(&problem, &m, &canonical))
}

/// `--problem P`: reads P and validates it (an invalid P is an input error, exit 2).
pub fn load_expected_problem(path: &Path, limits: &Limits) -> Result<Problem, InputError> {
    let p = crate::format::read_problem(path, limits.max_bytes)?;
    ProblemModel::from_format(&p, limits).map_err(|e| e.in_file(path))?;
    Ok(p)
}

/// What can be said about the inputs of a run that failed with an input error: the
/// certificate's path and, when it can be read within the limits, its sha256.
pub fn error_inputs(cert_path: &Path, limits: &Limits) -> Inputs {
    let sha = crate::format::read_file(cert_path, limits.max_bytes)
        .map(|b| crate::format::sha256_hex(&b))
        .unwrap_or_default();
    Inputs {
        certificate: cert_path.display().to_string(),
        certificate_sha256: sha,
        problem_sha256: String::new(),
        files: Vec::new(),
    }
}
