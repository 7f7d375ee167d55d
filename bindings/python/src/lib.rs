//! UNTRUSTED glue: the `hjrl` Python package's native module. `verify_json` runs the trusted
//! checker's own command-line entry (`hjrl_check::cli::run`) in process and hands back the
//! `hjrl/report/v1` JSON it wrote; `prove` and `write_network` call the producer library.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;

/// A fresh path for the report in the system's temp folder.
fn report_path() -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    std::env::temp_dir().join(format!(
        "hjrl-report-{}-{nanos}-{}.json",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

/// `hjrl-verify CERT --quiet --json TMP ARGS...` in process: the report's JSON text. Bad
/// arguments raise `ValueError` (clap's message); an unreadable certificate is a report whose
/// verdict is `error`.
#[pyfunction]
fn verify_json(cert: String, args: Vec<String>) -> PyResult<String> {
    use clap::Parser;
    let report = report_path();
    let mut argv = vec![
        "hjrl-verify".to_string(),
        cert,
        "--quiet".into(),
        "--json".into(),
    ];
    argv.push(report.display().to_string());
    argv.extend(args);
    let parsed = hjrl_check::cli::Args::try_parse_from(&argv)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let _ = hjrl_check::cli::run(&parsed, &hjrl_check::cli::Extras::default());
    let text = std::fs::read_to_string(&report)
        .map_err(|e| PyValueError::new_err(format!("no report was written: {e}")));
    let _ = std::fs::remove_file(&report);
    text
}

/// `hjrl prove CERT [--tighten] [--sign-depth N]`: the hint files written.
#[pyfunction]
#[pyo3(signature = (cert, tighten=false, sign_depth=None))]
fn prove(cert: String, tighten: bool, sign_depth: Option<u32>) -> PyResult<Vec<String>> {
    let opts = hjrl::prove::ProveOptions {
        tighten,
        sign_depth,
        ..Default::default()
    };
    let limits = hjrl::format::limits::Limits::default();
    let proved = hjrl::prove::prove(std::path::Path::new(&cert), &opts, &limits)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut files: Vec<String> = proved
        .sign
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    files.extend(proved.boxes.iter().map(|b| b.path.display().to_string()));
    Ok(files)
}

/// One layer from Python: (rows, cols, weight row-major, bias, stored as float32, sine).
type PyLayer = (usize, usize, Vec<f64>, Option<Vec<f64>>, bool, bool);

/// Writes DIR/NAME.safetensors and the certificate of a SIREN given layer by layer (the
/// `hjrl import onnx` path, `hjrl::import::network::write_network`), then proves it unless
/// `prove` is false. Returns the certificate's path.
#[pyfunction]
#[pyo3(signature = (problem, out, layers, w0, claims, input_scale=None, input_offset=None, prove=true))]
#[allow(clippy::too_many_arguments)]
fn write_network(
    problem: String,
    out: String,
    layers: Vec<PyLayer>,
    w0: f64,
    claims: Vec<String>,
    input_scale: Option<Vec<String>>,
    input_offset: Option<Vec<String>>,
    prove: bool,
) -> PyResult<String> {
    use hjrl::import::onnx::{OnnxLayer, OnnxNet};
    let net = OnnxNet {
        layers: layers
            .into_iter()
            .map(|(rows, cols, weight, bias, f32, sine)| OnnxLayer {
                rows,
                cols,
                weight,
                bias,
                f32,
                frequency: sine.then_some(w0),
                sine,
            })
            .collect(),
        output_scale: 1.0,
        output_offset: 0.0,
    };
    let job = hjrl::import::network::OnnxImport {
        problem: problem.into(),
        model: PathBuf::from("<PyTorch module>"),
        out: out.into(),
        claims,
        prove,
        input_scale,
        input_offset,
        limits: hjrl::format::limits::Limits::default(),
    };
    let done = hjrl::import::network::write_network(&job, &net)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let cert = done.certificate.display().to_string();
    if prove {
        self::prove(cert.clone(), done.tighten, None)?;
    }
    Ok(cert)
}

#[pymodule]
fn _hjrl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(verify_json, m)?)?;
    m.add_function(wrap_pyfunction!(prove, m)?)?;
    m.add_function(wrap_pyfunction!(write_network, m)?)?;
    Ok(())
}
