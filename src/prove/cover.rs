//! UNTRUSTED: covered pieces for the unicycle systems' sign hint. After the open-loop search,
//! every undecided leaf tries short prefixes of the reaching player's actions; when every
//! state the prefix can reach lies in leaves already proved inside
//! (`Classifier::cover_steps`), the leaf becomes covered (token 4) with n = b + their largest
//! steps; likewise prefixes of the avoiding player that keep out and land in leaves proved
//! outside (`Classifier::cover_outside`) make it covered outside (token 5). Passes repeat on
//! the hint they produced (each pass reads the previous pass's hint, so a pass is
//! deterministic and parallel) until one adds nothing. Every promotion is tested with the
//! checker's own look-ups (`cover_steps`, `cover_outside`) and the step conditions of its
//! `covered_holds` and `covered_outside_holds`, so the hint still passes `hjrl-verify`; an f64
//! pre-screen of the piece's center and corners drops most prefixes before that test.

use super::unicycle::Guide;
use crate::format::sign_hint::{
    SignHint, COVERED, COVERED_OUTSIDE, INSIDE, OUTSIDE, SPLIT, UNDECIDED,
};
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};
use crate::verify::sign::{runs_of, Classifier, HintIndex, UnicyclePiece, Unicycles};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Prefix lengths tried (steps).
const PREFIXES: [usize; 4] = [1, 2, 4, 8];
/// Most passes.
pub const MAX_PASSES: usize = 64;
/// After the first pass only cells within this many cells of a change are tried again (a
/// prefix of at most 8 steps moves a state a few cells at the presets' speeds).
const NEAR_CELLS: usize = 4;

/// One leaf or split of a cell's tree, in preorder.
#[derive(Clone)]
struct Item {
    token: u8,
    level: u32,
    local: Vec<u64>,
    /// its witness record words, as in the hint
    record: Vec<u32>,
}

/// A cell's tree as items (`None`: the slice does not parse, which a hint the prover wrote
/// never does).
fn items_of(c: &Classifier, tokens: &[u8], words: &[u32]) -> Option<Vec<Item>> {
    let (mut t, mut w) = (0usize, 0usize);
    let mut out = Vec::new();
    let mut stack = vec![(0u32, vec![0u64; c.n])];
    while let Some((level, local)) = stack.pop() {
        let token = *tokens.get(t)?;
        t += 1;
        let mut record = Vec::new();
        if token == SPLIT {
            for child in (0..(1u64 << c.n)).rev() {
                let l = (0..c.n).map(|k| 2 * local[k] + (child >> k & 1)).collect();
                stack.push((level + 1, l));
            }
        } else if c.carries_witness(token) {
            let extra = usize::from(token == COVERED);
            let r = *words.get(w + extra)? as usize;
            record = words.get(w..w + extra + 1 + r)?.to_vec();
            w += record.len();
        }
        out.push(Item {
            token,
            level,
            local,
            record,
        });
    }
    (t == tokens.len() && w == words.len()).then_some(out)
}

/// The hint of `cells` (in C order).
fn hint_of(dim: u32, cells: &[Vec<Item>]) -> SignHint {
    let mut h = SignHint {
        dim,
        cells: cells.len() as u64,
        ..SignHint::default()
    };
    for items in cells {
        for it in items {
            h.tokens.push(it.token);
            h.words.extend_from_slice(&it.record);
        }
    }
    h
}

/// What one pass looked at (for `--progress`): leaves tried, prefixes the f64 pre-screen
/// kept, and those whose interval test then failed.
#[derive(Default)]
struct Tally {
    leaves: AtomicUsize,
    kept: AtomicUsize,
    failed: AtomicUsize,
}

/// One pass's view of the hint: the previous pass's hint, indexed and parsed.
struct View<'a> {
    hint: &'a SignHint,
    ix: &'a HintIndex,
    cells: &'a [Vec<Item>],
    tally: &'a Tally,
}

