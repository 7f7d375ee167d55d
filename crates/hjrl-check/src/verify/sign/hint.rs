//! The hint walk: every level-0 cell's piece tree as `hints.sign` gives it, each leaf's proof
//! checked as given (never searched, extended or replaced), the value bounded on every decided
//! piece. A leaf whose proof does not hold rejects the hint (proofs-notes/sign_hints.md).

use super::walk::Walk;
use super::*;
use crate::format::sign_hint::{
    SignHint, COVERED, COVERED_OUTSIDE, INSIDE, OUTSIDE, SPLIT, UNDECIDED,
};

/// A rejected hint: the level-0 cell (flat, C order) and why.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct HintError {
    pub cell: usize,
    pub why: String,
}

/// One cell's slice of the hint.
#[derive(Clone, Copy, Debug)]
pub struct CellHint<'a> {
    pub tokens: &'a [u8],
    pub words: &'a [u32],
}

/// Where every cell's tokens and witness words start (cells + 1 entries), and the deepest
/// leaf level.
pub struct HintIndex {
    starts: Vec<(usize, usize)>,
    pub depth: u32,
}

impl HintIndex {
    /// Cell `flat`'s slice of `h`.
    pub fn cell<'a>(&self, h: &'a SignHint, flat: usize) -> CellHint<'a> {
        let ((t0, w0), (t1, w1)) = (self.starts[flat], self.starts[flat + 1]);
        CellHint {
            tokens: &h.tokens[t0..t1],
            words: &h.words[w0..w1],
        }
    }
}

/// The number of steps of a witness record (checked: `None` if it overflows).
pub(super) fn step_count(runs: &[u32]) -> Option<usize> {
    runs.iter()
        .try_fold(0usize, |s, &r| s.checked_add((r & 0xffff) as usize))
}

/// The witness runs expanded into one action per step.
pub(super) fn actions(runs: &[u32]) -> impl Iterator<Item = usize> + '_ {
    runs.iter()
        .flat_map(|&r| std::iter::repeat_n((r >> 16) as usize, (r & 0xffff) as usize))
}

/// A cursor over one cell's hint.
pub(super) struct Cursor<'a> {
    pub(super) hint: CellHint<'a>,
    pub(super) t: usize,
    pub(super) w: usize,
}

impl<'a> Cursor<'a> {
    pub(super) fn token(&mut self) -> Result<u8, String> {
        let tok = self.hint.tokens.get(self.t).copied();
        self.t += 1;
        tok.ok_or_else(|| "the tokens end inside the cell's tree".into())
    }

    /// A covered leaf's record: its steps to the target n, then its prefix's runs.
    pub(super) fn covered(&mut self) -> Result<(usize, &'a [u32]), String> {
        let n = self
            .hint
            .words
            .get(self.w)
            .map(|&n| n as usize)
            .ok_or("the witness words end before this covered leaf's record")?;
        self.w += 1;
        Ok((n, self.witness()?))
    }

    /// The record of a leaf with `tok` (a covered leaf's n, `None` for the others).
    pub(super) fn record(&mut self, tok: u8) -> Result<(Option<usize>, &'a [u32]), String> {
        if tok == COVERED {
            let (n, runs) = self.covered()?;
            return Ok((Some(n), runs));
        }
        Ok((None, self.witness()?))
    }

    /// The next witness record's runs.
    pub(super) fn witness(&mut self) -> Result<&'a [u32], String> {
        let words = self.hint.words;
        let r = words
            .get(self.w)
            .map(|&r| r as usize)
            .ok_or("the witness words end before this leaf's record")?;
        let past = "a witness record runs past the words";
        let start = self.w.checked_add(1).ok_or(past)?;
        let end = start.checked_add(r).ok_or(past)?;
        let runs = words.get(start..end).ok_or(past)?;
        if runs.iter().any(|&x| x & 0xffff == 0) {
            return Err("a witness run of 0 steps".into());
        }
        self.w = end;
        Ok(runs)
    }
}

