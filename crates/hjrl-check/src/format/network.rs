//! Network values: the safetensors weights file and the certificate's layer description,
//! validated together into a [`NetworkModel`].
//!
//! TRUSTED. The file is parsed by the `safetensors` crate (header length, JSON header, every
//! tensor's offsets inside the file and covering it exactly); this module then checks what
//! the certificate says against it: every named tensor exists, is float32 or float64, has the
//! `nn.Linear` shape ([out, in] weight, [out] bias), the layers chain from the state dimension
//! to one output, every value is finite, the activation parameters are valid.

use super::cert_v1::{Activation, ValueRef};
use super::decimal::Dec;
use super::error::{InputError, InputErrorKind};
use num_rational::BigRational;
use num_traits::Signed;

/// Most layers accepted.
pub const MAX_LAYERS: usize = 64;
/// Most units in one layer.
pub const MAX_WIDTH: usize = 65_536;

/// One validated layer: y = act(frequency (W z + b)), W row-major [out][in].
#[derive(Clone, Debug, PartialEq)]
pub struct LayerModel {
    pub rows: usize,
    pub cols: usize,
    /// W, row-major (out x in), exact values of the stored floats.
    pub weight: Vec<f64>,
    /// b (zeros when the layer has none).
    pub bias: Vec<f64>,
    pub activation: Activation,
    /// w0 for `sine` (1 for `identity`).
    pub frequency: BigRational,
    /// Where the tensors were stored as float32 (for reports).
    pub f32_stored: bool,
}

/// A validated network value.
#[derive(Clone, Debug, PartialEq)]
pub struct NetworkModel {
    pub input_scale: Vec<BigRational>,
    pub input_offset: Vec<BigRational>,
    pub layers: Vec<LayerModel>,
    pub output_scale: BigRational,
    pub output_offset: BigRational,
}

impl NetworkModel {
    /// Number of parameters (weights and biases).
    pub fn parameters(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.weight.len() + l.bias.len())
            .sum()
    }

    /// The widths from input to output, e.g. [2, 256, 256, 1].
    pub fn widths(&self) -> Vec<usize> {
        let mut w = vec![self.layers.first().map_or(0, |l| l.cols)];
        w.extend(self.layers.iter().map(|l| l.rows));
        w
    }
}

fn invalid(field: impl Into<String>, msg: impl Into<String>) -> InputError {
    InputError::new(field, InputErrorKind::Invalid(msg.into()))
}

/// A tensor of the file, decoded to f64 (exact for float32 and float64).
struct Tensor {
    shape: Vec<usize>,
    data: Vec<f64>,
    f32: bool,
}

fn tensor(
    st: &safetensors::SafeTensors<'_>,
    name: &str,
    field: &str,
) -> Result<Tensor, InputError> {
    let view = st.tensor(name).map_err(|_| {
        invalid(
            field,
            format!("tensor `{name}` is not in the safetensors file"),
        )
    })?;
    let shape = view.shape().to_vec();
    let bytes = view.data();
    let (data, f32) = match view.dtype() {
        safetensors::Dtype::F64 => (
            bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect::<Vec<f64>>(),
            false,
        ),
        safetensors::Dtype::F32 => (
            bytes
                .chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                .collect::<Vec<f64>>(),
            true,
        ),
        other => {
            return Err(invalid(
                field,
                format!("tensor `{name}` has dtype {other:?}; only F32 and F64 are accepted"),
            ))
        }
    };
    let count: usize = shape.iter().product();
    if data.len() != count {
        return Err(invalid(
            field,
            format!("tensor `{name}`: {} values for shape {shape:?}", data.len()),
        ));
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(invalid(
            field,
            format!("tensor `{name}` has a non-finite value at flat index {i}"),
        ));
    }
    Ok(Tensor { shape, data, f32 })
}

fn rational_vec(v: &[Dec], len: usize, field: &str) -> Result<Vec<BigRational>, InputError> {
    if v.len() != len {
        return Err(invalid(
            field,
            format!("has {} entries, the state has dimension {len}", v.len()),
        ));
    }
    Ok(v.iter().map(Dec::to_rational).collect())
}

/// The certificate's own description, checked before any file is read.
pub struct Spec {
    input_scale: Vec<BigRational>,
    input_offset: Vec<BigRational>,
    frequencies: Vec<BigRational>,
}

