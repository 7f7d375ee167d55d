//! `sign`: the value's sign against the proved classification of every cell (inside the
//! strict backward reachable tube: V < 0; outside: |V| <= zero_tolerance).

use crate::format::cert_v1::Claims;
use crate::format::decimal::Dec;
use crate::format::model::ProblemModel;
use crate::format::problem_v1::Mode;
use crate::format::report_v1::{CheckReport, Mismatch};
use crate::verify::exact::{print_lower, print_upper};
use crate::verify::ival::{self, Ival};
use crate::verify::model::{index_text, IntervalModel};
use crate::verify::report;
use crate::verify::sign::{CellClass, CellResult, Classifier, Unsupported, Verdict};
use num_rational::BigRational;
use std::collections::BTreeMap;

#[doc = include_str!("../../../proofs-notes/sign.md")]
pub mod note {}

/// Default zero tolerance when the certificate claims none.
pub const DEFAULT_ZERO_TOLERANCE: &str = "1e-9";
/// Mismatched cells listed in the table's detail.
const LISTED: usize = 20;

/// The classification of every cell.
pub struct SignResult {
    /// `None` when the problem is out of the classifier's scope (with the reason)
    pub cells: Result<Vec<CellResult>, Unsupported>,
    /// cell grid shape (n_k - 1 per axis)
    pub shape: Vec<usize>,
    pub depth: u32,
    pub outside_proved: bool,
}

impl SignResult {
    /// The top-level verdict per cell as int8 (0 undecided, 1 inside, 2 outside, 3 mixed).
    pub fn classes(&self) -> Vec<i8> {
        match &self.cells {
            Ok(c) => c.iter().map(|r| r.class as i8).collect(),
            Err(_) => vec![0; self.shape.iter().product()],
        }
    }
}

/// The claimed zero tolerance (or the default) as an exact rational.
pub fn zero_tolerance(claims: &Claims) -> Dec {
    claims
        .zero_tolerance
        .clone()
        .unwrap_or_else(|| Dec::literal(DEFAULT_ZERO_TOLERANCE))
}

/// Classifies every cell and evaluates the value's sign on the decided pieces.
pub fn compute(
    p: &ProblemModel,
    m: &IntervalModel,
    values: &[f64],
    v: &[Ival],
    claims: &Claims,
    depth: u32,
) -> SignResult {
    let zeta: BigRational = zero_tolerance(claims).to_rational();
    let shape: Vec<usize> = m.shape.iter().map(|&s| s - 1).collect();
    classified(Classifier::new(p, m, values, depth), shape, depth, |c| {
        c.run(m, v, m.cost, &zeta)
    })
}

/// The result of running `run` with the classifier, or of its absence (with the reason).
fn classified(
    c: Result<Classifier, Unsupported>,
    shape: Vec<usize>,
    depth: u32,
    run: impl FnOnce(&Classifier) -> Vec<CellResult>,
) -> SignResult {
    match c {
        Ok(c) => SignResult {
            cells: Ok(run(&c)),
            shape,
            depth: c.depth,
            outside_proved: c.proves_outside(),
        },
        Err(e) => SignResult {
            cells: Err(e),
            shape,
            depth,
            outside_proved: false,
        },
    }
}

fn cell_coords(m: &IntervalModel, cell: &[usize], level: u32, local: &[u64]) -> Vec<[String; 2]> {
    let denom = ival::point_u64(1u64 << level).unwrap_or(ival::ONE);
    cell.iter()
        .enumerate()
        .map(|(k, &i)| {
            let i = ival::point_u64(i as u64).unwrap_or(ival::ENTIRE);
            let l = ival::point_u64(local[k]).unwrap_or(ival::ENTIRE);
            let a = m.h[k].mul_add(i + l / denom, m.lo[k]);
            let b = m.h[k].mul_add(i + (l + ival::ONE) / denom, m.lo[k]);
            [print_lower(a.inf()), print_upper(b.sup())]
        })
        .collect()
}

