//! Prediction-like corruption of road masks: turn a clean layout into what a segmentation
//! network predicts for it (a soft, ragged, gappy road probability map), seeded and batched.
//!
//! # The model
//! Every image is corrupted at half resolution (the *coarse prediction*: the mask seen at
//! `ceil(h/2) x ceil(w/2)` cells, each the road fraction of its 2 x 2 block), composed into a
//! probability field `P` there, and upsampled bilinearly (`align_corners=False`, in fixed
//! point: `P` rounded to 1/512, the output a multiple of 1/8192). The binary output is
//! `P >= 0.5`; the soft output is `P` clamped to `[0, 1]` (so thresholding the soft output at
//! 0.5 gives the binary output exactly). In order:
//!
//! 1. **bulges** ([`CorruptParams::bulges`], [`CorruptParams::bulge_size`]): irregular blobs
//!    (an ellipse and two lobes) centred on a road edge (so they touch the road), and
//!    **specks** ([`CorruptParams::specks`], [`CorruptParams::speck_size`]): such blobs as
//!    false positives at least a road width away from every road;
//! 2. **gaps** ([`CorruptParams::gaps`], [`CorruptParams::gap_length`]): discs centred on a
//!    road's centre line that cut it across, `gap_length` road widths long at its edges;
//! 3. **blur** ([`CorruptParams::blur`]): a Gaussian-like smoothing of the coarse prediction
//!    (repeated `[1, 2, 1]` passes at half resolution), which rounds corners and lowers the
//!    probability of thin roads;
//! 4. **boundary noise** ([`CorruptParams::noise`], [`CorruptParams::noise_scale`]): a smooth
//!    random field `N` (two octaves of bilinearly interpolated random grids, values in
//!    `[-noise, noise]`) added to the soft mask `s` as `N * 4 s (1 - s)`: it acts on the
//!    blurred boundary band only, so road edges become ragged and widths wander, but it never
//!    creates road on the background nor deletes a road's centre;
//! 5. **missing parts** ([`CorruptParams::missing`]): a coarse random field (32 px cells)
//!    subtracted from the probability, so thin roads (whose blurred probability peaks lower)
//!    and far roads partly vanish;
//! 6. **distance from the ego** ([`CorruptParams::distance`], only when `ego` is true): the
//!    noise and missing fields and the densities of gaps, bulges and specks are scaled by
//!    `1 + distance * (2 d - 1)`, `d` the distance from the bottom-centre pixel divided by
//!    `h - 1` (clamped to 1), so degradation grows towards the top of an ego layout; without
//!    `ego` the factor is 1 everywhere (map tiles).
//!
//! Sizes are in units of the image's road width, estimated from the mask itself as
//! `8 A / (pi T)` (`A` road cells, `T` road/background transitions, at half resolution).
//! Densities are per 100 px of road centre line (gaps, bulges; road length = `A / width`) or per
//! 128 x 128 px of image (specks), so they mean the same on ego layouts and large map tiles.
//!
//! Parameters whose strengths (`blur`, `noise`, `gaps`, `bulges`, `specks`, `missing`) are all
//! zero leave the mask unchanged (a 0/1 copy).
//!
//! # Determinism
//! Image `j` of a batch with `seed` and `offset` is corrupted with the generator
//! [`Rng::for_sample`]`(seed ^ SALT, offset + j)`: it depends only on the parameters, the seed,
//! `offset + j` and the image, never on the thread count or on how the batch is split.

use rayon::prelude::*;

use crate::raster::check_size;
use crate::synth::Rng;
use crate::{Error, Result};

/// Mixed into the seed so that a corruption never replays the synthetic generator's stream
/// of the same `(seed, index)`.
const SALT: u64 = 0x5eed_c0de_d15e_a5e5;

/// Cell size (px, full resolution) of the coarse random field behind [`CorruptParams::missing`].
const MISSING_CELL: f32 = 32.0;

/// The corruption's parameters. Every field has a documented range ([`RANGES`]);
/// [`CorruptParams::validate`] checks them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorruptParams {
    /// Smoothing of the coarse prediction: standard deviation in px, `[0, 4]` (on top of the
    /// ~0.8 px of the half-resolution round trip).
    pub blur: f32,
    /// Amplitude of the boundary noise field, `[0, 2]` (values in `[-noise, noise]` times the
    /// distance factor, added to the soft mask `s` as `N * 4 s (1 - s)` before thresholding:
    /// at 1 an edge moves anywhere between `s = 0.11` and `s = 0.89` of the blurred band).
    pub noise: f32,
    /// Correlation length of the boundary noise, px: cell size of its fine octave (the coarse
    /// octave has 4x that), `[2, 32]`.
    pub noise_scale: f32,
    /// Growth of the degradation with distance from the ego, `[0, 1]`: the factor goes from
    /// `1 - distance` at the ego to `1 + distance` at the far edge (ignored without `ego`).
    pub distance: f32,
    /// Expected gaps per 100 px of road centre line, `[0, 10]`.
    pub gaps: f32,
    /// Gap length along the road edge, in road widths, `[0.25, 4]` (+- 20 % per gap).
    pub gap_length: f32,
    /// Expected bulges per 100 px of road centre line, `[0, 10]`.
    pub bulges: f32,
    /// Mean bulge radius, in road widths, `[0.25, 4]` (uniform in 0.5x .. 1.5x per bulge).
    pub bulge_size: f32,
    /// Expected false-positive specks per 128 x 128 px of image, `[0, 32]`.
    pub specks: f32,
    /// Mean speck radius, in road widths, `[0.25, 4]` (uniform in 0.5x .. 1.5x per speck).
    pub speck_size: f32,
    /// Depth of the coarse field subtracted from the probability (thin and far roads partly
    /// missing), `[0, 1]`.
    pub missing: f32,
}

/// `(name, min, max)` of every field of [`CorruptParams`], in declaration order.
pub const RANGES: [(&str, f32, f32); 11] = [
    ("blur", 0.0, 4.0),
    ("noise", 0.0, 2.0),
    ("noise_scale", 2.0, 32.0),
    ("distance", 0.0, 1.0),
    ("gaps", 0.0, 10.0),
    ("gap_length", 0.25, 4.0),
    ("bulges", 0.0, 10.0),
    ("bulge_size", 0.25, 4.0),
    ("specks", 0.0, 32.0),
    ("speck_size", 0.25, 4.0),
    ("missing", 0.0, 1.0),
];

impl CorruptParams {
    /// No corruption (every strength zero; sizes at their mid values).
    pub const NONE: CorruptParams = CorruptParams {
        blur: 0.0,
        noise: 0.0,
        noise_scale: 8.0,
        distance: 0.0,
        gaps: 0.0,
        gap_length: 1.0,
        bulges: 0.0,
        bulge_size: 1.0,
        specks: 0.0,
        speck_size: 1.0,
        missing: 0.0,
    };

    /// The fields in [`RANGES`] order.
    pub fn values(&self) -> [f32; 11] {
        [
            self.blur,
            self.noise,
            self.noise_scale,
            self.distance,
            self.gaps,
            self.gap_length,
            self.bulges,
            self.bulge_size,
            self.specks,
            self.speck_size,
            self.missing,
        ]
    }

    /// Build from values in [`RANGES`] order (not validated).
    pub fn from_values(v: [f32; 11]) -> Self {
        CorruptParams {
            blur: v[0],
            noise: v[1],
            noise_scale: v[2],
            distance: v[3],
            gaps: v[4],
            gap_length: v[5],
            bulges: v[6],
            bulge_size: v[7],
            specks: v[8],
            speck_size: v[9],
            missing: v[10],
        }
    }

    /// Every field finite and within its range; the error names the field.
    pub fn validate(&self) -> Result<()> {
        for (&(name, lo, hi), v) in RANGES.iter().zip(self.values()) {
            if !v.is_finite() {
                return Err(Error::arg(name, format!("must be finite, got {v}")));
            }
            if v < lo || v > hi {
                return Err(Error::arg(name, format!("must lie in [{lo}, {hi}], got {v}")));
            }
        }
        Ok(())
    }