/// Validates the network description of the certificate for a state of dimension `dim`
/// (maps, layer count, activations and frequencies). Errors name the certificate field.
pub fn validate_spec(value: &ValueRef, dim: usize) -> Result<Spec, InputError> {
    let (Some(input), Some(layers), Some(_)) = (&value.input, &value.layers, &value.output) else {
        return Err(invalid(
            "value",
            "a network value needs `input`, `layers` and `output`",
        ));
    };
    if layers.is_empty() || layers.len() > MAX_LAYERS {
        return Err(invalid(
            "value.layers",
            format!("{} layers; 1 to {MAX_LAYERS} are accepted", layers.len()),
        ));
    }
    let input_scale = rational_vec(&input.scale, dim, "value.input.scale")?;
    let input_offset = rational_vec(&input.offset, dim, "value.input.offset")?;
    if input_scale
        .iter()
        .any(|s| s == &BigRational::from_integer(0.into()))
    {
        return Err(invalid("value.input.scale", "a scale of 0 is refused"));
    }
    let mut frequencies = Vec::with_capacity(layers.len());
    for (k, l) in layers.iter().enumerate() {
        let field = format!("value.layers[{k}]");
        frequencies.push(match (l.activation, &l.frequency) {
            (Activation::Sine, Some(f)) => {
                let q = f.to_rational();
                if !q.is_positive() {
                    return Err(invalid(
                        format!("{field}.frequency"),
                        format!("{f} must be > 0"),
                    ));
                }
                q
            }
            (Activation::Sine, None) => {
                return Err(invalid(
                    format!("{field}.frequency"),
                    "missing: a sine layer needs its frequency (SIREN: 30)",
                ))
            }
            (Activation::Identity, Some(_)) => {
                return Err(invalid(
                    format!("{field}.frequency"),
                    "an identity layer takes no frequency",
                ))
            }
            (Activation::Identity, None) => BigRational::from_integer(1.into()),
        });
    }
    Ok(Spec {
        input_scale,
        input_offset,
        frequencies,
    })
}

/// Parses the safetensors bytes and validates them against the certificate's description
/// (already checked by [`validate_spec`]). Errors name the certificate field
/// (`value.layers[1].bias`); the caller attaches the weights file.
pub fn build(
    value: &ValueRef,
    spec: Spec,
    bytes: &[u8],
    dim: usize,
) -> Result<NetworkModel, InputError> {
    let (Some(layers), Some(output)) = (&value.layers, &value.output) else {
        return Err(invalid(
            "value",
            "a network value needs `input`, `layers` and `output`",
        ));
    };
    let Spec {
        input_scale,
        input_offset,
        frequencies,
    } = spec;
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| {
        InputError::new(
            "value",
            InputErrorKind::Invalid(format!("not a valid safetensors file: {e}")),
        )
    })?;
    let mut out = Vec::with_capacity(layers.len());
    let mut width = dim;
    for (k, l) in layers.iter().enumerate() {
        let field = format!("value.layers[{k}]");
        let w = tensor(&st, &l.weight, &format!("{field}.weight"))?;
        let [rows, cols] = w.shape[..] else {
            return Err(invalid(
                format!("{field}.weight"),
                format!("shape {:?}; a weight is [out, in]", w.shape),
            ));
        };
        if cols != width {
            return Err(invalid(
                format!("{field}.weight"),
                format!(
                    "shape [{rows}, {cols}]: its input width {cols} does not chain with the previous width {width}"
                ),
            ));
        }
        if rows == 0 || rows > MAX_WIDTH {
            return Err(invalid(
                format!("{field}.weight"),
                format!("{rows} outputs; 1 to {MAX_WIDTH} are accepted"),
            ));
        }
        let (bias, b_f32) = match &l.bias {
            Some(name) => {
                let b = tensor(&st, name, &format!("{field}.bias"))?;
                if b.shape != [rows] {
                    return Err(invalid(
                        format!("{field}.bias"),
                        format!("shape {:?}; the weight needs [{rows}]", b.shape),
                    ));
                }
                (b.data, b.f32)
            }
            None => (vec![0.0; rows], false),
        };
        let frequency = frequencies
            .get(k)
            .cloned()
            .unwrap_or_else(|| BigRational::from_integer(1.into()));
        out.push(LayerModel {
            rows,
            cols,
            weight: w.data,
            bias,
            activation: l.activation,
            frequency,
            f32_stored: w.f32 || b_f32,
        });
        width = rows;
    }
    if width != 1 {
        return Err(invalid(
            format!("value.layers[{}].weight", layers.len() - 1),
            format!("the last layer has {width} outputs; a value network has 1"),
        ));
    }
    Ok(NetworkModel {
        input_scale,
        input_offset,
        layers: out,
        output_scale: output.scale.to_rational(),
        output_offset: output.offset.to_rational(),
    })
}
