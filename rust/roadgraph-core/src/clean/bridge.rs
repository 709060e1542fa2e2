//! Gap bridging: join road ends that face each other, and road ends that point at a road.
//!
//! The ends are the classic parser's dead ends (degree 1, not border exits, after its spur
//! pruning), each with the direction its road leaves it (from the skeleton, a few road
//! widths back), and the two ends of each elongated piece of debris that has another piece
//! of debris nearby (`debris_ends`: a road broken into dashes), pointing out along its
//! main axis. Two rules, every length a multiple of the road width `w`:
//!
//! 1. **End to end.** Ends `a` and `b` at most `bridge_length * w` apart are joined when each
//!    lies ahead of the other (the angle between `a`'s direction and `b - a` and between
//!    `b`'s direction and `a - b` both at most `bridge_angle`) and the segment between them
//!    crosses no third road (only background, their own roads, or debris). Pairs are taken
//!    shortest first, each end at most once.
//! 2. **Rays.** An end left over casts three rays (straight ahead and `+- bridge_angle / 2`)
//!    that leave its road, then cross background stretches at most `side_length * w` long and
//!    debris, up to `chain_length * w` from the end (the two slanted ones only as far as they
//!    stay within `w` of the road's line, so that they do not reach a road running beside it). The end is joined to what the best ray
//!    found: the nearest other road (the bridge reaching `w / 2` into it); else the image
//!    border, when debris lay on the way (the road goes on out of view); else the farthest
//!    debris (the road's own broken pieces).
//!
//! A *road* here is a component that holds a road of the parser's graph; the others (specks,
//! and the debris of a road broken into pieces shorter than the parser's smallest component)
//! are crossed by the bridges, never their target.
//!
//! Bridges are drawn as thick segments of width `w` (round caps, [`crate::raster`]).

use super::hysteresis::Prob;
use super::runs::{BitImg, Runs};
use super::CleanParams;
use crate::skeleton::DeadEnd;

/// A bridge to draw: a thick segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bridge {
    pub a: [f32; 2],
    pub b: [f32; 2],
}

fn label(runs: &Runs, img: &BitImg, p: [f32; 2]) -> Option<u32> {
    let (x, y) = (p[0].round(), p[1].round());
    if x < 0.0 || y < 0.0 || x >= img.w as f32 || y >= img.h as f32 {
        return None;
    }
    runs.label_at(x as usize, y as usize)
}

/// Which components hold a road of the parser's graph (`roads`: one pixel of each).
pub(crate) fn road_components(roads: &[[f32; 2]], img: &BitImg, runs: &Runs) -> Vec<bool> {
    let mut road = vec![false; runs.n];
    for &q in roads {
        if let Some(c) = label(runs, img, q) {
            road[c as usize] = true;
        }
    }
    road
}

const STEP: f32 = 0.5;

/// Mean probability of `src` (a `w` x `h` image) along the chord `a` -> `b`, sampled every
/// [`STEP`] px at the nearest pixel (both ends included); `None` for a binary mask, which has
/// no evidence to weigh.
pub(crate) fn evidence(src: &Prob<'_>, w: usize, h: usize, a: [f32; 2], b: [f32; 2]) -> Option<f32> {
    let at = |q: [f32; 2]| -> f32 {
        let x = (q[0].round().max(0.0) as usize).min(w - 1);
        let y = (q[1].round().max(0.0) as usize).min(h - 1);
        match src {
            Prob::F32(v) => v[y * w + x],
            Prob::Grey(v) => v[y * w + x] as f32 / 255.0,
            Prob::Mask(_) => 0.0,
        }
    };
    if matches!(src, Prob::Mask(_)) {
        return None;
    }
    let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let n = (d / STEP).ceil().max(1.0) as usize;
    let sum: f32 = (0..=n)
        .map(|k| {
            let t = k as f32 / n as f32;
            at([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])])
        })
        .sum();
    Some(sum / (n + 1) as f32)
}

