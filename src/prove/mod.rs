//! UNTRUSTED: `hjrl prove CERT.json`, the prover. It runs the searches the checker used to run
//! itself (the `sign` classification's pieces and witness controls, [`sign`]; the box
//! partitions of a network's residual, Lipschitz and HJB checks, [`network`]) and writes what
//! they found as hint files beside the certificate, named in its `hints`; `hjrl-verify` then
//! checks those proofs as given and never searches. A wrong hint can only make a claim fail
//! (proofs-notes/sign_hints.md, proofs-notes/box_hints.md).

pub mod boxes;
pub mod cover;
pub mod greedy;
pub mod network;
pub mod shard;
pub mod sign;
pub mod tighten;
pub mod unicycle;

use crate::format::cert_v1::{FileRef, Hints};
use crate::format::decimal::Dec;
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::format::{box_hint, sha256_hex, sign_hint};
use crate::solve::write_cert::write_atomic;
use crate::verify::checks::{self, integrity};
use crate::verify::interval_model::IntervalModel;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `prove` wrote.
#[derive(Clone, Debug)]
pub struct Proved {
    /// whether the sign search ran (the certificate makes a sign claim, or it was asked for)
    pub sign_searched: bool,
    /// the sign hint file, when the classification applies to the problem
    pub sign: Option<PathBuf>,
    pub sign_tokens: usize,
    pub sign_words: usize,
    /// the inside and outside areas the hint decides, in grid cells (exact decimals)
    pub sign_cells: Option<[Dec; 2]>,
    /// unicycle systems: the undecided pieces the feedback passes covered, and the passes
    pub sign_covered: usize,
    pub cover_passes: usize,
    /// network values: per box hint written, its role, what its search proved and found
    pub boxes: Vec<BoxProved>,
    /// `--tighten`: the claims set to what the checker proved (name, old value, new value)
    pub tightened: Vec<tighten::Change>,
    /// network values: the claims whose searches stopped above them ([`Unreached`]); raised
    /// to the searches' bounds when `raised`
    pub unreached: Vec<Unreached>,
    pub raised: bool,
    pub seconds: f64,
}

impl Proved {
    /// Nothing written yet.
    pub fn nothing(sign_searched: bool) -> Proved {
        Proved {
            sign_searched,
            sign: None,
            sign_tokens: 0,
            sign_words: 0,
            sign_cells: None,
            sign_covered: 0,
            cover_passes: 0,
            boxes: Vec::new(),
            tightened: Vec::new(),
            unreached: Vec::new(),
            raised: false,
            seconds: 0.0,
        }
    }
}

/// One box hint written.
#[derive(Clone, Debug)]
pub struct BoxProved {
    pub role: &'static str,
    pub path: PathBuf,
    /// the search's bound (the checker recomputes it from the hint)
    pub sup: f64,
    pub lower: f64,
    pub leaves: usize,
    pub second: usize,
    pub bounded: usize,
    pub stop: boxes::Stop,
    pub seconds: f64,
}

/// What `hjrl prove` searches, and how far.
#[derive(Clone, Debug, Default)]
pub struct ProveOptions {
    /// the sign search's bisection depth (`None`: [`default_depth`])
    pub sign_depth: Option<u32>,
    /// write the sign hint even when the certificate makes no sign claim (for a sign
    /// threshold given to `hjrl-verify` on its command line)
    pub sign: bool,
    /// `--tighten`: search without the claims' steering, then set every upper-bound claim to
    /// what the checker proves with the hints ([`tighten`])
    pub tighten: bool,
    /// network values: set each claim whose search stopped above it to the search's bound
    /// (rounded up), so that the certificate claims what its hints prove (`hjrl train`)
    pub raise_unreached: bool,
    /// the network searches
    pub network: network::NetworkSearch,
    /// a line on stderr per stage of the sign search (`--progress`)
    pub progress: bool,
}

