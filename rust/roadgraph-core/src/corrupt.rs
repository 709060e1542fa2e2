//! Prediction-like corruption of road masks: turn a clean layout into what a segmentation
//! network predicts for it (a soft, ragged, gappy road probability map), seeded and batched.
//!
//! # The model
//! Every image is corrupted at half resolution (the *coarse prediction*: the mask seen at
//! `ceil(h/2) x ceil(w/2)` cells, each the road fraction of its 2 x 2 block), composed into a
//! probability field `P` there, and upsampled bilinearly (`align_corners=False`). The binary
//! output is `P >= 0.5`; the soft output is `P` clamped to `[0, 1]` (so thresholding the soft
//! output at 0.5 gives the binary output exactly). In order:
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
    fn from_p(p: f32) -> Self;
    fn from_mask(m: u8) -> Self;
}

impl Pixel for u8 {
    #[inline(always)]
    fn from_p(p: f32) -> u8 {
        (p >= 0.5) as u8
    }
    #[inline(always)]
    fn from_mask(m: u8) -> u8 {
        (m != 0) as u8
    }
}

impl Pixel for f32 {
    #[inline(always)]
    fn from_p(p: f32) -> f32 {
        p.clamp(0.0, 1.0)
    }
    #[inline(always)]
    fn from_mask(m: u8) -> f32 {
        (m != 0) as u8 as f32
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
        Ctx { p: *p, w, h, wl, hl, seed: seed ^ SALT, g, gmax: 1.0 + dist }
    }
}

/// Per-thread buffers, reused from image to image.
#[derive(Default)]
struct Scratch {
    /// The half-resolution soft mask, then the probability field.
    s: Vec<f32>,
    /// Blur temporary / the noise field.
    t: Vec<f32>,
    /// The one extra blur pass for a fractional blur.
    u: Vec<f32>,
    /// Half-resolution binary road (coverage >= 2 of 4).
    road: Vec<u8>,
    /// Indices of road cells.
    cells: Vec<u32>,
    /// Random grid values and lookup tables of the noise fields.
    f: GridScratch,
    /// One upsampled row of the vertical pass.
    vrow: Vec<f32>,
}

fn corrupt_one<T: Pixel>(ctx: &Ctx, sc: &mut Scratch, src: &[u8], index: u64, dst: &mut [T]) {
    let (w, h, wl, hl) = (ctx.w, ctx.h, ctx.wl, ctx.hl);
    let p = &ctx.p;
    let nl = wl * hl;
    let mut rng = Rng::for_sample(ctx.seed, index);
    sc.s.resize(nl, 0.0);
    sc.t.resize(nl, 0.0);
    sc.road.resize(nl, 0);
    let (area, trans) = downsample(src, w, h, wl, hl, &mut sc.s, &mut sc.road);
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
    if area > 0 && (p.bulges > 0.0 || p.gaps > 0.0) {
        sc.cells.clear();
        sc.cells.extend(sc.road.iter().enumerate().filter(|(_, &r)| r != 0).map(|(k, _)| k as u32));
    }
    if area > 0 && p.bulges > 0.0 {
        let k = poisson(&mut rng, (p.bulges * road_len_px / 100.0 * ctx.gmax) as f64, nl);
        for _ in 0..k {
            let c = sc.cells[rng.below(sc.cells.len() as u64) as usize] as usize;
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let (cx, cy) = centre(&sc.road, wl, hl, (c % wl) as f32, (c / wl) as f32, width);
            let ang = rng.f32() * std::f32::consts::TAU;
            let r = p.bulge_size * width * (0.5 + rng.f32());
            let (bx, by) = (cx + 0.5 * width * ang.cos(), cy + 0.5 * width * ang.sin());
            blob(&mut rng, &mut sc.s, wl, hl, bx, by, r, accept);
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
            blob(&mut rng, &mut sc.s, wl, hl, x, y, r, clear);
        }
    }
    if area > 0 && p.gaps > 0.0 {
        let k = poisson(&mut rng, (p.gaps * road_len_px / 100.0 * ctx.gmax) as f64, nl);
        let base = 0.5 * width * (1.0 + p.gap_length * p.gap_length).sqrt();
        for _ in 0..k {
            let c = sc.cells[rng.below(sc.cells.len() as u64) as usize] as usize;
            let accept = rng.f32() * ctx.gmax < ctx.g[c];
            let r = base * (0.8 + 0.4 * rng.f32());
            if accept {
                let (cx, cy) = centre(&sc.road, wl, hl, (c % wl) as f32, (c / wl) as f32, width);
                paint_cut(&mut sc.s, wl, hl, cx, cy, r);
            }
        }
    }

    // 3. blur.
    if p.blur > 0.0 {
        let q = p.blur * p.blur * 0.5; // each [1,2,1] pass at half resolution adds 2 px^2
        let passes = q.floor() as usize;
        let frac = q - passes as f32;
        for _ in 0..passes {
            blur121(&mut sc.s, &mut sc.t, wl, hl);
        }
        if frac > 1e-4 {
            sc.u.clear();
            sc.u.extend_from_slice(&sc.s);
            blur121(&mut sc.u, &mut sc.t, wl, hl);
            for (a, &b) in sc.s.iter_mut().zip(&sc.u) {
                *a += frac * (b - *a);
            }
        }
    }

    // 4. + 5. noise and missing fields into t, scaled by the distance factor.
    let field = p.noise > 0.0 || p.missing > 0.0;
    if field {
        sc.t.fill(0.0);
        sc.u.clear();
        sc.u.resize(nl, 0.0);
        if p.noise > 0.0 {
            let c = p.noise_scale * 0.5;
            add_grid_field(&mut rng, &mut sc.t, &mut sc.f, wl, hl, c, 0.6 * p.noise, false);
            add_grid_field(&mut rng, &mut sc.t, &mut sc.f, wl, hl, 4.0 * c, 0.4 * p.noise, false);
        }
        if p.missing > 0.0 {
            add_grid_field(&mut rng, &mut sc.u, &mut sc.f, wl, hl, MISSING_CELL * 0.5, -p.missing, true);
        }
        if p.noise > 0.0 {
            // noise acts on the boundary band only: weight 4 s (1 - s) (0 on background and
            // road centre, 1 at the edge), so it moves edges but never creates or deletes
            // road far from an edge; the missing field (in u) is added as is.
            for (((s, &t), &u), &g) in sc.s.iter_mut().zip(&sc.t).zip(&sc.u).zip(&ctx.g) {
                let b = 4.0 * *s * (1.0 - *s);
                *s += g * (t * b + u);
            }
        } else {
            for ((s, &u), &g) in sc.s.iter_mut().zip(&sc.u).zip(&ctx.g) {
                *s += g * u;
            }
        }
    }

    upsample(&sc.s, wl, hl, w, h, &mut sc.vrow, dst);
}

