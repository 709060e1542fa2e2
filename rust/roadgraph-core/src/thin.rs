//! Topology-preserving thinning to a 1-px, 8-connected skeleton, and width normalisation.
//!
//! # Algorithm
//! Iterative border peeling with four subfields, bit-parallel (64 pixels per `u64`).
//! Road = 8-connected foreground, background 4-connected (the usual pair for skeletons).
//!
//! Each iteration
//! 1. fixes the *candidates*: road pixels with a background 4-neighbour and at least two
//!    road neighbours (not end points), both judged at the start of the iteration (so exactly
//!    one layer is peeled per iteration, evenly from every side, the skeleton stays centred,
//!    and corners exposed during the iteration do not turn into spurs);
//! 2. visits the four subfields `(row parity, column parity)` in turn and deletes, in
//!    parallel, every candidate of the subfield that is a *simple* pixel (Yokoi 8-connectivity
//!    number 1) in the current image.
//!
//! No two pixels of one subfield are 8-adjacent, so deleting simple pixels of one subfield in
//! parallel is the same as deleting them one by one: every step removes a simple pixel, which
//! by definition changes neither the road components nor the holes. The topology of the
//! input is therefore preserved exactly (no broken roads, no new or lost holes). The loop
//! stops when an iteration deletes nothing; then no remaining pixel is a deletable border
//! pixel, i.e. the skeleton is 1 px wide (apart from junction centres).
//!
//! After the first iteration only pixels next to a pixel deleted in the previous iteration
//! can change state, so candidates are restricted to those (the rest were already found
//! non-deletable); this makes late iterations cheap.
//!
//! Rows are stored as two planes (even and odd rows, with one zero padding row above and
//! below and one zero padding word on each side). A subfield pass only writes rows of one
//! parity and only reads the other parity's rows, so rows are processed in parallel (rayon)
//! without locks. Memory: about 3 bits per pixel besides the input and the output image.

use rayon::prelude::*;

use crate::raster::{bits, check_size};
use crate::{Error, Result};

const EVEN: u64 = 0x5555_5555_5555_5555;
const ODD: u64 = 0xAAAA_AAAA_AAAA_AAAA;

/// Row-parity-split bit image with padding (see module docs).
#[derive(Default)]
struct Planes {
    /// words per row, including the two padding words
    ww: usize,
    /// rows[p] holds rows r = 2 i + p, r in 0..h+2 (r = y + 1; r = 0 and h + 1 are padding)
    rows: [Vec<u64>; 2],
}

impl Planes {
    /// Size for a `w` x `h` image and zero everything (reusing the allocation).
    fn reset(&mut self, w: usize, h: usize) -> Result<()> {
        let ww = w.div_ceil(64) + 2;
        let nr = h + 2;
        self.ww = ww;
        for (p, n) in [(0, rows_of(0, nr) * ww), (1, rows_of(1, nr) * ww)] {
            let v = &mut self.rows[p];
            v.clear();
            v.try_reserve_exact(n)
                .map_err(|_| Error::arg("image", format!("cannot allocate {} bytes of work space", n * 8)))?;
            v.resize(n, 0);
        }
        Ok(())
    }
    #[inline]
    fn row(&self, r: usize) -> &[u64] {
        let i = (r >> 1) * self.ww;
        &self.rows[r & 1][i..i + self.ww]
    }
}

fn reset_flags(v: &mut Vec<u8>, n: usize) {
    v.clear();
    v.resize(n, 0);
}

#[inline(always)]
fn west(row: &[u64], k: usize) -> u64 {
    (row[k] << 1) | (row[k - 1] >> 63)
}
#[inline(always)]
fn east(row: &[u64], k: usize) -> u64 {
    (row[k] >> 1) | (row[k + 1] << 63)
}

/// Simple-pixel mask (Yokoi 8-connectivity number == 1) for word `k` of row `cur`, with the
/// rows `up` / `dn` around it.
#[inline(always)]
fn simple(up: &[u64], cur: &[u64], dn: &[u64], k: usize) -> u64 {
    let n = up[k];
    let s = dn[k];
    let e = east(cur, k);
    let w = west(cur, k);
    let ne = east(up, k);
    let nw = west(up, k);
    let se = east(dn, k);
    let sw = west(dn, k);
    // Yokoi 8-connectivity number terms (neighbours E, NE, N, NW, W, SW, S, SE in order)
    let t1 = !e & (ne | n);
    let t3 = !n & (nw | w);
    let t5 = !w & (sw | s);
    let t7 = !s & (se | e);
    let ab = t1 | t3;
    let cd = t5 | t7;
    let two = (t1 & t3) | (t5 & t7) | (ab & cd);
    (ab | cd) & !two
}

