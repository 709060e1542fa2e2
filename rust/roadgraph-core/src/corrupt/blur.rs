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
/// (so that it vectorises): straight from `src` where a block's taps lie inside the row, else
/// from a window of the row with its edge pixels replicated (a last partial block overlaps
/// the previous one, or, in a row part narrower than 8, is computed whole and cut).
#[inline(always)]
pub(super) fn conv_h<const K: usize>(k: &[f32; K], src: &[f32], out: &mut [f32], c0: usize, c1: usize) {
    let (n, r) = (src.len(), K / 2);
    if n == 0 || c0 >= c1 {
        return;
    }
    if c1 - c0 < 8 {
        // (the same sums as a block's lanes)
        for (j, o) in out[c0..c1].iter_mut().enumerate().map(|(l, o)| (c0 + l, o)) {
            let mut acc = 0.0f32;
            for (q, &kq) in k.iter().enumerate() {
                acc += kq * src[(j + q).saturating_sub(r).min(n - 1)];
            }
            *o = acc;
        }
        return;
    }
    // blocks of 8 from c0; the last one overlaps the previous one if it would pass c1 (same
    // values written twice). The K + 7 inputs of the block at j are src[j - r .. j + r + 8),
    // edges replicated.
    let mut win = [0.0f32; MAX_TAPS + 7];
    let mut j0 = c0;
    loop {
        let j = j0.min(c1 - 8);
        let o = &mut out[j..j + 8];
        if j >= r && j + r + 8 <= n {
            block(k, &src[j - r..j + r + 8], o);
        } else {
            for (t, w) in win[..K + 7].iter_mut().enumerate() {
                *w = src[(j + t).saturating_sub(r).min(n - 1)];
            }
            block(k, &win[..K + 7], o);
        }
        j0 += 8;
        if j0 >= c1 {
            break;
        }
    }
}

/// 8 columns of a blur pass from the `K + 7` values of `win`: `out[l] = sum_q k[q] win[q + l]`.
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

/// Columns `j..j + 8` of the vertical blur pass: `sum_q k[q] * rows[q][j + l]`, taps in order.
#[inline(always)]
pub(super) fn conv_v_block<const K: usize>(k: &[f32; K], rows: &[&[f32]; K], j: usize) -> [f32; 8] {
    let mut acc = [0.0f32; 8];
    for (q, &kq) in k.iter().enumerate() {
        let v = &rows[q][j..j + 8];
        for l in 0..8 {
            acc[l] += kq * v[l];
        }
    }
    acc
}

/// Column `j` of the vertical blur pass (the same sum as [`conv_v_block`]).
#[inline(always)]
pub(super) fn conv_v_cell<const K: usize>(k: &[f32; K], rows: &[&[f32]; K], j: usize) -> f32 {
    let mut acc = 0.0f32;
    for (q, &kq) in k.iter().enumerate() {
        acc += kq * rows[q][j];
    }
    acc
}