impl Classifier {
    /// Whether a leaf with `token` owns a witness record (reach: inside; avoid: outside).
    /// A unicycle system's inside and outside leaves both do (the reaching and the avoiding
    /// player's witness).
    pub fn carries_witness(&self, token: u8) -> bool {
        if self.uni.is_some() {
            return matches!(token, INSIDE | OUTSIDE | COVERED | COVERED_OUTSIDE);
        }
        match self.avoid {
            Some(_) => token == OUTSIDE,
            None => token == INSIDE,
        }
    }

    /// The deepest level a hint may split to: the cap of [`effective_depth`].
    pub fn max_hint_depth(&self) -> u32 {
        effective_depth(self.n, 8)
    }

    /// Checks the hint's shape against this problem in one pass (O(tokens + words)): the
    /// dimension, the cell count, every tree complete and no deeper than
    /// [`Classifier::max_hint_depth`], every witness record inside the words, no step count
    /// of 0, at most `max(max_steps, steps)` steps, nothing left over.
    pub fn index_hint(&self, h: &SignHint, cells: usize) -> Result<HintIndex, HintError> {
        let top = |why: String| HintError { cell: 0, why };
        if usize::try_from(h.dim).ok() != Some(self.n) {
            return Err(top(format!(
                "the hint is {}-dimensional, the problem {}",
                h.dim, self.n
            )));
        }
        if usize::try_from(h.cells).ok() != Some(cells) {
            return Err(top(format!(
                "the hint has {} cells, the grid {cells}",
                h.cells
            )));
        }
        let cap = self.max_hint_depth();
        let step_cap = self.max_steps.max(self.steps);
        let mut starts = Vec::with_capacity(cells.min(h.tokens.len()) + 1);
        let mut depth = 0;
        let mut cur = Cursor {
            hint: CellHint {
                tokens: &h.tokens,
                words: &h.words,
            },
            t: 0,
            w: 0,
        };
        for cell in 0..cells {
            let err = |why: String| HintError { cell, why };
            starts.push((cur.t, cur.w));
            let mut pending: Vec<u64> = vec![1];
            while let Some(left) = pending.last_mut() {
                if *left == 0 {
                    pending.pop();
                    continue;
                }
                *left -= 1;
                let level = u32::try_from(pending.len() - 1).unwrap_or(u32::MAX);
                let tok = cur.token().map_err(err)?;
                if tok == SPLIT {
                    if level >= cap {
                        return Err(err(format!(
                            "a split below level {cap}, the deepest a {}-dimensional hint may go",
                            self.n
                        )));
                    }
                    pending.push(1u64 << self.n);
                    continue;
                }
                depth = depth.max(level);
                if (tok == COVERED || tok == COVERED_OUTSIDE) && self.uni.is_none() {
                    return Err(err(format!(
                        "a covered piece (token {tok}) in a hint of a system without unicycle proofs"
                    )));
                }
                if self.carries_witness(tok) {
                    let (n, runs) = cur.record(tok).map_err(err)?;
                    let steps = step_count(runs).unwrap_or(usize::MAX);
                    if steps > step_cap {
                        return Err(err(format!("a witness of {steps} steps, more than the {step_cap} this problem allows")));
                    }
                    if tok == COVERED_OUTSIDE && (steps == 0 || steps > self.steps) {
                        return Err(err(format!("a covered outside piece whose prefix has {steps} steps (at least 1 and at most the horizon's {} needed)", self.steps)));
                    }
                    if let Some(n) = n.filter(|&n| steps == 0 || n < steps || n > step_cap) {
                        return Err(err(format!("a covered piece whose prefix has {steps} steps and which claims to reach the target within {n} (the prefix needs at least 1 step and at most n, n at most {step_cap})")));
                    }
                }
            }
        }
        starts.push((cur.t, cur.w));
        if cur.t != h.tokens.len() || cur.w != h.words.len() {
            return Err(top(format!(
                "{} tokens and {} witness words are left after the last cell",
                h.tokens.len() - cur.t.min(h.tokens.len()),
                h.words.len() - cur.w.min(h.words.len())
            )));
        }
        Ok(HintIndex { starts, depth })
    }