/// Border pixels (a background 4-neighbour) with at least two road neighbours (not end
/// points) for word `k`.
#[inline(always)]
fn border_non_end(up: &[u64], cur: &[u64], dn: &[u64], k: usize) -> u64 {
    let n = up[k];
    let s = dn[k];
    let e = east(cur, k);
    let w = west(cur, k);
    let border = cur[k] & !(n & s & e & w);
    if border == 0 {
        return 0;
    }
    let mut one8 = 0u64;
    let mut two8 = 0u64;
    for v in [n, s, e, w, east(up, k), west(up, k), east(dn, k), west(dn, k)] {
        two8 |= one8 & v;
        one8 |= v;
    }
    border & two8
}

/// Number of rows (padding included) of parity `p` among `nr` rows.
#[inline]
fn rows_of(p: usize, nr: usize) -> usize {
    if p == 0 {
        nr.div_ceil(2)
    } else {
        nr / 2
    }
}

/// Rows processed per rayon task.
const ROWS_PER_TASK: usize = 32;

/// Reusable thinning state: the image, the candidates, the pixels deleted this iteration,
/// and per-row flags (any candidate / any deletion) that let passes skip idle rows.
#[derive(Default)]
pub struct Thinner {
    h: usize,
    f: Planes,
    c: Planes,
    d: Planes,
    cflag: [Vec<u8>; 2],
    dflag: [Vec<u8>; 2],
    parallel: bool,
    #[cfg(target_arch = "x86_64")]
    small: small::Small,
}

impl Thinner {
    /// An empty state; buffers are sized by [`Thinner::thin`].
    pub fn new(parallel: bool) -> Self {
        Thinner { parallel, ..Default::default() }
    }

    fn reset(&mut self, w: usize, h: usize) -> Result<()> {
        self.h = h;
        self.f.reset(w, h)?;
        self.c.reset(w, h)?;
        self.d.reset(w, h)?;
        let nr = h + 2;
        for p in 0..2 {
            reset_flags(&mut self.cflag[p], rows_of(p, nr));
            reset_flags(&mut self.dflag[p], rows_of(p, nr));
        }
        Ok(())
    }

    fn load(&mut self, img: &[u8], w: usize) {
        let ww = self.f.ww;
        let h = self.h;
        for p in 0..2 {
            let rows = &mut self.f.rows[p];
            let work = |(i, out): (usize, &mut [u64])| {
                let r = 2 * i + p;
                if r >= 1 && r <= h {
                    bits::pack(&img[(r - 1) * w..r * w], &mut out[1..ww - 1]);
                }
            };
            if self.parallel {
                rows.par_chunks_mut(ww).enumerate().for_each(work);
            } else {
                rows.chunks_mut(ww).enumerate().for_each(work);
            }
        }
    }

    fn store(&self, out: &mut [u8], w: usize) {
        let ww = self.f.ww;
        let work = |(y, dst): (usize, &mut [u8])| bits::expand(&self.f.row(y + 1)[1..ww - 1], dst, false);
        if self.parallel {
            out.par_chunks_mut(w).enumerate().for_each(work);
        } else {
            out.chunks_mut(w).enumerate().for_each(work);
        }
        bits::fence();
    }

    /// Candidates = border non-end pixels (next to a deletion of the last iteration unless
    /// `first`), with per-row flags. Clears the deletion planes afterwards.
    fn candidates(&mut self, first: bool) {
        let (ww, h) = (self.f.ww, self.h);
        let f = &self.f;
        let d = &self.d;
        let dflag = &self.dflag;
        for p in 0..2 {
            let q = 1 - p;
            let work = |i: usize, out: &mut [u64], flag: &mut u8| {
                let r = 2 * i + p;
                *flag = 0;
                if r == 0 || r > h {
                    return;
                }
                let (up, cur, dn) = (f.row(r - 1), f.row(r), f.row(r + 1));
                let mut any = 0u64;
                if first {
                    for k in 1..ww - 1 {
                        let c = border_non_end(up, cur, dn, k);
                        out[k] = c;
                        any |= c;
                    }
                } else {
                    // rows r - 1 and r + 1 live in the other plane at i + p - 1 and i + p
                    if dflag[p][i] | dflag[q][i + p - 1] | dflag[q].get(i + p).copied().unwrap_or(0) == 0 {
                        return;
                    }
                    let (du, dc, dd) = (d.row(r - 1), d.row(r), d.row(r + 1));
                    let mut prev = 0u64;
                    let mut this = du[1] | dc[1] | dd[1];
                    for k in 1..ww - 1 {
                        let next = du[k + 1] | dc[k + 1] | dd[k + 1];
                        let near = this | (this << 1) | (prev >> 63) | (this >> 1) | (next << 63);
                        let c = if near == 0 { 0 } else { border_non_end(up, cur, dn, k) & near };
                        out[k] = c;
                        any |= c;
                        prev = this;
                        this = next;
                    }
                }
                *flag = (any != 0) as u8;
            };
            let (rows, flags) = (&mut self.c.rows[p], &mut self.cflag[p]);
            if self.parallel {
                rows.par_chunks_mut(ww).zip(flags.par_iter_mut()).enumerate().for_each(|(i, (o, fl))| work(i, o, fl));
            } else {
                rows.chunks_mut(ww).zip(flags.iter_mut()).enumerate().for_each(|(i, (o, fl))| work(i, o, fl));
            }
        }
        for p in 0..2 {
            let clear = |(row, fl): (&mut [u64], &mut u8)| {
                if *fl != 0 {
                    row.fill(0);
                    *fl = 0;
                }
            };
            let (rows, flags) = (&mut self.d.rows[p], &mut self.dflag[p]);
            if self.parallel {
                rows.par_chunks_mut(ww).zip(flags.par_iter_mut()).for_each(clear);
            } else {
                rows.chunks_mut(ww).zip(flags.iter_mut()).for_each(clear);
            }
        }
    }

