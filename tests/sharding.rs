//! Sharded checking: `hjrl-verify CERT --shard I/N --partial P` for every I, then
//! `hjrl-verify combine`, gives the unsharded run's verdict and rows (all but `work`'s
//! timing-free text, which is equal too); combine refuses partials that do not belong
//! together; deploy/local.sh runs the whole thing.

use crate::util::*;
use std::path::{Path, PathBuf};

/// The rows of a JSON report (every field of every check).
fn rows(report: &Path) -> Vec<serde_json::Value> {
    read_json(report)["checks"].as_array().unwrap().clone()
}

/// Runs the N shards of `cert` with `flags`, writing `dir/tag.I.json`; returns the paths.
fn shards(cert: &Path, dir: &Path, tag: &str, n: u64, flags: &[&str]) -> Vec<PathBuf> {
    (0..n)
        .map(|i| {
            let part = dir.join(format!("{tag}.{i}.json"));
            let o = run(hjrl_verify()
                .arg(cert)
                .args(["--shard", &format!("{i}/{n}"), "--partial"])
                .arg(&part)
                .args(flags));
            assert_eq!(code(&o), 0, "shard {i}/{n}: {}", text(&o));
            part
        })
        .collect()
}

/// `combine` of `parts` with a JSON report at `dir/tag.report.json`; (exit code, rows).
fn combine(parts: &[PathBuf], dir: &Path, tag: &str) -> (i32, Vec<serde_json::Value>) {
    let report = dir.join(format!("{tag}.report.json"));
    let o = run(hjrl_verify()
        .arg("combine")
        .args(parts)
        .arg("--json")
        .arg(&report));
    (code(&o), rows(&report))
}

/// For N = 1, 2 and 7: combine's exit code and rows equal the unsharded run's.
fn sharded_equals_whole(cert: &Path, flags: &[&str]) -> i32 {
    let dir = cert.parent().unwrap();
    let whole = dir.join("whole.report.json");
    let o = run(hjrl_verify()
        .arg(cert)
        .arg("--json")
        .arg(&whole)
        .args(flags));
    let expected = rows(&whole);
    for n in [1u64, 2, 7] {
        let tag = format!("n{n}");
        let parts = shards(cert, dir, &tag, n, flags);
        let (c, got) = combine(&parts, dir, &tag);
        assert_eq!(c, code(&o), "N = {n}: exit code");
        assert_eq!(got.len(), expected.len(), "N = {n}: rows");
        for (g, e) in got.iter().zip(&expected) {
            assert_eq!(g, e, "N = {n}: row {}", e["name"]);
        }
    }
    code(&o)
}

#[test]
fn stage2_sharded_is_the_unsharded_run() {
    let dir = tempdir();
    let cert = solve(&preset("di2d-stage2"), dir.path(), "s2", &[]);
    assert_eq!(sharded_equals_whole(&cert, &[]), 0);
    // a refuted claim (a residual flag far below the proved bound) is refuted the same way
    assert_eq!(sharded_equals_whole(&cert, &["--max-residual", "1e-12"]), 1);
}

#[test]
fn stage1_finite_horizon_with_sign_sharded_is_the_unsharded_run() {
    let dir = tempdir();
    let cert = solve(&coarse_di(dir.path()), dir.path(), "s1", &[]);
    let r = read_json(&cert);
    assert!(r["claims"].get("max_sign_mismatches").is_some(), "{r}");
    sharded_equals_whole(&cert, &["--classify-all"]);
    // a zero tolerance that makes outside cells mismatch: the mismatch lists merge in order
    let c = sharded_equals_whole(
        &cert,
        &[
            "--classify-all",
            "--zero-tolerance",
            "0",
            "--max-sign-mismatches",
            "0",
        ],
    );
    let rows = rows(&cert.parent().unwrap().join("whole.report.json"));
    let sign = rows.iter().find(|r| r["name"] == "sign").unwrap();
    let mismatched = sign["cells"]["mismatched"].as_u64().unwrap();
    assert!(c == 1 && mismatched > 100, "{c}: {}", sign["proved"]);
}

