//! The checker's work budget: before a check starts, its cost is computed from the
//! certificate's size and the flags, and admitted against `--max-work` (work) and
//! `--max-bytes` (its largest allocations); a check over either is refused (exit 2, naming
//! the limit and the flag that raises it) before anything is allocated.
//!
//! A unit of work is one interval operation (an add, multiply or square, up to a small
//! constant factor); the formulas are upper bounds, written out in proofs-notes/budget.md.
//! Every count saturates at u64::MAX, so an absurd input is refused, never overflows.

use crate::format::error::{InputError, InputErrorKind};
use crate::verify::sign::{CORNER_DIM, MAX_WITNESS_STEPS};

/// The stated cost of one check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cost {
    /// the check (for the message)
    pub what: &'static str,
    /// interval operations, an upper bound
    pub work: u64,
    /// bytes of its largest allocations, an upper bound
    pub bytes: u64,
}

/// Saturating product.
fn mul(xs: &[u64]) -> u64 {
    xs.iter().fold(1u64, |a, &x| a.saturating_mul(x))
}

fn u(x: usize) -> u64 {
    u64::try_from(x).unwrap_or(u64::MAX)
}

/// 2^n, saturating.
pub fn pow2_saturating(n: usize) -> u64 {
    pow2(n)
}

fn pow2(n: usize) -> u64 {
    u32::try_from(n)
        .ok()
        .and_then(|n| 1u64.checked_shl(n))
        .filter(|_| n < 64)
        .unwrap_or(u64::MAX)
}

/// Bytes of one interval.
const IVAL: u64 = 16;

/// The costs a run was admitted with, and the limits.
#[derive(Clone, Debug)]
pub struct Admitted {
    limits: Budget,
    parts: Vec<Cost>,
}

impl Admitted {
    /// Nothing admitted yet, against `limits`.
    pub fn new(limits: &crate::format::limits::Limits) -> Admitted {
        Admitted {
            limits: Budget {
                max_work: limits.max_work,
                max_bytes: limits.max_bytes,
            },
            parts: Vec::new(),
        }
    }

    /// Admits one more check: its own cost and the run's total must fit.
    pub fn admit(&mut self, c: Cost) -> Result<(), InputError> {
        self.limits.admit(&c)?;
        let total = Cost {
            what: "whole",
            work: self.work().saturating_add(c.work),
            bytes: c.bytes,
        };
        self.limits.admit(&total)?;
        self.parts.push(c);
        Ok(())
    }

    /// The total work admitted.
    pub fn work(&self) -> u64 {
        self.parts
            .iter()
            .fold(0u64, |a, c| a.saturating_add(c.work))
    }

    /// The `budget` row: what was admitted (informational; it checks the budget, which
    /// the run met by getting here).
    pub fn row(&self) -> crate::format::report_v1::CheckReport {
        let parts: Vec<String> = self
            .parts
            .iter()
            .map(|c| format!("{} {} ({} bytes)", c.what, c.work, c.bytes))
            .collect();
        crate::verify::report::check(
            "budget",
            true,
            Some(format!("<= {} work", self.limits.max_work)),
            Some(format!("{} work", self.work())),
            format!(
                "stated work bound {} interval operations (--max-work {}), each check's allocations within --max-bytes {}: {}",
                self.work(),
                self.limits.max_work,
                self.limits.max_bytes,
                parts.join(", ")
            ),
        )
    }
}

/// The limits a run is admitted against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    pub max_work: u64,
    pub max_bytes: u64,
}

impl Budget {
    /// Admits `c`, or refuses it with the limit and the flag that raises it.
    pub fn admit(&self, c: &Cost) -> Result<(), InputError> {
        if c.work > self.max_work {
            return Err(InputError::new(
                "--max-work",
                InputErrorKind::Limit(format!(
                    "the {} check would take up to {} units of work (interval operations), over the budget of {}; raise it with --max-work",
                    c.what, c.work, self.max_work
                )),
            ));
        }
        if c.bytes > self.max_bytes {
            return Err(InputError::new(
                "--max-bytes",
                InputErrorKind::Limit(format!(
                    "the {} check would allocate up to {} bytes, over the limit of {}; raise it with --max-bytes",
                    c.what, c.bytes, self.max_bytes
                )),
            ));
        }
        Ok(())
    }
}