    /// One subfield pass over rows of parity `p`, columns selected by `mask`. Returns whether
    /// anything was deleted.
    fn pass(&mut self, p: usize, mask: u64) -> bool {
        let (ww, h) = (self.f.ww, self.h);
        let [f0, f1] = &mut self.f.rows;
        let (fp, fq): (&mut Vec<u64>, &Vec<u64>) = if p == 0 { (f0, &*f1) } else { (f1, &*f0) };
        let cp = &self.c.rows[p];
        let cf = &self.cflag[p];
        let dp = &mut self.d.rows[p];
        let df = &mut self.dflag[p];
        let task = |t: usize, fchunk: &mut [u64], dchunk: &mut [u64], dfl: &mut [u8]| -> bool {
            let mut any = false;
            for (j, ((cur, drow), dfj)) in fchunk.chunks_mut(ww).zip(dchunk.chunks_mut(ww)).zip(dfl.iter_mut()).enumerate() {
                let i = t * ROWS_PER_TASK + j;
                let r = 2 * i + p;
                if r == 0 || r > h || cf[i] == 0 {
                    continue;
                }
                let cand = &cp[i * ww..(i + 1) * ww];
                let iu = i + p - 1; // row r - 1 in the other plane
                let id = i + p; // row r + 1
                let up = &fq[iu * ww..(iu + 1) * ww];
                let dn = &fq[id * ww..(id + 1) * ww];
                let mut row_any = 0u64;
                for k in 1..ww - 1 {
                    let c = cand[k] & mask & cur[k];
                    if c == 0 {
                        continue;
                    }
                    let del = c & simple(up, cur, dn, k);
                    cur[k] &= !del;
                    drow[k] |= del;
                    row_any |= del;
                }
                if row_any != 0 {
                    *dfj = 1;
                    any = true;
                }
            }
            any
        };
        let chunk = ROWS_PER_TASK * ww;
        if self.parallel {
            fp.par_chunks_mut(chunk)
                .zip(dp.par_chunks_mut(chunk))
                .zip(df.par_chunks_mut(ROWS_PER_TASK))
                .enumerate()
                .map(|(t, ((fc, dc), dfl))| task(t, fc, dc, dfl))
                .reduce(|| false, |a, b| a | b)
        } else {
            let mut any = false;
            for (t, ((fc, dc), dfl)) in fp.chunks_mut(chunk).zip(dp.chunks_mut(chunk)).zip(df.chunks_mut(ROWS_PER_TASK)).enumerate() {
                any |= task(t, fc, dc, dfl);
            }
            any
        }
    }

    fn run(&mut self) -> usize {
        let mut first = true;
        let mut iterations = 0;
        loop {
            self.candidates(first);
            first = false;
            let mut changed = false;
            for (p, m) in [(0, EVEN), (1, ODD), (0, ODD), (1, EVEN)] {
                changed |= self.pass(p, m);
            }
            iterations += 1;
            if !changed {
                return iterations;
            }
        }
    }

    /// Thin `img` (`w` x `h`, nonzero = road) into the state; returns the iteration count.
    fn thin_state(&mut self, img: &[u8], w: usize, h: usize) -> Result<usize> {
        check_image(img, w, h)?;
        self.reset(w, h)?;
        self.load(img, w);
        Ok(self.run())
    }

    /// Thin `img` (`w` x `h`, nonzero = road) into `out` (0/1, every byte written).
    pub fn thin(&mut self, img: &[u8], w: usize, h: usize, out: &mut [u8]) -> Result<()> {
        self.thin_with(img, w, h, out, true)
    }

    /// [`Thinner::thin`], optionally without the small-image fast path (for tests).
    fn thin_with(&mut self, img: &[u8], w: usize, h: usize, out: &mut [u8], fast: bool) -> Result<()> {
        if out.len() != img.len() {
            return Err(Error::arg("out", "output buffer size differs from the image's"));
        }
        #[cfg(target_arch = "x86_64")]
        if fast && w <= 128 && !self.parallel {
            check_image(img, w, h)?;
            self.small.thin(img, w, h, out);
            return Ok(());
        }
        let _ = fast;
        self.thin_state(img, w, h)?;
        self.store(out, w);
        Ok(())
    }
}


