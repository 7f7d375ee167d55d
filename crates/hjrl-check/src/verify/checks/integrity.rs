//! `integrity`: the certificate is well formed and its files are the ones it names.
//!
//! Every failure here is an [`InputError`] (exit 2): the input cannot be checked. When
//! loading succeeds, the check is reported as passed with what was established.

use crate::format::box_hint::{self, BoxHint};
use crate::format::cert_v1::{Certificate, ValueKind, CERT_SCHEMA};
use crate::format::error::{InputError, InputErrorKind};
use crate::format::limits::Limits;
use crate::format::network::{self, NetworkModel};
use crate::format::npy::{self, Dtype};
use crate::format::problem_model::ProblemModel;
use crate::format::report_v1::{CheckReport, InputFile, Inputs};
use crate::format::sign_hint::{self, SignHint};
use crate::format::{self as fmt, canonical_problem_json, sha256_hex};
use crate::verify::interval_model::index_text;
use crate::verify::report;
use std::path::{Component, Path, PathBuf};

#[doc = include_str!("../../../../../proofs-notes/integrity.md")]
pub mod note {}

/// A certificate whose files have been read and verified.
#[derive(Debug)]
pub struct Loaded {
    pub cert: Certificate,
    pub problem: ProblemModel,
    /// The value grid, C order, every entry finite (exact f64; `<f4` widened exactly).
    pub values: Vec<f64>,
    pub dtype: Dtype,
    /// A network value (then `values` is empty).
    pub network: Option<NetworkModel>,
    /// The hint files, hashed and parsed (a malformed one is kept as its error: the claim it
    /// serves then fails with it, exit 1)
    pub hints: HintFiles,
    pub inputs: Inputs,
    pub check: CheckReport,
}

/// Reads and parses the certificate and validates its problem (no referenced file read).
pub fn read_certificate(
    cert_path: &Path,
    limits: &Limits,
) -> Result<(Certificate, ProblemModel, Inputs), InputError> {
    let bytes = fmt::read_file(cert_path, limits.max_bytes)?;
    let cert: Certificate = fmt::parse_json(&bytes).map_err(|e| e.in_file(cert_path))?;
    if cert.schema != CERT_SCHEMA {
        return Err(InputError::new(
            "schema",
            InputErrorKind::Schema {
                found: cert.schema.clone(),
                expected: CERT_SCHEMA,
            },
        )
        .in_file(cert_path));
    }
    let problem = ProblemModel::from_format(&cert.problem, limits)
        .map_err(|e| e.under("problem").in_file(cert_path))?;
    let inputs = Inputs {
        certificate: cert_path.display().to_string(),
        certificate_sha256: sha256_hex(&bytes),
        problem_sha256: sha256_hex(canonical_problem_json(&cert.problem).as_bytes()),
        files: Vec::new(),
    };
    Ok((cert, problem, inputs))
}

/// Resolves a referenced path: relative, no `..`, not absolute, and inside the
/// certificate's folder after symlinks are resolved. Returns (shown path, canonical path).
pub fn resolve(cert_path: &Path, rel: &str, field: &str) -> Result<(PathBuf, PathBuf), InputError> {
    let refuse = |why: String| {
        InputError::new(field, InputErrorKind::Path(format!("`{rel}`: {why}"))).in_file(cert_path)
    };
    let p = Path::new(rel);
    if rel.is_empty() {
        return Err(refuse("empty path".into()));
    }
    for c in p.components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return Err(refuse("a `..` component is not allowed".into())),
            Component::RootDir | Component::Prefix(_) => return Err(refuse(
                "an absolute path is not allowed; paths are relative to the certificate's folder"
                    .into(),
            )),
        }
    }
    let dir = match cert_path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let shown = dir.join(p);
    let io = |e: std::io::Error| {
        InputError::new(field, InputErrorKind::Io(e.to_string())).in_file(&shown)
    };
    let canon_dir = dir.canonicalize().map_err(io)?;
    let canon = shown.canonicalize().map_err(io)?;
    if !canon.starts_with(&canon_dir) {
        return Err(refuse(format!(
            "resolves to {}, outside the certificate's folder {}",
            canon.display(),
            canon_dir.display()
        )));
    }
    Ok((shown, canon))
}