/// Road ends of the debris: each component not marked in `road`, at least `min_len` px long
/// (from its second moments, as a uniform bar) and `ratio` times as long as wide, gets two
/// ends on its main axis, pointing out along it, each at the farthest pixel of the piece on
/// that axis (a road broken into dashes: the dashes' ends face each other across the gaps).
pub(crate) fn debris_ends(road: &[bool], img: &BitImg, runs: &Runs, min_len: f32, ratio: f32, reach: f32) -> Vec<DeadEnd> {
    let mut out = Vec::new();
    if ratio <= 0.0 {
        return out;
    }
    // per component: n, sum x, sum y, sum xx, sum yy, sum xy (pixel centres)
    let mut m = vec![[0f64; 6]; runs.n];
    for (y, rs) in runs.rows() {
        let yf = y as f64;
        for r in rs {
            let c = runs.comp[r] as usize;
            if road[c] {
                continue;
            }
            let (a, b) = (runs.x0[r] as f64, runs.x1[r] as f64 - 1.0);
            let k = b - a + 1.0;
            let sx = (a + b) * k / 2.0;
            // sum of x^2 for x in a..=b
            let s2 = |t: f64| t * (t + 1.0) * (2.0 * t + 1.0) / 6.0;
            let sxx = s2(b) - if a > 0.0 { s2(a - 1.0) } else { 0.0 };
            let e = &mut m[c];
            e[0] += k;
            e[1] += sx;
            e[2] += k * yf;
            e[3] += sxx;
            e[4] += k * yf * yf;
            e[5] += sx * yf;
        }
    }
    let mut pieces = Vec::new();
    for (c, e) in m.iter().enumerate() {
        if road[c] || e[0] < 2.0 {
            continue;
        }
        let n = e[0];
        let (cx, cy) = (e[1] / n, e[2] / n);
        let (vxx, vyy, vxy) = (e[3] / n - cx * cx + 1.0 / 12.0, e[4] / n - cy * cy + 1.0 / 12.0, e[5] / n - cx * cy);
        let tr = vxx + vyy;
        let disc = ((vxx - vyy) * (vxx - vyy) / 4.0 + vxy * vxy).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(1e-9));
        let len = (12.0 * l1).sqrt() as f32;
        if len < min_len || ((l1 / l2).sqrt() as f32) < ratio {
            continue;
        }
        pieces.push((c, [cx as f32, cy as f32], len, (0.5 * (2.0 * vxy).atan2(vxx - vyy)) as f32));
    }
    // a piece of debris alone is no broken road (a road clipped by a corner of the view):
    // only pieces with another piece of debris within `reach` of their ends get ends
    let all: Vec<([f32; 2], f32)> = m
        .iter()
        .enumerate()
        .filter(|(c, e)| !road[*c] && e[0] >= 2.0)
        .map(|(_, e)| ([(e[1] / e[0]) as f32, (e[2] / e[0]) as f32], (e[0] as f32).sqrt()))
        .collect();
    for &(c, ctr, len, th) in &pieces {
        let near = all
            .iter()
            .filter(|(q, r)| ((q[0] - ctr[0]).powi(2) + (q[1] - ctr[1]).powi(2)).sqrt() <= reach + 0.5 * len + r)
            .count();
        if near < 2 {
            continue;
        }
        let ax = [th.cos(), th.sin()];
        for sgn in [1.0f32, -1.0] {
            let d = [sgn * ax[0], sgn * ax[1]];
            // the farthest pixel of the piece along the axis, from the centre
            let mut best: Option<[f32; 2]> = None;
            let mut t = 0.0f32;
            while t <= 0.5 * len + 2.0 {
                let q = [ctr[0] + t * d[0], ctr[1] + t * d[1]];
                if label(runs, img, q) == Some(c as u32) {
                    best = Some([q[0].round(), q[1].round()]);
                }
                t += STEP;
            }
            if let Some(pos) = best {
                out.push(DeadEnd { pos, dir: d });
            }
        }
    }
    out
}

