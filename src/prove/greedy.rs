//! UNTRUSTED: greedy control sequences from a value grid, candidates for "inside" witnesses
//! (and avoid mode's evasive ones) that the prover then tests with the checker's proof
//! obligations.
//!
//! From a start state, repeatedly take the action whose exact step lands where the
//! certificate's (interpolated, clamped) value is lowest (reach mode), as the greedy policy
//! of the grid would, until the state is well inside the target or the step budget ends.

/// Reach-mode greedy runs stop after this many steps without getting closer to the target
/// (a run that wanders costs K A 2^n look-ups; on the presets the witnesses found are the
/// same, proofs-notes/sign_hints.md).
pub const STALL_STEPS: usize = 400;

/// The most axes a problem has (`format/problem_model.rs` refuses more).
const MAX_AXES: usize = 16;

/// A state of at most [`MAX_AXES`] coordinates (the first `n` are used).
type State = [f64; MAX_AXES];

/// The data of a greedy search (all f64, all untrusted).
#[derive(Clone, Debug)]
pub struct Greedy {
    pub n: usize,
    /// Phi (n x n, row-major) and Gamma u_a per action of one step
    pub phi: Vec<f64>,
    pub gamma_u: Vec<Vec<f64>>,
    pub lo: Vec<f64>,
    pub h: Vec<f64>,
    pub nodes: Vec<usize>,
    pub strides: Vec<usize>,
    pub values: Vec<f64>,
    pub coords: Vec<usize>,
    pub radius: f64,
    /// avoid mode: prefer the highest value (and the farthest point), for all the steps
    pub maximize: bool,
}

impl Greedy {
    fn step(&self, x: &[f64], a: usize, out: &mut [f64]) {
        let g = &self.gamma_u[a];
        if let ([x0, x1], [o0, o1], [p00, p01, p10, p11]) = (x, &mut *out, &self.phi[..]) {
            // two axes written out: the same products summed by the same `Sum`
            *o0 = [p00 * x0, p01 * x1].into_iter().sum::<f64>() + g[0];
            *o1 = [p10 * x0, p11 * x1].into_iter().sum::<f64>() + g[1];
            return;
        }
        for (i, o) in out.iter_mut().enumerate() {
            let row = &self.phi[i * self.n..(i + 1) * self.n];
            *o = row.iter().zip(x).map(|(p, xj)| p * xj).sum::<f64>() + g[i];
        }
    }

    /// A state on the stack: problems have at most [`MAX_AXES`] axes, so the searches copy
    /// small arrays instead of calling the allocator or `memmove` for two to six numbers.
    fn state(&self, x: &[f64]) -> State {
        let mut s = [0.0; MAX_AXES];
        s[..self.n].copy_from_slice(x);
        s
    }

    /// The multilinear interpolant of the grid at `y`, clamped to the grid box.
    pub fn value_at(&self, y: &[f64]) -> f64 {
        let (base, t) = self.cell(y);
        if self.n == 2 {
            return self.bilinear(base, t[0], t[1]);
        }
        self.corner_sum(base, &t[..self.n])
    }

    /// The cell of the clamped `y`: its lowest vertex and local coordinates (the first `n`).
    fn cell(&self, y: &[f64]) -> (usize, State) {
        let mut base = 0;
        // no allocation per look-up
        let mut t = [0.0f64; MAX_AXES];
        for (k, tk) in t.iter_mut().enumerate().take(self.n) {
            let top = (self.nodes[k] - 1) as f64;
            let s = ((y[k] - self.lo[k]) / self.h[k]).clamp(0.0, top);
            let c = (s.floor() as usize).min(self.nodes[k] - 2);
            *tk = s - c as f64;
            base += c * self.strides[k];
        }
        (base, t)
    }

    /// The corner sum of any dimension: corner bit k picks t_k (else 1 - t_k) on axis k, the
    /// weight the product in axis order, zero weights skipped.
    fn corner_sum(&self, base: usize, t: &[f64]) -> f64 {
        let mut acc = 0.0;
        for corner in 0..(1usize << t.len()) {
            let mut w = 1.0;
            let mut idx = base;
            for (k, &tk) in t.iter().enumerate() {
                if corner >> k & 1 == 1 {
                    w *= tk;
                    idx += self.strides[k];
                } else {
                    w *= 1.0 - tk;
                }
            }
            if w != 0.0 {
                acc += w * self.values[idx];
            }
        }
        acc
    }