/// The same algorithm for images at most 128 px wide (the layouts' size), one row per SSE2
/// register (x86_64 baseline): no padding words, no bounds checks, `andnot` in one
/// instruction. Results are bit-identical to the general path (tested).
#[cfg(target_arch = "x86_64")]
mod small {
    use super::{EVEN, ODD};
    use crate::raster::bits;
    use std::arch::x86_64::*;

    #[derive(Default)]
    pub struct Small {
        f: Vec<__m128i>,
        c: Vec<__m128i>,
        d: Vec<__m128i>,
        cflag: Vec<bool>,
        dflag: Vec<bool>,
    }

    // SAFETY (all functions here): SSE2 is part of the x86_64 baseline.
    #[inline(always)]
    fn west(v: __m128i) -> __m128i {
        unsafe { _mm_or_si128(_mm_slli_epi64(v, 1), _mm_srli_epi64(_mm_slli_si128(v, 8), 63)) }
    }
    #[inline(always)]
    fn east(v: __m128i) -> __m128i {
        unsafe { _mm_or_si128(_mm_srli_epi64(v, 1), _mm_slli_epi64(_mm_srli_si128(v, 8), 63)) }
    }
    #[inline(always)]
    fn or(a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_or_si128(a, b) }
    }
    #[inline(always)]
    fn and(a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_and_si128(a, b) }
    }
    /// `!a & b`
    #[inline(always)]
    fn andnot(a: __m128i, b: __m128i) -> __m128i {
        unsafe { _mm_andnot_si128(a, b) }
    }
    #[inline(always)]
    fn zero() -> __m128i {
        unsafe { _mm_setzero_si128() }
    }
    #[inline(always)]
    fn is_zero(v: __m128i) -> bool {
        unsafe { _mm_movemask_epi8(_mm_cmpeq_epi8(v, _mm_setzero_si128())) == 0xffff }
    }
    #[inline(always)]
    fn splat(m: u64) -> __m128i {
        unsafe { _mm_set1_epi64x(m as i64) }
    }

    #[inline(always)]
    fn simple(up: __m128i, cur: __m128i, dn: __m128i) -> __m128i {
        let (n, s, e, w) = (up, dn, east(cur), west(cur));
        let (ne, nw, se, sw) = (east(up), west(up), east(dn), west(dn));
        let t1 = andnot(e, or(ne, n));
        let t3 = andnot(n, or(nw, w));
        let t5 = andnot(w, or(sw, s));
        let t7 = andnot(s, or(se, e));
        let ab = or(t1, t3);
        let cd = or(t5, t7);
        let two = or(or(and(t1, t3), and(t5, t7)), and(ab, cd));
        andnot(two, or(ab, cd))
    }

    #[inline(always)]
    fn border_non_end(up: __m128i, cur: __m128i, dn: __m128i) -> __m128i {
        let (n, s, e, w) = (up, dn, east(cur), west(cur));
        let border = andnot(and(and(n, s), and(e, w)), cur);
        if is_zero(border) {
            return border;
        }
        let mut one8 = zero();
        let mut two8 = zero();
        for v in [n, s, e, w, east(up), west(up), east(dn), west(dn)] {
            two8 = or(two8, and(one8, v));
            one8 = or(one8, v);
        }
        and(border, two8)
    }

    impl Small {
        /// Thin `img` (`w <= 128` wide) into `out`.
        pub fn thin(&mut self, img: &[u8], w: usize, h: usize, out: &mut [u8]) {
            debug_assert!(w <= 128);
            let nr = h + 2;
            for v in [&mut self.f, &mut self.c, &mut self.d] {
                v.clear();
                v.resize(nr, zero());
            }
            for v in [&mut self.cflag, &mut self.dflag] {
                v.clear();
                v.resize(nr, false);
            }
            let mut words = [0u64; 2];
            for y in 0..h {
                bits::pack(&img[y * w..(y + 1) * w], &mut words);
                if w <= 64 {
                    words[1] = 0;
                }
                self.f[y + 1] = unsafe { _mm_set_epi64x(words[1] as i64, words[0] as i64) };
            }
            let mut first = true;
            loop {
                self.candidates(h, first);
                first = false;
                let mut changed = false;
                for (p, m) in [(0, EVEN), (1, ODD), (0, ODD), (1, EVEN)] {
                    changed |= self.pass(h, p, splat(m));
                }
                if !changed {
                    break;
                }
            }
            for y in 0..h {
                unsafe { _mm_storeu_si128(words.as_mut_ptr() as *mut __m128i, self.f[y + 1]) };
                bits::expand(&words, &mut out[y * w..(y + 1) * w], false);
            }
            bits::fence();
        }

        fn candidates(&mut self, h: usize, first: bool) {
            let (f, d) = (&self.f, &self.d);
            for r in 1..=h {
                if !first && !(self.dflag[r - 1] | self.dflag[r] | self.dflag[r + 1]) {
                    self.cflag[r] = false;
                    continue;
                }
                let mut c = border_non_end(f[r - 1], f[r], f[r + 1]);
                if !first {
                    let near = or(or(d[r - 1], d[r]), d[r + 1]);
                    c = and(c, or(or(near, west(near)), east(near)));
                }
                self.c[r] = c;
                self.cflag[r] = !is_zero(c);
            }
            for r in 0..h + 2 {
                if self.dflag[r] {
                    self.d[r] = zero();
                    self.dflag[r] = false;
                }
            }
        }

        fn pass(&mut self, h: usize, p: usize, mask: __m128i) -> bool {
            let mut any = false;
            let start = if p == 0 { 2 } else { 1 };
            let mut r = start;
            while r <= h {
                if self.cflag[r] {
                    let cur = self.f[r];
                    let c = and(and(self.c[r], mask), cur);
                    if !is_zero(c) {
                        let del = and(c, simple(self.f[r - 1], cur, self.f[r + 1]));
                        if !is_zero(del) {
                            self.f[r] = andnot(del, cur);
                            self.d[r] = or(self.d[r], del);
                            self.dflag[r] = true;
                            any = true;
                        }
                    }
                }
                r += 2;
            }
            any
        }
    }
}

