//! UNTRUSTED: `hjrl import grid`: a value grid computed by another tool (numpy,
//! hj_reachability, OptimizedDP, helperOC/ToolboxLS) becomes a `hjrl/cert/v1` grid
//! certificate with the claims the user asks for, then `hjrl prove` writes its hints.
//!
//! Nothing here is trusted: the certificate binds the converted `.npy` by its sha256, and
//! `hjrl-verify` checks the claims against that file alone. A conversion error can only make
//! the certificate describe a different grid than the user meant (so the axis conventions
//! are spelled out in proofs-notes/foreign_values.md and checked by tests against files the
//! tools' own writers produce).

pub mod array;
pub mod layout;
pub mod network;
pub mod onnx;

use crate::format::cert_v1::{Certificate, Claims, ValueKind, ValueRef, CERT_SCHEMA};
use crate::format::decimal::Dec;
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::format::problem_model::ProblemModel;
use crate::format::{npy, read_problem, sha256_hex};
use crate::solve::write_cert::{dec_above, stem, write_atomic};
use layout::TimeSlice;
use std::path::{Path, PathBuf};

/// What `hjrl import grid` is asked to do.
#[derive(Clone, Debug)]
pub struct GridImport {
    pub problem: PathBuf,
    /// `PATH` or `PATH.mat:VAR`.
    pub values: String,
    pub out: PathBuf,
    /// `sign`, or `NAME=VALUE` for a claim of `hjrl/cert/v1`.
    pub claims: Vec<String>,
    pub time: TimeSlice,
    pub limits: Limits,
}

/// What was written.
#[derive(Clone, Debug)]
pub struct Imported {
    pub certificate: PathBuf,
    pub value: PathBuf,
    pub shape: Vec<usize>,
    pub dtype: &'static str,
    pub claims: Claims,
    /// the slice taken from a time axis
    pub time: Option<(layout::TimeAxis, usize)>,
}

