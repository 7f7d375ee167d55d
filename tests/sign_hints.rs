//! `hints.sign` through the real binaries: `hjrl solve` writes the hint (`hjrl prove`), the
//! checker checks it as given with the same counts as its own search, and every mutated hint
//! is rejected (the claim fails, exit 1) or only weakens what is proved.

use crate::util::*;
use hjrl::format::sign_hint::{self, SignHint, INSIDE, SPLIT, UNDECIDED};
use serde_json::json;
use std::path::{Path, PathBuf};

/// The coarse finite-horizon double integrator of the sign tests (40 x 40 cells).
fn problem(dir: &Path) -> PathBuf {
    coarse_di(dir)
}

/// The coarse grid's value is not zero on every outside cell (numerical diffusion): the claim
/// allows that, so that the counts cover every cell.
const LOOSE: &[&str] = &["--max-sign-mismatches", "100000"];

/// The row without its mismatch list, for messages.
fn short(row: &serde_json::Value) -> String {
    let mut r = row.clone();
    r.as_object_mut().map(|o| o.remove("mismatches"));
    let s = r.to_string();
    s[..s.len().min(1500)].to_string()
}

/// (exit code, the sign row) of `hjrl-verify CERT --json`.
fn sign_row(cert: &Path) -> (i32, serde_json::Value) {
    let report = cert.with_extension("report.json");
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--quiet")
        .arg("--json")
        .arg(&report));
    let r = read_json(&report);
    let row = r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "sign")
        .cloned()
        .unwrap_or_else(|| panic!("no sign row: {}", text(&o)));
    (code(&o), row)
}

/// The certificate's hint file.
fn hint_path(cert: &Path) -> PathBuf {
    let c = read_json(cert);
    let name = c["hints"]["sign"]["path"].as_str().expect("hints.sign");
    cert.parent().unwrap().join(name)
}

/// Writes `h` as the certificate's hint and rebinds its sha256.
fn replace_hint(cert: &Path, bytes: &[u8]) {
    std::fs::write(hint_path(cert), bytes).unwrap();
    let mut c = read_json(cert);
    c["hints"]["sign"]["sha256"] = json!(hjrl::format::sha256_hex(bytes));
    write_json(cert, &c);
}

/// Per cell: (first token, first witness word) of a 2D hint, walked in preorder.
fn cell_starts(h: &SignHint) -> Vec<(usize, usize)> {
    let (mut t, mut w, mut out) = (0usize, 0usize, Vec::new());
    for _ in 0..h.cells {
        out.push((t, w));
        let mut pending = 1u64;
        while pending > 0 {
            pending -= 1;
            let tok = h.tokens[t];
            t += 1;
            if tok == SPLIT {
                pending += 4;
            } else if tok == INSIDE {
                w += 1 + h.words[w] as usize;
            }
        }
    }
    out
}

#[test]
fn a_solved_certificate_is_checked_from_its_hint_with_the_searchs_counts() {
    let dir = tempdir();
    let p = problem(dir.path());
    let hinted = solve(&p, dir.path(), "hinted", LOOSE);
    let searched = solve(
        &p,
        dir.path(),
        "searched",
        &[LOOSE, &["--no-prove"]].concat(),
    );
    assert!(read_json(&searched)["hints"].get("sign").is_none());
    let (c1, r1) = sign_row(&hinted);
    // without the hint the sign claims fail: the checker never searches
    let (c2, r2) = sign_row(&searched);
    assert_eq!((c1, c2), (0, 1), "{} {}", short(&r1), short(&r2));
    assert!(
        r2["detail"].as_str().unwrap().contains("has no hints.sign"),
        "{}",
        short(&r2)
    );
    assert!(
        r1["cells"]["inside"].as_u64().unwrap() > 0,
        "{}",
        short(&r1)
    );
    assert!(
        r1["cells"]["outside"].as_u64().unwrap() > 0,
        "{}",
        short(&r1)
    );
    assert!(r1["detail"]
        .as_str()
        .unwrap()
        .contains("proofs from hints.sign"));
    // the verdict and the numbers do not depend on the threads
    let report = |threads: &str| {
        let path = dir.path().join(format!("t{threads}.json"));
        let o = run(hjrl_verify()
            .arg(&hinted)
            .args(["--quiet", "--threads", threads, "--json"])
            .arg(&path));
        assert_eq!(code(&o), 0, "{}", text(&o));
        let mut r = read_json(&path);
        r.as_object_mut().unwrap().remove("elapsed_s");
        r
    };
    assert_eq!(report("1"), report("2"), "--threads 1 and 2 differ");
    // `hjrl prove` on the unhinted certificate writes the same hint bytes, which verify
    // with the same counts
    let o = run(hjrl().arg("prove").arg(&searched));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert_eq!(
        std::fs::read(hint_path(&searched)).unwrap(),
        std::fs::read(hint_path(&hinted)).unwrap()
    );
    let (c2, r2) = sign_row(&searched);
    assert_eq!(c2, 0, "{}", short(&r2));
    assert_eq!(r1["cells"], r2["cells"]);
}