/// The `sign` check row.
pub fn check(m: &IntervalModel, claims: &Claims, r: &SignResult) -> CheckReport {
    let allowed = claims.max_sign_mismatches.unwrap_or(0);
    let zeta = zero_tolerance(claims);
    let cells = match &r.cells {
        Ok(c) => c,
        Err(why) => {
            let reason = match why {
                Unsupported::Avoid => "avoid mode is classified for finite horizons and targets in at most 2 coordinates only: with an infinite horizon no witness can show that a control avoids the target forever",
                Unsupported::NotNilpotent => "the system matrix A is not nilpotent: the exact flow this check needs is not implemented",
            };
            let mut c = report::check(
                "sign",
                true,
                Some(format!("<= {allowed} mismatched cells")),
                Some("0 mismatched of 0 decided cells".into()),
                format!("every cell undecided ({reason}); the claim holds vacuously"),
            );
            c.cells = Some(BTreeMap::from([(
                "undecided".to_string(),
                r.classes().len() as u64,
            )]));
            return c;
        }
    };
    let mut counts: BTreeMap<String, u64> =
        ["inside", "outside", "undecided", "mixed", "mismatched"]
            .iter()
            .map(|k| (k.to_string(), 0))
            .collect();
    let mut area = [0u64; 3];
    let mut mismatches = Vec::new();
    let mut cell_idx = vec![0usize; r.shape.len()];
    for (flat, c) in cells.iter().enumerate() {
        let key = match c.class {
            CellClass::Inside => "inside",
            CellClass::Outside => "outside",
            CellClass::Undecided => "undecided",
            CellClass::Mixed => "mixed",
        };
        *counts.entry(key.into()).or_default() += 1;
        for (a, &ca) in area.iter_mut().zip(&c.area) {
            *a += ca;
        }
        if !c.mismatches.is_empty() {
            *counts.entry("mismatched".into()).or_default() += 1;
            let mut rem = flat;
            for k in (0..r.shape.len()).rev() {
                cell_idx[k] = rem % r.shape[k];
                rem /= r.shape[k];
            }
            for pm in &c.mismatches {
                mismatches.push(Mismatch {
                    cell: cell_idx.clone(),
                    proved: if pm.verdict == Verdict::Inside {
                        "inside"
                    } else {
                        "outside"
                    }
                    .into(),
                    piece: cell_coords(m, &cell_idx, pm.level, &pm.local),
                    value: [print_lower(pm.value_lo), print_upper(pm.value_hi)],
                });
            }
        }
    }
    let mismatched = counts.get("mismatched").copied().unwrap_or(0);
    let total: u64 = area.iter().sum::<u64>().max(1);
    // area fractions for the report only (not a verdict): exact integer ratios printed
    let frac = |x: u64| -> f64 { ratio(x, total) };
    let mismatched_area: u64 = cells
        .iter()
        .map(|c| {
            c.mismatches
                .iter()
                .map(|pm| crate::verify::sign::piece_area(r.shape.len(), r.depth, pm.level))
                .sum::<u64>()
        })
        .sum();
    let area_fraction = BTreeMap::from([
        ("inside".to_string(), frac(area[0])),
        ("outside".to_string(), frac(area[1])),
        ("undecided".to_string(), frac(area[2])),
        ("mismatched".to_string(), frac(mismatched_area)),
    ]);
    let pass = mismatched <= allowed;
    let listed: Vec<String> = mismatches
        .iter()
        .take(LISTED)
        .map(|x| {
            format!(
                "cell {} proved {}, piece {}, V in [{}, {}]",
                index_text(&x.cell),
                x.proved,
                x.piece
                    .iter()
                    .map(|p| format!("[{}, {}]", p[0], p[1]))
                    .collect::<Vec<_>>()
                    .join(" x "),
                x.value[0],
                x.value[1]
            )
        })
        .collect();
    let n = |k: &str| counts.get(k).copied().unwrap_or(0);
    let mut detail = format!(
        "cells: {} inside (V < 0 required), {} outside (|V| <= {zeta} required), {} undecided, {} mixed (bisection depth {}); area: inside {:.4}, outside {:.4}, undecided {:.4}; {} mismatched cells{}",
        n("inside"),
        n("outside"),
        n("undecided"),
        n("mixed"),
        r.depth,
        frac(area[0]),
        frac(area[1]),
        frac(area[2]),
        mismatched,
        if pass { String::new() } else { format!(" > claimed {allowed}") }
    );
    if m.mode == Mode::Avoid {
        detail.push_str("; avoid mode: inside = every control in U reaches the open target before T (the reachable set at a step time lies in it), outside = some control keeps out of it on [0, T] (a witness, or no control reaches it at all)");
    }
    if !r.outside_proved {
        detail.push_str("; outside cannot be proved here (infinite horizon: a state may reach the target after any finite time; or a target in more than 2 coordinates), so only inside cells are decided");
    }
    if !listed.is_empty() {
        detail.push_str(&format!(
            "; mismatches (first {}): {}",
            listed.len().min(LISTED),
            listed.join("; ")
        ));
    }
    let mut c = report::check(
        "sign",
        pass,
        Some(format!(
            "<= {allowed} mismatched cells, zero_tolerance {zeta}"
        )),
        Some(format!("{mismatched} mismatched cells")),
        detail,
    );
    c.cells = Some(counts);
    c.area_fraction = Some(area_fraction);
    c.mismatches = Some(mismatches);
    c
}