    /// True when every strength is zero: the corruption is the identity.
    pub fn is_identity(&self) -> bool {
        self.blur == 0.0
            && self.noise == 0.0
            && self.gaps == 0.0
            && self.bulges == 0.0
            && self.specks == 0.0
            && self.missing == 0.0
    }
}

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
}

/// `bytes` (a multiple of 16) zero bytes at `out`, non-temporal when `nt` (16-byte aligned).
///
/// # Safety
/// AVX2 available; `bytes` writable bytes at `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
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
    unsafe fn zero_block_avx2(out: *mut u8, nt: bool) {
        zero_bytes_avx2(out, 32, nt);
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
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
    unsafe fn zero_block_avx2(out: *mut f32, nt: bool) {
        zero_bytes_avx2(out as *mut u8, 128, nt);
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn up_block_avx2(a: *const i16, b: *const i16, out: *mut f32, nt: bool) {
        use std::arch::x86_64::*;
        let (e, o) = up_pairs_avx2(a, b);
        let clamp = |x: __m256i| _mm256_min_epi16(_mm256_max_epi16(x, _mm256_setzero_si256()), _mm256_set1_epi16(ONE_UP));
        let (e, o) = (clamp(e), clamp(o));
        let (lo, hi) = (_mm256_unpacklo_epi16(e, o), _mm256_unpackhi_epi16(e, o));
        let scale = _mm256_set1_ps(1.0 / ONE_UP as f32);
        let cv = |x: __m128i| _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(x)), scale);
        // lo lane 0 = pairs 0..4, hi lane 0 = pairs 4..8, lo lane 1 = 8..12, hi lane 1 = 12..16
        let v = [cv(_mm256_castsi256_si128(lo)), cv(_mm256_castsi256_si128(hi)), cv(_mm256_extracti128_si256::<1>(lo)), cv(_mm256_extracti128_si256::<1>(hi))];
        for (k, v) in v.into_iter().enumerate() {
            if nt {
                _mm_stream_ps(out.add(8 * k), _mm256_castps256_ps128(v));
                _mm_stream_ps(out.add(8 * k + 4), _mm256_extractf128_ps::<1>(v));
            } else {
                _mm256_storeu_ps(out.add(8 * k), v);
            }
        }
    }
}

/// Corrupt a batch `(n, h, w)` (road = nonzero) into binary 0/1 `out` (same length).
#[allow(clippy::too_many_arguments)]
pub fn corrupt_batch_into(
    src: &[u8],
    n: usize,
    w: usize,
    h: usize,
    p: &CorruptParams,
    seed: u64,
    offset: u64,
    ego: bool,
    out: &mut [u8],
) -> Result<()> {
    run(src, n, w, h, p, seed, offset, ego, out)
}

/// Corrupt a batch `(n, h, w)` into soft probabilities `out` (same length, values in [0, 1]).
#[allow(clippy::too_many_arguments)]
pub fn corrupt_batch_soft_into(
    src: &[u8],
    n: usize,
    w: usize,
    h: usize,
    p: &CorruptParams,
    seed: u64,
    offset: u64,
    ego: bool,
    out: &mut [f32],
) -> Result<()> {
    run(src, n, w, h, p, seed, offset, ego, out)
}

