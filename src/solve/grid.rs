//! The uniform grid and multilinear interpolation (untrusted, f64).

/// A uniform Cartesian grid (the solver's f64 lattice; the wire format's is `problem_v1::Grid`), C order (last axis fastest).
#[derive(Clone, Debug)]
pub struct Lattice {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub n: Vec<usize>,
    /// spacing h_k = (hi_k - lo_k) / (n_k - 1)
    pub h: Vec<f64>,
    /// flat-index stride of each axis
    pub strides: Vec<usize>,
    pub len: usize,
    /// flat offset of cell corner c (bit D-1-k of c set: +1 on axis k)
    pub corner_offsets: Vec<usize>,
    /// per axis: periodic of period hi - lo (then node n - 1 is a ghost: the problem's node 0
    /// once more, at lo + P), or clamped
    pub periodic: Vec<bool>,
}

/// Where a point falls: the flat index of the cell's lowest vertex and the local
/// coordinates t_k in [0, 1].
#[derive(Clone, Copy, Debug)]
pub struct Stencil<const D: usize> {
    pub base: usize,
    pub t: [f64; D],
}

impl Lattice {
    /// A grid with the given bounds and node counts (each >= 2).
    pub fn new(lo: Vec<f64>, hi: Vec<f64>, n: Vec<usize>) -> Self {
        let d = n.len();
        let h = (0..d)
            .map(|k| (hi[k] - lo[k]) / (n[k] - 1) as f64)
            .collect();
        let mut strides = vec![1; d];
        for k in (0..d.saturating_sub(1)).rev() {
            strides[k] = strides[k + 1] * n[k + 1];
        }
        let len = n.iter().product();
        let corner_offsets = (0..1usize << d)
            .map(|c| {
                (0..d)
                    .filter(|k| c >> (d - 1 - k) & 1 == 1)
                    .map(|k| strides[k])
                    .sum()
            })
            .collect();
        Lattice {
            corner_offsets,
            periodic: vec![false; d],
            lo,
            hi,
            n,
            h,
            strides,
            len,
        }
    }

    /// The same lattice with the axes marked in `periodic` periodic of period hi - lo: a
    /// point's coordinate is reduced into [lo, hi) before it is located, so its cell is
    /// one of the first n - 1, and the last node stands for node 0: a ghost node with node
    /// 0's coordinate ([`Lattice::coordinate`]), so a synchronous backup gives it node 0's
    /// value; [`Lattice::sync_ghosts`] copies node 0's value after other methods.
    pub fn with_periodic(mut self, periodic: Vec<bool>) -> Self {
        self.periodic = periodic;
        self
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.n.len()
    }

    /// Coordinate of index `i` on axis `k`: lo + i h, except that the ghost node of a
    /// periodic axis (its last) takes node 0's coordinate, so that its cost and its feet are
    /// node 0's and a synchronous backup gives it node 0's value to the bit.
    #[inline]
    pub fn coordinate(&self, k: usize, i: usize) -> f64 {
        let i = if self.periodic[k] && i + 1 == self.n[k] {
            0
        } else {
            i
        };
        self.lo[k] + i as f64 * self.h[k]
    }

    /// Coordinates of node `flat` written into `x` ([`Lattice::coordinate`]).
    pub fn node(&self, flat: usize, x: &mut [f64]) {
        let mut r = flat;
        for (k, xk) in x.iter_mut().enumerate().take(self.dim()) {
            let i = r / self.strides[k];
            r %= self.strides[k];
            *xk = self.coordinate(k, i);
        }
    }

    /// Sets every ghost node (the last index of a periodic axis) to the node it stands for
    /// (index 0 on those axes), so that interpolation across a seam reads node 0's value.
    pub fn sync_ghosts<T: Copy>(&self, v: &mut [T]) {
        if !self.periodic.iter().any(|&p| p) {
            return;
        }
        for flat in 0..self.len.min(v.len()) {
            let mut src = flat;
            let mut r = flat;
            for k in 0..self.dim() {
                let i = r / self.strides[k];
                r %= self.strides[k];
                if self.periodic[k] && i + 1 == self.n[k] {
                    src -= i * self.strides[k];
                }
            }
            if src != flat {
                v[flat] = v[src];
            }
        }
    }

    /// Multi-index of node `flat`.
    pub fn multi_index(&self, flat: usize) -> Vec<usize> {
        let mut r = flat;
        (0..self.dim())
            .map(|k| {
                let i = r / self.strides[k];
                r %= self.strides[k];
                i
            })
            .collect()
    }

    /// Multi-index of node `flat` as an array (the first `D` axes; `D` is the dimension).
    #[inline]
    pub fn multi_index_array<const D: usize>(&self, flat: usize) -> [usize; D] {
        let mut idx = [0usize; D];
        let mut r = flat;
        for (k, ik) in idx.iter_mut().enumerate() {
            *ik = r / self.strides[k];
            r %= self.strides[k];
        }
        idx
    }

    /// The stencil of `y` after clamping it to the grid box.
    #[inline]
    pub fn locate<const D: usize>(&self, y: &[f64]) -> Stencil<D> {
        let mut base = 0;
        let mut t = [0.0; D];
        for k in 0..D {
            let (c, tk) = self.locate_axis(k, y[k]);
            t[k] = tk;
            base += c * self.strides[k];
        }
        Stencil { base, t }
    }

    /// [`Lattice::locate`] on axis `k` alone: the clamped coordinate's cell index and local
    /// coordinate (the same operations, so the same bits).
    #[inline]
    pub fn locate_axis(&self, k: usize, y: f64) -> (usize, f64) {
        let yk = if self.periodic[k] {
            self.lo[k] + (y - self.lo[k]).rem_euclid(self.hi[k] - self.lo[k])
        } else {
            y.clamp(self.lo[k], self.hi[k])
        };
        let s = (yk - self.lo[k]) / self.h[k];
        let c = (s.floor().max(0.0) as usize).min(self.n[k] - 2);
        (c, (s - c as f64).clamp(0.0, 1.0))
    }