/// x / total as the nearest f64, for display (integers below 2^53 convert exactly).
fn ratio(x: u64, total: u64) -> f64 {
    // the division of two exactly converted integers: a display value, not a bound
    let (a, b) = (
        ival::point_u64(x.min((1 << 53) - 1)),
        ival::point_u64(total.min((1 << 53) - 1)),
    );
    match (a, b) {
        (Some(a), Some(b)) => ival::mid(a / b),
        _ => 0.0,
    }
}

/// Whether the certificate makes a sign claim (then `sign` runs).
pub fn claimed(claims: &Claims) -> bool {
    claims.zero_tolerance.is_some() || claims.max_sign_mismatches.is_some()
}

/// The mode the classification assumes.
pub fn supported_mode(mode: Mode) -> bool {
    mode == Mode::Reach
}

/// Longest inside witness tried for a network value (then the cell stays undecided); at
/// most 400 steps also enables the two-phase bang-bang candidates, which need no value.
const NETWORK_WITNESS_STEPS: usize = 160;

/// Most extra bisections of a decided piece when the network's bound on it does not settle
/// its sign requirement (a tighter bound, never a different requirement).
const NETWORK_PIECE_REFINE: u32 = 2;

/// Classifies every cell and bounds a network value on every decided piece with its Taylor
/// models (proofs-notes/network_residual.md, "Sign"). The witness search is guided by the
/// network's values at the grid nodes (any guidance is sound: witnesses are verified).
pub fn compute_network(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
    claims: &Claims,
    depth: u32,
) -> SignResult {
    use crate::verify::network::forward::NetEval;
    use crate::verify::network::residual::{Grid, Piece};
    use rayon::prelude::*;
    let zeta: BigRational = zero_tolerance(claims).to_rational();
    let shape: Vec<usize> = m.shape.iter().map(|&s| s - 1).collect();
    let eval = NetEval::new(net, m.dim);
    let values: Vec<f64> = (0..m.node_count)
        .into_par_iter()
        .map(|flat| {
            let idx = m.multi_index(flat);
            let x: Vec<f64> = idx
                .iter()
                .enumerate()
                .map(|(k, &i)| m.x[k].get(i).map_or(0.0, |&v| ival::mid(v)))
                .collect();
            ival::mid(eval.at_point(&x))
        })
        .collect();
    let grid = Grid::new(p, &shape);
    let strides: Vec<usize> = {
        let mut s = vec![1usize; shape.len()];
        for k in (0..shape.len().saturating_sub(1)).rev() {
            s[k] = s[k + 1] * shape[k + 1];
        }
        s
    };
    fn range(
        eval: &NetEval,
        grid: &Grid,
        piece: &Piece,
        extra: u32,
        zeta: (f64, f64),
    ) -> (f64, f64) {
        let (c, r) = grid.center_radius(piece);
        let x: Vec<_> = (0..c.len())
            .map(|i| {
                let mut t = crate::verify::network::taylor::ITm::constant(
                    eval.lay,
                    ival::point(c[i]).unwrap_or(ival::ENTIRE),
                );
                t.coef[1 + i] = ival::point(r[i]).unwrap_or(ival::ENTIRE);
                t
            })
            .collect();
        let v = eval.eval(&x).range(eval.lay);
        let (lo, hi) = (v.inf(), v.sup());
        let settled = hi < 0.0 || (lo >= zeta.0 && hi <= zeta.1);
        if settled || extra == 0 {
            return (lo, hi);
        }
        let n = c.len();
        let mut out = (f64::INFINITY, f64::NEG_INFINITY);
        for child in 0..(1u64 << n) {
            let kid = Piece {
                cell: piece.cell,
                level: piece.level + 1,
                local: (0..n)
                    .map(|k| 2 * piece.local[k] + (child >> k & 1))
                    .collect(),
            };
            let (a, b) = range(eval, grid, &kid, extra - 1, zeta);
            out = (out.0.min(a), out.1.max(b));
        }
        out
    }
    // steering only: which pieces to bisect further
    let zeta_f = (
        crate::verify::exact::enclose(&-zeta.clone()).sup(),
        crate::verify::exact::enclose(&zeta).inf(),
    );
    let bound = |idx: &[usize], _base: usize, level: u32, local: &[u64]| {
        let cell: usize = idx.iter().zip(&strides).map(|(i, s)| i * s).sum();
        let piece = Piece {
            cell,
            level,
            local: local.to_vec(),
        };
        range(&eval, &grid, &piece, NETWORK_PIECE_REFINE, zeta_f)
    };
    // a network's values guide the greedy witness poorly where |V| is tiny
    let c = Classifier::new(p, m, &values, depth).map(|mut c| {
        c.limit_witness_steps(NETWORK_WITNESS_STEPS);
        c
    });
    classified(c, shape, depth, |c| c.run_with(m, m.cost, &zeta, &bound))
}