/// What the two bridging rules look at: the road image `img` (components `runs`, 8-connected,
/// `road` marking those that hold a road), roads `w` px wide, the parameters `p`, and `ok`,
/// which accepts a bridge from `a` to `b` or refuses it (the evidence along it).
#[derive(Clone, Copy)]
pub(crate) struct Scene<'a> {
    pub(crate) road: &'a [bool],
    pub(crate) img: &'a BitImg,
    pub(crate) runs: &'a Runs,
    pub(crate) w: f32,
    pub(crate) p: &'a CleanParams,
    pub(crate) ok: &'a dyn Fn([f32; 2], [f32; 2]) -> bool,
}

/// Rule 1: bridges between facing ends in the scene `s`, each one that `s.ok` accepts; also
/// which ends they use.
pub(crate) fn pairs(ends: &[DeadEnd], s: &Scene) -> (Vec<Bridge>, Vec<bool>) {
    let Scene { road, img, runs, w, p, ok } = *s;
    let mut out = Vec::new();
    let mut used = vec![false; ends.len()];
    let reach = p.bridge_length * w;
    if ends.len() < 2 || reach <= 0.0 {
        return (out, used);
    }
    let own: Vec<Option<u32>> = ends.iter().map(|e| label(runs, img, e.pos)).collect();
    let cos_max = p.bridge_angle.to_radians().cos();
    let mut cands: Vec<(f32, usize, usize)> = Vec::new();
    for i in 0..ends.len() {
        for j in i + 1..ends.len() {
            let (a, b) = (&ends[i], &ends[j]);
            let v = [b.pos[0] - a.pos[0], b.pos[1] - a.pos[1]];
            let d = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if d > reach {
                continue;
            }
            if d > 1e-3 {
                let ca = (a.dir[0] * v[0] + a.dir[1] * v[1]) / d;
                let cb = -(b.dir[0] * v[0] + b.dir[1] * v[1]) / d;
                if ca < cos_max || cb < cos_max {
                    continue;
                }
                // the segment must not cross a third road
                let n = (d / STEP).ceil() as usize;
                let blocked = (1..n).any(|k| {
                    let t = k as f32 / n as f32;
                    let q = [a.pos[0] + t * v[0], a.pos[1] + t * v[1]];
                    match label(runs, img, q) {
                        Some(c) => Some(c) != own[i] && Some(c) != own[j] && road[c as usize],
                        None => false,
                    }
                });
                if blocked || !ok(a.pos, b.pos) {
                    continue;
                }
            }
            cands.push((d, i, j));
        }
    }
    cands.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    for &(_, i, j) in &cands {
        if used[i] || used[j] {
            continue;
        }
        used[i] = true;
        used[j] = true;
        out.push(Bridge { a: ends[i].pos, b: ends[j].pos });
    }
    (out, used)
}

/// What a ray from a road end found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Found {
    /// Another road, first met at this distance.
    Road(f32),
    /// The image border at this distance, after debris.
    Border(f32),
    /// Debris only, the farthest at this distance.
    Debris(f32),
}

impl Found {
    /// Preference: a road, then the border, then debris; nearer roads and borders first,
    /// farther debris first.
    fn key(self) -> (u8, f32) {
        match self {
            Found::Road(t) => (0, t),
            Found::Border(t) => (1, t),
            Found::Debris(t) => (2, -t),
        }
    }
}