    /// [`Greedy::corner_sum`] for two axes, written out: the same weights (axis 0's
    /// factor times axis 1's), corners in the same order, zero weights skipped, so the same
    /// bits.
    #[inline]
    fn bilinear(&self, base: usize, t0: f64, t1: f64) -> f64 {
        let (s0, s1) = (1.0 - t0, 1.0 - t1);
        let (d0, d1) = (self.strides[0], self.strides[1]);
        let corners = [
            (s0 * s1, base),
            (t0 * s1, base + d0),
            (s0 * t1, base + d1),
            (t0 * t1, base + d0 + d1),
        ];
        let mut acc = 0.0;
        for (w, idx) in corners {
            if w != 0.0 {
                acc += w * self.values[idx];
            }
        }
        acc
    }

    fn norm_d(&self, x: &[f64]) -> f64 {
        self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt()
    }

    /// The greedy action sequence from `start` (at most `max_steps` actions; it stops once
    /// the state is within half the radius of the target's center, or, in reach mode, when
    /// its distance to the target has not shrunk for [`STALL_STEPS`] steps).
    pub fn sequence(&self, start: &[f64], max_steps: usize) -> Vec<u16> {
        let n = self.n;
        let mut x = self.state(start);
        let (mut next, mut best_next) = ([0.0; MAX_AXES], [0.0; MAX_AXES]);
        let mut out = Vec::new();
        let (mut closest, mut since) = (f64::INFINITY, 0usize);
        for _ in 0..max_steps {
            let d = self.norm_d(&x[..n]);
            if !self.maximize && d < 0.5 * self.radius {
                break;
            }
            if d < closest {
                (closest, since) = (d, 0);
            } else {
                since += 1;
                if !self.maximize && since > STALL_STEPS {
                    break;
                }
            }
            let mut best = (f64::INFINITY, 0usize);
            let sign = if self.maximize { -1.0 } else { 1.0 };
            for a in 0..self.gamma_u.len() {
                self.step(&x[..n], a, &mut next[..n]);
                // prefer low value (avoid: high); break ties by distance to the target
                let v = sign * (self.value_at(&next[..n]) + 1e-9 * self.norm_d(&next[..n]));
                if v < best.0 {
                    best = (v, a);
                    best_next = next;
                }
            }
            out.push(best.1 as u16);
            x = best_next;
        }
        out
    }
}

impl Greedy {
    /// The first step k <= seq.len() at which the f64 images of the box with center `start`
    /// and half widths `half` lie in the open target: every corner's when `corners`, else
    /// the center's only (a necessary condition). A filter for the prover: the interval test
    /// decides, this only saves it on sequences that cannot work.
    pub fn entry_step(
        &self,
        start: &[f64],
        half: &[f64],
        seq: &[usize],
        corners: bool,
    ) -> Option<usize> {
        let n = self.n;
        let count = if corners { 1usize << n } else { 1 };
        let mut pts: Vec<State> = (0..count)
            .map(|c| {
                let mut x = self.state(start);
                if corners {
                    for j in 0..n {
                        x[j] += if c >> j & 1 == 1 { half[j] } else { -half[j] };
                    }
                }
                x
            })
            .collect();
        let r_sq = self.radius * self.radius;
        let inside = |x: &State| self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>() < r_sq;
        let mut next = [0.0; MAX_AXES];
        for k in 0..=seq.len() {
            if pts.iter().all(inside) {
                return Some(k);
            }
            let a = *seq.get(k)?;
            // the center decides first whether the corners are worth stepping
            for x in pts.iter_mut() {
                self.step(&x[..n], a, &mut next[..n]);
                *x = next;
            }
        }
        None
    }