/// One node's foot under one action and its interpolation: the foot (n^2), the 2^n
/// weights of the touched cell, each a product of n factors.
fn node_action(dim: usize) -> u64 {
    u(dim)
        .saturating_mul(u(dim))
        .saturating_add(pow2(dim).saturating_mul(u(dim).saturating_add(1)))
}

/// The grid operator's sweeps (`bellman_residual`/`finite_horizon`, `contraction`):
/// nodes x actions x sweeps node-action updates; the sign gate runs a second recursion.
pub fn grid_sweeps(dim: usize, nodes: usize, actions: usize, sweeps: u64, gated: bool) -> Cost {
    let recursions = if gated { 2 } else { 1 };
    Cost {
        what: "grid operator",
        work: mul(&[u(nodes), u(actions), sweeps, node_action(dim), recursions]),
        // the values, T V, and for a finite horizon two layers per recursion
        bytes: mul(&[u(nodes), IVAL, 2 + 2 * recursions]),
    }
}

/// The grid's exact Lipschitz constant: two passes over the nodes, 2n incident edges and n
/// sums each, and at most 4096 candidate nodes in rationals (n edges each); the candidate
/// lists hold distinct nodes, so at most N of them in all.
pub fn grid_lipschitz(dim: usize, nodes: u64) -> Cost {
    let per_node = u(dim).saturating_mul(3).saturating_add(1);
    Cost {
        what: "lipschitz",
        work: mul(&[nodes, 2, per_node]).saturating_add(mul(&[4096, u(dim), 256])),
        bytes: mul(&[nodes, 8]),
    }
}

/// Witness steps the classifier tries: K - 1 for a finite horizon of K steps, else
/// [`MAX_WITNESS_STEPS`].
pub fn witness_steps(finite_steps: Option<u64>) -> u64 {
    finite_steps.map_or(u(MAX_WITNESS_STEPS), |k| k.saturating_sub(1))
}

/// The size of a sign classification (grid or network value).
#[derive(Clone, Copy, Debug)]
pub struct SignSize {
    pub dim: usize,
    pub cells: u64,
    /// effective bisection depth (`sign::effective_depth`)
    pub depth: u32,
    pub actions: usize,
    /// target coordinates |D|
    pub target_dim: usize,
    /// `Some(K)`: finite horizon of K steps
    pub finite_steps: Option<u64>,
    /// the work of one bound of the value on a piece
    pub piece_bound: u64,
    /// unicycle systems: the units whose bounded inputs get fan tables (0: linear)
    pub unicycle_units: u64,
}

/// A unicycle system's fan tables: per unit 2 (FAN_LEVELS + 1) tables of BINS x (K + 1) f64
/// (K capped at FAN_STEPS), and the heading lattice (at most LATTICE_ENTRIES (cos, sin)).
fn unicycle_bytes(s: &SignSize) -> u64 {
    use crate::verify::sign::unicycle_limits as l;
    let k = s
        .finite_steps
        .unwrap_or(u(MAX_WITNESS_STEPS))
        .min(u(l::FAN_STEPS));
    mul(&[
        s.unicycle_units,
        2,
        u(l::FAN_LEVELS) + 1,
        u(l::BINS),
        k + 1,
        8,
    ])
    .saturating_add(mul(&[s.unicycle_units, l::LATTICE_ENTRIES, 2, IVAL]))
    .saturating_add(cover_map_bytes(s))
}

/// A covered piece's look-up map (`cover::boxes_cover`, one at a time per walking thread,
/// counted once): at most COVER_BOXES x COVER_CELLS entries, each a cell index (n i64), one
/// box's ends (n pairs of f64) and, coarsely, 128 bytes of map node and vector headers.
fn cover_map_bytes(s: &SignSize) -> u64 {
    use crate::verify::sign::{COVER_BOXES, COVER_CELLS};
    if s.unicycle_units == 0 {
        return 0;
    }
    let entry = mul(&[u(s.dim), 24]).saturating_add(128);
    mul(&[u(COVER_BOXES), u(COVER_CELLS), entry])
}

