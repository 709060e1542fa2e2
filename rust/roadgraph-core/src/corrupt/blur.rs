//! The blur: its kernel (binomial passes at half resolution) and the horizontal and vertical
//! convolution passes.

/// The blur kernel at half resolution: `n` passes of `[1, 2, 1] / 4` (binomial, variance
/// `n / 2` cells^2 = `2 n` px^2) mixed with `n + 1` passes for the fraction, so that its
/// variance is exactly `blur^2 / 4` cells^2. Empty when `blur` is 0.
pub(super) fn blur_kernel(blur: f32) -> Vec<f32> {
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

/// Taps of the widest blur kernel (`blur` = 4 px: 8 binomial passes, 17 taps).
pub(super) const MAX_TAPS: usize = 17;

/// Columns `[c0, c1)` of one row of the horizontal blur pass:
/// `out[j] = sum_q k[q] * src[clamp(j + q - K / 2)]`, taps in order, in blocks of 8 columns
/// (so that it vectorises) from `pad`: the row with its edge pixels replicated `K / 2` times
/// on either side (and 8 more on the right, for a last partial block, whose extra columns
/// are dropped).
#[inline(always)]
pub(super) fn conv_h<const K: usize>(k: &[f32; K], src: &[f32], out: &mut [f32], c0: usize, c1: usize, pad: &mut Vec<f32>) {
    let (n, r) = (src.len(), K / 2);
    if n == 0 || c0 >= c1 {
        return;
    }
    // pad[j + q] = src[clamp(j + q - r)]
    pad.clear();
    pad.resize(r, src[0]);
    pad.extend_from_slice(src);
    pad.resize(n + K + 8, src[n - 1]);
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
    let mut j = c0;
    while j + 8 <= c1 {
        block(k, &pad[j..j + K + 7], &mut out[j..]);
        j += 8;
    }
    if j < c1 {
        if c1 - c0 >= 8 {
            // the last block overlaps the previous one (same values written twice)
            let jb = c1 - 8;
            block(k, &pad[jb..jb + K + 7], &mut out[jb..]);
        } else {
            let mut tmp = [0.0f32; 8];
            block(k, &pad[j..j + K + 7], &mut tmp);
            out[j..c1].copy_from_slice(&tmp[..c1 - j]);
        }
    }
}

/// One row of the vertical blur pass: `out[j] = sum_q k[q] * rows[q][j]`, taps in order, in
/// blocks of 8 columns.
#[inline(always)]
pub(super) fn conv_v<const K: usize>(k: &[f32; K], rows: &[&[f32]; K], out: &mut [f32]) {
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