/// The token of the leaf of `cells[cell]` holding the place `frac` ([`Guide::locate`]).
fn leaf_token(cells: &[Vec<Item>], cell: usize, frac: &[f64; 3]) -> Option<u8> {
    cells.get(cell)?.iter().find_map(|it| {
        let side = 1u64 << it.level.min(62);
        let holds = (0..3).all(|k| {
            let l = ((frac[k] * side as f64) as u64).min(side - 1);
            it.local.get(k) == Some(&l)
        });
        (holds && it.token != SPLIT).then_some(it.token)
    })
}

/// The f64 pre-screen of a prefix: each of `pts` (the piece's center, then its corners),
/// pushed by `seq` against each constant action of the other player, ends in leaves of
/// `view` with one of the tokens `want`. A prefix the interval test can prove passes it up
/// to rounding (its boxes contain these ends, and a box meeting a leaf of another token
/// fails), so a wrong answer only drops a candidate.
fn lands_in(
    guide: &Guide,
    view: &View,
    pts: &[[f64; 3]],
    player: usize,
    seq: &[usize],
    want: [u8; 2],
) -> bool {
    pts.iter().all(|p| {
        guide.ends(p, player, seq).is_some_and(|ends| {
            ends.iter().all(|y| {
                guide
                    .locate(y)
                    .and_then(|(cell, frac)| leaf_token(view.cells, cell, &frac))
                    .is_some_and(|t| want.contains(&t))
            })
        })
    })
}

/// The piece's center and its 8 corners, pulled in by a thousandth of the half widths (so
/// that rounding keeps them in the piece): points whose every trajectory the reach boxes hold.
fn probes(c: &Classifier, center: &[Ival], scale: Ival) -> Vec<[f64; 3]> {
    let mid: [f64; 3] = std::array::from_fn(|k| ival::mid(center[k]));
    let half = c.half_widths();
    let s = ival::mid(scale) * 0.999;
    let mut out = vec![mid];
    for corner in 0..8 {
        out.push(std::array::from_fn(|k| {
            let sign = if corner >> k & 1 == 1 { 1.0 } else { -1.0 };
            mid[k] + sign * half[k] * s
        }));
    }
    out
}

/// The token and record of the first prefix that covers one undecided leaf, if any: the
/// likelier verdict first (by the value at the piece's center).
fn try_leaf(
    c: &Classifier,
    uni: &Unicycles,
    guide: &Guide,
    idx: &[usize],
    it: &Item,
    view: &View,
) -> Option<(u8, Vec<u32>)> {
    view.tally.leaves.fetch_add(1, Ordering::Relaxed);
    let (center, scale) = c.piece_box(idx, it.level, &it.local);
    let piece = c.unicycle_piece(&center, scale);
    let pts = probes(c, &center, scale);
    let outside_first = guide.value_at(&pts[0]) >= 0.0;
    let outside_proofs = uni.limits().0 > 0;
    for outside in [outside_first, !outside_first] {
        if outside && !outside_proofs {
            continue;
        }
        let found = if outside {
            try_outside(c, uni, guide, &piece, &pts, view)
        } else {
            try_inside(c, uni, guide, &piece, &pts, view)
        };
        if found.is_some() {
            return found;
        }
    }
    None
}

/// The candidate prefixes of `player`, `b` steps: the greedy sequence's first b actions
/// (`lower`: lowering the value), then each constant action; each once.
fn prefixes(guide: &Guide, mid: &[f64; 3], player: usize, lower: bool) -> Vec<Vec<usize>> {
    let longest = PREFIXES[PREFIXES.len() - 1];
    let greedy = guide.sequence(mid, player, lower, longest);
    let mut out: Vec<Vec<usize>> = Vec::new();
    for &b in &PREFIXES {
        let greedy = greedy.get(..b).map(<[usize]>::to_vec);
        for seq in greedy
            .into_iter()
            .chain((0..guide.actions(player)).map(|a| vec![a; b]))
        {
            if !out.contains(&seq) {
                out.push(seq);
            }
        }
    }
    out
}

