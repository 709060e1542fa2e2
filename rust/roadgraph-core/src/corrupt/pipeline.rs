//! The per-image pipeline: downsample, paint bulges / specks / gaps, blur, add the noise and
//! missing fields, quantise and upsample; what a batch shares ([`Ctx`]) and per-thread
//! buffers ([`Scratch`]).

use super::blur::{blur_kernel, conv_h, conv_v_block, conv_v_cell, MAX_TAPS};
use super::downsample::downsample;
use super::field::Field;
use super::paint::{area_clear, blob, centre, direction, paint_cut, pick_road_cell, poisson, Soft};
use super::params::CorruptParams;
use super::reshape::Reshaped;
use super::upsample::{upsample, Pixel, ONE};
use crate::rng::SplitMix64;

/// Mixed into the seed so that a corruption never replays the synthetic generator's stream
/// of the same `(seed, index)`.
pub(super) const SALT: u64 = 0x5eed_c0de_d15e_a5e5;

/// Cell size (px, full resolution) of the coarse random field behind [`CorruptParams::missing`].
pub(super) const MISSING_CELL: f32 = 32.0;

/// What every image of a batch shares.
pub(super) struct Ctx {
    pub(super) p: CorruptParams,
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) wl: usize,
    pub(super) hl: usize,
    pub(super) seed: u64,
    /// Distance factor per half-resolution cell.
    pub(super) g: Vec<f32>,
    /// Its maximum (for thinning event densities by acceptance).
    pub(super) gmax: f32,
    /// The blur kernel (half resolution, odd length; empty = no blur).
    pub(super) kernel: Vec<f32>,
    /// Use the AVX2 build of the per-image work (same results, it only vectorises wider).
    pub(super) avx2: bool,
    /// Skip the background (same results; off only in tests).
    pub(super) spans: bool,
}

impl Ctx {
    pub(super) fn new(p: &CorruptParams, w: usize, h: usize, seed: u64, ego: bool) -> Ctx {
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

/// Per-thread buffers, reused from image to image.
#[derive(Default)]
pub(super) struct Scratch {
    /// The half-resolution soft mask, then the probability field.
    pub(super) s: Vec<f32>,
    /// Blur temporary (the horizontal pass).
    pub(super) t: Vec<f32>,
    /// Per row, the columns `[c0, c1)` where the soft mask (then the horizontal pass) / the
    /// vertical pass can be nonzero.
    pub(super) span: Vec<(usize, usize)>,
    pub(super) vspan: Vec<(usize, usize)>,
    /// Half-resolution binary road (coverage >= 2 of 4) and its count per row.
    pub(super) road: Vec<u8>,
    pub(super) rowcount: Vec<u32>,
    pub(super) bits: Vec<u64>,
    /// The quantised field, rows padded with their edge values (`wl + 2` per row).
    pub(super) q: Vec<i16>,
    /// The three random fields (fine noise, coarse noise, missing).
    pub(super) fields: [Field; 3],
    pub(super) zeros: Vec<f32>,
    /// The width stage's buffers.
    pub(super) reshaped: Reshaped,
}

/// Corrupt `src` (image `index`) into `dst`; `next` (the next image's input, or empty) is
/// prefetched meanwhile.
pub(super) fn corrupt_one<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], next: &[u8], index: u64, dst: &mut [T]) {
    #[cfg(target_arch = "x86_64")]
    if ctx.avx2 {
        // SAFETY: the CPU supports AVX2 (checked in Ctx::new).
        unsafe { corrupt_one_avx2(ctx, sc, src, next, index, dst) };
        return;
    }
    corrupt_one_impl(ctx, sc, src, next, index, dst);
}

/// [`corrupt_one_impl`] compiled for AVX2. Only element-wise float operations are
/// vectorised (no reassociation, no FMA), so results are bit-identical to the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn corrupt_one_avx2<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], next: &[u8], index: u64, dst: &mut [T]) {
    corrupt_one_impl(ctx, sc, src, next, index, dst);
}

