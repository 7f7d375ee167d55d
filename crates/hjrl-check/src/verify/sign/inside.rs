//! `inside` proofs: one piecewise-constant control sequence (a witness) drives a whole box
//! strictly inside the open target at a step time; the box's image is tested corner by corner
//! (n <= [`CORNER_DIM`]) or through its interval hull.

use super::*;

/// gens eps for every sign pattern eps in {-1, 1}^n (corner `c`: bit j set = +1).
pub(super) fn corner_offsets(gens: &[Vec<Ival>], n: usize) -> Vec<Vec<Ival>> {
    (0..1usize << n)
        .map(|c| {
            gens.iter()
                .map(|g| {
                    (0..n).fold(ival::ZERO, |s, j| {
                        if c >> j & 1 == 1 {
                            s + g[j]
                        } else {
                            s - g[j]
                        }
                    })
                })
                .collect()
        })
        .collect()
}

/// `seq` as runs `(action << 16) | steps` of at most 65,535 steps (`None` when an action
/// index does not fit 16 bits).
pub(super) fn runs_of(seq: &[usize]) -> Option<Vec<u32>> {
    let mut runs: Vec<u32> = Vec::new();
    let mut last: Option<(u16, u16)> = None;
    for &a in seq {
        let a = u16::try_from(a).ok()?;
        last = match last {
            Some((b, n)) if b == a && n < u16::MAX => Some((b, n + 1)),
            Some((b, n)) => {
                runs.push(crate::format::sign_hint::run_word(b, n));
                Some((a, 1))
            }
            None => Some((a, 1)),
        };
    }
    if let Some((b, n)) = last {
        runs.push(crate::format::sign_hint::run_word(b, n));
    }
    Some(runs)
}

impl Classifier {
    /// A witness for the box with center `c` and half widths `hw` (= level-0 half widths
    /// times `scale`): a candidate control sequence that puts every corner image in the open
    /// target at a step k <= max_steps, cut after that step (the prover's search). Without
    /// one, `Err(near)`: whether some candidate brought the box's center into the target (in
    /// f64), the prover's sign that bisecting the box may pay.
    pub(super) fn find_inside(
        &self,
        c: &[Ival],
        scale: Ival,
        two_phase: &TwoPhase,
    ) -> Result<Vec<usize>, bool> {
        let near = std::cell::Cell::new(false);
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let half: Vec<f64> = self
            .half
            .iter()
            .map(|&h| ival::mid(h * scale))
            .collect();
        // the sequence cut at its hitting step, kept only when the checker's own test of a
        // hinted witness accepts it; an f64 simulation first skips sequences that do not
        // bring the center in, and finds where the corners enter
        let cut = |seq: Vec<usize>| {
            let k0 = self.search.entry_step(&start, &half, &seq, false)?;
            near.set(true);
            let checked = |k: usize| {
                let runs = runs_of(seq.get(..k)?)?;
                self.witness_ends_inside(c, scale, &runs)
                    .then(|| seq[..k].to_vec())
            };
            if self.n <= CORNER_DIM {
                // where the f64 corners enter, and a few steps on (rounding)
                let k1 = self.search.entry_step(&start, &half, &seq, true)?.max(k0);
                if let Some(w) = (k1..=k1 + 8).find_map(checked) {
                    return Some(w);
                }
            }
            checked(self.witness_steps(c, scale, seq.iter().copied())?)
        };
        // the greedy sequence of the grid first (it usually works), then constant actions
        let seq = self.search.sequence(&start, self.max_steps);
        if let Some(w) = cut(seq.into_iter().map(usize::from).collect()) {
            return Ok(w);
        }
        let constant_steps = self.max_steps.min(400);
        for a in 0..self.gamma_u.len() {
            if let Some(w) = cut(vec![a; constant_steps]) {
                return Ok(w);
            }
        }
        // short witness budgets: the deepest two-phase bang-bang sequence of the level-0
        // cell's center (searched once per cell, at its first piece that needs it)
        if self.max_steps <= 400 {
            let seq = two_phase.get_or_init(|| {
                self.search
                    .two_phase(&start, self.max_steps, TWO_PHASE_SWITCHES)
            });
            if let Some(w) = seq
                .as_ref()
                .and_then(|seq| cut(seq.iter().map(|&a| usize::from(a)).collect()))
            {
                return Ok(w);
            }
        }
        Err(near.get())
    }

    /// Whether the hinted witness (`runs`: `(action << 16) | steps` words, at most max_steps
    /// steps in all) ends with every point of the box in the open target: the proof
    /// obligation of a hint, whose witness stops at its hitting step. Each run is one affine
    /// map from the run tables (Phi^s, sum_{j<s} Phi^j Gamma u_a), then one box test.
    pub(super) fn witness_ends_inside(&self, c: &[Ival], scale: Ival, runs: &[u32]) -> bool {
        let mut x = c.to_vec();
        let mut k = 0usize;
        for &r in runs {
            let (a, s) = ((r >> 16) as usize, (r & 0xffff) as usize);
            k = match k.checked_add(s) {
                Some(k) => k,
                None => return false,
            };
            let (Some(p), Some(d)) = (self.pow.get(s), self.drift.get(a).and_then(|d| d.get(s)))
            else {
                return false;
            };
            if k > self.max_steps {
                return false;
            }
            x = affine(p, &x, d);
        }
        self.box_in_target(&x, k, scale)
    }

    /// The first step k <= max_steps at which `seq` has put every point of the box in the
    /// open target (by the exact step maps, in intervals), if any.
    pub(super) fn witness_steps(
        &self,
        c: &[Ival],
        scale: Ival,
        seq: impl Iterator<Item = usize>,
    ) -> Option<usize> {
        let mut x = c.to_vec();
        let mut seq = seq;
        for k in 0..=self.max_steps {
            if self.box_in_target(&x, k, scale) {
                return Some(k);
            }
            let gu = self.gamma_u.get(seq.next()?)?;
            x = affine(&self.phi, &x, gu);
        }
        None
    }

    pub(super) fn box_in_target(&self, center: &[Ival], k: usize, scale: Ival) -> bool {
        // necessary: the center is in the disc
        if !ival::certainly_lt(norm_sq_d(&self.coords, center), self.r_sq) {
            return false;
        }
        if self.n > CORNER_DIM {
            // the interval hull of the image: |x_r| <= |c_r| + sum_j |gens_rj| scale
            let Some(g) = self.gens.get(k) else {
                return false;
            };
            let sq = self.coords.iter().zip(g).fold(ival::ZERO, |s, (&row, gr)| {
                let spread = gr.iter().fold(ival::ZERO, |a, &x| a + ival::abs(x));
                s + ival::sqr(spread.mul_add(scale, ival::abs(center[row])))
            });
            return ival::certainly_lt(sq, self.r_sq);
        }
        let Some(offs) = self.offsets.get(k) else {
            return false;
        };
        offs.iter().all(|o| {
            let sq = self
                .coords
                .iter()
                .zip(o)
                .fold(ival::ZERO, |s, (&row, &off)| {
                    s + ival::sqr(off.mul_add(scale, center[row]))
                });
            ival::certainly_lt(sq, self.r_sq)
        })
    }
}