/// 2 x 2 block coverage (edge blocks replicate the last row / column): `s` = road fraction,
/// `road` = coverage >= 1/2. Returns (road cells, road/background transitions).
fn downsample(src: &[u8], w: usize, h: usize, wl: usize, hl: usize, s: &mut [f32], road: &mut [u8]) -> (usize, usize) {
    let mut area = 0usize;
    for i in 0..hl {
        let r0 = &src[2 * i * w..][..w];
        let r1 = &src[(2 * i + 1).min(h - 1) * w..][..w];
        let srow = &mut s[i * wl..][..wl];
        let rrow = &mut road[i * wl..][..wl];
        for j in 0..wl {
            let (x0, x1) = (2 * j, (2 * j + 1).min(w - 1));
            let c = (r0[x0] != 0) as u8 + (r0[x1] != 0) as u8 + (r1[x0] != 0) as u8 + (r1[x1] != 0) as u8;
            srow[j] = c as f32 * 0.25;
            rrow[j] = (c >= 2) as u8;
        }
        area += rrow.iter().map(|&r| r as usize).sum::<usize>();
    }
    let mut trans = 0usize;
    for i in 0..hl {
        let row = &road[i * wl..][..wl];
        trans += row.windows(2).map(|p| (p[0] != p[1]) as usize).sum::<usize>();
        if i + 1 < hl {
            let next = &road[(i + 1) * wl..][..wl];
            trans += row.iter().zip(next).map(|(a, b)| (a != b) as usize).sum::<usize>();
        }
    }
    (area, trans)
}

/// One separable `[1, 2, 1] / 4` pass (edges replicated), `t` as the temporary.
fn blur121(s: &mut [f32], t: &mut [f32], wl: usize, hl: usize) {
    for i in 0..hl {
        let row = &s[i * wl..][..wl];
        let out = &mut t[i * wl..][..wl];
        if wl == 1 {
            out[0] = row[0];
            continue;
        }
        out[0] = 0.75 * row[0] + 0.25 * row[1];
        for j in 1..wl - 1 {
            out[j] = 0.25 * (row[j - 1] + row[j + 1]) + 0.5 * row[j];
        }
        out[wl - 1] = 0.25 * row[wl - 2] + 0.75 * row[wl - 1];
    }
    for i in 0..hl {
        let (up, dn) = (i.saturating_sub(1), (i + 1).min(hl - 1));
        let (a, b, c) = (&t[up * wl..][..wl], &t[i * wl..][..wl], &t[dn * wl..][..wl]);
        let out = &mut s[i * wl..][..wl];
        for j in 0..wl {
            out[j] = 0.25 * (a[j] + c[j]) + 0.5 * b[j];
        }
    }
}

