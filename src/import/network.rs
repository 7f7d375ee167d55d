//! UNTRUSTED: `hjrl import onnx`: a SIREN-like MLP from an ONNX file becomes a network
//! certificate (`NAME.safetensors` with the weights as stored, and `NAME.cert.json`); then
//! `hjrl prove` writes its box hints. The checker reads only the safetensors file, bound by
//! its sha256.

use super::onnx::{exact_decimal, read_net, OnnxNet};
use super::{parse_claims, ImportError};
use crate::format::cert_v1::Claims;
use crate::format::cert_v1::{
    Activation, Certificate, InputMap, Layer, OutputMap, ValueKind, ValueRef, CERT_SCHEMA,
};
use crate::format::decimal::Dec;
use crate::format::error::{InputError, InputErrorKind};
use crate::format::limits::Limits;
use crate::format::network;
use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::read_problem;
use crate::solve::write_cert::{stem, write_atomic};
use std::path::{Path, PathBuf};

/// What `hjrl import onnx` is asked to do.
#[derive(Clone, Debug)]
pub struct OnnxImport {
    pub problem: PathBuf,
    pub model: PathBuf,
    pub out: PathBuf,
    /// `NAME=VALUE` claims of `hjrl/cert/v1`.
    pub claims: Vec<String>,
    /// `hjrl prove` runs next (the placeholder residual of a claim-less import needs it).
    pub prove: bool,
    /// The input map z = scale x + offset (default: the identity).
    pub input_scale: Option<Vec<String>>,
    pub input_offset: Option<Vec<String>>,
    pub limits: Limits,
}

/// What was written.
#[derive(Clone, Debug)]
pub struct ImportedNet {
    pub certificate: PathBuf,
    pub weights: PathBuf,
    pub widths: Vec<usize>,
    /// No residual was claimed: `hjrl prove --tighten` should set it to the proved bound.
    pub tighten: bool,
}

/// The claims: none given, the modulus and a placeholder residual that `hjrl prove
/// --tighten` replaces, with every other bound, by what the checker proves (`true`); given,
/// they are kept as they are and must include `bellman_residual` (a network certificate's
/// central claim). Without proving (`--no-prove`) a residual must be given.
fn network_claims(job: &OnnxImport, model: &ProblemModel) -> Result<(Claims, bool), InputError> {
    let mut claims = parse_claims(&job.claims)?;
    claims
        .contraction_modulus
        .get_or_insert_with(|| super::modulus_above_gamma(model));
    if claims.bellman_residual.is_some() {
        return Ok((claims, false));
    }
    if !job.claims.is_empty() || !job.prove {
        return Err(InputError::invalid(
            "--claim",
            "give `--claim bellman_residual=R` too (only with no claim at all and without --no-prove does `hjrl prove --tighten` set every bound to what it proves)",
        ));
    }
    claims.bellman_residual = Some(Dec::literal("1e9"));
    Ok((claims, true))
}

/// Reads the problem and the model, writes the weights and the certificate.
pub fn import_onnx(job: &OnnxImport) -> Result<ImportedNet, ImportError> {
    let net = read_model(&job.model, job.limits.max_bytes)?;
    write_network(job, &net)
}

/// Writes the certificate of `net` (read from `job.model`, which names it in errors and in
/// the provenance) as [`import_onnx`] does: the Python package's `export_siren` comes here
/// with a live PyTorch module's weights.
pub fn write_network(job: &OnnxImport, net: &OnnxNet) -> Result<ImportedNet, ImportError> {
    let lim = &job.limits;
    let problem = read_problem(&job.problem, lim.max_bytes)?;
    let model = ProblemModel::from_format(&problem, lim).map_err(|e| e.in_file(&job.problem))?;
    crate::verify::network_supported(&model).map_err(|e| e.in_file(&job.problem))?;
    if net.layers.is_empty() {
        return Err(InputError::invalid("layers", "no layer")
            .in_file(&job.model)
            .into());
    }
    let in_file = |e: InputError| e.in_file(&job.model);
    if net.layers[0].cols != model.dim {
        return Err(in_file(InputError::invalid(
            "graph.input",
            format!(
                "{} inputs, the problem's state has {}",
                net.layers[0].cols, model.dim
            ),
        ))
        .into());
    }
    let input = input_map(job, model.dim)?;
    let layers = layers(net).map_err(in_file)?;
    let output = OutputMap {
        scale: dec(net.output_scale, "output scale").map_err(in_file)?,
        offset: dec(net.output_offset, "output offset").map_err(in_file)?,
    };
    if matches!(model.horizon, HorizonModel::Finite { .. }) {
        return Err(InputError::invalid(
            "horizon",
            "a network value needs an infinite horizon (the checker has no finite-horizon network checks)",
        )
        .in_file(&job.problem)
        .into());
    }
    let (claims, tighten) = network_claims(job, &model)?;
    let bytes = weights_bytes(net).map_err(|e| ImportError::Write {
        path: job.out.clone(),
        source: std::io::Error::other(e),
    })?;
    let weights_name = format!("{}.safetensors", stem(&job.out));
    let value = ValueRef {
        kind: ValueKind::Network,
        path: weights_name.clone(),
        sha256: crate::format::sha256_hex(&bytes),
        input: Some(input),
        layers: Some(layers),
        output: Some(output),
    };
    // what the checker will refuse (widths, frequencies, maps, tensors) is refused now,
    // before anything is written
    let spec = network::validate_spec(&value, model.dim).map_err(in_file)?;
    network::build(&value, spec, &bytes, model.dim).map_err(in_file)?;
    let cert = Certificate {
        schema: CERT_SCHEMA.to_string(),
        problem,
        value,
        hints: None,
        claims,
        solver: Some(serde_json::json!({
            "producer": format!("hjrl {} import onnx", env!("CARGO_PKG_VERSION")),
            "source": job.model.display().to_string(),
        })),
    };
    let text = serde_json::to_string_pretty(&cert).map_err(|e| ImportError::Write {
        path: job.out.clone(),
        source: std::io::Error::other(e),
    })? + "\n";
    let dir = super::out_dir(&job.out)?;
    let weights = dir.join(&weights_name);
    write_atomic(&weights, &bytes).map_err(super::write_err(&weights))?;
    write_atomic(&job.out, text.as_bytes()).map_err(super::write_err(&job.out))?;
    let mut widths = vec![net.layers[0].cols];
    widths.extend(net.layers.iter().map(|l| l.rows));
    Ok(ImportedNet {
        certificate: job.out.clone(),
        weights,
        widths,
        tighten,
    })
}

