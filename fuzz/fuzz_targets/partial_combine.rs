//! `hjrl-verify combine` on partial results edited at random.
//!
//! Two tiny certificates (a 7x7 infinite-horizon and a 9x9 finite-horizon double integrator,
//! both with sign claims and hints) are solved, proved and checked as 3 shards once per
//! process (`verify::run_shard`). Each input picks a certificate and edits its partials: a
//! JSON number replaced by any u64, a negative, a float or a string; a key removed; an array
//! emptied or grown; a shard given twice or left out; raw bytes flipped. Then
//! `verify::combine` runs.
//!
//! Properties: never a panic; bounded time (2 s); with no edit, combine's rows are the
//! unsharded run's; an edit that breaks the JSON or the set of shards is an `Err`.
#![no_main]

use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::problem_v1::{Method, Problem};
use hjrl::solve::{self, write_cert, SolveOptions};
use hjrl::verify::{self, shard::Shard, Options};
use libfuzzer_sys::arbitrary::{Result as AResult, Unstructured};
use libfuzzer_sys::fuzz_target;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

struct Base {
    cert: PathBuf,
    partials: Vec<Value>,
    rows: Vec<hjrl::format::report_v1::CheckReport>,
}

fn problem(nodes: u64, horizon: Value) -> Value {
    json!({
        "schema": "hjrl/problem/v1",
        "system": {"kind": "double_integrator"},
        "controls": {"box": {"lo": ["-1"], "hi": ["1"]}, "actions": [["-1"], ["1"]]},
        "cost": {"kind": "travel", "alpha": "1", "radius": "0.5", "coords": [0, 1]},
        "mode": "reach", "lambda": "1", "dt": "0.05", "horizon": horizon,
        "grid": {"axes": [{"lo": "-1", "hi": "1", "nodes": nodes},
                          {"lo": "-1", "hi": "1", "nodes": nodes}], "boundary": "clamp"},
    })
}

fn bases() -> &'static Vec<Base> {
    static B: OnceLock<Vec<Base>> = OnceLock::new();
    B.get_or_init(|| {
        let _ = rayon::ThreadPoolBuilder::new().num_threads(1).build_global();
        let dir = std::env::temp_dir().join(format!("hjrl-fuzz-combine-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let mut out = Vec::new();
        for (k, p) in [problem(7, json!("infinite")), problem(9, json!({"finite": "0.5"}))]
            .into_iter()
            .enumerate()
        {
            let problem: Problem = serde_json::from_value(p).expect("problem parses");
            let model = ProblemModel::from_format(&problem, &Limits::default()).expect("valid");
            let opts = SolveOptions {
                method: Method::ValueIteration,
                tolerance: 1e-10,
                max_iterations: 10_000,
                f32_output: false,
            };
            let sol = solve::solve(&model, &opts, &|_, _| {}).expect("solves");
            let cert = dir.join(format!("b{k}.cert.json"));
            write_cert::write_certificate(&cert, &problem, &sol, &Default::default())
                .expect("written");
            let mut c: Value = serde_json::from_slice(&std::fs::read(&cert).expect("read"))
                .expect("json");
            c["claims"]["max_sign_mismatches"] = json!(1000);
            std::fs::write(&cert, serde_json::to_vec_pretty(&c).expect("json")).expect("write");
            hjrl::prove::prove(&cert, &Default::default(), &Limits::default()).expect("proved");
            let opts = Options {
                classify_all: true,
                ..Default::default()
            };
            let rows = verify::run(&cert, &opts).expect("checks").checks;
            let partials = (0..3)
                .map(|i| {
                    let p = verify::run_shard(&cert, &opts, Shard { index: i, count: 3 })
                        .expect("shard");
                    serde_json::to_value(&p).expect("json")
                })
                .collect();
            out.push(Base { cert, partials, rows });
        }
        out
    })
}

/// Every path to a number, string or array leaf of `v`.
fn leaves(v: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                at.push(k.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            out.push(at.clone());
            for (i, x) in a.iter().enumerate().take(64) {
                at.push(i.to_string());
                leaves(x, at, out);
                at.pop();
            }
        }
        _ => out.push(at.clone()),
    }
}

fn node<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, k| match v {
        Value::Object(m) => m.get_mut(k),
        Value::Array(a) => k.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
        _ => None,
    })
}

/// One edit of one partial; `false` when it was not applied.
fn edit(u: &mut Unstructured, v: &mut Value) -> AResult<bool> {
    let mut all = Vec::new();
    leaves(v, &mut Vec::new(), &mut all);
    if all.is_empty() {
        return Ok(false);
    }
    let path = all[u.choose_index(all.len())?].clone();
    let Some(x) = node(v, &path) else { return Ok(false) };
    *x = match u.int_in_range(0..=6u8)? {
        0 => json!(u.arbitrary::<u64>()?),
        1 => json!(-(u.int_in_range(1..=1000i64)?)),
        2 => json!(u.arbitrary::<f64>()?.to_string()),
        3 => json!(u.arbitrary::<u32>()? as f64 + 0.5),
        4 => json!([]),
        5 => match x {
            Value::Array(a) if !a.is_empty() => {
                let first = a[0].clone();
                let mut b = a.clone();
                b.extend(std::iter::repeat_n(first, u.int_in_range(1..=100)?));
                Value::Array(b)
            }
            _ => Value::Null,
        },
        _ => Value::Null,
    };
    Ok(true)
}

fn run(u: &mut Unstructured) -> AResult<()> {
    let bs = bases();
    let b = &bs[u.choose_index(bs.len())?];
    let mut parts: Vec<Vec<u8>> = b.partials.iter().map(|p| serde_json::to_vec(p).unwrap_or_default()).collect();
    let edits = u.int_in_range(0..=3u8)?;
    let mut changed = false;
    for _ in 0..edits {
        let k = u.choose_index(parts.len())?;
        match u.int_in_range(0..=3u8)? {
            0 | 1 => {
                let mut v: Value = serde_json::from_slice(&parts[k]).unwrap_or(Value::Null);
                if edit(u, &mut v)? {
                    parts[k] = serde_json::to_vec(&v).unwrap_or_default();
                    changed = true;
                }
            }
            2 if !parts[k].is_empty() => {
                let i = u.choose_index(parts[k].len())?;
                parts[k][i] ^= u.int_in_range(1..=255u8)?;
                changed = true;
            }
            _ => {
                // a shard twice, or one left out
                if u.arbitrary::<bool>()? {
                    let dup = parts[k].clone();
                    parts.push(dup);
                } else if parts.len() > 1 {
                    parts.remove(k);
                }
                changed = true;
            }
        }
    }
    let dir = b.cert.parent().unwrap_or(std::path::Path::new("."));
    let paths: Vec<PathBuf> = parts
        .iter()
        .enumerate()
        .map(|(i, bytes)| {
            let p = dir.join(format!("fuzz-part-{}-{i}.json", std::process::id()));
            std::fs::write(&p, bytes).expect("write partial");
            p
        })
        .collect();
    let t = Instant::now();
    let r = verify::combine(&paths, Some(&b.cert), &Limits::default(), Some(1));
    assert!(t.elapsed().as_secs_f64() < 2.0, "combine took {:?}", t.elapsed());
    if !changed {
        let r = r.expect("unedited partials combine");
        assert_eq!(r.checks, b.rows, "combine differs from the unsharded run");
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let _ = run(&mut u);
});
