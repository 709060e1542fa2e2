//! The entry points: a batch (binary or soft) or one image, split over rayon threads.

use rayon::prelude::*;

use super::params::CorruptParams;
use super::pipeline::{corrupt_one, Ctx, Scratch};
use super::reshape::reshape;
use super::upsample::Pixel;
use crate::raster::check_size;
use crate::{Error, Result};

/// Corrupt a batch `(n, h, w)` (road = nonzero) into `out` (same length): binary 0/1 when `T`
/// is `u8`, soft probabilities in [0, 1] when `T` is `f32` (thresholding them at 0.5 gives the
/// binary output exactly).
#[allow(clippy::too_many_arguments)]
pub fn corrupt_batch_into<T: Pixel>(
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
    src.par_chunks(px * per).zip(out.par_chunks_mut(px * per)).enumerate().for_each_init(Reused::take, |sc, (ci, (s, d))| {
        let sc = &mut sc.0;
        for (j, (si, di)) in s.chunks(px).zip(d.chunks_mut(px)).enumerate() {
            let index = offset.wrapping_add((ci * per + j) as u64);
            // prefetched two images ahead (the first image of a job prefetches images 1 and 2)
            let ahead = if j == 0 { 1 } else { j + 2 };
            let next = s.get(ahead * px..((j + 3) * px).min(s.len())).unwrap_or(&[]);
            if ctx.p.reshapes() {
                let mut rs = std::mem::take(&mut sc.reshaped);
                reshape(&ctx.p, w, h, ctx.seed, index, si, &mut rs, ctx.avx2);
                if ctx.p.is_pointwise_identity() {
                    for (o, &m) in di.iter_mut().zip(&rs.out) {
                        *o = T::from_mask(m);
                    }
                } else {
                    corrupt_one(&ctx, sc, &rs.out, &[], index, di);
                }
                sc.reshaped = rs;
                continue;
            }
            corrupt_one(&ctx, sc, si, next, index, di);
        }
        crate::raster::bits::fence();
    });
    Ok(())
}

/// Largest scratch (half-resolution cells) a thread keeps between batches (a 512 x 512 image;
/// larger ones, map tiles, are freed after their batch).
const KEEP_CELLS: usize = 1 << 16;

thread_local! {
    /// The thread's scratch buffers from its last batch (every image overwrites what it reads,
    /// so reusing them changes nothing but the allocations).
    static KEPT: std::cell::Cell<Option<Box<Scratch>>> = const { std::cell::Cell::new(None) };
}

/// A thread's scratch for one rayon job: taken from the thread's kept one (or new), and put
/// back when the job ends if it is small.
struct Reused(Box<Scratch>);

impl Reused {
    fn take() -> Reused {
        Reused(KEPT.with(|k| k.take()).unwrap_or_default())
    }
}

impl Drop for Reused {
    fn drop(&mut self) {
        if self.0.s.capacity() <= KEEP_CELLS {
            let sc = std::mem::take(&mut self.0);
            KEPT.with(|k| k.set(Some(sc)));
        }
    }
}

/// The soft form of [`corrupt_batch_into`] (the same generic function, named for `f32` output).
pub use corrupt_batch_into as corrupt_batch_soft_into;

/// Corrupt one `(h, w)` mask as image `index` of `seed`: a new 0/1 buffer.
pub fn corrupt(src: &[u8], w: usize, h: usize, p: &CorruptParams, seed: u64, index: u64, ego: bool) -> Result<Vec<u8>> {
    let px = check_size("masks", w, h)?;
    let mut out = crate::raster::try_zeroed("masks", px)?;
    corrupt_batch_into(src, 1, w, h, p, seed, index, ego, &mut out)?;
    Ok(out)
}
