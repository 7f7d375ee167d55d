//! TRUSTED: `hjrl-verify`, the certificate checker (see proofs-notes/README.md).
//!
//! args -> `verify::run` -> table + verdict line -> exit code. Exit 0: every check passed;
//! 1: a check failed or a claim is unchecked; 2: the input could not be checked (bad file,
//! bad field, over a limit) or the command line is wrong.

#![forbid(unsafe_code)]

use clap::Parser;
use hjrl::format::error::{InputError, InputErrorKind};
use hjrl::format::limits::{Limits, DEFAULT_MAX_BYTES, DEFAULT_MAX_NODES, DEFAULT_MAX_WORK};
use hjrl::format::report_v1;
use hjrl::verify::{self, report, Options};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Verify an hjrl certificate (`hjrl/cert/v1`) in outward-rounded interval arithmetic.
#[derive(Parser, Debug)]
#[command(name = "hjrl-verify", version)]
struct Args {
    /// The certificate (JSON); referenced files are resolved inside its folder.
    cert: PathBuf,
    /// Also write the report (`hjrl/report/v1`) to this file (atomically).
    #[arg(long, value_name = "REPORT.json")]
    json: Option<PathBuf>,
    /// Refuse (check `problem_match`) unless the embedded problem equals this one.
    #[arg(long, value_name = "PROBLEM.json")]
    problem: Option<PathBuf>,
    /// Print the embedded problem as the checker understood it, and exit.
    #[arg(long)]
    show_problem: bool,
    /// Worker threads (default: one per core). Results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1024))]
    threads: Option<u64>,
    /// No progress bar and no table: only the verdict line.
    #[arg(long)]
    quiet: bool,
    /// Bisection depth of undecided cells in the `sign` check.
    #[arg(long, value_name = "N", default_value_t = verify::DEFAULT_SIGN_DEPTH, value_parser = clap::value_parser!(u32).range(0..=8))]
    sign_depth: u32,
    /// Write the `sign` check's top-level verdict of every cell as an int8 `.npy` of shape
    /// (n_1 - 1, ..., n_d - 1): 0 undecided, 1 inside, 2 outside, 3 mixed.
    #[arg(long, value_name = "FILE.npy")]
    cells_out: Option<PathBuf>,
    /// Draw the `sign` check's cell verdicts as a PNG (a 2D slice for higher dimensions).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// The slice `--plot` draws: one entry per axis, `x` and `y` for the two drawn axes and
    /// a cell index for every other axis, e.g. `x,y,15,15` (default: axes 0 and 1, the middle
    /// cell of every other axis).
    #[arg(long, value_name = "SPEC")]
    slice: Option<String>,
    /// CI gate: check this residual bound instead of the certificate's `bellman_residual`.
    #[arg(long, value_name = "DECIMAL")]
    max_residual: Option<String>,
    /// CI gate: check this zero tolerance instead of the certificate's.
    #[arg(long, value_name = "DECIMAL")]
    zero_tolerance: Option<String>,
    /// CI gate: allow this many sign mismatches instead of the certificate's claim.
    #[arg(long, value_name = "N")]
    max_sign_mismatches: Option<u64>,
    /// Accept the weaker statement of a sign claim whose check decides no cell (it then
    /// passes vacuously, and a row `allow_undecided` says so); without it such a claim
    /// fails as an unchecked claim.
    #[arg(long)]
    allow_undecided: bool,
    /// Also write the checks as JUnit XML (one test case per check), for CI systems.
    #[arg(long, value_name = "FILE.xml")]
    junit: Option<PathBuf>,
    /// Network values: cells per axis of the partition the continuum residual starts from
    /// (default: the cells of the problem's grid).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=100_000))]
    residual_cells: Option<u64>,
    /// Network values: most bisections of a cell in the continuum residual search.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().depth, value_parser = clap::value_parser!(u32).range(0..=20))]
    residual_depth: u32,
    /// Network values: most boxes the continuum residual search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().budget as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    residual_budget: u64,
    /// Network values: most boxes of the continuum residual search on which the Lipschitz
    /// fallback bound (local gradient bounds of W on the box and at its next states) is tried
    /// before the box is bisected; 0 never tries it.
    #[arg(long, value_name = "N", default_value_t = verify::NetworkSearch::default().fallback as u64)]
    residual_fallback: u64,
    /// Network values: how the Lipschitz constant is bounded: `interval` (Jacobian enclosures
    /// by Taylor models, branch and bound), `lp` (also the LipLP relaxation over the ROI and on
    /// the first boxes the search would split), `both` (both searches, side by side).
    #[arg(long, value_name = "METHOD", default_value = "interval", value_parser = ["interval", "lp", "both"])]
    lipschitz_method: String,
    /// Network values: cells per axis of the partition the Lipschitz search starts from.
    #[arg(long, value_name = "N", default_value_t = verify::checks::lipschitz::NETWORK_CELLS as u64, value_parser = clap::value_parser!(u64).range(1..=4096))]
    lipschitz_cells: u64,
    /// Network values: most boxes the Lipschitz search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::checks::lipschitz::NetworkOptions::default().budget as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    lipschitz_budget: u64,
    /// Network values: cells per axis of the partition the HJB residual search starts from.
    #[arg(long, value_name = "N", default_value_t = verify::checks::hjb_residual::CELLS as u64, value_parser = clap::value_parser!(u64).range(1..=4096))]
    hjb_cells: u64,
    /// Network values: most boxes the HJB residual search bounds.
    #[arg(long, value_name = "N", default_value_t = verify::checks::hjb_residual::BUDGET as u64, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    hjb_budget: u64,
    /// Network values, 2D: draw the proved per-cell bound of `hjb_residual` as a PNG heat map
    /// (log10 scale).
    #[arg(long, value_name = "FILE.png")]
    hjb_plot: Option<PathBuf>,
    /// Most grid nodes accepted.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_NODES)]
    max_nodes: u64,
    /// Largest file read, and the largest allocation a check is admitted with, in bytes.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_BYTES)]
    max_bytes: u64,
    /// Most work a check is admitted with, in interval operations (its stated bound is
    /// computed before it starts; proofs-notes/budget.md).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_WORK)]
    max_work: u64,
}

