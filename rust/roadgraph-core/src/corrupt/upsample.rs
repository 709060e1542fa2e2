//! The output side: the pixel types ([`Pixel`]: binary `u8`, soft `f32`) and the bilinear
//! 2x upsampling of the quantised half-resolution field into them (portable and AVX2).

/// Fixed-point scale of the half-resolution field before upsampling (1.0 = `ONE`); the
/// upsampled value carries 16x that (two 3:1 blends), so 0.5 is `8 * ONE`.
pub(super) const ONE: i32 = 512;
pub(super) const STREAM: bool = true;
/// The upsampled threshold (`P >= 0.5`) and scale.
pub(super) const HALF_UP: i16 = (8 * ONE) as i16;
pub(super) const ONE_UP: i16 = (16 * ONE) as i16;

/// An output pixel type: `u8` (binary, `P >= 0.5`) or `f32` (soft, `P` clamped to [0, 1]).
pub trait Pixel: Copy + Send + Sync {
    /// From an upsampled fixed-point value (1.0 = 8192).
    fn from_fixed(v: i16) -> Self;
    fn from_mask(m: u8) -> Self;
    /// 16 output pairs of [`upsample`] from the padded rows `a`, `b` (18 values each
    /// from the pointers) into 32 pixels at `out`, with AVX2 (the same values as the
    /// portable loop: exact integer arithmetic).
    ///
    /// # Safety
    /// AVX2 available; 18 readable values at `a` and `b`, 32 writable pixels at `out`
    /// (16-byte aligned when `nt`: non-temporal stores, to be fenced by the caller).
    #[cfg(target_arch = "x86_64")]
    unsafe fn up_block_avx2(a: *const i16, b: *const i16, out: *mut Self, nt: bool);
    /// 32 zero pixels at `out`, stored like [`Pixel::up_block_avx2`] stores.
    ///
    /// # Safety
    /// As [`Pixel::up_block_avx2`].
    #[cfg(target_arch = "x86_64")]
    unsafe fn zero_block_avx2(out: *mut Self, nt: bool);
    /// The first `blocks` blocks of 16 output pairs of a row (as [`Pixel::up_block_avx2`]
    /// from `a + k`, `b + k` into `out + 2 k` for `k = 16 m`, or zero where `zero(k)`), with
    /// 32-byte non-temporal stores at 32-byte boundaries where the row is 16 bytes past one
    /// (the pixels shifted across the blocks); returns false, writing nothing, where this
    /// does not apply.
    ///
    /// # Safety
    /// AVX2 available; as [`Pixel::up_block_avx2`] for every block; the caller fences.
    #[cfg(target_arch = "x86_64")]
    unsafe fn up_row_shifted_avx2(
        a: *const i16,
        b: *const i16,
        out: *mut Self,
        blocks: usize,
        zero: impl Fn(usize) -> bool,
    ) -> bool {
        let _ = (a, b, out, blocks, zero);
        false
    }
}

/// `bytes` (a multiple of 16) zero bytes at `out`, non-temporal when `nt` (16-byte aligned).
///
/// # Safety
/// AVX2 available; `bytes` writable bytes at `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
unsafe fn zero_bytes_avx2(out: *mut u8, bytes: usize, nt: bool) {
    use std::arch::x86_64::*;
    let z = _mm_setzero_si128();
    for k in 0..bytes / 16 {
        let p = (out as *mut __m128i).add(k);
        if nt {
            _mm_stream_si128(p, z);
        } else {
            _mm_storeu_si128(p, z);
        }
    }
}

/// The upsampled 16 even (`x = 2 j`) and odd (`x = 2 j + 1`) values of a block, see
/// [`Pixel::up_block_avx2`].
///
/// # Safety
/// AVX2 available; 18 readable values at `a` and `b`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn up_pairs_avx2(a: *const i16, b: *const i16) -> (std::arch::x86_64::__m256i, std::arch::x86_64::__m256i) {
    use std::arch::x86_64::*;
    let ld = |p: *const i16| _mm256_loadu_si256(p as *const __m256i);
    let three = |x: __m256i| _mm256_add_epi16(_mm256_add_epi16(x, x), x);
    let vl = _mm256_add_epi16(three(ld(a)), ld(b));
    let vc = _mm256_add_epi16(three(ld(a.add(1))), ld(b.add(1)));
    let vr = _mm256_add_epi16(three(ld(a.add(2))), ld(b.add(2)));
    let vc3 = three(vc);
    (_mm256_add_epi16(vc3, vl), _mm256_add_epi16(vc3, vr))
}

