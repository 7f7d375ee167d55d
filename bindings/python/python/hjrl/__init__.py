"""hjrl: Hamilton-Jacobi reachability certificates, from Python.

    import hjrl
    cert = hjrl.export_siren(model, "problem.json", "out/net.cert.json")   # writes + proves
    report = hjrl.verify(cert)                                             # the checker
    assert report["verdict"] == "verified", report

`verify` runs hjrl's trusted checker (the library behind `hjrl-verify`) in this process and
returns its JSON report (`hjrl/report/v1`) as a dict; `prove` writes a certificate's hints
(`hjrl prove`); `export_siren` writes a certificate for a SIREN value network given as a live
PyTorch module or its state_dict (DeepReach layout) and proves it.
"""

import json
import re

from . import _hjrl

__all__ = ["verify", "prove", "export_siren"]


def _flag(name):
    return "--" + name.replace("_", "-")


def verify(cert_path, **options):
    """The checker's report on `cert_path` as a dict (keys `verdict`: "verified", "refuted"
    or "error", `checks`, `inputs`, ...). Keyword options are `hjrl-verify`'s flags:
    `max_residual=0.05` is `--max-residual 0.05`, `allow_undecided=True` is
    `--allow-undecided`, `threads=2` is `--threads 2`. Unknown options raise ValueError."""
    args = []
    for name, value in options.items():
        if value is True:
            args.append(_flag(name))
        elif value is False or value is None:
            continue
        else:
            args += [_flag(name), str(value)]
    return json.loads(_hjrl.verify_json(str(cert_path), args))


def prove(cert_path, tighten=False, sign_depth=None):
    """`hjrl prove`: writes the certificate's hints; returns the hint files written."""
    return _hjrl.prove(str(cert_path), tighten, sign_depth)


def _order_key(name):
    return [int(t) if t.isdigit() else t for t in name.split(".")]


def _array(t):
    import numpy as np

    if hasattr(t, "detach"):  # a torch.Tensor
        t = t.detach().cpu().numpy()
    return np.asarray(t)


def export_siren(module_or_state_dict, problem, out, w0=30.0, claims=None, input_scale=None,
                 input_offset=None, prove=True):
    """Writes OUT (DIR/NAME.cert.json) and DIR/NAME.safetensors for a SIREN value network and,
    unless `prove=False`, proves it. The layers are the `*.weight` tensors in the order of
    their numeric path (DeepReach: `net.net.0.0.weight`, `net.net.1.0.weight`, ...), each
    with the `*.bias` of the same prefix; every layer but the last is sin(w0 (W z + b)), the
    last is linear. `claims`: "NAME=VALUE" strings (with none, the certificate claims what
    the checker proves); `input_scale`/`input_offset`: the map z = scale x + offset as
    decimal strings (default: the identity). Returns the certificate's path."""
    import numpy as np

    sd = module_or_state_dict
    if hasattr(sd, "state_dict"):
        sd = sd.state_dict()
    weights = sorted((k for k in sd if k.endswith(".weight")), key=_order_key)
    if not weights:
        raise ValueError("no `*.weight` tensors in the state_dict")
    layers = []
    for i, name in enumerate(weights):
        w = _array(sd[name])
        if w.ndim != 2:
            raise ValueError(f"{name}: shape {w.shape}, not a matrix")
        bname = re.sub(r"weight$", "bias", name)
        b = _array(sd[bname]).ravel() if bname in sd else None
        f32 = w.dtype == np.float32 and (b is None or b.dtype == np.float32)
        layers.append((int(w.shape[0]), int(w.shape[1]),
                       w.astype(np.float64).ravel().tolist(),
                       None if b is None else b.astype(np.float64).tolist(),
                       bool(f32), i < len(weights) - 1))
    as_str = lambda v: None if v is None else [str(x) for x in v]  # noqa: E731
    return _hjrl.write_network(str(problem), str(out), layers, float(w0), list(claims or []),
                               as_str(input_scale), as_str(input_offset), prove)
