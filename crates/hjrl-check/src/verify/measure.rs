//! What the checks measured, before any claim is judged: the proved numbers of a whole run
//! or of one shard's slice ([`super::shard`]). Judging (`super::judge`) turns a
//! [`Measured`] into the report's rows; an unsharded run judges what it measured, `combine`
//! judges the [`Measured::merge`] of every shard's, so both give the same rows by
//! construction wherever the merge equals the unsharded measurement
//! (proofs-notes/sharding.md states where: everywhere but an early-stopped `sign`).

use super::checks::{self, bellman_residual, finite_horizon, hjb_residual, integrity, lipschitz};
use super::interval_model::{HorizonSteps, IntervalModel};
use super::ival::Ival;
use super::network::partition::{CellBox, Outcome, MAX_LEVEL};
use super::report::Progress;
use super::shard::Shard;
use super::Options;
use crate::format::box_hint::BoxHint;
use crate::format::network::NetworkModel;
use crate::format::problem_v1::CostKind;
use checks::sign::{SignResult, SignTally};

/// The grid checks' measurements.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridMeasured {
    /// infinite horizon: one interval sweep (sliced by nodes)
    pub residual: Option<bellman_residual::Residual>,
    /// finite horizon: the K-step recursion (shard 0)
    pub finite: Option<finite_horizon::FiniteResult>,
    /// the interpolant's Lipschitz constant (shard 0)
    pub lipschitz: Option<lipschitz::GridLipschitz>,
    /// `sign` when claimed with a usable hint (sliced by cells)
    pub sign: Option<SignTally>,
}

/// The network checks' measurements (each sliced by its hint's start cells); `Err`: why
/// the hint could not be used.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetMeasured {
    pub residual: Result<Outcome, String>,
    pub lipschitz: Result<lipschitz::NetLipParts, String>,
    /// travel cost only
    pub hjb: Option<Result<Outcome, String>>,
    pub sign: Option<SignTally>,
}

/// A whole run's or one shard's measurements.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Measured {
    Grid(GridMeasured),
    Network(NetMeasured),
}

/// The sign check's cells: their grid shape and one class per cell (`--cells-out`).
pub type CellClasses = (Vec<usize>, Vec<i8>);

/// The box hint as parsed, or why there is none to use.
pub fn usable(h: &integrity::Parsed<BoxHint>) -> Result<&BoxHint, String> {
    match h {
        None => Err("missing".into()),
        Some(Err(why)) => Err(format!("rejected: {why}")),
        Some(Ok(h)) => Ok(h),
    }
}

/// The start cells of a box hint.
fn start_cells(h: &BoxHint) -> usize {
    h.cells.iter().fold(1usize, |c, &k| {
        c.saturating_mul(usize::try_from(k).unwrap_or(usize::MAX))
    })
}

/// The sign claim and hint, when the certificate claims `sign` and its hint parsed.
fn sign_inputs(
    loaded: &integrity::Loaded,
) -> Option<(
    super::claims::SignClaim,
    &crate::format::sign_hint::SignHint,
)> {
    let claim = super::claims::Ledger::new(loaded.cert.claims.clone()).sign()?;
    let hint = loaded.hints.sign.as_ref()?.as_ref().ok()?;
    Some((claim, hint))
}

/// The cells of `m`'s sign check ([`IntervalModel::cell_shape`]).
fn sign_cells(m: &IntervalModel) -> usize {
    m.cell_count()
}

/// The tally of `r` (cells from `first`), and the classes when `shard` is the whole run.
fn sign_out(r: &SignResult, first: usize, shard: Shard) -> (SignTally, Option<CellClasses>) {
    let classes = shard.whole().then(|| (r.shape.clone(), r.classes()));
    (checks::sign::tally(r, first), classes)
}