/// Reads a referenced file (size limit first) and checks its sha256.
fn read_verified(
    cert_path: &Path,
    rel: &str,
    expected_sha: &str,
    field: &str,
    limits: &Limits,
) -> Result<(PathBuf, Vec<u8>, String), InputError> {
    let (shown, canon) = resolve(cert_path, rel, &format!("{field}.path"))?;
    let bytes = fmt::read_file(&canon, limits.max_bytes).map_err(|mut e| {
        e.file = Some(shown.clone());
        if e.field.is_empty() {
            e.field = format!("{field}.path");
        }
        e
    })?;
    let found = sha256_hex(&bytes);
    if found != expected_sha {
        return Err(InputError::new(
            format!("{field}.sha256"),
            InputErrorKind::Hash {
                expected: expected_sha.to_string(),
                found,
            },
        )
        .in_file(&shown));
    }
    Ok((shown, bytes, found))
}

/// Loads everything the checks need, verifying integrity on the way.
pub fn load(cert_path: &Path, limits: &Limits) -> Result<Loaded, InputError> {
    load_with(cert_path, limits, true)
}

/// [`load`] without reading the hint files (`Loaded::hints` empty): for a producer that is
/// about to write them (`hjrl prove`), whose old files may be missing or stale.
pub fn load_without_hints(cert_path: &Path, limits: &Limits) -> Result<Loaded, InputError> {
    load_with(cert_path, limits, false)
}

fn load_with(cert_path: &Path, limits: &Limits, hints: bool) -> Result<Loaded, InputError> {
    let (cert, problem, mut inputs) = read_certificate(cert_path, limits)?;

    // --- a network's description, before its file is read
    let spec = if cert.value.kind == ValueKind::Network {
        Some(network::validate_spec(&cert.value, problem.dim).map_err(|e| e.in_file(cert_path))?)
    } else {
        None
    };
    // --- the value grid
    let (shown, bytes, sha) = read_verified(
        cert_path,
        &cert.value.path,
        &cert.value.sha256,
        "value",
        limits,
    )?;
    if let Some(spec) = spec {
        let net = network::build(&cert.value, spec, &bytes, problem.dim)
            .map_err(|e| e.in_file(&shown))?;
        inputs.files.push(InputFile {
            role: "value".into(),
            path: cert.value.path.clone(),
            sha256: sha,
        });
        let widths: Vec<String> = net.widths().iter().map(usize::to_string).collect();
        let check = report::check(
            "integrity",
            true,
            None,
            None,
            format!(
                "schema {CERT_SCHEMA}; problem valid; value {}: sha256 matches, a safetensors network {} ({} parameters, every one finite; layer shapes chain); referenced paths stay inside the certificate's folder",
                cert.value.path,
                widths.join("-"),
                net.parameters()
            ),
        );
        let hints = if hints {
            load_hints(cert_path, &cert, limits, &mut inputs)?
        } else {
            HintFiles::default()
        };
        return Ok(Loaded {
            cert,
            problem,
            values: Vec::new(),
            dtype: Dtype::F64,
            network: Some(net),
            hints,
            inputs,
            check,
        });
    }
    for (field, present) in [
        ("value.input", cert.value.input.is_some()),
        ("value.layers", cert.value.layers.is_some()),
        ("value.output", cert.value.output.is_some()),
    ] {
        if present {
            return Err(
                InputError::invalid(field, "only a network value has this field")
                    .in_file(cert_path),
            );
        }
    }
    let max_elements = u64::try_from(problem.node_count).unwrap_or(u64::MAX);
    let arr = npy::parse(&bytes, max_elements)
        .map_err(|e| InputError::new("value", InputErrorKind::Npy(e)).in_file(&shown))?;
    let dtype = arr.dtype;
    if !matches!(dtype, Dtype::F64 | Dtype::F32) {
        return Err(InputError::invalid(
            "value",
            format!("dtype '{dtype}' is refused for a value grid: only '<f8' and '<f4'"),
        )
        .in_file(&shown));
    }
    let shape = problem.shape();
    if arr.shape != shape {
        return Err(InputError::invalid(
            "value",
            format!(
                "the array has shape {:?}, the problem grid has shape {:?}",
                arr.shape, shape
            ),
        )
        .in_file(&shown));
    }
    let values = arr.to_f64();
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        let idx = multi_index(bad, &shape);
        let what = if values[bad].is_nan() {
            "NaN"
        } else {
            "infinite"
        };
        return Err(InputError::invalid(
            "value",
            format!(
                "the value at node {} (flat index {bad}) is {what}: a value grid must be finite",
                index_text(&idx)
            ),
        )
        .in_file(&shown));
    }
    inputs.files.push(InputFile {
        role: "value".into(),
        path: cert.value.path.clone(),
        sha256: sha,
    });

    let hints = if hints {
        load_hints(cert_path, &cert, limits, &mut inputs)?
    } else {
        HintFiles::default()
    };
    let check = report::check(
        "integrity",
        true,
        None,
        None,
        format!(
            "schema {CERT_SCHEMA}; problem valid; value {}: sha256 matches, {dtype} C-order shape {}, {} finite values; referenced paths stay inside the certificate's folder",
            cert.value.path,
            index_text(&shape),
            values.len()
        ),
    );
    Ok(Loaded {
        cert,
        problem,
        values,
        dtype,
        network: None,
        hints,
        inputs,
        check,
    })
}