/// Walk a ray from `e.pos` along `dir`: through its own road, then across background
/// stretches at most `gap` long and debris, up to `reach` px.
#[allow(clippy::too_many_arguments)]
fn walk(
    pos: [f32; 2],
    dir: [f32; 2],
    own: Option<u32>,
    road: &[bool],
    img: &BitImg,
    runs: &Runs,
    gap: f32,
    reach: f32,
) -> Option<Found> {
    let (mut t, mut front, mut debris) = (STEP, 0.0f32, false);
    while t <= reach {
        let q = [pos[0] + t * dir[0], pos[1] + t * dir[1]];
        if q[0] < -0.5 || q[1] < -0.5 || q[0] > img.w as f32 - 0.5 || q[1] > img.h as f32 - 0.5 {
            return (debris && t - front <= gap).then_some(Found::Border(t)).or(debris.then_some(Found::Debris(front)));
        }
        match label(runs, img, q) {
            Some(c) if Some(c) == own => front = t,
            Some(c) if t - front > gap => {
                let _ = c;
                break;
            }
            Some(c) if road[c as usize] => return Some(Found::Road(t)),
            Some(_) => {
                front = t;
                debris = true;
            }
            None if t - front > gap => break,
            None => {}
        }
        t += STEP;
    }
    debris.then_some(Found::Debris(front))
}

/// How far a bridge to what a ray found goes (into a road by `w / 2`).
fn reach_of(f: Found, w: f32) -> f32 {
    match f {
        Found::Road(t) => t + 0.5 * w,
        Found::Border(t) => t,
        Found::Debris(t) => t,
    }
}