/// A unicycle system's work: building the fans (BINS x K x SUBSTEPS entries of a few
/// interval operations) and, per piece, K slabs of SLAB_TRIES directions and 64 inside
/// directions, each a bounded number of window look-ups per unit, and the look-ups of a
/// covered piece (at most COVER_TOKENS tokens and COVER_TESTS leaf-box tests).
fn unicycle_work(s: &SignSize, tokens: u64) -> u64 {
    use crate::verify::sign::unicycle_limits as l;
    if s.unicycle_units == 0 {
        return 0;
    }
    let k = s.finite_steps.unwrap_or(u(MAX_WITNESS_STEPS));
    let fans = mul(&[
        s.unicycle_units,
        u(l::BINS),
        k.min(u(l::FAN_STEPS)),
        u(l::SUBSTEPS),
        16,
    ]);
    let lookups = u(l::BINS) >> (l::FAN_LEVELS - 1);
    let per_piece = mul(&[
        k,
        u(l::SLAB_TRIES.len()) + 2,
        s.unicycle_units,
        lookups + 20,
    ])
    .saturating_add(mul(&[64, s.unicycle_units, lookups + 20]))
    // a covered piece's look-ups: at most COVER_TOKENS tokens (a token read, a record read,
    // and a leaf's ends: 4 interval operations per axis; 8 + 4 n), and COVER_TESTS leaf-box
    // tests (2 comparisons per axis)
    .saturating_add(mul(&[
        u(crate::verify::sign::COVER_TOKENS),
        u(s.dim).saturating_mul(4).saturating_add(8),
    ]))
    .saturating_add(mul(&[u(crate::verify::sign::COVER_TESTS), 2, u(s.dim)]));
    fans.saturating_add(tokens.saturating_mul(per_piece))
}

/// The memory of the sign check's tables: the box generators per step (and their corner
/// offsets up to [`CORNER_DIM`]), the outside proof's support tables and e^{At}, the run
/// tables of hinted witnesses (Phi^s and one drift vector per action), and the cell results.
fn sign_bytes(s: &SignSize) -> u64 {
    let n = s.dim;
    let k = witness_steps(s.finite_steps);
    let tables = s.finite_steps.map_or(0, |steps| {
        // support tables (64 directions x 8 K + 1 f64) and e^{At} at 8 K times
        mul(&[steps.max(1), 8, 64, 8]).saturating_add(mul(&[steps.max(1), 8, u(n), u(n), IVAL]))
    });
    mul(&[k.saturating_add(1), u(s.target_dim).max(1), u(n), IVAL])
        .saturating_add(if n <= CORNER_DIM {
            mul(&[k.saturating_add(1), pow2(n), u(s.target_dim).max(1), IVAL])
        } else {
            0
        })
        .saturating_add(tables)
        .saturating_add(mul(&[
            k.saturating_add(1),
            u(n).saturating_mul(u(n).saturating_add(u(s.actions))),
            IVAL,
        ]))
        .saturating_add(mul(&[s.cells, 64]))
        .saturating_add(unicycle_bytes(s))
}

/// The sign check from a hint of `tokens` pieces whose witness records have `steps` steps
/// at most: one pass over the hint, then per piece one box test, the outside proof's slabs
/// and one value bound, and per witness step (an upper bound on its runs) one affine map;
/// the tables (step maps, run tables) as `sign_bytes` counts them: K (n^2 + actions n) and
/// their powers.
pub fn sign_hinted(s: &SignSize, tokens: u64, steps: u64) -> Cost {
    let n = s.dim;
    let corners = if n <= CORNER_DIM { pow2(n) } else { u(n) };
    let test = corners.saturating_mul(u(s.target_dim).max(1));
    let outside = s.finite_steps.map_or(0, |k| {
        mul(&[16, k.max(1), 64, u(n).saturating_mul(u(n)).max(1)])
    });
    let per_piece = test
        .saturating_add(outside)
        .saturating_add(s.piece_bound)
        .saturating_add(1);
    let step = u(n).saturating_mul(u(n)).saturating_add(u(n));
    let k = witness_steps(s.finite_steps);
    let run_tables = mul(&[
        k.saturating_add(1),
        u(n),
        step.saturating_add(u(s.actions).saturating_mul(u(n))),
    ]);
    Cost {
        what: "sign",
        work: tokens
            .saturating_mul(per_piece)
            .saturating_add(steps.saturating_mul(step))
            .saturating_add(run_tables)
            .saturating_add(unicycle_work(s, tokens)),
        bytes: sign_bytes(s),
    }
}

