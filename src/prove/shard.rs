//! UNTRUSTED: `hjrl prove CERT --shard I/N --partial OUT.json` searches one slice of the
//! proofs (the sign cells `[floor(I C / N), floor((I + 1) C / N))`, the same slice of every
//! box hint's start cells with that share of its budget) and writes them as partial hint
//! files beside `OUT.json`, a manifest (`hjrl/prove-partial/v1`) naming them;
//! `hjrl prove CERT --merge OUT.*.json` checks that the N manifests belong to this
//! certificate's problem and value and cover every slice once, concatenates the slices in
//! order into the hint files and names them in the certificate, as `hjrl prove` does.
//!
//! Each sign cell's open-loop proofs are found alone, so the merged sign hint is byte for
//! byte the unsharded one, except for the unicycle systems, whose unsharded prove then adds
//! covered (feedback) leaves that look up other cells' leaves (`prove::cover`), which a
//! slice cannot; the box searches run per slice (their own heap and budget share), so the
//! merged partitions differ from an unsharded search but are complete hints all the same.
//! Nothing here is trusted: a wrong merge can only make a claim fail in `hjrl-verify`.

use super::{find_boxes, find_sign, install_boxes, install_sign, write_cert, FoundBoxes};
use super::{NetworkCtx, ProveError, ProveOptions, Proved};
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::format::{box_hint, sha256_hex, sign_hint};
use crate::solve::write_cert::write_atomic;
use crate::verify::checks::integrity;
use crate::verify::interval_model::IntervalModel;
use crate::verify::shard::Shard;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The manifest's format name.
pub const FORMAT: &str = "hjrl/prove-partial/v1";

/// One partial hint file: the slice of start cells (or sign cells) it holds.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartFile {
    /// `hints.sign`, `hints.residual`, `hints.lipschitz`, `hints.hjb_residual`
    pub role: String,
    /// the file's suffix in the merged hint's name (`STEM.SUFFIX.hint`)
    pub suffix: String,
    pub first_cell: u64,
    pub end_cell: u64,
    /// beside the manifest
    pub path: String,
    pub sha256: String,
}

/// One shard's manifest.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    /// the embedded problem's and the value files' sha256 (the certificate itself changes
    /// when the merge names the hints)
    pub problem_sha256: String,
    pub files: Vec<(String, String)>,
    pub shard: Shard,
    /// `--sign-depth`, and whether the sign search ran
    pub sign_depth: Option<u32>,
    pub sign_searched: bool,
    pub parts: Vec<PartFile>,
}