/// Buffers of [`add_grid_field`].
#[derive(Default)]
struct GridScratch {
    grid: Vec<f32>,
    gx: Vec<u32>,
    tx: Vec<f32>,
    grow: Vec<f32>,
}

/// Add `amp * F` to `dst`, `F` a bilinearly interpolated random grid of `cell` cells
/// (half-resolution units) with a random phase: uniform in [-1, 1], or with `unit` the square
/// of a uniform in [0, 1] (mostly small, sometimes near 1).
#[allow(clippy::too_many_arguments)]
fn add_grid_field(rng: &mut Rng, dst: &mut [f32], sc: &mut GridScratch, wl: usize, hl: usize, cell: f32, amp: f32, unit: bool) {
    let inv = 1.0 / cell.max(1.0);
    let nx = (wl as f32 * inv).floor() as usize + 3;
    let ny = (hl as f32 * inv).floor() as usize + 3;
    let (ox, oy) = (rng.f32(), rng.f32());
    sc.grid.clear();
    let mut k = 0;
    while k < nx * ny {
        let mut bits = rng.next_u64();
        for _ in 0..4 {
            let u = (bits & 0xffff) as f32 * (1.0 / 65535.0);
            sc.grid.push(if unit { u * u } else { 2.0 * u - 1.0 });
            bits >>= 16;
        }
        k += 4;
    }
    sc.gx.clear();
    sc.tx.clear();
    for j in 0..wl {
        let x = (j as f32 + 0.5) * inv + ox;
        let ix = (x as usize).min(nx - 2);
        sc.gx.push(ix as u32);
        sc.tx.push(x - ix as f32);
    }
    sc.grow.resize(nx, 0.0);
    for i in 0..hl {
        let y = (i as f32 + 0.5) * inv + oy;
        let iy = (y as usize).min(ny - 2);
        let ty = y - iy as f32;
        let (g0, g1) = (&sc.grid[iy * nx..][..nx], &sc.grid[(iy + 1) * nx..][..nx]);
        for ((r, &a), &b) in sc.grow.iter_mut().zip(g0).zip(g1) {
            *r = amp * (a + ty * (b - a));
        }
        let out = &mut dst[i * wl..][..wl];
        for ((o, &ix), &tx) in out.iter_mut().zip(&sc.gx).zip(&sc.tx) {
            let (a, b) = (sc.grow[ix as usize], sc.grow[ix as usize + 1]);
            *o += a + tx * (b - a);
        }
    }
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
fn centre(road: &[u8], wl: usize, hl: usize, mut cx: f32, mut cy: f32, r: f32) -> (f32, f32) {
    let r2 = r * r;
    for _ in 0..2 {
        let (x0, x1) = ((cx - r).floor().max(0.0) as usize, ((cx + r).ceil() as usize).min(wl - 1));
        let (y0, y1) = ((cy - r).floor().max(0.0) as usize, ((cy + r).ceil() as usize).min(hl - 1));
        let (mut sx, mut sy, mut n) = (0.0f32, 0.0f32, 0u32);
        for y in y0..=y1 {
            let dy = y as f32 - cy;
            for x in x0..=x1 {
                let dx = x as f32 - cx;
                if road[y * wl + x] != 0 && dx * dx + dy * dy <= r2 {
                    sx += x as f32;
                    sy += y as f32;
                    n += 1;
                }
            }
        }
        if n == 0 {
            break;
        }
        cx = sx / n as f32;
        cy = sy / n as f32;
    }
    (cx, cy)
}

/// No road cell within `r` of `(x, y)`.
fn area_clear(road: &[u8], wl: usize, hl: usize, x: f32, y: f32, r: f32) -> bool {
    let (x0, x1) = ((x - r).floor().max(0.0) as usize, ((x + r).ceil().max(0.0) as usize).min(wl - 1));
    let (y0, y1) = ((y - r).floor().max(0.0) as usize, ((y + r).ceil().max(0.0) as usize).min(hl - 1));
    let r2 = r * r;
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        for xx in x0..=x1 {
            let dx = xx as f32 - x;
            if road[yy * wl + xx] != 0 && dx * dx + dy * dy <= r2 {
                return false;
            }
        }
    }
    true
}