/// Writes `text` to `path` through a temporary file in the same folder and a rename.
fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    tmp.write_all(text.as_bytes())?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

fn write_json(path: &Path, r: &report_v1::Report) -> Result<(), InputError> {
    let fail = |msg: String| {
        InputError::new(
            "--json",
            InputErrorKind::Invalid(format!("cannot write the report: {msg}")),
        )
        .in_file(path)
    };
    let text = serde_json::to_string_pretty(r).map_err(|e| fail(e.to_string()))? + "\n";
    write_atomic(path, &text).map_err(|e| fail(e.to_string()))
}

fn xml_escape(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '&' => "&amp;".to_string(),
            '<' => "&lt;".to_string(),
            '>' => "&gt;".to_string(),
            '"' => "&quot;".to_string(),
            '\'' => "&apos;".to_string(),
            c if (c as u32) < 0x20 && c != '\n' && c != '\t' => " ".to_string(),
            c => c.to_string(),
        })
        .collect()
}

/// `--junit`: the report as JUnit XML, one test case per check (a failed check is a
/// `<failure>`, an input error one `<error>` test case), written atomically.
fn write_junit(path: &Path, cert: &Path, r: &report_v1::Report) -> Result<(), InputError> {
    let class = xml_escape(&format!("hjrl-verify.{}", cert.display()));
    let mut cases = String::new();
    let mut failures = 0;
    for c in &r.checks {
        let detail = xml_escape(&c.detail);
        cases.push_str(&format!(
            "  <testcase classname=\"{class}\" name=\"{}\">",
            xml_escape(&c.name)
        ));
        if c.status == report_v1::Status::Fail {
            failures += 1;
            cases.push_str(&format!("<failure message=\"{detail}\">{detail}</failure>"));
        } else {
            cases.push_str(&format!("<system-out>{detail}</system-out>"));
        }
        cases.push_str("</testcase>\n");
    }
    let mut errors = 0;
    if let Some(e) = &r.error {
        errors = 1;
        let e = xml_escape(e);
        cases.push_str(&format!(
            "  <testcase classname=\"{class}\" name=\"input\"><error message=\"{e}\">{e}</error></testcase>\n"
        ));
    }
    let tests = r.checks.len() + errors;
    let text = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"hjrl-verify\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{:.3}\">\n{cases}</testsuite>\n",
        r.elapsed_s
    );
    write_atomic(path, &text).map_err(|e| {
        InputError::new(
            "--junit",
            InputErrorKind::Invalid(format!("cannot write the report: {e}")),
        )
        .in_file(path)
    })
}

