//! The road width estimate of the classic parser (the only one: the parse of a mask, the
//! cleaning stage and the graphs of given skeletons all use [`road_width_from`]).

use rayon::prelude::*;

use crate::image::check_image;
use crate::{Error, Result};

/// Number of nonzero bytes, 8 at a time.
pub(super) fn count_nonzero(buf: &[u8]) -> usize {
    const LO7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    const HI: u64 = 0x8080_8080_8080_8080;
    let mut chunks = buf.chunks_exact(8);
    let mut n = 0usize;
    for c in &mut chunks {
        let x = u64::from_ne_bytes(c.try_into().unwrap());
        // high bit of each byte set iff the byte is nonzero
        n += ((((x & LO7) + LO7) | x) & HI).count_ones() as usize;
    }
    n + chunks.remainder().iter().filter(|&&v| v != 0).count()
}

/// Skeletons with more tips than this are checked for the hairs of a ragged road border
/// ([`super::work::Work::prune_hairs`]) before the road width is estimated.
const HAIRY_TIPS: usize = 16;
/// A hair is at most this times its junction's distance to the background long (plus 2 px).
const HAIR_FACTOR: f32 = 1.5;
/// The hairs are pruned only where the width estimated without them is more than this times
/// the estimate with them.
const HAIR_REGROW: f32 = 1.25;

/// The road width estimate of [`road_width_from`] for a traced skeleton of `mask`; with
/// `hairs`, a skeleton with more than [`HAIRY_TIPS`] tips first loses the hairs of a ragged
/// road border ([`super::work::Work::prune_hairs`]) where without them the estimate grows by more than
/// [`HAIR_REGROW`]: a wide road's centre line with a hair to every bump of its border, whose
/// pixels, counted as road length, would shrink the estimate below what prunes them.
pub(super) fn estimate_width(mask: &[u8], width: usize, height: usize, work: &mut super::work::Work, hairs: bool) -> f32 {
    let area = count_nonzero(mask);
    let w = road_width_from(area, work.skel_len, work.tips);
    if !hairs || work.tips <= HAIRY_TIPS {
        return w;
    }
    let mut bare = work.clone();
    if bare.prune_hairs(&chamfer(mask, width, height), HAIR_FACTOR) == 0 {
        return w;
    }
    let (len, tips) = bare.kept_len_and_tips();
    let without = road_width_from(area, len, tips);
    if without <= HAIR_REGROW * w {
        return w; // a few short spurs of a noisy thin road: the clean-up's spur rule prunes them
    }
    bare.skel_len = len;
    bare.tips = tips;
    *work = bare;
    without
}

/// Chamfer distances (3-4 weights: 3 per step along an axis, 4 diagonally) from each road
/// pixel of `mask` to the nearest background pixel or the image's outside, 0 off the road;
/// divided by 3 they are Euclidean distances within about 8 %.
pub(super) fn chamfer(mask: &[u8], width: usize, height: usize) -> Vec<u32> {
    const INF: u32 = u32::MAX / 4;
    let mut d: Vec<u32> = mask.iter().map(|&v| if v != 0 { INF } else { 0 }).collect();
    let at = |d: &[u32], x: isize, y: isize| -> u32 {
        if x < 0 || y < 0 || x >= width as isize || y >= height as isize {
            0
        } else {
            d[y as usize * width + x as usize]
        }
    };
    for y in 0..height as isize {
        for x in 0..width as isize {
            let i = y as usize * width + x as usize;
            if d[i] != 0 {
                let v =
                    (at(&d, x - 1, y) + 3).min(at(&d, x, y - 1) + 3).min(at(&d, x - 1, y - 1) + 4).min(at(&d, x + 1, y - 1) + 4);
                d[i] = d[i].min(v);
            }
        }
    }
    for y in (0..height as isize).rev() {
        for x in (0..width as isize).rev() {
            let i = y as usize * width + x as usize;
            if d[i] != 0 {
                let v =
                    (at(&d, x + 1, y) + 3).min(at(&d, x, y + 1) + 3).min(at(&d, x + 1, y + 1) + 4).min(at(&d, x - 1, y + 1) + 4);
                d[i] = d[i].min(v);
            }
        }
    }
    d
}