/// Why proving stopped.
#[derive(Debug, thiserror::Error)]
pub enum ProveError {
    #[error("{0}")]
    Input(#[from] InputError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The inside and outside areas a sign hint decides, in grid cells: every leaf at level l
/// counts 2^(-n l) (levels at most `cap`, so the sum is a dyadic number with an exact
/// decimal). A malformed tree counts what it holds up to where it breaks.
pub fn decided_cells(hint: &sign_hint::SignHint, n: usize, cap: u32) -> [Dec; 2] {
    let bits = n.saturating_mul(cap as usize).min(60);
    let mut area = [0u64; 2];
    let mut pending: Vec<u64> = Vec::new();
    for &tok in &hint.tokens {
        let level = pending.len();
        if tok == sign_hint::SPLIT {
            pending.push(1u64 << n.min(16));
        } else {
            let unit = 1u64 << bits.saturating_sub(n.saturating_mul(level));
            match tok {
                sign_hint::INSIDE | sign_hint::COVERED => area[0] += unit,
                sign_hint::OUTSIDE | sign_hint::COVERED_OUTSIDE => area[1] += unit,
                _ => {}
            }
        }
        if tok != sign_hint::SPLIT {
            // close every finished level
            while let Some(left) = pending.last_mut() {
                *left -= 1;
                if *left > 0 {
                    break;
                }
                pending.pop();
            }
        }
    }
    area.map(|a| {
        Dec::parse(&checks::sign::cells_text(a, bits)).unwrap_or_else(|_| Dec::literal("0"))
    })
}

/// The hint file's name beside a certificate `DIR/STEM.cert.json`: `STEM.sign.hint`.
pub fn sign_hint_name(cert: &Path) -> String {
    format!("{}.sign.hint", crate::solve::write_cert::stem(cert))
}

/// The sign search's bisection depth up to 3 dimensions.
pub const DEFAULT_SIGN_DEPTH: u32 = 3;

/// The sign search's default bisection depth of a problem in dimension n: 3 up to 3
/// dimensions, 0 above.
/// Each level splits an undecided box into 2^n children, each searched again: on `pdi4d`
/// (31^4) depth 1 decided 452,418 cells inside instead of 139,636 but took 711 s instead of
/// 65 s and wrote a 514 MB hint that takes 87 s to check instead of 3 s (proofs-notes/
/// sign_hints.md, "Cost"); `--sign-depth` asks for more.
/// The unicycle systems (Dubins, Air3D): 0, their searches cost about 20 times a linear
/// system's per piece (measured on the `air3d` preset, 51 x 40 x 50: depth 0 decided 89.3% of
/// the area in 33 s, depth 1 93.4% in 117 s; proofs-notes/sign.md).
pub fn default_depth(p: &crate::format::problem_model::ProblemModel) -> u32 {
    let n = p.dim;
    if p.linear().is_none() {
        0
    } else if n <= 3 {
        DEFAULT_SIGN_DEPTH
    } else {
        0
    }
}

/// Writes `bytes` as the hint file `name` beside the certificate; returns its path and the
/// reference the certificate names it by.
fn write_hint(
    cert_path: &Path,
    name: String,
    bytes: &[u8],
) -> Result<(PathBuf, FileRef), ProveError> {
    let path = cert_path.parent().unwrap_or(Path::new(".")).join(&name);
    write_atomic(&path, bytes).map_err(|source| ProveError::Write {
        path: path.clone(),
        source,
    })?;
    Ok((
        path,
        FileRef {
            path: name,
            sha256: sha256_hex(bytes),
        },
    ))
}

/// Searches the proofs of the certificate at `cert_path` (the `sign` classification, when it
/// makes a sign claim or `opts.sign` asks; for a network value the box partitions of its
/// residual, Lipschitz and HJB checks), writes
/// them as hint files beside it (`STEM.sign.hint`, `STEM.residual.hint`,
/// `STEM.lipschitz.hint`, `STEM.hjb.hint`) and names them in the certificate's `hints`
/// (every file atomically, the certificate last). A problem outside the sign classifier's
/// scope gets no sign hint (the checker then says why no cell was decided).
pub fn prove(cert_path: &Path, opts: &ProveOptions, limits: &Limits) -> Result<Proved, ProveError> {
    let start = Instant::now();
    let loaded = integrity::load_without_hints(cert_path, limits)?;
    if loaded.network.is_some() {
        crate::verify::network_supported(&loaded.problem).map_err(|e| e.in_file(cert_path))?;
    }
    let m = IntervalModel::new(&loaded.problem);
    let mut cert = loaded.cert.clone();
    let mut out = Proved::nothing(opts.sign || cert.claims.has_sign());
    let network_checks = loaded.network.is_some()
        && m.horizon == crate::verify::interval_model::HorizonSteps::Infinite;
    if network_checks {
        // the settings are refused before any file is written (a half-proved certificate
        // would name hint files that were overwritten)
        network::residual_cells(&loaded.problem, &opts.network)?;
    }
    if out.sign_searched {
        prove_sign(cert_path, &loaded, &m, opts, &mut cert, &mut out)?;
    }
    if let Some(net) = &loaded.network {
        if m.horizon == crate::verify::interval_model::HorizonSteps::Infinite {
            let steer = !opts.tighten;
            let ctx = NetworkCtx {
                cert_path,
                loaded: &loaded,
                m: &m,
                net,
            };
            prove_network(&ctx, &opts.network, steer, &mut cert, &mut out)?;
            if steer {
                out.unreached = unreached(&cert.claims, &out.boxes);
                out.raised = opts.raise_unreached;
                if out.raised {
                    raise(&mut cert.claims, &out.unreached);
                }
            }
        }
    }
    write_cert(cert_path, &cert)?;
    if opts.tighten {
        out.tightened = tighten::tighten(cert_path, &mut cert.claims, limits)?;
        write_cert(cert_path, &cert)?;
    }
    out.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}

/// A claim whose box search stopped with a bound above it.
#[derive(Clone, Debug)]
pub struct Unreached {
    /// name, the claim, the search's bound rounded up to a decimal (the checker recomputes
    /// that bound from the hint, so the claim is refuted and the new value is what the hint
    /// proves)
    pub change: tighten::Change,
    /// the search's lower bound (an f64 value at a point of the ROI) is above the claim too:
    /// the claim looks false, not the search short
    pub looks_false: bool,
    /// why the search stopped
    pub stop: boxes::Stop,
}

impl Unreached {
    /// Why the claim was not reached, for the commands' output.
    pub fn reason(&self) -> &'static str {
        match (self.looks_false, self.stop) {
            (true, _) => {
                "the search found a point whose value is above the claim: the claim looks false"
            }
            (false, boxes::Stop::Budget) => "its search spent its budget short of the claim",
            (false, boxes::Stop::Depth) => "its search reached its depth limit short of the claim",
            (false, boxes::Stop::Tight) => {
                "its search's bound, rounded up to a decimal, is just above the claim"
            }
        }
    }
}

/// The claims (residual, Lipschitz, HJB) whose box searches stopped with a bound above them.
fn unreached(claims: &crate::format::cert_v1::Claims, boxes: &[BoxProved]) -> Vec<Unreached> {
    let mut out = Vec::new();
    for b in boxes.iter().filter(|b| b.sup.is_finite()) {
        let (name, claim) = match b.role {
            "hints.residual" => ("bellman_residual", &claims.bellman_residual),
            "hints.lipschitz" => ("lipschitz", &claims.lipschitz),
            _ => ("hjb_residual", &claims.hjb_residual),
        };
        let Some(c) = claim else { continue };
        let bound = crate::solve::write_cert::dec_above(b.sup);
        if bound.to_rational() > c.to_rational() {
            let lower = num_rational::BigRational::from_float(b.lower);
            out.push(Unreached {
                change: tighten::Change {
                    name,
                    old: Some(c.to_string()),
                    new: bound.to_string(),
                },
                looks_false: lower.is_some_and(|l| l > c.to_rational()),
                stop: b.stop,
            });
        }
    }
    out
}

/// Sets each claim of `changes` to its new value.
fn raise(claims: &mut crate::format::cert_v1::Claims, changes: &[Unreached]) {
    for c in changes.iter().map(|u| &u.change) {
        let slot = match c.name {
            "bellman_residual" => &mut claims.bellman_residual,
            "lipschitz" => &mut claims.lipschitz,
            _ => &mut claims.hjb_residual,
        };
        *slot = Dec::parse(&c.new).ok().or(slot.take());
    }
}

/// Writes the certificate (atomically).
fn write_cert(
    cert_path: &Path,
    cert: &crate::format::cert_v1::Certificate,
) -> Result<(), ProveError> {
    let mut text = serde_json::to_string_pretty(cert).map_err(|e| ProveError::Write {
        path: cert_path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    write_atomic(cert_path, text.as_bytes()).map_err(|source| ProveError::Write {
        path: cert_path.to_path_buf(),
        source,
    })
}

/// What the network searches read: the certificate, its loaded files and models.
struct NetworkCtx<'a> {
    cert_path: &'a Path,
    loaded: &'a integrity::Loaded,
    m: &'a IntervalModel,
    net: &'a crate::format::network::NetworkModel,
}

/// The sign hint (and, when the certificate claims sign, the decided areas it proves).
fn prove_sign(
    cert_path: &Path,
    loaded: &integrity::Loaded,
    m: &IntervalModel,
    opts: &ProveOptions,
    cert: &mut crate::format::cert_v1::Certificate,
    out: &mut Proved,
) -> Result<(), ProveError> {
    match find_sign(loaded, m, opts, 0..usize::MAX) {
        Some((hint, passes, covered)) => {
            (out.cover_passes, out.sign_covered) = (passes, covered);
            install_sign(cert_path, loaded.problem.dim, &hint, cert, out)
        }
        None => {
            if let Some(h) = cert.hints.as_mut() {
                h.sign = None;
            }
            Ok(())
        }
    }
}

/// The sign proofs of the cells `cells` (`None`: the classification does not apply), with
/// the cover passes run and the pieces they covered. A unicycle system's covered pieces
/// look up pieces of any cell, so they are searched only when `cells` holds every cell (a
/// shard's slice keeps its open-loop proofs).
fn find_sign(
    loaded: &integrity::Loaded,
    m: &IntervalModel,
    opts: &ProveOptions,
    cells: std::ops::Range<usize>,
) -> Option<(sign_hint::SignHint, usize, usize)> {
    let p = &loaded.problem;
    let depth = opts.sign_depth.unwrap_or_else(|| default_depth(p));
    let prover = match &loaded.network {
        Some(net) => {
            let values = sign::network_node_values(m, net);
            sign::SignProver::new(p, m, &values, depth, Some(sign::NETWORK_WITNESS_STEPS))
        }
        None => sign::SignProver::new(p, m, &loaded.values, depth, None),
    };
    let whole = cells.start == 0 && cells.end >= m.cell_count();
    prover.ok().map(|c| {
        let c = c.with_progress(opts.progress);
        let hint = c.prove_cells(m, cells);
        if whole {
            c.cover(m, hint)
        } else {
            (hint, 0, 0)
        }
    })
}

/// Writes the sign hint beside the certificate, names it in `hints.sign` and, when the
/// certificate claims sign, sets the decided areas it proves as claims.
fn install_sign(
    cert_path: &Path,
    dim: usize,
    hint: &sign_hint::SignHint,
    cert: &mut crate::format::cert_v1::Certificate,
    out: &mut Proved,
) -> Result<(), ProveError> {
    let (path, file) = write_hint(
        cert_path,
        sign_hint_name(cert_path),
        &sign_hint::encode(hint),
    )?;
    cert.hints.get_or_insert_with(Hints::default).sign = Some(file);
    let cells = decided_cells(hint, dim, crate::verify::sign::effective_depth(dim, 8));
    if cert.claims.has_sign() {
        // the claims state what the hint decides: a hint changed to decide less fails
        cert.claims.min_sign_inside_cells = Some(cells[0].clone());
        cert.claims.min_sign_outside_cells = Some(cells[1].clone());
    }
    out.sign_cells = Some(cells);
    out.sign = Some(path);
    out.sign_tokens = hint.tokens.len();
    out.sign_words = hint.words.len();
    Ok(())
}

/// One box search's result: its role in `hints`, the hint file's suffix, what it found.
pub struct FoundBoxes {
    pub role: &'static str,
    pub suffix: &'static str,
    pub found: boxes::Searched,
    pub seconds: f64,
}

/// The box searches of a network value: the residual's and the Lipschitz constant's, and
/// the HJB residual's for the travel cost (`steer`: the searches stop once they decide the
/// claims; `s.shard`: a slice of each partition's start cells).
fn find_boxes(
    ctx: &NetworkCtx<'_>,
    s: &network::NetworkSearch,
    claims: &crate::format::cert_v1::Claims,
) -> Result<Vec<FoundBoxes>, ProveError> {
    let NetworkCtx { loaded, m, net, .. } = *ctx;
    let p = &loaded.problem;
    let mut out = Vec::new();
    let t = Instant::now();
    let found = network::residual(p, m, net, s, &claims.bellman_residual)?;
    out.push(FoundBoxes {
        role: "hints.residual",
        suffix: "residual",
        found,
        seconds: t.elapsed().as_secs_f64(),
    });
    let t = Instant::now();
    let found = network::lipschitz(p, net, s, &claims.lipschitz);
    out.push(FoundBoxes {
        role: "hints.lipschitz",
        suffix: "lipschitz",
        found,
        seconds: t.elapsed().as_secs_f64(),
    });
    if p.cost.kind == crate::format::problem_v1::CostKind::Travel {
        let t = Instant::now();
        let found = network::hjb(p, m, net, s, &claims.hjb_residual);
        out.push(FoundBoxes {
            role: "hints.hjb_residual",
            suffix: "hjb",
            found,
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    Ok(out)
}

/// Writes a box hint beside the certificate and names it in `hints`.
fn install_boxes(
    cert_path: &Path,
    f: &FoundBoxes,
    cert: &mut crate::format::cert_v1::Certificate,
    out: &mut Proved,
) -> Result<(), ProveError> {
    let stem = crate::solve::write_cert::stem(cert_path);
    let (path, file) = write_hint(
        cert_path,
        format!("{stem}.{}.hint", f.suffix),
        &box_hint::encode(&f.found.hint),
    )?;
    let hints = cert.hints.get_or_insert_with(Hints::default);
    match f.role {
        "hints.residual" => hints.residual = Some(file),
        "hints.lipschitz" => hints.lipschitz = Some(file),
        _ => hints.hjb_residual = Some(file),
    }
    let (leaves, second) = f.found.hint.leaf_counts();
    out.boxes.push(BoxProved {
        role: f.role,
        path,
        sup: f.found.sup,
        lower: f.found.lower,
        leaves: leaves as usize,
        second: second as usize,
        bounded: f.found.bounded,
        stop: f.found.stop,
        seconds: f.seconds,
    });
    Ok(())
}

/// The box hints of a network value, searched and written.
fn prove_network(
    ctx: &NetworkCtx<'_>,
    s: &network::NetworkSearch,
    steer: bool,
    cert: &mut crate::format::cert_v1::Certificate,
    out: &mut Proved,
) -> Result<(), ProveError> {
    let claims = if steer {
        cert.claims.clone()
    } else {
        Default::default()
    };
    let travel = ctx.loaded.problem.cost.kind == crate::format::problem_v1::CostKind::Travel;
    for f in find_boxes(ctx, s, &claims)? {
        install_boxes(ctx.cert_path, &f, cert, out)?;
    }
    if !travel {
        if let Some(h) = cert.hints.as_mut() {
            h.hjb_residual = None;
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::format::sign_hint::{SignHint, INSIDE, OUTSIDE, SPLIT, UNDECIDED};

    #[test]
    fn claims_above_their_searches_bounds_are_kept_and_others_raised() {
        let b = |role: &'static str, sup: f64| BoxProved {
            role,
            path: PathBuf::new(),
            sup,
            lower: sup / 2.0,
            leaves: 1,
            second: 0,
            bounded: 1,
            stop: boxes::Stop::Budget,
            seconds: 0.0,
        };
        let mut claims = crate::format::cert_v1::Claims {
            bellman_residual: Some(Dec::literal("0.5")),
            lipschitz: Some(Dec::literal("1")),
            ..Default::default()
        };
        let boxes = [
            b("hints.residual", 0.25),
            b("hints.lipschitz", 12.5),
            // no claim, and a merged partition (no bound of its own)
            b("hints.hjb_residual", 3.0),
            b("hints.lipschitz", f64::NAN),
        ];
        let changes = unreached(&claims, &boxes);
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert_eq!(changes[0].change.name, "lipschitz");
        assert_eq!(changes[0].change.old.as_deref(), Some("1"));
        // its lower bound (half the bound, 6.25) is above the claim 1: it looks false
        assert!(changes[0].looks_false);
        assert!(changes[0].reason().contains("looks false"));
        // a claim between the lower bound and the bound: the search stopped short
        let short = crate::format::cert_v1::Claims {
            lipschitz: Some(Dec::literal("10")),
            ..Default::default()
        };
        let changes_short = unreached(&short, &boxes);
        assert_eq!(changes_short.len(), 1, "{changes_short:?}");
        assert!(!changes_short[0].looks_false);
        assert!(changes_short[0].reason().contains("budget"));
        raise(&mut claims, &changes);
        let l = claims.lipschitz.as_ref().unwrap().to_rational();
        assert!(
            l > num_rational::BigRational::from_float(12.5).unwrap(),
            "{l}"
        );
        assert_eq!(claims.bellman_residual, Some(Dec::literal("0.5")));
        assert_eq!(claims.hjb_residual, None);
    }

    #[test]
    fn decided_cells_counts_leaves_by_level() {
        // 2-D, cap 2: cell 0 inside; cell 1 split into inside, outside, undecided and a split
        // of four (inside, inside, outside, undecided); cell 2 outside
        let tokens = vec![
            INSIDE, SPLIT, INSIDE, OUTSIDE, UNDECIDED, SPLIT, INSIDE, INSIDE, OUTSIDE, UNDECIDED,
            OUTSIDE,
        ];
        let h = SignHint {
            dim: 2,
            cells: 3,
            tokens,
            words: Vec::new(),
        };
        let [i, o] = decided_cells(&h, 2, 2);
        // inside 1 + 1/4 + 2/16, outside 1/4 + 1/16 + 1
        let q = |s: &str| Dec::parse(s).unwrap().to_rational();
        assert_eq!(i.to_rational(), q("1.375"));
        assert_eq!(o.to_rational(), q("1.3125"));
    }
}
