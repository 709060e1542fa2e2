//! Smooth random fields (the boundary noise and the missing parts): random grids interpolated
//! bilinearly.

use crate::rng::SplitMix64;

/// `out[l] = g[ix[l]] + tx[l] * (g[ix[l] + 1] - g[ix[l]])` for 8 lanes, with AVX2 gathers
/// (the same operations as the portable loop: no FMA).
///
/// # Safety
/// AVX2 available; `ix[l] + 1` indexes `g` for each of the 8 readable `ix`, 8 readable `tx`
/// and 8 writable `out`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
pub(super) unsafe fn lerp_gather_avx2(g: *const f32, ix: *const u32, tx: *const f32, out: *mut f32) {
    use std::arch::x86_64::*;
    let idx = _mm256_loadu_si256(ix as *const __m256i);
    let a = _mm256_i32gather_ps::<4>(g, idx);
    let b = _mm256_i32gather_ps::<4>(g.add(1), idx);
    let t = _mm256_loadu_ps(tx);
    _mm256_storeu_ps(out, _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a))));
}

/// [`lerp_gather_avx2`] for 8 lanes whose cells `ix[l]`, `ix[l] + 1` lie in the 8 values at
/// `win` (`win` = `g + base`, `ix[l] - base` in `0..7`): two in-register permutes instead of
/// the gathers (the same arithmetic).
///
/// # Safety
/// AVX2 available; 8 readable values at `win`, `ix` and `tx`, 8 writable at `out`, and
/// `ix[l] - base` in `0..7` for every lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline] // called per block from the per-image work in pipeline.rs (another codegen unit)
pub(super) unsafe fn lerp_permute_avx2(win: *const f32, ix: *const u32, base: u32, tx: *const f32, out: *mut f32) {
    use std::arch::x86_64::*;
    let row = _mm256_loadu_ps(win);
    let idx = _mm256_sub_epi32(_mm256_loadu_si256(ix as *const __m256i), _mm256_set1_epi32(base as i32));
    let a = _mm256_permutevar8x32_ps(row, idx);
    let b = _mm256_permutevar8x32_ps(row, _mm256_add_epi32(idx, _mm256_set1_epi32(1)));
    let t = _mm256_loadu_ps(tx);
    _mm256_storeu_ps(out, _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a))));
}

/// A smooth random field: a random grid of `cell`-sized cells (half-resolution units) with a
/// random phase, interpolated bilinearly; stored as its grid rows already interpolated along
/// x (so a cell row is a lerp of two stored rows).
#[derive(Default)]
pub(super) struct Field {
    grid: Vec<f32>,
    /// `ny` rows of `wl` values.
    xrows: Vec<f32>,
    /// Per column: the grid cell to its left and the lerp weight.
    ix: Vec<u32>,
    tx: Vec<f32>,
    /// One grid row and 8 copies of its last value (the permutes' window never leaves it).
    pad: Vec<f32>,
    inv: f32,
    oy: f32,
    ny: usize,
}

impl Field {
    /// Values uniform in `[-amp, amp]`, or with `unit` `amp` times the square of a uniform in
    /// [0, 1] (mostly small, sometimes near 1).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn make(&mut self, rng: &mut SplitMix64, wl: usize, hl: usize, cell: f32, amp: f32, unit: bool, avx2: bool) {
        let _ = avx2;
        let inv = 1.0 / cell.max(1.0);
        let nx = (wl as f32 * inv).floor() as usize + 3;
        let ny = (hl as f32 * inv).floor() as usize + 3;
        let (ox, oy) = (rng.f32(), rng.f32());
        // four 16-bit uniforms per random word
        self.grid.resize((nx * ny).div_ceil(4) * 4, 0.0);
        for quad in self.grid.chunks_exact_mut(4) {
            let bits = rng.next_u64();
            for (k, g) in quad.iter_mut().enumerate() {
                let u = ((bits >> (16 * k)) & 0xffff) as f32 * (1.0 / 65535.0);
                *g = u;
            }
        }
        if unit {
            self.grid.iter_mut().for_each(|g| *g = amp * (*g * *g));
        } else {
            self.grid.iter_mut().for_each(|g| *g = amp * (2.0 * *g - 1.0));
        }
        self.ix.resize(wl, 0);
        self.tx.resize(wl, 0.0);
        for (j, (ixo, txo)) in self.ix.iter_mut().zip(self.tx.iter_mut()).enumerate() {
            // (through i32: the same values as from usize, all below 2^21, but it vectorises)
            let x = (j as i32 as f32 + 0.5) * inv + ox;
            let ix = (x as i32).min(nx as i32 - 2);
            *ixo = ix as u32;
            *txo = x - ix as f32;
        }
        self.xrows.resize(ny * wl, 0.0);
        for (g, xr) in self.grid.chunks_exact(nx).zip(self.xrows.chunks_exact_mut(wl)) {
            let mut j = 0;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                self.pad.clear();
                self.pad.extend_from_slice(g);
                self.pad.resize(nx + 8, g[nx - 1]);
                while j + 8 <= wl {
                    let (i0, i7) = (self.ix[j], self.ix[j + 7]);
                    if i7 + 1 - i0 < 8 {
                        // SAFETY: AVX2 is available (the caller checked); i0 <= nx - 2, so
                        // pad[i0..i0 + 8] is in bounds (nx + 8 values), and ix[l] - i0 lies in
                        // 0..7 (ix is non-decreasing, i7 + 1 - i0 < 8); 8 values of ix, tx
                        // and xr from j are in bounds.
                        unsafe {
                            lerp_permute_avx2(
                                self.pad[i0 as usize..].as_ptr(),
                                self.ix[j..j + 8].as_ptr(),
                                i0,
                                self.tx[j..j + 8].as_ptr(),
                                xr[j..j + 8].as_mut_ptr(),
                            )
                        };
                        j += 8;
                        continue;
                    }
                    // SAFETY: AVX2 is available (the caller checked); ix[j..j + 8] + 1 < nx =
                    // g.len(), and 8 values of ix, tx and xr from j are in bounds.
                    unsafe {
                        lerp_gather_avx2(
                            g.as_ptr(),
                            self.ix[j..j + 8].as_ptr(),
                            self.tx[j..j + 8].as_ptr(),
                            xr[j..j + 8].as_mut_ptr(),
                        )
                    };
                    j += 8;
                }
            }
            for ((o, &ix), &tx) in xr[j..].iter_mut().zip(&self.ix[j..]).zip(&self.tx[j..]) {
                let (a, b) = (g[ix as usize], g[ix as usize + 1]);
                *o = a + tx * (b - a);
            }
        }
        self.inv = inv;
        self.oy = oy;
        self.ny = ny;
    }

    /// The two stored rows around cell row `i` and the lerp weight between them.
    #[inline(always)]
    pub(super) fn rows(&self, i: usize, wl: usize) -> (&[f32], &[f32], f32) {
        let y = (i as f32 + 0.5) * self.inv + self.oy;
        let iy = (y as usize).min(self.ny - 2);
        (&self.xrows[iy * wl..][..wl], &self.xrows[(iy + 1) * wl..][..wl], y - iy as f32)
    }
}