/// Measures the checks of a grid value on `shard`'s slice (`v`: the values as points).
pub fn grid(
    loaded: &integrity::Loaded,
    m: &IntervalModel,
    v: &[Ival],
    opts: &Options,
    shard: Shard,
    progress: &Progress,
) -> (GridMeasured, Option<CellClasses>, std::time::Duration) {
    let t0 = std::time::Instant::now();
    let (residual, finite) = match m.horizon {
        HorizonSteps::Infinite => {
            let nodes = shard.range(m.node_count);
            let r = bellman_residual::compute_slice(m, v, nodes, progress);
            (Some(r), None)
        }
        HorizonSteps::Finite { steps } => {
            let r = shard
                .first()
                .then(|| finite_horizon::compute(m, v, steps, progress));
            (None, r)
        }
    };
    let sweeps = t0.elapsed();
    let lipschitz = shard
        .first()
        .then(|| lipschitz::compute_grid(&loaded.problem, m, &loaded.values, v));
    let mut classes = None;
    let sign = sign_inputs(loaded).map(|(claim, hint)| {
        let stop = (!opts.classify_all).then(|| claim.max_sign_mismatches.unwrap_or(0));
        let cells = shard.range(sign_cells(m));
        let first = cells.start;
        let r = checks::sign::compute_slice(&loaded.problem, m, v, &claim, stop, hint, cells);
        let (t, c) = sign_out(&r, first, shard);
        classes = c;
        t
    });
    let g = GridMeasured {
        residual,
        finite,
        lipschitz,
        sign,
    };
    (g, classes, sweeps)
}

/// Measures the checks of a network value on `shard`'s slice of every hint.
pub fn network(
    loaded: &integrity::Loaded,
    net: &NetworkModel,
    m: &IntervalModel,
    shard: Shard,
) -> (NetMeasured, Option<CellClasses>) {
    let p = &loaded.problem;
    let residual = usable(&loaded.hints.residual).and_then(|h| {
        bellman_residual::compute_network_slice(p, m, net, h, shard.range(start_cells(h)))
    });
    let lip = usable(&loaded.hints.lipschitz)
        .and_then(|h| lipschitz::compute_network_slice(p, net, h, shard.range(start_cells(h))));
    let hjb = (m.cost == CostKind::Travel).then(|| {
        usable(&loaded.hints.hjb_residual)
            .and_then(|h| hjb_residual::compute_slice(p, m, net, h, shard.range(start_cells(h))))
    });
    let mut classes = None;
    let sign = sign_inputs(loaded).map(|(claim, hint)| {
        let cells = shard.range(sign_cells(m));
        let first = cells.start;
        let r = checks::sign::compute_network(p, m, net, &claim, hint, cells);
        let (t, c) = sign_out(&r, first, shard);
        classes = c;
        t
    });
    let n = NetMeasured {
        residual,
        lipschitz: lip,
        hjb,
        sign,
    };
    (n, classes)
}

/// Merges two optional measurements (`f` when both are present).
fn either<T>(a: Option<T>, b: Option<T>, f: impl FnOnce(T, T) -> T) -> Option<T> {
    match (a, b) {
        (Some(a), Some(b)) => Some(f(a, b)),
        (a, None) => a,
        (None, b) => b,
    }
}

/// Merges two measurements of a hint's slices: the first error stays.
fn both<T>(
    a: Result<T, String>,
    b: Result<T, String>,
    f: impl FnOnce(T, T) -> T,
) -> Result<T, String> {
    match (a, b) {
        (Ok(a), Ok(b)) => Ok(f(a, b)),
        (Err(e), _) | (Ok(_), Err(e)) => Err(e),
    }
}

fn merge_lip(a: lipschitz::NetLipParts, b: lipschitz::NetLipParts) -> lipschitz::NetLipParts {
    lipschitz::NetLipParts {
        out: a.out.merge(b.out),
        ..a
    }
}

impl Measured {
    /// The measurements of `self`'s slice followed by `next`'s (shards in index order).
    pub fn merge(self, next: Measured) -> Result<Measured, String> {
        match (self, next) {
            (Measured::Grid(a), Measured::Grid(b)) => Ok(Measured::Grid(GridMeasured {
                residual: either(a.residual, b.residual, |x, y| x.merge(y)),
                finite: either(a.finite, b.finite, |x, _| x),
                lipschitz: either(a.lipschitz, b.lipschitz, |x, _| x),
                sign: either(a.sign, b.sign, SignTally::merge),
            })),
            (Measured::Network(a), Measured::Network(b)) => Ok(Measured::Network(NetMeasured {
                residual: both(a.residual, b.residual, Outcome::merge),
                lipschitz: both(a.lipschitz, b.lipschitz, merge_lip),
                hjb: either(a.hjb, b.hjb, |x, y| both(x, y, Outcome::merge)),
                sign: either(a.sign, b.sign, SignTally::merge),
            })),
            _ => Err("the partials mix a grid value and a network value".into()),
        }
    }
}