    /// Checks one cell's hinted tree (`w.depth`: the area unit) into its result, or says
    /// which piece's proof does not hold.
    pub(super) fn check_cell(
        &self,
        w: &Walk<'_>,
        hint: CellHint<'_>,
    ) -> Result<CellResult, String> {
        let mut res = CellResult {
            class: CellClass::Undecided,
            area: [0; 3],
            mismatches: Vec::new(),
        };
        let mut seen = [false; 3];
        let mut cur = Cursor { hint, t: 0, w: 0 };
        self.check_piece(w, &mut cur, 0, &vec![0; self.n], &mut res, &mut seen)?;
        if cur.t != hint.tokens.len() || cur.w != hint.words.len() {
            return Err("the cell's hint has tokens or words left over".into());
        }
        res.class = match seen {
            [true, false, false] => CellClass::Inside,
            [false, true, false] => CellClass::Outside,
            [false, false, true] => CellClass::Undecided,
            _ => CellClass::Mixed,
        };
        Ok(res)
    }

    fn check_piece(
        &self,
        w: &Walk<'_>,
        cur: &mut Cursor<'_>,
        level: u32,
        local: &[u64],
        res: &mut CellResult,
        seen: &mut [bool; 3],
    ) -> Result<(), String> {
        let tok = cur.token()?;
        if tok == SPLIT {
            if level >= w.depth {
                return Err(format!("a split below level {}", w.depth));
            }
            for child in 0..(1u64 << self.n) {
                let l: Vec<u64> = (0..self.n)
                    .map(|k| 2 * local[k] + (child >> k & 1))
                    .collect();
                self.check_piece(w, cur, level + 1, &l, res, seen)?;
            }
            return Ok(());
        }
        let (c, scale) = self.box_center(w.idx, level, local);
        let at = || format!("level {level}, piece {local:?}");
        if let (Some(uni), true) = (&self.uni, tok != UNDECIDED) {
            let (n, runs) = cur.record(tok)?;
            let piece = self.unicycle_piece(&c, scale);
            let v = if let Some(n) = n {
                if !self.covered_holds(uni, &piece, runs, n, w.all) {
                    return Err(format!("{}: the covered proof does not hold", at()));
                }
                Verdict::Inside
            } else if tok == COVERED_OUTSIDE {
                if !self.covered_outside_holds(uni, &piece, runs, w.all) {
                    return Err(format!("{}: the covered outside proof does not hold", at()));
                }
                Verdict::Outside
            } else if tok == INSIDE {
                if !uni.inside(&piece, actions(runs)) {
                    return Err(format!("{}: the inside proof does not hold", at()));
                }
                Verdict::Inside
            } else {
                let seq: Vec<usize> = actions(runs).collect();
                if !uni.outside(&piece, &seq) {
                    return Err(format!("{}: the outside proof does not hold", at()));
                }
                Verdict::Outside
            };
            self.record(w, v, level, local, res, seen);
            return Ok(());
        }
        let v = match tok {
            UNDECIDED => Verdict::Undecided,
            INSIDE => {
                let ok = match &self.avoid {
                    Some(av) => self.every_control_reaches(av, &c, scale),
                    None => self.witness_ends_inside(&c, scale, cur.witness()?),
                };
                if !ok {
                    return Err(format!("{}: the inside proof does not hold", at()));
                }
                Verdict::Inside
            }
            OUTSIDE => {
                let ok = match &self.avoid {
                    Some(_) => {
                        let runs = cur.witness()?;
                        if runs.is_empty() {
                            self.outside(&c, scale)
                        } else {
                            let seq: Vec<usize> = actions(runs).collect();
                            self.avoids_with(&c, scale, &seq)
                        }
                    }
                    None => self.outside(&c, scale),
                };
                if !ok {
                    return Err(format!("{}: the outside proof does not hold", at()));
                }
                Verdict::Outside
            }
            _ => return Err(format!("{}: token {tok} needs unicycle proofs", at())),
        };
        self.record(w, v, level, local, res, seen);
        Ok(())
    }
}