/// Corrupt one `(h, w)` mask as image `index` of `seed`: a new 0/1 buffer.
pub fn corrupt(src: &[u8], w: usize, h: usize, p: &CorruptParams, seed: u64, index: u64, ego: bool) -> Result<Vec<u8>> {
    let px = check_size("masks", w, h)?;
    let mut out = crate::raster::try_zeroed("masks", px)?;
    corrupt_batch_into(src, 1, w, h, p, seed, index, ego, &mut out)?;
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn run<T: Pixel>(
    src: &[u8],
    n: usize,
    w: usize,
    h: usize,
    p: &CorruptParams,
    seed: u64,
    offset: u64,
    ego: bool,
    out: &mut [T],
) -> Result<()> {
    p.validate()?;
    let px = check_size("masks", w, h)?;
    if n.checked_mul(px) != Some(src.len()) {
        return Err(Error::arg("masks", format!("buffer of {} pixels does not hold {n} x {h} x {w}", src.len())));
    }
    if out.len() != src.len() {
        return Err(Error::arg("out", format!("buffer of {} pixels, expected {}", out.len(), src.len())));
    }
    if n == 0 {
        return Ok(());
    }
    if p.is_identity() {
        src.par_chunks(px).zip(out.par_chunks_mut(px)).for_each(|(s, d)| {
            for (o, &m) in d.iter_mut().zip(s) {
                *o = T::from_mask(m);
            }
        });
        return Ok(());
    }
    let ctx = Ctx::new(p, w, h, seed, ego);
    let per = (n / (rayon::current_num_threads() * 8)).clamp(1, 64);
    src.par_chunks(px * per).zip(out.par_chunks_mut(px * per)).enumerate().for_each_init(Scratch::default, |sc, (ci, (s, d))| {
        for (j, (si, di)) in s.chunks(px).zip(d.chunks_mut(px)).enumerate() {
            let index = offset.wrapping_add((ci * per + j) as u64);
            corrupt_one(&ctx, sc, si, index, di);
        }
        crate::raster::bits::fence();
    });
    Ok(())
}

/// What every image of a batch shares.
struct Ctx {
    p: CorruptParams,
    w: usize,
    h: usize,
    wl: usize,
    hl: usize,
    seed: u64,
    /// Distance factor per half-resolution cell.
    g: Vec<f32>,
    /// Its maximum (for thinning event densities by acceptance).
    gmax: f32,
    /// The blur kernel (half resolution, odd length; empty = no blur).
    kernel: Vec<f32>,
    /// Use the AVX2 build of the per-image work (same results, it only vectorises wider).
    avx2: bool,
    /// Skip the background (same results; off only in tests).
    spans: bool,
}

impl Ctx {
    fn new(p: &CorruptParams, w: usize, h: usize, seed: u64, ego: bool) -> Ctx {
        let (wl, hl) = (w.div_ceil(2), h.div_ceil(2));
        let dist = if ego { p.distance } else { 0.0 };
        let mut g = vec![1.0f32; wl * hl];
        if dist > 0.0 {
            let (ex, ey) = ((w as f32 - 1.0) * 0.5, h as f32 - 1.0);
            let norm = 1.0 / (h as f32 - 1.0).max(1.0);
            for i in 0..hl {
                let dy = (2 * i) as f32 + 0.5 - ey;
                for j in 0..wl {
                    let dx = (2 * j) as f32 + 0.5 - ex;
                    let d = ((dx * dx + dy * dy).sqrt() * norm).min(1.0);
                    g[i * wl + j] = 1.0 + dist * (2.0 * d - 1.0);
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        Ctx { p: *p, w, h, wl, hl, seed: seed ^ SALT, g, gmax: 1.0 + dist, kernel: blur_kernel(p.blur), avx2, spans: true }
    }
}

/// The blur kernel at half resolution: `n` passes of `[1, 2, 1] / 4` (binomial, variance
/// `n / 2` cells^2 = `2 n` px^2) mixed with `n + 1` passes for the fraction, so that its
/// variance is exactly `blur^2 / 4` cells^2. Empty when `blur` is 0.
fn blur_kernel(blur: f32) -> Vec<f32> {
    if blur <= 0.0 {
        return Vec::new();
    }
    let q = blur * blur * 0.5;
    let n = q.floor() as usize;
    let frac = q - n as f32;
    let binom = |m: usize| -> Vec<f32> {
        let mut k = vec![1.0f32];
        for _ in 0..m {
            let mut nk = vec![0.0f32; k.len() + 2];
            for (t, &v) in k.iter().enumerate() {
                nk[t] += 0.25 * v;
                nk[t + 1] += 0.5 * v;
                nk[t + 2] += 0.25 * v;
            }
            k = nk;
        }
        k
    };
    let hi = binom(n + 1);
    let mut k: Vec<f32> = vec![0.0; hi.len()];
    for (t, v) in binom(n).iter().enumerate() {
        k[t + 1] = (1.0 - frac) * v;
    }
    for (a, b) in k.iter_mut().zip(&hi) {
        *a += frac * b;
    }
    if frac < 1e-4 {
        k.remove(0);
        k.pop();
    }
    k
}

/// Per-thread buffers, reused from image to image.
#[derive(Default)]
struct Scratch {
    /// The half-resolution soft mask, then the probability field.
    s: Vec<f32>,
    /// Blur temporary (the horizontal pass) and one finished row.
    t: Vec<f32>,
    row: Vec<f32>,
    /// Per row, the columns `[c0, c1)` where the soft mask (then the horizontal pass) / the
    /// vertical pass can be nonzero.
    span: Vec<(usize, usize)>,
    vspan: Vec<(usize, usize)>,
    /// Half-resolution binary road (coverage >= 2 of 4) and its count per row.
    road: Vec<u8>,
    rowcount: Vec<u32>,
    bits: Vec<u64>,
    /// The quantised field, rows padded with their edge values (`wl + 2` per row).
    q: Vec<i16>,
    /// The three random fields (fine noise, coarse noise, missing).
    fields: [Field; 3],
    zeros: Vec<f32>,
}

fn corrupt_one<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], index: u64, dst: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    if ctx.avx2 {
        // SAFETY: the CPU supports AVX2 (checked in Ctx::new).
        unsafe { corrupt_one_avx2(ctx, sc, src, index, dst) };
        return;
    }
    corrupt_one_impl(ctx, sc, src, index, dst);
}

/// [`corrupt_one_impl`] compiled for AVX2. Only element-wise float operations are
/// vectorised (no reassociation, no FMA), so results are bit-identical to the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn corrupt_one_avx2<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], index: u64, dst: &mut [T]) {
    corrupt_one_impl(ctx, sc, src, index, dst);
}

#[inline(always)]
fn corrupt_one_impl<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], index: u64, dst: &mut [T]) {
    let (w, h, wl, hl) = (ctx.w, ctx.h, ctx.wl, ctx.hl);
    let p = &ctx.p;
    let nl = wl * hl;
    let mut rng = Rng::for_sample(ctx.seed, index);
    sc.s.resize(nl, 0.0);
    sc.road.resize(nl, 0);
    sc.rowcount.resize(hl, 0);
    let (area, trans) = downsample(src, w, h, wl, hl, &mut sc.s, &mut sc.road, &mut sc.rowcount, &mut sc.span, &mut sc.bits, ctx.avx2);
    // Road width in half-resolution cells (Manhattan perimeter corrected by pi / 4).
    let width = if area == 0 {
        2.0
    } else if trans == 0 {
        wl.min(hl) as f32
    } else {
        (8.0 * area as f32 / (std::f32::consts::PI * trans as f32)).clamp(1.0, wl.min(hl) as f32)
    };
    let road_len_px = 2.0 * area as f32 / width;

    // 1. bulges and specks; 2. gaps.
    if area > 0 && p.bulges > 0.0 {
        let k = poisson(&mut rng, (p.bulges * road_len_px / 100.0 * ctx.gmax) as f64, nl);
        for _ in 0..k {
            let c = pick_road_cell(&mut rng, &sc.road, &sc.rowcount, wl, area);
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let (cx, cy) = centre(&sc.road, wl, hl, (c % wl) as f32, (c / wl) as f32, width);
            let (ac, as_) = direction(&mut rng);
            let r = p.bulge_size * width * (0.5 + rng.f32());
            let (bx, by) = (cx + 0.5 * width * ac, cy + 0.5 * width * as_);
            blob(&mut rng, &mut sc.s, &mut sc.span, wl, hl, bx, by, r, accept);
        }
    }
    if p.specks > 0.0 {
        let lam = p.specks * (w * h) as f32 / 16384.0 * ctx.gmax;
        let k = poisson(&mut rng, lam as f64, nl);
        for _ in 0..k {
            let (x, y) = (rng.f32() * wl as f32 - 0.5, rng.f32() * hl as f32 - 0.5);
            let c = (y.round().clamp(0.0, (hl - 1) as f32) as usize) * wl + x.round().clamp(0.0, (wl - 1) as f32) as usize;
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let r = p.speck_size * width * (0.5 + rng.f32());
            let clear = accept && area_clear(&sc.road, wl, hl, x, y, 1.7 * r + 1.0 + width);
            blob(&mut rng, &mut sc.s, &mut sc.span, wl, hl, x, y, r, clear);
        }
    }
    if area > 0 && p.gaps > 0.0 {
        let k = poisson(&mut rng, (p.gaps * road_len_px / 100.0 * ctx.gmax) as f64, nl);
        let base = 0.5 * width * (1.0 + p.gap_length * p.gap_length).sqrt();
        for _ in 0..k {
            let c = pick_road_cell(&mut rng, &sc.road, &sc.rowcount, wl, area);
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let r = base * (0.8 + 0.4 * rng.f32());
            if accept {
                let (cx, cy) = centre(&sc.road, wl, hl, (c % wl) as f32, (c / wl) as f32, width);
                paint_cut(&mut sc.s, wl, hl, cx, cy, r);
            }
        }
    }

    // 3. blur, 4. noise, 5. missing, then quantise for the upsampling.
    let noise = p.noise > 0.0;
    let missing = p.missing > 0.0;
    if noise {
        let c = p.noise_scale * 0.5;
        sc.fields[0].make(&mut rng, wl, hl, c, 0.6 * p.noise, false, ctx.avx2);
        sc.fields[1].make(&mut rng, wl, hl, 4.0 * c, 0.4 * p.noise, false, ctx.avx2);
    }
    if missing {
        sc.fields[2].make(&mut rng, wl, hl, MISSING_CELL * 0.5, -p.missing, true, ctx.avx2);
    }
    let k = &ctx.kernel[..];
    match k.len() {
        0 | 1 => finish::<1>(ctx, sc, &[1.0], noise, missing),
        3 => finish::<3>(ctx, sc, k, noise, missing),
        5 => finish::<5>(ctx, sc, k, noise, missing),
        7 => finish::<7>(ctx, sc, k, noise, missing),
        9 => finish::<9>(ctx, sc, k, noise, missing),
        11 => finish::<11>(ctx, sc, k, noise, missing),
        13 => finish::<13>(ctx, sc, k, noise, missing),
        15 => finish::<15>(ctx, sc, k, noise, missing),
        _ => finish::<MAX_TAPS>(ctx, sc, k, noise, missing),
    }
    upsample(&sc.q, &sc.vspan, wl, hl, w, h, dst, ctx.avx2);
}

/// Taps of the widest blur kernel (`blur` = 4 px: 8 binomial passes, 17 taps).
const MAX_TAPS: usize = 17;

