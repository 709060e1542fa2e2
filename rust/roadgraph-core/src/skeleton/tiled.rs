//! The classic parser on a large map, computed by pieces (strips or tiles) but equal to the
//! whole-map parse ([`super::parse_map_mask`] of the whole map), node for node.
//!
//! # Why it is exact
//! 1. **Pixels.** [`thin_piece`] thins a *window*: a piece's *core* (the part of the map it
//!    answers for) plus an overlap. One thinning iteration of [`crate::thin`] reads at most 4 px
//!    around a pixel (the candidate test and four subfield passes, 1 px each), so after `t`
//!    iterations a pixel whose window reaches at least `4 t` px beyond it in every direction
//!    (or to the map border, where the map ends for both runs) has its whole-map state. With
//!    `K` the largest iteration count of all pieces and every overlap `>= 4 K`
//!    ([`required_overlap`]): every deletion of the whole-map run at iteration `s <= K` lies
//!    in some core and is made there by that piece too; no piece deletes at iteration `K`,
//!    so neither does the whole-map run, which therefore stops by then with each core's
//!    skeleton equal to the piece's. Window origins keep the map's row and column parity
//!    (the subfields), by a zero column / row in front where needed. [`parse_pieces`]
//!    refuses pieces whose overlap is too small (recompute them with a wider window, as
//!    [`parse_mask_by_strips`] does).
//! 2. **Graph.** [`parse_pieces`] joins the cores' skeleton pixels (sparse: map indices,
//!    ascending) and traces them exactly as the whole-map trace does (same pixel order, same
//!    neighbour order, so the same nodes and branches in the same order), estimates the road
//!    width from the summed areas, marks border exits from the map's four border lines (each
//!    piece on the map border brings its part), and runs the clean-up rules and the output
//!    once on the whole map's pixel graph. No rule ever sees a seam.
//!
//! Memory: a piece needs its window (bytes) and about 2 more bytes per window pixel; the
//! join needs about 45 bytes per *skeleton* pixel of the map (a few % of its pixels), never
//! the map's mask. Pieces are pure (window in, [`PieceSkeleton`] out) so they can run
//! anywhere (a Dask task); the join runs once.

use rayon::prelude::*;

use super::params::ClassicParams;
use super::trace::{push_nonzero, trace_sparse};
use super::width::{count_nonzero, road_width_from};
use crate::image::check_image;
use crate::raster::{check_size, try_zeroed};
use crate::thin::Thinner;
use crate::{Error, Graph, Result};

/// What one piece of a map contributes to the map's classic parse ([`thin_piece`]).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PieceSkeleton {
    /// The core `[x0, y0, x1, y1]` (map pixels, half-open) this piece answers for.
    pub core: [usize; 4],
    /// Skeleton pixels of the core as map indices `y * map_width + x`, ascending.
    pub pixels: Vec<u64>,
    /// Road pixels of the core.
    pub area: u64,
    /// Thinning iterations of the window (the last one deletes nothing).
    pub iterations: usize,
    /// Smallest margin (px) between the core and the window's edge over the sides where the
    /// window does not reach the map border; `usize::MAX` when it reaches it on all four.
    pub overlap: usize,
    /// The mask (0/1) on the map's border lines within the core: top row `y = 0` and bottom
    /// row (`x0..x1`), left column `x = 0` and right column (`y0..y1`); empty where the core
    /// does not touch that border.
    pub top: Vec<u8>,
    pub bottom: Vec<u8>,
    pub left: Vec<u8>,
    pub right: Vec<u8>,
}

/// Overlap (px) every piece needs when the pieces' largest thinning iteration count is
/// `iterations` (4 px per iteration, rounded up to even so window origins keep their parity).
pub fn required_overlap(iterations: usize) -> usize {
    iterations.saturating_mul(4).saturating_add(1) & !1
}

