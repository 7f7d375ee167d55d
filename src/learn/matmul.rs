//! f32 matrix products for the trainer's hand-written passes: a bounds-checked wrapper over
//! the `gemm` crate (the GEMM candle itself runs on the CPU), one thread per call (the
//! trainer parallelizes over row blocks instead), and plain loops for the thin products of a
//! SIREN's first and last layers (an input of 2 to 6 coordinates, one output), where the
//! crate's packing costs more than the arithmetic.

/// A strided matrix inside a slice: element (i, j) is `data[i * rs + j * cs]`.
#[derive(Clone, Copy, Debug)]
pub struct Strided<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl<'a> Strided<'a> {
    /// `data` as a row-major `rows x cols` matrix.
    pub fn rows(data: &'a [f32], rows: usize, cols: usize) -> Strided<'a> {
        Strided {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Strided<'a> {
        Strided {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }

    /// One past the largest index the view reads (0 when it is empty); panics on overflow.
    fn span(&self) -> usize {
        if self.rows == 0 || self.cols == 0 {
            return 0;
        }
        let span = (self.rows - 1)
            .checked_mul(self.rs)
            .zip((self.cols - 1).checked_mul(self.cs))
            .and_then(|(a, b)| a.checked_add(b)?.checked_add(1));
        span.expect("a view whose indices overflow")
    }
}

/// At most this many rows, inner terms or columns make a product thin.
const THIN: usize = 8;

/// `dst = lhs * rhs`, or `dst += lhs * rhs` when `accumulate`; `dst` is row-major
/// `lhs.rows x rhs.cols`. Thin products (few rows, inner terms or columns) by plain loops,
/// the others by [`gemm_into`]. Panics (never reads or writes out of bounds) when the shapes do
/// not agree or a view does not fit in its slice.
pub fn product(dst: &mut [f32], lhs: Strided<'_>, rhs: Strided<'_>, accumulate: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    check_shapes(dst, lhs, rhs);
    if m == 0 || n == 0 {
        return;
    }
    if !accumulate {
        dst[..m * n].fill(0.0);
    }
    if m <= THIN || k <= THIN {
        axpys(&mut dst[..m * n], lhs, rhs);
    } else if n <= THIN && lhs.cs == 1 {
        dots(&mut dst[..m * n], lhs, rhs);
    } else if n <= THIN {
        // dst^T = rhs^T lhs^T, whose right factor (lhs^T) has contiguous rows
        let mut t = vec![0.0f32; n * m];
        axpys(&mut t, rhs.t(), lhs.t());
        for (i, row) in dst[..m * n].chunks_exact_mut(n).enumerate() {
            row.iter_mut()
                .zip(t[i..].iter().step_by(m))
                .for_each(|(d, v)| *d += v);
        }
    } else {
        gemm_into(dst, lhs, rhs, true);
    }
}

/// `dst += lhs * rhs`, row by row as sums of rows of `rhs` (copied to row-major first when
/// its rows are not contiguous).
fn axpys(dst: &mut [f32], lhs: Strided<'_>, rhs: Strided<'_>) {
    let (k, n) = (rhs.rows, rhs.cols);
    let owned: Vec<f32>;
    let b: &[f32] = if rhs.cs == 1 && rhs.rs == n {
        rhs.data
    } else {
        owned = (0..k * n)
            .map(|e| rhs.data[(e / n) * rhs.rs + (e % n) * rhs.cs])
            .collect();
        &owned
    };
    for (i, out) in dst.chunks_exact_mut(n).enumerate() {
        for (l, brow) in b.chunks_exact(n).take(k).enumerate() {
            let c = lhs.data[i * lhs.rs + l * lhs.cs];
            out.iter_mut().zip(brow).for_each(|(o, v)| *o += c * v);
        }
    }
}

/// `dst += lhs * rhs` for contiguous rows of `lhs`, entry by entry as dot products with the
/// columns of `rhs` (copied to contiguous rows first).
fn dots(dst: &mut [f32], lhs: Strided<'_>, rhs: Strided<'_>) {
    let (k, n) = (rhs.rows, rhs.cols);
    let bt: Vec<f32> = (0..n * k)
        .map(|e| rhs.data[(e % k) * rhs.rs + (e / k) * rhs.cs])
        .collect();
    for (i, out) in dst.chunks_exact_mut(n).enumerate() {
        let a = &lhs.data[i * lhs.rs..i * lhs.rs + k];
        for (o, col) in out.iter_mut().zip(bt.chunks_exact(k)) {
            *o += dot(a, col);
        }
    }
}

/// Panics unless `lhs * rhs` is defined, `dst` holds it and both views fit their slices (no
/// index computation overflows).
fn check_shapes(dst: &[f32], lhs: Strided<'_>, rhs: Strided<'_>) {
    assert_eq!(rhs.rows, lhs.cols, "inner dimensions");
    let size = lhs
        .rows
        .checked_mul(rhs.cols)
        .expect("a product whose size overflows");
    assert!(dst.len() >= size, "destination too short");
    assert!(lhs.data.len() >= lhs.span() && rhs.data.len() >= rhs.span());
}

/// sum_i a_i b_i in eight partial sums (so that it vectorizes).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for j in 0..8 {
            acc[j] += x[j] * y[j];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// [`product`] by the `gemm` crate whatever the shapes.
pub fn gemm_into(dst: &mut [f32], lhs: Strided<'_>, rhs: Strided<'_>, accumulate: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    check_shapes(dst, lhs, rhs);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    let s = |v: usize| isize::try_from(v).expect("stride fits isize");
    // SAFETY: the asserts above keep every index gemm forms ((i, j) below (m, n) and l below k,
    // with the strides given) inside the three slices; dst does not alias the inputs (it is
    // borrowed mutably).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            s(n),
            accumulate,
            lhs.data.as_ptr(),
            s(lhs.cs),
            s(lhs.rs),
            rhs.data.as_ptr(),
            s(rhs.cs),
            s(rhs.rs),
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: Strided<'_>, b: Strided<'_>) -> Vec<f64> {
        let mut out = vec![0.0; a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                for l in 0..a.cols {
                    out[i * b.cols + j] += f64::from(a.data[i * a.rs + l * a.cs])
                        * f64::from(b.data[l * b.rs + j * b.cs]);
                }
            }
        }
        out
    }

    #[test]
    fn products_and_transposes_match_the_naive_sum() {
        let a: Vec<f32> = (0..35).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..35).map(|i| (i as f32 * 0.11).cos()).collect();
        let (av, bv) = (Strided::rows(&a, 5, 7), Strided::rows(&b, 7, 5));
        let cases = [
            (av, bv),
            (bv.t(), av.t()),
            (av, Strided::rows(&b, 5, 7).t()),
        ];
        for (l, r) in cases {
            check(l, r, gemm_into);
            check(l, r, product);
        }
    }

