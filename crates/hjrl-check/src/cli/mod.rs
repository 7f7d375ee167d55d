//! `hjrl-verify` from parsed arguments to an exit code: options -> `verify::run` -> outputs
//! -> table and verdict line. Exit 0: every check passed; 1: a check failed or a claim is
//! unchecked; 2: the input could not be checked (bad file, bad field, over a limit) or the
//! command line is wrong.

mod args;
pub mod output;

pub use args::{Args, CombineArgs};

use crate::format::decimal::Dec;
use crate::format::error::{InputError, InputErrorKind};
use crate::format::limits::Limits;
use crate::verify::{self, report, Options};
use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

/// Draws `--plot` / `--hjb-plot` after the verdict; it sees the report, never a check.
pub type Draw<'a> = &'a dyn Fn(&Args, &verify::Report, &Limits) -> Result<(), InputError>;

/// What the untrusted `hjrl check` adds to the trusted command line: pictures. `hjrl-verify`
/// runs without and refuses the flags that need them.
#[derive(Default)]
pub struct Extras<'a> {
    pub draw: Option<Draw<'a>>,
}

/// The run's limits from the command line.
pub fn limits(args: &Args) -> Limits {
    Limits {
        max_nodes: args.max_nodes,
        max_bytes: args.max_bytes,
        max_work: args.max_work,
    }
}

/// Refuses the flags whose work the trusted binary does not link (exit 2, naming the flag).
fn refuse_missing_extras(args: &Args, extras: &Extras) -> Result<(), InputError> {
    let moved = |flag: &str, why: &str| {
        Err(InputError::new(
            flag,
            InputErrorKind::Invalid(format!(
                "{why}, which the trusted checker does not link: run `hjrl check` with the same arguments (it runs this checker with them)"
            )),
        ))
    };
    if extras.draw.is_none() {
        if args.plot.is_some() {
            return moved("--plot", "pictures are drawn by the producer binary");
        }
        if args.hjb_plot.is_some() {
            return moved("--hjb-plot", "pictures are drawn by the producer binary");
        }
    }
    Ok(())
}

fn dec(flag: &str, v: &Option<String>) -> Result<Option<Dec>, InputError> {
    v.as_deref()
        .map(|t| {
            Dec::parse(t).map_err(|e| InputError::new(flag, InputErrorKind::Invalid(e.to_string())))
        })
        .transpose()
}

/// The checker's options from the command line.
fn options(args: &Args) -> Result<Options, InputError> {
    let limits = limits(args);
    let expected_problem = match &args.problem {
        Some(p) => Some(verify::load_expected_problem(p, &limits)?),
        None => None,
    };
    Ok(Options {
        limits,
        threads: args.threads.and_then(|n| usize::try_from(n).ok()),
        expected_problem,
        progress: !args.quiet,
        thresholds: verify::Thresholds {
            bellman_residual: dec("--max-residual", &args.max_residual)?,
            zero_tolerance: dec("--zero-tolerance", &args.zero_tolerance)?,
            max_sign_mismatches: args.max_sign_mismatches,
        },
        allow_undecided: args.allow_undecided,
        classify_all: args.classify_all || args.cells_out.is_some() || args.plot.is_some(),
    })
}

/// Keeps the first error of the outputs written.
fn keep_first(slot: &mut Option<InputError>, r: Result<(), InputError>) {
    if let (Err(e), None) = (r, &slot) {
        *slot = Some(e);
    }
}

/// Writes every requested output of a checked run; the first failure is kept (exit 2).
fn write_outputs(args: &Args, extras: &Extras, r: &verify::Report) -> Option<InputError> {
    let limits = limits(args);
    let mut first = None;
    if let Some(path) = &args.cells_out {
        keep_first(&mut first, output::write_cells(path, r));
    }
    if let Some(path) = &args.hjb_cells_out {
        keep_first(&mut first, output::write_hjb_cells(path, r));
    }
    if let Some(draw) = extras.draw {
        if args.plot.is_some() || args.hjb_plot.is_some() {
            keep_first(&mut first, draw(args, r, &limits));
        }
    }
    first
}

/// `hjrl-verify`'s whole run: check, write the outputs, print the table and the verdict
/// (`--shard`: measure one slice and write its partial result instead).
pub fn run(args: &Args, extras: &Extras) -> ExitCode {
    let start = Instant::now();
    let limits = limits(args);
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
    if let (Some(shard), Some(out)) = (&args.shard, &args.partial) {
        return run_shard(args, shard, out);
    }
    let result = refuse_missing_extras(args, extras)
        .and_then(|()| options(args))
        .and_then(|opts| verify::run(&args.cert, &opts));
    // Any requested output that could not be written turns the run into an input error
    // (exit 2), whatever else was written: the first such error is the one reported.
    let output_error = result
        .as_ref()
        .ok()
        .and_then(|r| write_outputs(args, extras, r));
    let to = Outputs {
        json: args.json.as_deref(),
        junit: args.junit.as_deref(),
        quiet: args.quiet,
        cert: &args.cert,
        limits: &limits,
    };
    conclude(result, output_error, &to, start)
}