/// A covered record (token 4): the reaching player's prefix after which the leaves met are
/// inside, n = b + their largest steps. The conditions are those of the checker's
/// `Classifier::covered_holds` (1 <= b <= n <= its step limit, the reach boxes covered with
/// `cover_steps`), computed once.
fn try_inside(
    c: &Classifier,
    uni: &Unicycles,
    guide: &Guide,
    piece: &UnicyclePiece,
    pts: &[[f64; 3]],
    view: &View,
) -> Option<(u8, Vec<u32>)> {
    let (player, _) = uni.witness_player(false);
    for seq in prefixes(guide, &pts[0], player, true) {
        if !lands_in(guide, view, pts, player, &seq, [INSIDE, COVERED]) {
            continue;
        }
        view.tally.kept.fetch_add(1, Ordering::Relaxed);
        let s = uni
            .reach_boxes(piece, seq.iter().copied())
            .and_then(|boxes| c.cover_steps(&boxes, (view.hint, view.ix)));
        let n = s.map(|s| seq.len() + s).filter(|&n| n <= c.step_limits().0);
        let Some(n) = n else {
            view.tally.failed.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        let runs = runs_of(&seq)?;
        let mut record = vec![u32::try_from(n).ok()?, u32::try_from(runs.len()).ok()?];
        record.extend(runs);
        return Some((COVERED, record));
    }
    None
}

/// A covered outside record (token 5): the avoiding player's prefix that keeps out, after
/// which the leaves met are outside. The conditions are those of the checker's
/// `Classifier::covered_outside_holds` (1 <= b <= K, the escape boxes covered with
/// `cover_outside`), computed once.
fn try_outside(
    c: &Classifier,
    uni: &Unicycles,
    guide: &Guide,
    piece: &UnicyclePiece,
    pts: &[[f64; 3]],
    view: &View,
) -> Option<(u8, Vec<u32>)> {
    let (player, _) = uni.witness_player(true);
    for seq in prefixes(guide, &pts[0], player, false) {
        if seq.len() > c.step_limits().1
            || !guide.plausible(&pts[0], player, &seq, true)
            || !lands_in(guide, view, pts, player, &seq, [OUTSIDE, COVERED_OUTSIDE])
        {
            continue;
        }
        view.tally.kept.fetch_add(1, Ordering::Relaxed);
        let holds = uni
            .escape_boxes(piece, &seq)
            .is_some_and(|boxes| c.cover_outside(&boxes, (view.hint, view.ix)));
        if !holds {
            view.tally.failed.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let runs = runs_of(&seq)?;
        let mut record = vec![u32::try_from(runs.len()).ok()?];
        record.extend(runs);
        return Some((COVERED_OUTSIDE, record));
    }
    None
}

/// `hint` with its undecided leaves covered where the passes can (at most [`MAX_PASSES`]);
/// the passes run and the leaves covered are returned too. `hint` unchanged when `c` has no
/// unicycle proofs or the hint does not index. With `progress`, a line per pass on stderr.
pub fn cover(
    c: &Classifier,
    guide: &Guide,
    m: &IntervalModel,
    hint: SignHint,
    progress: bool,
) -> (SignHint, usize, usize) {
    let Some(uni) = c.unicycle() else {
        return (hint, 0, 0);
    };
    let total = m.cell_count();
    let Ok(ix) = c.index_hint(&hint, total) else {
        return (hint, 0, 0);
    };
    let parsed: Option<Vec<Vec<Item>>> = (0..total)
        .into_par_iter()
        .map(|flat| {
            let ch = ix.cell(&hint, flat);
            items_of(c, ch.tokens, ch.words)
        })
        .collect();
    let Some(mut cells) = parsed else {
        return (hint, 0, 0);
    };
    let (mut hint, mut ix) = (hint, ix);
    let (mut passes, mut covered) = (0, 0);
    let shape = m.cell_shape();
    // the cells whose undecided leaves a pass tries: all at first, then those near a change
    let mut near = vec![true; total];
    while passes < MAX_PASSES {
        passes += 1;
        let start = Instant::now();
        let tally = Tally::default();
        let view = View {
            hint: &hint,
            ix: &ix,
            cells: &cells,
            tally: &tally,
        };
        let changes: Vec<(usize, usize, (u8, Vec<u32>))> = (0..total)
            .into_par_iter()
            .filter(|&flat| near[flat])
            .flat_map_iter(|flat| {
                let idx = cell_index(&shape, flat);
                view.cells[flat]
                    .iter()
                    .enumerate()
                    .filter(|(_, it)| it.token == UNDECIDED)
                    .filter_map(|(i, it)| {
                        Some((flat, i, try_leaf(c, uni, guide, &idx, it, &view)?))
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        if progress {
            eprintln!(
                "sign cover pass {passes}: {} cells, {} undecided pieces tried, {} prefixes kept by the f64 pre-screen ({} failed the interval test), {} covered, {:.1} s",
                near.iter().filter(|&&b| b).count(),
                tally.leaves.into_inner(),
                tally.kept.into_inner(),
                tally.failed.into_inner(),
                changes.len(),
                start.elapsed().as_secs_f64()
            );
        }
        if changes.is_empty() {
            break;
        }
        covered += changes.len();
        let mut changed = vec![false; total];
        for &(flat, _, _) in &changes {
            changed[flat] = true;
        }
        near = dilate(&shape, &m.periodic, changed, NEAR_CELLS);
        for (flat, i, (token, record)) in changes {
            cells[flat][i].token = token;
            cells[flat][i].record = record;
        }
        hint = hint_of(hint.dim, &cells);
        match c.index_hint(&hint, total) {
            Ok(next) => ix = next,
            Err(_) => break,
        }
    }
    (hint, passes, covered)
}

/// Cells within `r` cells (on every axis; around a periodic one) of a marked cell.
fn dilate(shape: &[usize], periodic: &[bool], mut marked: Vec<bool>, r: usize) -> Vec<bool> {
    let strides: Vec<usize> = (0..shape.len())
        .map(|k| shape[k + 1..].iter().product())
        .collect();
    for k in 0..shape.len() {
        let (n, st) = (shape[k], strides[k]);
        let before = marked.clone();
        for flat in 0..marked.len() {
            if !before[flat] {
                continue;
            }
            let i = flat / st % n;
            for d in 1..=r.min(n) {
                for j in [i as i64 + d as i64, i as i64 - d as i64] {
                    let j = if periodic[k] {
                        j.rem_euclid(n as i64)
                    } else if (0..n as i64).contains(&j) {
                        j
                    } else {
                        continue;
                    };
                    marked[flat - i * st + j as usize * st] = true;
                }
            }
        }
    }
    marked
}

/// The multi-index of level-0 cell `flat` (C order).
fn cell_index(shape: &[usize], flat: usize) -> Vec<usize> {
    let mut idx = vec![0usize; shape.len()];
    let mut r = flat;
    for k in (0..shape.len()).rev() {
        idx[k] = r % shape[k];
        r /= shape[k];
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leaf(token: u8, level: u32, local: [u64; 3]) -> Item {
        Item {
            token,
            level,
            local: local.to_vec(),
            record: Vec::new(),
        }
    }

    #[test]
    fn leaf_token_finds_the_leaf_holding_a_place() {
        // cell 0 split once: child 0 (lower on every axis) undecided, the others inside;
        // cell 1 one outside leaf
        let mut split = vec![leaf(SPLIT, 0, [0; 3])];
        for child in 0..8u64 {
            let token = if child == 0 { UNDECIDED } else { INSIDE };
            split.push(leaf(token, 1, [child & 1, child >> 1 & 1, child >> 2 & 1]));
        }
        let cells = vec![split, vec![leaf(OUTSIDE, 0, [0; 3])]];
        assert_eq!(leaf_token(&cells, 0, &[0.25, 0.25, 0.25]), Some(UNDECIDED));
        assert_eq!(leaf_token(&cells, 0, &[0.75, 0.25, 0.25]), Some(INSIDE));
        assert_eq!(leaf_token(&cells, 0, &[0.25, 0.25, 0.75]), Some(INSIDE));
        // the cell's upper faces belong to its upper children
        assert_eq!(leaf_token(&cells, 0, &[1.0, 1.0, 1.0]), Some(INSIDE));
        assert_eq!(leaf_token(&cells, 1, &[0.5; 3]), Some(OUTSIDE));
        assert_eq!(leaf_token(&cells, 2, &[0.5; 3]), None);
    }
}