    fn check(l: Strided<'_>, r: Strided<'_>, f: fn(&mut [f32], Strided<'_>, Strided<'_>, bool)) {
        let want = naive(l, r);
        let mut got = vec![0.5f32; l.rows * r.cols];
        f(&mut got, l, r, false);
        for (g, w) in got.iter().zip(&want) {
            assert!((f64::from(*g) - w).abs() < 1e-4, "{g} vs {w}");
        }
        f(&mut got, l, r, true);
        for (g, w) in got.iter().zip(&want) {
            assert!((f64::from(*g) - 2.0 * w).abs() < 1e-4, "{g} vs 2 x {w}");
        }
    }

    /// Every path of `product`: thin rows, thin inner terms, thin columns with contiguous and
    /// with strided rows of the left factor, and the GEMM; transposed and plain views.
    #[test]
    fn every_path_of_product_matches_the_naive_sum() {
        let a: Vec<f32> = (0..40 * 33).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..40 * 33).map(|i| (i as f32 * 0.11).cos()).collect();
        let cases = [
            (Strided::rows(&a, 3, 40), Strided::rows(&b, 40, 33)),
            (Strided::rows(&a, 40, 2), Strided::rows(&b, 33, 2).t()),
            (Strided::rows(&a, 33, 40), Strided::rows(&b, 1, 40).t()),
            (Strided::rows(&a, 40, 33).t(), Strided::rows(&b, 40, 3)),
            (Strided::rows(&a, 33, 40), Strided::rows(&b, 40, 33)),
            (Strided::rows(&a, 40, 33).t(), Strided::rows(&b, 33, 40).t()),
        ];
        for (l, r) in cases {
            check(l, r, product);
        }
    }

    #[test]
    fn mismatched_shapes_and_short_slices_panic_before_any_access() {
        let a = [0.0f32; 6];
        for f in [gemm_into, product] {
            let inner = std::panic::catch_unwind(|| {
                f(
                    &mut [0.0; 4],
                    Strided::rows(&a, 2, 3),
                    Strided::rows(&a, 2, 3),
                    false,
                )
            });
            assert!(inner.is_err());
            let short = std::panic::catch_unwind(|| {
                f(
                    &mut [0.0; 4],
                    Strided::rows(&a, 2, 4),
                    Strided::rows(&a, 4, 2),
                    false,
                )
            });
            assert!(short.is_err());
        }
    }
}
