//! Hysteresis thresholding of road probability maps.
//!
//! A pixel with probability `p >= high` is *strong*, one with `low <= p < high` is *weak*;
//! the result keeps the strong pixels and every weak pixel 8-connected to a strong one
//! through weak or strong pixels. With `low == high` it is a plain threshold at `high`.
//! A binary mask (0/1) gives itself back for any `0 < low <= high <= 1`.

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

/// Per-pixel class: 0 = background, 1 = weak, 2 = strong.
fn classes(src: Prob<'_>, high: f32, low: f32, out: &mut [u8]) {
    match src {
        Prob::F32(v) => {
            for (o, &p) in out.iter_mut().zip(v) {
                *o = (p >= low) as u8 + (p >= high) as u8;
            }
        }
        Prob::Grey(v) => {
            // one comparison per grey level, then a table look-up per pixel
            let lut: [u8; 256] = std::array::from_fn(|g| {
                let p = g as f32 / 255.0;
                (p >= low) as u8 + (p >= high) as u8
            });
            for (o, &g) in out.iter_mut().zip(v) {
                *o = lut[g as usize];
            }
        }
        Prob::Mask(v) => {
            for (o, &m) in out.iter_mut().zip(v) {
                *o = if m != 0 { 2 } else { 0 };
            }
        }
    }
}

/// Hysteresis of one `w` x `h` map into `out` (0/1), with a reusable `stack`.
pub(crate) fn hysteresis_with(src: Prob<'_>, w: usize, h: usize, high: f32, low: f32, out: &mut [u8], stack: &mut Vec<u32>) {
    classes(src, high, low, out);
    if matches!(src, Prob::Mask(_)) {
        for o in out.iter_mut() {
            *o = (*o != 0) as u8;
        }
        return;
    }
    // 2 = strong (seed), 1 = weak (unreached), 3 = reached; then 3/2 -> 1, others -> 0
    stack.clear();
    for (i, &c) in out.iter().enumerate() {
        if c == 2 {
            stack.push(i as u32);
        }
    }
    while let Some(p) = stack.pop() {
        let (y, x) = ((p as usize) / w, (p as usize) % w);
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                let q = yy * w + xx;
                if out[q] == 1 {
                    out[q] = 3;
                    stack.push(q as u32);
                }
            }
        }
    }
    for o in out.iter_mut() {
        *o = (*o >= 2) as u8;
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
    hysteresis_with(src, w, h, high, low, out, &mut Vec::new());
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
    out.par_chunks_mut(px)
        .enumerate()
        .for_each_init(Vec::new, |stack, (k, o)| hysteresis_with(src.part(k, px), w, h, high, low, o, stack));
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
