//! Tidy checks: the architecture invariants, made executable. (That the checker never uses
//! producer code is Cargo's to enforce now: crates/hjrl-check/tests/dependencies.rs.)

use crate::util::root;
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The trusted crate's source files (crates/hjrl-check/src/**), in path order.
fn trusted_files() -> Vec<PathBuf> {
    let mut v = Vec::new();
    rust_files(&root().join("crates/hjrl-check/src"), &mut v);
    v.sort();
    v
}

/// Every Rust file of the workspace: the producer crate, the member crates, the tests.
fn workspace_files() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for dir in ["src", "tests", "benches", "crates"] {
        rust_files(&root().join(dir), &mut v);
    }
    v
}

/// The code of a file before its `#[cfg(test)]` module.
fn non_test_code(p: &Path) -> String {
    let s = std::fs::read_to_string(p).unwrap();
    match s.find("#[cfg(test)]") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

/// No float transcendental or narrowing cast in the trusted path outside the interval
/// wrapper (clippy's float_arithmetic lint, denied in src/verify, does not see method calls).
#[test]
fn no_float_methods_in_trusted_code() {
    for p in trusted_files() {
        if p.ends_with("verify/ival.rs") {
            continue;
        }
        let s = non_test_code(&p);
        for bad in [
            "f64::exp", ".exp(", ".ln(", ".powi(", ".powf(", "as f32", ".sin(", ".cos(",
        ] {
            assert!(!s.contains(bad), "{} contains {bad}", p.display());
        }
    }
}

/// Every source file says what it is in its first line.
#[test]
fn every_source_file_starts_with_a_module_doc() {
    for p in workspace_files() {
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(
            s.starts_with("//!"),
            "{} does not start with a //! doc comment",
            p.display()
        );
    }
}

/// No test that can only pass by panicking, and none switched off.
#[test]
fn no_should_panic_or_ignore() {
    for p in workspace_files() {
        if p.ends_with("tests/tidy.rs") {
            continue;
        }
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(!s.contains("#[should_panic"), "{}", p.display());
        assert!(!s.contains("#[ignore"), "{}", p.display());
    }
}

/// proofs-notes/TRUSTED_BASE.md ends with the sha256 of the trusted tree, so a change to
/// trusted code cannot land without a visible edit to the note.
#[test]
fn trusted_base_hash_lock() {
    let mut all = Vec::new();
    for p in trusted_files() {
        let rel = p
            .strip_prefix(root())
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        all.extend_from_slice(rel.as_bytes());
        all.push(0);
        all.extend_from_slice(&std::fs::read(&p).unwrap());
        all.push(0);
    }
    // what the verdict also rests on: the trusted crate's manifest, inari's and every other
    // crate's exact version, and the target-cpu flag inari needs
    for rel in [
        "crates/hjrl-check/Cargo.toml",
        "Cargo.lock",
        ".cargo/config.toml",
    ] {
        all.extend_from_slice(rel.as_bytes());
        all.push(0);
        all.extend_from_slice(&std::fs::read(root().join(rel)).unwrap());
        all.push(0);
    }
    let hash = hjrl::format::sha256_hex(&all);
    let note = std::fs::read_to_string(root().join("proofs-notes/TRUSTED_BASE.md")).unwrap();
    let line = format!("trusted-tree sha256: {hash}");
    assert!(
        note.contains(&line),
        "crates/hjrl-check (sources or manifest), Cargo.lock or .cargo/config.toml changed without touching \
         proofs-notes/TRUSTED_BASE.md: review the note, then set its last line to\n{line}"
    );
}