/// The half-resolution field, row by row: the vertical blur pass (after the horizontal one
/// into `t`), the noise and missing fields scaled by the distance factor, and the
/// quantisation into `q`. `K` = 1: no blur.
#[inline(always)]
fn finish<const K: usize>(ctx: &Ctx, sc: &mut Scratch, kernel: &[f32], noise: bool, missing: bool) {
    let (wl, hl) = (ctx.wl, ctx.hl);
    let k: [f32; K] = kernel.try_into().unwrap_or([0.0; K]);
    let Scratch { s, t, q, row, fields, zeros, span, vspan, .. } = sc;
    t.resize(wl * hl, 0.0);
    q.resize((wl + 2) * hl, 0);
    row.resize(wl, 0.0);
    zeros.resize(wl, 0.0);
    let r = K / 2;
    // Columns [c0, c1) of each row where the soft mask is nonzero (all else is 0), widened by
    // the kernel radius: outside them the blurred mask is exactly 0, so the field is
    // `g * missing <= 0` there and quantises to 0 (below), and nothing needs computing.
    for sp in span.iter_mut() {
        let (lo, hi) = if ctx.spans { *sp } else { (0, wl) };
        *sp = if lo < hi { (lo.saturating_sub(r), (hi + r).min(wl)) } else { (0, 0) };
    }
    if K > 1 {
        for i in 0..hl {
            let (c0, c1) = span[i];
            let out = &mut t[i * wl..][..wl];
            out[..c0].fill(0.0);
            out[c1.max(c0)..].fill(0.0);
            if c0 < c1 {
                conv_h::<K>(&k, &s[i * wl..][..wl], out, c0, c1);
            }
        }
    }
    vspan.clear();
    for i in 0..hl {
        let (mut c0, mut c1) = (wl, 0);
        for d in 0..K {
            let (a, b) = span[(i + d).saturating_sub(r).min(hl - 1)];
            if a < b {
                c0 = c0.min(a);
                c1 = c1.max(b);
            }
        }
        vspan.push(if c0 < c1 { (c0, c1) } else { (0, 0) });
    }
    let z = &zeros[..];
    for i in 0..hl {
        let (c0, c1) = vspan[i];
        let qrow = &mut q[i * (wl + 2)..][..wl + 2];
        qrow[..c0 + 1].fill(0);
        qrow[c1.max(c0) + 1..].fill(0);
        if c0 >= c1 {
            continue;
        }
        let out = &mut row[c0..c1];
        if K > 1 {
            // (a plain loop: `array::from_fn` is not inlined into the AVX2 build)
            let mut rows: [&[f32]; K] = [&[]; K];
            for (d, row) in rows.iter_mut().enumerate() {
                *row = &t[(i + d).saturating_sub(r).min(hl - 1) * wl..][c0..c1];
            }
            conv_v::<K>(&k, &rows, out);
        } else {
            out.copy_from_slice(&s[i * wl..][c0..c1]);
        }
        if noise || missing {
            let (a0, a1, ta) = if noise { fields[0].rows(i, wl) } else { (z, z, 0.0) };
            let (b0, b1, tb) = if noise { fields[1].rows(i, wl) } else { (z, z, 0.0) };
            let (m0, m1, tm) = if missing { fields[2].rows(i, wl) } else { (z, z, 0.0) };
            let g = &ctx.g[i * wl..][c0..c1];
            let (a0, a1, b0, b1, m0, m1) = (&a0[c0..c1], &a1[c0..c1], &b0[c0..c1], &b1[c0..c1], &m0[c0..c1], &m1[c0..c1]);
            // noise acts on the boundary band only: weight 4 s (1 - s) (0 on background and
            // road centre, 1 at the edge), so it moves edges but never creates or deletes road
            // far from an edge; the missing field is added as is.
            for j in 0..c1 - c0 {
                let n = (a0[j] + ta * (a1[j] - a0[j])) + (b0[j] + tb * (b1[j] - b0[j]));
                let m = m0[j] + tm * (m1[j] - m0[j]);
                let v = out[j];
                out[j] = v + g[j] * (n * (4.0 * v * (1.0 - v)) + m);
            }
        }
        for (d, &v) in qrow[c0 + 1..c1 + 1].iter_mut().zip(out.iter()) {
            // clamp to [0, 2] (a NaN becomes 0), then round to nearest (ties even) with the
            // 1.5 * 2^23 trick: branch-free, so it vectorises (a plain `as` cast is scalar for
            // its NaN / saturation rules)
            #[allow(clippy::manual_clamp)] // max / min: a NaN becomes 0 (clamp keeps it)
            let c = v.max(0.0).min(2.0) * ONE as f32 + 12_582_912.0;
            *d = (c.to_bits() as i32 - 0x4B40_0000) as i16;
        }
        qrow[0] = qrow[1];
        qrow[wl + 1] = qrow[wl];
    }
}

/// Columns `[c0, c1)` of one row of the horizontal blur pass:
/// `out[j] = sum_q k[q] * src[clamp(j + q - K / 2)]`, taps in order; the interior in blocks of
/// 8 columns (so that it vectorises), the image edges with replicated pixels.
#[inline(always)]
fn conv_h<const K: usize>(k: &[f32; K], src: &[f32], out: &mut [f32], c0: usize, c1: usize) {
    let (n, r) = (out.len(), K / 2);
    #[inline(always)]
    fn edge_at<const K: usize>(k: &[f32; K], src: &[f32], j: usize) -> f32 {
        let (n, r) = (src.len(), K / 2);
        let mut acc = 0.0f32;
        for (q, &kq) in k.iter().enumerate() {
            acc += kq * src[(j + q).saturating_sub(r).min(n - 1)];
        }
        acc
    }
    #[inline(always)]
    fn block<const K: usize>(k: &[f32; K], win: &[f32], out: &mut [f32]) {
        let mut acc = [0.0f32; 8];
        for (q, &kq) in k.iter().enumerate() {
            let v = &win[q..q + 8];
            for l in 0..8 {
                acc[l] += kq * v[l];
            }
        }
        out[..8].copy_from_slice(&acc);
    }
    // blocks need columns [j - r, j + 8 + r) inside the row
    let (b0, b1) = (c0.max(r), c1.min(n.saturating_sub(r)));
    let mut j = c0;
    while j < c1 && j < b0 {
        out[j] = edge_at(k, src, j);
        j += 1;
    }
    while j + 8 <= b1 {
        block(k, &src[j - r..j - r + K + 7], &mut out[j..]);
        j += 8;
    }
    if j < b1 && b1 >= b0 + 8 {
        // the last interior block overlaps the previous one (same values written twice)
        let jb = b1 - 8;
        block(k, &src[jb - r..jb - r + K + 7], &mut out[jb..]);
        j = b1;
    }
    while j < c1 {
        out[j] = edge_at(k, src, j);
        j += 1;
    }
}

/// One row of the vertical blur pass: `out[j] = sum_q k[q] * rows[q][j]`, taps in order, in
/// blocks of 8 columns.
#[inline(always)]
fn conv_v<const K: usize>(k: &[f32; K], rows: &[&[f32]; K], out: &mut [f32]) {
    let n = out.len();
    let mut j = 0;
    while j + 8 <= n {
        let mut acc = [0.0f32; 8];
        for (q, &kq) in k.iter().enumerate() {
            let v = &rows[q][j..j + 8];
            for l in 0..8 {
                acc[l] += kq * v[l];
            }
        }
        out[j..j + 8].copy_from_slice(&acc);
        j += 8;
    }
    for (jj, o) in out.iter_mut().enumerate().skip(j) {
        let mut acc = 0.0f32;
        for (q, &kq) in k.iter().enumerate() {
            acc += kq * rows[q][jj];
        }
        *o = acc;
    }
}

