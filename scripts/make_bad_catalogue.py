#!/usr/bin/env python3
"""Generates certificates/bad/ (the bad-input catalogue) and certificates/README.md.

Deterministic; the Python 3 standard library, plus numpy and scipy for the foreign files of
the import cases (scripts/make_bad_imports.py), and the built target/release/hjrl, whose
`hjrl prove` writes the hints of the HINTED cases. A rerun reproduces the committed
catalogue byte for byte (checked on a fresh clone, session 18). Nobody edits certificates/bad/ by hand:
change a case here and rerun

    .venv/bin/python scripts/make_bad_catalogue.py

Input: the golden certificate certificates/good/di2d-51.cert.json and its value grid
certificates/good/di2d-51.npy, made by

    target/release/hjrl solve certificates/problems/di2d-51.json -o certificates/good/di2d-51.cert.json

Output (the folder is emptied first):
  - certificates/bad/base.npy, base.policy.npy: byte copies of the golden grid and policy,
    which most bad certificates reference (a referenced path must stay in the certificate's
    folder);
  - per verify case NAME: NAME.cert.json (the golden certificate without its `solver`
    statistics and `hints`, edited as the case says), NAME.npy when the case needs its own
    value file, and NAME.expect.json;
  - per solve case NAME: NAME.problem.json (certificates/problems/di2d-51.json edited) and
    NAME.expect.json;
  - per import case NAME: NAME.npy or NAME.mat (a foreign value file, read against the 5 x 4
    grid of import.problem.json) and NAME.expect.json;
  - certificates/README.md, with the table of every case.

NAME.expect.json = {"command": "verify" | "solve" | "import", "exit": 2 (input error) or 1 (a
claim is false), ("values": the --values argument of an import case), "message": substring the output must contain (it names the field), "file": the file
name the message must name}. tests/golden.rs runs every case through the real binary.
"""

import copy
import hashlib
import json
import os
import struct
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOOD = os.path.join(ROOT, "certificates", "good")
BAD = os.path.join(ROOT, "certificates", "bad")
PROBLEM = os.path.join(ROOT, "certificates", "problems", "di2d-51.json")

CASES = []  # (name, command, exit, message, file, description, files: {name: bytes})


def sha(b):
    return hashlib.sha256(b).hexdigest()


def dumps(v):
    return (json.dumps(v, indent=2) + "\n").encode()


