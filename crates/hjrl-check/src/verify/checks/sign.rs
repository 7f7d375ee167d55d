//! `sign`: the value's sign against the proved classification of every cell (inside the
//! strict backward reachable tube: V < 0; outside: |V| <= zero_tolerance for the travel
//! cost, V >= -zero_tolerance for the reach cost).

use crate::format::decimal::Dec;
use crate::format::problem_model::ProblemModel;
use crate::format::problem_v1::Mode;
use crate::format::report_v1::{CheckReport, Mismatch};
use crate::format::sign_hint::SignHint;
use crate::verify::claims::SignClaim;
use crate::verify::exact::{print_lower, print_upper};
use crate::verify::interval_model::{index_text, IntervalModel};
use crate::verify::ival::{self, Ival};
use crate::verify::report;
use crate::verify::sign::{
    CellClass, Classified, Classifier, HintError, HintIndex, Requirement, Unsupported, Verdict,
};
use num_rational::BigRational;
use std::collections::BTreeMap;

#[doc = include_str!("../../../../../proofs-notes/sign.md")]
pub mod note {}

/// Default zero tolerance when the certificate claims none.
pub const DEFAULT_ZERO_TOLERANCE: &str = "1e-9";
/// Mismatched cells listed in the table's detail.
const LISTED: usize = 20;

/// The classification of every cell.
pub struct SignResult {
    /// `None` when the problem is out of the classifier's scope (with the reason)
    pub cells: Result<Vec<crate::verify::sign::CellResult>, Unsupported>,
    /// cell grid shape (n_k - 1 per clamped axis, n_k per periodic one)
    pub shape: Vec<usize>,
    pub depth: u32,
    pub outside_proved: bool,
    /// the classification stopped once the mismatches decided the verdict: `cells` is a
    /// prefix (C order) of the cells
    pub stopped_early: bool,
    /// the first cell whose hinted proof did not hold: the claim fails
    pub rejected: Option<HintError>,
}

impl SignResult {
    /// The top-level verdict per cell as int8 (0 undecided, 1 inside, 2 outside, 3 mixed);
    /// cells not classified (an early stop) are 0.
    pub fn classes(&self) -> Vec<i8> {
        let total: usize = self.shape.iter().product();
        let mut out = match &self.cells {
            Ok(c) => c.iter().map(|r| r.class as i8).collect(),
            Err(_) => Vec::new(),
        };
        out.resize(total, 0);
        out
    }
}

/// The claimed zero tolerance (or the default).
pub fn zero_tolerance(claim: &SignClaim) -> Dec {
    claim
        .zero_tolerance
        .clone()
        .unwrap_or_else(|| Dec::literal(DEFAULT_ZERO_TOLERANCE))
}

/// Checks the hinted proofs of the cells `cells` (flat, C order: all of them, or a shard's
/// slice) and evaluates the value's sign on their decided pieces; the whole hint is indexed
/// first (a hint of the wrong shape is rejected before any cell). With `stop_after =
/// Some(k)` it stops after the chunk of cells that brings the mismatches above k (the
/// verdict is then decided and `stopped_early` says so).
pub fn compute_slice(
    p: &ProblemModel,
    m: &IntervalModel,
    v: &[Ival],
    claim: &SignClaim,
    stop_after: Option<u64>,
    hint: &SignHint,
    cells: std::ops::Range<usize>,
) -> SignResult {
    let zeta: BigRational = zero_tolerance(claim).to_rational();
    let shape = m.cell_shape();
    classified(Classifier::new(p, m), shape, hint, |c, src| {
        c.run(m, v, m.cost, &zeta, stop_after, src, cells)
    })
}

/// What the `sign` row is made of: the counts of a run of consecutive cells (a shard's
/// slice, or all of them), mergeable in cell order ([`SignTally::merge`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SignTally {
    /// the cell grid's shape (n_k - 1 per clamped axis, n_k per periodic one)
    pub shape: Vec<usize>,
    pub depth: u32,
    pub outside_proved: bool,
    /// the problem is out of the classifier's scope
    pub unsupported: Option<Unsupported>,
    /// the first cell whose hinted proof did not hold
    pub rejected: Option<HintError>,
    pub stopped_early: bool,
    /// cells inside, outside, undecided, mixed, mismatched
    pub counts: [u64; 5],
    /// area inside, outside, undecided, in units of 2^(-n depth) cells
    pub area: [u64; 3],
    pub mismatched_area: u64,
    /// every mismatched piece with its cell (flat, C order), in cell order
    pub mismatches: Vec<(usize, crate::verify::sign::PieceMismatch)>,
}

