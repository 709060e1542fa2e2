//! Cleaning of predicted road masks before parsing: what a segmentation network predicts is
//! soft and ragged, with gaps across roads, bulges beside them and specks; this stage turns
//! it into a mask the classic parser reads as the layout a person sees.
//!
//! Every size is a multiple of the road width `w`, estimated from the mask itself by the
//! classic parser's estimate ([`crate::skeleton::road_width_from`]: road area, skeleton length
//! and tips), so the same parameters hold at any resolution. Steps, for one image:
//!
//! 1. **Hysteresis** ([`hysteresis`]): a probability map becomes a mask (pixels `>= high`, and
//!    pixels `>= low` 8-connected to them); a binary mask is used as is.
//! 2. **Road ends.** The classic parser runs up to its clean-up rules
//!    ([`crate::skeleton`]: thinning, road width, border exits, spur pruning, junction
//!    merging), which gives `w` and the dead ends with the direction of their road. Spurs
//!    shorter than `ClassicParams::spur_factor * w` are pruned there, so a bulge attached to
//!    a road (a blob up to about 2.5 widths deep) becomes neither a side road nor a road end.
//! 3. **Bridges** ([`bridge`]): the debris (components holding no road of the parser's
//!    graph) gets road ends too where a piece is elongated (at least `debris_length * w` long
//!    and `debris_ratio` times as long as wide) and another piece lies within
//!    `bridge_length * w`: a road broken into dashes has its dashes' ends facing each other
//!    across the gaps. Facing road ends within `bridge_length * w` are joined by a
//!    segment `w` wide; then rays from the other road ends cross background stretches of at
//!    most `side_length * w` and the debris of their road (pieces too small to be roads of the
//!    parser's graph), up to `chain_length * w`, and the road is extended to the first road
//!    they meet, or to the border, or over the debris. On a probability map every bridge must
//!    run over some evidence: the mean probability along its chord at least
//!    `bridge_evidence` (a chord across plain background is no gap of a road).
//! 4. **Specks and holes.** Road components not touching the image border smaller than
//!    `speck_area * w^2`, and those touching it smaller than `border_area * w^2` (a road cut
//!    by the view is real unless tiny), are dropped; holes (background components not
//!    touching the border, 4-connected) smaller than `hole_area * w^2` are filled.
//! 5. **Smoothing** (off by default): `round(smooth * w)` passes of a 3 x 3 majority filter,
//!    which straightens ragged edges (1 px bumps and dents) without cutting 2 px wide roads.
//!
//! An image that nothing changes keeps its parse: [`parse_batch`] then finishes the parse of
//! step 2 instead of parsing again, so `parse_batch(masks) == skeleton::parse_batch(clean(masks))`
//! always, at the cost of one parse on clean inputs.
//!
//! The defaults were chosen on synthetic layouts and OSM patches corrupted with the
//! project's presets (`crate::corrupt`), such that clean inputs parse as before (no topology
//! label changes; `python/roadgraph/classic.py` lists the measured figures).
//!
//! Everything is deterministic; batches run in parallel (rayon), one image per task, and the
//! result never depends on the thread count.

pub mod bridge;
pub mod hysteresis;
mod runs;
mod window;

pub use hysteresis::{check_thresholds, hysteresis_batch_into, hysteresis_into, Prob};
pub use window::{clean_window_into, Window};

use rayon::prelude::*;

use self::hysteresis::{hysteresis_bits, HystScratch};
use self::runs::{BitImg, Runs};
use crate::raster::Canvas;
use crate::skeleton::{ClassicParams, Staged};
use crate::{Error, Graph, Result};