/// 2 x 2 block coverage (edge blocks replicate the last row / column): `s` = road fraction,
/// `road` = coverage >= 1/2, `rowcount` = road cells per row, `span` = the nonzero columns
/// `[lo, hi)` of each row (`lo >= hi`: none), `bits` = `road` as bit rows (`wl.div_ceil(64)`
/// words each). Returns (road cells, road/background transitions between 4-neighbours).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn downsample(src: &[u8], w: usize, h: usize, wl: usize, hl: usize, s: &mut [f32], road: &mut [u8], rowcount: &mut [u32], span: &mut Vec<(usize, usize)>, bits: &mut Vec<u64>, avx2: bool) -> (usize, usize) {
    let _ = avx2;
    span.clear();
    let ww = wl.div_ceil(64);
    bits.clear();
    bits.resize(ww * hl, 0);
    let even = w / 2;
    for i in 0..hl {
        let r0 = &src[2 * i * w..][..w];
        let r1 = &src[(2 * i + 1).min(h - 1) * w..][..w];
        let srow = &mut s[i * wl..][..wl];
        let rrow = &mut road[i * wl..][..wl];
        let brow = &mut bits[i * ww..][..ww];
        // [lo, hi): the nonzero cells of the row
        let (mut lo, mut hi) = (wl, 0);
        let mut j0 = 0;
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            while j0 + 16 <= even {
                // SAFETY: AVX2 is available (the caller checked); 32 bytes of r0 and r1 from
                // 2 * j0 and 16 cells of srow / rrow from j0 are in bounds (j0 + 16 <= w / 2).
                let (nz, rd) = unsafe { down_block_avx2(r0[2 * j0..].as_ptr(), r1[2 * j0..].as_ptr(), srow[j0..j0 + 16].as_mut_ptr(), rrow[j0..j0 + 16].as_mut_ptr()) };
                if nz != 0 {
                    lo = lo.min(j0 + nz.trailing_zeros() as usize);
                    hi = j0 + 32 - nz.leading_zeros() as usize;
                }
                // 16-cell blocks never straddle a 64-bit word (j0 is a multiple of 16)
                brow[j0 / 64] |= (rd as u64) << (j0 % 64);
                j0 += 16;
            }
        }
        for (j, (((o, rd), a), b)) in srow[j0..even].iter_mut().zip(rrow[j0..even].iter_mut()).zip(r0[2 * j0..].chunks_exact(2)).zip(r1[2 * j0..].chunks_exact(2)).enumerate() {
            let c = (a[0] != 0) as u8 + (a[1] != 0) as u8 + (b[0] != 0) as u8 + (b[1] != 0) as u8;
            *o = c as f32 * 0.25;
            *rd = (c >= 2) as u8;
            let jj = j0 + j;
            brow[jj / 64] |= ((c >= 2) as u64) << (jj % 64);
            if c != 0 {
                lo = lo.min(jj);
                hi = jj + 1;
            }
        }
        if wl > even {
            let c = 2 * ((r0[w - 1] != 0) as u8 + (r1[w - 1] != 0) as u8);
            srow[wl - 1] = c as f32 * 0.25;
            rrow[wl - 1] = (c >= 2) as u8;
            brow[(wl - 1) / 64] |= ((c >= 2) as u64) << ((wl - 1) % 64);
            if c != 0 {
                lo = lo.min(wl - 1);
                hi = wl;
            }
        }
        span.push((lo, hi));
        rowcount[i] = brow.iter().map(|b| b.count_ones()).sum();
    }
    // transitions by popcounts of the bit rows: x ^ (x >> 1) within a row (carrying the next
    // word's first bit), row ^ next row between rows
    let (mut area, mut trans) = (0usize, 0usize);
    for i in 0..hl {
        area += rowcount[i] as usize;
        let row = &bits[i * ww..][..ww];
        for (k, &x) in row.iter().enumerate() {
            let valid = (wl - 64 * k).min(64);
            let next = if k + 1 < ww { row[k + 1] & 1 } else { 0 };
            let inside = (if valid == 64 { u64::MAX } else { (1u64 << valid) - 1 }) >> 1;
            let pairs = inside | if k + 1 < ww { 1 << 63 } else { 0 };
            trans += ((x ^ (x >> 1 | next << 63)) & pairs).count_ones() as usize;
        }
        if i + 1 < hl {
            let nrow = &bits[(i + 1) * ww..][..ww];
            trans += row.iter().zip(nrow).map(|(a, b)| (a ^ b).count_ones() as usize).sum::<usize>();
        }
    }
    (area, trans)
}

/// 16 cells of [`downsample`] from 32 bytes of two rows, with AVX2 (the same values as the
/// portable loop); returns the bit masks of the nonzero cells and of the road cells.
///
/// # Safety
/// AVX2 available; 32 readable bytes at `r0` and `r1`, 16 writable cells at `s` and `road`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn down_block_avx2(r0: *const u8, r1: *const u8, s: *mut f32, road: *mut u8) -> (u32, u32) {
    use std::arch::x86_64::*;
    let (z, one) = (_mm256_setzero_si256(), _mm256_set1_epi8(1));
    let bit = |p: *const u8| _mm256_andnot_si256(_mm256_cmpeq_epi8(_mm256_loadu_si256(p as *const __m256i), z), one);
    // per byte 0..2, then adjacent byte pairs summed into i16 lanes (in order): coverage 0..4
    let cov = _mm256_maddubs_epi16(_mm256_add_epi8(bit(r0), bit(r1)), one);
    let quarter = _mm256_set1_ps(0.25);
    let f = |x: __m128i| _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(x)), quarter);
    _mm256_storeu_ps(s, f(_mm256_castsi256_si128(cov)));
    _mm256_storeu_ps(s.add(8), f(_mm256_extracti128_si256::<1>(cov)));
    let m = _mm256_cmpgt_epi16(cov, _mm256_set1_epi16(1));
    let m8 = _mm_packs_epi16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
    _mm_storeu_si128(road as *mut __m128i, _mm_and_si128(m8, _mm_set1_epi8(1)));
    let nz = _mm256_cmpgt_epi16(cov, _mm256_setzero_si256());
    let nz = _mm_movemask_epi8(_mm_packs_epi16(_mm256_castsi256_si128(nz), _mm256_extracti128_si256::<1>(nz))) as u32;
    (nz, _mm_movemask_epi8(m8) as u32)
}

/// `out[l] = g[ix[l]] + tx[l] * (g[ix[l] + 1] - g[ix[l]])` for 8 lanes, with AVX2 gathers
/// (the same operations as the portable loop: no FMA).
///
/// # Safety
/// AVX2 available; `ix[l] + 1` indexes `g` for each of the 8 readable `ix`, 8 readable `tx`
/// and 8 writable `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lerp_gather_avx2(g: *const f32, ix: *const u32, tx: *const f32, out: *mut f32) {
    use std::arch::x86_64::*;
    let idx = _mm256_loadu_si256(ix as *const __m256i);
    let a = _mm256_i32gather_ps::<4>(g, idx);
    let b = _mm256_i32gather_ps::<4>(g.add(1), idx);
    let t = _mm256_loadu_ps(tx);
    _mm256_storeu_ps(out, _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a))));
}

/// A smooth random field: a random grid of `cell`-sized cells (half-resolution units) with a
/// random phase, interpolated bilinearly; stored as its grid rows already interpolated along
/// x (so a cell row is a lerp of two stored rows).
#[derive(Default)]
struct Field {
    grid: Vec<f32>,
    /// `ny` rows of `wl` values.
    xrows: Vec<f32>,
    /// Per column: the grid cell to its left and the lerp weight.
    ix: Vec<u32>,
    tx: Vec<f32>,
    inv: f32,
    oy: f32,
    ny: usize,
}

impl Field {
    /// Values uniform in `[-amp, amp]`, or with `unit` `amp` times the square of a uniform in
    /// [0, 1] (mostly small, sometimes near 1).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn make(&mut self, rng: &mut Rng, wl: usize, hl: usize, cell: f32, amp: f32, unit: bool, avx2: bool) {
        let _ = avx2;
        let inv = 1.0 / cell.max(1.0);
        let nx = (wl as f32 * inv).floor() as usize + 3;
        let ny = (hl as f32 * inv).floor() as usize + 3;
        let (ox, oy) = (rng.f32(), rng.f32());
        // four 16-bit uniforms per random word
        self.grid.resize((nx * ny).div_ceil(4) * 4, 0.0);
        for quad in self.grid.chunks_exact_mut(4) {
            let bits = rng.next_u64();
            for (k, g) in quad.iter_mut().enumerate() {
                let u = ((bits >> (16 * k)) & 0xffff) as f32 * (1.0 / 65535.0);
                *g = u;
            }
        }
        if unit {
            self.grid.iter_mut().for_each(|g| *g = amp * (*g * *g));
        } else {
            self.grid.iter_mut().for_each(|g| *g = amp * (2.0 * *g - 1.0));
        }
        self.ix.clear();
        self.tx.clear();
        for j in 0..wl {
            let x = (j as f32 + 0.5) * inv + ox;
            let ix = (x as usize).min(nx - 2);
            self.ix.push(ix as u32);
            self.tx.push(x - ix as f32);
        }
        self.xrows.resize(ny * wl, 0.0);
        for (g, xr) in self.grid.chunks_exact(nx).zip(self.xrows.chunks_exact_mut(wl)) {
            let mut j = 0;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                while j + 8 <= wl {
                    // SAFETY: AVX2 is available (the caller checked); ix[j..j + 8] + 1 < nx =
                    // g.len(), and 8 values of ix, tx and xr from j are in bounds.
                    unsafe { lerp_gather_avx2(g.as_ptr(), self.ix[j..j + 8].as_ptr(), self.tx[j..j + 8].as_ptr(), xr[j..j + 8].as_mut_ptr()) };
                    j += 8;
                }
            }
            for ((o, &ix), &tx) in xr[j..].iter_mut().zip(&self.ix[j..]).zip(&self.tx[j..]) {
                let (a, b) = (g[ix as usize], g[ix as usize + 1]);
                *o = a + tx * (b - a);
            }
        }
        self.inv = inv;
        self.oy = oy;
        self.ny = ny;
    }

    /// The two stored rows around cell row `i` and the lerp weight between them.
    #[inline(always)]
    fn rows(&self, i: usize, wl: usize) -> (&[f32], &[f32], f32) {
        let y = (i as f32 + 0.5) * self.inv + self.oy;
        let iy = (y as usize).min(self.ny - 2);
        (&self.xrows[iy * wl..][..wl], &self.xrows[(iy + 1) * wl..][..wl], y - iy as f32)
    }
}