/// The tally of `r`, whose cells start at flat cell `first`.
pub fn tally(r: &SignResult, first: usize) -> SignTally {
    let mut t = SignTally {
        shape: r.shape.clone(),
        depth: r.depth,
        outside_proved: r.outside_proved,
        unsupported: r.cells.as_ref().err().cloned(),
        rejected: r.rejected.clone(),
        stopped_early: r.stopped_early,
        counts: [0; 5],
        area: [0; 3],
        mismatched_area: 0,
        mismatches: Vec::new(),
    };
    let cells = r.cells.as_deref().unwrap_or(&[]);
    for (k, c) in cells.iter().enumerate() {
        let slot = match c.class {
            CellClass::Inside => 0,
            CellClass::Outside => 1,
            CellClass::Undecided => 2,
            CellClass::Mixed => 3,
        };
        t.counts[slot] += 1;
        for (a, &ca) in t.area.iter_mut().zip(&c.area) {
            *a += ca;
        }
        if !c.mismatches.is_empty() {
            t.counts[4] += 1;
        }
        for pm in &c.mismatches {
            t.mismatched_area = t
                .mismatched_area
                .saturating_add(crate::verify::sign::piece_area(
                    r.shape.len(),
                    r.depth,
                    pm.level,
                ));
            t.mismatches.push((first + k, pm.clone()));
        }
    }
    t
}

impl SignTally {
    /// The tally of `self`'s cells followed by `next`'s (the first rejection wins: the
    /// unsharded walk stops there).
    pub fn merge(mut self, next: SignTally) -> SignTally {
        if self.rejected.is_some() {
            return self;
        }
        self.rejected = next.rejected;
        self.stopped_early |= next.stopped_early;
        for (a, b) in self.counts.iter_mut().zip(next.counts) {
            *a = a.saturating_add(b);
        }
        for (a, b) in self.area.iter_mut().zip(next.area) {
            *a = a.saturating_add(b);
        }
        self.mismatched_area = self.mismatched_area.saturating_add(next.mismatched_area);
        self.mismatches.extend(next.mismatches);
        self
    }
}

/// The result of running `run` with the classifier and the hint (indexed first: a hint of
/// the wrong shape is rejected before any cell), or of the classifier's absence.
fn classified(
    c: Result<Classifier, Unsupported>,
    shape: Vec<usize>,
    hint: &SignHint,
    run: impl FnOnce(&Classifier, (&SignHint, &HintIndex)) -> Classified,
) -> SignResult {
    let mut out = SignResult {
        cells: Ok(Vec::new()),
        shape,
        depth: 0,
        outside_proved: false,
        stopped_early: false,
        rejected: None,
    };
    let c = match c {
        Ok(c) => c,
        Err(e) => {
            out.cells = Err(e);
            return out;
        }
    };
    out.outside_proved = c.proves_outside();
    let cells: usize = out.shape.iter().product();
    let index = match c.index_hint(hint, cells) {
        Ok(ix) => ix,
        Err(e) => {
            out.rejected = Some(e);
            return out;
        }
    };
    let r = run(&c, (hint, &index));
    out.cells = Ok(r.cells);
    out.depth = r.depth;
    out.stopped_early = !r.complete && r.rejected.is_none();
    out.rejected = r.rejected;
    out
}

/// The row of sign claims without `hints.sign`: for a problem out of the classifier's scope
/// the row of a check that decided nothing (no hint could help), else a failure saying the
/// hint is missing (the checker never searches).
pub fn missing_hint_row(
    p: &ProblemModel,
    m: &IntervalModel,
    claim: &SignClaim,
    allow_undecided: bool,
) -> CheckReport {
    if let Err(why) = Classifier::scope(p) {
        let cells: usize = m.cell_count();
        return nothing_decided(
            claim,
            unsupported_reason(&why),
            cells as u64,
            allow_undecided,
        );
    }
    report::check(
        "sign",
        false,
        None,
        Some("no hint".into()),
        format!(
            "the certificate claims {} but has no hints.sign: the checker checks the pieces and witnesses a hint gives and never searches for them; `hjrl prove CERT` writes the hint (`hjrl solve` does by default)",
            claim.names().join(", ")
        ),
    )
}

