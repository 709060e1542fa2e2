//! Prediction-like maps at a larger size: a probability map (or 0/1 mask) of `(h, w)`
//! resized to `(scale h, scale w)` by bilinear interpolation (`align_corners=False`, edge
//! values repeated), then smoothed by a Gaussian of `blur` output px (separable, truncated
//! at 3 sigma, edge values repeated), so edges are soft ramps and the source grid's
//! staircase is rounded off, as a network run at the larger size predicts them.
//! Deterministic (no random draws); images are independent, so the thread count never
//! matters.

use rayon::prelude::*;

use crate::raster::check_size;
use crate::{Error, Result};

/// Largest scale factor.
pub const MAX_SCALE: usize = 8;

/// The normalised Gaussian of `sigma` px, truncated at `ceil(3 sigma)` (empty: no blur).
fn gaussian(sigma: f32) -> Vec<f32> {
    if sigma <= 0.0 {
        return Vec::new();
    }
    let r = (3.0 * sigma).ceil() as i32;
    let mut k: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let s: f32 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    k
}

/// Per output coordinate of a `scale`x resize of `n` source cells: the source cell to its
/// left / above (clamped) and the weight of the next one.
fn taps(n: usize, scale: usize) -> Vec<(usize, usize, f32)> {
    (0..n * scale)
        .map(|o| {
            let x = ((o as f32 + 0.5) / scale as f32 - 0.5).max(0.0);
            let i = (x as usize).min(n - 1);
            let j = (i + 1).min(n - 1);
            (i, j, x - i as f32)
        })
        .collect()
}

/// Convolve the `(h, w)` image `img` with `k` along x then along y (edge values repeated),
/// in place; `pad` and `col` are buffers. Tap by tap over whole rows, so it vectorises.
fn blur2(img: &mut [f32], w: usize, h: usize, k: &[f32], pad: &mut Vec<f32>, tmp: &mut Vec<f32>) {
    let r = k.len() / 2;
    pad.resize(w + 2 * r, 0.0);
    for row in img.chunks_exact_mut(w) {
        pad[r..r + w].copy_from_slice(row);
        let (first, last) = (row[0], row[w - 1]);
        pad[..r].fill(first);
        pad[r + w..].fill(last);
        row.fill(0.0);
        for (t, &kv) in k.iter().enumerate() {
            for (o, &v) in row.iter_mut().zip(&pad[t..t + w]) {
                *o += kv * v;
            }
        }
    }
    tmp.clear();
    tmp.resize(w * h, 0.0);
    for y in 0..h {
        let out = &mut tmp[y * w..][..w];
        for (t, &kv) in k.iter().enumerate() {
            let sy = (y + t).saturating_sub(r).min(h - 1);
            for (o, &v) in out.iter_mut().zip(&img[sy * w..][..w]) {
                *o += kv * v;
            }
        }
    }
    img.copy_from_slice(tmp);
}

/// Resize a batch `(n, h, w)` of probabilities (values in `[0, 1]`) by `scale` (1 to
/// [`MAX_SCALE`]) into `out` `(n, scale h, scale w)`, blurred by `blur` output px
/// (`[0, 4 scale]`); values stay in `[0, 1]`.
pub fn upsample_batch_into(src: &[f32], n: usize, w: usize, h: usize, scale: usize, blur: f32, out: &mut [f32]) -> Result<()> {
    let px = check_size("masks", w, h)?;
    if !(1..=MAX_SCALE).contains(&scale) {
        return Err(Error::arg("scale", format!("must be an integer in [1, {MAX_SCALE}], got {scale}")));
    }
    if !blur.is_finite() || blur < 0.0 || blur > 4.0 * scale as f32 {
        return Err(Error::arg("blur", format!("must lie in [0, {}] (output px), got {blur}", 4 * scale)));
    }
    let (ow, oh) = (w * scale, h * scale);
    check_size("output", ow, oh)?;
    if n.checked_mul(px) != Some(src.len()) {
        return Err(Error::arg("masks", format!("buffer of {} values does not hold {n} x {h} x {w}", src.len())));
    }
    if out.len() != n * ow * oh {
        return Err(Error::arg("out", format!("buffer of {} values, expected {}", out.len(), n * ow * oh)));
    }
    if let Some(v) = src.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(Error::arg("masks", format!("probabilities must lie in [0, 1], got {v}")));
    }
    if n == 0 {
        return Ok(());
    }
    let (tx, ty) = (taps(w, scale), taps(h, scale));
    let k = gaussian(blur);
    src.par_chunks(px).zip(out.par_chunks_mut(ow * oh)).for_each_init(
        || (Vec::new(), Vec::new(), Vec::new()),
        |(rows, tmp, pad): &mut (Vec<f32>, Vec<f32>, Vec<f32>), (s, d)| {
            // along x: each source row to the output width
            rows.clear();
            rows.resize(h * ow, 0.0);
            for y in 0..h {
                let sr = &s[y * w..][..w];
                for (o, &(i, j, t)) in rows[y * ow..][..ow].iter_mut().zip(&tx) {
                    *o = sr[i] + t * (sr[j] - sr[i]);
                }
            }
            // along y
            for (oy, &(i, j, t)) in ty.iter().enumerate() {
                let (a, b) = (&rows[i * ow..][..ow], &rows[j * ow..][..ow]);
                for ((o, &va), &vb) in d[oy * ow..][..ow].iter_mut().zip(a).zip(b) {
                    *o = va + t * (vb - va);
                }
            }
            if !k.is_empty() {
                blur2(d, ow, oh, &k, pad, tmp);
            }
            for v in d.iter_mut() {
                *v = v.clamp(0.0, 1.0);
            }
        },
    );
    Ok(())
}