#[test]
fn a_mutated_hint_is_rejected_or_only_weakens_the_proof() {
    let dir = tempdir();
    let cert = solve(&problem(dir.path()), dir.path(), "c", LOOSE);
    let good = std::fs::read(hint_path(&cert)).unwrap();
    let h = sign_hint::parse(&good).unwrap();
    let starts = cell_starts(&h);
    let (_, base) = sign_row(&cert);
    let base_inside = base["cells"]["inside"].as_u64().unwrap();
    // the first cell proved inside by one witness at level 0
    let (cell, (t, w)) = starts
        .iter()
        .copied()
        .enumerate()
        .find(|&(_, (t, _))| h.tokens[t] == INSIDE)
        .expect("a cell proved inside at level 0");
    let rejected = |name: &str, bytes: Vec<u8>| {
        replace_hint(&cert, &bytes);
        let (code, row) = sign_row(&cert);
        assert_eq!(code, 1, "{name}: {}", short(&row));
        assert_eq!(row["status"], "fail", "{name}: {}", short(&row));
        let d = row["detail"].as_str().unwrap();
        assert!(d.contains("hints.sign is rejected"), "{name}: {d}");
    };
    // a witness one step short does not reach the target
    let mut m = h.clone();
    let r = m.words[w] as usize;
    m.words[w + r] -= 1;
    rejected("shortened witness", sign_hint::encode(&m));
    // an inside leaf relabelled outside: no outside proof holds (and its record is orphaned)
    let mut m = h.clone();
    m.tokens[t] = sign_hint::OUTSIDE;
    rejected("inside relabelled outside", sign_hint::encode(&m));
    // a hint for another grid
    let mut m = h.clone();
    m.cells += 1;
    rejected("cell count", sign_hint::encode(&m));
    // bytes cut off
    rejected("truncated", good[..good.len() - 4].to_vec());
    // an undecided leaf claimed inside with the witness of another cell
    if let Some(u) = h.tokens.iter().position(|&x| x == UNDECIDED) {
        let mut m = h.clone();
        m.tokens[u] = INSIDE;
        rejected("undecided relabelled inside", sign_hint::encode(&m));
        // a covered leaf (token 4) exists only for the unicycle systems: the shape check
        // refuses it here, whatever its record
        let mut m = h.clone();
        m.tokens[u] = sign_hint::COVERED;
        rejected("covered leaf in a linear hint", sign_hint::encode(&m));
    }
    // weakening: the inside leaf made undecided (its record removed) decides one cell less
    // than the claimed min_sign_inside_cells that `hjrl prove` wrote: the claim fails
    let mut m = h.clone();
    m.tokens[t] = UNDECIDED;
    let r = m.words[w] as usize;
    m.words.drain(w..w + 1 + r);
    replace_hint(&cert, &sign_hint::encode(&m));
    let (code, row) = sign_row(&cert);
    assert_eq!(code, 1, "{}", short(&row));
    let d = row["detail"].as_str().unwrap();
    assert!(d.contains("below the claimed min_sign_inside_cells"), "{d}");
    // without that claim the weaker hint verifies, with one inside cell fewer
    let original = read_json(&cert);
    let mut j = original.clone();
    j["claims"]
        .as_object_mut()
        .unwrap()
        .remove("min_sign_inside_cells");
    write_json(&cert, &j);
    let (code, row) = sign_row(&cert);
    assert_eq!(code, 0, "{}", short(&row));
    let inside = row["cells"]["inside"].as_u64().unwrap();
    assert_eq!(inside, base_inside - 1, "cell {cell}: {}", short(&row));
    // the good hint and claims again: verified as at first
    write_json(&cert, &original);
    replace_hint(&cert, &good);
    assert_eq!(sign_row(&cert).0, 0);
}
