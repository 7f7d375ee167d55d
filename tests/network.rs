//! Network certificates written by `scripts/export_siren.py` from arrays made in Python.

use crate::util::*;
use std::path::Path;

/// A seeded 2-16-16-1 SIREN in the DeepReach key layout, saved as .npz by numpy.
fn siren_npz(dir: &Path) -> std::path::PathBuf {
    let npz = dir.join("siren.npz");
    let script = format!(
        "import numpy as np\n\
         rng = np.random.default_rng(3)\n\
         sizes = [2, 16, 16, 1]\n\
         d = {{}}\n\
         for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):\n\
         \x20   lim = 1 / a if i == 0 else np.sqrt(6 / a) / 30\n\
         \x20   d[f'net.net.{{i}}.0.weight'] = rng.uniform(-lim, lim, (b, a)).astype(np.float32)\n\
         \x20   d[f'net.net.{{i}}.0.bias'] = rng.uniform(-lim, lim, (b,)).astype(np.float32)\n\
         np.savez(r'{}', **d)\n",
        npz.display()
    );
    let o = run(python().arg("-c").arg(script));
    assert_eq!(code(&o), 0, "{}", text(&o));
    npz
}

fn export(dir: &Path, npz: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let cert = dir.join(format!("{name}.cert.json"));
    let o = run(python()
        .arg(root().join("scripts/export_siren.py"))
        .arg("--problem")
        .arg(preset("di2d-stage2"))
        .arg("--weights")
        .arg(npz)
        .arg("--out")
        .arg(&cert)
        .args(extra));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

#[test]
fn python_export_round_trips_and_verifies_its_modulus() {
    let dir = tempdir();
    let npz = siren_npz(dir.path());
    let cert = export(dir.path(), &npz, "net", &[]);
    let c = read_json(&cert);
    assert_eq!(c["value"]["kind"], "network");
    assert_eq!(c["value"]["layers"][0]["weight"], "net.net.0.0.weight");
    assert_eq!(c["value"]["layers"][2]["activation"], "identity");
    // [-2.5, 2.5] scaled to [-1, 1]: 0.4 exactly
    assert_eq!(c["value"]["input"]["scale"][0], "0.4");
    let o = run(hjrl_verify().arg(&cert));
    let t = text(&o);
    assert_eq!(code(&o), 0, "{t}");
    assert!(
        t.contains("a safetensors network 2-16-16-1 (337 parameters"),
        "{t}"
    );
    // a claim this version cannot check for networks: refused by name, exit 1
    let cert2 = export(
        dir.path(),
        &npz,
        "net2",
        &["--claim", "bellman_residual=0.1"],
    );
    let o = run(hjrl_verify().arg(&cert2));
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("not checked for network values"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_changed_weights_file_is_an_input_error() {
    let dir = tempdir();
    let npz = siren_npz(dir.path());
    let cert = export(dir.path(), &npz, "net", &[]);
    let st = dir.path().join("net.safetensors");
    let mut bytes = std::fs::read(&st).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0x40; // one weight changed
    std::fs::write(&st, &bytes).unwrap();
    let o = run(hjrl_verify().arg(&cert).arg("--quiet"));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(
        text(&o).contains("value.sha256: sha256 mismatch"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("net.safetensors"), "{}", text(&o));
}