/// The failed row of a `hints.sign` file that is not a valid `hjrl/sign-hint/v1` layout.
pub fn malformed_hint_row(why: &str) -> CheckReport {
    report::check(
        "sign",
        false,
        None,
        Some("hint rejected".into()),
        format!("hints.sign is rejected: {why}; the checker checks the hint's proofs as given and never searches for others (`hjrl prove` writes hints)"),
    )
}

/// The failed row of a rejected hint: which cell, and why.
fn rejected_row(shape: &[usize], e: &HintError) -> CheckReport {
    let cell = flat_cell(shape, e.cell);
    report::check(
        "sign",
        false,
        None,
        Some("hint rejected".into()),
        format!(
            "hints.sign is rejected at cell {} (flat {}): {}; the checker checks the hint's proofs as given and never searches for others (`hjrl prove` writes hints)",
            index_text(&cell),
            e.cell,
            e.why
        ),
    )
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

/// The multi-index of flat cell `flat` (C order) in a grid of `shape` cells.
fn flat_cell(shape: &[usize], flat: usize) -> Vec<usize> {
    let mut cell = vec![0usize; shape.len()];
    let mut rem = flat;
    for k in (0..shape.len()).rev() {
        cell[k] = rem % shape[k].max(1);
        rem /= shape[k].max(1);
    }
    cell
}

/// Why nothing was decided, for a problem out of the classifier's scope.
fn unsupported_reason(why: &Unsupported) -> &'static str {
    match why {
        Unsupported::Avoid => "avoid mode is classified for finite horizons and targets in at most 2 coordinates only: with an infinite horizon no witness can show that a control avoids the target forever",
        Unsupported::NotNilpotent => "the system matrix A is not nilpotent: the exact flow this check needs is not implemented",
        Unsupported::Nonlinear => "no proof method applies: a linear system with a game or a periodic axis, or a unicycle system outside the unicycle proofs' scope (the target on the position axes, both clamped; proofs-notes/sign.md)",
    }
}

/// The row of a sign claim no cell could test: a failed `unchecked_claim` (nothing was
/// checked), or with `allow_undecided` a `sign` pass that says it holds only vacuously. A
/// claimed positive area (`min_sign_inside_cells`, `min_sign_outside_cells`) is false when
/// nothing is decided: the row then fails, flag or not.
fn nothing_decided(claim: &SignClaim, why: &str, cells: u64, allow_undecided: bool) -> CheckReport {
    let allowed = claim.max_sign_mismatches.unwrap_or(0);
    let short = area_shortfalls(claim, [0, 0], 0);
    let mut c = if !short.is_empty() {
        report::check(
            "sign",
            false,
            Some(expected_text(claim, allowed, &zero_tolerance(claim))),
            Some("0 cells decided".into()),
            format!("every cell undecided ({why}); {}", short.join("; ")),
        )
    } else if allow_undecided {
        report::check(
            "sign",
            true,
            Some(format!("<= {allowed} mismatched cells")),
            Some("0 mismatched of 0 decided cells".into()),
            format!("every cell undecided ({why}); nothing was checked: the claim holds only vacuously (--allow-undecided)"),
        )
    } else {
        let names = claim.names();
        crate::verify::checks::unchecked_claim(
            &names.join(", "),
            &format!("the sign check decided no cell: {why}; --allow-undecided accepts the vacuous statement"),
        )
    };
    c.cells = Some(BTreeMap::from([("undecided".to_string(), cells)]));
    c
}