/// Road width `w` from the road area `A`, skeleton length `L` and number of skeleton tips
/// `t`: thinning stops about `w / 2` short of each road end, so `A = w (L + t w / 2)`.
pub fn road_width_from(area: usize, len: usize, tips: usize) -> f32 {
    if len == 0 {
        return 1.0;
    }
    let (a, l, t) = (area as f64, len as f64, tips as f64);
    let w = if t > 0.0 { (-l + (l * l + 2.0 * t * a).sqrt()) / t } else { a / l };
    (w as f32).max(1.0)
}

/// Skeleton length (nonzero pixels) and tips (pixels with exactly one nonzero 8-neighbour)
/// of a `width` x `height` skeleton; the counts [`super::trace`] takes from its pixel graph.
fn length_and_tips(skel: &[u8], width: usize, height: usize) -> (usize, usize) {
    let (mut len, mut tips) = (0usize, 0usize);
    for y in 0..height {
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(height - 1));
        for x in 0..width {
            if skel[y * width + x] == 0 {
                continue;
            }
            len += 1;
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
            let mut nb = 0usize;
            for yy in y0..=y1 {
                nb += skel[yy * width + x0..=yy * width + x1].iter().filter(|&&v| v != 0).count();
            }
            // nb counts the pixel itself
            tips += (nb == 2) as usize;
        }
    }
    (len, tips)
}

/// The road width estimate (px) of [`road_width_from`] for a road `mask` and its skeleton
/// `skel`, both `width` x `height` row-major bytes (nonzero = road / skeleton): the estimate
/// [`super::parse_mask`] uses, for skeletons thinned elsewhere.
pub fn road_width_of(mask: &[u8], skel: &[u8], width: usize, height: usize) -> Result<f32> {
    check_image("mask", mask, width, height)?;
    check_image("skeleton", skel, width, height)?;
    let (len, tips) = length_and_tips(skel, width, height);
    if tips <= HAIRY_TIPS {
        return Ok(road_width_from(count_nonzero(mask), len, tips));
    }
    let mut work = super::work::Work::trace(skel, width, height, 1.0);
    Ok(estimate_width(mask, width, height, &mut work, true))
}