/// A uniformly random road cell (`area` > 0 of them, counted per row in `rowcount`).
#[inline(always)]
fn pick_road_cell(rng: &mut Rng, road: &[u8], rowcount: &[u32], wl: usize, area: usize) -> usize {
    let mut r = rng.below(area as u64) as u32;
    for (i, &c) in rowcount.iter().enumerate() {
        if r < c {
            for (j, &v) in road[i * wl..][..wl].iter().enumerate() {
                if v != 0 {
                    if r == 0 {
                        return i * wl + j;
                    }
                    r -= 1;
                }
            }
        }
        r -= c;
    }
    0
}

/// Poisson-distributed count with mean `lam`, at most `cap`.
fn poisson(rng: &mut Rng, lam: f64, cap: usize) -> usize {
    if lam <= 0.0 {
        return 0;
    }
    let k = if lam < 30.0 {
        let l = (-lam).exp();
        let (mut k, mut prod) = (0usize, rng.f64());
        while prod > l {
            k += 1;
            prod *= rng.f64();
        }
        k
    } else {
        let z: f64 = (0..12).map(|_| rng.f64()).sum::<f64>() - 6.0;
        (lam + z * lam.sqrt()).round().max(0.0) as usize
    };
    k.min(cap)
}

/// Two mean-shift steps towards the centre line: the centroid of road cells within `r`.
#[inline(always)]
fn centre(road: &[u8], wl: usize, hl: usize, mut cx: f32, mut cy: f32, r: f32) -> (f32, f32) {
    let r2 = r * r;
    for _ in 0..2 {
        let Some((x0, x1, y0, y1)) = bbox(wl, hl, cx, cy, r) else { break };
        let (mut sx, mut sy, mut n) = (0.0f32, 0.0f32, 0.0f32);
        for y in y0..=y1 {
            let dy = y as f32 - cy;
            let (mut rx, mut rn) = (0.0f32, 0.0f32);
            for (k, &v) in road[y * wl + x0..=y * wl + x1].iter().enumerate() {
                let x = (x0 + k) as f32;
                let dx = x - cx;
                let inside = (v != 0 && dx * dx + dy * dy <= r2) as u8 as f32;
                rx += inside * x;
                rn += inside;
            }
            sx += rx;
            sy += rn * y as f32;
            n += rn;
        }
        if n == 0.0 {
            break;
        }
        cx = sx / n;
        cy = sy / n;
    }
    (cx, cy)
}

/// No road cell within `r` of `(x, y)`.
#[inline(always)]
fn area_clear(road: &[u8], wl: usize, hl: usize, x: f32, y: f32, r: f32) -> bool {
    let Some((_, _, y0, y1)) = bbox(wl, hl, x, y, r) else { return true };
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        let half = (r * r - dy * dy).max(0.0).sqrt();
        let (xa, xb) = ((x - half).ceil().max(0.0), (x + half).floor().min((wl - 1) as f32));
        if xa <= xb && road[yy * wl + xa as usize..=yy * wl + xb as usize].iter().any(|&v| v != 0) {
            return false;
        }
    }
    true
}

/// Bounding box (inclusive) of a disc of radius `r` around `(x, y)`, clipped; None if outside.
#[inline(always)]
fn bbox(wl: usize, hl: usize, x: f32, y: f32, r: f32) -> Option<(usize, usize, usize, usize)> {
    let (x0, x1, y0, y1) = ((x - r).floor(), (x + r).ceil(), (y - r).floor(), (y + r).ceil());
    if !(x1 >= 0.0 && y1 >= 0.0 && x0 <= (wl - 1) as f32 && y0 <= (hl - 1) as f32) {
        return None;
    }
    Some((x0.max(0.0) as usize, (x1 as usize).min(wl - 1), y0.max(0.0) as usize, (y1 as usize).min(hl - 1)))
}

/// A random direction `(cos, sin)`, one of 256 (a table: no trigonometry per event).
#[inline(always)]
fn direction(rng: &mut Rng) -> (f32, f32) {
    static DIRS: std::sync::OnceLock<[(f32, f32); 256]> = std::sync::OnceLock::new();
    let dirs = DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = (k as f64 + 0.5) * std::f64::consts::TAU / 256.0;
            (a.cos() as f32, a.sin() as f32)
        })
    });
    dirs[(rng.next_u64() >> 56) as usize]
}

/// An irregular blob of mean radius `r` around `(x, y)`, `s = max(s, blob)`: an ellipse and
/// two smaller lobes offset from it (each up to 2:1, randomly rotated). With `draw` false the
/// same random numbers are drawn and nothing is painted.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn blob(rng: &mut Rng, s: &mut [f32], span: &mut [(usize, usize)], wl: usize, hl: usize, x: f32, y: f32, r: f32, draw: bool) {
    for k in 0..3 {
        let ((ac, as_), off, rr) = if k == 0 {
            ((1.0, 0.0), 0.0, 0.8 * r)
        } else {
            (direction(rng), 0.7 * r * rng.f32(), r * (0.35 + 0.3 * rng.f32()))
        };
        let (aspect, rot) = (1.0 + rng.f32(), direction(rng));
        if draw {
            paint_max(s, span, wl, hl, x + off * ac, y + off * as_, rr, aspect, rot);
        }
    }
}

/// `s = max(s, v)`, `v` an ellipse of mean radius `r` (axes `r * sqrt(aspect)`,
/// `r / sqrt(aspect)`, rotated by the angle whose (cos, sin) is `rot`) with a one-cell soft
/// edge.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn paint_max(s: &mut [f32], span: &mut [(usize, usize)], wl: usize, hl: usize, x: f32, y: f32, r: f32, aspect: f32, rot: (f32, f32)) {
    let q = aspect.sqrt();
    let (ia, ib) = (1.0 / (r * q), q / r);
    let Some((_, _, y0, y1)) = bbox(wl, hl, x, y, r * q + 1.0) else { return };
    let (cs, sn) = rot;
    // per row, only the columns where the value can be positive: normalised distance below
    // 1 + 0.5 / r, a quadratic in dx (plus one cell of margin each side)
    let big = 1.0 + 0.5 / r;
    let (ca, sa, cb, sb) = (cs * ia, sn * ia, cs * ib, sn * ib);
    let qa = ca * ca + sb * sb;
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        let qb = 2.0 * dy * (ca * sa - cb * sb);
        let qc = dy * dy * (sa * sa + cb * cb) - big * big;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            continue;
        }
        let root = disc.sqrt();
        let (lo, hi) = (x + (-qb - root) / (2.0 * qa) - 1.0, x + (-qb + root) / (2.0 * qa) + 1.0);
        if hi < 0.0 || lo > (wl - 1) as f32 {
            continue;
        }
        let (x0, x1) = (lo.ceil().max(0.0) as usize, (hi.floor() as usize).min(wl - 1));
        if x0 > x1 {
            continue;
        }
        let sp = &mut span[yy];
        *sp = (sp.0.min(x0), sp.1.max(x1 + 1));
        for (k, c) in s[yy * wl + x0..=yy * wl + x1].iter_mut().enumerate() {
            let dx = (x0 + k) as f32 - x;
            let (u, v) = ((dx * cs + dy * sn) * ia, (dy * cs - dx * sn) * ib);
            let v = (r * (1.0 - (u * u + v * v).sqrt()) + 0.5).clamp(0.0, 1.0);
            *c = c.max(v);
        }
    }
}