/// The `sign` check row. A claim whose check decided no cell at all fails as an
/// `unchecked_claim` unless `allow_undecided` (then it passes, saying it is vacuous).
pub fn check(
    m: &IntervalModel,
    claim: &SignClaim,
    r: &SignTally,
    allow_undecided: bool,
) -> CheckReport {
    let allowed = claim.max_sign_mismatches.unwrap_or(0);
    let zeta = zero_tolerance(claim);
    let ncells = r.shape.iter().product::<usize>() as u64;
    if let Some(e) = &r.rejected {
        return rejected_row(&r.shape, e);
    }
    if let Some(why) = &r.unsupported {
        return nothing_decided(claim, unsupported_reason(why), ncells, allow_undecided);
    }
    let names = ["inside", "outside", "undecided", "mixed", "mismatched"];
    let counts: BTreeMap<String, u64> = names
        .iter()
        .zip(r.counts)
        .map(|(k, c)| (k.to_string(), c))
        .collect();
    let area = r.area;
    let mismatches: Vec<Mismatch> = r
        .mismatches
        .iter()
        .map(|(flat, pm)| {
            let cell_idx = flat_cell(&r.shape, *flat);
            Mismatch {
                proved: if pm.verdict == Verdict::Inside {
                    "inside"
                } else {
                    "outside"
                }
                .into(),
                piece: cell_coords(m, &cell_idx, pm.level, &pm.local),
                value: [print_lower(pm.value_lo), print_upper(pm.value_hi)],
                cell: cell_idx,
            }
        })
        .collect();
    if area[0] == 0 && area[1] == 0 {
        let why = if r.outside_proved {
            "no cell or piece was proved inside or outside".to_string()
        } else {
            format!("no cell or piece was proved inside, and {OUTSIDE_NOT_PROVED}")
        };
        return nothing_decided(claim, &why, ncells, allow_undecided);
    }
    let mismatched = counts.get("mismatched").copied().unwrap_or(0);
    let total: u64 = area.iter().fold(0u64, |s, &a| s.saturating_add(a)).max(1);
    // area fractions for the report only (not a verdict): exact integer ratios printed
    let frac = |x: u64| -> f64 { ratio(x, total) };
    let mismatched_area = r.mismatched_area;
    let area_fraction = BTreeMap::from([
        ("inside".to_string(), frac(area[0])),
        ("outside".to_string(), frac(area[1])),
        ("undecided".to_string(), frac(area[2])),
        ("mismatched".to_string(), frac(mismatched_area)),
    ]);
    let unit = r.shape.len().saturating_mul(r.depth as usize);
    let short = area_shortfalls(claim, [area[0], area[1]], unit);
    let pass = mismatched <= allowed && short.is_empty();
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
        "cells: {} inside ({} required), {} outside ({} required), {} undecided, {} mixed (bisection depth {}); area: inside {:.4}, outside {:.4}, undecided {:.4}; {} mismatched cells{}",
        n("inside"),
        Requirement::of(Verdict::Inside, m.cost).text(&zeta),
        n("outside"),
        Requirement::of(Verdict::Outside, m.cost).text(&zeta),
        n("undecided"),
        n("mixed"),
        r.depth,
        frac(area[0]),
        frac(area[1]),
        frac(area[2]),
        mismatched,
        if pass { String::new() } else { format!(" > claimed {allowed}") }
    );
    detail.push_str(&format!(
        "; proved area in cells: inside {}, outside {}",
        cells_text(area[0], unit),
        cells_text(area[1], unit)
    ));
    for s in &short {
        detail.push_str(&format!("; {s}"));
    }
    if m.mode == Mode::Avoid {
        detail.push_str("; avoid mode: inside = every control in U reaches the open target before T (the reachable set at a step time lies in it), outside = some control keeps out of it on [0, T] (a witness, or no control reaches it at all)");
    }
    if !r.outside_proved {
        detail.push_str(&format!(
            "; {OUTSIDE_NOT_PROVED}, so only inside cells are decided"
        ));
    }
    detail.push_str("; proofs from hints.sign, each checked as given");
    if r.stopped_early {
        detail.push_str(&format!("; the classification stopped once more than {allowed} cells were mismatched (the verdict is decided; the counts cover the cells classified until then)"));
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
        Some(expected_text(claim, allowed, &zeta)),
        Some(format!("{mismatched} mismatched cells")),
        detail,
    );
    c.cells = Some(counts);
    c.area_fraction = Some(area_fraction);
    c.mismatches = Some(mismatches);
    c
}

/// The row's expected column: the mismatch bound, the tolerance and any area bounds.
fn expected_text(claim: &SignClaim, allowed: u64, zeta: &Dec) -> String {
    let mut e = format!("<= {allowed} mismatched cells, zero_tolerance {zeta}");
    if let Some(a) = &claim.min_inside_cells {
        e.push_str(&format!(", inside >= {a} cells"));
    }
    if let Some(a) = &claim.min_outside_cells {
        e.push_str(&format!(", outside >= {a} cells"));
    }
    e
}

/// `units` pieces of 2^-`bits` cells as an exact rational number of cells.
fn cells_rational(units: u64, bits: usize) -> BigRational {
    let den = num_bigint::BigInt::from(1u8) << bits;
    BigRational::new(num_bigint::BigInt::from(units), den)
}