/// Parameters of the cleaning stage; lengths are multiples of the road width `w`, areas of `w^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CleanParams {
    /// Hysteresis: pixels with probability `>= high` are road (strong), in (0, 1].
    pub high: f32,
    /// Hysteresis: pixels with probability in `[low, high)` are road when 8-connected to a
    /// strong pixel through such pixels, in (0, high].
    pub low: f32,
    /// Road components not touching the border below `speck_area * w^2` pixels are dropped.
    pub speck_area: f32,
    /// Road components touching the border below `border_area * w^2` pixels are dropped.
    pub border_area: f32,
    /// Holes (background components not touching the border) below `hole_area * w^2` are filled.
    pub hole_area: f32,
    /// `round(smooth * w)` passes of a 3 x 3 majority filter (0: none).
    pub smooth: f32,
    /// Facing road ends at most `bridge_length * w` apart are joined.
    pub bridge_length: f32,
    /// Largest angle (degrees, in [0, 90]) between a road end's direction and the line to the
    /// other end; the end-to-road rays fan out by half of it.
    pub bridge_angle: f32,
    /// Rays from road ends cross background stretches at most `side_length * w` long (0: no rays).
    pub side_length: f32,
    /// Rays from road ends reach at most `chain_length * w` (through debris; at least `side_length`).
    pub chain_length: f32,
    /// A road end's direction is taken from the point `direction_length * w` back along its road.
    pub direction_length: f32,
    /// Debris (components holding no road of the parser's graph) at least `debris_length * w`
    /// long and `debris_ratio` times as long as wide get road ends too, at both ends of its
    /// main axis (0: off).
    pub debris_ratio: f32,
    /// See `debris_ratio`.
    pub debris_length: f32,
    /// On a probability map, a bridge must run over some evidence: the mean probability
    /// along its chord (sampled every half pixel) at least `bridge_evidence`, in [0, 1]
    /// (0: off; a binary mask has no evidence to weigh, so it is not checked there).
    pub bridge_evidence: f32,
}

impl Default for CleanParams {
    fn default() -> Self {
        CleanParams {
            high: 0.5,
            low: 0.3,
            speck_area: 4.0,
            border_area: 1.0,
            hole_area: 2.0,
            smooth: 0.0,
            bridge_length: 10.0,
            bridge_angle: 30.0,
            side_length: 6.0,
            chain_length: 10.0,
            direction_length: 2.0,
            debris_ratio: 2.0,
            debris_length: 0.5,
            bridge_evidence: 0.05,
        }
    }
}

/// `fields` and `from_fields` of [`CleanParams`] from one list of its field names.
macro_rules! clean_fields {
    ($($f:ident),* $(,)?) => {
        /// `(name, value)` of every field, in declaration order (the binding exposes them).
        pub fn fields(&self) -> Vec<(&'static str, f32)> {
            vec![$((stringify!($f), self.$f)),*]
        }

        /// Build from `(name, value)` pairs over the defaults; an unknown name is an error.
        pub fn from_fields(kv: &[(&str, f32)]) -> Result<Self> {
            let mut p = CleanParams::default();
            for &(k, v) in kv {
                match k {
                    $(stringify!($f) => p.$f = v,)*
                    _ => return Err(Error::arg("params", format!("unknown cleaning parameter {k:?}"))),
                }
            }
            Ok(p)
        }
    };
}

impl CleanParams {
    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        check_thresholds(self.high, self.low)?;
        crate::error::check_non_negative(self.fields().into_iter().skip(2))?;
        if self.bridge_angle > 90.0 {
            return Err(Error::arg("bridge_angle", format!("must lie in [0, 90] degrees, got {}", self.bridge_angle)));
        }
        if self.bridge_evidence > 1.0 {
            return Err(Error::arg("bridge_evidence", format!("must lie in [0, 1], got {}", self.bridge_evidence)));
        }
        if self.smooth > 8.0 {
            return Err(Error::arg("smooth", format!("must lie in [0, 8] road widths, got {}", self.smooth)));
        }
        Ok(())
    }

    /// These thresholds with every cleaning step off: hysteresis only.
    pub fn threshold_only(&self) -> CleanParams {
        CleanParams {
            high: self.high,
            low: self.low,
            speck_area: 0.0,
            border_area: 0.0,
            hole_area: 0.0,
            smooth: 0.0,
            bridge_length: 0.0,
            side_length: 0.0,
            debris_ratio: 0.0,
            ..*self
        }
    }

    clean_fields!(
        high,
        low,
        speck_area,
        border_area,
        hole_area,
        smooth,
        bridge_length,
        bridge_angle,
        side_length,
        chain_length,
        direction_length,
        debris_ratio,
        debris_length,
        bridge_evidence
    );
}