/// Why an import stopped.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{0}")]
    Input(#[from] InputError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Reads the problem and the foreign array, fits it to the grid and writes the `.npy` and the
/// certificate (atomically, the certificate last). Proving is the caller's next step.
pub fn import_grid(job: &GridImport) -> Result<Imported, ImportError> {
    let lim = &job.limits;
    let problem = read_problem(&job.problem, lim.max_bytes)?;
    let model = ProblemModel::from_format(&problem, lim).map_err(|e| e.in_file(&job.problem))?;
    if job.claims.is_empty() {
        return Err(InputError::invalid(
            "--claim",
            "say what the certificate claims: `--claim sign` (the BRT is sound cell by cell), `--claim bellman_residual=R`, ...",
        )
        .into());
    }
    let claims = parse_claims(&job.claims)?;
    let (path, var) = array::split_var(&job.values);
    let source = Path::new(path);
    // the grid in f64 with up to 16 time slices
    let max_inflated = lim.max_nodes.saturating_mul(8 * 16).saturating_add(1 << 20);
    let foreign = array::read(source, var, lim.max_bytes, max_inflated)?;
    let dtype = foreign.dtype;
    let source_shape = foreign.shape.clone();
    let shape: Vec<usize> = model.axes.iter().map(|a| a.nodes).collect();
    let fitted = layout::fit(foreign, &shape, job.time).map_err(|e| e.in_file(source))?;

    let claims = with_required_claims(claims, &model, &fitted.values)
        .map_err(|e| e.in_file(&job.problem))?;

    let value_name = format!("{}.npy", stem(&job.out));
    let target = job.out.with_file_name(&value_name);
    if let (Ok(a), Ok(b)) = (source.canonicalize(), target.canonicalize()) {
        if a == b {
            return Err(InputError::invalid(
                "-o",
                format!(
                    "{} would overwrite the source file: choose another name",
                    target.display()
                ),
            )
            .into());
        }
    }
    let dir = out_dir(&job.out)?;
    let bytes = if dtype == "float32" {
        // exact: the entries were f32 and were widened exactly
        let v: Vec<f32> = fitted.values.iter().map(|&x| x as f32).collect();
        npy::encode_f32(&shape, &v)
    } else {
        npy::encode_f64(&shape, &fitted.values)
    };
    let value_path = dir.join(&value_name);
    write_atomic(&value_path, &bytes).map_err(write_err(&value_path))?;
    let provenance = serde_json::json!({
        "producer": format!("hjrl {} import grid", env!("CARGO_PKG_VERSION")),
        "source": path,
        "variable": var,
        "source_shape": source_shape,
        "source_dtype": dtype,
        "time_slice": fitted.time.map(|(axis, i)| serde_json::json!({
            "axis": format!("{axis:?}").to_lowercase(), "index": i })),
    });
    let cert = Certificate {
        schema: CERT_SCHEMA.to_string(),
        problem,
        value: ValueRef {
            kind: ValueKind::Grid,
            path: value_name,
            sha256: sha256_hex(&bytes),
            input: None,
            layers: None,
            output: None,
        },
        hints: None,
        claims: claims.clone(),
        solver: Some(provenance),
    };
    let mut text = serde_json::to_string_pretty(&cert).map_err(|e| ImportError::Write {
        path: job.out.clone(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    write_atomic(&job.out, text.as_bytes()).map_err(write_err(&job.out))?;
    Ok(Imported {
        certificate: job.out.clone(),
        value: value_path,
        shape,
        dtype,
        claims,
        time: fitted.time,
    })
}

/// The folder of `out`, created.
pub(crate) fn out_dir(out: &Path) -> Result<PathBuf, ImportError> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(write_err(&dir))?;
    Ok(dir)
}

/// A write error about `path`.
pub(crate) fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError {
    let path = path.to_path_buf();
    move |source| ImportError::Write { path, source }
}

/// Every grid certificate claims a `contraction_modulus` and a `bellman_residual` (the
/// checker refuses one without them): when the user asked for neither, the modulus is the
/// problem's gamma rounded up and the residual the measured f64 distance to hjrl's scheme
/// ([`crate::solve::distance_to_scheme`]) with a margin for rounding, so that the rows report
/// the gap between the schemes rather than fail on a missing claim.
fn with_required_claims(
    mut c: Claims,
    model: &ProblemModel,
    values: &[f64],
) -> Result<Claims, InputError> {
    c.contraction_modulus
        .get_or_insert_with(|| modulus_above_gamma(model));
    if c.bellman_residual.is_none() {
        let d = crate::solve::distance_to_scheme(model, values)
            .map_err(|e| InputError::invalid("grid.axes", e.to_string()))?;
        let steps = match model.horizon {
            crate::format::problem_model::HorizonModel::Finite { steps, .. } => steps as f64,
            crate::format::problem_model::HorizonModel::Infinite => 1.0,
        };
        let vmax = values.iter().fold(1.0f64, |a, v| a.max(v.abs())) + d;
        // the f64 recursion and the f64 distance are within this of the exact ones
        let margin = 1e-12 + steps * 16.0 * f64::EPSILON * vmax + d * 1e-9;
        c.bellman_residual = Some(dec_above(d + margin));
    }
    Ok(c)
}

/// `--claim sign` (the BRT soundness claim: `zero_tolerance` 0 and `max_sign_mismatches` 0,
/// unless given too) and `--claim NAME=VALUE`.
pub fn parse_claims(args: &[String]) -> Result<Claims, InputError> {
    let mut c = Claims::default();
    let mut sign = false;
    for arg in args {
        let bad = |msg: String| InputError::invalid("--claim", format!("`{arg}`: {msg}"));
        if arg == "sign" {
            sign = true;
            continue;
        }
        let (name, value) = arg
            .split_once('=')
            .ok_or_else(|| bad("expected `sign` or NAME=VALUE".into()))?;
        let dec = || Dec::parse(value).map_err(|e| bad(e.to_string()));
        let count = || value.parse::<u64>().map_err(|e| bad(e.to_string()));
        match name {
            "bellman_residual" => c.bellman_residual = Some(dec()?),
            "contraction_modulus" => c.contraction_modulus = Some(dec()?),
            "lipschitz" => c.lipschitz = Some(dec()?),
            "hjb_residual" => c.hjb_residual = Some(dec()?),
            "zero_tolerance" => c.zero_tolerance = Some(dec()?),
            "max_sign_mismatches" => c.max_sign_mismatches = Some(count()?),
            "min_sign_inside_cells" => c.min_sign_inside_cells = Some(dec()?),
            "min_sign_outside_cells" => c.min_sign_outside_cells = Some(dec()?),
            _ => {
                return Err(bad(
                    "unknown claim (bellman_residual, contraction_modulus, lipschitz, hjb_residual, zero_tolerance, max_sign_mismatches, min_sign_inside_cells, min_sign_outside_cells)".into(),
                ))
            }
        }
    }
    if sign {
        c.zero_tolerance.get_or_insert_with(|| Dec::literal("0"));
        c.max_sign_mismatches.get_or_insert(0);
    }
    Ok(c)
}

/// A decimal just above gamma = e^{-lambda dt} (1 when lambda = 0).
pub(crate) fn modulus_above_gamma(model: &ProblemModel) -> Dec {
    use num_traits::{ToPrimitive, Zero};
    if model.lambda.is_zero() {
        return Dec::literal("1");
    }
    let x = (&model.lambda * &model.dt).to_f64().unwrap_or(0.0);
    // exp is within an ulp or two; two steps up are above the true gamma
    dec_above((-x).exp().next_up().next_up())
}
