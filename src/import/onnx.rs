//! Reads a SIREN-like MLP from an ONNX model (`candle-onnx`'s protobuf types): a chain of
//! `Gemm` (or `MatMul` + `Add`) layers, each followed by an optional `Mul` by a scalar
//! constant and a `Sin`, the last one linear (optionally scaled and shifted by scalar
//! constants: the output map). Anything else is refused by node name and op type.
//!
//! The weights are kept as stored (float32 or float64, exactly); a constant becomes the exact
//! decimal of its stored float, so the certificate describes the very network the file
//! holds.

use crate::format::error::InputError;
use candle_onnx::onnx::{GraphProto, NodeProto, TensorProto};
use std::collections::HashMap;

/// ONNX `TensorProto.DataType` codes.
const FLOAT: i32 = 1;
const DOUBLE: i32 = 11;

/// A tensor of the model: shape and values (exactly widened to f64), and whether it was f32.
#[derive(Clone, Debug, PartialEq)]
pub struct Constant {
    pub dims: Vec<usize>,
    pub data: Vec<f64>,
    pub f32: bool,
}

/// One layer read from the graph: y = act(frequency (W z + b)), W row-major [out][in].
#[derive(Clone, Debug, PartialEq)]
pub struct OnnxLayer {
    pub rows: usize,
    pub cols: usize,
    pub weight: Vec<f64>,
    pub bias: Option<Vec<f64>>,
    /// Weight and bias both stored as float32 (else both are written as float64, exactly).
    pub f32: bool,
    /// `Some(w0)`: sin(w0 (W z + b)); `None` with `sine`: w0 = 1.
    pub frequency: Option<f64>,
    pub sine: bool,
}

/// The network read from the graph: the layers and the output map V = scale y + offset.
#[derive(Clone, Debug, PartialEq)]
pub struct OnnxNet {
    pub layers: Vec<OnnxLayer>,
    pub output_scale: f64,
    pub output_offset: f64,
}

fn bad(field: impl Into<String>, msg: impl Into<String>) -> InputError {
    InputError::invalid(field, msg)
}

/// The values of a float or double tensor (raw little-endian bytes or the typed fields).
fn decode(t: &TensorProto, field: &str) -> Result<Constant, InputError> {
    let dims: Vec<usize> = t
        .dims
        .iter()
        .map(|&d| usize::try_from(d))
        .collect::<Result<_, _>>()
        .map_err(|_| bad(field, "a negative dimension"))?;
    let len = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| bad(field, "the element count overflows"))?;
    let (data, f32) = match t.data_type {
        FLOAT | DOUBLE
            if !t.raw_data.is_empty()
                && t.raw_data.len()
                    != len.saturating_mul(if t.data_type == FLOAT { 4 } else { 8 }) =>
        {
            return Err(bad(
                field,
                format!("{} raw bytes for dims {dims:?}", t.raw_data.len()),
            ))
        }
        FLOAT if !t.raw_data.is_empty() => (
            t.raw_data
                .chunks_exact(4)
                .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect::<Vec<_>>(),
            true,
        ),
        FLOAT => (t.float_data.iter().map(|&x| f64::from(x)).collect(), true),
        DOUBLE if !t.raw_data.is_empty() => (
            t.raw_data
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect(),
            false,
        ),
        DOUBLE => (t.double_data.clone(), false),
        other => {
            return Err(bad(
                field,
                format!(
                    "data type {other}: the network's tensors must be float (1) or double (11)"
                ),
            ))
        }
    };
    if data.len() != len {
        return Err(bad(
            field,
            format!("{} values for dims {dims:?}", data.len()),
        ));
    }
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(bad(field, format!("entry {i} is {}", data[i])));
    }
    Ok(Constant { dims, data, f32 })
}

/// Initializers and `Constant` nodes by name.
fn constants(g: &GraphProto) -> Result<HashMap<String, Constant>, InputError> {
    let mut out = HashMap::new();
    for t in &g.initializer {
        out.insert(
            t.name.clone(),
            decode(t, &format!("initializer `{}`", t.name))?,
        );
    }
    for n in g.node.iter().filter(|n| n.op_type == "Constant") {
        let field = node_field(n);
        let t = n
            .attribute
            .iter()
            .find(|a| a.name == "value")
            .and_then(|a| a.t.as_ref())
            .ok_or_else(|| bad(&field, "a Constant without a tensor `value`"))?;
        let c = decode(t, &field)?;
        for o in &n.output {
            out.insert(o.clone(), c.clone());
        }
    }
    Ok(out)
}

fn node_field(n: &NodeProto) -> String {
    format!("node `{}` ({})", n.name, n.op_type)
}