/// `--cells-out`: the cell classes as an int8 `.npy` (atomically).
fn write_cells(path: &Path, r: &verify::Report) -> Result<(), InputError> {
    let fail =
        |msg: String| InputError::new("--cells-out", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, classes)) = &r.cells else {
        return Err(fail(
            "the certificate makes no sign claim, so no cells were classified".into(),
        ));
    };
    let payload: Vec<u8> = classes.iter().map(|&c| c.to_le_bytes()[0]).collect();
    let bytes = hjrl::format::npy::encode(hjrl::format::npy::Dtype::I8, shape, &payload);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| fail(e.to_string()))?;
    tmp.write_all(&bytes).map_err(|e| fail(e.to_string()))?;
    tmp.persist(path).map_err(|e| fail(e.error.to_string()))?;
    Ok(())
}

/// A parsed `--slice`: the drawn axes and the fixed cell index of every axis.
struct Slice {
    x: usize,
    y: usize,
    fixed: Vec<usize>,
}

/// Parses `--slice` for cell shape `shape` (default: axes 0 and 1, middle cells).
fn parse_slice(spec: Option<&str>, shape: &[usize]) -> Result<Slice, String> {
    let d = shape.len();
    let Some(spec) = spec else {
        if d < 2 {
            return Err(format!("--plot needs at least 2 dimensions, not {d}"));
        }
        return Ok(Slice {
            x: 0,
            y: 1,
            fixed: shape.iter().map(|&n| n / 2).collect(),
        });
    };
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != d {
        return Err(format!(
            "`{spec}` has {} entries, the certificate has {d} axes",
            parts.len()
        ));
    }
    let (mut x, mut y, mut fixed) = (None, None, vec![0; d]);
    for (k, part) in parts.iter().enumerate() {
        match *part {
            "x" if x.is_none() => x = Some(k),
            "y" if y.is_none() => y = Some(k),
            "x" | "y" => return Err(format!("`{spec}`: `{part}` appears twice")),
            _ => {
                let i: usize = part.parse().map_err(|_| {
                    format!("`{spec}`: entry {k} is `{part}`, not x, y or a cell index")
                })?;
                if i >= shape[k] {
                    return Err(format!(
                        "`{spec}`: cell index {i} on axis {k}, which has {} cells",
                        shape[k]
                    ));
                }
                fixed[k] = i;
            }
        }
    }
    match (x, y) {
        (Some(x), Some(y)) => Ok(Slice { x, y, fixed }),
        _ => Err(format!("`{spec}` must name one axis x and one axis y")),
    }
}

/// `--hjb-plot`: the proved per-cell bounds of `hjb_residual` (2D networks) as a heat map of
/// log10 (drawing only, after the verdict).
fn plot_hjb(
    path: &Path,
    cert: &Path,
    r: &verify::Report,
    limits: &Limits,
) -> Result<(), InputError> {
    let fail =
        |msg: String| InputError::new("--hjb-plot", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, bounds)) = &r.hjb_cells else {
        return Err(fail("no hjb_residual was computed (a network value with the travel cost and an infinite horizon is needed)".into()));
    };
    if shape.len() != 2 {
        return Err(fail(format!(
            "the heat map needs a 2D problem, not {}D",
            shape.len()
        )));
    }
    let (_, model, _) = verify::checks::integrity::read_certificate(cert, limits)?;
    let ext = |k: usize| {
        use num_traits::ToPrimitive;
        (
            model.axes[k].lo.to_f64().unwrap_or(0.0),
            model.axes[k].hi.to_f64().unwrap_or(1.0),
        )
    };
    let ((x0, x1), (y0, y1)) = (ext(0), ext(1));
    let logs: Vec<f64> = bounds.iter().map(|b| b.max(1e-300).log10()).collect();
    hjrl::experiment::plot::heatmap(
        path,
        "hjb_residual: proved log10 bound per cell",
        (shape[0], shape[1]),
        &logs,
        (x0, x1, y0, y1),
        ("x0", "x1"),
        &[],
    )
    .map_err(|e| fail(format!("cannot draw: {e}")))
}