/// Rule 2: for each end not `used`, rays straight ahead and `+- bridge_angle / 2` through
/// debris (the components not marked in `s.road`) to the nearest road, the border, or the
/// farthest debris; see the module documentation. A ray whose bridge `s.ok` refuses (the
/// evidence along it) is not taken.
pub(crate) fn rays(ends: &[DeadEnd], used: &[bool], s: &Scene) -> Vec<Bridge> {
    let Scene { road, img, runs, w, p, ok } = *s;
    let mut out = Vec::new();
    let (gap, reach) = (p.side_length * w, p.chain_length.max(p.side_length) * w);
    if gap <= 0.0 {
        return out;
    }
    let half = 0.5 * p.bridge_angle.to_radians();
    let turns = [(1.0f32, 0.0f32), (half.cos(), half.sin()), (half.cos(), -half.sin())];
    for (i, e) in ends.iter().enumerate() {
        if used[i] {
            continue;
        }
        let own = label(runs, img, e.pos);
        let mut best: Option<(Found, [f32; 2])> = None;
        for (k, &(c, s)) in turns.iter().enumerate() {
            let dir = [c * e.dir[0] - s * e.dir[1], s * e.dir[0] + c * e.dir[1]];
            // the slanted rays search near the end only: at most w off the road's line
            let r = if k == 0 || s.abs() < 1e-6 { reach } else { reach.min(w / s.abs()) };
            if let Some(f) = walk(e.pos, dir, own, road, img, runs, gap, r) {
                let to = reach_of(f, w);
                if !ok(e.pos, [e.pos[0] + to * dir[0], e.pos[1] + to * dir[1]]) {
                    continue;
                }
                if best.is_none_or(|(b, _)| f.key().partial_cmp(&b.key()) == Some(std::cmp::Ordering::Less)) {
                    best = Some((f, dir));
                }
            }
        }
        let Some((f, dir)) = best else { continue };
        let d = reach_of(f, w);
        out.push(Bridge { a: e.pos, b: [e.pos[0] + d * dir[0], e.pos[1] + d * dir[1]] });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::Canvas;

    fn find(ends: &[DeadEnd], roads: &[[f32; 2]], img: &BitImg, runs: &Runs, w: f32, p: &CleanParams) -> Vec<Bridge> {
        let road = road_components(roads, img, runs);
        let s = Scene { road: &road, img, runs, w, p, ok: &|_, _| true };
        let (mut b, used) = pairs(ends, &s);
        b.extend(rays(ends, &used, &s));
        b
    }

    fn setup(segs: &[([f32; 2], [f32; 2])], w: usize, h: usize, width: f32) -> (BitImg, Runs) {
        let mut m = vec![0u8; w * h];
        let mut c = Canvas::new(&mut m, w, h).unwrap();
        for &(a, b) in segs {
            c.segment(a, b, width, 1);
        }
        let mut img = BitImg::default();
        img.load(&m, w, h);
        let mut r = Runs::default();
        r.build(&img, true, true);
        (img, r)
    }

    fn end(pos: [f32; 2], dir: [f32; 2]) -> DeadEnd {
        DeadEnd { pos, dir }
    }

    #[test]
    fn facing_ends_are_joined_and_others_not() {
        // a vertical road with a gap from y = 30 to 40; ends (skeleton tips) at y = 27 / 43
        let (img, runs) = setup(&[([32.0, 0.0], [32.0, 28.0]), ([32.0, 42.0], [32.0, 63.0])], 64, 64, 5.0);
        let p = CleanParams::default();
        let roads = [[32.0, 10.0], [32.0, 50.0]];
        let ends = [end([32.0, 26.0], [0.0, 1.0]), end([32.0, 44.0], [0.0, -1.0])];
        assert_eq!(find(&ends, &roads, &img, &runs, 5.0, &p), vec![Bridge { a: ends[0].pos, b: ends[1].pos }]);
        // pointing away from each other: nothing
        let away = [end([32.0, 26.0], [0.0, -1.0]), end([32.0, 44.0], [0.0, 1.0])];
        assert!(find(&away, &roads, &img, &runs, 5.0, &p).is_empty());
        // too far for the road width
        assert!(find(&ends, &roads, &img, &runs, 1.2, &p).is_empty());
    }

    #[test]
    fn parallel_ends_are_not_joined() {
        let (img, runs) = setup(&[([20.0, 63.0], [20.0, 30.0]), ([30.0, 63.0], [30.0, 30.0])], 64, 64, 5.0);
        let ends = [end([20.0, 32.0], [0.0, -1.0]), end([30.0, 32.0], [0.0, -1.0])];
        let roads = [[20.0, 50.0], [30.0, 50.0]];
        assert!(find(&ends, &roads, &img, &runs, 5.0, &CleanParams::default()).is_empty());
    }

    #[test]
    fn an_end_pointing_at_a_road_is_joined_to_it() {
        // a horizontal road at y = 20, a vertical one from the bottom stopping at y = 32
        let (img, runs) = setup(&[([0.0, 20.0], [63.0, 20.0]), ([32.0, 63.0], [32.0, 34.0])], 64, 64, 5.0);
        let ends = [end([32.0, 35.0], [0.0, -1.0])];
        let roads = [[10.0, 20.0], [32.0, 50.0]];
        let b = find(&ends, &roads, &img, &runs, 5.0, &CleanParams::default());
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].a, [32.0, 35.0]);
        // the ray first meets the road at y = 22 (its edge), the bridge reaches w / 2 further
        assert!((b[0].b[1] - 19.5).abs() <= 0.51 && (b[0].b[0] - 32.0).abs() < 1e-3, "{b:?}");
        // without the end-to-road rule: nothing
        let p = CleanParams { side_length: 0.0, ..CleanParams::default() };
        assert!(find(&ends, &roads, &img, &runs, 5.0, &p).is_empty());
        // a road that is not in the parser's graph (debris) is crossed: on to the border
        let b = find(&ends, &roads[1..], &img, &runs, 5.0, &CleanParams::default());
        assert_eq!(b.len(), 1);
        assert!((b[0].b[1] + 0.5).abs() <= 0.51, "{b:?}");
        // and without the debris, an end pointing at the border is not extended
        let (img2, runs2) = setup(&[([32.0, 63.0], [32.0, 34.0])], 64, 64, 5.0);
        assert!(find(&ends, &roads[1..], &img2, &runs2, 5.0, &CleanParams::default()).is_empty());
    }
}