fn check_rect(what: &'static str, r: [usize; 4], inside: [usize; 4]) -> Result<()> {
    if !(r[0] < r[2] && r[1] < r[3] && r[0] >= inside[0] && r[1] >= inside[1] && r[2] <= inside[2] && r[3] <= inside[3]) {
        return Err(Error::arg(
            what,
            format!(
                "[{}, {}, {}, {}] (x0, y0, x1, y1) is empty or not inside [{}, {}, {}, {}]",
                r[0], r[1], r[2], r[3], inside[0], inside[1], inside[2], inside[3]
            ),
        ));
    }
    Ok(())
}

/// The skeleton of the core `core` of a `map_width` x `map_height` map from the map's window
/// `win = [x0, y0, x1, y1]` (row-major bytes of that rectangle, nonzero = road). Pure: the
/// result depends only on the arguments. Its pixels equal the whole-map skeleton's when the
/// overlap is at least [`required_overlap`] of the largest iteration count of all pieces.
pub fn thin_piece(
    window: &[u8],
    win: [usize; 4],
    core: [usize; 4],
    map_width: usize,
    map_height: usize,
) -> Result<PieceSkeleton> {
    check_size("map", map_width, map_height)?;
    check_rect("window", win, [0, 0, map_width, map_height])?;
    check_rect("core", core, win)?;
    let (ww, wh) = (win[2] - win[0], win[3] - win[1]);
    check_image("window", window, ww, wh)?;
    // keep the map's subfield parity: a zero column / row in front of an odd origin
    let (px, py) = (win[0] % 2, win[1] % 2);
    let padded;
    let (img, iw, ih): (&[u8], usize, usize) = if px + py == 0 {
        (window, ww, wh)
    } else {
        let (iw, ih) = (ww + px, wh + py);
        let mut buf = try_zeroed("window", iw * ih)?;
        for y in 0..wh {
            buf[(y + py) * iw + px..(y + py + 1) * iw].copy_from_slice(&window[y * ww..(y + 1) * ww]);
        }
        padded = buf;
        (&padded, iw, ih)
    };
    let mut skel = try_zeroed("window", iw * ih)?;
    let iterations = Thinner::new(false).thin_counted(img, iw, ih, &mut skel)?;
    let (cx0, cx1) = (core[0] - win[0] + px, core[2] - win[0] + px);
    let mut pixels = Vec::new();
    let mut area = 0u64;
    for y in core[1]..core[3] {
        let ly = y - win[1] + py;
        let row = &skel[ly * iw + cx0..ly * iw + cx1];
        push_nonzero(row, (y * map_width + core[0]) as u64, &mut pixels);
        let wy = y - win[1];
        area += count_nonzero(&window[wy * ww + core[0] - win[0]..wy * ww + core[2] - win[0]]) as u64;
    }
    let sides = [
        (win[0] > 0).then(|| core[0] - win[0]),
        (win[1] > 0).then(|| core[1] - win[1]),
        (win[2] < map_width).then(|| win[2] - core[2]),
        (win[3] < map_height).then(|| win[3] - core[3]),
    ];
    let overlap = sides.iter().flatten().copied().min().unwrap_or(usize::MAX);
    let at = |x: usize, y: usize| (window[(y - win[1]) * ww + x - win[0]] != 0) as u8;
    let row_line = |y: usize| (core[0]..core[2]).map(|x| at(x, y)).collect::<Vec<u8>>();
    let col_line = |x: usize| (core[1]..core[3]).map(|y| at(x, y)).collect::<Vec<u8>>();
    Ok(PieceSkeleton {
        core,
        pixels,
        area,
        iterations,
        overlap,
        top: if core[1] == 0 { row_line(0) } else { Vec::new() },
        bottom: if core[3] == map_height { row_line(map_height - 1) } else { Vec::new() },
        left: if core[0] == 0 { col_line(0) } else { Vec::new() },
        right: if core[2] == map_width { col_line(map_width - 1) } else { Vec::new() },
    })
}

/// The four border lines of the map (left, top, right, bottom), 0/1.
struct BorderLines {
    lines: [Vec<u8>; 4],
}

