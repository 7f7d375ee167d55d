//! Writes a solution as a `hjrl/cert/v1` certificate with its `.npy` files, atomically.
//!
//! Each file is written to a temporary file in the target folder and renamed into place;
//! the certificate is renamed last, so an interrupted run never leaves a certificate that
//! points at missing or half-written data.

use super::Solution;
use crate::format::cert_v1::{
    Certificate, Claims, FileRef, Hints, ValueKind, ValueRef, CERT_SCHEMA,
};
use crate::format::decimal::Dec;
use crate::format::npy;
use crate::format::problem_v1::Problem;
use crate::format::sha256_hex;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Options for the claims a certificate makes.
#[derive(Clone, Debug)]
pub struct ClaimOptions {
    /// Added to the f64 residual before it is claimed, to absorb rounding.
    pub residual_margin: f64,
    /// Ship float32 values (`<f4`).
    pub f32_output: bool,
    /// The claimed `zero_tolerance` (|V| on cells outside the tube).
    pub zero_tolerance: Dec,
    /// The claimed `max_sign_mismatches`.
    pub max_sign_mismatches: u64,
}

impl Default for ClaimOptions {
    fn default() -> Self {
        ClaimOptions {
            residual_margin: 1e-12,
            f32_output: false,
            zero_tolerance: Dec::literal("1e-9"),
            max_sign_mismatches: 0,
        }
    }
}

/// What was written.
#[derive(Clone, Debug)]
pub struct Written {
    pub certificate: PathBuf,
    pub value: PathBuf,
    pub policy: PathBuf,
    pub claims: Claims,
}

/// A decimal string strictly above the non-negative finite `v`: the shortest decimal that
/// reads back as the next float up, which lies above `v`.
pub fn dec_above(v: f64) -> Dec {
    let w = if v.is_finite() { v.next_up() } else { f64::MAX };
    Dec::parse(&format!("{w:e}")).unwrap_or_else(|_| Dec::literal("1e300"))
}

/// Atomically writes `bytes` to `path` (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".hjrl-")
        .suffix(".tmp")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    #[cfg(unix)]
    {
        // tempfile creates files 0600; a certificate is an ordinary shared file
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// `out/di2d.cert.json` -> `di2d`; `x.json` -> `x`.
pub fn stem(cert: &Path) -> String {
    let name = cert
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "value".into());
    let name = name.strip_suffix(".json").unwrap_or(&name);
    let name = name.strip_suffix(".cert").unwrap_or(name);
    name.to_string()
}

