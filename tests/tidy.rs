//! Tidy checks: the architecture invariants of src/lib.rs, made executable.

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

/// The trusted files: src/format/**, src/verify/**, src/bin/hjrl-verify.rs.
fn trusted_files() -> Vec<PathBuf> {
    let mut v = Vec::new();
    rust_files(&root().join("src/format"), &mut v);
    rust_files(&root().join("src/verify"), &mut v);
    v.push(root().join("src/bin/hjrl-verify.rs"));
    v.sort();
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

/// The checker never uses producer code.
#[test]
fn trusted_code_does_not_import_the_solver() {
    for p in trusted_files() {
        let s = std::fs::read_to_string(&p).unwrap();
        for bad in ["crate::solve", "hjrl::solve", "crate::learn", "hjrl::learn"] {
            assert!(!s.contains(bad), "{} names {bad}", p.display());
        }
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
    let mut v = Vec::new();
    rust_files(&root().join("src"), &mut v);
    rust_files(&root().join("tests"), &mut v);
    for p in v {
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
    let mut v = Vec::new();
    rust_files(&root().join("src"), &mut v);
    rust_files(&root().join("tests"), &mut v);
    for p in v {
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
    let hash = hjrl::format::sha256_hex(&all);
    let note = std::fs::read_to_string(root().join("proofs-notes/TRUSTED_BASE.md")).unwrap();
    let line = format!("trusted-tree sha256: {hash}");
    assert!(
        note.contains(&line),
        "src/format, src/verify or src/bin/hjrl-verify.rs changed without touching \
         proofs-notes/TRUSTED_BASE.md: review the note, then set its last line to\n{line}"
    );
}