    /// The multilinear interpolant of `v` at a located point.
    ///
    /// D = 2: bilinear interpolation written out. D = 1 and D > 6: the weight form
    /// sum_c prod_k w_k(c) v[c]. 3 <= D <= 6: gather the 2^D corner values and reduce them
    /// axis by axis (2^D - 1 linear interpolations instead of D 2^D products).
    #[inline(always)]
    pub fn interp<const D: usize>(&self, v: &[f64], s: &Stencil<D>) -> f64 {
        self.interp_at(v, s.base, &s.t)
    }

    /// [`Lattice::interp`] of the cell with lowest vertex `base` at local coordinates `t`
    /// (the same operations in the same order: the results agree to the bit).
    #[inline(always)]
    pub fn interp_at<const D: usize>(&self, v: &[f64], base: usize, t: &[f64; D]) -> f64 {
        debug_assert!(base < self.len, "a base from locate");
        let s = Stencil { base, t: *t };
        if (3..=6).contains(&D) {
            let mut buf = [0.0f64; 64];
            let corners = 1usize << D;
            for (b, &off) in buf.iter_mut().zip(&self.corner_offsets[..corners]) {
                // base + off < len: locate keeps the cell inside the grid
                *b = v[s.base.wrapping_add(off)];
            }
            // the highest corner bit is axis 0
            return reduce_corners(&mut buf[..corners], &s.t);
        }
        if D == 2 {
            // the common case, written out: bilinear interpolation
            // the last axis is contiguous (stride 1): two pairs of neighbours
            let (t0, t1) = (s.t[0], s.t[1]);
            let b = s.base;
            let b2 = b.wrapping_add(self.strides[0]);
            let (r0, r1) = (&v[b..b.wrapping_add(2)], &v[b2..b2.wrapping_add(2)]);
            let lo = (1.0 - t1) * r0[0] + t1 * r0[1];
            let hi = (1.0 - t1) * r1[0] + t1 * r1[1];
            return (1.0 - t0) * lo + t0 * hi;
        }
        let mut acc = 0.0;
        for corner in 0..(1usize << D) {
            let mut w = 1.0;
            for k in 0..D {
                if corner >> (D - 1 - k) & 1 == 1 {
                    w *= s.t[k];
                } else {
                    w *= 1.0 - s.t[k];
                }
            }
            acc += w * v[s.base + self.corner_offsets[corner]];
        }
        acc
    }
}

/// Reduces `2^m` corner values (the highest corner bit the first axis) by linear
/// interpolation axis by axis, the first axis first, with local coordinates `t[..m]`:
/// `buf[j] = (1 - t) buf[j] + t buf[j + half]`, the same operations in the same order for
/// every caller (so interpolants computed this way agree to the bit).
#[inline(always)]
pub fn reduce_corners(buf: &mut [f64], t: &[f64]) -> f64 {
    let mut half = buf.len() >> 1;
    let mut j = 0;
    while half > 0 {
        let tj = t[j];
        for m in 0..half {
            buf[m] = (1.0 - tj) * buf[m] + tj * buf[m + half];
        }
        half >>= 1;
        j += 1;
    }
    buf[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_on_multilinear_functions() {
        let g = Lattice::new(vec![-1.0, 0.0], vec![1.0, 2.0], vec![5, 9]);
        let f = |x: &[f64]| 0.5 + 2.0 * x[0] - x[1] + 3.0 * x[0] * x[1];
        let mut x = [0.0; 2];
        let v: Vec<f64> = (0..g.len)
            .map(|i| {
                g.node(i, &mut x);
                f(&x)
            })
            .collect();
        for y in [
            [0.13, 1.71],
            [-1.0, 0.0],
            [1.0, 2.0],
            [0.5, 0.25],
            [-0.999, 1.999],
        ] {
            let s = g.locate::<2>(&y);
            assert!((g.interp(&v, &s) - f(&y)).abs() < 1e-12, "{y:?}");
        }
        // clamped: the value at the clamped point
        let s = g.locate::<2>(&[5.0, -3.0]);
        assert!((g.interp(&v, &s) - f(&[1.0, 0.0])).abs() < 1e-12);
    }

    #[test]
    fn a_periodic_axis_wraps_its_coordinate() {
        // period 4 on axis 0: nodes 0, 1, 2, 3 and the ghost at 4
        let g = Lattice::new(vec![0.0, 0.0], vec![4.0, 1.0], vec![5, 2])
            .with_periodic(vec![true, false]);
        let (c, t) = g.locate_axis(0, -0.25);
        assert_eq!((c, t), (3, 0.75));
        let (c, t) = g.locate_axis(0, 9.5);
        assert_eq!((c, t), (1, 0.5));
        // clamped axis unchanged
        assert_eq!(g.locate_axis(1, 3.0), (0, 1.0));
    }

    #[test]
    fn weights_nonnegative_and_sum_to_one() {
        let g = Lattice::new(vec![0.0; 3], vec![1.0; 3], vec![4, 3, 6]);
        let ones = vec![1.0; g.len];
        for y in [[0.1, 0.7, 0.33], [0.0, 1.0, 0.5], [0.999, 0.001, 1.0]] {
            let s = g.locate::<3>(&y);
            assert!(s.t.iter().all(|t| (0.0..=1.0).contains(t)));
            assert!((g.interp(&ones, &s) - 1.0).abs() < 1e-15);
        }
    }
}