fn bound_files(inputs: &crate::format::report_v1::Inputs) -> Vec<(String, String)> {
    inputs
        .files
        .iter()
        .map(|f| (f.role.clone(), f.sha256.clone()))
        .collect()
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ProveError> {
    write_atomic(path, bytes).map_err(|source| ProveError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// `--shard I/N --partial OUT`: searches the slice and writes `OUT.SUFFIX.part` files and
/// the manifest `OUT`; the certificate is not changed.
pub fn prove_slice(
    cert_path: &Path,
    opts: &ProveOptions,
    limits: &Limits,
    shard: Shard,
    out: &Path,
) -> Result<Manifest, ProveError> {
    let loaded = integrity::load_without_hints(cert_path, limits)?;
    if loaded.network.is_some() {
        crate::verify::network_supported(&loaded.problem).map_err(|e| e.in_file(cert_path))?;
    }
    let m = IntervalModel::new(&loaded.problem);
    let cert = &loaded.cert;
    let sign_searched = opts.sign || cert.claims.has_sign();
    let mut parts = Vec::new();
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let dir = out.parent().unwrap_or(Path::new("."));
    let mut part = |role: &str, suffix: &str, cells: std::ops::Range<usize>, bytes: Vec<u8>| {
        let file = format!("{name}.{suffix}.part");
        write(&dir.join(&file), &bytes)?;
        parts.push(PartFile {
            role: role.into(),
            suffix: suffix.into(),
            first_cell: cells.start as u64,
            end_cell: cells.end as u64,
            path: file,
            sha256: sha256_hex(&bytes),
        });
        Ok::<(), ProveError>(())
    };
    if sign_searched {
        let cells = shard.range(m.cell_count());
        if let Some((h, _, _)) = find_sign(&loaded, &m, opts, cells.clone()) {
            part("hints.sign", "sign", cells, sign_hint::encode(&h))?;
        }
    }
    if let (Some(net), crate::verify::interval_model::HorizonSteps::Infinite) =
        (&loaded.network, m.horizon)
    {
        let ctx = NetworkCtx {
            cert_path,
            loaded: &loaded,
            m: &m,
            net,
        };
        let mut s = opts.network.clone();
        s.shard = shard;
        for f in find_boxes(&ctx, &s, &cert.claims)? {
            let total = f.found.hint.cells.iter().product::<u64>() as usize;
            part(
                f.role,
                f.suffix,
                shard.range(total),
                box_hint::encode(&f.found.hint),
            )?;
        }
    }
    let manifest = Manifest {
        format: FORMAT.into(),
        problem_sha256: loaded.inputs.problem_sha256.clone(),
        files: bound_files(&loaded.inputs),
        shard,
        sign_depth: opts.sign_depth,
        sign_searched,
        parts,
    };
    let mut text = serde_json::to_string_pretty(&manifest).map_err(|e| ProveError::Write {
        path: out.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    write(out, text.as_bytes())?;
    Ok(manifest)
}

fn refuse(path: &Path, field: &str, why: impl Into<String>) -> ProveError {
    ProveError::Input(InputError::invalid(field, why.into()).in_file(path))
}

/// Reads the manifests and checks they are the N shards of one run on this certificate's
/// problem and value, each once.
fn read_manifests(
    paths: &[PathBuf],
    loaded: &integrity::Loaded,
    limits: &Limits,
) -> Result<Vec<(PathBuf, Manifest)>, ProveError> {
    let mut all = Vec::new();
    for path in paths {
        let bytes = crate::format::read_file(path, limits.max_bytes)?;
        let m: Manifest = crate::format::parse_json(&bytes).map_err(|e| e.in_file(path))?;
        if m.format != FORMAT {
            return Err(refuse(
                path,
                "format",
                format!("`{}` is not {FORMAT}", m.format),
            ));
        }
        if m.problem_sha256 != loaded.inputs.problem_sha256
            || m.files != bound_files(&loaded.inputs)
        {
            return Err(refuse(
                path,
                "problem_sha256",
                "searched on another problem or value than the certificate's",
            ));
        }
        all.push((path.clone(), m));
    }
    all.sort_by_key(|(_, m)| m.shard.index);
    let n = all.first().map_or(0, |(_, m)| m.shard.count);
    let indices: Vec<u64> = all.iter().map(|(_, m)| m.shard.index).collect();
    let complete = indices.iter().copied().eq(0..n) && all.iter().all(|(_, m)| m.shard.count == n);
    if !complete || all.is_empty() {
        return Err(ProveError::Input(InputError::invalid(
            "--merge",
            format!("the manifests' shards {indices:?} are not 0..{n} once each, all of N = {n}"),
        )));
    }
    let first = &all[0].1;
    if let Some((path, _)) = all
        .iter()
        .find(|(_, m)| m.sign_depth != first.sign_depth || m.sign_searched != first.sign_searched)
    {
        return Err(refuse(
            path,
            "sign_depth",
            "searched with other settings than shard 0",
        ));
    }
    Ok(all)
}

/// The bytes of every shard's part of `role`, in shard order, each checked against its
/// manifest's sha256 and slice.
fn parts_of(
    all: &[(PathBuf, Manifest)],
    role: &str,
    total: usize,
    limits: &Limits,
) -> Result<Vec<Vec<u8>>, ProveError> {
    all.iter()
        .map(|(path, m)| {
            let p = m
                .parts
                .iter()
                .find(|p| p.role == role)
                .ok_or_else(|| refuse(path, "parts", format!("no part for {role}")))?;
            let r = m.shard.range(total);
            if (p.first_cell, p.end_cell) != (r.start as u64, r.end as u64) {
                return Err(refuse(
                    path,
                    "parts",
                    format!(
                        "{role} holds cells {}..{}, shard {} of {} is {}..{}",
                        p.first_cell, p.end_cell, m.shard.index, m.shard.count, r.start, r.end
                    ),
                ));
            }
            let file = path.parent().unwrap_or(Path::new(".")).join(&p.path);
            let bytes = crate::format::read_file(&file, limits.max_bytes)?;
            if sha256_hex(&bytes) != p.sha256 {
                return Err(refuse(
                    &file,
                    "sha256",
                    "the part file changed since its manifest was written",
                ));
            }
            Ok(bytes)
        })
        .collect()
}

/// `--merge MANIFESTS`: the hints of the slices, concatenated in order, written beside the
/// certificate and named in it.
pub fn merge(
    cert_path: &Path,
    manifests: &[PathBuf],
    limits: &Limits,
) -> Result<Proved, ProveError> {
    let start = Instant::now();
    let loaded = integrity::load_without_hints(cert_path, limits)?;
    if loaded.network.is_some() {
        crate::verify::network_supported(&loaded.problem).map_err(|e| e.in_file(cert_path))?;
    }
    let m = IntervalModel::new(&loaded.problem);
    let all = read_manifests(manifests, &loaded, limits)?;
    let mut cert = loaded.cert.clone();
    let mut out = Proved::nothing(all[0].1.sign_searched);
    let cells: usize = m.cell_count();
    if all[0].1.parts.iter().any(|p| p.role == "hints.sign") {
        let mut h = sign_hint::SignHint {
            dim: loaded.problem.dim as u32,
            cells: cells as u64,
            ..Default::default()
        };
        for bytes in parts_of(&all, "hints.sign", cells, limits)? {
            let p = sign_hint::parse(&bytes).map_err(|e| refuse(cert_path, "hints.sign", e))?;
            h.tokens.extend(p.tokens);
            h.words.extend(p.words);
        }
        install_sign(cert_path, loaded.problem.dim, &h, &mut cert, &mut out)?;
    }
    let roles: Vec<(String, String)> = all[0]
        .1
        .parts
        .iter()
        .filter(|p| p.role != "hints.sign")
        .map(|p| (p.role.clone(), p.suffix.clone()))
        .collect();
    for (role, suffix) in roles {
        let mut merged: Option<box_hint::BoxHint> = None;
        let total = first_cells(&all, &role, limits)?;
        for bytes in parts_of(&all, &role, total, limits)? {
            let p = box_hint::parse(&bytes).map_err(|e| refuse(cert_path, &role, e))?;
            match merged.as_mut() {
                None => merged = Some(p),
                Some(h) if h.cells == p.cells => {
                    h.tokens.extend(p.tokens);
                    h.duals.extend(p.duals);
                }
                Some(_) => {
                    return Err(refuse(
                        cert_path,
                        &role,
                        "the shards' partitions start from different cells",
                    ))
                }
            }
        }
        let Some(hint) = merged else { continue };
        let role: &'static str = match role.as_str() {
            "hints.residual" => "hints.residual",
            "hints.lipschitz" => "hints.lipschitz",
            _ => "hints.hjb_residual",
        };
        let suffix: &'static str = match suffix.as_str() {
            "residual" => "residual",
            "lipschitz" => "lipschitz",
            _ => "hjb",
        };
        let found = FoundBoxes {
            role,
            suffix,
            found: super::boxes::Searched {
                sup: f64::NAN,
                lower: f64::NAN,
                bounded: 0,
                tightened: 0,
                leaves: hint.leaf_counts().0 as usize,
                stop: super::boxes::Stop::Tight,
                hint,
            },
            seconds: 0.0,
        };
        install_boxes(cert_path, &found, &mut cert, &mut out)?;
    }
    write_cert(cert_path, &cert)?;
    out.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}

/// The start cells of `role`'s partition, from shard 0's part header.
fn first_cells(
    all: &[(PathBuf, Manifest)],
    role: &str,
    limits: &Limits,
) -> Result<usize, ProveError> {
    let (path, m) = &all[0];
    let p = m
        .parts
        .iter()
        .find(|p| p.role == role)
        .ok_or_else(|| refuse(path, "parts", format!("no part for {role}")))?;
    let file = path.parent().unwrap_or(Path::new(".")).join(&p.path);
    let bytes = crate::format::read_file(&file, limits.max_bytes)?;
    let h = box_hint::parse(&bytes).map_err(|e| refuse(&file, role, e))?;
    Ok(h.cells.iter().product::<u64>() as usize)
}