/// `s *= 1 - v`, `v` a disc of radius `r` with a one-cell soft edge.
#[inline(always)]
fn paint_cut(s: &mut [f32], wl: usize, hl: usize, x: f32, y: f32, r: f32) {
    let Some((_, _, y0, y1)) = bbox(wl, hl, x, y, r + 1.0) else { return };
    let reach = r + 0.5;
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        let h2 = reach * reach - dy * dy;
        if h2 < 0.0 {
            continue;
        }
        // only the columns within reach (plus one cell of margin): elsewhere the factor is 1
        let half = h2.sqrt() + 1.0;
        if x + half < 0.0 || x - half > (wl - 1) as f32 {
            continue;
        }
        let (x0, x1) = ((x - half).ceil().max(0.0) as usize, ((x + half).floor() as usize).min(wl - 1));
        for (k, c) in s[yy * wl + x0..=yy * wl + x1].iter_mut().enumerate() {
            let dx = (x0 + k) as f32 - x;
            *c *= ((dx * dx + dy * dy).sqrt() - r + 0.5).clamp(0.0, 1.0);
        }
    }
}

/// Fixed-point scale of the half-resolution field before upsampling (1.0 = `ONE`); the
/// upsampled value carries 16x that (two 3:1 blends), so 0.5 is `8 * ONE`.
const ONE: i32 = 512;
const STREAM: bool = true;
/// The upsampled threshold (`P >= 0.5`) and scale.
const HALF_UP: i16 = (8 * ONE) as i16;
const ONE_UP: i16 = (16 * ONE) as i16;