/// Bounding box (inclusive) of a disc of radius `r` around `(x, y)`, clipped; None if outside.
fn bbox(wl: usize, hl: usize, x: f32, y: f32, r: f32) -> Option<(usize, usize, usize, usize)> {
    let (x0, x1, y0, y1) = ((x - r).floor(), (x + r).ceil(), (y - r).floor(), (y + r).ceil());
    if x1 < 0.0 || y1 < 0.0 || x0 > (wl - 1) as f32 || y0 > (hl - 1) as f32 {
        return None;
    }
    Some((x0.max(0.0) as usize, (x1 as usize).min(wl - 1), y0.max(0.0) as usize, (y1 as usize).min(hl - 1)))
}

/// An irregular blob of mean radius `r` around `(x, y)`, `s = max(s, blob)`: an ellipse and
/// two smaller lobes offset from it (each up to 2:1, randomly rotated). With `draw` false the
/// same random numbers are drawn and nothing is painted.
#[allow(clippy::too_many_arguments)]
fn blob(rng: &mut Rng, s: &mut [f32], wl: usize, hl: usize, x: f32, y: f32, r: f32, draw: bool) {
    for k in 0..3 {
        let (ang, off, rr) = if k == 0 {
            (0.0, 0.0, 0.8 * r)
        } else {
            (rng.f32() * std::f32::consts::TAU, 0.7 * r * rng.f32(), r * (0.35 + 0.3 * rng.f32()))
        };
        let (aspect, rot) = (1.0 + rng.f32(), rng.f32() * std::f32::consts::PI);
        if draw {
            paint_max(s, wl, hl, x + off * ang.cos(), y + off * ang.sin(), rr, aspect, rot);
        }
    }
}

/// `s = max(s, v)`, `v` an ellipse of mean radius `r` (axes `r * sqrt(aspect)`,
/// `r / sqrt(aspect)`, rotated by `rot`) with a one-cell soft edge.
#[allow(clippy::too_many_arguments)]
fn paint_max(s: &mut [f32], wl: usize, hl: usize, x: f32, y: f32, r: f32, aspect: f32, rot: f32) {
    let q = aspect.sqrt();
    let (a, b) = (r * q, r / q);
    let Some((x0, x1, y0, y1)) = bbox(wl, hl, x, y, a + 1.0) else { return };
    let (cs, sn) = (rot.cos(), rot.sin());
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        for xx in x0..=x1 {
            let dx = xx as f32 - x;
            let (u, v) = ((dx * cs + dy * sn) / a, (dy * cs - dx * sn) / b);
            let v = (r * (1.0 - (u * u + v * v).sqrt()) + 0.5).clamp(0.0, 1.0);
            let c = &mut s[yy * wl + xx];
            *c = c.max(v);
        }
    }
}

/// `s *= 1 - v`, `v` a disc of radius `r` with a one-cell soft edge.
fn paint_cut(s: &mut [f32], wl: usize, hl: usize, x: f32, y: f32, r: f32) {
    let Some((x0, x1, y0, y1)) = bbox(wl, hl, x, y, r + 1.0) else { return };
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        for xx in x0..=x1 {
            let dx = xx as f32 - x;
            let keep = ((dx * dx + dy * dy).sqrt() - r + 0.5).clamp(0.0, 1.0);
            s[yy * wl + xx] *= keep;
        }
    }
}

/// Bilinear 2x upsampling (`align_corners=False`, edges replicated) of the half-resolution
/// field into the `(h, w)` output.
fn upsample<T: Pixel>(s: &[f32], wl: usize, hl: usize, w: usize, h: usize, vrow: &mut Vec<f32>, dst: &mut [T]) {
    vrow.resize(wl, 0.0);
    for y in 0..h {
        let i = y / 2;
        let ni = if y % 2 == 0 { i.saturating_sub(1) } else { (i + 1).min(hl - 1) };
        let (a, b) = (&s[i * wl..][..wl], &s[ni * wl..][..wl]);
        for ((v, &a), &b) in vrow.iter_mut().zip(a).zip(b) {
            *v = 0.75 * a + 0.25 * b;
        }
        let out = &mut dst[y * w..][..w];
        for (x, o) in out.iter_mut().enumerate() {
            let j = x / 2;
            let nj = if x % 2 == 0 { j.saturating_sub(1) } else { (j + 1).min(wl - 1) };
            *o = T::from_p(0.75 * vrow[j] + 0.25 * vrow[nj]);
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