    /// Two-phase bang-bang candidates: action `a` for `s` steps, then action `b` to the end
    /// (time-optimal controls of integrator chains to a convex target switch rarely), for
    /// about `switches` switch steps s evenly spaced in [0, max_steps]. Returns the sequence
    /// whose center trajectory goes deepest into the target (largest r - ||x_D|| at some
    /// step <= `max_steps`), if any enters it. Cost: actions^2 x (switches + 1) x max_steps
    /// steps (the prefix under `a` is shared by all switch steps).
    pub fn two_phase(&self, start: &[f64], max_steps: usize, switches: usize) -> Option<Vec<u16>> {
        let na = self.gamma_u.len();
        let stride = (max_steps / switches.max(1)).max(1);
        let mut best: Option<(f64, usize, usize, usize)> = None;
        let n = self.n;
        let mut next = [0.0; MAX_AXES];
        for a in 0..na {
            for b in (0..na).filter(|&b| b != a) {
                let mut prefix = self.state(start);
                let mut s = 0;
                while s <= max_steps {
                    // prefix = the state after s steps of a
                    let mut x = prefix;
                    for k in s..=max_steps {
                        let depth = self.radius - self.norm_d(&x[..n]);
                        if depth > 0.0 && best.is_none_or(|bst| depth > bst.0) {
                            best = Some((depth, a, b, s));
                        }
                        if k == max_steps {
                            break;
                        }
                        self.step(&x[..n], b, &mut next[..n]);
                        x = next;
                    }
                    for _ in 0..stride.min(max_steps + 1 - s) {
                        self.step(&prefix[..n], a, &mut next[..n]);
                        prefix = next;
                    }
                    s += stride;
                }
            }
        }
        best.map(|(_, a, b, s)| {
            (0..max_steps)
                .map(|k| if k < s { a as u16 } else { b as u16 })
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out two-axis step is the general product to the bit (signed zeros too).
    #[test]
    fn the_two_axis_step_is_the_general_one() {
        let phi = vec![1.0, 0.05, -0.0, 1.0];
        let g = Greedy {
            n: 2,
            phi: phi.clone(),
            gamma_u: vec![vec![0.00125, 0.05], vec![-0.0, -0.0]],
            lo: vec![0.0; 2],
            h: vec![1.0; 2],
            nodes: vec![2; 2],
            strides: vec![2, 1],
            values: vec![0.0; 4],
            coords: vec![0, 1],
            radius: 0.5,
            maximize: false,
        };
        for x in [
            [0.3, -1.7],
            [-0.0, 0.0],
            [0.0, -0.0],
            [1e300, -1e-300],
            [2.5, 2.5],
        ] {
            for a in 0..2 {
                let mut out = [0.0; 2];
                g.step(&x, a, &mut out);
                for (i, o) in out.iter().enumerate() {
                    let row = &phi[2 * i..2 * i + 2];
                    let want =
                        row.iter().zip(&x).map(|(p, xj)| p * xj).sum::<f64>() + g.gamma_u[a][i];
                    assert_eq!(o.to_bits(), want.to_bits(), "{x:?}, action {a}");
                }
            }
        }
    }

    /// The written-out two-axis corner sum is the general one to the bit, on the grid, off it
    /// (clamped), on nodes and cell edges (zero weights).
    #[test]
    fn the_bilinear_sum_is_the_general_one() {
        let (n0, n1) = (7usize, 5usize);
        let values: Vec<f64> = (0..n0 * n1)
            .map(|i| ((i * 7919 % 101) as f64 - 50.0) / 37.0)
            .collect();
        let g = Greedy {
            n: 2,
            phi: vec![1.0, 0.0, 0.0, 1.0],
            gamma_u: vec![vec![0.0, 0.0]],
            lo: vec![-1.0, -2.0],
            h: vec![1.0 / 3.0, 1.0],
            nodes: vec![n0, n1],
            strides: vec![n1, 1],
            values,
            coords: vec![0, 1],
            radius: 0.5,
            maximize: false,
        };
        // the corner sum of any dimension, which value_at takes for d != 2
        let general = |y: &[f64]| {
            let (base, t) = g.cell(y);
            g.corner_sum(base, &t[..2])
        };
        for i in 0..400 {
            let y = [-1.5 + (i % 20) as f64 * 0.17, -2.5 + (i / 20) as f64 * 0.29];
            assert_eq!(g.value_at(&y).to_bits(), general(&y).to_bits(), "{y:?}");
        }
        for y in [[-1.0, -2.0], [1.0, 2.0], [0.0, 0.0], [-1.0 / 3.0, 1.0]] {
            assert_eq!(g.value_at(&y).to_bits(), general(&y).to_bits(), "{y:?}");
        }
    }
}