/// `--plot`: the cell verdicts of a 2D certificate (or a 2D slice, `--slice`) as a PNG
/// (drawing only, after the verdict; the picture code is untrusted and cannot change a
/// check).
fn plot_cells(
    path: &Path,
    cert: &Path,
    r: &verify::Report,
    limits: &Limits,
    slice: Option<&str>,
) -> Result<(), InputError> {
    let fail = |msg: String| InputError::new("--plot", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, classes)) = &r.cells else {
        return Err(fail(
            "the certificate makes no sign claim, so no cells were classified".into(),
        ));
    };
    let sl = parse_slice(slice, shape)
        .map_err(|m| InputError::new("--slice", InputErrorKind::Invalid(m)))?;
    let (_, problem, _) = hjrl::verify::checks::integrity::read_certificate(cert, limits)?;
    let bound = |q: &num_rational::BigRational| num_traits::ToPrimitive::to_f64(q).unwrap_or(0.0);
    let (ax, ay) = (&problem.axes[sl.x], &problem.axes[sl.y]);
    let extent = (bound(&ax.lo), bound(&ax.hi), bound(&ay.lo), bound(&ay.hi));
    // C-order strides of the cell array
    let mut strides = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    let base: usize = (0..shape.len())
        .filter(|&k| k != sl.x && k != sl.y)
        .map(|k| sl.fixed[k] * strides[k])
        .sum();
    let (nx, ny) = (shape[sl.x], shape[sl.y]);
    let mut plane = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let flat = base + i * strides[sl.x] + j * strides[sl.y];
            plane.push(classes.get(flat).copied().unwrap_or(0));
        }
    }
    let on_slice = |cell: &[usize]| {
        (0..shape.len()).all(|k| k == sl.x || k == sl.y || cell.get(k) == Some(&sl.fixed[k]))
    };
    let mut mismatched: Vec<(usize, usize)> = r
        .to_wire()
        .checks
        .iter()
        .filter_map(|c| c.mismatches.as_ref())
        .flatten()
        .filter(|m| on_slice(&m.cell))
        .filter_map(|m| Some((*m.cell.get(sl.x)?, *m.cell.get(sl.y)?)))
        .collect();
    mismatched.dedup();
    let what = if shape.len() == 2 {
        String::new()
    } else {
        let spec: Vec<String> = (0..shape.len())
            .map(|k| match k {
                k if k == sl.x => "x".to_string(),
                k if k == sl.y => "y".to_string(),
                k => sl.fixed[k].to_string(),
            })
            .collect();
        format!(" (slice {})", spec.join(","))
    };
    let title = format!("hjrl-verify cell verdicts: {}{what}", cert.display());
    hjrl::experiment::plot::cell_map(path, &title, (nx, ny), &plane, extent, &mismatched)
        .map_err(|e| fail(e.to_string()))
}

/// Keeps the first error of the outputs written.
fn keep_first(slot: &mut Option<InputError>, r: Result<(), InputError>) {
    if let (Err(e), None) = (r, &slot) {
        *slot = Some(e);
    }
}