/// The scalar constant among a node's two inputs, the other being `current`.
fn scalar_beside(
    n: &NodeProto,
    current: &str,
    consts: &HashMap<String, Constant>,
) -> Result<f64, InputError> {
    let field = node_field(n);
    let other = match n.input.as_slice() {
        [a, b] if a == current => b,
        [a, b] if b == current => a,
        _ => {
            return Err(bad(
                &field,
                format!("expected `{current}` and a constant as inputs"),
            ))
        }
    };
    match consts.get(other) {
        Some(c) if c.data.len() == 1 => Ok(c.data[0]),
        Some(c) => Err(bad(
            &field,
            format!("`{other}` has dims {:?}, not a scalar", c.dims),
        )),
        None => Err(bad(&field, format!("`{other}` is not a constant"))),
    }
}

fn attr_i(n: &NodeProto, name: &str, default: i64) -> i64 {
    n.attribute
        .iter()
        .find(|a| a.name == name)
        .map_or(default, |a| a.i)
}

fn attr_f(n: &NodeProto, name: &str, default: f32) -> f32 {
    n.attribute
        .iter()
        .find(|a| a.name == name)
        .map_or(default, |a| a.f)
}

/// A weight matrix given as [in, out] (`MatMul`, `Gemm` without transB) or [out, in].
fn weight(
    c: &Constant,
    transposed: bool,
    field: &str,
) -> Result<(usize, usize, Vec<f64>), InputError> {
    let [a, b] = c.dims[..] else {
        return Err(bad(
            field,
            format!("a weight of dims {:?}, not a matrix", c.dims),
        ));
    };
    if !transposed {
        return Ok((a, b, c.data.clone()));
    }
    // stored [in = a][out = b]: W[o][i] = data[i * b + o]
    let mut w = vec![0.0; a * b];
    for i in 0..a {
        for o in 0..b {
            w[o * a + i] = c.data[i * b + o];
        }
    }
    Ok((b, a, w))
}

/// Reads the layer chain of `g` (see the module doc).
pub fn read_net(g: &GraphProto) -> Result<OnnxNet, InputError> {
    let consts = constants(g)?;
    let inputs: Vec<&str> = g
        .input
        .iter()
        .map(|i| i.name.as_str())
        .filter(|n| !consts.contains_key(*n))
        .collect();
    let [state] = inputs[..] else {
        return Err(bad(
            "graph.input",
            format!("expected one state input, found {inputs:?}"),
        ));
    };
    let mut current = state.to_string();
    let mut layers: Vec<OnnxLayer> = Vec::new();
    // a scalar Add after the last layer's bias (and its Mul, the output scale)
    let mut offset: Option<f64> = None;
    for n in g.node.iter().filter(|n| n.op_type != "Constant") {
        let field = node_field(n);
        let open = layers.last_mut().filter(|l| !l.sine);
        match n.op_type.as_str() {
            "Gemm" | "MatMul" => {
                if n.input.first() != Some(&current) {
                    return Err(bad(&field, format!("its first input is not `{current}`")));
                }
                let wname = n.input.get(1).ok_or_else(|| bad(&field, "no weight input"))?;
                let c = consts
                    .get(wname)
                    .ok_or_else(|| bad(&field, format!("the weight `{wname}` is not a constant")))?;
                let gemm = n.op_type == "Gemm";
                if gemm && (attr_i(n, "transA", 0) != 0 || attr_f(n, "alpha", 1.0) != 1.0 || attr_f(n, "beta", 1.0) != 1.0) {
                    return Err(bad(&field, "only transA = 0, alpha = 1, beta = 1 are read"));
                }
                let stored_out_in = gemm && attr_i(n, "transB", 0) == 1;
                let (rows, cols, w) = weight(c, !stored_out_in, &field)?;
                let bias = match (gemm, n.input.get(2)) {
                    (true, Some(b)) if !b.is_empty() => {
                        let bc = consts
                            .get(b)
                            .ok_or_else(|| bad(&field, format!("the bias `{b}` is not a constant")))?;
                        if bc.data.len() != rows {
                            return Err(bad(&field, format!("a bias of {} entries for {rows} rows", bc.data.len())));
                        }
                        Some(bc.clone())
                    }
                    _ => None,
                };
                let f32 = c.f32 && bias.as_ref().is_none_or(|b| b.f32);
                let bias = bias.map(|b| b.data);
                if offset.is_some() {
                    return Err(bad(&field, "a layer after the output's Add"));
                }
                layers.push(OnnxLayer { rows, cols, weight: w, bias, f32, frequency: None, sine: false });
            }
            "Add" => {
                let Some(l) = open else {
                    return Err(bad(&field, "an Add with no open layer before it"));
                };
                let other = match n.input.as_slice() {
                    [a, b] if *a == current && *b != current => b,
                    [a, b] if *b == current && *a != current => a,
                    _ => return Err(bad(&field, format!("expected `{current}` and a constant as inputs"))),
                };
                let fresh = l.bias.is_none() && l.frequency.is_none() && offset.is_none();
                match consts.get(other) {
                    Some(b) if fresh && b.data.len() == l.rows => {
                        l.bias = Some(b.data.clone());
                        l.f32 &= b.f32;
                    }
                    Some(b) if b.data.len() == 1 && offset.is_none() => offset = Some(b.data[0]),
                    _ => {
                        return Err(bad(
                            &field,
                            "an Add that is neither the layer's bias nor one scalar output offset",
                        ))
                    }
                }
            }
            "Mul" => {
                let Some(l) = open else {
                    return Err(bad(&field, "a Mul with no open layer before it"));
                };
                let c = scalar_beside(n, &current, &consts)?;
                if l.frequency.is_some() || offset.is_some() {
                    return Err(bad(&field, "a second Mul on one layer, or a Mul after the output offset"));
                }
                l.frequency = Some(c);
            }
            "Sin" => {
                let Some(l) = open else {
                    return Err(bad(&field, "a Sin with no layer before it"));
                };
                if n.input != [current.clone()] {
                    return Err(bad(&field, format!("its input is not `{current}` alone")));
                }
                l.sine = true;
            }
            other => {
                return Err(bad(
                    &field,
                    format!("unsupported op `{other}`: a SIREN-like MLP has Gemm/MatMul, Add, Mul by a scalar constant and Sin only"),
                ))
            }
        }
        current = n
            .output
            .first()
            .cloned()
            .ok_or_else(|| bad(&field, "no output"))?;
    }
    finish(layers, offset.unwrap_or(0.0), &current, g)
}