/// What cleaning one image did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CleanReport {
    /// The road width estimate `w` (px).
    pub road_width: f32,
    /// Bridges drawn.
    pub bridges: usize,
    /// Road components dropped.
    pub specks: usize,
    /// Holes filled.
    pub holes: usize,
    /// Pixels the smoothing changed.
    pub smoothed: usize,
}

impl CleanReport {
    /// True when the output differs from the thresholded input.
    pub fn changed(&self) -> bool {
        self.bridges + self.specks + self.holes + self.smoothed > 0
    }
}

/// Reusable per-thread buffers.
#[derive(Default)]
struct Scratch {
    bits: BitImg,
    tmp: BitImg,
    hyst: HystScratch,
    runs: Runs,
    bytes: Vec<u8>,
}

/// One 3 x 3 majority pass (a pixel is road when at least 5 of its 9 neighbourhood pixels
/// are; outside the image counts as the nearest border pixel); returns the pixels changed.
fn majority(img: &mut BitImg, tmp: &mut BitImg) -> usize {
    let (w, h, k) = (img.w, img.h, img.wpr);
    tmp.reset(w, h);
    let last = img.last_mask();
    let lb = (w - 1) % 64;
    // (left, centre, right) neighbour planes of one row, border pixels replicated
    let planes = |r: &[u64], i: usize| -> (u64, u64, u64) {
        let c = r[i];
        let lcarry = if i > 0 { r[i - 1] >> 63 } else { c & 1 };
        let rcarry = if i + 1 < k { r[i + 1] << 63 } else { 0 };
        let mut rt = (c >> 1) | rcarry;
        if i + 1 == k {
            rt |= ((c >> lb) & 1) << lb;
        }
        ((c << 1) | lcarry, c, rt)
    };
    let fa = |a: u64, b: u64, c: u64| (a ^ b ^ c, (a & b) | (c & (a ^ b)));
    let mut changed = 0;
    for y in 0..h {
        let (up, mid, dn) = (img.row(y.saturating_sub(1)), img.row(y), img.row((y + 1).min(h - 1)));
        for i in 0..k {
            let (s0, c0) = {
                let (a, b, c) = planes(up, i);
                fa(a, b, c)
            };
            let (s1, c1) = {
                let (a, b, c) = planes(mid, i);
                fa(a, b, c)
            };
            let (s2, c2) = {
                let (a, b, c) = planes(dn, i);
                fa(a, b, c)
            };
            // total = (s0 + s1 + s2) + 2 (c0 + c1 + c2)
            let (s, cs) = fa(s0, s1, s2);
            let (t, ct) = fa(c0, c1, c2);
            // total = s + 2 (cs + t) + 4 ct
            let (u0, u1) = (cs ^ t, cs & t);
            // total = s + 2 u0 + 4 (u1 + ct)
            let (v0, v1) = (u1 ^ ct, u1 & ct);
            let mut out = v1 | (v0 & (u0 | s));
            if i + 1 == k {
                out &= last;
            }
            changed += (out ^ mid[i]).count_ones() as usize;
            tmp.d[y * k + i] = out;
        }
    }
    std::mem::swap(img, tmp);
    changed
}

/// Draw `bridges` `rw` px wide into `out`, reload the bit image and its components.
fn draw_bridges(bridges: &[bridge::Bridge], rw: f32, out: &mut [u8], w: usize, h: usize, sc: &mut Scratch) -> Result<usize> {
    let mut c = Canvas::new(out, w, h)?;
    for b in bridges {
        c.segment(b.a, b.b, rw, 1);
    }
    sc.bits.load(out, w, h);
    sc.runs.build(&sc.bits, true, true);
    Ok(bridges.len())
}

/// Clean one image (checked arguments) into `out` (0/1 bytes); also returns the parse of the
/// thresholded input, still to be finished, when nothing was changed.
fn clean_one(
    src: Prob<'_>,
    w: usize,
    h: usize,
    p: &CleanParams,
    cp: &ClassicParams,
    out: &mut [u8],
    sc: &mut Scratch,
) -> Result<(CleanReport, Option<Staged>)> {
    clean_one_in(src, w, h, p, cp, &Window::WHOLE, out, sc)
}