/// Check that the pieces' cores cover the map exactly once and that every piece's data is
/// consistent; returns the border lines and the skeleton pixels of the map, ascending.
fn join(map_width: usize, map_height: usize, pieces: &[PieceSkeleton]) -> Result<(BorderLines, Vec<u64>, u64)> {
    let map = [0, 0, map_width, map_height];
    let mut xs = vec![0, map_width];
    let mut ys = vec![0, map_height];
    for pc in pieces {
        check_rect("pieces", pc.core, map)?;
        xs.extend([pc.core[0], pc.core[2]]);
        ys.extend([pc.core[1], pc.core[3]]);
    }
    xs.sort_unstable();
    xs.dedup();
    ys.sort_unstable();
    ys.dedup();
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    if nx.saturating_mul(ny) > 1 << 26 {
        return Err(Error::arg("pieces", format!("{} pieces cut the map into too many cells ({nx} x {ny})", pieces.len())));
    }
    let mut cover = vec![false; nx * ny];
    let idx = |v: &[usize], c: usize| v.binary_search(&c).unwrap_or(0);
    for pc in pieces {
        let c = pc.core;
        for j in idx(&ys, c[1])..idx(&ys, c[3]) {
            for i in idx(&xs, c[0])..idx(&xs, c[2]) {
                if std::mem::replace(&mut cover[j * nx + i], true) {
                    return Err(Error::arg("pieces", format!("cores overlap at map pixel ({}, {})", xs[i], ys[j])));
                }
            }
        }
    }
    if let Some(k) = cover.iter().position(|&c| !c) {
        return Err(Error::arg("pieces", format!("no core covers map pixel ({}, {})", xs[k % nx], ys[k / nx])));
    }
    let kmax = pieces.iter().map(|pc| pc.iterations).max().unwrap_or(0);
    let need = required_overlap(kmax);
    let mut lines: [Vec<u8>; 4] = [vec![0; map_height], vec![0; map_width], vec![0; map_height], vec![0; map_width]];
    let mut total = 0usize;
    let mut area = 0u64;
    for pc in pieces {
        let c = pc.core;
        if pc.overlap < need {
            return Err(Error::arg(
                "pieces",
                format!(
                    "the piece with core at ({}, {}) has an overlap of {} px, less than the {need} px that {kmax} thinning iterations need: recompute it with a wider window",
                    c[0], c[1], pc.overlap
                ),
            ));
        }
        let (cw, ch) = (c[2] - c[0], c[3] - c[1]);
        if pc.area > (cw * ch) as u64 || pc.pixels.len() > cw * ch {
            return Err(Error::arg(
                "pieces",
                format!("the piece with core at ({}, {}) has more road or skeleton pixels than its core", c[0], c[1]),
            ));
        }
        for (k, (line, want, on, from)) in [
            (&pc.left, ch, c[0] == 0, c[1]),
            (&pc.top, cw, c[1] == 0, c[0]),
            (&pc.right, ch, c[2] == map_width, c[1]),
            (&pc.bottom, cw, c[3] == map_height, c[0]),
        ]
        .into_iter()
        .enumerate()
        {
            let expect = if on { want } else { 0 };
            if line.len() != expect {
                return Err(Error::arg(
                    "pieces",
                    format!(
                        "the piece with core at ({}, {}): border line {k} has {} values, expected {expect}",
                        c[0],
                        c[1],
                        line.len()
                    ),
                ));
            }
            lines[k][from..from + line.len()].copy_from_slice(line);
        }
        let ok = pc.pixels.windows(2).all(|w| w[0] < w[1])
            && pc.pixels.iter().all(|&i| {
                let (x, y) = ((i % map_width as u64) as usize, (i / map_width as u64) as usize);
                x >= c[0] && x < c[2] && y >= c[1] && y < c[3]
            });
        if !ok {
            return Err(Error::arg(
                "pieces",
                format!("the piece with core at ({}, {}): skeleton pixels not ascending or outside its core", c[0], c[1]),
            ));
        }
        total += pc.pixels.len();
        area += pc.area;
    }
    // pieces in map order (strips: already ascending as a whole)
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by_key(|&k| (pieces[k].core[1], pieces[k].core[0]));
    let mut all = Vec::new();
    all.try_reserve_exact(total).map_err(|_| Error::arg("pieces", format!("cannot allocate {total} skeleton pixels")))?;
    for k in order {
        all.extend_from_slice(&pieces[k].pixels);
    }
    if !all.windows(2).all(|w| w[0] < w[1]) {
        all.sort_unstable();
    }
    Ok((BorderLines { lines }, all, area))
}

