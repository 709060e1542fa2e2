//! The random events painted into the half-resolution soft mask: where they fall (road cells,
//! centre lines, clear background, Poisson counts) and what they paint (blobs, cuts).

use crate::rng::SplitMix64;

/// A uniformly random road cell (`area` > 0 of them, counted per row in `rowcount`; `bits`
/// the road as bit rows of `ww` words): the `r`-th road cell in row-major order, `r` uniform.
#[inline(always)]
pub(super) fn pick_road_cell(rng: &mut SplitMix64, bits: &[u64], ww: usize, rowcount: &[u32], wl: usize, area: usize) -> usize {
    let mut r = rng.below(area as u64) as u32;
    for (i, &c) in rowcount.iter().enumerate() {
        if r < c {
            for (k, &word) in bits[i * ww..][..ww].iter().enumerate() {
                let n = word.count_ones();
                if r < n {
                    // drop the r lowest set bits; the next one is the cell
                    let mut v = word;
                    for _ in 0..r {
                        v &= v - 1;
                    }
                    return i * wl + 64 * k + v.trailing_zeros() as usize;
                }
                r -= n;
            }
        }
        r -= c;
    }
    0
}

/// Poisson-distributed count with mean `lam`, at most `cap`.
pub(super) fn poisson(rng: &mut SplitMix64, lam: f64, cap: usize) -> usize {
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

/// Two mean-shift steps towards the centre line: the centroid of road cells within `r`
/// ([`centre_scan`]'s result, from the bit rows `bits` of `ww` words: per row the cells within
/// `r` are one run of columns, whose road cells are counted and summed by popcounts). The
/// sums are integers; below 2^24 the scan's f32 sums are exact, so both agree bit for bit,
/// and larger sums (huge images) take the scan.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn centre(road: &[u8], bits: &[u64], ww: usize, wl: usize, hl: usize, x: f32, y: f32, r: f32) -> (f32, f32) {
    let r2 = r * r;
    let (mut cx, mut cy) = (x, y);
    for _ in 0..2 {
        let Some((x0, x1, y0, y1)) = bbox(wl, hl, cx, cy, r) else { break };
        let (mut sx, mut sy, mut n) = (0u64, 0u64, 0u64);
        // the nearest column to cx: where (x - cx)^2 is least, so the run (if any) holds it
        let m = (cx.round().max(0.0) as usize).clamp(x0, x1);
        for yy in y0..=y1 {
            let dy = yy as f32 - cy;
            let inside = |x: usize| {
                let dx = x as f32 - cx;
                dx * dx + dy * dy <= r2
            };
            if !inside(m) {
                continue;
            }
            // the run [a, b] around m: from the exact disc estimate, then corrected with the
            // very test of the scan (monotone in |x - cx|)
            let half = (r2 - dy * dy).max(0.0).sqrt();
            let mut a = ((cx - half).ceil().max(x0 as f32) as usize).min(m);
            while a > x0 && inside(a - 1) {
                a -= 1;
            }
            while !inside(a) {
                a += 1;
            }
            let mut b = ((cx + half).floor().max(0.0) as usize).clamp(m, x1);
            while b < x1 && inside(b + 1) {
                b += 1;
            }
            while !inside(b) {
                b -= 1;
            }
            let (c, s) = count_sum(&bits[yy * ww..][..ww], a, b);
            sx += s;
            sy += c * yy as u64;
            n += c;
        }
        const EXACT: u64 = 1 << 24;
        if sx > EXACT || sy > EXACT || n > EXACT {
            return centre_scan(road, wl, hl, x, y, r);
        }
        if n == 0 {
            break;
        }
        cx = sx as f32 / n as f32;
        cy = sy as f32 / n as f32;
    }
    (cx, cy)
}

/// The number and the sum of the indices of the set bits `a..=b` of the bit row `row`.
#[inline(always)]
pub(super) fn count_sum(row: &[u64], a: usize, b: usize) -> (u64, u64) {
    const M: [u64; 6] = [
        0xAAAA_AAAA_AAAA_AAAA,
        0xCCCC_CCCC_CCCC_CCCC,
        0xF0F0_F0F0_F0F0_F0F0,
        0xFF00_FF00_FF00_FF00,
        0xFFFF_0000_FFFF_0000,
        0xFFFF_FFFF_0000_0000,
    ];
    let (wa, wb) = (a / 64, b / 64);
    let (mut c, mut s) = (0u64, 0u64);
    for (k, &word) in row[wa..=wb].iter().enumerate() {
        let mut v = word;
        if k == 0 {
            v &= u64::MAX << (a % 64);
        }
        if wa + k == wb {
            v &= u64::MAX >> (63 - b % 64);
        }
        let pc = v.count_ones() as u64;
        c += pc;
        s += pc * 64 * (wa + k) as u64;
        if v.wrapping_add(v & v.wrapping_neg()) & v == 0 {
            // one run of set bits (or none), the usual case across a road: an arithmetic series
            s += pc * v.trailing_zeros() as u64 + pc * pc.saturating_sub(1) / 2;
            continue;
        }
        for (t, &mask) in M.iter().enumerate() {
            s += ((v & mask).count_ones() as u64) << t;
        }
    }
    (c, s)
}

