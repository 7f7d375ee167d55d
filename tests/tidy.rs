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

/// The paths `code` names after `root` (e.g. `crate::`), with grouped imports expanded:
/// `crate::{solve, verify::ival}` gives `solve` and `verify::ival`.
fn named_paths(code: &str, root: &str) -> Vec<String> {
    fn path_at(s: &[u8], mut i: usize, prefix: &str, out: &mut Vec<String>) -> usize {
        let start = i;
        while i < s.len() && (s[i].is_ascii_alphanumeric() || s[i] == b'_' || s[i] == b':') {
            i += 1;
        }
        let seg = String::from_utf8_lossy(&s[start..i]).to_string();
        let full = format!("{prefix}{seg}");
        if i < s.len() && s[i] == b'{' && (seg.is_empty() || seg.ends_with("::")) {
            // a group: each comma-separated entry at this level is a path of its own
            i += 1;
            loop {
                while i < s.len() && (s[i] == b' ' || s[i] == b'\n' || s[i] == b',') {
                    i += 1;
                }
                if i >= s.len() || s[i] == b'}' {
                    return i + 1;
                }
                let next = path_at(s, i, &full, out);
                i = next.max(i + 1);
                // skip `as name` and the like up to the next comma or brace
                while i < s.len() && s[i] != b',' && s[i] != b'}' {
                    i += 1;
                }
            }
        }
        out.push(full.trim_end_matches("::").to_string());
        i
    }
    let s = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find(root) {
        let at = from + k;
        let boundary = at == 0 || !(s[at - 1].is_ascii_alphanumeric() || s[at - 1] == b'_');
        from = at + root.len();
        if boundary {
            path_at(s, from, "", &mut out);
        }
    }
    out
}

/// The code of a file without its `//` comments (doc comments name modules in prose).
fn without_comments(s: &str) -> String {
    s.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The modules trusted code may name: the trusted tree itself, and the untrusted candidate
/// finders whose every output the checker re-checks (proofs-notes/TRUSTED_BASE.md); the
/// binary also draws pictures after the verdict.
const TRUSTED_MAY_NAME: &[&str] = &[
    "format",
    "verify",
    "search::witness",
    "search::direction",
    "search::lp",
];
const VERIFY_BINARY_MAY_NAME: &[&str] = &["experiment::plot"];

/// The checker never uses producer code: every module path a trusted file names is on an
/// allow-list (grouped imports such as `use crate::{solve, ..}` included).
#[test]
fn trusted_code_names_only_allowed_modules() {
    for p in trusted_files() {
        let code = without_comments(&std::fs::read_to_string(&p).unwrap());
        let binary = p.ends_with("bin/hjrl-verify.rs");
        let root = if binary { "hjrl::" } else { "crate::" };
        for path in named_paths(&code, root) {
            let ok = TRUSTED_MAY_NAME
                .iter()
                .chain(if binary { VERIFY_BINARY_MAY_NAME } else { &[] })
                .any(|m| path == *m || path.starts_with(&format!("{m}::")));
            assert!(
                ok,
                "{} names {root}{path}, not on the allow-list",
                p.display()
            );
        }
    }
}

#[test]
fn the_module_scan_sees_grouped_imports() {
    let paths = named_paths("use crate::{solve, verify::{ival, exact as e}};", "crate::");
    assert_eq!(paths, ["solve", "verify::ival", "verify::exact"]);
    assert_eq!(
        named_paths("x = crate::solve::f(); mycrate::y", "crate::"),
        ["solve::f"]
    );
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
    // what the verdict also rests on: inari's and every other crate's exact version, and the
    // target-cpu flag inari needs
    for rel in ["Cargo.lock", ".cargo/config.toml"] {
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
        "src/format, src/verify, src/bin/hjrl-verify.rs, Cargo.lock or .cargo/config.toml changed without touching \
         proofs-notes/TRUSTED_BASE.md: review the note, then set its last line to\n{line}"
    );
}
