//! The width stage: what real networks do to a road's width, applied to the full-resolution
//! mask before the prediction stage ([`super::pipeline`]), which then sees a mask of another
//! width (and estimates its sizes from it). In order, each step only when its parameter asks:
//!
//! 1. **merge** ([`CorruptParams::merge`]): a closing by a disc of radius `merge / 2` road
//!    widths, so roads whose edges are closer than `merge` widths become one blob;
//! 2. **width** ([`CorruptParams::width`], `width_jitter`, `width_noise`, `width_scale`): the
//!    road edges move by `r(x) = (f - 1) W / 2 + width_noise W N(x)` px (`f` the image's width
//!    factor, uniform in `width * (1 +- width_jitter)`; `W` the input road width; `N` a smooth
//!    random field in `[-1, 1]` with cells of `width_scale W` px): a pixel is road where its
//!    signed distance to the road edge is below `r(x)` (exact Euclidean distances). Widening
//!    gives blobby borders, thinning breaks a road where `-r` exceeds its half width;
//! 3. **blocks** ([`CorruptParams::block`]): the mask re-drawn on a grid of square cells
//!    (each image's cell uniform in `block * (1 +- 1/3)` px, rounded; random phase), a cell
//!    road where at least half of its pixels are: a coarse patch prediction.
//!
//! `W` is estimated as in the prediction stage, `8 A / (pi T)` (`A` road pixels, `T`
//! road/background transitions), here at full resolution. The stage has its own generator,
//! [`SplitMix64::for_sample`]`(seed ^ SALT ^ RESHAPE_SALT, index)`, so it never shifts the
//! prediction stage's draws: parameters that leave the width stage off give exactly the
//! output they gave before it existed.

use super::field::Field;
use super::params::CorruptParams;
use crate::rng::SplitMix64;

/// Mixed into the (already salted) seed for the width stage's generator.
pub(super) const RESHAPE_SALT: u64 = 0x71d7_4b1d_0e5e_ed11;

/// Buffers of the width stage, reused from image to image.
#[derive(Default)]
pub(super) struct Reshaped {
    /// The reshaped 0/1 mask.
    pub(super) out: Vec<u8>,
    /// A second mask (the dilated one of the closing).
    tmp: Vec<u8>,
    /// Squared distances (capped), and the 1-D envelope buffers.
    d: Vec<f32>,
    f: Vec<f32>,
    v: Vec<usize>,
    z: Vec<f32>,
    /// Column distances and one padded row of their squares (the windowed pass).
    g: Vec<u16>,
    g2: Vec<u16>,
    best: Vec<u16>,
    /// The edge offset per pixel (+ 0.5).
    lim: Vec<f32>,
    field: Field,
}

/// Road width (px) of a 0/1 mask: `8 A / (pi T)`, clamped to `[1, min(w, h)]`; `None` for an
/// empty mask.
#[inline(always)]
pub(super) fn road_width(m: &[u8], w: usize, h: usize) -> Option<f32> {
    // (0/1 values: sums of bytes and of xors, per row in u32, so it vectorises)
    let mut area = 0u64;
    let mut trans = 0u64;
    for y in 0..h {
        let row = &m[y * w..][..w];
        area += row.iter().map(|&v| v as u32).sum::<u32>() as u64;
        trans += row.iter().zip(&row[1..]).map(|(&a, &b)| (a ^ b) as u32).sum::<u32>() as u64;
        if y > 0 {
            let up = &m[(y - 1) * w..][..w];
            trans += row.iter().zip(up).map(|(&a, &b)| (a ^ b) as u32).sum::<u32>() as u64;
        }
    }
    if area == 0 {
        return None;
    }
    let side = w.min(h) as f32;
    if trans == 0 {
        return Some(side);
    }
    Some((8.0 * area as f32 / (std::f32::consts::PI * trans as f32)).clamp(1.0, side))
}

/// Largest cap (px) for which the row pass is a windowed minimum (`2 cap + 1` taps, which
/// vectorise); larger caps use the lower envelope of parabolas (linear in the row length).
const WINDOW_CAP: f32 = 24.0;

/// A distance in px as the column pass of [`distances`] counts it: 16-bit integers for the
/// windowed pass, `f32` for the lower envelope.
trait ColumnDistance: Copy {
    /// One pixel more: `self + 1`.
    fn step(self) -> Self;
    /// The smaller of `self` and `other`.
    fn least(self, other: Self) -> Self;
    /// `self` off the target, 0 on it (`on`: the pixel equals the target).
    fn unless(self, on: bool) -> Self;
}