/// [`centre`] by scanning every cell of the box (in f32).
#[inline(always)]
pub(super) fn centre_scan(road: &[u8], wl: usize, hl: usize, mut cx: f32, mut cy: f32, r: f32) -> (f32, f32) {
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

/// No road cell within `r` of `(x, y)`: `bits` is the road as bit rows of `ww` words.
#[inline(always)]
pub(super) fn area_clear(bits: &[u64], ww: usize, wl: usize, hl: usize, x: f32, y: f32, r: f32) -> bool {
    let Some((_, _, y0, y1)) = bbox(wl, hl, x, y, r) else { return true };
    for yy in y0..=y1 {
        let dy = yy as f32 - y;
        let half = (r * r - dy * dy).max(0.0).sqrt();
        let (xa, xb) = ((x - half).ceil().max(0.0), (x + half).floor().min((wl - 1) as f32));
        if xa <= xb && any_bit(&bits[yy * ww..][..ww], xa as usize, xb as usize) {
            return false;
        }
    }
    true
}

/// Whether any of bits `a..=b` of the bit row `row` is set.
#[inline(always)]
pub(super) fn any_bit(row: &[u64], a: usize, b: usize) -> bool {
    let (wa, wb) = (a / 64, b / 64);
    let (lo, hi) = (u64::MAX << (a % 64), u64::MAX >> (63 - b % 64));
    if wa == wb {
        return row[wa] & lo & hi != 0;
    }
    row[wa] & lo != 0 || row[wa + 1..wb].iter().any(|&v| v != 0) || row[wb] & hi != 0
}

/// Bounding box (inclusive) of a disc of radius `r` around `(x, y)`, clipped; None if outside.
#[inline(always)]
pub(super) fn bbox(wl: usize, hl: usize, x: f32, y: f32, r: f32) -> Option<(usize, usize, usize, usize)> {
    let (x0, x1, y0, y1) = ((x - r).floor(), (x + r).ceil(), (y - r).floor(), (y + r).ceil());
    if !(x1 >= 0.0 && y1 >= 0.0 && x0 <= (wl - 1) as f32 && y0 <= (hl - 1) as f32) {
        return None;
    }
    Some((x0.max(0.0) as usize, (x1 as usize).min(wl - 1), y0.max(0.0) as usize, (y1 as usize).min(hl - 1)))
}

/// A random direction `(cos, sin)`, one of 256 (a table: no trigonometry per event).
#[inline(always)]
pub(super) fn direction(rng: &mut SplitMix64) -> (f32, f32) {
    static DIRS: std::sync::OnceLock<[(f32, f32); 256]> = std::sync::OnceLock::new();
    let dirs = DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = (k as f64 + 0.5) * std::f64::consts::TAU / 256.0;
            (a.cos() as f32, a.sin() as f32)
        })
    });
    dirs[(rng.next_u64() >> 56) as usize]
}

/// The half-resolution soft mask being painted (`wl` x `hl`, row-major) and, per row, the
/// column span `[lo, hi)` painted so far.
pub(super) struct Soft<'a> {
    pub s: &'a mut [f32],
    pub span: &'a mut [(usize, usize)],
    pub wl: usize,
    pub hl: usize,
}

/// An irregular blob of mean radius `r` around `(x, y)`, `s = max(s, blob)`: an ellipse and
/// two smaller lobes offset from it (each up to 2:1, randomly rotated). With `draw` false the
/// same random numbers are drawn and nothing is painted.
#[inline(always)]
pub(super) fn blob(rng: &mut SplitMix64, soft: &mut Soft<'_>, x: f32, y: f32, r: f32, draw: bool) {
    for k in 0..3 {
        let ((ac, as_), off, rr) =
            if k == 0 { ((1.0, 0.0), 0.0, 0.8 * r) } else { (direction(rng), 0.7 * r * rng.f32(), r * (0.35 + 0.3 * rng.f32())) };
        let (aspect, rot) = (1.0 + rng.f32(), direction(rng));
        if draw {
            paint_max(soft, x + off * ac, y + off * as_, rr, aspect, rot);
        }
    }
}

