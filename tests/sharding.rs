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

/// A seeded 2-16-16-1 SIREN on the Stage II problem, exported by scripts/export_siren.py
/// (no hints yet).
fn exported_siren(dir: &Path) -> PathBuf {
    let npz = dir.join("siren.npz");
    siren_npz(&npz, &[2, 16, 16, 1], 3);
    let cert = dir.join("net.cert.json");
    let o = run(python()
        .arg(root().join("scripts/export_siren.py"))
        .arg("--problem")
        .arg(preset("di2d-stage2"))
        .arg("--weights")
        .arg(&npz)
        .arg("--out")
        .arg(&cert));
    assert_eq!(code(&o), 0, "{}", text(&o));
    cert
}

#[test]
fn network_sharded_is_the_unsharded_run() {
    let dir = tempdir();
    let cert = exported_siren(dir.path());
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
    // partials edited by hand: an index outside the grid is refused before judging, and
    // huge counts saturate instead of overflowing (no panic: exit 2 or a verdict)
    let mut bad = read_json(&pa[1]);
    bad["measured"]["grid"]["residual"]["node"] = serde_json::json!(u64::MAX);
    let forged = dir.path().join("forged.json");
    write_json(&forged, &bad);
    refused(vec![&pa[0], &forged, &pa[2]], "do not fit the certificate");
    let mut big = read_json(&pa[0]);
    big["measured"]["grid"]["residual"]["structure"]["feet"] = serde_json::json!(u64::MAX);
    big["measured"]["grid"]["sign"]["area"] = serde_json::json!([u64::MAX, u64::MAX, 1]);
    let huge = dir.path().join("huge.json");
    write_json(&huge, &big);
    let o = run(hjrl_verify().arg("combine").args([&huge, &pa[1], &pa[2]]));
    assert!(matches!(code(&o), 0..=2), "{}", text(&o));
    assert!(!text(&o).contains("panicked"), "{}", text(&o));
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

/// `hjrl prove --shard I/N --partial` on every shard, then `hjrl prove --merge`.
fn prove_sharded(cert: &Path, n: u64) {
    let dir = cert.parent().unwrap();
    let manifests: Vec<PathBuf> = (0..n)
        .map(|i| {
            let out = dir.join(format!("proof.{i}.json"));
            let o = run(hjrl()
                .arg("prove")
                .arg(cert)
                .args(["--quiet", "--shard", &format!("{i}/{n}"), "--partial"])
                .arg(&out));
            assert_eq!(code(&o), 0, "{}", text(&o));
            out
        })
        .collect();
    let o = run(hjrl()
        .arg("prove")
        .arg(cert)
        .arg("--quiet")
        .arg("--merge")
        .args(&manifests));
    assert_eq!(code(&o), 0, "{}", text(&o));
}

/// Each cell's sign proofs are found alone: the merged hint and certificate are byte for
/// byte those of the unsharded `hjrl prove`, for a grid with inside and outside cells.
#[test]
fn sharded_prove_writes_the_unsharded_sign_hint() {
    let dir = tempdir();
    let whole = solve(&coarse_di(dir.path()), dir.path(), "c", &[]);
    let shards = dir.path().join("sharded");
    std::fs::create_dir(&shards).unwrap();
    for f in ["c.cert.json", "c.npy", "c.policy.npy"] {
        std::fs::copy(dir.path().join(f), shards.join(f)).unwrap();
    }
    let cert = shards.join("c.cert.json");
    // the copy's hint is removed first: the merge must write it
    std::fs::remove_file(dir.path().join("c.sign.hint")).ok();
    prove(&whole);
    prove_sharded(&cert, 4);
    assert_eq!(
        std::fs::read(dir.path().join("c.sign.hint")).unwrap(),
        std::fs::read(shards.join("c.sign.hint")).unwrap()
    );
    assert_eq!(read_json(&whole), read_json(&cert));
    // (this coarse Euler grid is refuted by sign either way: the same verdict)
    let a = run(hjrl_verify().arg(&whole));
    let b = run(hjrl_verify().arg(&cert));
    assert_eq!(code(&a), code(&b), "{}", text(&b));
}

/// A network's box searches run per slice: the merged partitions differ from one search
/// but are complete hints; every network check is proved from them.
#[test]
fn sharded_prove_of_a_network_gives_complete_hints() {
    let dir = tempdir();
    let cert = exported_siren(dir.path());
    prove_sharded(&cert, 3);
    let report = dir.path().join("r.json");
    let o = run(hjrl_verify()
        .arg(&cert)
        .args(["--max-residual", "1", "--json"])
        .arg(&report));
    assert_eq!(code(&o), 0, "{}", text(&o));
    for name in ["bellman_residual", "lipschitz", "hjb_residual"] {
        let r = rows(&report);
        let row = r.iter().find(|r| r["name"] == name).unwrap();
        assert_eq!(row["status"], "pass", "{row}");
    }
    // a missing shard is refused, naming the flag
    let o = run(hjrl()
        .arg("prove")
        .arg(&cert)
        .arg("--merge")
        .arg(dir.path().join("proof.0.json")));
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("--merge"), "{}", text(&o));
}

/// `hjrl experiment scaling --quick`: every family, size and phase measured as a process,
/// the table, the fits and both plots written.
#[test]
fn scaling_experiment_writes_its_table_and_plots() {
    let dir = tempdir();
    let out = dir.path().join("scaling");
    let o = run(hjrl()
        .args(["experiment", "scaling", "--quick", "--out"])
        .arg(&out));
    assert_eq!(code(&o), 0, "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("scaling.csv")).unwrap();
    // 2D at 3 sizes, 4D and 6D at 2, three phases each
    assert_eq!(csv.lines().count(), 1 + 7 * 3, "{csv}");
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert!(f[4].parse::<f64>().unwrap() > 0.0, "{line}");
        assert!(["0", "1"].contains(&f[6]), "{line}");
    }
    let md = std::fs::read_to_string(out.join("scaling.md")).unwrap();
    assert!(md.contains("| 6D | verify |"), "{md}");
    for png in ["scaling_time.png", "scaling_memory.png"] {
        assert!(
            std::fs::metadata(out.join(png)).unwrap().len() > 1000,
            "{png}"
        );
    }
}