fn main() -> ExitCode {
    let start = Instant::now();
    let args = Args::parse();
    let limits = Limits {
        max_nodes: args.max_nodes,
        max_bytes: args.max_bytes,
        max_work: args.max_work,
    };
    let mut stdout = std::io::stdout().lock();

    if args.show_problem {
        return match verify::show_problem(&args.cert, &limits) {
            Ok(text) => {
                let _ = write!(stdout, "{text}");
                ExitCode::from(0)
            }
            Err(e) => {
                eprintln!("hjrl-verify: {e}");
                ExitCode::from(2)
            }
        };
    }

    let result: Result<verify::Report, InputError> = (|| {
        let expected_problem = match &args.problem {
            Some(p) => Some(verify::load_expected_problem(p, &limits)?),
            None => None,
        };
        let dec = |flag: &str,
                   v: &Option<String>|
         -> Result<Option<hjrl::format::decimal::Dec>, InputError> {
            v.as_deref()
                .map(|t| {
                    hjrl::format::decimal::Dec::parse(t)
                        .map_err(|e| InputError::new(flag, InputErrorKind::Invalid(e.to_string())))
                })
                .transpose()
        };
        let opts = Options {
            limits,
            threads: args.threads.and_then(|n| usize::try_from(n).ok()),
            expected_problem,
            progress: !args.quiet,
            sign_depth: args.sign_depth,
            thresholds: verify::Thresholds {
                bellman_residual: dec("--max-residual", &args.max_residual)?,
                zero_tolerance: dec("--zero-tolerance", &args.zero_tolerance)?,
                max_sign_mismatches: args.max_sign_mismatches,
            },
            network: verify::NetworkSearch {
                cells: args.residual_cells.and_then(|n| usize::try_from(n).ok()),
                depth: args.residual_depth,
                budget: usize::try_from(args.residual_budget).unwrap_or(usize::MAX),
                lipschitz: verify::checks::lipschitz::NetworkOptions {
                    method: match args.lipschitz_method.as_str() {
                        "interval" => verify::checks::lipschitz::LipschitzMethod::Interval,
                        "both" => verify::checks::lipschitz::LipschitzMethod::Both,
                        _ => verify::checks::lipschitz::LipschitzMethod::Lp,
                    },
                    cells: usize::try_from(args.lipschitz_cells).unwrap_or(1),
                    budget: usize::try_from(args.lipschitz_budget).unwrap_or(usize::MAX),
                    ..Default::default()
                },
                hjb_cells: usize::try_from(args.hjb_cells).unwrap_or(1),
                hjb_budget: usize::try_from(args.hjb_budget).unwrap_or(usize::MAX),
                fallback: usize::try_from(args.residual_fallback).unwrap_or(usize::MAX),
            },
            allow_undecided: args.allow_undecided,
            classify_all: args.cells_out.is_some() || args.plot.is_some(),
        };
        verify::run(&args.cert, &opts)
    })();

    // Any requested output that could not be written turns the run into an input error
    // (exit 2), whatever else was written: the first such error is the one reported.
    let mut output_error: Option<InputError> = None;
    if let Ok(r) = &result {
        if let Some(path) = &args.cells_out {
            keep_first(&mut output_error, write_cells(path, r));
        }
        if let Some(path) = &args.plot {
            keep_first(
                &mut output_error,
                plot_cells(path, &args.cert, r, &limits, args.slice.as_deref()),
            );
        }
        if let Some(path) = &args.hjb_plot {
            keep_first(&mut output_error, plot_hjb(path, &args.cert, r, &limits));
        }
    }
    // the JSON and JUnit reports carry the first error so far (a later one still exits 2)
    let wire = |err: Option<&InputError>| match (&result, err) {
        (Ok(r), None) => r.to_wire(),
        (Err(e), _) | (Ok(_), Some(e)) => report::error_wire(
            verify::error_inputs(&args.cert, &limits),
            e,
            start.elapsed(),
        ),
    };
    if let Some(path) = &args.json {
        let w = wire(output_error.as_ref());
        keep_first(&mut output_error, write_json(path, &w));
    }
    if let Some(path) = &args.junit {
        let w = wire(output_error.as_ref());
        keep_first(&mut output_error, write_junit(path, &args.cert, &w));
    }
    let json_error = output_error;
    let outcome = match (&result, &json_error) {
        (Err(e), _) | (Ok(_), Some(e)) => report::Outcome::Error(e),
        (Ok(r), None) => report::Outcome::Checked(r),
    };
    if let (Ok(r), false) = (&result, args.quiet) {
        let _ = report::print_table(&mut stdout, r);
    }
    if let report::Outcome::Error(e) = outcome {
        eprintln!("hjrl-verify: {e}");
    }
    let _ = report::print_verdict(&mut stdout, outcome);
    ExitCode::from(report::exit_code(outcome))
}