/// [`clean_one`] of a window of a larger map (`win`: the road width, and which edges are
/// cut by the window rather than the map's border).
#[allow(clippy::too_many_arguments)]
fn clean_one_in(
    src: Prob<'_>,
    w: usize,
    h: usize,
    p: &CleanParams,
    cp: &ClassicParams,
    win: &Window,
    out: &mut [u8],
    sc: &mut Scratch,
) -> Result<(CleanReport, Option<Staged>)> {
    hysteresis_bits(src, w, h, p.high, p.low, &mut sc.bits, &mut sc.hyst);
    // the thresholded mask as bytes (a binary input is read as it is)
    let mask: &[u8] = match src {
        Prob::Mask(v) => v,
        _ => {
            sc.bytes.resize(w * h, 0);
            sc.bits.store(&mut sc.bytes);
            &sc.bytes
        }
    };
    let staged = Staged::with_width(mask, w, h, cp, win.road_width)?;
    let rw = staged.road_width();
    let mut rep = CleanReport { road_width: rw, ..Default::default() };
    sc.runs.build(&sc.bits, true, true);
    let mut ends = staged.dead_ends(p.direction_length * rw);
    let roads = staged.road_points();
    sc.bits.store(out);
    let road = bridge::road_components(&roads, &sc.bits, &sc.runs);
    ends.extend(bridge::debris_ends(&road, &sc.bits, &sc.runs, p.debris_length * rw, p.debris_ratio, p.bridge_length * rw));
    if !ends.is_empty() {
        let evidence = |a: [f32; 2], b: [f32; 2]| bridge::evidence(&src, w, h, a, b).is_none_or(|m| m >= p.bridge_evidence);
        let scene = bridge::Scene { road: &road, img: &sc.bits, runs: &sc.runs, w: rw, p, ok: &evidence };
        let (pairs, used) = bridge::pairs(&ends, &scene);
        if !pairs.is_empty() {
            rep.bridges += draw_bridges(&pairs, rw, out, w, h, sc)?;
        }
        let road = if pairs.is_empty() { road } else { bridge::road_components(&roads, &sc.bits, &sc.runs) };
        let scene = bridge::Scene { road: &road, img: &sc.bits, runs: &sc.runs, w: rw, p, ok: &evidence };
        let rays = bridge::rays(&ends, &used, &scene);
        if !rays.is_empty() {
            rep.bridges += draw_bridges(&rays, rw, out, w, h, sc)?;
        }
    }
    // specks
    let (speck, border) = (p.speck_area * rw * rw, p.border_area * rw * rw);
    let runs = &sc.runs;
    // a component cut by a window edge inside the map may be larger than it looks: kept (the
    // window's overlap is wider than any speck, so no speck of the core reaches that edge)
    let open = win.open_components(runs, w, h);
    let drop: Vec<bool> =
        (0..runs.n).map(|c| !open[c] && (runs.area[c] as f32) < if runs.border[c] { border } else { speck }).collect();
    rep.specks = drop.iter().filter(|&&d| d).count();
    if rep.specks > 0 {
        runs.paint(&drop, false, out, w, &mut sc.bits);
    }
    // holes
    let hole = p.hole_area * rw * rw;
    if hole > 0.0 && runs::holes(&sc.bits, sc.runs.n - rep.specks) > 0 {
        sc.runs.build(&sc.bits, false, false);
        let runs = &sc.runs;
        let fill: Vec<bool> = (0..runs.n).map(|c| !runs.border[c] && (runs.area[c] as f32) < hole).collect();
        rep.holes = fill.iter().filter(|&&f| f).count();
        if rep.holes > 0 {
            runs.paint(&fill, true, out, w, &mut sc.bits);
        }
    }
    // smoothing
    let passes = (p.smooth * rw).round() as usize;
    if passes > 0 {
        for _ in 0..passes {
            let c = majority(&mut sc.bits, &mut sc.tmp);
            rep.smoothed += c;
            if c == 0 {
                break;
            }
        }
        if rep.smoothed > 0 {
            sc.bits.store(out);
        }
    }
    Ok((rep, if rep.changed() { None } else { Some(staged) }))
}

