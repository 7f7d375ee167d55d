//! The sweep of a 2-D, two-action travel-cost operator over its foot cache, four nodes at a
//! time in AVX2 (untrusted, f64). Every lane performs the operations of
//! [`super::grid::Lattice::interp_at`]'s bilinear case and of the scalar sweep kernel in the
//! same order, with separate multiplies and adds (no fused multiply-add), so the values and
//! the policy are the same bits; the largest change is the same number (a max does not round).

/// The foot cache of a 2-D two-action operator: per node `[base(a0), base(a1)]` and
/// `[t0(a0), t1(a0), t0(a1), t1(a1)]`, node-major as the operator stores it.
pub(super) struct Feet2<'a> {
    pub base: &'a [u32],
    pub t: &'a [f64],
}

/// Whether every foot cell's corners (`b`, `b + 1`, `b + stride`, `b + stride + 1`) lie below
/// `len`: the condition under which [`sweep`] reads only inside the value array. Checked once
/// per operator.
pub(super) fn corners_in_range(base: &[u32], stride: usize, len: usize) -> bool {
    base.iter()
        .all(|&b| (b as usize).saturating_add(stride).saturating_add(1) < len)
}

/// Nodes `0..4k` of a chunk (`k` as large as the chunk allows; the caller sweeps the rest):
/// `o[j] = cost[j] + opt_a gamma I[v](foot(j, a))`, `p[j]` the first optimal action (`MIN`:
/// reach, the minimum). Returns (nodes swept, max |o[j] - old[j]| over them), or `None` when
/// the CPU has no AVX2. The caller guarantees [`corners_in_range`] for `feet.base`.
#[allow(clippy::too_many_arguments)]
pub(super) fn sweep<const MIN: bool>(
    v: &[f64],
    stride: usize,
    gamma: f64,
    o: &mut [f64],
    p: &mut [u16],
    cost: &[f64],
    old: &[f64],
    feet: Feet2<'_>,
) -> Option<(usize, f64)> {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx2") {
            let n = o.len().min(p.len()).min(cost.len()).min(old.len());
            let n = n.min(feet.base.len() / 2).min(feet.t.len() / 4) / 4 * 4;
            // SAFETY: AVX2 is present; the slices hold `n` nodes (checked above) and every
            // corner the gathers read is inside `v` (the caller's `corners_in_range`).
            let change = unsafe { avx2::sweep::<MIN>(v, stride, gamma, o, p, cost, old, &feet, n) };
            return Some((n, change));
        }
    }
    let _ = (v, stride, gamma, o, p, cost, old, feet);
    None
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Feet2;
    use std::arch::x86_64::*;

    /// gamma * I[v] of one action for four nodes: `b` the cells' lowest corners, `t0`, `t1`
    /// their local coordinates; `(1 - t1) r00 + t1 r01`, the same for the upper row, then
    /// `(1 - t0) lo + t0 hi`, as `interp_at`. The corner pairs (`b`, `b + 1`) and
    /// (`b + stride`, `b + stride + 1`) are two 16-byte loads per node (gathers are slower
    /// on this machine), interleaved into the four corner vectors.
    #[target_feature(enable = "avx2")]
    unsafe fn continuation(
        v: *const f64,
        b: [usize; 4],
        stride: usize,
        t0: __m256d,
        t1: __m256d,
        gamma: __m256d,
    ) -> __m256d {
        let one = _mm256_set1_pd(1.0);
        // [r(b0), r(b0 + 1), r(b2), r(b2 + 1)] and the same for nodes 1 and 3
        let pairs = |off: usize| {
            let p02 = _mm256_loadu2_m128d(v.add(b[2] + off), v.add(b[0] + off));
            let p13 = _mm256_loadu2_m128d(v.add(b[3] + off), v.add(b[1] + off));
            (_mm256_unpacklo_pd(p02, p13), _mm256_unpackhi_pd(p02, p13))
        };
        let (r00, r01) = pairs(0);
        let (r10, r11) = pairs(stride);
        let s1 = _mm256_sub_pd(one, t1);
        let lo = _mm256_add_pd(_mm256_mul_pd(s1, r00), _mm256_mul_pd(t1, r01));
        let hi = _mm256_add_pd(_mm256_mul_pd(s1, r10), _mm256_mul_pd(t1, r11));
        let s0 = _mm256_sub_pd(one, t0);
        let res = _mm256_add_pd(_mm256_mul_pd(s0, lo), _mm256_mul_pd(t0, hi));
        _mm256_mul_pd(gamma, res)
    }

    /// See [`super::sweep`]; `n` a multiple of 4 that every slice holds.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn sweep<const MIN: bool>(
        v: &[f64],
        stride: usize,
        gamma: f64,
        o: &mut [f64],
        p: &mut [u16],
        cost: &[f64],
        old: &[f64],
        feet: &Feet2<'_>,
        n: usize,
    ) -> f64 {
        let vp = v.as_ptr();
        let g = _mm256_set1_pd(gamma);
        let sign = _mm256_set1_pd(-0.0);
        let mut acc = _mm256_setzero_pd();
        for j in (0..n).step_by(4) {
            // bases of nodes j..j+4 ([a0, a1] per node)
            let fb = feet.base.get_unchecked(2 * j..2 * j + 8);
            let b0 = [0, 2, 4, 6].map(|k| *fb.get_unchecked(k) as usize);
            let b1 = [1, 3, 5, 7].map(|k| *fb.get_unchecked(k) as usize);
            // t of node j+l: [t0(a0), t1(a0), t0(a1), t1(a1)]; transpose the 4 x 4 block
            let tp = feet.t.as_ptr().add(4 * j);
            let (n0, n1, n2, n3) = (
                _mm256_loadu_pd(tp),
                _mm256_loadu_pd(tp.add(4)),
                _mm256_loadu_pd(tp.add(8)),
                _mm256_loadu_pd(tp.add(12)),
            );
            let (l01, h01) = (_mm256_unpacklo_pd(n0, n1), _mm256_unpackhi_pd(n0, n1));
            let (l23, h23) = (_mm256_unpacklo_pd(n2, n3), _mm256_unpackhi_pd(n2, n3));
            let a0t0 = _mm256_permute2f128_pd::<0x20>(l01, l23);
            let a0t1 = _mm256_permute2f128_pd::<0x20>(h01, h23);
            let a1t0 = _mm256_permute2f128_pd::<0x31>(l01, l23);
            let a1t1 = _mm256_permute2f128_pd::<0x31>(h01, h23);
            let c0 = continuation(vp, b0, stride, a0t0, a0t1, g);
            let c1 = continuation(vp, b1, stride, a1t0, a1t1, g);
            // the scalar kernel's `c < best` (`c > best` in avoid mode): false on NaN
            let take = if MIN {
                _mm256_cmp_pd::<_CMP_LT_OQ>(c1, c0)
            } else {
                _mm256_cmp_pd::<_CMP_GT_OQ>(c1, c0)
            };
            let best = _mm256_blendv_pd(c0, c1, take);
            let val = _mm256_add_pd(_mm256_loadu_pd(cost.as_ptr().add(j)), best);
            _mm256_storeu_pd(o.as_mut_ptr().add(j), val);
            let diff = _mm256_andnot_pd(
                sign,
                _mm256_sub_pd(val, _mm256_loadu_pd(old.as_ptr().add(j))),
            );
            // f64::max ignores a NaN operand; max_pd returns its second operand then
            acc = _mm256_max_pd(diff, acc);
            let bits = _mm256_movemask_pd(take);
            for l in 0..4 {
                *p.get_unchecked_mut(j + l) = ((bits >> l) & 1) as u16;
            }
        }
        let mut lanes = [0.0f64; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), acc);
        lanes.iter().fold(0.0, |m, &x| f64::max(m, x))
    }
}