/// Bilinear 2x upsampling (`align_corners=False`, edges replicated) of the half-resolution
/// field into the `(h, w)` output, in fixed point: the field is clamped to `[0, 2]` and
/// rounded to 1/512 (i16), then output column `2 j` is `3 v[j] + v[j - 1]`, `2 j + 1` is
/// `3 v[j] + v[j + 1]` (the same along rows), exact in i16. The binary output is
/// `value >= 0.5`, the soft output the value clamped to [0, 1] (a multiple of 1/8192), so
/// thresholding the soft output at 0.5 gives the binary output exactly.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn upsample<T: Pixel>(q: &[i16], vspan: &[(usize, usize)], wl: usize, hl: usize, w: usize, h: usize, dst: &mut [T], avx2: bool) {
    let ws = wl + 2;
    let pairs = w / 2;
    let _ = avx2;
    for y in 0..h {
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
                unsafe { T::up_block_avx2(a[k..k + 18].as_ptr(), b[k..k + 18].as_ptr(), out[2 * k..2 * k + 32].as_mut_ptr(), nt) };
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A 128 x 128 layout: a vertical road (7 px) and a horizontal side road (5 px).
    fn layout() -> Vec<u8> {
        let (w, h) = (128, 128);
        let mut m = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                if (60..67).contains(&x) || ((50..55).contains(&y) && x >= 63) {
                    m[y * w + x] = 255;
                }
            }
        }
        m
    }

    fn medium() -> CorruptParams {
        CorruptParams {
            blur: 1.5,
            noise: 0.3,
            noise_scale: 6.0,
            distance: 0.5,
            gaps: 0.5,
            gap_length: 1.0,
            bulges: 0.5,
            bulge_size: 0.8,
            specks: 2.0,
            speck_size: 0.8,
            missing: 0.2,
        }
    }

    fn iou(a: &[u8], b: &[u8]) -> f64 {
        let i = a.iter().zip(b).filter(|(x, y)| **x != 0 && **y != 0).count();
        let u = a.iter().zip(b).filter(|(x, y)| **x != 0 || **y != 0).count();
        if u == 0 {
            1.0
        } else {
            i as f64 / u as f64
        }
    }

    #[test]
    fn identity_when_no_strength() {
        let m = layout();
        let out = corrupt(&m, 128, 128, &CorruptParams::NONE, 3, 0, true).unwrap();
        assert!(out.iter().zip(&m).all(|(o, i)| *o == (*i != 0) as u8));
    }

    #[test]
    fn deterministic_and_seeded() {
        let m = layout();
        let p = medium();
        let a = corrupt(&m, 128, 128, &p, 1, 0, true).unwrap();
        let b = corrupt(&m, 128, 128, &p, 1, 0, true).unwrap();
        let c = corrupt(&m, 128, 128, &p, 2, 0, true).unwrap();
        let d = corrupt(&m, 128, 128, &p, 1, 1, true).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert!(a.iter().all(|&v| v <= 1));
        let i = iou(&a, &m);
        assert!(i > 0.3 && i < 0.98, "iou {i}");
    }

    #[test]
    fn batch_equals_single_and_thread_count_free() {
        let m = layout();
        let n = 37;
        let mut batch = Vec::new();
        for k in 0..n {
            // shift the layout so the images differ
            let mut s = vec![0u8; m.len()];
            for y in 0..128 {
                for x in 0..128 {
                    s[y * 128 + x] = m[y * 128 + (x + k) % 128];
                }
            }
            batch.extend(s);
        }
        let p = medium();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut out = vec![0u8; batch.len()];
            pool.install(|| corrupt_batch_into(&batch, n, 128, 128, &p, 9, 100, true, &mut out)).unwrap();
            out
        };
        let (a, b) = (run(1), run(3));
        assert_eq!(a, b);
        let px = 128 * 128;
        for k in [0usize, 5, 36] {
            let one = corrupt(&batch[k * px..(k + 1) * px], 128, 128, &p, 9, 100 + k as u64, true).unwrap();
            assert_eq!(&one[..], &a[k * px..(k + 1) * px]);
        }
    }

    #[test]
    fn soft_thresholds_to_binary() {
        let m = layout();
        let p = medium();
        let mut b = vec![0u8; m.len()];
        let mut s = vec![0f32; m.len()];
        corrupt_batch_into(&m, 1, 128, 128, &p, 4, 0, true, &mut b).unwrap();
        corrupt_batch_soft_into(&m, 1, 128, 128, &p, 4, 0, true, &mut s).unwrap();
        assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(s.iter().zip(&b).all(|(s, b)| (*s >= 0.5) as u8 == *b));
        assert!(s.iter().any(|v| *v > 0.0 && *v < 1.0));
    }

    #[test]
    fn degradation_grows_with_distance() {
        // many seeds: IoU of the top half worse than the bottom half.
        let m = layout();
        let p = CorruptParams { distance: 1.0, specks: 0.0, ..medium() };
        let (mut top, mut bottom) = (0.0, 0.0);
        for seed in 0..20 {
            let o = corrupt(&m, 128, 128, &p, seed, 0, true).unwrap();
            top += iou(&o[..64 * 128], &m[..64 * 128]);
            bottom += iou(&o[64 * 128..], &m[64 * 128..]);
        }
        assert!(top < bottom - 1.0, "top {top} bottom {bottom}");
        // without ego: about the same.
        let (mut top, mut bottom) = (0.0, 0.0);
        for seed in 0..20 {
            let o = corrupt(&m, 128, 128, &p, seed, 0, false).unwrap();
            top += iou(&o[..64 * 128], &m[..64 * 128]);
            bottom += iou(&o[64 * 128..], &m[64 * 128..]);
        }
        assert!((top - bottom).abs() < 2.0, "top {top} bottom {bottom}");
    }

    #[test]
    fn components_do_what_they_say() {
        let m = layout();
        let road = m.iter().filter(|&&v| v != 0).count();
        let count = |p: &CorruptParams| {
            let o = corrupt(&m, 128, 128, p, 5, 0, false).unwrap();
            let on = o.iter().filter(|&&v| v != 0).count();
            let added = o.iter().zip(&m).filter(|(o, m)| **o != 0 && **m == 0).count();
            (on, added)
        };
        let base = CorruptParams { blur: 0.5, ..CorruptParams::NONE };
        let (on0, _) = count(&base);
        assert!((on0 as f64 - road as f64).abs() < 0.05 * road as f64);
        let (on, _) = count(&CorruptParams { gaps: 5.0, ..base });
        assert!(on < on0 - 50, "gaps remove road: {on} vs {on0}");
        let (on, added) = count(&CorruptParams { bulges: 5.0, ..base });
        assert!(on > on0 + 50 && added > 50, "bulges add road: {on} vs {on0}");
        let (_, added) = count(&CorruptParams { specks: 20.0, ..base });
        assert!(added > 50, "specks add road");
        let (on, _) = count(&CorruptParams { missing: 1.0, ..base });
        assert!(on < on0, "missing removes road");
        // an empty mask only gets specks
        let e = vec![0u8; 128 * 128];
        let o = corrupt(&e, 128, 128, &CorruptParams { specks: 0.0, ..medium() }, 1, 0, true).unwrap();
        assert!(o.iter().all(|&v| v == 0));
    }

    #[test]
    fn bad_input_is_an_error() {
        let m = layout();
        let mut out = vec![0u8; m.len()];
        for (k, &(name, lo, hi)) in RANGES.iter().enumerate() {
            for bad in [f32::NAN, lo - 1.0, hi + 1.0] {
                let mut v = medium().values();
                v[k] = bad;
                let e = corrupt_batch_into(&m, 1, 128, 128, &CorruptParams::from_values(v), 0, 0, true, &mut out).unwrap_err();
                assert!(e.to_string().starts_with(name), "{e}");
            }
        }
        assert!(corrupt_batch_into(&m, 2, 128, 128, &medium(), 0, 0, true, &mut out).is_err());
        assert!(corrupt_batch_into(&m, 1, 128, 128, &medium(), 0, 0, true, &mut out[1..]).is_err());
        assert!(corrupt_batch_into(&[], 1, 0, 0, &medium(), 0, 0, true, &mut []).is_err());
        assert!(corrupt_batch_into(&[], 0, 8, 8, &medium(), 0, 0, true, &mut []).is_ok());
    }

    /// Run one image through the per-image code with or without the AVX2 build.
    fn run_one<T: Pixel + Default>(m: &[u8], w: usize, h: usize, p: &CorruptParams, seed: u64, avx2: bool) -> Vec<T> {
        let mut ctx = Ctx::new(p, w, h, seed, true);
        ctx.avx2 &= avx2;
        // the portable run also computes the background (no span skipping): same result
        ctx.spans = avx2;
        let mut out = vec![T::default(); w * h];
        corrupt_one(&ctx, &mut Scratch::default(), m, 3, &mut out);
        out
    }

    #[test]
    fn avx2_build_and_span_skipping_equal_portable_full() {
        let m = layout();
        for (k, p) in [medium(), CorruptParams { blur: 4.0, noise: 2.0, missing: 1.0, ..medium() }, CorruptParams { blur: 0.3, ..medium() }]
            .iter()
            .enumerate()
        {
            let (a, b) = (run_one::<u8>(&m, 128, 128, p, k as u64, true), run_one::<u8>(&m, 128, 128, p, k as u64, false));
            assert_eq!(a, b);
            let (a, b) = (run_one::<f32>(&m, 128, 128, p, k as u64, true), run_one::<f32>(&m, 128, 128, p, k as u64, false));
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        // odd and small sizes
        for (w, h) in [(33, 17), (31, 64), (1, 5), (2, 2), (97, 3)] {
            let img: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 13 < 4) as u8).collect();
            assert_eq!(run_one::<u8>(&img, w, h, &medium(), 1, true), run_one::<u8>(&img, w, h, &medium(), 1, false));
        }
    }

    #[test]
    fn road_statistics_match_a_byte_count() {
        for (w, h) in [(128usize, 128usize), (200, 30), (131, 9), (1, 7), (257, 5)] {
            let img: Vec<u8> = (0..w * h).map(|i| (((i * 2654435761usize) >> 7) % 5 < 2) as u8).collect();
            let (wl, hl) = (w.div_ceil(2), h.div_ceil(2));
            let mut sc = Scratch::default();
            sc.s.resize(wl * hl, 0.0);
            sc.road.resize(wl * hl, 0);
            sc.rowcount.resize(hl, 0);
            for avx in [false, true] {
                let (area, trans) = downsample(&img, w, h, wl, hl, &mut sc.s, &mut sc.road, &mut sc.rowcount, &mut sc.span, &mut sc.bits, avx && std::is_x86_feature_detected!("avx2"));
                let road = &sc.road;
                let a2 = road.iter().filter(|&&v| v != 0).count();
                let mut t2 = 0;
                for i in 0..hl {
                    for j in 0..wl {
                        t2 += (j + 1 < wl && road[i * wl + j] != road[i * wl + j + 1]) as usize;
                        t2 += (i + 1 < hl && road[i * wl + j] != road[(i + 1) * wl + j]) as usize;
                    }
                }
                assert_eq!((area, trans), (a2, t2), "{w}x{h}");
            }
        }
    }

    #[test]
    fn painting_only_the_reach_equals_the_whole_box() {
        let (wl, hl) = (40, 30);
        let mut rng = crate::synth::Rng::for_sample(1, 2);
        for _ in 0..300 {
            let (x, y) = (rng.f32() * 50.0 - 5.0, rng.f32() * 40.0 - 5.0);
            let (r, aspect, ang) = (0.3 + 6.0 * rng.f32(), 1.0 + rng.f32(), rng.f32() * 3.2);
            let rot = (ang.cos(), ang.sin());
            let base: Vec<f32> = (0..wl * hl).map(|_| rng.f32() * 0.3).collect();
            let (mut a, mut span) = (base.clone(), vec![(wl, 0); hl]);
            paint_max(&mut a, &mut span, wl, hl, x, y, r, aspect, rot);
            let mut b = base.clone();
            let q = aspect.sqrt();
            for yy in 0..hl {
                for xx in 0..wl {
                    let (dx, dy) = (xx as f32 - x, yy as f32 - y);
                    let (u, v) = ((dx * rot.0 + dy * rot.1) * (1.0 / (r * q)), (dy * rot.0 - dx * rot.1) * (q / r));
                    let v = (r * (1.0 - (u * u + v * v).sqrt()) + 0.5).clamp(0.0, 1.0);
                    b[yy * wl + xx] = b[yy * wl + xx].max(v);
                }
            }
            assert_eq!(a, b);
            for yy in 0..hl {
                for xx in 0..wl {
                    if a[yy * wl + xx] != base[yy * wl + xx] {
                        assert!(span[yy].0 <= xx && xx < span[yy].1);
                    }
                }
            }
            let mut a = base.clone();
            paint_cut(&mut a, wl, hl, x, y, r);
            let mut b = base.clone();
            for yy in 0..hl {
                for xx in 0..wl {
                    let (dx, dy) = (xx as f32 - x, yy as f32 - y);
                    b[yy * wl + xx] *= ((dx * dx + dy * dy).sqrt() - r + 0.5).clamp(0.0, 1.0);
                }
            }
            assert_eq!(a, b);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn any_size_any_params(w in 1usize..70, h in 1usize..70, seed in any::<u64>(), density in 0.0f64..1.0,
                               v in proptest::array::uniform11(0.0f32..1.0), ego in any::<bool>()) {
            let mut s = seed | 1;
            let img: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; ((s % 1000) as f64 / 1000.0 < density) as u8 * 200 }).collect();
            let mut vals = [0f32; 11];
            for (k, &(_, lo, hi)) in RANGES.iter().enumerate() {
                vals[k] = lo + v[k] * (hi - lo);
            }
            let p = CorruptParams::from_values(vals);
            let mut b = vec![9u8; w * h];
            let mut f = vec![9f32; w * h];
            corrupt_batch_into(&img, 1, w, h, &p, seed, 0, ego, &mut b).unwrap();
            corrupt_batch_soft_into(&img, 1, w, h, &p, seed, 0, ego, &mut f).unwrap();
            prop_assert!(b.iter().all(|&x| x <= 1));
            prop_assert!(f.iter().all(|x| (0.0..=1.0).contains(x)));
            prop_assert!(f.iter().zip(&b).all(|(f, b)| (*f >= 0.5) as u8 == *b));
        }
    }
}