impl ColumnDistance for u16 {
    #[inline(always)]
    fn step(self) -> Self {
        self + 1
    }
    #[inline(always)]
    fn least(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn unless(self, on: bool) -> Self {
        // a product, not a branch, so that the pass vectorises
        self * (!on) as u16
    }
}

impl ColumnDistance for f32 {
    #[inline(always)]
    fn step(self) -> Self {
        self + 1.0
    }
    #[inline(always)]
    fn least(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn unless(self, on: bool) -> Self {
        if on {
            0.0
        } else {
            self
        }
    }
}

/// 1-D distances (px) down the columns, then up, from every pixel to the nearest pixel of `m`
/// equal to `target` in its column, at most `cap`, into `g` (`w * h`, resized).
#[inline(always)]
fn column_distances<T: ColumnDistance>(m: &[u8], w: usize, h: usize, target: u8, cap: T, g: &mut Vec<T>) {
    g.clear();
    g.resize(w * h, cap);
    for y in 0..h {
        let (above, rest) = g.split_at_mut(y * w);
        let row = &mut rest[..w];
        let mrow = &m[y * w..][..w];
        if y == 0 {
            for (o, &mv) in row.iter_mut().zip(mrow) {
                *o = cap.unless(mv == target);
            }
        } else {
            let prev = &above[(y - 1) * w..][..w];
            for ((o, &mv), &p) in row.iter_mut().zip(mrow).zip(prev) {
                *o = p.step().least(cap).unless(mv == target);
            }
        }
    }
    for y in (0..h.saturating_sub(1)).rev() {
        let (head, below) = g.split_at_mut((y + 1) * w);
        let row = &mut head[y * w..];
        for (o, &b) in row.iter_mut().zip(&below[..w]) {
            *o = (*o).least(b.step());
        }
    }
}

/// [`distances`] for `cap <= WINDOW_CAP`, in 16-bit integers (squares at most `2 cap^2`).
#[inline(always)]
fn distances_windowed(m: &[u8], w: usize, h: usize, target: u8, cap: u16, rs: &mut Reshaped) {
    let Reshaped { d, g, g2, best, .. } = rs;
    column_distances(m, w, h, target, cap, g);
    let r = cap as usize;
    let cap2 = cap * cap;
    g2.clear();
    g2.resize(w + 2 * r, cap2);
    d.clear();
    d.resize(w * h, cap2 as f32);
    best.clear();
    best.resize(w, 0);
    for y in 0..h {
        let grow = &g[y * w..][..w];
        if grow.iter().all(|&v| v >= cap) {
            continue;
        }
        for (o, &v) in g2[r..r + w].iter_mut().zip(grow) {
            *o = v * v;
        }
        best.copy_from_slice(&g2[r..r + w]);
        for dx in 1..=r {
            let dd = (dx * dx) as u16;
            let (left, right) = (&g2[r - dx..r - dx + w], &g2[r + dx..r + dx + w]);
            for ((o, &a), &b) in best.iter_mut().zip(left).zip(right) {
                *o = (*o).min(a.min(b) + dd);
            }
        }
        for (o, &b) in d[y * w..][..w].iter_mut().zip(best.iter()) {
            *o = b.min(cap2) as f32;
        }
    }
}

/// Squared Euclidean distances (px^2, between pixel centres) from every pixel to the nearest
/// pixel of `m` equal to `target`, exact below `cap^2` and `cap^2` elsewhere (`cap` a whole
/// number of px): 1-D distances down the columns, then along each row the minimum over
/// `q` of `(x - q)^2 + g(q)^2`, by a window of `cap` px each side in integers (or, for large
/// caps, the Felzenszwalb-Huttenlocher lower envelope).
#[inline(always)]
fn distances(m: &[u8], w: usize, h: usize, target: u8, cap: f32, rs: &mut Reshaped) {
    if cap <= WINDOW_CAP {
        distances_windowed(m, w, h, target, cap as u16, rs);
        return;
    }
    let Reshaped { d, f, v, z, .. } = rs;
    column_distances(m, w, h, target, cap, d);
    let cap2 = cap * cap;
    f.resize(w, 0.0);
    v.resize(w, 0);
    z.resize(w + 1, 0.0);
    for y in 0..h {
        let row = &mut d[y * w..][..w];
        if row.iter().all(|&g| g >= cap) {
            row.fill(cap2);
            continue;
        }
        for (fx, &g) in f.iter_mut().zip(row.iter()) {
            *fx = g * g;
        }
        let mut k = 0usize;
        v[0] = 0;
        z[0] = f32::NEG_INFINITY;
        z[1] = f32::INFINITY;
        for q in 1..w {
            let qf = q as f32;
            let s = loop {
                // z[0] = -inf: the loop ends at k = 0 at the latest
                let pf = v[k] as f32;
                let s = ((f[q] + qf * qf) - (f[v[k]] + pf * pf)) / (2.0 * (qf - pf));
                if s > z[k] {
                    break s;
                }
                k -= 1;
            };
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f32::INFINITY;
        }
        k = 0;
        for (q, out) in row.iter_mut().enumerate() {
            let qf = q as f32;
            while z[k + 1] < qf {
                k += 1;
            }
            let dq = qf - v[k] as f32;
            *out = (dq * dq + f[v[k]]).min(cap2);
        }
    }
}

/// Dilate the 0/1 mask `m` by `r` px (pixels whose centre lies within `r + 0.5` of a road
/// pixel's centre) into `out`.
#[inline(always)]
fn dilate(m: &[u8], w: usize, h: usize, r: f32, rs: &mut Reshaped, out: &mut Vec<u8>) {
    let lim = r + 0.5;
    distances(m, w, h, 1, lim.ceil() + 2.0, rs);
    out.clear();
    out.extend(rs.d.iter().map(|&d2| (d2 < lim * lim) as u8));
}

/// Run the width stage on `src` (road = nonzero) into `rs.out` (0/1), as image `index` of
/// the (salted) `seed`; with `avx2` the AVX2 build of the same code (the same results: the
/// float work is element-wise, without FMA).
#[allow(clippy::too_many_arguments)]
pub(super) fn reshape(p: &CorruptParams, w: usize, h: usize, seed: u64, index: u64, src: &[u8], rs: &mut Reshaped, avx2: bool) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller checked that the CPU supports AVX2.
        unsafe { reshape_avx2(p, w, h, seed, index, src, rs) };
        return;
    }
    let _ = avx2;
    reshape_impl(p, w, h, seed, index, src, rs);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn reshape_avx2(p: &CorruptParams, w: usize, h: usize, seed: u64, index: u64, src: &[u8], rs: &mut Reshaped) {
    reshape_impl(p, w, h, seed, index, src, rs);
}

#[inline(always)]
fn reshape_impl(p: &CorruptParams, w: usize, h: usize, seed: u64, index: u64, src: &[u8], rs: &mut Reshaped) {
    let mut out = std::mem::take(&mut rs.out);
    out.clear();
    out.extend(src.iter().map(|&v| (v != 0) as u8));
    let mut rng = SplitMix64::for_sample(seed ^ RESHAPE_SALT, index);
    let jitter = rng.sym();
    let (phx, phy) = (rng.f32(), rng.f32());
    let bj = rng.sym();
    let Some(width) = road_width(&out, w, h) else {
        rs.out = out;
        return;
    };

    // 1. merge: a closing by a disc of radius merge * W / 2
    if p.merge > 0.0 {
        let r = 0.5 * p.merge * width;
        let mut tmp = std::mem::take(&mut rs.tmp);
        dilate(&out, w, h, r, rs, &mut tmp);
        // erode the dilated mask: keep pixels farther than r + 0.5 from its background
        let lim = r + 0.5;
        distances(&tmp, w, h, 0, lim.ceil() + 2.0, rs);
        for ((o, &t), &d2) in out.iter_mut().zip(&tmp).zip(&rs.d) {
            *o |= (t != 0 && d2 >= lim * lim) as u8;
        }
        rs.tmp = tmp;
    }

    // 2. width: move the edges by r(x)
    let f = p.width * (1.0 + p.width_jitter * jitter);
    let r0 = 0.5 * (f - 1.0) * width;
    let amp = p.width_noise * width;
    if r0 != 0.0 || amp > 0.0 {
        if amp > 0.0 {
            rs.field.make(&mut rng, w, h, (p.width_scale * width).max(1.0), amp, false, false);
        }
        let (rmax, rmin) = (r0 + amp, r0 - amp);
        // the edge offset per pixel, + 0.5 (pixel centres): a pixel is road where its signed
        // distance to the edge is below it
        let mut lim = std::mem::take(&mut rs.lim);
        lim.clear();
        lim.resize(w * h, r0 + 0.5);
        if amp > 0.0 {
            for y in 0..h {
                let (a, b, t) = rs.field.rows(y, w);
                for ((l, &a), &b) in lim[y * w..][..w].iter_mut().zip(&a[..w]).zip(&b[..w]) {
                    *l = r0 + 0.5 + (a + t * (b - a));
                }
            }
        }
        let mut grown = std::mem::take(&mut rs.tmp);
        grown.clear();
        grown.resize(w * h, 0);
        if rmax > 0.0 {
            // background pixels within r(x) + 0.5 of the road become road
            distances(&out, w, h, 1, (rmax + 0.5).ceil() + 2.0, rs);
            for (((g, &o), &d2), &l) in grown.iter_mut().zip(&out).zip(&rs.d).zip(&lim) {
                *g = (o == 0 && l > 0.0 && d2 < l * l) as u8;
            }
        }
        if rmin < 0.0 {
            // road pixels within 0.5 - r(x) of the background become background
            distances(&out, w, h, 0, (0.5 - rmin).ceil() + 2.0, rs);
            for (((g, &o), &d2), &l) in grown.iter_mut().zip(&out).zip(&rs.d).zip(&lim) {
                let keep = 1.0 - l;
                *g |= (o != 0 && (keep <= 0.0 || d2 >= keep * keep)) as u8;
            }
        } else {
            for (g, &o) in grown.iter_mut().zip(&out) {
                *g |= o;
            }
        }
        rs.lim = lim;
        std::mem::swap(&mut out, &mut grown);
        rs.tmp = grown;
    }

    // 3. blocks: a cell is road where at least half of it is
    let b = (p.block * (1.0 + bj / 3.0)).round() as usize;
    if p.block >= 2.0 && b >= 2 {
        let (ox, oy) = ((phx * b as f32) as usize % b, (phy * b as f32) as usize % b);
        let cols: Vec<(usize, usize)> = cells(w, b, ox);
        let mut y0 = 0;
        while y0 < h {
            let y1 = if y0 == 0 { (b - oy).min(h) } else { (y0 + b).min(h) };
            for &(x0, x1) in &cols {
                let mut n = 0usize;
                for y in y0..y1 {
                    n += out[y * w + x0..y * w + x1].iter().map(|&v| v as usize).sum::<usize>();
                }
                let v = (2 * n >= (y1 - y0) * (x1 - x0)) as u8;
                for y in y0..y1 {
                    out[y * w + x0..y * w + x1].fill(v);
                }
            }
            y0 = y1;
        }
    }
    rs.out = out;
}

/// The `[x0, x1)` cells of `b` px covering `0..n`, the first one `b - o` px wide.
fn cells(n: usize, b: usize, o: usize) -> Vec<(usize, usize)> {
    let mut v = Vec::with_capacity(n / b + 2);
    let mut x0 = 0;
    while x0 < n {
        let x1 = if x0 == 0 { (b - o).min(n) } else { (x0 + b).min(n) };
        v.push((x0, x1));
        x0 = x1;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force squared distances to the nearest `target` pixel, capped at `cap^2`.
    fn brute(m: &[u8], w: usize, h: usize, target: u8, cap: f32) -> Vec<f32> {
        let mut out = vec![cap * cap; w * h];
        for y in 0..h {
            for x in 0..w {
                for yy in 0..h {
                    for xx in 0..w {
                        if m[yy * w + xx] == target {
                            let d = ((x as f32 - xx as f32).powi(2) + (y as f32 - yy as f32).powi(2)).min(cap * cap);
                            out[y * w + x] = out[y * w + x].min(d);
                        }
                    }
                }
            }
        }
        out
    }

    #[test]
    fn distances_are_exact_below_the_cap() {
        let (w, h) = (37, 29);
        let mut s = 12345u64;
        let m: Vec<u8> = (0..w * h)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s.is_multiple_of(23) as u8
            })
            .collect();
        let mut rs = Reshaped::default();
        for cap in [3.0f32, 7.0, 24.0, 30.0] {
            for target in [0u8, 1] {
                distances(&m, w, h, target, cap, &mut rs);
                assert_eq!(rs.d, brute(&m, w, h, target, cap), "cap {cap} target {target}");
            }
        }
    }

    #[test]
    fn off_is_a_copy_and_widths_move() {
        let (w, h) = (64, 64);
        let mut m = vec![0u8; w * h];
        for y in 0..h {
            for x in 28..36 {
                m[y * w + x] = 255;
            }
        }
        let mut rs = Reshaped::default();
        reshape(&CorruptParams::NONE, w, h, 1, 0, &m, &mut rs, false);
        assert!(rs.out.iter().zip(&m).all(|(o, i)| *o == (*i != 0) as u8));
        let wide = CorruptParams { width: 2.0, ..CorruptParams::NONE };
        reshape(&wide, w, h, 1, 0, &m, &mut rs, false);
        let n: usize = rs.out.iter().map(|&v| v as usize).sum();
        assert!(n > 2 * 8 * h - 2 * h && n < 3 * 8 * h, "{n}");
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let p = CorruptParams { width: 2.5, width_noise: 0.4, merge: 2.0, block: 6.0, ..CorruptParams::NONE };
            reshape(&p, w, h, 3, 7, &m, &mut rs, false);
            let plain = rs.out.clone();
            reshape(&p, w, h, 3, 7, &m, &mut rs, true);
            assert_eq!(plain, rs.out);
        }
    }
}
