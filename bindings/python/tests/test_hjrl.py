"""The hjrl wheel: verify in process, prove, export a SIREN given as a module with a
state_dict (a stand-in for a torch.nn.Module: the arrays are numpy, the keys DeepReach's)."""
import os
import pathlib

import numpy as np
import pytest

import hjrl

ROOT = pathlib.Path(__file__).resolve().parents[3]
STAGE2 = ROOT / "certificates" / "problems" / "di2d-stage2.json"
GOLDEN = ROOT / "certificates" / "good" / "di2d-51.cert.json"


class Module:
    """What export_siren reads of a torch.nn.Module: state_dict()."""

    def __init__(self, seed=0, w0=30.0):
        rng = np.random.default_rng(seed)
        sizes = [2, 16, 16, 1]
        self.sd = {}
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
            lim = 1 / a if i == 0 else np.sqrt(6 / a) / w0
            self.sd[f"net.net.{i}.0.weight"] = rng.uniform(-lim, lim, (b, a)).astype(np.float32)
            self.sd[f"net.net.{i}.0.bias"] = rng.uniform(-lim, lim, (b,)).astype(np.float32)

    def state_dict(self):
        return self.sd


def test_golden_certificate_verifies_in_process():
    r = hjrl.verify(GOLDEN)
    assert r["verdict"] == "verified", r
    assert any(c["name"] == "bellman_residual" and c["status"] == "pass" for c in r["checks"])


def test_a_cli_threshold_can_refute():
    r = hjrl.verify(GOLDEN, max_residual="1e-12")
    assert r["verdict"] == "refuted", r


def test_bad_input_is_an_error_report_and_bad_options_raise(tmp_path):
    r = hjrl.verify(tmp_path / "missing.cert.json")
    assert r["verdict"] == "error" and "missing.cert.json" in r["error"], r
    with pytest.raises(ValueError):
        hjrl.verify(GOLDEN, no_such_flag=1)


def test_export_prove_verify_in_three_lines(tmp_path):
    cert = hjrl.export_siren(Module(w0=2.0), STAGE2, tmp_path / "net.cert.json", w0=2.0,
                             input_scale=["0.5", "0.5"])
    r = hjrl.verify(cert)
    assert r["verdict"] == "verified", r
    names = {c["name"] for c in r["checks"]}
    assert {"bellman_residual", "lipschitz", "hjb_residual"} <= names
    assert os.path.exists(tmp_path / "net.safetensors")


def test_a_false_claim_is_refuted(tmp_path):
    cert = hjrl.export_siren(Module(), STAGE2, tmp_path / "f.cert.json",
                             claims=["bellman_residual=1e-9"], prove=False)
    hjrl.prove(cert)
    assert hjrl.verify(cert)["verdict"] == "refuted"