#[test]
fn pdi4d_small_sharded_is_the_unsharded_run() {
    let dir = tempdir();
    let mut p = read_json(&preset("pdi4d"));
    for k in 0..4 {
        p["grid"]["axes"][k]["nodes"] = serde_json::json!(11);
    }
    let problem = dir.path().join("pdi4d-11.json");
    write_json(&problem, &p);
    let cert = solve(&problem, dir.path(), "p4", &[]);
    assert_eq!(sharded_equals_whole(&cert, &[]), 0);
}

#[test]
fn network_sharded_is_the_unsharded_run() {
    let dir = tempdir();
    let npz = dir.path().join("siren.npz");
    siren_npz(&npz, &[2, 16, 16, 1], 3);
    let cert = dir.path().join("net.cert.json");
    let o = run(python()
        .arg(root().join("scripts/export_siren.py"))
        .arg("--problem")
        .arg(preset("di2d-stage2"))
        .arg("--weights")
        .arg(&npz)
        .arg("--out")
        .arg(&cert));
    assert_eq!(code(&o), 0, "{}", text(&o));
    prove(&cert);
    sharded_equals_whole(&cert, &["--max-residual", "1"]);
}

#[test]
fn combine_refuses_partials_that_do_not_belong_together() {
    let dir = tempdir();
    let a = solve(&preset("di2d-stage2"), dir.path(), "a", &[]);
    let b = solve(&coarse_di(dir.path()), dir.path(), "b", &[]);
    let pa = shards(&a, dir.path(), "a", 3, &[]);
    let pb = shards(&b, dir.path(), "b", 3, &[]);
    let p2 = shards(&a, dir.path(), "a2", 2, &[]);
    let pz = shards(&a, dir.path(), "az", 3, &["--zero-tolerance", "0"]);
    let refused = |parts: Vec<&PathBuf>, says: &str| {
        let o = run(hjrl_verify().arg("combine").args(parts));
        let t = text(&o);
        assert_eq!(code(&o), 2, "{t}");
        assert!(t.contains(says), "expected `{says}` in: {t}");
    };
    refused(vec![&pa[0], &pa[1]], "missing shard(s) 2");
    refused(vec![&pa[0], &pa[1], &pa[1]], "shard 1 of 3 is given twice");
    refused(vec![&pa[0], &pa[1], &pb[2]], "certificate sha256");
    refused(vec![&pa[0], &pa[1], &p2[1]], "shard.count");
    refused(vec![&pa[0], &pa[1], &pz[2]], "options");
    // a partial that is not one, and a flag a shard does not take
    std::fs::write(dir.path().join("junk.json"), "{\"format\": 1}").unwrap();
    refused(vec![&dir.path().join("junk.json")], "junk.json");
    let o = run(hjrl_verify()
        .arg(&a)
        .args(["--shard", "3/3", "--partial"])
        .arg(dir.path().join("x.json")));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--shard"), "{}", text(&o));
    assert!(!dir.path().join("x.json").exists());
    let o = run(hjrl_verify()
        .arg(&a)
        .args(["--shard", "0/3", "--partial"])
        .arg(dir.path().join("x.json"))
        .arg("--json")
        .arg(dir.path().join("r.json")));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--json"), "{}", text(&o));
}

/// The local form of the deploy scripts (xargs -P) end to end, as a user runs it.
#[test]
fn deploy_local_runs_shards_and_combines() {
    let dir = tempdir();
    let cert = solve(&preset("di2d-stage2"), dir.path(), "s2", &[]);
    let out = dir.path().join("shards");
    let o = run(std::process::Command::new("bash")
        .arg(root().join("deploy/local.sh"))
        .arg(&cert)
        .arg("4")
        .arg(&out)
        .arg("2")
        .env("HJRL_VERIFY", hjrl_verify_bin()));
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(text(&o).contains("verdict: verified"), "{}", text(&o));
    let whole = dir.path().join("whole.json");
    run(hjrl_verify().arg(&cert).arg("--json").arg(&whole));
    assert_eq!(rows(&out.join("report.json")), rows(&whole));
}
