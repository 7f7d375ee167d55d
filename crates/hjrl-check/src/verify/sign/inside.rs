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
pub fn runs_of(seq: &[usize]) -> Option<Vec<u32>> {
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