/// The last layer is linear: a frequency there is the output scale; the chain ends at the
/// graph's output.
fn finish(
    mut layers: Vec<OnnxLayer>,
    offset: f64,
    current: &str,
    g: &GraphProto,
) -> Result<OnnxNet, InputError> {
    let outputs: Vec<&str> = g.output.iter().map(|o| o.name.as_str()).collect();
    if outputs != [current] {
        return Err(bad(
            "graph.output",
            format!("expected the chain's end `{current}` as the one output, found {outputs:?}"),
        ));
    }
    let last = layers
        .last_mut()
        .ok_or_else(|| bad("graph.node", "no layer"))?;
    if last.sine {
        return Err(bad(
            "graph.node",
            "the last layer has a Sin: the value layer must be linear",
        ));
    }
    let scale = last.frequency.take().unwrap_or(1.0);
    for (k, w) in layers.windows(2).enumerate() {
        if w[0].rows != w[1].cols {
            return Err(bad(
                format!("layer {}", k + 1),
                format!(
                    "{} inputs after a layer of {} outputs",
                    w[1].cols, w[0].rows
                ),
            ));
        }
        if !w[0].sine {
            return Err(bad(format!("layer {k}"), "a hidden layer without Sin"));
        }
    }
    Ok(OnnxNet {
        layers,
        output_scale: scale,
        output_offset: offset,
    })
}

/// The exact decimal of a finite float (every binary float has one; a non-finite `x` gives
/// "NaN", which no decimal parser accepts).
pub fn exact_decimal(x: f64) -> String {
    use num_bigint::BigInt;
    let Some(q) = num_rational::BigRational::from_float(x) else {
        return "NaN".into();
    };
    let (n, d) = (q.numer().clone(), q.denom().clone());
    // d = 2^k: n / 2^k = n 5^k / 10^k
    let k = d.bits() - 1;
    let digits = (n * BigInt::from(5).pow(k as u32)).to_string();
    let (neg, digits) = match digits.strip_prefix('-') {
        Some(d) => (true, d.to_string()),
        None => (false, digits),
    };
    let sign = if neg { "-" } else { "" };
    if k == 0 {
        return format!("{sign}{digits}");
    }
    format!("{sign}{digits}e-{k}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_decimals_of_floats() {
        assert_eq!(exact_decimal(30.0), "30");
        assert_eq!(exact_decimal(0.5), "5e-1");
        assert_eq!(exact_decimal(-0.25), "-25e-2");
        assert_eq!(
            exact_decimal(f64::from(0.1f32)),
            "100000001490116119384765625e-27"
        );
    }

    #[test]
    fn transposed_weights() {
        let c = Constant {
            dims: vec![2, 3],
            data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            f32: true,
        };
        // stored [in 2][out 3]: W (3 x 2) = [[1, 4], [2, 5], [3, 6]]
        assert_eq!(
            weight(&c, true, "w").unwrap(),
            (3, 2, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0])
        );
        assert_eq!(weight(&c, false, "w").unwrap(), (2, 3, c.data.clone()));
    }
}