/// A hint file as loaded: parsed, or the reason it could not be (the claim it serves then
/// fails with that reason).
pub type Parsed<T> = Option<Result<T, String>>;

/// The hint files a check reads.
#[derive(Clone, Debug, Default)]
pub struct HintFiles {
    /// `hints.sign` (format/sign_hint.rs)
    pub sign: Parsed<SignHint>,
    /// `hints.residual`, `hints.lipschitz`, `hints.hjb_residual` (format/box_hint.rs)
    pub residual: Parsed<BoxHint>,
    pub lipschitz: Parsed<BoxHint>,
    pub hjb_residual: Parsed<BoxHint>,
}

/// The hint files: each hashed so that the report binds it (a hash mismatch is exit 2, as for
/// the value); `hints.policy` is never read further, the others are parsed.
fn load_hints(
    cert_path: &Path,
    cert: &Certificate,
    limits: &Limits,
    inputs: &mut Inputs,
) -> Result<HintFiles, InputError> {
    let mut out = HintFiles::default();
    let Some(hints) = cert.hints.as_ref() else {
        return Ok(out);
    };
    let files = [
        ("hints.policy", &hints.policy),
        ("hints.sign", &hints.sign),
        ("hints.residual", &hints.residual),
        ("hints.lipschitz", &hints.lipschitz),
        ("hints.hjb_residual", &hints.hjb_residual),
    ];
    for (role, file) in files {
        let Some(file) = file else { continue };
        let (_, bytes, sha) = read_verified(cert_path, &file.path, &file.sha256, role, limits)?;
        inputs.files.push(InputFile {
            role: role.into(),
            path: file.path.clone(),
            sha256: sha,
        });
        match role {
            "hints.sign" => out.sign = Some(sign_hint::parse(&bytes)),
            "hints.residual" => out.residual = Some(box_hint::parse(&bytes)),
            "hints.lipschitz" => out.lipschitz = Some(box_hint::parse(&bytes)),
            "hints.hjb_residual" => out.hjb_residual = Some(box_hint::parse(&bytes)),
            _ => {}
        }
    }
    Ok(out)
}

fn multi_index(flat: usize, shape: &[usize]) -> Vec<usize> {
    let mut out = vec![0; shape.len()];
    let mut rest = flat;
    for k in (0..shape.len()).rev() {
        let n = shape[k].max(1);
        out[k] = rest % n;
        rest /= n;
    }
    out
}