/// The Lipschitz constant for the inf-norm of the multilinear interpolant of `values`
/// (C order, `shape`) on a grid with spacings `h`: max over cells and their vertices of
/// sum_i |edge difference along i| / h_i, in f64 (the checker recomputes it exactly).
///
/// Computed per node: the cells at a node pick a side on every axis independently, and the
/// edge along axis i at the node depends on that side alone, so the best cell at the node
/// takes the larger edge on every axis. Rounding is monotone, so this sum of maxima, added in
/// the same order, is the largest of the cells' f64 sums: the same bits as the max over cells
/// and vertices, with n edge pairs per node instead of n 2^n edges per cell.
///
/// On a periodic axis (`periodic[i]`) the seam is an edge too: node n - 1 neighbours node 0.
pub fn interpolant_lipschitz(shape: &[usize], values: &[f64], h: &[f64], periodic: &[bool]) -> f64 {
    let n = shape.len();
    let mut strides = vec![1usize; n];
    for k in (0..n.saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    let len: usize = shape.iter().product();
    if n == 0 || shape.iter().any(|&s| s < 2) || values.len() < len {
        return 0.0;
    }
    // the max of exact f64 values: the same for any split (rayon) and order
    (0..len)
        .into_par_iter()
        .map(|flat| {
            let mut s = 0.0f64;
            for i in 0..n {
                let ik = (flat / strides[i]) % shape[i];
                let here = values[flat];
                let wrap = periodic.get(i).copied().unwrap_or(false);
                let (below, above) = neighbours(flat, ik, shape[i], strides[i], wrap);
                let lower = below.map(|j| (here - values[j]).abs() / h[i]);
                let upper = above.map(|j| (values[j] - here).abs() / h[i]);
                s += match (lower, upper) {
                    (Some(l), Some(u)) => l.max(u),
                    (l, u) => l.or(u).unwrap_or(0.0),
                };
            }
            s
        })
        .reduce(|| 0.0f64, f64::max)
}

/// The neighbours of node `flat` (index `ik` of `n` on an axis of stride `stride`) below and
/// above along the axis: none past a clamped end; across the seam of a periodic axis.
pub fn neighbours(
    flat: usize,
    ik: usize,
    n: usize,
    stride: usize,
    periodic: bool,
) -> (Option<usize>, Option<usize>) {
    let below = if ik > 0 {
        Some(flat - stride)
    } else {
        periodic.then(|| flat + (n - 1) * stride)
    };
    let above = if ik + 1 < n {
        Some(flat + stride)
    } else {
        periodic.then(|| flat - (n - 1) * stride)
    };
    (below, above)
}

/// The claims of a solution: a modulus above gamma, a residual above the f64 residual, and
/// (when `lipschitz` is given: the f64 constant of the stored values) a Lipschitz constant a
/// little above it.
pub fn claims_for(sol: &Solution, opts: &ClaimOptions, lipschitz: Option<f64>) -> Claims {
    let modulus = if sol.gamma == 1.0 {
        Dec::literal("1")
    } else {
        dec_above(sol.gamma.next_up())
    };
    let residual = match sol.residual {
        Some(r) => r + opts.residual_margin,
        None => {
            // finite horizon: rounding of K steps of the f64 recursion, generously bounded;
            // the checker's enclosures of nonlinear feet (sin, cos, products) widen by more
            // per step (Air3D, 56 steps: 1.6e-11 measured against 4e-12 for this rule)
            let vmax = sol.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let per_step = if sol.exact_feet {
                16.0 * f64::EPSILON
            } else {
                1e-12
            };
            opts.residual_margin + sol.iterations as f64 * per_step * vmax.max(1.0)
        }
    };
    Claims {
        contraction_modulus: Some(modulus),
        bellman_residual: Some(dec_above(residual)),
        zero_tolerance: sol.sign_claims.then(|| opts.zero_tolerance.clone()),
        max_sign_mismatches: sol.sign_claims.then_some(opts.max_sign_mismatches),
        lipschitz: lipschitz.map(|l| dec_above(l * (1.0 + 1e-9))),
        hjb_residual: None,
        ..Default::default()
    }
}

/// A grid's write: on its own thread, or already done.
enum Writer<'scope> {
    Started(std::thread::ScopedJoinHandle<'scope, std::io::Result<()>>),
    Done(std::io::Result<()>),
}

impl<'scope> Writer<'scope> {
    /// [`write_atomic`] of `bytes` at `path` on a thread of `s`, or on this one when no
    /// thread can be started.
    fn start<'env>(
        s: &'scope std::thread::Scope<'scope, 'env>,
        path: &'env Path,
        bytes: &'env [u8],
    ) -> Writer<'scope> {
        match std::thread::Builder::new().spawn_scoped(s, move || write_atomic(path, bytes)) {
            Ok(h) => Writer::Started(h),
            Err(_) => Writer::Done(write_atomic(path, bytes)),
        }
    }

    fn join(self) -> std::io::Result<()> {
        match self {
            Writer::Started(h) => h
                .join()
                .unwrap_or_else(|_| Err(std::io::Error::other("a writer thread panicked"))),
            Writer::Done(r) => r,
        }
    }
}