/// Where a checked run's report goes.
struct Outputs<'a> {
    json: Option<&'a std::path::Path>,
    junit: Option<&'a std::path::Path>,
    quiet: bool,
    cert: &'a std::path::Path,
    limits: &'a Limits,
}

/// Writes the JSON and JUnit reports, prints the table and the verdict, and gives the exit
/// code (0 verified, 1 refuted, 2 input error).
fn conclude(
    result: Result<verify::Report, InputError>,
    mut output_error: Option<InputError>,
    to: &Outputs,
    start: Instant,
) -> ExitCode {
    let mut stdout = std::io::stdout().lock();
    // the JSON and JUnit reports carry the first error so far (a later one still exits 2)
    let wire = |err: Option<&InputError>| match (&result, err) {
        (Ok(r), None) => r.to_wire(),
        (Err(e), _) | (Ok(_), Some(e)) => {
            report::error_wire(verify::error_inputs(to.cert, to.limits), e, start.elapsed())
        }
    };
    if let Some(path) = to.json {
        let w = wire(output_error.as_ref());
        keep_first(&mut output_error, output::write_json(path, &w));
    }
    if let Some(path) = to.junit {
        let w = wire(output_error.as_ref());
        keep_first(&mut output_error, output::write_junit(path, to.cert, &w));
    }
    let outcome = match (&result, &output_error) {
        (Err(e), _) | (Ok(_), Some(e)) => report::Outcome::Error(e),
        (Ok(r), None) => report::Outcome::Checked(r),
    };
    if let (Ok(r), false) = (&result, to.quiet) {
        let _ = report::print_table(&mut stdout, r);
    }
    if let report::Outcome::Error(e) = outcome {
        eprintln!("hjrl-verify: {e}");
    }
    let _ = report::print_verdict(&mut stdout, outcome);
    ExitCode::from(report::exit_code(outcome))
}

/// The flags a shard refuses: its output is the partial result, not a report or a map.
fn refuse_with_shard(args: &Args) -> Result<(), InputError> {
    let given = [
        ("--json", args.json.is_some()),
        ("--junit", args.junit.is_some()),
        ("--cells-out", args.cells_out.is_some()),
        ("--hjb-cells-out", args.hjb_cells_out.is_some()),
        ("--plot", args.plot.is_some()),
        ("--hjb-plot", args.hjb_plot.is_some()),
    ];
    match given.iter().find(|(_, on)| *on) {
        Some((flag, _)) => Err(InputError::new(
            *flag,
            InputErrorKind::Invalid(
                "a shard writes its partial result only (--partial); `hjrl-verify combine` writes the report".into(),
            ),
        )),
        None => Ok(()),
    }
}

/// `--shard I/N --partial OUT`: measures the slice and writes its partial result (exit 0),
/// or reports the input error (exit 2).
fn run_shard(args: &Args, shard: &str, out: &std::path::Path) -> ExitCode {
    let start = Instant::now();
    let done = refuse_with_shard(args)
        .and_then(|()| {
            verify::shard::Shard::parse(shard)
                .map_err(|why| InputError::new("--shard", InputErrorKind::Invalid(why)))
        })
        .and_then(|s| Ok((s, options(args)?)))
        .and_then(|(s, opts)| Ok((s, verify::run_shard(&args.cert, &opts, s)?)))
        .and_then(|(s, p)| {
            output::write_partial(out, &p)?;
            Ok(s)
        });
    match done {
        Ok(s) => {
            if !args.quiet {
                println!(
                    "shard {}/{} of {}: measured in {:.2} s, partial result written to {} (no verdict: `hjrl-verify combine` judges all {})",
                    s.index,
                    s.count,
                    args.cert.display(),
                    start.elapsed().as_secs_f64(),
                    out.display(),
                    s.count
                );
            }
            ExitCode::from(0)
        }
        Err(e) => {
            eprintln!("hjrl-verify: {e}");
            ExitCode::from(2)
        }
    }
}

/// `hjrl-verify combine PARTIALS...`: the verdict of a sharded run.
pub fn combine(args: &CombineArgs) -> ExitCode {
    let start = Instant::now();
    let limits = Limits {
        max_bytes: args.max_bytes,
        ..Limits::default()
    };
    let threads = args.threads.and_then(|n| usize::try_from(n).ok());
    let result = verify::combine(&args.partials, args.cert.as_deref(), &limits, threads);
    let cert = args
        .cert
        .clone()
        .or_else(|| {
            result
                .as_ref()
                .ok()
                .map(|r| r.inputs.certificate.clone().into())
        })
        .unwrap_or_else(|| args.partials[0].clone());
    let to = Outputs {
        json: args.json.as_deref(),
        junit: args.junit.as_deref(),
        quiet: args.quiet,
        cert: &cert,
        limits: &limits,
    };
    conclude(result, None, &to, start)
}

/// The binary's entry: `hjrl-verify combine ...` or `hjrl-verify CERT ...`.
pub fn main_with(extras: &Extras) -> ExitCode {
    use clap::Parser;
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if argv.get(1).is_some_and(|a| a == "combine") {
        let rest = argv.iter().take(1).chain(argv.iter().skip(2));
        return combine(&CombineArgs::parse_from(rest));
    }
    run(&Args::parse_from(argv), extras)
}