fn check_image(img: &[u8], w: usize, h: usize) -> Result<()> {
    check_size("image", w, h)?;
    if img.len() != w * h {
        return Err(Error::arg("image", format!("buffer of {} bytes does not hold {w} x {h} pixels", img.len())));
    }
    Ok(())
}

/// Thin one `w` x `h` road mask (row-major, nonzero = road) into `out` (0/1), using rayon
/// across rows when `parallel`.
pub fn thin_into(img: &[u8], w: usize, h: usize, out: &mut [u8], parallel: bool) -> Result<()> {
    Thinner::new(parallel).thin(img, w, h, out)
}

/// Thin one `w` x `h` road mask (row-major, nonzero = road): a new 0/1 image. Rows are
/// processed in parallel for large images.
///
/// ```
/// let (w, h) = (32, 16);
/// let mut img = vec![0u8; w * h];
/// for y in 5..10 { for x in 2..30 { img[y * w + x] = 1; } }
/// let sk = roadgraph_core::thin::thin(&img, w, h).unwrap();
/// assert!(sk.iter().filter(|&&v| v == 1).count() < 32);
/// assert!((6..26).all(|x| sk[7 * w + x] == 1));
/// ```
pub fn thin(img: &[u8], w: usize, h: usize) -> Result<Vec<u8>> {
    check_image(img, w, h)?;
    let mut out = crate::raster::try_zeroed("image", w * h)?;
    thin_into(img, w, h, &mut out, w * h >= 1 << 16)?;
    Ok(out)
}

/// Thin a batch of `n` masks of `w` x `h` (contiguous), images in parallel, into `out`.
pub fn thin_batch_into(imgs: &[u8], n: usize, w: usize, h: usize, out: &mut [u8]) -> Result<()> {
    let px = check_size("images", w, h)?;
    if n.checked_mul(px) != Some(imgs.len()) || out.len() != imgs.len() {
        return Err(Error::arg("images", format!("buffer of {} bytes does not hold {n} x {h} x {w}", imgs.len())));
    }
    if n == 0 {
        return Ok(());
    }
    let inner_parallel = n < rayon::current_num_threads() * 2 && px >= 1 << 16;
    let per = (n / (rayon::current_num_threads() * 8)).clamp(1, 64);
    imgs.par_chunks(px * per).zip(out.par_chunks_mut(px * per)).try_for_each_init(
        || Thinner::new(inner_parallel),
        |t, (src, dst)| {
            for (s, d) in src.chunks(px).zip(dst.chunks_mut(px)) {
                t.thin(s, w, h, d)?;
            }
            Ok(())
        },
    )
}

/// Thin a batch: a new (n, h, w) 0/1 buffer.
pub fn thin_batch(imgs: &[u8], n: usize, w: usize, h: usize) -> Result<Vec<u8>> {
    let px = check_size("images", w, h)?;
    let total = n.checked_mul(px).ok_or_else(|| Error::arg("images", "batch too large"))?;
    let mut out = crate::raster::try_zeroed("images", total)?;
    thin_batch_into(imgs, n, w, h, &mut out)?;
    Ok(out)
}

/// Bit row `src` (data words at `[1..ww-1]`) dilated horizontally by `r` pixels each side,
/// OR-ed into `dst`.
fn or_dilated(src: &[u64], r: usize, dst: &mut [u64], tmp: &mut Vec<u64>) {
    let ww = src.len();
    tmp.clear();
    tmp.extend_from_slice(src);
    // doubling: after each step tmp covers [-done, done]
    let mut done = 0usize;
    let mut shifted = vec![0u64; ww];
    while done < r {
        let s = (done + 1).min(r - done);
        // tmp |= tmp shifted left by s | tmp shifted right by s
        shifted.copy_from_slice(tmp);
        shift_or(&shifted, s, tmp);
        done += s;
    }
    for k in 1..ww - 1 {
        dst[k] |= tmp[k];
    }
}

