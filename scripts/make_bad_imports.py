#!/usr/bin/env python3
"""The bad foreign files of the catalogue (certificates/bad/import-*), each written the way
the tool it imitates writes it (np.save, scipy.io.savemat), for the 5 x 4 grid of
certificates/bad/import.problem.json, and the bad ONNX models (certificates/bad/onnx-*), written
by the onnx package. scripts/make_bad_catalogue.py calls `foreign_files()` and `onnx_files()`;
they need numpy, scipy and onnx (`.venv/bin/pip install onnx`).
"""
import io

import numpy as np
import scipy.io

# V[i, j] = x_i + v_j on the 5 x 4 grid
V = np.add.outer(np.linspace(-2, 2, 5), np.linspace(-1.5, 1.5, 4)).astype(np.float32)
# savemat stamps the creation time into the header text: fixed here so the bytes are
# deterministic
MAT_TEXT = b"MATLAB 5.0 MAT-file Platform: posix, Created on: Mon Dec 21 00:00:00 2026"


def npy(a):
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def mat(variables):
    buf = io.BytesIO()
    scipy.io.savemat(buf, variables)
    b = buf.getvalue()
    return MAT_TEXT.ljust(116, b" ") + b[116:]


def v73():
    """A MATLAB v7.3 file: this 128-byte header, then HDF5 from offset 512."""
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Dec 21 00:00:00 2026 HDF5 schema 1.00 ."
    head = head.ljust(116, b" ") + b"\0" * 8 + (0x0200).to_bytes(2, "little") + b"IM"
    return head + b"\0" * 384 + b"\x89HDF\r\n\x1a\n" + b"\0" * 64


def foreign_files():
    """name -> bytes of every bad foreign file."""
    nan = V.copy()
    nan[1, 2] = np.nan
    return {
        "import-wrong-shape.npy": npy(np.zeros((5, 5), np.float32)),
        # np.save of a transposed C array: fortran_order True and shape (4, 5), the grid's
        # axes reversed (what saving MATLAB's column-major V through V.T gives)
        "import-fortran-mislabeled.npy": npy(V.T),
        "import-nan.npy": npy(nan),
        "import-integer.npy": npy(V.astype(np.int32)),
        "import-truncated.npy": npy(V)[:-7],
        "import-no-variable.mat": mat({"data": V.astype(np.float64)}),
        "import-several-variables.mat": mat({"data": V.astype(np.float64),
                                             "tau": np.linspace(0, 1, 3)}),
        "import-complex.mat": mat({"data": V * (1 + 1j)}),
        "import-v73.mat": v73(),
    }


def onnx_files():
    """name -> bytes of every bad ONNX model (2-4-1 SIREN-like graphs)."""
    from onnx import TensorProto as T
    from onnx import helper as h
    from onnx import numpy_helper as nh

    rng = np.random.default_rng(3)
    inits = [nh.from_array(rng.uniform(-1, 1, (4, 2)).astype(np.float32), "W0"),
             nh.from_array(np.zeros(4, np.float32), "B0"),
             nh.from_array(rng.uniform(-1, 1, (1, 4)).astype(np.float32), "W1"),
             nh.from_array(np.zeros(1, np.float32), "B1")]

    def model(act):
        nodes = [h.make_node("Gemm", ["x", "W0", "B0"], ["g0"], name="fc0", transB=1),
                 h.make_node(act, ["g0"], ["a0"], name="act0"),
                 h.make_node("Gemm", ["a0", "W1", "B1"], ["y"], name="fc1", transB=1)]
        g = h.make_graph(nodes, "net", [h.make_tensor_value_info("x", T.FLOAT, [None, 2])],
                         [h.make_tensor_value_info("y", T.FLOAT, [None, 1])], inits)
        m = h.make_model(g, opset_imports=[h.make_opsetid("", 17)], producer_name="make_bad_imports")
        m.ir_version = 8
        return m.SerializeToString()

    good = model("Sin")
    return {
        "onnx-unsupported-op.onnx": model("Relu"),
        "onnx-truncated.onnx": good[: len(good) // 2],
    }