/// The longest exact Lipschitz constant (`p/q`) a partial may carry: the constant of a
/// grid is a sum of f64 differences over rational spacings, a few hundred digits at most.
const MAX_EXACT_DIGITS: usize = 4096;

/// Whether `b` is a box of a partition with `cells` start cells in dimension `n`.
fn box_fits(b: &CellBox, cells: usize, n: usize) -> bool {
    b.cell < cells
        && b.level <= MAX_LEVEL
        && b.local.len() == n
        && b.local.iter().all(|&l| l < (1u64 << b.level))
}

/// Whether a merged outcome covers a hint of `cells` start cells in dimension `n`.
fn outcome_fits(o: &Outcome, cells: usize, n: usize) -> bool {
    o.per_cell.len() == cells && box_fits(&o.worst, cells, n) && box_fits(&o.lower_at, cells, n)
}

/// Whether a merged sign tally fits `m`'s cells (shape, indices, pieces).
fn tally_fits(t: &SignTally, m: &IntervalModel) -> bool {
    let cells = sign_cells(m);
    t.shape == m.cell_shape()
        && t.depth <= 16
        && t.rejected.as_ref().is_none_or(|e| e.cell < cells)
        && t.mismatches.iter().all(|(c, pm)| {
            *c < cells
                && pm.level <= t.depth
                && pm.local.len() == m.dim
                && pm.local.iter().all(|&l| l < (1u64 << pm.level))
        })
}

/// Checks that merged measurements are whole and fit the certificate (every index in range),
/// so that judging them cannot go out of bounds; `Err` says what does not fit.
pub fn validate(
    me: &Measured,
    loaded: &integrity::Loaded,
    m: &IntervalModel,
) -> Result<(), String> {
    let claimed_sign = sign_inputs(loaded).is_some();
    let ok = match me {
        Measured::Grid(g) => {
            let nodes = m.node_count;
            let structure_ok = |s: &super::operator::Structure| {
                s.first_bad
                    .is_none_or(|(n, a, _)| n < nodes && a < m.shift.len())
            };
            let sweep_ok = match (m.horizon, &g.residual, &g.finite) {
                (HorizonSteps::Infinite, Some(r), None) => {
                    r.node < nodes && structure_ok(&r.structure)
                }
                (HorizonSteps::Finite { steps }, None, Some(f)) => {
                    f.steps == steps
                        && f.node < nodes
                        && f.widest_node < nodes
                        && structure_ok(&f.structure)
                }
                _ => false,
            };
            let lip_ok = g.lipschitz.as_ref().is_some_and(|l| {
                l.exact
                    .as_ref()
                    .is_none_or(|(q, c)| *c < m.node_count.max(1) && q.len() <= MAX_EXACT_DIGITS)
            });
            loaded.network.is_none()
                && sweep_ok
                && lip_ok
                && g.sign.is_some() == claimed_sign
                && g.sign.as_ref().is_none_or(|t| tally_fits(t, m))
        }
        Measured::Network(nm) => {
            let fits = |r: &Result<Outcome, String>, h: &integrity::Parsed<BoxHint>| match (
                r,
                usable(h),
            ) {
                (Ok(o), Ok(h)) => outcome_fits(o, start_cells(h), m.dim),
                (Err(_), _) => true,
                (Ok(_), Err(_)) => false,
            };
            let lip = nm.lipschitz.clone().map(|l| l.out);
            let hjb_ok = match &nm.hjb {
                Some(r) => m.cost == CostKind::Travel && fits(r, &loaded.hints.hjb_residual),
                None => m.cost != CostKind::Travel,
            };
            loaded.network.is_some()
                && fits(&nm.residual, &loaded.hints.residual)
                && fits(&lip, &loaded.hints.lipschitz)
                && hjb_ok
                && nm.sign.is_some() == claimed_sign
                && nm.sign.as_ref().is_none_or(|t| tally_fits(t, m))
        }
    };
    if ok {
        Ok(())
    } else {
        Err("the merged partial results do not fit the certificate (a check is missing, or an index or a piece lies outside its grid or hint)".into())
    }
}
