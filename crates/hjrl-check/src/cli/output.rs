//! The files `hjrl-verify` writes besides its table: the JSON report, JUnit XML and the cell
//! maps, each atomically (a temporary file in the same folder, then a rename), each failure an
//! input error that names the flag and the file.

use crate::format::error::{InputError, InputErrorKind};
use crate::format::report_v1;
use crate::verify;
use std::io::Write;
use std::path::Path;

/// Writes `text` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

pub fn write_json(path: &Path, r: &report_v1::Report) -> Result<(), InputError> {
    let fail = |msg: String| {
        InputError::new(
            "--json",
            InputErrorKind::Invalid(format!("cannot write the report: {msg}")),
        )
        .in_file(path)
    };
    let text = serde_json::to_string_pretty(r).map_err(|e| fail(e.to_string()))? + "\n";
    write_atomic(path, text.as_bytes()).map_err(|e| fail(e.to_string()))
}

/// `--partial`: a shard's partial result, written atomically.
pub fn write_partial(path: &Path, p: &verify::partial::Partial) -> Result<(), InputError> {
    let fail = |msg: String| {
        InputError::new(
            "--partial",
            InputErrorKind::Invalid(format!("cannot write the partial result: {msg}")),
        )
        .in_file(path)
    };
    let text = serde_json::to_string(p).map_err(|e| fail(e.to_string()))? + "\n";
    write_atomic(path, text.as_bytes()).map_err(|e| fail(e.to_string()))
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
pub fn write_junit(path: &Path, cert: &Path, r: &report_v1::Report) -> Result<(), InputError> {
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
    write_atomic(path, text.as_bytes()).map_err(|e| {
        InputError::new(
            "--junit",
            InputErrorKind::Invalid(format!("cannot write the report: {e}")),
        )
        .in_file(path)
    })
}

/// `--cells-out`: the cell classes as an int8 `.npy` (atomically).
pub fn write_cells(path: &Path, r: &verify::Report) -> Result<(), InputError> {
    let fail =
        |msg: String| InputError::new("--cells-out", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, classes)) = &r.cells else {
        return Err(fail(
            "no cells were classified (the certificate makes no sign claim, or its hints.sign is missing or malformed: see the sign row)".into(),
        ));
    };
    let payload: Vec<u8> = classes.iter().map(|&c| c.to_le_bytes()[0]).collect();
    let bytes = crate::format::npy::encode(crate::format::npy::Dtype::I8, shape, &payload);
    write_atomic(path, &bytes).map_err(|e| fail(e.to_string()))
}

/// `--hjb-cells-out`: the proved per-cell bounds of `hjb_residual` as a float64 `.npy`
/// (atomically).
pub fn write_hjb_cells(path: &Path, r: &verify::Report) -> Result<(), InputError> {
    let fail = |msg: String| {
        InputError::new("--hjb-cells-out", InputErrorKind::Invalid(msg)).in_file(path)
    };
    let Some((shape, bounds)) = &r.hjb_cells else {
        return Err(fail("no hjb_residual was computed (a network value with the travel cost and an infinite horizon is needed)".into()));
    };
    write_atomic(path, &crate::format::npy::encode_f64(shape, bounds))
        .map_err(|e| fail(e.to_string()))
}