#[inline(always)]
pub(super) fn corrupt_one_impl<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], next: &[u8], index: u64, dst: &mut [T]) {
    let (w, h, wl, hl) = (ctx.w, ctx.h, ctx.wl, ctx.hl);
    let p = &ctx.p;
    let nl = wl * hl;
    let mut rng = SplitMix64::for_sample(ctx.seed, index);
    sc.s.resize(nl, 0.0);
    sc.road.resize(nl, 0);
    sc.rowcount.resize(hl, 0);
    let (area, trans) =
        downsample(src, w, h, wl, hl, &mut sc.s, &mut sc.road, &mut sc.rowcount, &mut sc.span, &mut sc.bits, ctx.avx2);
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
            let c = pick_road_cell(&mut rng, &sc.bits, wl.div_ceil(64), &sc.rowcount, wl, area);
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let (cx, cy) = centre(&sc.road, &sc.bits, wl.div_ceil(64), wl, hl, (c % wl) as f32, (c / wl) as f32, width);
            let (ac, as_) = direction(&mut rng);
            let r = p.bulge_size * width * (0.5 + rng.f32());
            let (bx, by) = (cx + 0.5 * width * ac, cy + 0.5 * width * as_);
            blob(&mut rng, &mut Soft { s: &mut sc.s, span: &mut sc.span, wl, hl }, bx, by, r, accept);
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
            let clear = accept && area_clear(&sc.bits, wl.div_ceil(64), wl, hl, x, y, 1.7 * r + 1.0 + width);
            blob(&mut rng, &mut Soft { s: &mut sc.s, span: &mut sc.span, wl, hl }, x, y, r, clear);
        }
    }
    if area > 0 && p.gaps > 0.0 {
        let k = poisson(&mut rng, (p.gaps * road_len_px / 100.0 * ctx.gmax) as f64, nl);
        let base = 0.5 * width * (1.0 + p.gap_length * p.gap_length).sqrt();
        for _ in 0..k {
            let c = pick_road_cell(&mut rng, &sc.bits, wl.div_ceil(64), &sc.rowcount, wl, area);
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let r = base * (0.8 + 0.4 * rng.f32());
            if accept {
                let (cx, cy) = centre(&sc.road, &sc.bits, wl.div_ceil(64), wl, hl, (c % wl) as f32, (c / wl) as f32, width);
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
    upsample(&sc.q, &sc.vspan, wl, hl, w, h, dst, next, ctx.avx2);
}

/// The half-resolution field, row by row: the vertical blur pass (after the horizontal one
/// into `t`), the noise and missing fields scaled by the distance factor, and the
/// quantisation into `q`, fused per block of 8 columns. `K` = 1: no blur.
#[inline(always)]
pub(super) fn finish<const K: usize>(ctx: &Ctx, sc: &mut Scratch, kernel: &[f32], noise: bool, missing: bool) {
    let (wl, hl) = (ctx.wl, ctx.hl);
    let k: [f32; K] = kernel.try_into().unwrap_or([0.0; K]);
    let Scratch { s, t, q, fields, zeros, span, vspan, .. } = sc;
    t.resize(wl * hl, 0.0);
    q.resize((wl + 2) * hl, 0);
    zeros.resize(wl, 0.0);
    let r = K / 2;
    // Columns [c0, c1) of each row where the soft mask is nonzero (all else is 0), widened by
    // the kernel radius: outside them the blurred mask is exactly 0, so the field is
    // `g * missing <= 0` there and quantises to 0 (below), and nothing needs computing.
    // Rounded out to multiples of 8 (the blocks; computing more cells gives the same values).
    for sp in span.iter_mut() {
        let (lo, hi) = if ctx.spans { *sp } else { (0, wl) };
        *sp = if lo < hi { (lo.saturating_sub(r) & !7, ((hi + r).next_multiple_of(8)).min(wl)) } else { (0, 0) };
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
    let fields_on = noise || missing;
    for i in 0..hl {
        let (c0, c1) = vspan[i];
        let qrow = &mut q[i * (wl + 2)..][..wl + 2];
        qrow[..c0 + 1].fill(0);
        qrow[c1.max(c0) + 1..].fill(0);
        if c0 >= c1 {
            continue;
        }
        let mut rows: [&[f32]; K] = [&[]; K];
        if K > 1 {
            // (a plain loop: `array::from_fn` is not inlined into the AVX2 build)
            for (d, row) in rows.iter_mut().enumerate() {
                *row = &t[(i + d).saturating_sub(r).min(hl - 1) * wl..][..wl];
            }
        } else {
            rows[0] = &s[i * wl..][..wl];
        }
        let (a0, a1, ta) = if noise { fields[0].rows(i, wl) } else { (z, z, 0.0) };
        let (b0, b1, tb) = if noise { fields[1].rows(i, wl) } else { (z, z, 0.0) };
        let (m0, m1, tm) = if missing { fields[2].rows(i, wl) } else { (z, z, 0.0) };
        let g = &ctx.g[i * wl..][..wl];
        let qd = &mut qrow[1..wl + 1];
        // noise acts on the boundary band only: weight 4 s (1 - s) (0 on background and
        // road centre, 1 at the edge), so it moves edges but never creates or deletes road
        // far from an edge; the missing field is added as is.
        let field = |a0: f32, a1: f32, b0: f32, b1: f32, m0: f32, m1: f32, g: f32, v: f32| {
            let n = (a0 + ta * (a1 - a0)) + (b0 + tb * (b1 - b0));
            let m = m0 + tm * (m1 - m0);
            v + g * (n * (4.0 * v * (1.0 - v)) + m)
        };
        if c1 - c0 >= 8 {
            // blocks of 8 from c0; the last one overlaps the previous one if it would pass c1
            // (same values written twice)
            let mut j0 = c0;
            loop {
                let j = j0.min(c1 - 8);
                let v = if K > 1 { conv_v_block::<K>(&k, &rows, j) } else { at8(rows[0], j) };
                let d: &mut [i16; 8] = (&mut qd[j..j + 8]).try_into().expect("8 cells");
                if fields_on && v.iter().all(|&x| x == 0.0) {
                    // background: the field is g * missing <= 0 (g >= 0, the missing field
                    // <= 0, the noise weight 0), which quantises to 0
                    *d = [0; 8];
                } else if fields_on {
                    let (a0, a1, b0, b1) = (at8(a0, j), at8(a1, j), at8(b0, j), at8(b1, j));
                    let (m0, m1, g) = (at8(m0, j), at8(m1, j), at8(g, j));
                    for l in 0..8 {
                        d[l] = quantise(field(a0[l], a1[l], b0[l], b1[l], m0[l], m1[l], g[l], v[l]));
                    }
                } else {
                    for l in 0..8 {
                        d[l] = quantise(v[l]);
                    }
                }
                j0 += 8;
                if j0 >= c1 {
                    break;
                }
            }
        } else {
            for j in c0..c1 {
                let v = if K > 1 { conv_v_cell::<K>(&k, &rows, j) } else { rows[0][j] };
                qd[j] = quantise(if fields_on { field(a0[j], a1[j], b0[j], b1[j], m0[j], m1[j], g[j], v) } else { v });
            }
        }
        qrow[0] = qrow[1];
        qrow[wl + 1] = qrow[wl];
    }
}

/// The 8 values of `x` from `j`.
#[inline(always)]
fn at8(x: &[f32], j: usize) -> [f32; 8] {
    x[j..j + 8].try_into().expect("8 cells")
}

/// The field value `v` in fixed point for the upsampling: clamped to [0, 2] (a NaN becomes
/// 0), times [`ONE`], rounded to nearest (ties even) with the 1.5 * 2^23 trick: branch-free,
/// so it vectorises (a plain `as` cast is scalar for its NaN / saturation rules).
#[inline(always)]
fn quantise(v: f32) -> i16 {
    #[allow(clippy::manual_clamp)] // max / min: a NaN becomes 0 (clamp keeps it)
    let c = v.max(0.0).min(2.0) * ONE as f32 + 12_582_912.0;
    (c.to_bits() as i32 - 0x4B40_0000) as i16
}