impl Pixel for u8 {
    #[inline(always)]
    fn from_fixed(v: i16) -> u8 {
        (v >= HALF_UP) as u8
    }
    #[inline(always)]
    fn from_mask(m: u8) -> u8 {
        (m != 0) as u8
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
    unsafe fn zero_block_avx2(out: *mut u8, nt: bool) {
        zero_bytes_avx2(out, 32, nt);
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
    unsafe fn up_block_avx2(a: *const i16, b: *const i16, out: *mut u8, nt: bool) {
        use std::arch::x86_64::*;
        let (e, o) = up_pairs_avx2(a, b);
        let t = _mm256_set1_epi16(HALF_UP - 1);
        let (me, mo) = (_mm256_cmpgt_epi16(e, t), _mm256_cmpgt_epi16(o, t));
        // interleave within 128-bit lanes, then the lane-wise pack puts pairs 0..16 in order
        let bytes = _mm256_packs_epi16(_mm256_unpacklo_epi16(me, mo), _mm256_unpackhi_epi16(me, mo));
        let v = _mm256_and_si256(bytes, _mm256_set1_epi8(1));
        if nt {
            _mm_stream_si128(out as *mut __m128i, _mm256_castsi256_si128(v));
            _mm_stream_si128((out as *mut __m128i).add(1), _mm256_extracti128_si256::<1>(v));
        } else {
            _mm256_storeu_si256(out as *mut __m256i, v);
        }
    }
}

impl Pixel for f32 {
    #[inline(always)]
    fn from_fixed(v: i16) -> f32 {
        v.clamp(0, ONE_UP) as f32 * (1.0 / ONE_UP as f32)
    }
    #[inline(always)]
    fn from_mask(m: u8) -> f32 {
        (m != 0) as u8 as f32
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
    unsafe fn zero_block_avx2(out: *mut f32, nt: bool) {
        zero_bytes_avx2(out as *mut u8, 128, nt);
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
    unsafe fn up_block_avx2(a: *const i16, b: *const i16, out: *mut f32, nt: bool) {
        use std::arch::x86_64::*;
        let v = soft_block_avx2(a, b);
        for (k, v) in v.into_iter().enumerate() {
            // lane 0 holds pairs 2k, 2k + 1, lane 1 pairs 8 + 2k, 9 + 2k
            let (p0, p1) = (out.add(4 * k), out.add(16 + 4 * k));
            if nt {
                _mm_stream_ps(p0, _mm256_castps256_ps128(v));
                _mm_stream_ps(p1, _mm256_extractf128_ps::<1>(v));
            } else {
                _mm_storeu_ps(p0, _mm256_castps256_ps128(v));
                _mm_storeu_ps(p1, _mm256_extractf128_ps::<1>(v));
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline] // called per row from the per-image work in pipeline.rs (another codegen unit)
    unsafe fn up_row_shifted_avx2(
        a: *const i16,
        b: *const i16,
        out: *mut f32,
        blocks: usize,
        zero: impl Fn(usize) -> bool,
    ) -> bool {
        use std::arch::x86_64::*;
        if blocks == 0 || (out as usize) % 32 != 16 {
            return false;
        }
        // v0 = pixels 0..4 | 16..20, v1 = 4..8 | 20..24, v2 = 8..12 | 24..28, v3 = 12..16 | 28..32
        // of a block; the 32-byte boundaries are at pixels 4, 12, 20, 28 of it
        let mut carry = _mm256_setzero_ps();
        for m in 0..blocks {
            let k = 16 * m;
            let [v0, v1, v2, v3] = if zero(k) { [_mm256_setzero_ps(); 4] } else { soft_block_avx2(a.add(k), b.add(k)) };
            let o = out.add(2 * k);
            if m == 0 {
                _mm_stream_ps(o, _mm256_castps256_ps128(v0));
            } else {
                // pixels 28..32 of the previous block, 0..4 of this one
                _mm256_stream_ps(o.sub(4), _mm256_permute2f128_ps::<0x21>(carry, v0));
            }
            _mm256_stream_ps(o.add(4), _mm256_permute2f128_ps::<0x20>(v1, v2));
            _mm256_stream_ps(o.add(12), _mm256_permute2f128_ps::<0x30>(v3, v0));
            _mm256_stream_ps(o.add(20), _mm256_permute2f128_ps::<0x31>(v1, v2));
            carry = v3;
        }
        _mm_stream_ps(out.add(32 * blocks - 4), _mm256_extractf128_ps::<1>(carry));
        true
    }
}

/// The 32 soft pixels of a block of 16 output pairs (see [`Pixel::up_block_avx2`]) as four
/// vectors: pixels `4 k .. 4 k + 4` in lane 0 and `16 + 4 k .. 20 + 4 k` in lane 1 of the k-th.
///
/// # Safety
/// AVX2 available; 18 readable values at `a` and `b`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn soft_block_avx2(a: *const i16, b: *const i16) -> [std::arch::x86_64::__m256; 4] {
    use std::arch::x86_64::*;
    let (e, o) = up_pairs_avx2(a, b);
    let clamp = |x: __m256i| _mm256_min_epi16(_mm256_max_epi16(x, _mm256_setzero_si256()), _mm256_set1_epi16(ONE_UP));
    let (e, o) = (clamp(e), clamp(o));
    let (lo, hi) = (_mm256_unpacklo_epi16(e, o), _mm256_unpackhi_epi16(e, o));
    // v in [0, 8192] as the low half of the f32 bits of 1024.0 (0x4480_0000, whose ulp is
    // 2^-13) is 1024 + v / 8192; minus 1024 (exact) it is v / 8192, the value of the
    // portable `v as f32 * (1 / 8192)`
    let c = _mm256_set1_epi16(0x4480);
    let base = _mm256_set1_ps(1024.0);
    let f = |x: __m256i| _mm256_sub_ps(_mm256_castsi256_ps(x), base);
    // lo lane 0 = pairs 0..4, hi lane 0 = pairs 4..8, lo lane 1 = 8..12, hi lane 1 = 12..16;
    // each unpack with c takes two pairs per lane
    [
        f(_mm256_unpacklo_epi16(lo, c)),
        f(_mm256_unpackhi_epi16(lo, c)),
        f(_mm256_unpacklo_epi16(hi, c)),
        f(_mm256_unpackhi_epi16(hi, c)),
    ]
}

/// Prefetch the cache lines of `bytes` into L2.
#[inline(always)]
fn prefetch(bytes: &[u8]) {
    #[cfg(target_arch = "x86_64")]
    for k in (0..bytes.len()).step_by(64) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T1};
        // SAFETY: a prefetch never faults; the address is inside `bytes`.
        unsafe { _mm_prefetch::<_MM_HINT_T1>(bytes.as_ptr().add(k) as *const i8) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = bytes;
}

/// Bilinear 2x upsampling (`align_corners=False`, edges replicated) of the half-resolution
/// field into the `(h, w)` output, in fixed point: the field is clamped to `[0, 2]` and
/// rounded to 1/512 (i16), then output column `2 j` is `3 v[j] + v[j - 1]`, `2 j + 1` is
/// `3 v[j] + v[j + 1]` (the same along rows), exact in i16. The binary output is
/// `value >= 0.5`, the soft output the value clamped to [0, 1] (a multiple of 1/8192), so
/// thresholding the soft output at 0.5 gives the binary output exactly.
///
/// `next` (empty, or whole images' inputs: those a few images ahead) is prefetched a part per
/// output row, so that their downsampling finds them in the cache.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn upsample<T: Pixel>(
    q: &[i16],
    vspan: &[(usize, usize)],
    wl: usize,
    hl: usize,
    w: usize,
    h: usize,
    dst: &mut [T],
    next: &[u8],
    avx2: bool,
) {
    let ws = wl + 2;
    let pairs = w / 2;
    let _ = avx2;
    // bytes of `next` to prefetch per output row
    let per = next.len() / h;
    for y in 0..h {
        if let Some(row) = next.get(y * per..(y + 1) * per) {
            prefetch(row);
        }
        let i = y / 2;
        let ni = if y % 2 == 0 { i.saturating_sub(1) } else { (i + 1).min(hl - 1) };
        // rows padded with their edge values: a[j + 1] is cell j
        let (a, b) = (&q[i * ws..][..ws], &q[ni * ws..][..ws]);
        let out = &mut dst[y * w..][..w];
        // cells [c0, c1) of the two rows can be nonzero; a block of 16 pairs from k reads
        // cells k - 1 ..= k + 16, so it is 0 when that range misses them
        let ((a0, a1), (b0, b1)) = (vspan[i], vspan[ni]);
        let (c0, c1) = match (a0 < a1, b0 < b1) {
            (true, true) => (a0.min(b0), a1.max(b1)),
            (true, false) => (a0, a1),
            (false, true) => (b0, b1),
            (false, false) => (0, 0),
        };
        let zero = |k: usize| c0 >= c1 || k + 17 <= c0 || k > c1;
        // v[j] = 3 a[j] + b[j] (vertical), then x = 2 j: 3 v[j] + v[j - 1], x = 2 j + 1:
        // 3 v[j] + v[j + 1], computed straight from the rows and written in pairs.
        let mut k = 0;
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            let nt = STREAM && (out.as_ptr() as usize).is_multiple_of(16);
            // SAFETY: AVX2 is available; block m reads a, b [16 m, 16 m + 18) and writes out
            // [32 m, 32 m + 32), in bounds for 16 m + 16 <= pairs (as below)
            if nt && unsafe { T::up_row_shifted_avx2(a.as_ptr(), b.as_ptr(), out.as_mut_ptr(), pairs / 16, zero) } {
                k = pairs / 16 * 16;
            }
            while k + 16 <= pairs {
                if zero(k) {
                    // SAFETY: as below (the same store kind as the computed blocks: mixing
                    // plain and non-temporal stores in one cache line is very slow)
                    unsafe { T::zero_block_avx2(out[2 * k..2 * k + 32].as_mut_ptr(), nt) };
                    k += 16;
                    continue;
                }
                // SAFETY: AVX2 is available (the caller checked); a[k..k + 18], b[k..k + 18]
                // and out[2k..2k + 32] are in bounds (k + 16 <= pairs <= wl, a and b hold
                // wl + 2, out holds w >= 2 pairs).
                unsafe {
                    T::up_block_avx2(a[k..k + 18].as_ptr(), b[k..k + 18].as_ptr(), out[2 * k..2 * k + 32].as_mut_ptr(), nt)
                };
                k += 16;
            }
        }
        while k + 16 <= pairs {
            if zero(k) {
                out[2 * k..2 * k + 32].fill(T::from_fixed(0));
                k += 16;
                continue;
            }
            // blocks of 16 pairs through fixed-size arrays, so that it vectorises fully
            let (Ok(aw), Ok(bw), Ok(o)) = (
                <&[i16; 18]>::try_from(&a[k..k + 18]),
                <&[i16; 18]>::try_from(&b[k..k + 18]),
                <&mut [T; 32]>::try_from(&mut out[2 * k..2 * k + 32]),
            ) else {
                break;
            };
            let v: [i16; 18] = std::array::from_fn(|l| 3 * aw[l] + bw[l]);
            for l in 0..16 {
                o[2 * l] = T::from_fixed(3 * v[l + 1] + v[l]);
                o[2 * l + 1] = T::from_fixed(3 * v[l + 1] + v[l + 2]);
            }
            k += 16;
        }
        for k in k..pairs {
            let (vl, vc, vr) = (3 * a[k] + b[k], 3 * a[k + 1] + b[k + 1], 3 * a[k + 2] + b[k + 2]);
            out[2 * k] = T::from_fixed(3 * vc + vl);
            out[2 * k + 1] = T::from_fixed(3 * vc + vr);
        }
        if w % 2 == 1 {
            let v = |j: usize| 3 * a[j] + b[j];
            out[w - 1] = T::from_fixed(3 * v(wl) + v(wl - 1));
        }
    }
}
