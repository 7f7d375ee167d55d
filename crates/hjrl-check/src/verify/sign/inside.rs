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

impl Classifier {
    /// Whether the box with center `c` and half widths `hw` (= level-0 half widths times
    /// `scale`) is inside: some candidate control sequence puts every corner image in the
    /// open target at a step k <= max_steps.
    pub(super) fn inside(&self, c: &[Ival], scale: Ival, two_phase: &TwoPhase) -> bool {
        // the greedy sequence of the grid first (it usually works), then constant actions
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let seq = self.search.sequence(&start, self.max_steps);
        if self.witness_ok(c, scale, seq.into_iter().map(usize::from)) {
            return true;
        }
        let constant_steps = self.max_steps.min(400);
        if (0..self.gamma_u.len())
            .any(|a| self.witness_ok(c, scale, (0..constant_steps).map(|_| a)))
        {
            return true;
        }
        // short witness budgets: the deepest two-phase bang-bang sequence of the level-0
        // cell's center (searched once per cell, at its first piece that needs it)
        if self.max_steps <= 400 {
            let seq = two_phase.get_or_init(|| {
                self.search
                    .two_phase(&start, self.max_steps, TWO_PHASE_SWITCHES)
            });
            if let Some(seq) = seq {
                return self.witness_ok(c, scale, seq.iter().map(|&a| usize::from(a)));
            }
        }
        false
    }

    pub(super) fn witness_ok(
        &self,
        c: &[Ival],
        scale: Ival,
        seq: impl Iterator<Item = usize>,
    ) -> bool {
        let mut x = c.to_vec();
        let mut seq = seq;
        for k in 0..=self.max_steps {
            if self.box_in_target(&x, k, scale) {
                return true;
            }
            let Some(a) = seq.next() else { return false };
            let Some(gu) = self.gamma_u.get(a) else {
                return false;
            };
            x = affine(&self.phi, &x, gu);
        }
        false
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
