//! Hysteresis thresholding of road probability maps.
//!
//! A pixel with probability `p >= high` is *strong*, one with `low <= p < high` is *weak*;
//! the result keeps the strong pixels and every weak pixel 8-connected to a strong one
//! through weak or strong pixels. With `low == high` it is a plain threshold at `high`.
//! A binary mask (0/1) gives itself back for any `0 < low <= high <= 1`.

use super::runs::{BitImg, Runs};
use crate::{Error, Result};

/// Where probabilities come from: `f32` values in [0, 1], or 8-bit grey levels (`v / 255`).
#[derive(Debug, Clone, Copy)]
pub enum Prob<'a> {
    /// Probabilities in [0, 1] (NaN and values outside are errors).
    F32(&'a [f32]),
    /// Grey levels 0..=255, read as `v / 255` (a 0/255 mask is a binary mask).
    Grey(&'a [u8]),
    /// A binary mask: nonzero = road (probability 1), zero = background (0).
    Mask(&'a [u8]),
}

impl Prob<'_> {
    /// Number of pixels.
    pub fn len(&self) -> usize {
        match self {
            Prob::F32(v) => v.len(),
            Prob::Grey(v) | Prob::Mask(v) => v.len(),
        }
    }

    /// True when there are no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `k`-th of `n` equal parts (one image of a batch).
    pub fn part(&self, k: usize, size: usize) -> Self {
        match *self {
            Prob::F32(v) => Prob::F32(&v[k * size..(k + 1) * size]),
            Prob::Grey(v) => Prob::Grey(&v[k * size..(k + 1) * size]),
            Prob::Mask(v) => Prob::Mask(&v[k * size..(k + 1) * size]),
        }
    }

    /// An error naming `what` when a float probability is NaN or outside [0, 1].
    pub fn check(&self, what: &'static str) -> Result<()> {
        if let Prob::F32(v) = self {
            if let Some(bad) = v.iter().find(|p| !(**p >= 0.0 && **p <= 1.0)) {
                return Err(Error::arg(what, format!("probabilities must lie in [0, 1] (no NaN), got {bad}")));
            }
        }
        Ok(())
    }
}

/// Check a (high, low) threshold pair: finite, `0 < low <= high <= 1`.
pub fn check_thresholds(high: f32, low: f32) -> Result<()> {
    if !(high.is_finite() && high > 0.0 && high <= 1.0) {
        return Err(Error::arg("high", format!("must lie in (0, 1], got {high}")));
    }
    if !(low.is_finite() && low > 0.0 && low <= high) {
        return Err(Error::arg("low", format!("must lie in (0, high = {high}], got {low}")));
    }
    Ok(())
}

/// Scratch buffers of [`hysteresis_bits`].
#[derive(Debug, Default)]
pub(crate) struct HystScratch {
    strong: BitImg,
    runs: Runs,
}

/// Threshold one row of `w` probabilities into the `weak` (`>= low`) and `strong`
/// (`>= high`) bit rows.
fn threshold_row(src: Prob<'_>, off: usize, w: usize, high: f32, low: f32, weak: &mut [u64], strong: &mut [u64]) {
    match src {
        Prob::F32(v) => {
            for (k, c) in v[off..off + w].chunks(64).enumerate() {
                let (mut a, mut b) = (0u64, 0u64);
                for (i, &p) in c.iter().enumerate() {
                    a |= ((p >= low) as u64) << i;
                    b |= ((p >= high) as u64) << i;
                }
                weak[k] = a;
                strong[k] = b;
            }
        }
        Prob::Grey(v) => {
            // one comparison per grey level, then a table look-up per pixel
            let lut: [u8; 256] = std::array::from_fn(|g| {
                let p = g as f32 / 255.0;
                (p >= low) as u8 | (((p >= high) as u8) << 1)
            });
            for (k, c) in v[off..off + w].chunks(64).enumerate() {
                let (mut a, mut b) = (0u64, 0u64);
                for (i, &g) in c.iter().enumerate() {
                    let t = lut[g as usize] as u64;
                    a |= (t & 1) << i;
                    b |= (t >> 1) << i;
                }
                weak[k] = a;
                strong[k] = b;
            }
        }
        Prob::Mask(v) => {
            crate::raster::bits::pack(&v[off..off + w], weak);
            strong.copy_from_slice(weak);
        }
    }
}

/// Whether any bit of `[x0, x1)` is set in `row`.
fn any_in(row: &[u64], x0: usize, x1: usize) -> bool {
    let (k0, k1) = (x0 / 64, (x1 - 1) / 64);
    (k0..=k1).any(|k| {
        let lo = if k == k0 { x0 % 64 } else { 0 };
        let hi = if k == k1 { (x1 - 1) % 64 + 1 } else { 64 };
        let m = if hi - lo == 64 { u64::MAX } else { ((1u64 << (hi - lo)) - 1) << lo };
        row[k] & m != 0
    })
}

/// Hysteresis of one `w` x `h` map into the bit image `out` (checked arguments).
pub(crate) fn hysteresis_bits(src: Prob<'_>, w: usize, h: usize, high: f32, low: f32, out: &mut BitImg, sc: &mut HystScratch) {
    out.reset(w, h);
    if let Prob::Mask(v) = src {
        out.load(v, w, h);
        return;
    }
    sc.strong.reset(w, h);
    let k = out.wpr;
    for y in 0..h {
        let (weak, strong) = (&mut out.d[y * k..(y + 1) * k], &mut sc.strong.d[y * k..(y + 1) * k]);
        threshold_row(src, y * w, w, high, low, weak, strong);
    }
    // keep the 8-connected components of weak-or-strong pixels that hold a strong pixel
    let runs = &mut sc.runs;
    runs.build(out, true, true);
    let mut keep = vec![false; runs.n];
    for (y, rs) in runs.rows() {
        let srow = sc.strong.row(y);
        for r in rs {
            let c = runs.comp[r] as usize;
            if !keep[c] && any_in(srow, runs.x0[r] as usize, runs.x1[r] as usize) {
                keep[c] = true;
            }
        }
    }
    if keep.iter().all(|&k| k) {
        return;
    }
    for (y, rs) in runs.rows() {
        for r in rs {
            if !keep[runs.comp[r] as usize] {
                out.fill(y, runs.x0[r] as usize, runs.x1[r] as usize, false);
            }
        }
    }
}

fn check_buf(what: &'static str, len: usize, n: usize, w: usize, h: usize) -> Result<usize> {
    let px = crate::raster::check_size(what, w, h)?;
    if px > u32::MAX as usize {
        return Err(Error::arg(what, format!("{w} x {h} is too large (max {} pixels)", u32::MAX)));
    }
    if n.checked_mul(px) != Some(len) {
        return Err(Error::arg(what, format!("buffer of {len} pixels does not hold {n} x {h} x {w}")));
    }
    Ok(px)
}

/// Hysteresis thresholding of one `w` x `h` probability map into `out` (0/1 bytes).
///
/// ```
/// use roadgraph_core::clean::{hysteresis_into, Prob};
/// let p = [0.9f32, 0.4, 0.4, 0.0, 0.4];
/// let mut out = [9u8; 5];
/// hysteresis_into(Prob::F32(&p), 5, 1, 0.5, 0.3, &mut out).unwrap();
/// assert_eq!(out, [1, 1, 1, 0, 0]); // the last weak pixel is not connected to a strong one
/// ```
pub fn hysteresis_into(src: Prob<'_>, w: usize, h: usize, high: f32, low: f32, out: &mut [u8]) -> Result<()> {
    check_buf("image", src.len(), 1, w, h)?;
    if out.len() != src.len() {
        return Err(Error::arg("out", format!("expected {} bytes, got {}", src.len(), out.len())));
    }
    check_thresholds(high, low)?;
    src.check("image")?;
    let mut bits = BitImg::default();
    hysteresis_bits(src, w, h, high, low, &mut bits, &mut HystScratch::default());
    bits.store(out);
    Ok(())
}

/// Hysteresis of a batch of `n` maps (`n * h * w`, row-major), images in parallel into
/// `out`; the result does not depend on the thread count.
pub fn hysteresis_batch_into(src: Prob<'_>, n: usize, w: usize, h: usize, high: f32, low: f32, out: &mut [u8]) -> Result<()> {
    use rayon::prelude::*;
    let px = check_buf("images", src.len(), n, w, h)?;
    if out.len() != src.len() {
        return Err(Error::arg("out", format!("expected {} bytes, got {}", src.len(), out.len())));
    }
    check_thresholds(high, low)?;
    src.check("images")?;
    out.par_chunks_mut(px).enumerate().for_each_init(
        || (BitImg::default(), HystScratch::default()),
        |(bits, sc), (k, o)| {
            hysteresis_bits(src.part(k, px), w, h, high, low, bits, sc);
            bits.store(o);
        },
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn weak_kept_only_when_connected() {
        #[rustfmt::skip]
        let p: [f32; 20] = [
            0.0, 0.4, 0.0, 0.0, 0.35,
            0.0, 0.0, 0.6, 0.0, 0.0,
            0.3, 0.0, 0.0, 0.0, 0.0,
            0.4, 0.2, 0.0, 0.45, 0.31,
        ];
        let mut out = [0u8; 20];
        hysteresis_into(Prob::F32(&p), 5, 4, 0.5, 0.3, &mut out).unwrap();
        #[rustfmt::skip]
        assert_eq!(out, [
            0, 1, 0, 0, 0,
            0, 0, 1, 0, 0,
            0, 0, 0, 0, 0,
            0, 0, 0, 0, 0,
        ]);
        // grey levels give the same answer as their probabilities
        let g: Vec<u8> = p.iter().map(|&v| (v * 255.0).round() as u8).collect();
        let mut og = [0u8; 20];
        hysteresis_into(Prob::Grey(&g), 5, 4, 0.5, 0.3, &mut og).unwrap();
        assert_eq!(og, out);
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut out = [0u8; 4];
        assert!(hysteresis_into(Prob::F32(&[0.0, f32::NAN, 0.0, 0.0]), 2, 2, 0.5, 0.3, &mut out).is_err());
        assert!(hysteresis_into(Prob::F32(&[0.0, 1.5, 0.0, 0.0]), 2, 2, 0.5, 0.3, &mut out).is_err());
        assert!(hysteresis_into(Prob::F32(&[0.0; 4]), 2, 2, 0.3, 0.5, &mut out).is_err());
        assert!(hysteresis_into(Prob::F32(&[0.0; 4]), 2, 2, 0.0, 0.0, &mut out).is_err());
        assert!(hysteresis_into(Prob::F32(&[0.0; 4]), 2, 2, f32::NAN, 0.3, &mut out).is_err());
        assert!(hysteresis_into(Prob::F32(&[0.0; 3]), 2, 2, 0.5, 0.3, &mut out).is_err());
        assert!(hysteresis_batch_into(Prob::Mask(&[0; 8]), 3, 2, 2, 0.5, 0.3, &mut [0; 8]).is_err());
        assert!(hysteresis_into(Prob::F32(&[]), 0, 0, 0.5, 0.3, &mut []).is_err());
    }

    proptest! {
        /// The result lies between the plain thresholds at `high` and at `low`, a binary mask
        /// comes back unchanged, and a batch equals image by image.
        #[test]
        fn between_the_two_thresholds(vals in proptest::collection::vec(0u8..=255, 1..=300), w in 1usize..24,
                                      hi in 1u8..=255, lo_frac in 0.05f32..=1.0) {
            let h = vals.len().div_ceil(w);
            let mut g = vals.clone();
            g.resize(w * h, 0);
            let high = hi as f32 / 255.0;
            let low = (high * lo_frac).max(1e-3);
            let mut out = vec![0u8; w * h];
            hysteresis_into(Prob::Grey(&g), w, h, high, low, &mut out).unwrap();
            for (i, &v) in g.iter().enumerate() {
                let p = v as f32 / 255.0;
                prop_assert!(out[i] <= 1);
                if p >= high { prop_assert_eq!(out[i], 1); }
                if p < low { prop_assert_eq!(out[i], 0); }
            }
            let mask: Vec<u8> = g.iter().map(|&v| (v > 128) as u8).collect();
            let mut om = vec![0u8; w * h];
            hysteresis_into(Prob::Mask(&mask), w, h, high, low, &mut om).unwrap();
            prop_assert_eq!(&om, &mask);
            let f: Vec<f32> = mask.iter().map(|&v| v as f32).collect();
            hysteresis_into(Prob::F32(&f), w, h, high, low, &mut om).unwrap();
            prop_assert_eq!(&om, &mask);
            let mut two = g.clone();
            two.extend_from_slice(&g);
            let mut ob = vec![0u8; 2 * w * h];
            hysteresis_batch_into(Prob::Grey(&two), 2, w, h, high, low, &mut ob).unwrap();
            prop_assert_eq!(&ob[..w * h], &out[..]);
            prop_assert_eq!(&ob[w * h..], &out[..]);
        }
    }
}