/// The exact decimal of `units` pieces of 2^-`bits` cells (units 5^bits / 10^bits), plain
/// positional notation with no trailing zeros.
pub fn cells_text(units: u64, bits: usize) -> String {
    let scaled =
        num_bigint::BigInt::from(units) * num_traits::pow(num_bigint::BigInt::from(5u8), bits);
    let digits = scaled.to_string();
    let digits = format!(
        "{}{digits}",
        "0".repeat((bits + 1).saturating_sub(digits.len()))
    );
    let (int, frac) = digits.split_at(digits.len() - bits);
    let frac = frac.trim_end_matches('0');
    if frac.is_empty() {
        int.to_string()
    } else {
        format!("{int}.{frac}")
    }
}

/// The claimed minimum areas (`min_sign_inside_cells`, `min_sign_outside_cells`) the proved
/// areas fall short of, compared exactly; one sentence each.
fn area_shortfalls(claim: &SignClaim, proved: [u64; 2], bits: usize) -> Vec<String> {
    let claimed = [
        ("inside", "min_sign_inside_cells", &claim.min_inside_cells),
        (
            "outside",
            "min_sign_outside_cells",
            &claim.min_outside_cells,
        ),
    ];
    claimed
        .iter()
        .zip(proved)
        .filter_map(|((what, name, c), units)| {
            let c = c.as_ref()?;
            (cells_rational(units, bits) < c.to_rational()).then(|| {
                format!(
                    "the proved {what} area {} cells is below the claimed {name} {c}",
                    cells_text(units, bits)
                )
            })
        })
        .collect()
}

#[cfg(test)]
#[test]
fn cells_text_is_exact() {
    assert_eq!(cells_text(0, 4), "0");
    assert_eq!(cells_text(16, 4), "1");
    assert_eq!(cells_text(1, 4), "0.0625");
    assert_eq!(cells_text(37, 2), "9.25");
    assert_eq!(cells_text(5, 0), "5");
}

/// Why outside cells are not proved for some problems.
const OUTSIDE_NOT_PROVED: &str = "outside cannot be proved here (infinite horizon: a state may reach the target after any finite time; or a target in more than 2 coordinates)";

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

/// Most extra bisections of a decided piece when the network's bound on it does not settle
/// its sign requirement (a tighter bound, never a different requirement).
const NETWORK_PIECE_REFINE: u32 = 2;

/// The extra bisections of a network piece in dimension n: [`NETWORK_PIECE_REFINE`], fewer
/// in higher dimensions so that a piece costs at most 2^8 children per level.
pub fn network_refine(n: usize) -> u32 {
    NETWORK_PIECE_REFINE.min(u32::try_from(8 / n.max(1)).unwrap_or(0))
}

