//! The sweep of a 2-D, two-action travel-cost operator over its foot cache, four nodes at a
//! time in AVX2 (untrusted, f64). Every lane performs the operations of
//! [`super::grid::Lattice::interp_at`]'s bilinear case and of the scalar sweep kernel in the
//! same order, with separate multiplies and adds (no fused multiply-add), so the values and
//! the policy are the same bits; the largest change is the same number (a max does not round).

use super::operator::Chunk;

/// The largest base of a foot cache (0 when it is empty), for [`sweep`]'s bound.
pub(super) fn max_base(base: &[u32]) -> usize {
    base.iter().copied().max().unwrap_or(0) as usize
}

/// Nodes `0..4k` of a chunk (`k` as large as the chunk allows; the caller sweeps the rest):
/// `o[j] = cost[j] + opt_a gamma I[v](foot(j, a))`, `p[j]` the first optimal action (`MIN`:
/// reach, the minimum); the feet per node `[base(a0), base(a1)]`, their local coordinates in
/// the cache's blocked layout (per four nodes: t0 of a0, t1 of a0, t0 of a1, t1 of a1).
/// Returns (nodes swept, max |o[j] - old[j]| over them), or `None` (nothing swept) when the
/// CPU has no AVX2, `D` is not 2, or `max_base` (at least every base of `c`, from
/// [`max_base`]) does not keep the corners `b + stride + 1` inside `v`.
///
/// # Safety
/// `max_base` must be at least every base in `c.base` (the bound the corner reads are checked
/// against is this number, not the bases themselves).
pub(super) unsafe fn sweep<const MIN: bool, const D: usize>(
    v: &[f64],
    stride: usize,
    gamma: f64,
    max_base: usize,
    c: &mut Chunk<'_, D>,
) -> Option<(usize, f64)> {
    let inside = max_base.checked_add(stride).and_then(|x| x.checked_add(1)) < Some(v.len());
    #[cfg(target_arch = "x86_64")]
    {
        if D == 2 && inside && is_x86_feature_detected!("avx2") {
            let n = c.o.len().min(c.p.len()).min(c.cost.len()).min(c.old.len());
            let n = n.min(c.base.len() / 2).min(c.t.len() / 2) / 4 * 4;
            // D == 2, blocked: 16 local coordinates per group of four nodes
            // SAFETY: AVX2 is present; the slices hold `n` nodes (checked above) and every
            // corner the loads read is at most max_base + stride + 1 < v.len() (`inside`,
            // and the caller's contract that max_base bounds every base).
            let change = unsafe { avx2::sweep::<MIN, D>(v, stride, gamma, c, n) };
            return Some((n, change));
        }
    }
    let _ = (v, stride, gamma, c, inside);
    None
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Chunk;
    use std::arch::x86_64::*;

    /// The four u16 policy entries of a 4-bit mask (bit l: node l took action 1), as one
    /// little-endian u64.
    const POLICY: [u64; 16] = {
        let mut t = [0u64; 16];
        let mut m = 0;
        while m < 16 {
            let mut l = 0;
            while l < 4 {
                t[m] |= ((m as u64 >> l) & 1) << (16 * l);
                l += 1;
            }
            m += 1;
        }
        t
    };

    /// See [`super::sweep`]; `D` is 2 and `n` a multiple of 4 that every slice holds.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn sweep<const MIN: bool, const D: usize>(
        v: &[f64],
        stride: usize,
        gamma: f64,
        c: &mut Chunk<'_, D>,
        n: usize,
    ) -> f64 {
        let (o, p, cost, old) = (&mut *c.o, &mut *c.p, c.cost, c.old);
        let tflat = c.t.as_flattened();
        let vp = v.as_ptr();
        // the corners b + stride, b + stride + 1 lie inside v (the caller's bound)
        let wp = vp.add(stride);
        let g = _mm256_set1_pd(gamma);
        let one = _mm256_set1_pd(1.0);
        let sign = _mm256_set1_pd(-0.0);
        // gamma * I[v] of one action for four nodes: `b` the cells' lowest corners, `t0`,
        // `t1` their local coordinates; `(1 - t1) r00 + t1 r01`, the same for the upper row,
        // then `(1 - t0) lo + t0 hi`, as `interp_at`. The corner pairs (`b`, `b + 1`) are
        // 16-byte loads from the lower row `vp` and the upper row `wp`, interleaved into the
        // four corner vectors (gathers are slower on this machine). A closure, so that it is
        // inlined with this function's target features.
        let continuation = |b: [usize; 4], t0: __m256d, t1: __m256d| {
            // [r(b0), r(b0 + 1), r(b2), r(b2 + 1)] and the same for nodes 1 and 3
            let pairs = |r: *const f64| {
                let p02 = _mm256_loadu2_m128d(r.add(b[2]), r.add(b[0]));
                let p13 = _mm256_loadu2_m128d(r.add(b[3]), r.add(b[1]));
                (_mm256_unpacklo_pd(p02, p13), _mm256_unpackhi_pd(p02, p13))
            };
            let (r00, r01) = pairs(vp);
            let (r10, r11) = pairs(wp);
            let s1 = _mm256_sub_pd(one, t1);
            let lo = _mm256_add_pd(_mm256_mul_pd(s1, r00), _mm256_mul_pd(t1, r01));
            let hi = _mm256_add_pd(_mm256_mul_pd(s1, r10), _mm256_mul_pd(t1, r11));
            let s0 = _mm256_sub_pd(one, t0);
            let res = _mm256_add_pd(_mm256_mul_pd(s0, lo), _mm256_mul_pd(t0, hi));
            _mm256_mul_pd(g, res)
        };
        let mut acc = _mm256_setzero_pd();
        for j in (0..n).step_by(4) {
            // bases of nodes j..j+4 ([a0, a1] per node)
            let fb = c.base.get_unchecked(2 * j..2 * j + 8);
            let b0 = [0, 2, 4, 6].map(|k| *fb.get_unchecked(k) as usize);
            let b1 = [1, 3, 5, 7].map(|k| *fb.get_unchecked(k) as usize);
            // the blocked feet of nodes j..j+4: t0 of a0, t1 of a0, t0 of a1, t1 of a1
            let tp = tflat.as_ptr().add(4 * j);
            let (a0t0, a0t1) = (_mm256_loadu_pd(tp), _mm256_loadu_pd(tp.add(4)));
            let (a1t0, a1t1) = (_mm256_loadu_pd(tp.add(8)), _mm256_loadu_pd(tp.add(12)));
            let c0 = continuation(b0, a0t0, a0t1);
            let c1 = continuation(b1, a1t0, a1t1);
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
            // movemask is 0..16
            let bits = _mm256_movemask_pd(take) as usize & 15;
            p.as_mut_ptr()
                .add(j)
                .cast::<u64>()
                .write_unaligned(POLICY[bits]);
        }
        let mut lanes = [0.0f64; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), acc);
        lanes.iter().fold(0.0, |m, &x| f64::max(m, x))
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// Four nodes in the cell with corners 0, 1, 2, 3 (stride 2), each lane and action with
    /// its own local coordinates in the blocked layout: each output is the scalar formula of
    /// its own lane, and the policy the lane's better action.
    #[test]
    fn each_lane_reads_its_own_blocked_coordinates() {
        if !is_x86_feature_detected!("avx2") {
            return;
        }
        let v = [1.0, 2.0, 3.0, 5.0];
        // (t0, t1) of lane l under action a
        let tt = |l: usize, a: usize| {
            let l = l as f64;
            if a == 0 {
                (0.1 * l, 0.2 + 0.1 * l)
            } else {
                (0.9 - 0.2 * l, 0.05 * l)
            }
        };
        let mut flat = [0.0; 16];
        for l in 0..4 {
            for a in 0..2 {
                let (t0, t1) = tt(l, a);
                (flat[8 * a + l], flat[8 * a + 4 + l]) = (t0, t1);
            }
        }
        let t: Vec<[f64; 2]> = flat.chunks(2).map(|c| [c[0], c[1]]).collect();
        let (mut o, mut p) = ([9.0; 4], [9u16; 4]);
        let cost = [0.5, 0.25, 0.0, -0.25];
        let mut c = Chunk {
            o: &mut o,
            p: &mut p,
            cost: &cost,
            old: &[0.0; 4],
            base: &[0; 8],
            t: &t,
        };
        // SAFETY: every base is 0
        let swept = unsafe { sweep::<true, 2>(&v, 2, 0.5, 0, &mut c) };
        assert_eq!(swept.map(|x| x.0), Some(4));
        for l in 0..4 {
            let cont = |a| {
                let (t0, t1) = tt(l, a);
                let lo = (1.0 - t1) * v[0] + t1 * v[1];
                let hi = (1.0 - t1) * v[2] + t1 * v[3];
                0.5 * ((1.0 - t0) * lo + t0 * hi)
            };
            let (c0, c1) = (cont(0), cont(1));
            let best = if c1 < c0 { (c1, 1) } else { (c0, 0) };
            assert_eq!(
                (o[l].to_bits(), p[l]),
                ((cost[l] + best.0).to_bits(), best.1)
            );
        }
        assert!(
            p.contains(&0) && p.contains(&1),
            "both actions win somewhere"
        );
    }

    /// Four nodes whose feet all sit in the cell with corners 0, 1, 2, 3 (stride 2): swept
    /// when `v` holds corner 3, refused (nothing written) when it does not or the bound lies.
    #[test]
    fn the_bound_is_checked_on_every_call() {
        let (base, t) = ([0u32; 8], [[0.5f64; 2]; 8]);
        let run = |v: &[f64], max_base: usize| {
            let (mut o, mut p) = ([9.0; 4], [9u16; 4]);
            let mut c = Chunk {
                o: &mut o,
                p: &mut p,
                cost: &[0.0; 4],
                old: &[0.0; 4],
                base: &base,
                t: &t,
            };
            // SAFETY: every base is 0 <= max_base
            (unsafe { sweep::<true, 2>(v, 2, 1.0, max_base, &mut c) }, o)
        };
        let (swept, o) = run(&[1.0, 2.0, 3.0, 4.0], 0);
        if is_x86_feature_detected!("avx2") {
            assert_eq!(swept, Some((4, 2.5)));
            assert_eq!(o, [2.5; 4]);
        }
        for (v, max_base) in [(&[1.0, 2.0, 3.0][..], 0), (&[1.0, 2.0, 3.0, 4.0][..], 1)] {
            assert_eq!(run(v, max_base), (None, [9.0; 4]));
        }
    }
}