/// Writes the value grid, the policy and the certificate for `sol` at `cert_path`: each file
/// atomically (temporary file, fsync, rename), the two grids on two threads while the claims
/// are computed, the certificate (which names them) last. On an error no certificate is
/// written; a grid whose own write succeeded stays (complete) beside it.
pub fn write_certificate(
    cert_path: &Path,
    problem: &Problem,
    sol: &Solution,
    opts: &ClaimOptions,
) -> std::io::Result<Written> {
    let dir = match cert_path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)?;
    let stem = stem(cert_path);
    let value_name = format!("{stem}.npy");
    let policy_name = format!("{stem}.policy.npy");
    let value_bytes = if opts.f32_output {
        let v: Vec<f32> = sol.values.iter().map(|&x| x as f32).collect();
        npy::encode_f32(&sol.shape, &v)
    } else {
        npy::encode_f64(&sol.shape, &sol.values)
    };
    let policy_bytes = npy::encode_u16(&sol.shape, &sol.policy);
    let (value_path, policy_path) = (dir.join(&value_name), dir.join(&policy_name));
    // The grids go to disk (fsync included) while the claims are computed; the certificate,
    // which names them, is renamed into place only after both are.
    let (claims, text) = std::thread::scope(|s| -> std::io::Result<(Claims, String)> {
        let value = Writer::start(s, &value_path, &value_bytes);
        let policy = Writer::start(s, &policy_path, &policy_bytes);
        let made = certificate_text(
            problem,
            sol,
            opts,
            [&value_name, &policy_name],
            [&value_bytes, &policy_bytes],
        );
        // both joined before any error is returned
        let (value, policy) = (value.join(), policy.join());
        value?;
        policy?;
        made
    })?;
    write_atomic(cert_path, text.as_bytes())?;
    Ok(Written {
        certificate: cert_path.to_path_buf(),
        value: dir.join(value_name),
        policy: dir.join(policy_name),
        claims,
    })
}