fn check_batch(src: &Prob<'_>, n: usize, w: usize, h: usize, what: &'static str) -> Result<usize> {
    let px = crate::raster::check_size(what, w, h)?;
    if px > u32::MAX as usize {
        return Err(Error::arg(what, format!("{w} x {h} is too large to clean (max {} pixels)", u32::MAX)));
    }
    if n.checked_mul(px) != Some(src.len()) {
        return Err(Error::arg(what, format!("buffer of {} pixels does not hold {n} x {h} x {w}", src.len())));
    }
    src.check(what)?;
    Ok(px)
}

/// Clean one `w` x `h` road mask or probability map into `out` (0/1 bytes), with the classic
/// parser's rules `cp` for the road ends (see the module documentation).
///
/// ```
/// use roadgraph_core::clean::{clean_into, CleanParams, Prob};
/// use roadgraph_core::raster::Canvas;
/// use roadgraph_core::skeleton::ClassicParams;
/// // a vertical road 5 px wide, cut from y = 30 to 36, and a speck beside it
/// let (w, h) = (64usize, 64usize);
/// let mut m = vec![0u8; w * h];
/// let mut c = Canvas::new(&mut m, w, h).unwrap();
/// c.segment([32.0, 0.0], [32.0, 27.0], 5.0, 1);
/// c.segment([32.0, 39.0], [32.0, 63.0], 5.0, 1);
/// c.disc([10.0, 10.0], 2.0, 1);
/// let mut out = vec![0u8; w * h];
/// let rep = clean_into(Prob::Mask(&m), w, h, &CleanParams::default(), &ClassicParams::default(), &mut out).unwrap();
/// assert_eq!((rep.bridges, rep.specks), (1, 1));
/// assert_eq!(out[33 * w + 32], 1); // the gap is bridged
/// assert_eq!(out[10 * w + 10], 0); // the speck is gone
/// ```
pub fn clean_into(src: Prob<'_>, w: usize, h: usize, p: &CleanParams, cp: &ClassicParams, out: &mut [u8]) -> Result<CleanReport> {
    check_batch(&src, 1, w, h, "image")?;
    if out.len() != src.len() {
        return Err(Error::arg("out", format!("expected {} bytes, got {}", src.len(), out.len())));
    }
    p.validate()?;
    cp.validate()?;
    Ok(clean_one(src, w, h, p, cp, out, &mut Scratch::default())?.0)
}

/// [`clean_into`] over a batch of `n` images (`n * h * w`, row-major), in parallel into `out`.
pub fn clean_batch_into(
    src: Prob<'_>,
    n: usize,
    w: usize,
    h: usize,
    p: &CleanParams,
    cp: &ClassicParams,
    out: &mut [u8],
) -> Result<Vec<CleanReport>> {
    let px = check_batch(&src, n, w, h, "images")?;
    if out.len() != src.len() {
        return Err(Error::arg("out", format!("expected {} bytes, got {}", src.len(), out.len())));
    }
    p.validate()?;
    cp.validate()?;
    out.par_chunks_mut(px)
        .enumerate()
        .with_max_len(1)
        .map_init(Scratch::default, |sc, (k, o)| clean_one(src.part(k, px), w, h, p, cp, o, sc).map(|r| r.0))
        .collect()
}

/// The classic parser on cleaned images: for each image, [`clean_into`] then
/// [`crate::skeleton::parse_mask`] (an image that cleaning left unchanged is not parsed
/// twice). In parallel; the result does not depend on the thread count.
pub fn parse_batch(src: Prob<'_>, n: usize, w: usize, h: usize, p: &CleanParams, cp: &ClassicParams) -> Result<Vec<Graph>> {
    let px = check_batch(&src, n, w, h, "images")?;
    p.validate()?;
    cp.validate()?;
    (0..n)
        .into_par_iter()
        .with_max_len(1)
        .map_init(
            || (Scratch::default(), Vec::new()),
            |(sc, buf), k| {
                buf.resize(px, 0);
                let (_, staged) = clean_one(src.part(k, px), w, h, p, cp, buf, sc)?;
                match staged {
                    Some(s) => Ok(s.finish(cp)),
                    None => crate::skeleton::parse_mask(buf, w, h, cp),
                }
            },
        )
        .collect()
}

#[cfg(test)]
mod tests;
