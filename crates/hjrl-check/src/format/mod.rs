//! Wire formats: the problem, the certificate, the report and `.npy` files.
//!
//! TRUSTED: the checker parses through this module. It holds data and parsing only; the one
//! computation here is the exact (rational) validation in [`model`]. Every struct mirrors its
//! JSON with `deny_unknown_fields`; every real parameter is a [`decimal::Dec`].

pub mod box_hint;
pub mod cert_v1;
pub mod decimal;
pub mod error;
pub mod limits;
pub mod network;
pub mod npy;
pub mod problem_model;
pub mod problem_v1;
pub mod report_v1;
pub mod sign_hint;

use error::{InputError, InputErrorKind};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads a whole file, refusing one larger than `max_bytes` before reading it.
pub fn read_file(path: &Path, max_bytes: u64) -> Result<Vec<u8>, InputError> {
    let io =
        |e: std::io::Error| InputError::new("", InputErrorKind::Io(e.to_string())).in_file(path);
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(
            InputError::new("", InputErrorKind::Io("not a regular file".into())).in_file(path),
        );
    }
    if meta.len() > max_bytes {
        return Err(InputError::new(
            "",
            InputErrorKind::Limit(format!(
                "file is {} bytes, over the limit of {max_bytes} (--max-bytes)",
                meta.len()
            )),
        )
        .in_file(path));
    }
    std::fs::read(path).map_err(io)
}

/// Parses JSON into `T`, naming the field of the first error (`grid.axes[0].lo`).
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, InputError> {
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." { String::new() } else { path };
        InputError::new(field, InputErrorKind::Json(e.into_inner().to_string()))
    })
}

/// Reads and parses a problem file (syntax only; see [`problem_model::ProblemModel::from_format`]).
pub fn read_problem(path: &Path, max_bytes: u64) -> Result<problem_v1::Problem, InputError> {
    let bytes = read_file(path, max_bytes)?;
    let p: problem_v1::Problem = parse_json(&bytes).map_err(|e| e.in_file(path))?;
    Ok(p)
}

/// The little-endian u32 at byte `at` (`None` past the end): the hint layouts' reader.
pub(crate) fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// The little-endian u64 at byte `at` (`None` past the end).
pub(crate) fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

/// `n` rounded up to a multiple of `align` (`None` on overflow).
pub(crate) fn padded_to(n: usize, align: usize) -> Option<usize> {
    n.checked_add(align - 1).map(|t| t / align * align)
}

/// Lower-case hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The canonical JSON text of the mathematical problem: the document without `name`,
/// `description` and `solver` (which do not change what is computed), keys in struct order.
pub fn canonical_problem_json(p: &problem_v1::Problem) -> String {
    let mut c = p.clone();
    c.name = None;
    c.description = None;
    c.solver = None;
    serde_json::to_string(&c).unwrap_or_default()
}