/// The claims of `sol` and the certificate's text, naming the value grid and the policy
/// (`names`, `bytes`: those two files' names and contents, hashed here).
fn certificate_text(
    problem: &Problem,
    sol: &Solution,
    opts: &ClaimOptions,
    [value_name, policy_name]: [&str; 2],
    [value_bytes, policy_bytes]: [&[u8]; 2],
) -> std::io::Result<(Claims, String)> {
    let stored: Vec<f64> = if opts.f32_output {
        sol.values.iter().map(|&x| f64::from(x as f32)).collect()
    } else {
        sol.values.clone()
    };
    let lip = interpolant_lipschitz(&sol.shape, &stored, &sol.spacing, &sol.periodic);
    let claims = claims_for(sol, opts, lip.is_finite().then_some(lip));
    let fixed_point_distance = sol.residual.map(|r| r / (1.0 - sol.gamma));
    let stats = serde_json::json!({
        "producer": format!("hjrl {}", env!("CARGO_PKG_VERSION")),
        "method": sol.method,
        "iterations": sol.iterations,
        "sweeps": sol.sweeps,
        "converged": sol.converged,
        "final_change": format!("{:e}", sol.final_change),
        "residual": sol.residual.map(|r| format!("{r:e}")),
        "residual_node": sol.residual_node,
        "fixed_point_distance": fixed_point_distance.map(|d| format!("{d:e}")),
        "seconds": format!("{:.6}", sol.seconds),
        "threads": sol.threads,
        "dtype": if opts.f32_output { "<f4" } else { "<f8" },
    });
    let cert = Certificate {
        schema: CERT_SCHEMA.to_string(),
        problem: problem.clone(),
        value: ValueRef {
            kind: ValueKind::Grid,
            path: value_name.to_string(),
            sha256: sha256_hex(value_bytes),
            input: None,
            layers: None,
            output: None,
        },
        hints: Some(Hints {
            policy: Some(FileRef {
                path: policy_name.to_string(),
                sha256: sha256_hex(policy_bytes),
            }),
            ..Default::default()
        }),
        claims: claims.clone(),
        solver: Some(stats),
    };
    let mut text = serde_json::to_string_pretty(&cert).map_err(std::io::Error::other)?;
    text.push('\n');
    Ok((claims, text))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_by_two() -> (Problem, Solution) {
        let preset =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("certificates/problems/di2d-stage2.json");
        let problem = crate::format::read_problem(&preset, 1 << 20).expect("preset parses");
        let sol = Solution {
            shape: vec![2, 2],
            values: vec![-0.5, -0.25, 0.0, 0.0],
            policy: vec![0, 1, 0, 1],
            method: "value_iteration".into(),
            iterations: 1,
            sweeps: 1,
            final_change: 0.0,
            converged: true,
            residual: Some(1e-9),
            residual_node: Some(vec![0, 0]),
            gamma: 0.95,
            seconds: 0.0,
            threads: 1,
            spacing: vec![5.0, 5.0],
            periodic: vec![false, false],
            sign_claims: true,
            exact_feet: true,
        };
        (problem, sol)
    }

    /// The grids and the certificate are written, the certificate naming both by hash; when
    /// a grid cannot be written (its path is a folder) the error comes back, after both
    /// writers ended, and no certificate is written.
    #[test]
    fn the_certificate_comes_last() {
        let (problem, sol) = two_by_two();
        let dir = tempfile::tempdir().expect("temporary folder");
        let cert = dir.path().join("c.cert.json");
        let w =
            write_certificate(&cert, &problem, &sol, &ClaimOptions::default()).expect("written");
        let text = std::fs::read_to_string(&w.certificate).expect("certificate");
        for f in [&w.value, &w.policy] {
            let bytes = std::fs::read(f).expect("grid written");
            assert!(
                text.contains(&sha256_hex(&bytes)),
                "{} named by hash",
                f.display()
            );
        }
        let bad = dir.path().join("d.cert.json");
        std::fs::create_dir(dir.path().join("d.npy")).expect("a folder where the grid goes");
        assert!(write_certificate(&bad, &problem, &sol, &ClaimOptions::default()).is_err());
        assert!(!bad.exists(), "no certificate without its grid");
        assert!(
            dir.path().join("d.policy.npy").exists(),
            "the other grid is complete"
        );
    }

    /// The definition: max over cells and their vertices of the vertex's edge sum.
    fn lipschitz_by_cells(shape: &[usize], values: &[f64], h: &[f64]) -> f64 {
        let n = shape.len();
        let mut strides = vec![1usize; n];
        for k in (0..n.saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * shape[k + 1];
        }
        let cells: Vec<usize> = shape.iter().map(|&s| s - 1).collect();
        let mut best = 0.0f64;
        for flat in 0..cells.iter().product::<usize>() {
            let (mut r, mut base) = (flat, 0usize);
            for k in (0..n).rev() {
                base += (r % cells[k]) * strides[k];
                r /= cells[k];
            }
            let at = |e: usize| -> f64 {
                let off: usize = (0..n)
                    .filter(|&k| (e >> k) & 1 == 1)
                    .map(|k| strides[k])
                    .sum();
                values[base + off]
            };
            for e in 0..(1usize << n) {
                let s: f64 = (0..n)
                    .map(|i| (at(e | (1 << i)) - at(e & !(1 << i))).abs() / h[i])
                    .sum();
                best = best.max(s);
            }
        }
        best
    }

    #[test]
    fn the_per_node_lipschitz_is_the_per_cell_one_to_the_bit() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for shape in [
            vec![2],
            vec![7, 2],
            vec![5, 4, 3],
            vec![3, 4, 2, 5],
            vec![2, 3, 2, 2, 3, 2],
        ] {
            let len: usize = shape.iter().product();
            let values: Vec<f64> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            let h: Vec<f64> = (0..shape.len()).map(|k| 0.1 + 0.37 * k as f64).collect();
            let (a, b) = (
                interpolant_lipschitz(&shape, &values, &h, &[false; 3]),
                lipschitz_by_cells(&shape, &values, &h),
            );
            assert_eq!(a.to_bits(), b.to_bits(), "{shape:?}: {a} {b}");
            assert!(a > 0.0);
        }
    }

    #[test]
    fn dec_above_is_above() {
        use num_rational::BigRational;
        for v in [0.0, 1e-12, 0.951229424500714, 3.0, 1e-300] {
            let d = dec_above(v);
            let exact = BigRational::from_float(v).unwrap();
            assert!(d.to_rational() > exact, "{v} -> {d}");
        }
    }

    #[test]
    fn stems() {
        assert_eq!(stem(Path::new("out/di2d.cert.json")), "di2d");
        assert_eq!(stem(Path::new("x.json")), "x");
        assert_eq!(stem(Path::new("y")), "y");
    }
}