/// `s = max(s, v)`, `v` an ellipse of mean radius `r` (axes `r * sqrt(aspect)`,
/// `r / sqrt(aspect)`, rotated by the angle whose (cos, sin) is `rot`) with a one-cell soft
/// edge.
#[inline(always)]
pub(super) fn paint_max(soft: &mut Soft<'_>, x: f32, y: f32, r: f32, aspect: f32, rot: (f32, f32)) {
    let (s, span, wl, hl) = (&mut *soft.s, &mut *soft.span, soft.wl, soft.hl);
    let q = aspect.sqrt();
    let (ia, ib) = (1.0 / (r * q), q / r);
    let Some((_, _, y0, y1)) = bbox(wl, hl, x, y, r * q + 1.0) else { return };
    let (cs, sn) = rot;
    // per row, only the columns where the value can be positive: normalised distance below
    // 1 + 0.5 / r, a quadratic in dx (plus one cell of margin each side)
    let big = 1.0 + 0.5 / r;
    let (ca, sa, cb, sb) = (cs * ia, sn * ia, cs * ib, sn * ib);
    let qa = ca * ca + sb * sb;
    // the row bounds of 8 rows at a time (vectorised: the same values as row by row; an
    // empty row gets (inf, -inf))
    let mut b0 = y0;
    while b0 <= y1 {
        let (mut los, mut his) = ([0.0f32; 8], [0.0f32; 8]);
        for (l, (lo, hi)) in los.iter_mut().zip(his.iter_mut()).enumerate() {
            // (through i32: the same value as from usize, rows < MAX_SIDE, but it vectorises)
            let dy = (b0 + l) as i32 as f32 - y;
            let qb = 2.0 * dy * (ca * sa - cb * sb);
            let qc = dy * dy * (sa * sa + cb * cb) - big * big;
            let disc = qb * qb - 4.0 * qa * qc;
            let root = disc.max(0.0).sqrt();
            let empty = disc < 0.0;
            *lo = if empty { f32::INFINITY } else { x + (-qb - root) / (2.0 * qa) - 1.0 };
            *hi = if empty { f32::NEG_INFINITY } else { x + (-qb + root) / (2.0 * qa) + 1.0 };
        }
        for (l, (&lo, &hi)) in los.iter().zip(&his).enumerate().take(y1 + 1 - b0) {
            let yy = b0 + l;
            if hi < 0.0 || lo > (wl - 1) as f32 {
                continue;
            }
            let dy = yy as f32 - y;
            let (x0, x1) = (lo.ceil().max(0.0) as usize, (hi.floor() as usize).min(wl - 1));
            if x0 > x1 {
                continue;
            }
            let sp = &mut span[yy];
            *sp = (sp.0.min(x0), sp.1.max(x1 + 1));
            // blocks of 8 values (a row is only a few cells: a plain loop would run scalar)
            for_blocks(
                &mut s[yy * wl + x0..=yy * wl + x1],
                x0,
                |dx| {
                    let dx = dx - x;
                    let (u, v) = ((dx * cs + dy * sn) * ia, (dy * cs - dx * sn) * ib);
                    (r * (1.0 - (u * u + v * v).sqrt()) + 0.5).clamp(0.0, 1.0)
                },
                |c, v| c.max(v),
            );
        }
        b0 += 8;
    }
}

/// `s *= 1 - v`, `v` a disc of radius `r` with a one-cell soft edge.
#[inline(always)]
pub(super) fn paint_cut(s: &mut [f32], wl: usize, hl: usize, x: f32, y: f32, r: f32) {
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
        for_blocks(
            &mut s[yy * wl + x0..=yy * wl + x1],
            x0,
            |dx| {
                let dx = dx - x;
                ((dx * dx + dy * dy).sqrt() - r + 0.5).clamp(0.0, 1.0)
            },
            |c, v| c * v,
        );
    }
}

/// `row[k] = op(row[k], f(x0 + k))` (the column as f32) for every cell of `row`, `f` evaluated
/// on blocks of 8 columns (the last one partly past the row, its extra values dropped), so that
/// it vectorises however short the row.
#[inline(always)]
fn for_blocks(row: &mut [f32], x0: usize, f: impl Fn(f32) -> f32, op: impl Fn(f32, f32) -> f32) {
    for (b, cells) in row.chunks_mut(8).enumerate() {
        let j = x0 + 8 * b;
        // (through i32: the same value as from usize, cells < MAX_SIDE, but it vectorises)
        // (a plain loop: `array::from_fn` is not inlined into the AVX2 build)
        let mut v = [0.0f32; 8];
        for (l, o) in v.iter_mut().enumerate() {
            *o = f((j + l) as i32 as f32);
        }
        for (c, &v) in cells.iter_mut().zip(&v) {
            *c = op(*c, v);
        }
    }
}