/// The bound of a grid value on one piece: a whole cell reads its 2^n vertices; a smaller
/// piece (depth > 0) evaluates 2^n corners of 2^n vertex weights of n factors each.
pub fn grid_piece_bound(dim: usize, depth: u32) -> u64 {
    if depth == 0 {
        pow2(dim)
    } else {
        mul(&[pow2(dim), pow2(dim), u(dim).saturating_add(1)])
    }
}

/// One network evaluation in degree-2 Taylor models over an n-dimensional box: every
/// weight touches t = (n + 1)(n + 2) / 2 coefficients, and each sine costs a product of
/// models (t^2).
pub fn network_eval(widths: &[usize]) -> u64 {
    let n = u(widths.first().copied().unwrap_or(0));
    let terms = n.saturating_add(1).saturating_mul(n.saturating_add(2)) / 2;
    let products: u64 = widths
        .windows(2)
        .map(|w| u(w[0]).saturating_mul(u(w[1])))
        .fold(0u64, u64::saturating_add);
    let sines: u64 = widths
        .iter()
        .skip(1)
        .map(|&w| u(w))
        .fold(0u64, u64::saturating_add);
    products
        .saturating_mul(terms)
        .saturating_add(sines.saturating_mul(terms.saturating_mul(terms)))
}

/// A network check over a hint's partition: `leaves` box bounds of `per_box` work each plus
/// `extra` (the second bounds of marked leaves); memory: per start cell its token offset and
/// its result (two pieces of n u64 and a bound), and a walk stack per thread.
pub fn partition(
    what: &'static str,
    leaves: u64,
    per_box: u64,
    extra: u64,
    cells: u64,
    dim: usize,
) -> Cost {
    let piece = u(dim).saturating_mul(8).saturating_add(40);
    Cost {
        what,
        work: leaves.saturating_mul(per_box).saturating_add(extra),
        bytes: cells.saturating_mul(piece.saturating_mul(2).saturating_add(32)),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn counts_saturate_instead_of_overflowing() {
        assert_eq!(pow2(64), u64::MAX);
        assert_eq!(pow2(200), u64::MAX);
        let c = grid_sweeps(40, usize::MAX, 1000, u64::MAX, true);
        assert_eq!(c.work, u64::MAX);
        let size = SignSize {
            dim: 16,
            cells: 1,
            depth: 0,
            actions: 2,
            target_dim: 2,
            finite_steps: None,
            piece_bound: grid_piece_bound(16, 0),
            unicycle_units: 2,
        };
        let s = sign_hinted(&size, 1, 10);
        assert!(s.work > 0 && s.work < u64::MAX);
        assert_eq!(sign_hinted(&size, u64::MAX, u64::MAX).work, u64::MAX);
    }

    #[test]
    fn admission_names_the_flag() {
        let b = Budget {
            max_work: 10,
            max_bytes: 10,
        };
        let over_work = Cost {
            what: "x",
            work: 11,
            bytes: 0,
        };
        assert!(b
            .admit(&over_work)
            .unwrap_err()
            .to_string()
            .contains("--max-work"));
        let over_bytes = Cost {
            what: "x",
            work: 0,
            bytes: 11,
        };
        assert!(b
            .admit(&over_bytes)
            .unwrap_err()
            .to_string()
            .contains("--max-bytes"));
        assert!(b
            .admit(&Cost {
                what: "x",
                work: 10,
                bytes: 10
            })
            .is_ok());
    }
}