/// `acc |= src << s | src >> s` in pixel terms (both directions), for `s >= 1`.
fn shift_or(src: &[u64], s: usize, acc: &mut [u64]) {
    let ww = src.len();
    let (wq, b) = (s / 64, s % 64);
    for k in 1..ww - 1 {
        // pixel x gets pixel x - s (west) and x + s (east)
        let mut v = 0u64;
        if k >= wq + 1 {
            let i = k - wq;
            v |= if b == 0 { src[i] } else { (src[i] << b) | (src[i - 1] >> (64 - b)) };
        } else if k == wq && b != 0 {
            v |= src[0] >> (64 - b);
        }
        if k + wq + 1 < ww {
            let i = k + wq;
            v |= if b == 0 { src[i] } else { (src[i] >> b) | (src[i + 1] << (64 - b)) };
        } else if k + wq < ww && b != 0 {
            v |= src[k + wq] >> b;
        }
        acc[k] |= v;
    }
}

/// Redraw skeleton pixels (bits) as discs of diameter `width` into `out` (0/1 bytes).
fn stamp_discs(sk: &Planes, w: usize, h: usize, width: f32, out: &mut [u8], parallel: bool) {
    let r = (width.max(0.0) as f64) * 0.5;
    let rr = r.floor() as isize;
    // half widths per row offset: pixel centres (dx, dy) with dx^2 + dy^2 <= r^2
    let half: Vec<usize> = (-rr..=rr).map(|dy| (r * r - (dy * dy) as f64).max(0.0).sqrt().floor() as usize).collect();
    let ww = sk.ww;
    let work = |(y, dst): (usize, &mut [u8])| {
        let mut acc = vec![0u64; ww];
        let mut tmp = Vec::with_capacity(ww);
        for (j, dy) in (-rr..=rr).enumerate() {
            let sy = y as isize + dy;
            if sy < 0 || sy >= h as isize {
                continue;
            }
            let row = sk.row(sy as usize + 1);
            if row.iter().all(|&v| v == 0) {
                continue;
            }
            if half[j] == 0 {
                for k in 1..ww - 1 {
                    acc[k] |= row[k];
                }
            } else {
                or_dilated(row, half[j], &mut acc, &mut tmp);
            }
        }
        // clear bits beyond w in the last data word
        let last = w.div_ceil(64);
        if w % 64 != 0 {
            acc[last] &= (1u64 << (w % 64)) - 1;
        }
        bits::expand(&acc[1..ww - 1], dst, false);
    };
    if parallel {
        out.par_chunks_mut(w).enumerate().for_each(work);
    } else {
        out.chunks_mut(w).enumerate().for_each(work);
    }
}

fn check_width(width: f32) -> Result<()> {
    if !width.is_finite() || width < 0.0 || width > 1e4 {
        return Err(Error::arg("width", format!("must be finite and in [0, 10000], got {width}")));
    }
    Ok(())
}

/// Thin, then redraw each skeleton pixel as a disc of diameter `width` (pixel centres within
/// `width / 2`), into `out` (0/1).
pub fn normalize_width_into(img: &[u8], w: usize, h: usize, width: f32, out: &mut [u8], parallel: bool) -> Result<()> {
    check_image(img, w, h)?;
    check_width(width)?;
    if out.len() != img.len() {
        return Err(Error::arg("out", "output buffer size differs from the image's"));
    }
    let mut t = Thinner::new(parallel);
    t.thin_state(img, w, h)?;
    stamp_discs(&t.f, w, h, width, out, parallel);
    Ok(())
}

/// [`normalize_width_into`] into a new image.
pub fn normalize_width(img: &[u8], w: usize, h: usize, width: f32) -> Result<Vec<u8>> {
    check_image(img, w, h)?;
    check_width(width)?;
    let mut out = crate::raster::try_zeroed("image", w * h)?;
    normalize_width_into(img, w, h, width, &mut out, w * h >= 1 << 16)?;
    Ok(out)
}