/// [`road_width_of`] for a batch of `n` masks and their skeletons `(n, height, width)`,
/// images in parallel: one width per image.
pub fn road_width_batch(masks: &[u8], skels: &[u8], n: usize, width: usize, height: usize) -> Result<Vec<f32>> {
    let px = crate::raster::check_size("masks", width, height)?;
    if n.checked_mul(px) != Some(masks.len()) {
        return Err(Error::arg("masks", format!("buffer of {} bytes does not hold {n} x {height} x {width}", masks.len())));
    }
    if skels.len() != masks.len() {
        return Err(Error::arg("skeletons", format!("expected {} bytes like the masks, got {}", masks.len(), skels.len())));
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    masks.par_chunks(px).zip(skels.par_chunks(px)).map(|(m, s)| road_width_of(m, s, width, height)).collect()
}

/// Skeleton length measured along its local direction, and its tips. An 8-connected skeleton
/// has one pixel per row (or column) of its run whatever its angle, so its pixel count is its
/// length only along the axes (a diagonal road is sqrt 2 longer than its pixels, and an
/// even-width road thins to a zig-zag whose links would be sqrt 2 too long). Each skeleton
/// pixel counts `1 / max(|cos a|, |sin a|)`, `a` the principal direction of the skeleton
/// pixels within [`DIRECTION_RADIUS`] of it (their second moments): 1 on axis-aligned runs
/// and zig-zags, sqrt 2 on diagonals, the true length per pixel in between.
fn directed_length_and_tips(skel: &[u8], width: usize, height: usize) -> (f64, usize) {
    let at = |x: isize, y: isize| {
        x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height && skel[y as usize * width + x as usize] != 0
    };
    let r = DIRECTION_RADIUS;
    let (mut len, mut tips) = (0.0f64, 0usize);
    for y in 0..height as isize {
        for x in 0..width as isize {
            if !at(x, y) {
                continue;
            }
            let (mut nb, mut sxx, mut syy, mut sxy) = (0usize, 0.0f64, 0.0f64, 0.0f64);
            for dy in -r..=r {
                for dx in -r..=r {
                    if (dx == 0 && dy == 0) || !at(x + dx, y + dy) {
                        continue;
                    }
                    if dx.abs() <= 1 && dy.abs() <= 1 {
                        nb += 1;
                    }
                    let (fx, fy) = (dx as f64, dy as f64);
                    sxx += fx * fx;
                    syy += fy * fy;
                    sxy += fx * fy;
                }
            }
            tips += (nb == 1) as usize;
            let a = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let (s, c) = a.sin_cos();
            len += if sxx + syy > 0.0 { 1.0 / c.abs().max(s.abs()) } else { 1.0 };
        }
    }
    (len, tips)
}

/// Radius (px) of the neighbourhood whose skeleton pixels give a pixel's direction in
/// [`road_width_along`].
const DIRECTION_RADIUS: isize = 3;

/// The road width (px) of a `mask` and its skeleton `skel`, as [`road_width_from`] but with
/// the skeleton's length measured along its direction ([`directed_length_and_tips`]): the
/// same on axis-aligned roads, not up to sqrt 2 too wide on diagonal ones. 0 for a mask
/// without road.
/// The estimate the domain stage measures inputs with (the classic parser's rules keep
/// [`road_width_of`], which their defaults were chosen with).
pub fn road_width_along(mask: &[u8], skel: &[u8], width: usize, height: usize) -> Result<f32> {
    check_image("mask", mask, width, height)?;
    check_image("skeleton", skel, width, height)?;
    let area = count_nonzero(mask);
    if area == 0 {
        return Ok(0.0);
    }
    let (len, tips) = directed_length_and_tips(skel, width, height);
    if len <= 0.0 {
        return Ok(1.0);
    }
    let (a, l, t) = (area as f64, len, tips as f64);
    let w = if t > 0.0 { (-l + (l * l + 2.0 * t * a).sqrt()) / t } else { a / l };
    Ok((w as f32).max(1.0))
}

/// Thin each of `n` masks `(n, height, width)` and measure [`road_width_along`], images in
/// parallel: one width per image (0 where it has no road).
pub fn road_widths(masks: &[u8], n: usize, width: usize, height: usize) -> Result<Vec<f32>> {
    let px = crate::raster::check_size("masks", width, height)?;
    if n.checked_mul(px) != Some(masks.len()) {
        return Err(Error::arg("masks", format!("buffer of {} bytes does not hold {n} x {height} x {width}", masks.len())));
    }
    if n == 0 {
        return Ok(Vec::new());
    }
    masks
        .par_chunks(px)
        .map_init(
            || (crate::thin::Thinner::new(false), vec![0u8; px]),
            |(t, sk), m| {
                if count_nonzero(m) == 0 {
                    return Ok(0.0);
                }
                t.thin(m, width, height, sk)?;
                road_width_along(m, sk, width, height)
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// The estimate of a mask and its Rust skeleton is the one `parse_mask` uses (its
        /// counts come from the traced pixel graph), one by one and in a batch.
        #[test]
        fn width_of_a_mask_and_its_skeleton_is_the_parsers(
            w in 1usize..70, h in 1usize..50, seed in any::<u64>(), density in 0u32..100,
        ) {
            let mut x = seed | 1;
            let mut m = vec![0u8; w * h];
            for v in m.iter_mut() {
                x ^= x << 13; x ^= x >> 7; x ^= x << 17;
                *v = ((x % 100) < density as u64) as u8 * 255;
            }
            let sk = crate::thin::thin(&m, w, h).unwrap();
            let staged = super::super::Staged::new(&m, w, h, &super::super::ClassicParams::default()).unwrap();
            let rw = road_width_of(&m, &sk, w, h).unwrap();
            prop_assert_eq!(rw.to_bits(), staged.road_width().to_bits());
            let two: Vec<u8> = m.iter().chain(&m).copied().collect();
            let sk2: Vec<u8> = sk.iter().chain(&sk).copied().collect();
            prop_assert_eq!(road_width_batch(&two, &sk2, 2, w, h).unwrap(), vec![rw, rw]);
        }
    }

    #[test]
    fn width_of_a_straight_road_and_bad_input() {
        // a 5 px wide, 40 px long bar and a 35 px centre line (2 tips): A = w (L + w) at w = 5
        let (w, h) = (50, 20);
        let mut m = vec![0u8; w * h];
        let mut s = vec![0u8; w * h];
        for y in 8..13 {
            for x in 5..45 {
                m[y * w + x] = 1;
            }
        }
        for x in 7..42 {
            s[10 * w + x] = 1;
        }
        assert_eq!(length_and_tips(&s, w, h), (35, 2));
        let rw = road_width_of(&m, &s, w, h).unwrap();
        assert_eq!(rw, road_width_from(200, 35, 2));
        assert!((rw - 5.0).abs() < 1e-5, "{rw}");
        assert_eq!(road_width_of(&m, &vec![0u8; w * h], w, h).unwrap(), 1.0);
        assert!(road_width_of(&m[1..], &s, w, h).is_err());
        assert!(road_width_of(&m, &s[1..], w, h).is_err());
        assert!(road_width_batch(&m, &s[1..], 1, w, h).is_err());
        assert!(road_width_batch(&m, &s, 2, w, h).is_err());
        assert!(road_width_batch(&[], &[], 0, w, h).unwrap().is_empty());
    }

    #[test]
    fn width_from_area_length_and_tips() {
        // a 7 px road whose skeleton (60 px, 2 tips) stops 3.5 px short of both ends
        let w = road_width_from(7 * 67, 60, 2);
        assert!((w - 7.0).abs() < 0.05, "{w}");
        assert_eq!(road_width_from(0, 0, 0), 1.0);
        assert!((road_width_from(500, 100, 0) - 5.0).abs() < 1e-6);
    }

    #[test]
    fn counts_nonzero_bytes() {
        let v: Vec<u8> = (0..37u32).map(|i| if i % 3 == 0 { (i * 7 % 256) as u8 | 1 } else { 0 }).collect();
        assert_eq!(count_nonzero(&v), v.iter().filter(|&&x| x != 0).count());
        assert_eq!(count_nonzero(&[255u8; 16]), 16);
        assert_eq!(count_nonzero(&[128u8, 0, 1, 0, 0, 0, 0, 0, 2]), 3);
    }

    #[test]
    fn width_along_links_is_the_drawn_width_at_any_angle() {
        let (w, h) = (160usize, 160usize);
        for &(angle, width) in &[(0.0f64, 7.0f64), (0.0, 8.0), (45.0, 7.0), (30.0, 12.0), (60.0, 5.0), (20.0, 20.0)] {
            let (s, c) = angle.to_radians().sin_cos();
            let mut m = vec![0u8; w * h];
            for y in 0..h {
                for x in 0..w {
                    // distance to the line through the centre along (s, c)
                    let (dx, dy) = (x as f64 - 80.0, y as f64 - 80.0);
                    if (dx * c - dy * s).abs() <= width / 2.0 {
                        m[y * w + x] = 1;
                    }
                }
            }
            let got = road_widths(&m, 1, w, h).unwrap()[0] as f64;
            assert!((got - width).abs() <= 0.15 * width + 0.6, "angle {angle} width {width}: {got}");
        }
        assert_eq!(road_widths(&vec![0u8; w * h], 1, w, h).unwrap(), vec![0.0]);
    }
}