/// The classic parse of a `map_width` x `map_height` map from its pieces ([`thin_piece`] of
/// cores that cover the map exactly once, in any order): equal to [`super::parse_map_mask`] of
/// the whole map. Errors on cores that overlap or leave a gap, inconsistent piece data, or
/// an overlap smaller than [`required_overlap`] of the largest iteration count.
pub fn parse_pieces(map_width: usize, map_height: usize, pieces: &[PieceSkeleton], p: &ClassicParams) -> Result<Graph> {
    check_size("map", map_width, map_height)?;
    p.validate()?;
    let (border, pixels, area) = join(map_width, map_height, pieces)?;
    let mut work = trace_sparse(&pixels, map_width, map_height)?;
    drop(pixels);
    let w = road_width_from(area as usize, work.skel_len, work.tips);
    work.w = w;
    let road = |side: usize, i: usize| border.lines[side][i] != 0;
    work.mark_exits_by(p.exit_margin * w + 1.0, Some(&road));
    work.cleanup(p);
    work.retract_ends(p.end_retract * w);
    Ok(work.into_graph(p))
}

/// Core rows of each strip of [`parse_mask_by_strips`] by default.
pub const STRIP_ROWS: usize = 512;
/// First overlap tried (px); grown to [`required_overlap`] where the thinning needs more.
pub const FIRST_OVERLAP: usize = 48;

/// The classic parse of a whole `width` x `height` mask by strips of `rows` core rows
/// (pieces in parallel, each its own window of the mask, no copy): equal to
/// [`super::parse_map_mask`], with the pixel work's memory bounded by the strips in flight.
/// Overlaps start at [`FIRST_OVERLAP`] and grow until [`required_overlap`] holds for all.
pub fn parse_mask_by_strips(mask: &[u8], width: usize, height: usize, rows: usize, p: &ClassicParams) -> Result<Graph> {
    check_image("mask", mask, width, height)?;
    p.validate()?;
    if rows == 0 {
        return Err(Error::arg("rows", "must be >= 1"));
    }
    let cores: Vec<[usize; 4]> = (0..height.div_ceil(rows)).map(|i| [0, i * rows, width, ((i + 1) * rows).min(height)]).collect();
    let piece = |c: [usize; 4], o: usize| -> Result<PieceSkeleton> {
        let (a, b) = (c[1].saturating_sub(o), (c[3] + o).min(height));
        thin_piece(&mask[a * width..b * width], [0, a, width, b], c, width, height)
    };
    let mut o = FIRST_OVERLAP;
    let mut pieces: Vec<PieceSkeleton> = cores.par_iter().with_max_len(1).map(|&c| piece(c, o)).collect::<Result<_>>()?;
    loop {
        let kmax = pieces.iter().map(|pc| pc.iterations).max().unwrap_or(0);
        let need = required_overlap(kmax);
        if pieces.iter().all(|pc| pc.overlap >= need) {
            break;
        }
        o = need.max(o + 2);
        let redo: Vec<usize> = (0..pieces.len()).filter(|&k| pieces[k].overlap < need).collect();
        let fresh: Vec<PieceSkeleton> = redo.par_iter().with_max_len(1).map(|&k| piece(cores[k], o)).collect::<Result<_>>()?;
        for (k, pc) in redo.into_iter().zip(fresh) {
            pieces[k] = pc;
        }
    }
    parse_pieces(width, height, &pieces, p)
}

#[cfg(test)]
mod tests;