/// The model file, refused above `max_bytes` before it is read.
fn read_model(path: &Path, max_bytes: u64) -> Result<OnnxNet, InputError> {
    let len = std::fs::metadata(path)
        .map_err(|e| InputError::new("", InputErrorKind::Io(e.to_string())).in_file(path))?
        .len();
    if len > max_bytes {
        return Err(InputError::new(
            "",
            InputErrorKind::Limit(format!("{len} bytes, above --max-bytes {max_bytes}")),
        )
        .in_file(path));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| InputError::new("", InputErrorKind::Io(e.to_string())).in_file(path))?;
    read_model_bytes(&bytes).map_err(|e| e.in_file(path))
}

/// The network of an ONNX model's bytes (see [`read_net`]).
pub fn read_model_bytes(bytes: &[u8]) -> Result<OnnxNet, InputError> {
    let model = <candle_onnx::onnx::ModelProto as prost::Message>::decode(bytes)
        .map_err(|e| InputError::invalid("", format!("not a readable ONNX model: {e}")))?;
    let graph = model
        .graph
        .as_ref()
        .ok_or_else(|| InputError::invalid("graph", "the model has no graph"))?;
    read_net(graph)
}

/// The exact decimal of a model constant, or an input error naming `what` when it has none
/// within the format's limits (128 characters, exponents to 400).
fn dec(x: f64, what: &str) -> Result<Dec, InputError> {
    Dec::parse(&exact_decimal(x)).map_err(|e| {
        InputError::invalid(what, format!("the constant {x:e} has no exact decimal within the certificate format's limits: {e}"))
    })
}

fn input_map(job: &OnnxImport, dim: usize) -> Result<InputMap, InputError> {
    let list = |given: &Option<Vec<String>>, flag: &str, default: &str| {
        let v = given
            .clone()
            .unwrap_or_else(|| vec![default.to_string(); dim]);
        if v.len() != dim {
            return Err(InputError::invalid(
                flag,
                format!("{} entries for a {dim}-D state", v.len()),
            ));
        }
        v.iter()
            .map(|s| Dec::parse(s).map_err(|e| InputError::invalid(flag, e.to_string())))
            .collect::<Result<Vec<_>, _>>()
    };
    Ok(InputMap {
        scale: list(&job.input_scale, "--input-scale", "1")?,
        offset: list(&job.input_offset, "--input-offset", "0")?,
    })
}

fn layers(net: &OnnxNet) -> Result<Vec<Layer>, InputError> {
    net.layers
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let frequency = match l.sine {
                true => Some(dec(
                    l.frequency.unwrap_or(1.0),
                    &format!("layer {k} frequency"),
                )?),
                false => None,
            };
            Ok(Layer {
                weight: format!("layers.{k}.weight"),
                bias: l.bias.as_ref().map(|_| format!("layers.{k}.bias")),
                activation: if l.sine {
                    Activation::Sine
                } else {
                    Activation::Identity
                },
                frequency,
            })
        })
        .collect()
}

/// The weights as stored in the model (float32 or float64), `layers.k.weight` [out, in] and
/// `layers.k.bias` [out].
fn weights_bytes(net: &OnnxNet) -> Result<Vec<u8>, String> {
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>, safetensors::Dtype)> = Vec::new();
    let encode = |v: &[f64], f32: bool| -> Vec<u8> {
        if f32 {
            v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect()
        } else {
            v.iter().flat_map(|&x| x.to_le_bytes()).collect()
        }
    };
    for (k, l) in net.layers.iter().enumerate() {
        let dtype = if l.f32 {
            safetensors::Dtype::F32
        } else {
            safetensors::Dtype::F64
        };
        owned.push((
            format!("layers.{k}.weight"),
            vec![l.rows, l.cols],
            encode(&l.weight, l.f32),
            dtype,
        ));
        if let Some(b) = &l.bias {
            owned.push((
                format!("layers.{k}.bias"),
                vec![l.rows],
                encode(b, l.f32),
                dtype,
            ));
        }
    }
    let views = owned
        .iter()
        .map(|(n, s, b, d)| {
            safetensors::tensor::TensorView::new(*d, s.clone(), b)
                .map(|v| (n.clone(), v))
                .map_err(|e| format!("tensor {n}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    safetensors::serialize(views, None).map_err(|e| format!("safetensors: {e}"))
}
