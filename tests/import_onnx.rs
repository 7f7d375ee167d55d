//! `hjrl import onnx` through the real binary: SIREN-like models written by the `onnx`
//! package (Gemm with transB, MatMul + Add, scalar Mul constants as Constant nodes and as
//! initializers, float32 and float64), converted, and compared with onnxruntime's outputs at
//! sampled points to 1e-6 relative; one proved and verified end to end; an unsupported op and
//! a state input of the wrong size are exit 2 naming the file and the node. The Python
//! packages (onnx, onnxruntime) are installed into `.venv` by the test itself.

use crate::util::*;
use std::path::Path;

/// `onnx` and `onnxruntime` importable by [`python`], installed with pip when missing.
fn ensure_onnx() {
    let have = run(python().arg("-c").arg("import onnx, onnxruntime"));
    if code(&have) == 0 {
        return;
    }
    let o = run(python().args([
        "-m",
        "pip",
        "install",
        "-q",
        "--disable-pip-version-check",
        "onnx",
        "onnxruntime",
    ]));
    assert_eq!(code(&o), 0, "pip install onnx onnxruntime: {}", text(&o));
}

/// Writes DIR/NAME.onnx (a 2-h-h-1 SIREN of the given style) and DIR/NAME.points.npy /
/// NAME.ort.npy: 64 states of [-1, 1]^2 and onnxruntime's outputs there.
fn model(dir: &Path, name: &str, style: &str, w0: f64, double: bool) {
    let script = format!(
        r#"
import numpy as np, onnx, onnxruntime as ort
from onnx import helper as h, numpy_helper as nh, TensorProto as T
rng = np.random.default_rng(7)
dt = np.float64 if {double} else np.float32
et = T.DOUBLE if {double} else T.FLOAT
sizes = [2, 8, 8, 1]
nodes, inits, cur = [], [], "x"
for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
    W = rng.uniform(-1 / a, 1 / a, (b, a)).astype(dt)
    B = rng.uniform(-0.5, 0.5, (b,)).astype(dt)
    if "{style}" in ("gemm", "relu"):
        inits += [nh.from_array(W, f"W{{k}}"), nh.from_array(B, f"B{{k}}")]
        nodes.append(h.make_node("Gemm", [cur, f"W{{k}}", f"B{{k}}"], [f"g{{k}}"], name=f"fc{{k}}", transB=1))
    else:
        inits += [nh.from_array(W.T.copy(), f"W{{k}}"), nh.from_array(B, f"B{{k}}")]
        nodes.append(h.make_node("MatMul", [cur, f"W{{k}}"], [f"m{{k}}"], name=f"mm{{k}}"))
        nodes.append(h.make_node("Add", [f"m{{k}}", f"B{{k}}"], [f"g{{k}}"], name=f"add{{k}}"))
    cur = f"g{{k}}"
    if k < len(sizes) - 2:
        if "{style}" in ("gemm", "relu"):
            nodes.append(h.make_node("Constant", [], [f"c{{k}}"], value=nh.from_array(np.array({w0}, dt))))
        else:
            inits.append(nh.from_array(np.array({w0}, dt), f"c{{k}}"))
        nodes.append(h.make_node("Mul", [f"c{{k}}", cur], [f"s{{k}}"], name=f"w0_{{k}}"))
        nodes.append(h.make_node("Sin", [f"s{{k}}"], [f"a{{k}}"], name=f"sin{{k}}"))
        cur = f"a{{k}}"
if "{style}" == "relu":
    nodes.insert(1, h.make_node("Relu", ["g0"], ["r"], name="the_relu"))
    mul = next(n for n in nodes if n.op_type == "Mul")
    mul.input[list(mul.input).index("g0")] = "r"
graph = h.make_graph(nodes, "siren", [h.make_tensor_value_info("x", et, [None, 2])],
                     [h.make_tensor_value_info(cur, et, [None, 1])], inits)
m = h.make_model(graph, opset_imports=[h.make_opsetid("", 17)])
m.ir_version = 8
onnx.save(m, "{name}.onnx")
if "{style}" != "relu":
    onnx.checker.check_model(m)
    pts = rng.uniform(-1, 1, (64, 2)).astype(dt)
    out = ort.InferenceSession("{name}.onnx").run(None, {{"x": pts}})[0]
    # the same model in double (every float32 widened exactly): onnxruntime's f64 outputs
    m64 = onnx.ModelProto()
    m64.CopyFrom(m)
    for t in m64.graph.initializer:
        t.CopyFrom(nh.from_array(nh.to_array(t).astype(np.float64), t.name))
    for n in m64.graph.node:
        for a in n.attribute:
            if a.name == "value":
                a.t.CopyFrom(nh.from_array(nh.to_array(a.t).astype(np.float64)))
    for v in list(m64.graph.input) + list(m64.graph.output):
        v.type.tensor_type.elem_type = T.DOUBLE
    out64 = ort.InferenceSession(m64.SerializeToString()).run(None, {{"x": pts.astype(np.float64)}})[0]
    np.save("{name}.points.npy", pts.astype(np.float64))
    np.save("{name}.ort.npy", out64.ravel())
    np.save("{name}.ort_own.npy", out.astype(np.float64).ravel())
"#,
        double = if double { "True" } else { "False" }
    );
    let o = run(python().current_dir(dir).arg("-c").arg(script));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

fn import(dir: &Path, name: &str, extra: &[&str]) -> std::process::Output {
    run(hjrl()
        .args(["import", "onnx", "--quiet"])
        .arg(dir.join(format!("{name}.onnx")))
        .arg("--problem")
        .arg(preset("di2d-stage2"))
        .arg("-o")
        .arg(dir.join(format!("out/{name}.cert.json")))
        .args(extra))
}

/// The converted network's values at onnxruntime's points: within 1e-6 relative of
/// onnxruntime's double evaluation of the same weights, and within float32 rounding of its
/// evaluation in the model's own precision (f32 arithmetic with w0 = 30 loses a few digits).
fn assert_matches_ort(dir: &Path, name: &str) {
    let net = hjrl::learn::commands::load_net(&dir.join(format!("out/{name}.cert.json")))
        .expect("the certificate loads");
    let (_, pts) = read_npy(&dir.join(format!("{name}.points.npy")));
    let (_, ort) = read_npy(&dir.join(format!("{name}.ort.npy")));
    let (_, own) = read_npy(&dir.join(format!("{name}.ort_own.npy")));
    for ((x, want), own) in pts.chunks_exact(2).zip(&ort).zip(&own) {
        let got = net.value(x);
        let tol = 1e-6 * want.abs().max(1e-3);
        assert!(
            (got - want).abs() <= tol,
            "{name}: W({x:?}) = {got}, onnxruntime (double) {want}"
        );
        assert!(
            (got - own).abs() <= 1e-4,
            "{name}: W({x:?}) = {got}, onnxruntime (model's precision) {own}"
        );
    }
}

#[test]
fn onnx_models_convert_to_what_onnxruntime_computes() {
    ensure_onnx();
    let dir = tempdir();
    let d = dir.path();
    for (name, style, double) in [
        ("gemm32", "gemm", false),
        ("matmul32", "matmul", false),
        ("gemm64", "gemm", true),
    ] {
        model(d, name, style, 30.0, double);
        let o = import(d, name, &["--no-prove", "--claim", "bellman_residual=1"]);
        assert_eq!(code(&o), 0, "{name}: {}", text(&o));
        assert_matches_ort(d, name);
        let c = read_json(&d.join(format!("out/{name}.cert.json")));
        assert_eq!(c["value"]["kind"], "network");
        assert_eq!(c["value"]["layers"][0]["frequency"], "30", "{c}");
        assert_eq!(c["value"]["layers"][2]["activation"], "identity", "{c}");
    }
}

/// Imported, proved (`--tighten`: the claims become what the checker proves) and verified.
#[test]
fn an_onnx_model_is_proved_and_verified() {
    ensure_onnx();
    let dir = tempdir();
    let d = dir.path();
    model(d, "slow", "gemm", 2.0, false);
    let o = import(d, "slow", &[]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let cert = d.join("out/slow.cert.json");
    let c = read_json(&cert);
    assert_ne!(c["claims"]["bellman_residual"], "1e9", "tightened: {c}");
    let o = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

#[test]
fn unsupported_ops_and_wrong_inputs_are_refused() {
    ensure_onnx();
    let dir = tempdir();
    let d = dir.path();
    model(d, "relu", "relu", 30.0, false);
    let o = import(d, "relu", &["--no-prove"]);
    let t = text(&o);
    assert_eq!(code(&o), 2, "{t}");
    assert!(
        t.contains("relu.onnx") && t.contains("node `the_relu` (Relu)"),
        "{t}"
    );
    assert!(t.contains("unsupported op `Relu`"), "{t}");
    assert!(!d.join("out").exists(), "nothing written");
    // a 2-input network against a 4-D problem
    model(d, "two", "gemm", 30.0, false);
    let o = run(hjrl()
        .args(["import", "onnx", "--quiet", "--no-prove"])
        .arg(d.join("two.onnx"))
        .arg("--problem")
        .arg(preset("pdi4d"))
        .arg("-o")
        .arg(d.join("out/two.cert.json")));
    let t = text(&o);
    assert_eq!(code(&o), 2, "{t}");
    assert!(t.contains("graph.input") && t.contains("2 inputs"), "{t}");
    // claims without a residual, or no claim and no proof: refused (no placeholder left)
    for extra in [&["--claim", "lipschitz=5"][..], &["--no-prove"][..]] {
        let o = import(d, "two", extra);
        let t = text(&o);
        assert_eq!(code(&o), 2, "{extra:?}: {t}");
        assert!(
            t.contains("--claim") && t.contains("bellman_residual"),
            "{t}"
        );
    }
    assert!(!d.join("out").exists(), "nothing written");
}