/// [`normalize_width`] for a batch of `n` images (in parallel).
pub fn normalize_width_batch(imgs: &[u8], n: usize, w: usize, h: usize, width: f32) -> Result<Vec<u8>> {
    let px = check_size("images", w, h)?;
    check_width(width)?;
    if n.checked_mul(px) != Some(imgs.len()) {
        return Err(Error::arg("images", format!("buffer of {} bytes does not hold {n} x {h} x {w}", imgs.len())));
    }
    let mut out = crate::raster::try_zeroed("images", imgs.len())?;
    if n == 0 {
        return Ok(out);
    }
    let inner_parallel = n < rayon::current_num_threads() * 2 && px >= 1 << 16;
    imgs.par_chunks(px)
        .zip(out.par_chunks_mut(px))
        .with_max_len(1)
        .try_for_each(|(src, dst)| normalize_width_into(src, w, h, width, dst, inner_parallel))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::Canvas;
    use proptest::prelude::*;

    /// Number of 8-connected foreground components and 4-connected background components
    /// (the image padded with background, so the outside is one background component).
    fn topo(img: &[u8], w: usize, h: usize) -> (usize, usize) {
        let (pw, ph) = (w + 2, h + 2);
        let mut pad = vec![0u8; pw * ph];
        for y in 0..h {
            for x in 0..w {
                pad[(y + 1) * pw + x + 1] = (img[y * w + x] != 0) as u8;
            }
        }
        let count = |val: u8, eight: bool| {
            let mut seen = vec![false; pw * ph];
            let mut n = 0;
            for s in 0..pw * ph {
                if pad[s] != val || seen[s] {
                    continue;
                }
                n += 1;
                seen[s] = true;
                let mut st = vec![s];
                while let Some(p) = st.pop() {
                    let (x, y) = ((p % pw) as i64, (p / pw) as i64);
                    for dy in -1i64..=1 {
                        for dx in -1i64..=1 {
                            if (dx == 0 && dy == 0) || (!eight && dx != 0 && dy != 0) {
                                continue;
                            }
                            let (nx, ny) = (x + dx, y + dy);
                            if nx < 0 || ny < 0 || nx >= pw as i64 || ny >= ph as i64 {
                                continue;
                            }
                            let q = ny as usize * pw + nx as usize;
                            if pad[q] == val && !seen[q] {
                                seen[q] = true;
                                st.push(q);
                            }
                        }
                    }
                }
            }
            n
        };
        (count(1, true), count(0, false))
    }

    /// Thin in the thinning sense: no road pixel is simple (checked by local flood fills,
    /// independent of the implementation's formula) unless it is an end point (< 2 neighbours).
    fn is_thin(sk: &[u8], w: usize, h: usize) -> bool {
        let g = |x: i64, y: i64| x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && sk[y as usize * w + x as usize] != 0;
        // neighbour offsets in a 3x3 window, index = (dy + 1) * 3 + (dx + 1)
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                if !g(x, y) {
                    continue;
                }
                let mut nb = [false; 9];
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        nb[((dy + 1) * 3 + dx + 1) as usize] = (dx != 0 || dy != 0) && g(x + dx, y + dy);
                    }
                }
                let count = nb.iter().filter(|&&v| v).count();
                if count < 2 {
                    continue;
                }
                // components among the 8 neighbours: fg 8-connected, bg 4-connected (and 4-adjacent to centre)
                let comps = |val: bool, eight: bool| {
                    let mut seen = [false; 9];
                    let mut n = 0;
                    for s in 0..9 {
                        if s == 4 || nb[s] != val || seen[s] {
                            continue;
                        }
                        if !val && s % 2 == 0 {
                            continue; // bg components must touch the centre 4-adjacently: start from 4-neighbours
                        }
                        n += 1;
                        seen[s] = true;
                        let mut st = vec![s];
                        while let Some(p) = st.pop() {
                            let (px, py) = ((p % 3) as i64, (p / 3) as i64);
                            for q in 0..9usize {
                                if q == 4 || seen[q] || nb[q] != val {
                                    continue;
                                }
                                let (qx, qy) = ((q % 3) as i64, (q / 3) as i64);
                                let (ddx, ddy) = ((qx - px).abs(), (qy - py).abs());
                                let adj = if eight { ddx <= 1 && ddy <= 1 } else { ddx + ddy == 1 };
                                if adj {
                                    seen[q] = true;
                                    st.push(q);
                                }
                            }
                        }
                    }
                    n
                };
                if comps(true, true) == 1 && comps(false, false) == 1 {
                    return false;
                }
            }
        }
        true
    }

    fn no_2x2(sk: &[u8], w: usize, h: usize) -> bool {
        (0..h - 1).all(|y| (0..w - 1).all(|x| !(sk[y * w + x] != 0 && sk[y * w + x + 1] != 0 && sk[(y + 1) * w + x] != 0 && sk[(y + 1) * w + x + 1] != 0)))
    }

    #[test]
    fn bar_becomes_centre_line() {
        let (w, h) = (40, 20);
        let mut img = vec![0u8; w * h];
        for y in 6..13 {
            for x in 3..37 {
                img[y * w + x] = 255;
            }
        }
        let sk = thin(&img, w, h).unwrap();
        assert!(is_thin(&sk, w, h) && no_2x2(&sk, w, h));
        assert_eq!(topo(&sk, w, h), (1, 1));
        for x in 8..32 {
            assert_eq!(sk[9 * w + x], 1, "x={x}");
        }
    }

    #[test]
    fn ring_keeps_hole_and_square_survives() {
        let (w, h) = (30, 30);
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let d = ((x as f64 - 15.0).powi(2) + (y as f64 - 15.0).powi(2)).sqrt();
                if (6.0..11.0).contains(&d) {
                    img[y * w + x] = 1;
                }
            }
        }
        img[0] = 1;
        img[1] = 1;
        img[w] = 1;
        img[w + 1] = 1; // 2x2 block: must not vanish
        let sk = thin(&img, w, h).unwrap();
        assert_eq!(topo(&sk, w, h), topo(&img, w, h));
        assert_eq!(topo(&sk, w, h), (2, 2));
        assert!(is_thin(&sk, w, h));
    }

    #[test]
    fn errors() {
        assert!(thin(&[], 0, 0).is_err());
        assert!(thin(&[0; 5], 2, 2).is_err());
        assert!(thin_batch(&[0; 8], 3, 2, 2).is_err());
        assert!(thin_batch(&[], 0, 2, 2).unwrap().is_empty());
        assert!(normalize_width(&[0; 4], 2, 2, f32::NAN).is_err());
        assert!(normalize_width(&[0; 4], 2, 2, -1.0).is_err());
    }

    #[test]
    fn batch_equals_single_and_parallel_equals_serial() {
        let (w, h, n) = (70, 50, 5);
        let mut imgs = vec![0u8; n * w * h];
        for i in 0..n {
            let mut c = Canvas::new(&mut imgs[i * w * h..(i + 1) * w * h], w, h).unwrap();
            c.segment([5.0, 5.0 + i as f32], [60.0, 40.0], 4.0 + i as f32, 1);
            c.segment([35.0, 0.0], [35.0, 49.0], 6.0, 1);
        }
        let b = thin_batch(&imgs, n, w, h).unwrap();
        for i in 0..n {
            let one = &imgs[i * w * h..(i + 1) * w * h];
            let s = thin(one, w, h).unwrap();
            let mut p = vec![0u8; w * h];
            thin_into(one, w, h, &mut p, true).unwrap();
            assert_eq!(&b[i * w * h..(i + 1) * w * h], &s[..]);
            assert_eq!(p, s);
        }
    }

    #[test]
    fn normalize_width_draws_width() {
        let (w, h) = (60, 60);
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 20..33 {
                img[y * w + x] = 1;
            }
        }
        let out = normalize_width(&img, w, h, 5.0).unwrap();
        for y in 8..52 {
            let n: usize = out[y * w..(y + 1) * w].iter().map(|&v| v as usize).sum();
            assert_eq!(n, 5, "row {y}");
        }
        let out1 = normalize_width(&img, w, h, 0.0).unwrap();
        assert_eq!(out1, thin(&img, w, h).unwrap());
        // wide discs across word boundaries
        let out2 = normalize_width(&img, w, h, 41.0).unwrap();
        assert_eq!(out2[30 * w..31 * w].iter().map(|&v| v as usize).sum::<usize>(), 41);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn small_path_equals_general(w in 1usize..=128, h in 1usize..50, seed in any::<u64>(), density in 0.2f64..0.95) {
            let mut s = seed | 1;
            let img: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; ((s % 1000) as f64 / 1000.0 < density) as u8 }).collect();
            let mut a = vec![7u8; w * h];
            let mut b = vec![7u8; w * h];
            let mut t = Thinner::new(false);
            t.thin_with(&img, w, h, &mut a, true).unwrap();
            t.thin_with(&img, w, h, &mut b, false).unwrap();
            prop_assert_eq!(a, b);
        }

        #[test]
        fn preserves_topology_random(w in 1usize..80, h in 1usize..40, seed in any::<u64>(), density in 0.2f64..0.9) {
            let mut s = seed | 1;
            let img: Vec<u8> = (0..w * h).map(|_| { s ^= s << 13; s ^= s >> 7; s ^= s << 17; ((s % 1000) as f64 / 1000.0 < density) as u8 }).collect();
            let sk = thin(&img, w, h).unwrap();
            prop_assert_eq!(topo(&sk, w, h), topo(&img, w, h));
            prop_assert!(sk.iter().zip(&img).all(|(a, b)| *a <= *b));
            prop_assert!(is_thin(&sk, w, h));
        }

        #[test]
        fn thick_lines_thin(pts in proptest::collection::vec((0.0f32..100.0, 0.0f32..70.0), 2..6), width in 1.0f32..12.0) {
            let (w, h) = (100, 70);
            let mut img = vec![0u8; w * h];
            let pts: Vec<[f32; 2]> = pts.into_iter().map(|(x, y)| [x, y]).collect();
            Canvas::new(&mut img, w, h).unwrap().polyline(&pts, width, 1);
            let sk = thin(&img, w, h).unwrap();
            prop_assert_eq!(topo(&sk, w, h), topo(&img, w, h));
            prop_assert!(is_thin(&sk, w, h));
        }
    }
}
