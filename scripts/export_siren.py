#!/usr/bin/env python3
"""Exports a SIREN value network to a safetensors file and an hjrl/cert/v1 certificate.

    python3 scripts/export_siren.py --problem PROBLEM.json --weights STATE --out DIR/NAME.cert.json

STATE is a PyTorch state_dict (`.pt`/`.pth`, needs torch) or a `.npz` of arrays with the same
keys. The layers are the state_dict's `*.weight` tensors in order of their numeric path
(DeepReach: `net.net.0.0.weight`, `net.net.1.0.weight`, ...), each with the `*.bias` of the
same prefix; every layer but the last is sin(w0 (W z + b)) (DeepReach applies w0 = 30 in every
layer), the last is linear. Weights keep their dtype (float32 or float64).

The input map z = scale * x + offset defaults to the problem's grid box scaled to [-1, 1]
(written exactly when the quotient is a finite decimal, else as the nearest float, with a
warning); `--input-scale`/`--input-offset` override it, `--output-scale`/`--output-offset` set
V = scale * y + offset. The certificate claims the contraction modulus (e^{-lambda dt}, rounded
up) and, with `--claim NAME=VALUE`, anything else (e.g. `bellman_residual=0.01`).
Files are written atomically (temp file + rename). Only numpy and safetensors are needed.
"""

import argparse
import hashlib
import json
import math
import os
import re
import sys
import tempfile
from fractions import Fraction

import numpy as np
from safetensors.numpy import save as st_save


def fail(msg):
    print(f"export_siren: error: {msg}", file=sys.stderr)
    sys.exit(2)


def load_state(path):
    if path.endswith(".npz"):
        with np.load(path) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    if path.endswith((".pt", ".pth")):
        try:
            import torch  # noqa: PLC0415
        except ImportError:
            fail(f"{path}: reading a PyTorch file needs torch; save the state_dict as .npz instead")
        sd = torch.load(path, map_location="cpu")
        if "model" in sd and isinstance(sd["model"], dict):
            sd = sd["model"]
        return {k: v.detach().cpu().numpy() for k, v in sd.items()}
    fail(f"{path}: expected .npz, .pt or .pth")


def order_key(name):
    return [int(t) if t.isdigit() else t for t in re.split(r"[.]", name)]


def decimal_text(q):
    """Exact decimal string of a Fraction, or None if it has no finite expansion."""
    num, den = q.numerator, q.denominator
    twos = fives = 0
    while den % 2 == 0:
        den //= 2
        twos += 1
    while den % 5 == 0:
        den //= 5
        fives += 1
    if den != 1:
        return None
    k = max(twos, fives)
    scaled = q * (10 ** k)
    assert scaled.denominator == 1
    digits = str(abs(scaled.numerator)).rjust(k + 1, "0")
    text = digits[:-k] + "." + digits[-k:] if k else digits
    text = text.rstrip("0").rstrip(".") if "." in text else text
    return ("-" if q < 0 else "") + text


def exact_or_float(q, what):
    t = decimal_text(q)
    if t is None:
        t = repr(float(q))
        print(f"export_siren: warning: {what} = {q} has no finite decimal expansion; wrote {t}", file=sys.stderr)
    return "0" if t in ("-0", "-0.0") else t


def write_atomic(path, data):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problem", required=True)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--out", required=True, help="DIR/NAME.cert.json; the weights go to DIR/NAME.safetensors")
    ap.add_argument("--w0", default="30")
    ap.add_argument("--input-scale", nargs="*")
    ap.add_argument("--input-offset", nargs="*")
    ap.add_argument("--output-scale", default="1")
    ap.add_argument("--output-offset", default="0")
    ap.add_argument("--claim", action="append", default=[], help="NAME=VALUE (decimal string or integer)")
    a = ap.parse_args()

    try:
        problem = json.load(open(a.problem))
    except (OSError, ValueError) as e:
        fail(f"{a.problem}: {e}")
    state = load_state(a.weights)
    weights = sorted((k for k in state if k.endswith(".weight")), key=order_key)
    if not weights:
        fail(f"{a.weights}: no `*.weight` tensors")
    tensors, layers = {}, []
    for i, wname in enumerate(weights):
        w = state[wname]
        if w.dtype not in (np.float32, np.float64) or w.ndim != 2:
            fail(f"{a.weights}: {wname}: need a 2-D float32/float64 [out, in] array, got {w.dtype} {w.shape}")
        tensors[wname] = np.ascontiguousarray(w)
        layer = {"weight": wname}
        bname = wname[: -len("weight")] + "bias"
        if bname in state:
            tensors[bname] = np.ascontiguousarray(state[bname])
            layer["bias"] = bname
        last = i == len(weights) - 1
        layer["activation"] = "identity" if last else "sine"
        if not last:
            layer["frequency"] = a.w0
        layers.append(layer)

    axes = problem["grid"]["axes"]
    if a.input_scale is None:
        scale, offset = [], []
        for k, ax in enumerate(axes):
            lo, hi = Fraction(ax["lo"]), Fraction(ax["hi"])
            scale.append(exact_or_float(2 / (hi - lo), f"input scale {k}"))
            offset.append(exact_or_float(-(hi + lo) / (hi - lo), f"input offset {k}"))
    else:
        scale, offset = a.input_scale, a.input_offset or ["0"] * len(a.input_scale)

    out = a.out
    if not out.endswith(".cert.json"):
        fail("--out must end with .cert.json")
    stem = os.path.basename(out)[: -len(".cert.json")]
    folder = os.path.dirname(os.path.abspath(out))
    os.makedirs(folder, exist_ok=True)
    blob = st_save(tensors)
    st_name = stem + ".safetensors"

    lam, dt = float(Fraction(problem["lambda"])), float(Fraction(problem["dt"]))
    gamma = math.exp(-lam * dt)
    for _ in range(4):  # well above the rounding of exp
        gamma = math.nextafter(gamma, math.inf)
    claims = {"contraction_modulus": repr(min(gamma, 1.0)) if lam > 0 else "1"}
    for c in a.claim:
        name, _, value = c.partition("=")
        claims[name] = int(value) if value.isdigit() and name == "max_sign_mismatches" else value

    cert = {
        "schema": "hjrl/cert/v1",
        "problem": problem,
        "value": {
            "kind": "network",
            "path": st_name,
            "sha256": hashlib.sha256(blob).hexdigest(),
            "input": {"scale": scale, "offset": offset},
            "layers": layers,
            "output": {"scale": a.output_scale, "offset": a.output_offset},
        },
        "claims": claims,
        "solver": {"method": "export_siren.py", "source": os.path.basename(a.weights)},
    }
    write_atomic(os.path.join(folder, st_name), blob)
    write_atomic(out, (json.dumps(cert, indent=2) + "\n").encode())
    print(f"wrote {out} and {os.path.join(folder, st_name)}")


if __name__ == "__main__":
    main()
