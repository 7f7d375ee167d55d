//! The trust boundary, enforced by the build: the crates `hjrl-check` compiles (normal and
//! build dependencies, resolved by Cargo for x86_64 Linux, the one target the checker is
//! built for) are exactly the allow-list in proofs-notes/TRUSTED_BASE.md, and none of the
//! producers' crates (candle, clarabel, plotters) is among them.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

const TARGET: &str = "x86_64-unknown-linux-gnu";

/// The crates in the fenced block after the heading `## Dependency allow-list`.
fn allow_list() -> BTreeSet<String> {
    let note = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proofs-notes/TRUSTED_BASE.md");
    let text = std::fs::read_to_string(&note).expect("proofs-notes/TRUSTED_BASE.md");
    let after = text
        .split_once("## Dependency allow-list")
        .expect("TRUSTED_BASE.md has a `## Dependency allow-list` section")
        .1;
    let block = after
        .split("```")
        .nth(1)
        .expect("a fenced block of crate names");
    block.split_whitespace().map(str::to_string).collect()
}

/// Names of the packages `cargo build -p hjrl-check` compiles: `cargo tree` of the package
/// alone (its own features, not the workspace's union, so the `schema` feature the producer
/// turns on is not counted), normal and build edges.
fn resolved_tree() -> BTreeSet<String> {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "-p",
            "hjrl-check",
            "-e",
            "normal,build",
            "--prefix",
            "none",
        ])
        .args(["--format", "{p}", "--target", TARGET])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

#[test]
fn the_trusted_crate_compiles_exactly_the_allow_listed_crates() {
    let (allowed, tree) = (allow_list(), resolved_tree());
    let extra: Vec<_> = tree.difference(&allowed).collect();
    let stale: Vec<_> = allowed.difference(&tree).collect();
    assert!(
        extra.is_empty(),
        "hjrl-check now compiles crates that are not on the allow-list in \
         proofs-notes/TRUSTED_BASE.md: {extra:?} (review them, then add them there)"
    );
    assert!(
        stale.is_empty(),
        "the allow-list names crates hjrl-check no longer compiles: {stale:?} (remove them)"
    );
    for producer in [
        "candle-core",
        "candle-nn",
        "clarabel",
        "plotters",
        "hjrl",
        "hjrl-lp",
    ] {
        assert!(!tree.contains(producer), "hjrl-check compiles {producer}");
    }
}