def npy(descr, shape, payload, fortran=False, header=None):
    """A version-1.0 .npy file (the layout NumPy writes: header padded to 64 bytes)."""
    if header is None:
        dims = ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "")
        header = "{'descr': '%s', 'fortran_order': %s, 'shape': (%s), }" % (
            descr,
            "True" if fortran else "False",
            dims,
        )
    total = 10 + len(header) + 1
    header = header + " " * ((64 - total % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + payload


def read_npy_payload(b):
    hl = struct.unpack("<H", b[8:10])[0]
    return b[10 + hl:]


# ---------------------------------------------------------------- inputs

with open(os.path.join(GOOD, "di2d-51.cert.json"), "rb") as f:
    GOOD_CERT = json.loads(f.read())
with open(os.path.join(GOOD, "di2d-51.npy"), "rb") as f:
    GOOD_NPY = f.read()
with open(os.path.join(GOOD, "di2d-51.policy.npy"), "rb") as f:
    GOOD_POLICY = f.read()
with open(PROBLEM, "rb") as f:
    GOOD_PROBLEM = json.loads(f.read())
PAYLOAD = read_npy_payload(GOOD_NPY)  # 51 x 51 little-endian float64, C order
N = 51
S = 6  # the value-file cases use a 6 x 6 variant of the problem
SMALL = PAYLOAD[: 8 * S * S]  # 36 float64 values (any finite values do: integrity fails first)


def base_cert():
    """The golden certificate, referencing base.npy, without statistics, hints and the
    decided-area claims `hjrl prove` adds (`min_sign_*`: they need the sign hint)."""
    c = copy.deepcopy(GOOD_CERT)
    c.pop("solver", None)
    c.pop("hints", None)
    for k in ("min_sign_inside_cells", "min_sign_outside_cells"):
        c["claims"].pop(k, None)
    c["value"]["path"] = "base.npy"
    c["value"]["sha256"] = sha(GOOD_NPY)
    return c


def verify_case(name, exit, message, description, edit=None, text=None, value=None, file=None, small=False):
    """A verify case: `edit(cert)` changes the base certificate in place; `text` replaces the
    serialized certificate; `value` (bytes) becomes NAME.npy, referenced with its sha256;
    `small`: the embedded problem has 6 x 6 nodes (the value-file cases, whose grids never
    reach the operator: they fail in integrity)."""
    files = {}
    c = base_cert()
    if small:
        for ax in c["problem"]["grid"]["axes"]:
            ax["nodes"] = S
    if value is not None:
        files[name + ".npy"] = value
        c["value"]["path"] = name + ".npy"
        c["value"]["sha256"] = sha(value)
    if edit is not None:
        edit(c)
    files[name + ".cert.json"] = text(c) if text is not None else dumps(c)
    CASES.append((name, "verify", exit, message, file or name + ".cert.json", description, files))


def solve_case(name, message, description, edit=None, text=None):
    """A solve case: `edit(problem)` changes di2d-51.json in place; exit 2."""
    p = copy.deepcopy(GOOD_PROBLEM)
    if edit is not None:
        edit(p)
    files = {name + ".problem.json": text(p) if text is not None else dumps(p)}
    CASES.append((name, "solve", 2, message, name + ".problem.json", description, files))


def setp(path, v):
    """An edit setting problem field `path` (a list of keys and indices) to `v`."""

    def edit(c):
        d = c["problem"]
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = v

    return edit


def seti(path, v):
    """Like setp, on a bare problem document (solve cases)."""

    def edit(p):
        d = p
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = v

    return edit


def values_with(index, x, payload=PAYLOAD):
    """`payload` with element `index` (flat) replaced by the float64 `x`."""
    b = bytearray(payload)
    b[8 * index:8 * index + 8] = struct.pack("<d", x)
    return bytes(b)


# ---------------------------------------------------------------- verify cases: the certificate

# JSON that is not a certificate
verify_case("truncated-json", 2, "malformed JSON: EOF while parsing",
            "the certificate cut in the middle",
            text=lambda c: dumps(c)[: len(dumps(c)) // 2])
verify_case("empty-file", 2, "malformed JSON: EOF while parsing a value",
            "a zero-byte certificate", text=lambda c: b"")
verify_case("not-an-object", 2, "malformed JSON: invalid type: string \"hjrl/cert/v1\", expected struct Certificate",
            "a JSON string instead of an object", text=lambda c: b'"hjrl/cert/v1"\n')
verify_case("unknown-cert-schema", 2, "schema: unknown schema `hjrl/cert/v2`, expected `hjrl/cert/v1`",
            "schema version hjrl/cert/v2", edit=lambda c: c.__setitem__("schema", "hjrl/cert/v2"))
verify_case("unknown-problem-schema", 2, "problem.schema: unknown schema `hjrl/problem/v2`",
            "embedded problem of schema hjrl/problem/v2", edit=setp(["schema"], "hjrl/problem/v2"))
verify_case("unknown-field", 2, "unknown field `comment`",
            "an extra top-level key (deny_unknown_fields)",
            edit=lambda c: c.__setitem__("comment", "not part of the format"))

# decimal strings
verify_case("bare-float-dt", 2, "problem.dt: malformed JSON: invalid type: floating point `0.05`, expected a decimal string",
            "dt written as the bare JSON number 0.05", edit=setp(["dt"], 0.05))
verify_case("bare-float-claim", 2, "claims.bellman_residual",
            "the residual claim written as a bare JSON number",
            edit=lambda c: c["claims"].__setitem__("bellman_residual", 1e-6))
verify_case("nan-lambda", 2, "problem.lambda: malformed JSON: `NaN` is not a finite decimal number",
            'lambda "NaN"', edit=setp(["lambda"], "NaN"))
verify_case("inf-axis-hi", 2, "problem.grid.axes[0].hi: malformed JSON: `inf` is not a finite decimal number",
            'an axis end "inf"', edit=setp(["grid", "axes", 0, "hi"], "inf"))
verify_case("minus-infinity-alpha", 2, "problem.cost.alpha: malformed JSON: `-Infinity` is not a finite decimal number",
            'alpha "-Infinity"', edit=setp(["cost", "alpha"], "-Infinity"))
verify_case("negative-zero-lo", 2, "problem.grid.axes[0].lo: malformed JSON: `-0` is negative zero",
            'an axis end "-0"', edit=setp(["grid", "axes", 0, "lo"], "-0"))
verify_case("negative-zero-exponent", 2, "problem.controls.box.lo[0]: malformed JSON: `-0.0e3` is negative zero",
            'a control bound "-0.0e3"', edit=setp(["controls", "box", "lo", 0], "-0.0e3"))
verify_case("leading-plus", 2, "problem.cost.radius: malformed JSON: `+0.5` is not a decimal number",
            'radius "+0.5"', edit=setp(["cost", "radius"], "+0.5"))
verify_case("exponent-too-large", 2, "problem.cost.radius: malformed JSON: `1e401` has an exponent outside",
            'radius "1e401"', edit=setp(["cost", "radius"], "1e401"))
verify_case("parameter-too-large", 2, "problem.cost.alpha: `1e10` is larger in magnitude than 1000000000",
            'alpha "1e10"', edit=setp(["cost", "alpha"], "1e10"))

# the problem's semantics
verify_case("dt-zero", 2, "problem.dt: dt = 0 must be > 0", 'dt "0"', edit=setp(["dt"], "0"))
verify_case("dt-negative", 2, "problem.dt: dt = -0.05 must be > 0", 'dt "-0.05"', edit=setp(["dt"], "-0.05"))
verify_case("lambda-zero-infinite", 2, "problem.lambda: an infinite horizon needs lambda > 0",
            "lambda 0 with an infinite horizon (no contraction)", edit=setp(["lambda"], "0"))
verify_case("lambda-negative", 2, "problem.lambda: lambda = -1 < 0", 'lambda "-1"', edit=setp(["lambda"], "-1"))
verify_case("dt-not-dividing-T", 2, "problem.horizon.finite: dt = 0.05 does not divide T = 1.01",
            "finite horizon T = 1.01 with dt = 0.05", edit=setp(["horizon"], {"finite": "1.01"}))
verify_case("too-many-steps", 2, "problem.horizon.finite: limit exceeded: T/dt = 2000000 steps",
            "finite horizon of 2e6 steps (limit 1e6)", edit=setp(["horizon"], {"finite": "100000"}))
verify_case("one-node-axis", 2, "problem.grid.axes[0].nodes: 1 node(s); an axis needs at least 2",
            "an axis with 1 node", edit=setp(["grid", "axes", 0, "nodes"], 1))
verify_case("zero-node-axis", 2, "problem.grid.axes[1].nodes: 0 node(s)",
            "an axis with 0 nodes", edit=setp(["grid", "axes", 1, "nodes"], 0))
verify_case("lo-equals-hi", 2, "problem.grid.axes[1].lo: lo = 2.5 is not below hi = 2.5",
            "an axis with lo = hi", edit=setp(["grid", "axes", 1, "lo"], "2.5"))
verify_case("lo-above-hi", 2, "problem.grid.axes[0].lo: lo = 3 is not below hi = 2.5",
            "an axis with lo > hi", edit=setp(["grid", "axes", 0, "lo"], "3"))
verify_case("node-count-overflow", 2, "problem.grid.axes: limit exceeded: the node count overflows 64 bits",
            "2^24 x 2^41 nodes: the product overflows u64 (refused before allocating)",
            edit=lambda c: (setp(["grid", "axes", 0, "nodes"], 1 << 24)(c),
                            setp(["grid", "axes", 1, "nodes"], 1 << 41)(c)))
verify_case("too-many-nodes", 2, "problem.grid.axes: limit exceeded: the grid has more than 16777216 nodes (--max-nodes)",
            "10^6 x 10^6 = 10^12 nodes (refused before allocating)",
            edit=lambda c: (setp(["grid", "axes", 0, "nodes"], 10 ** 6)(c),
                            setp(["grid", "axes", 1, "nodes"], 10 ** 6)(c)))
verify_case("dimension-mismatch", 2, "problem.grid.axes: has 3 axes, the system's state has dimension 2",
            "a 2D system on a 3-axis grid",
            edit=lambda c: c["problem"]["grid"]["axes"].append({"lo": "-1", "hi": "1", "nodes": 3}))
verify_case("linear-matrix-shape", 2, "problem.system.a[0]: has 3 entries, the system needs 2",
            "a linear system whose A is 2 x 3",
            edit=setp(["system"], {"kind": "linear", "a": [["0", "1", "0"], ["0", "0", "0"]], "b": [["0"], ["1"]]}))
verify_case("empty-action-set", 2, "problem.controls.actions: the action set is empty",
            "no actions", edit=setp(["controls", "actions"], []))
verify_case("action-outside-box", 2, "problem.controls.actions[1][0]: action component 1.5 lies outside the control box [-1, 1]",
            "an action outside U", edit=setp(["controls", "actions", 1], ["1.5"]))
verify_case("action-wrong-arity", 2, "problem.controls.actions[0]: has 2 entries, the system has 1 controls",
            "an action with 2 components for 1 control", edit=setp(["controls", "actions", 0], ["1", "0"]))
verify_case("coords-out-of-range", 2, "problem.cost.coords[1]: coordinate 2 does not exist in a 2-dimensional state",
            "a target coordinate that does not exist", edit=setp(["cost", "coords"], [0, 2]))
verify_case("radius-zero", 2, "problem.cost.radius: r = 0 must be > 0", 'radius "0"', edit=setp(["cost", "radius"], "0"))

# ---------------------------------------------------------------- verify cases: the value file

verify_case("value-missing", 2, "value.path: cannot read", "value.path names a file that does not exist",
            edit=lambda c: c["value"].__setitem__("path", "value-missing-does-not-exist.npy"),
            file="value-missing-does-not-exist.npy")
verify_case("value-truncated", 2, "value: payload is 280 bytes, shape [6, 6] of <f8 needs 288",
            "the .npy payload one element short", small=True, value=npy("<f8", (S, S), SMALL[:-8]),
            file="value-truncated.npy")
verify_case("value-dtype-i8", 2, "value: dtype '<i8' is refused", "an int64 value grid", small=True,
            value=npy("<i8", (S, S), SMALL), file="value-dtype-i8.npy")
verify_case("value-big-endian", 2, "value: dtype '>f8' is refused", "a big-endian float64 grid", small=True,
            value=npy(">f8", (S, S), SMALL), file="value-big-endian.npy")
verify_case("value-index-dtype", 2, "value: dtype '<u2' is refused for a value grid",
            "a uint16 grid (the policy's dtype) as the value", small=True,
            value=npy("<u2", (S, S), SMALL[: 2 * S * S]), file="value-index-dtype.npy")
verify_case("value-wrong-shape", 2, "value: the array has shape [6, 5], the problem grid has shape [6, 6]",
            "a 6 x 5 grid for a 6 x 6 problem", small=True, value=npy("<f8", (S, S - 1), SMALL[: 8 * S * (S - 1)]),
            file="value-wrong-shape.npy")
verify_case("value-transposed-shape", 2, "value: the array has shape [5, 6], the problem grid has shape [6, 5]",
            "a 5 x 6 grid for a 6 x 5 problem (axis order matters)",
            edit=lambda c: c["problem"]["grid"]["axes"][1].__setitem__("nodes", S - 1),
            small=True, value=npy("<f8", (S - 1, S), SMALL[: 8 * S * (S - 1)]), file="value-transposed-shape.npy")
verify_case("value-too-many-elements", 2, "value: shape [7, 7] has 49 elements, over the limit of 36",
            "a 7 x 7 grid for a 6 x 6 problem (refused before allocating)", small=True,
            value=npy("<f8", (7, 7), PAYLOAD[: 8 * 49]), file="value-too-many-elements.npy")
verify_case("value-fortran-order", 2, "value: fortran_order is True", "a Fortran-order grid", small=True,
            value=npy("<f8", (S, S), SMALL, fortran=True), file="value-fortran-order.npy")
verify_case("value-nan", 2, "value: the value at node (3, 4) (flat index 22) is NaN",
            "a NaN at node (3, 4)", small=True, value=npy("<f8", (S, S), values_with(3 * S + 4, float("nan"), SMALL)),
            file="value-nan.npy")
verify_case("value-infinite", 2, "value: the value at node (5, 0) (flat index 30) is infinite",
            "-inf at node (5, 0)", small=True, value=npy("<f8", (S, S), values_with(5 * S, float("-inf"), SMALL)),
            file="value-infinite.npy")
verify_case("value-bad-magic", 2, "value: not a .npy file (bad magic string)", "a value file that is not .npy",
            small=True, value=b"P5\n6 6\n255\n" + bytes(S * S), file="value-bad-magic.npy")
verify_case("value-malformed-header", 2, "value: malformed header: missing 'fortran_order'",
            "a header dict without fortran_order", small=True,
            value=npy("<f8", (S, S), SMALL, header="{'descr': '<f8', 'shape': (6, 6), }"),
            file="value-malformed-header.npy")
verify_case("value-empty-file", 2, "value: not a .npy file (bad magic string)", "a zero-byte value file",
            small=True, value=b"", file="value-empty-file.npy")
verify_case("sha256-mismatch", 2, "value.sha256: sha256 mismatch: the certificate says",
            "value.sha256 of another file", file="base.npy",
            edit=lambda c: c["value"].__setitem__("sha256", sha(b"another file")))
verify_case("policy-sha256-mismatch", 2, "hints.policy.sha256: sha256 mismatch",
            "hints.policy with a wrong sha256 (hints are hashed so the report binds them)", file="base.policy.npy",
            edit=lambda c: c.__setitem__("hints", {"policy": {"path": "base.policy.npy", "sha256": sha(b"x")}}))

# referenced paths
verify_case("path-dotdot", 2, "value.path: refused path: `../good/di2d-51.npy`: a `..` component is not allowed",
            "value.path escaping with ..", edit=lambda c: c["value"].__setitem__("path", "../good/di2d-51.npy"))
verify_case("path-dotdot-inside", 2, "value.path: refused path: `sub/../base.npy`: a `..` component is not allowed",
            "a .. that would come back inside (refused all the same)",
            edit=lambda c: c["value"].__setitem__("path", "sub/../base.npy"))
verify_case("path-absolute", 2, "value.path: refused path: `/etc/hostname`: an absolute path is not allowed",
            "an absolute value.path", edit=lambda c: c["value"].__setitem__("path", "/etc/hostname"))
verify_case("path-empty", 2, "value.path: refused path: ``: empty path", "an empty value.path",
            edit=lambda c: c["value"].__setitem__("path", ""))
verify_case("path-directory", 2, "value.path: cannot read: not a regular file", "value.path naming the folder itself",
            edit=lambda c: c["value"].__setitem__("path", "."), file="bad/.: value.path")

# ---------------------------------------------------------------- verify cases: false claims (exit 1)

verify_case("claim-residual-false", 1, "the claim is false",
            "bellman_residual 1e-12, far below the true residual (refuted: bellman_residual)",
            file="base.npy", edit=lambda c: c["claims"].__setitem__("bellman_residual", "1e-12"))
verify_case("claim-lipschitz-false", 1, "the claim is false",
            "lipschitz 1.18, below the interpolant's exact constant 1.1858... (refuted: lipschitz)",
            file="base.npy", edit=lambda c: c["claims"].__setitem__("lipschitz", "1.18"))
verify_case("claim-modulus-below-gamma", 1, "claimed modulus 0.95 is below gamma = e^(-lambda dt)",
            "contraction_modulus 0.95 < e^-0.05 (refuted: contraction)",
            file="base.npy", edit=lambda c: c["claims"].__setitem__("contraction_modulus", "0.95"))
verify_case("claim-modulus-not-below-one", 1, "claimed modulus 1 is not below 1",
            "contraction_modulus 1 for an infinite horizon (refuted: contraction)",
            file="base.npy", edit=lambda c: c["claims"].__setitem__("contraction_modulus", "1"))
verify_case("claim-residual-missing", 1, "claims.bellman_residual: missing",
            "no bellman_residual claim (refuted: bellman_residual)",
            file="base.npy", edit=lambda c: c["claims"].pop("bellman_residual"))
verify_case("claim-unknown", 1, "unchecked claim: sign_of_v",
            "a claim this checker does not know (refuted: unchecked_claim)",
            file="base.npy", edit=lambda c: c["claims"].__setitem__("sign_of_v", "negative"))
verify_case("value-tampered", 1, "node (25, 25) x = (0, 0): |V - TV| >=",
            "V at the origin lowered by 0.01, sha256 updated (refuted: bellman_residual, where the edit is)",
            value=npy("<f8", (N, N), values_with(25 * N + 25, struct.unpack("<d", PAYLOAD[8 * (25 * N + 25):][:8])[0] - 0.01)),
            file="value-tampered.npy")

# ---------------------------------------------------------------- solve cases

# --- network values (a tiny 2-4-1 SIREN written here with the standard library)


def safetensors_bytes(tensors, header_extra=0):
    """A safetensors file: 8-byte little-endian header length, JSON header, raw data.
    `tensors`: {name: (dtype, shape, payload bytes)}; `header_extra` > 0 makes the header
    claim that many more bytes than it has."""
    header, data, off = {}, b"", 0
    for name in sorted(tensors):
        dtype, shape, payload = tensors[name]
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [off, off + len(payload)]}
        data += payload
        off += len(payload)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    return struct.pack("<Q", len(h) + header_extra) + h + data


def f32s(values):
    return struct.pack("<%df" % len(values), *values)


NET_TENSORS = {
    "l0.weight": ("F32", [4, 2], f32s([0.1, -0.2, 0.3, 0.05, -0.1, 0.2, 0.15, -0.05])),
    "l0.bias": ("F32", [4], f32s([0.01, -0.02, 0.03, 0.0])),
    "l1.weight": ("F32", [1, 4], f32s([0.5, -0.25, 0.125, 0.2])),
    "l1.bias": ("F32", [1], f32s([-0.1])),
}


def network_case(name, exit, message, description, tensors=None, edit=None, blob=None):
    """A network certificate NAME.cert.json + NAME.safetensors (the tiny SIREN, or `tensors`
    / raw `blob`), the value description edited by `edit(cert)`."""
    c = base_cert()
    blob = blob if blob is not None else safetensors_bytes(tensors or NET_TENSORS)
    c["value"] = {
        "kind": "network", "path": name + ".safetensors", "sha256": sha(blob),
        "input": {"scale": ["0.4", "0.4"], "offset": ["0", "0"]},
        "layers": [
            {"weight": "l0.weight", "bias": "l0.bias", "activation": "sine", "frequency": "30"},
            {"weight": "l1.weight", "bias": "l1.bias", "activation": "identity"},
        ],
        "output": {"scale": "1", "offset": "0"},
    }
    c["claims"] = {"contraction_modulus": c["claims"]["contraction_modulus"]}
    if edit is not None:
        edit(c)
    files = {name + ".cert.json": dumps(c), name + ".safetensors": blob}
    # exit 1: the table names the value file (integrity row); exit 2: the file the error is about
    about_file = exit == 1 or (not message.startswith(("value.input", "value.output", "problem."))
                               and "frequency" not in message)
    CASES.append((name, "verify", exit, message, name + (".safetensors" if about_file else ".cert.json"), description, files))


def drop_tensor(name):
    t = dict(NET_TENSORS)
    del t[name]
    return t


network_case("network-header-longer-than-file", 2, "value: not a valid safetensors file",
             "a safetensors header that claims 64 more bytes than the file has",
             blob=safetensors_bytes(NET_TENSORS, header_extra=64))
network_case("network-truncated", 2, "value: not a valid safetensors file",
             "the safetensors file cut 10 bytes short", blob=safetensors_bytes(NET_TENSORS)[:-10])
network_case("network-layers-do-not-chain", 2, "value.layers[1].weight: shape [1, 3]: its input width 3 does not chain with the previous width 4",
             "a 4-unit hidden layer followed by a layer expecting 3 inputs",
             tensors=dict(NET_TENSORS, **{"l1.weight": ("F32", [1, 3], f32s([0.5, -0.25, 0.125]))}))
network_case("network-missing-tensor", 2, "value.layers[0].bias: tensor `l0.bias` is not in the safetensors file",
             "the certificate names a bias the file does not have", tensors=drop_tensor("l0.bias"))
network_case("network-f16-weights", 2, "value.layers[0].weight: tensor `l0.weight` has dtype F16",
             "half-precision weights", tensors=dict(NET_TENSORS, **{"l0.weight": ("F16", [4, 2], b"\x00\x3c" * 8)}))
network_case("network-nan-weight", 2, "value.layers[1].weight: tensor `l1.weight` has a non-finite value at flat index 2",
             "a NaN weight", tensors=dict(NET_TENSORS, **{"l1.weight": ("F32", [1, 4], f32s([0.5, -0.25, float("nan"), 0.2]))}))
network_case("network-sine-without-frequency", 2, "value.layers[0].frequency: missing: a sine layer needs its frequency",
             "a sine layer with no frequency", edit=lambda c: c["value"]["layers"][0].pop("frequency"))
network_case("network-two-outputs", 2, "value.layers[1].weight: the last layer has 2 outputs",
             "a network with 2 outputs",
             tensors=dict(NET_TENSORS, **{"l1.weight": ("F32", [2, 4], f32s([0.1] * 8)), "l1.bias": ("F32", [2], f32s([0.0, 0.0]))}))
network_case("network-input-map-length", 2, "value.input.scale: has 1 entries, the state has dimension 2",
             "an input map for a 1D state", edit=lambda c: c["value"]["input"].__setitem__("scale", ["0.4"]))
network_case("network-hash-mismatch", 2, "value.sha256: sha256 mismatch",
             "the weights file changed after the certificate was written",
             edit=lambda c: c["value"].__setitem__("sha256", "0" * 64))
network_case("network-finite-horizon-claims", 2, "problem.horizon: a network value is stationary (it has no time input)",
             "a network certificate whose problem has a finite horizon (a network has no time input)",
             edit=lambda c: (c["problem"].__setitem__("horizon", {"finite": "1"}),
                             c["claims"].__setitem__("bellman_residual", "0.1")))
network_case("network-residual-refuted", 1, "(the claim is false)",
             "a valid network claiming a continuum Bellman residual of 1e-9: refuted at a proved point",
             edit=lambda c: c["claims"].__setitem__("bellman_residual", "1e-9"))
verify_case("grid-with-layers", 2, "value.layers: only a network value has this field",
            "a grid value carrying a layer list", edit=lambda c: c["value"].__setitem__("layers", []))

solve_case("solve-truncated-json", "malformed JSON: EOF while parsing", "the problem file cut in the middle",
           text=lambda p: dumps(p)[: len(dumps(p)) // 2])
solve_case("solve-unknown-schema", "schema: unknown schema `hjrl/problem/v2`", "schema hjrl/problem/v2",
           edit=seti(["schema"], "hjrl/problem/v2"))
solve_case("solve-bare-float", "lambda: malformed JSON: invalid type: floating point `1.0`, expected a decimal string",
           "lambda written as the bare JSON number 1.0", edit=seti(["lambda"], 1.0))
solve_case("solve-nan", "dt: malformed JSON: `nan` is not a finite decimal number", 'dt "nan"', edit=seti(["dt"], "nan"))
solve_case("solve-negative-zero", "cost.radius: malformed JSON: `-0` is negative zero", 'radius "-0"',
           edit=seti(["cost", "radius"], "-0"))
solve_case("solve-lambda-zero-infinite", "lambda: an infinite horizon needs lambda > 0",
           "lambda 0 with an infinite horizon", edit=seti(["lambda"], "0"))
solve_case("solve-dt-not-dividing-T", "horizon.finite: dt = 0.05 does not divide T = 0.125",
           "finite horizon T = 0.125 with dt = 0.05", edit=seti(["horizon"], {"finite": "0.125"}))
solve_case("solve-one-node-axis", "grid.axes[1].nodes: 1 node(s)", "an axis with 1 node",
           edit=seti(["grid", "axes", 1, "nodes"], 1))
solve_case("solve-too-many-nodes", "grid.axes: limit exceeded: the grid has more than 16777216 nodes (--max-nodes)",
           "10^6 x 10^6 nodes: refused instantly, before allocating",
           edit=lambda p: (seti(["grid", "axes", 0, "nodes"], 10 ** 6)(p), seti(["grid", "axes", 1, "nodes"], 10 ** 6)(p)))
solve_case("solve-node-count-overflow", "grid.axes: limit exceeded: the node count overflows 64 bits",
           "2^24 x 2^41 nodes",
           edit=lambda p: (seti(["grid", "axes", 0, "nodes"], 1 << 24)(p), seti(["grid", "axes", 1, "nodes"], 1 << 41)(p)))
solve_case("solve-empty-actions", "controls.actions: the action set is empty", "no actions",
           edit=seti(["controls", "actions"], []))
solve_case("solve-action-outside-box", "controls.actions[0][0]: action component -2 lies outside the control box",
           "an action outside U", edit=seti(["controls", "actions", 0], ["-2"]))
solve_case("solve-dimension-mismatch", "grid.axes: has 1 axes, the system's state has dimension 2",
           "a 2D system on a 1-axis grid", edit=lambda p: p["grid"]["axes"].pop())
solve_case("solve-exact-step-not-nilpotent",
           "discretization.step: `exact` needs a nilpotent A",
           "the exact-flow step for a linear system with A = [[0, 1], [-1, 0]] (not nilpotent)",
           edit=lambda p: (p.__setitem__("system", {"kind": "linear", "a": [["0", "1"], ["-1", "0"]],
                                                   "b": [["0"], ["1"]]}),
                           p.__setitem__("discretization", {"step": "exact"})))
solve_case("solve-sign-gate-infinite", "discretization.sign_gate: the reach gate needs a finite horizon",
           "the reach-cost sign gate with an infinite horizon",
           edit=seti(["discretization"], {"sign_gate": "reach"}))
solve_case("solve-unknown-step", "discretization.step: malformed JSON: unknown variant `rk4`",
           'discretization.step "rk4"', edit=seti(["discretization"], {"step": "rk4"}))
solve_case("solve-dimension-9", "grid.axes: the solver handles state dimensions 1 to 8, not 9",
           "a valid 9D linear problem (2^9 nodes): beyond the solver, refused before anything is written",
           edit=lambda p: (p.__setitem__("system", {"kind": "linear",
                                                   "a": [["0"] * 9 for _ in range(9)],
                                                   "b": [["1"] for _ in range(9)]}),
                           p["grid"].__setitem__("axes", [{"lo": "-1", "hi": "1", "nodes": 2}] * 9)))

# ---------------------------------------------------------------- import cases: foreign files

# the grid every foreign file is imported against: 5 x 4 nodes (not square, so that reversed
# axes show in the shape)
IMPORT_PROBLEM = {
    "schema": "hjrl/problem/v1",
    "name": "import-catalogue",
    "description": "the grid of the catalogue's foreign files: 5 x 4 nodes",
    "system": {"kind": "double_integrator"},
    "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": [["-1"], ["1"]]},
    "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
    "mode": "reach", "lambda": "0", "dt": "0.05", "horizon": {"finite": "1"},
    "grid": {"axes": [{"lo": "-2", "hi": "2", "nodes": 5}, {"lo": "-1.5", "hi": "1.5", "nodes": 4}],
             "boundary": "clamp"},
}


IMPORT_VALUES = {}  # import case name -> the --values argument (FILE or FILE.mat:VAR)


def import_cases():
    """`hjrl import grid --problem bad/import.problem.json --values bad/FILE[:VAR] --claim
    sign`; the files come from scripts/make_bad_imports.py (numpy and scipy)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from make_bad_imports import foreign_files
    files = foreign_files()
    cases = [
        ("import-wrong-shape.npy", "array: shape [5, 5] does not fit the problem's grid [5, 4]",
         "np.save of a 5 x 5 array for the 5 x 4 grid"),
        ("import-fortran-mislabeled.npy", "the grid's axes reversed",
         "np.save(f, V.T): fortran_order True, shape (4, 5), the axes of the 5 x 4 grid reversed"),
        ("import-nan.npy", "array[1, 2]: NaN at grid node [1, 2]", "a NaN at node (1, 2)"),
        ("import-integer.npy", "header.descr: dtype `<i4`: a value grid must be float32 or float64",
         "an int32 array"),
        ("import-truncated.npy", "data: cannot read", "the last 7 bytes of the data cut off"),
        ("import-no-variable.mat:V", "V: no numeric variable `V` in the file",
         "savemat({'data': V}) imported as `:V`"),
        ("import-several-variables.mat", "name the variable (`FILE.mat:VAR`)",
         "savemat({'data': V, 'tau': t}) imported without a variable name"),
        ("import-complex.mat", "data: a complex array", "savemat of a complex V"),
        ("import-v73.mat", "header: a MATLAB v7.3 (HDF5) file", "a v7.3 (HDF5) header"),
    ]
    for values, message, description in cases:
        fname = values.split(":")[0]
        name = fname.rsplit(".", 1)[0]
        CASES.append((name, "import", 2, message, fname, description, {fname: files[fname]}))
        IMPORT_VALUES[name] = values
    from make_bad_imports import onnx_files
    models = onnx_files()
    for fname, message, description in [
        ("onnx-unsupported-op.onnx", "node `act0` (Relu): unsupported op `Relu`",
         "a 2-4-1 MLP with a Relu where a SIREN has Sin (the onnx package)"),
        ("onnx-truncated.onnx", "not a readable ONNX model", "a valid model cut in half"),
    ]:
        name = fname.rsplit(".", 1)[0]
        CASES.append((name, "import-onnx", 2, message, fname, description, {fname: models[fname]}))


# ---------------------------------------------------------------- cases made at test time (tests/golden.rs)

# the cases of tests/audit.rs (run time, no file), one row
AUDIT_ROW = "| `audit-*` (no file, 11 cases) | tests/audit.rs at run time | `hjrl-verify` | 1 or 2 | the audit's regressions (issue 13): a false value of every claim on every value kind never verifies; `hjb_residual` on a grid: `` unchecked claim: hjb_residual ``; a sign check that decides nothing (rotation A, avoid + infinite horizon): `` unchecked claim: zero_tolerance `` (exit 0 only with `--allow-undecided`); `zero_tolerance` -1: `` claims.zero_tolerance `` (exit 2); a finite-horizon network: `` problem.horizon `` (exit 2); `--show-problem` round-trips the canonical problem; `--cells-out /nonexistent/...` with `--json`: exit 2; the 16-D and 6-D networks (default cells per axis, small box budgets; the 16-D one with `--max-work 1e9`: exit 2 naming the flag), the 16-D grid with a sign claim, the shifted Stage II grid and the 5x5 grid with 16 actions and K = 400 end within their stated work; a sign check decided by its mismatches stops early, and classifies every cell with `--cells-out` |"

RUNTIME = [
    ("path-symlink-outside", "hjrl-verify", 2, "refused path", "value.path: a symlink in the certificate's folder pointing to a copy of the grid outside it"),
    ("path-symlink-inside", "hjrl-verify", 0, "verdict: verified", "value.path: a symlink to a file inside the folder (allowed: the positive control)"),
    ("cert-over-max-bytes", "hjrl-verify", 2, "limit exceeded: file is", "the golden certificate with --max-bytes 1000"),
    ("value-over-max-bytes", "hjrl-verify", 2, "value.path: limit exceeded: file is 20936 bytes", "the golden certificate with --max-bytes 4096 (the certificate fits, the grid does not)"),
    ("over-max-nodes", "hjrl-verify, hjrl solve", 2, "(--max-nodes)", "the golden certificate (2601 nodes) and its problem with --max-nodes 2600"),
    ("10^12-nodes-instantly", "hjrl solve, hjrl-verify", 2, "more than 16777216 nodes", "bad/solve-too-many-nodes and bad/too-many-nodes: both binaries refuse 10^12 nodes at once (the test allows 2 s for both)"),
    ("problem-over-max-bytes", "hjrl solve", 2, "limit exceeded: file is", "problems/di2d-51.json with --max-bytes 100; nothing is written"),
]

PENDING = [
    ("safetensors header claiming more bytes than the file has", "no safetensors value reader exists yet"),
    ("network whose layer shapes do not chain", "no network certificates exist yet"),
]

# ---------------------------------------------------------------- write


# cases whose certificate carries the hints `hjrl prove` writes (so that the check bounds
# the claim instead of failing for want of a hint)
HINTED = ["network-residual-refuted"]


def prove_hinted_cases():
    """Runs target/release/hjrl prove on the HINTED cases (it adds their hints and rewrites
    the certificate); without the binary the hint files are missing and the script stops."""
    hjrl = os.path.join(ROOT, "target", "release", "hjrl")
    if not os.path.exists(hjrl):
        sys.exit("make_bad_catalogue.py: build target/release/hjrl first (cargo build --release)")
    for name in HINTED:
        subprocess.run([hjrl, "prove", os.path.join(BAD, name + ".cert.json")], check=True,
                       stdout=subprocess.DEVNULL)


def main():
    import_cases()
    names = [c[0] for c in CASES]
    assert len(names) == len(set(names)), "duplicate case names"
    os.makedirs(BAD, exist_ok=True)
    for f in os.listdir(BAD):
        os.remove(os.path.join(BAD, f))
    out = {"base.npy": GOOD_NPY, "base.policy.npy": GOOD_POLICY,
           "import.problem.json": dumps(IMPORT_PROBLEM)}
    for name, command, exit, message, file, description, files in CASES:
        out.update(files)
        expect = {"command": command, "exit": exit, "message": message, "file": file}
        if command == "import":
            expect["values"] = IMPORT_VALUES[name]
        if command == "import-onnx":
            expect["values"] = file
        out[name + ".expect.json"] = dumps(expect)
    for fname in sorted(out):
        with open(os.path.join(BAD, fname), "wb") as f:
            f.write(out[fname])
    prove_hinted_cases()

    rows = []
    for name, command, exit, message, file, description, files in CASES:
        main_file = {"verify": name + ".cert.json", "solve": name + ".problem.json"}.get(command, file)
        extra = [f for f in files if f != main_file]
        shown = "`bad/%s`%s" % (main_file, "".join(" + `%s`" % e for e in extra))
        rows.append("| %s | %s | `%s` | %d | %s: `` %s `` |" % (
            shown, "make_bad_imports.py" if command.startswith("import") else "make_bad_catalogue.py",
            {"solve": "hjrl solve", "verify": "hjrl-verify", "import-onnx": "hjrl import onnx"}.get(command, "hjrl import grid"),
            exit, description, message.replace("|", "\\|")))
    runtime_rows = ["| `%s` (no file) | tests/golden.rs at run time | `%s` | %d | %s: `` %s `` |" % (n, cmd, e, d, m)
                    for n, cmd, e, d, m in [(r[0], r[1], r[2], r[4], r[3]) for r in RUNTIME]]
    runtime_rows.append(AUDIT_ROW)
    n_verify = sum(1 for c in CASES if c[1] == "verify")
    n_import = sum(1 for c in CASES if c[1].startswith("import"))
    readme = """# certificates/

| folder | what |
|---|---|
| `problems/` | problem files (`hjrl/problem/v1`): the paper's presets and `di2d-51.json` (the golden certificate's problem) |
| `good/` | `di2d-51.cert.json` + `di2d-51.npy` + `di2d-51.policy.npy`: a 51x51 Stage II-like certificate that verifies |
| `bad/` | the bad-input catalogue: one input per case (`NAME.cert.json` or `NAME.problem.json`, with its own `NAME.npy` where the case is about the value file; a foreign `NAME.npy` / `NAME.mat` for `hjrl import grid` against `import.problem.json`) and `NAME.expect.json` |
| `schema/` | JSON Schemas of the three formats (`hjrl schema problem\\|cert\\|report`) |
| `training/` | training settings for `hjrl train --config` from the paper's appendix tables (`stage2`, `pdi4d`, `ci6d`) |

## Regenerating (never edit `good/` or `bad/` by hand)

```sh
cargo build --release
target/release/hjrl solve certificates/problems/di2d-51.json -o certificates/good/di2d-51.cert.json
.venv/bin/python scripts/make_bad_catalogue.py   # rewrites certificates/bad/ and this README
```

`hjrl solve` is deterministic in the grid (the `solver.seconds` statistic in the certificate
varies and is never read); the script is deterministic given `good/`. The bad certificates
drop `solver` and `hints` and reference `bad/base.npy`, a byte copy of the golden grid.

## Sidecars

`NAME.expect.json` = `{"command": "verify" | "solve" | "import" | "import-onnx", "exit": 2 | 1, "message": "...", "file": "..."}`
(an import case adds `"values"`, the `--values` argument; `import-onnx` runs `hjrl import onnx
bad/FILE --problem problems/di2d-stage2.json`):
`exit` 2 when the input cannot be checked or solved, 1 when it is readable but a claim is false;
the output must contain `message` (which names the field) and `file` (the file the message is
about). `tests/golden.rs` runs every case through the real binary (`hjrl-verify CERT --json
REPORT`, `hjrl solve PROBLEM -o OUT` or `hjrl import grid --problem bad/import.problem.json
--values VALUES -o OUT --claim sign`) and asserts the exit code, the message, the file name,
that no output mentions a panic, and that nothing is left behind: for `solve` and `import`, neither `OUT` nor
its `.npy` siblings exist afterwards; for `verify`, the only file written is `REPORT`, whose
verdict is `error` (exit 2, with the message in its `error` field) or `refuted` (exit 1).

## The catalogue (%d cases in `bad/`: %d verify, %d solve, %d import; %d more made at test time)

| file | made by | command | exit | case: message (substring) |
|---|---|---|---|---|
| `good/di2d-51.cert.json` + `.npy` + `.policy.npy` | `hjrl solve certificates/problems/di2d-51.json` | `hjrl-verify` | 0 | the golden certificate: `verdict: verified` |
%s
%s

## Pending (no input of that kind exists yet)

| case | why pending |
|---|---|
%s
""" % (len(CASES), n_verify, len(CASES) - n_verify - n_import, n_import, len(RUNTIME), "\n".join(rows), "\n".join(runtime_rows),
       "\n".join("| %s | %s |" % p for p in PENDING))
    with open(os.path.join(ROOT, "certificates", "README.md"), "w") as f:
        f.write(readme)
    print("wrote %d cases (%d files) to %s" % (len(CASES), len(out), BAD))


if __name__ == "__main__":
    sys.exit(main())