/// Checks every cell's hinted proofs and bounds a network value on every decided piece with
/// its Taylor models (proofs-notes/network_residual.md, "Sign").
pub fn compute_network(
    p: &ProblemModel,
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
    claim: &SignClaim,
    hint: &SignHint,
    cells: std::ops::Range<usize>,
) -> SignResult {
    use crate::verify::network::forward::NetEval;
    use crate::verify::network::partition::{CellBox, RoiCells};
    let zeta: BigRational = zero_tolerance(claim).to_rational();
    let shape = m.cell_shape();
    let eval = NetEval::new(net, m.dim);
    let grid = RoiCells::new(p, &shape);
    let strides: Vec<usize> = {
        let mut s = vec![1usize; shape.len()];
        for k in (0..shape.len().saturating_sub(1)).rev() {
            s[k] = s[k + 1] * shape[k + 1];
        }
        s
    };
    fn range(
        eval: &NetEval,
        grid: &RoiCells,
        piece: &CellBox,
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
            let kid = CellBox {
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
    let refine = network_refine(shape.len());
    let bound = |idx: &[usize], _verts: &[usize], level: u32, local: &[u64]| {
        let cell: usize = idx.iter().zip(&strides).map(|(i, s)| i * s).sum();
        let piece = CellBox {
            cell,
            level,
            local: local.to_vec(),
        };
        range(&eval, &grid, &piece, refine, zeta_f)
    };
    classified(Classifier::new(p, m), shape, hint, |c, src| {
        c.run_with(m, m.cost, &zeta, &bound, None, src, cells)
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_arithmetic, clippy::panic)]
mod tests {
    use super::*;
    use crate::format::limits::Limits;
    use crate::verify::sign::Requirement;

    /// What the row's words say of a value range [lo, hi], read back from the text.
    fn text_says(text: &str, lo: f64, hi: f64, zeta: f64) -> bool {
        match text {
            "V < 0" => hi < 0.0,
            t if t.starts_with("|V| <= ") => -zeta <= lo && hi <= zeta,
            t if t.starts_with("V >= -") => lo >= -zeta,
            t => panic!("unknown requirement text {t}"),
        }
    }

    /// For every cost, mode and horizon the checker accepts, the row states exactly the
    /// requirement the check applies, and the words mean what the code tests.
    #[test]
    fn row_text_matches_the_check_for_every_combination() {
        let zeta = Dec::literal("0.25");
        let zq = zeta.to_rational();
        let mut seen = 0;
        for cost in ["travel", "reach"] {
            for mode in ["reach", "avoid"] {
                for horizon in [r#""infinite""#, r#"{"finite": "0.5"}"#] {
                    let alpha = if cost == "travel" {
                        r#""alpha":"1","#
                    } else {
                        ""
                    };
                    let text = format!(
                        r#"{{"schema":"hjrl/problem/v1","system":{{"kind":"double_integrator"}},
                        "controls":{{"box":{{"lo":["-1"],"hi":["1"]}},"actions":[["-1"],["1"]]}},
                        "cost":{{"kind":"{cost}",{alpha}"radius":"0.5","coords":[0,1]}},
                        "mode":"{mode}","lambda":"1","dt":"0.05","horizon":{horizon},
                        "grid":{{"axes":[{{"lo":"-1","hi":"1","nodes":9}},{{"lo":"-1","hi":"1","nodes":9}}],"boundary":"clamp"}}}}"#
                    );
                    let p: crate::format::problem_v1::Problem =
                        serde_json::from_str(&text).unwrap();
                    let Ok(pm) = ProblemModel::from_format(&p, &Limits::default()) else {
                        continue;
                    };
                    seen += 1;
                    let m = IntervalModel::new(&pm);
                    let v = vec![ival::point(-1.0).unwrap(); m.node_count];
                    let claim = SignClaim {
                        zero_tolerance: Some(zeta.clone()),
                        max_sign_mismatches: Some(1000),
                        ..Default::default()
                    };
                    // the four central cells lie in the target (inside at step 0: an empty
                    // witness in reach mode, every control reaches in avoid mode)
                    let mut hint = SignHint {
                        dim: 2,
                        cells: 64,
                        ..SignHint::default()
                    };
                    for cell in 0..64 {
                        let central = [cell / 8, cell % 8].iter().all(|&i| i == 3 || i == 4);
                        hint.tokens.push(u8::from(central));
                        if central && mode == "reach" {
                            hint.words.push(0);
                        }
                    }
                    let r = compute_slice(&pm, &m, &v, &claim, None, &hint, 0..usize::MAX);
                    assert!(
                        r.rejected.is_none(),
                        "{cost}/{mode}/{horizon}: {:?}",
                        r.rejected
                    );
                    let row = check(&m, &claim, &tally(&r, 0), true);
                    assert!(
                        r.cells.is_err() || row.detail.starts_with("cells:"),
                        "{cost}/{mode}/{horizon}: {}",
                        row.detail
                    );
                    for verdict in [Verdict::Inside, Verdict::Outside] {
                        let req = Requirement::of(verdict, m.cost);
                        let words = req.text(&zeta);
                        if r.cells.is_ok() && row.detail.starts_with("cells:") {
                            assert!(
                                row.detail.contains(&format!("({words} required)")),
                                "{cost}/{mode}/{horizon}: {}",
                                row.detail
                            );
                        }
                        for lo in [-1.0, -0.3, -0.25, -0.1, 0.0, 0.1, 0.25, 0.3] {
                            for hi in [-0.5, -0.1, 0.0, 0.1, 0.25, 0.3, 1.0] {
                                if hi < lo {
                                    continue;
                                }
                                assert_eq!(
                                    req.holds(lo, hi, &zq),
                                    text_says(&words, lo, hi, 0.25),
                                    "{words} on [{lo}, {hi}]"
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(seen >= 4, "only {seen} combinations accepted");
    }
}
