//! Step 3b: junction placement. Thinning puts a junction where the drawn roads stop
//! overlapping, not where their centre lines meet: at a T about a pixel or two into the stem,
//! at a shallow merge (two roads leaving at angle `a`) about `w / (2 sin(a / 2))` along the
//! merged road (5-14 m at 0.31 m/px, 7 px roads, for 10-30 deg). Each junction is moved to
//! the meeting point of its roads' centre lines:
//!
//! 1. each branch at the junction gets a straight line fitted (principal axis) to its pixels
//!    from `from * w` to `to * w` along it from the junction (stopping `from * w` short of a
//!    junction at its other end), for the first of the parts [`FITS`] whose pixels all lie
//!    close enough to the line and that spans at least `MIN_SPAN * w`; else none;
//! 2. with at least two lines, the junction's new position is the point nearest all of them
//!    in the least-squares sense (held towards the old position by a weak pull, so that lines
//!    that leave a direction open, e.g. the two halves of a straight road, do not move it
//!    along that direction);
//! 3. the move is made only where the point lies within `RMS_TOL * w` (root mean square) of
//!    the lines (they do meet there), inside the image, within `junction_reach * w` of the old position, and,
//!    for a move beyond `w`, within `w / 2` of one of the junction's branches or of a branch
//!    the clean-up merged into it (the roads meet on a road: the merged one);
//! 4. every branch at the junction is cut back to the point nearest the new position within
//!    half its length, so that no road runs past the junction and back.
//!
//! All targets are computed from the polylines before any is moved, in node order, so the
//! result does not depend on the order of the junctions, and the rule runs in the shared
//! post-trace stage (after the clean-up), so the map parse by pieces sees it unchanged.

use super::polyline::{dist, poly_len};
use super::work::Work;
use crate::geom::seg_dist;

/// The fitted parts of a branch, `(from, to, straight)`: road widths from the junction, and
/// how far (road widths) its pixels may lie from its line. Tried in turn, the first fit that
/// straight is taken: a long one where the road is straight that far, a short one where it
/// bends (the long one is held straighter, so that a bend of a large radius does not pass).
/// (Chosen on `benches/bench_junctions.py`; a third part `(2, 6, 0.15)` for skeletons that
/// still bend into the junction measured no better.)
const FITS: [(f32, f32, f32); 2] = [(1.0, 6.0, 0.15), (1.0, 4.0, 0.25)];
/// Shortest fitted part a line needs.
const MIN_SPAN: f32 = 1.0;
/// Largest root-mean-square distance of the new position to the lines.
const RMS_TOL: f32 = 0.2;
/// Weight of the pull towards the old position, against 1 per line and unit distance.
const PULL: f64 = 1e-3;
/// The merge test ([`Work::one_junction`]) trusts a meeting point only where its lines' directions
/// differ by at least this (degrees; for more lines: the same smallest eigenvalue `s = 1 - cos`
/// of `sum (I - d d^T)`).
const MIN_SPREAD_DEG: f64 = 20.0;
/// Two junctions whose roads' centre lines meet within this times the road width of each other
/// meet at one point: within one road's cross-section.
const SAME_POINT: f32 = 0.5;
/// How far (px) a fitted centre line may lie off the true one: a digital line's sawtooth of
/// about 1 px. A meeting point of lines so far off moves by up to `FIT_PX / sqrt(s)`.
const FIT_PX: f32 = 1.0;

/// A fitted centre line: a point on it and its unit direction.
#[derive(Debug, Clone, Copy)]
struct Line {
    c: [f64; 2],
    d: [f64; 2],
}

/// The principal-axis line of `pts` and the largest distance of a point from it; `None`
/// for fewer than 3 points.
fn fit_line(pts: &[[f32; 2]]) -> Option<(Line, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mut mx, mut my) = (0.0f64, 0.0f64);
    for p in pts {
        mx += p[0] as f64;
        my += p[1] as f64;
    }
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syy) = (0.0f64, 0.0f64, 0.0f64);
    for p in pts {
        let (dx, dy) = (p[0] as f64 - mx, p[1] as f64 - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // direction of the larger eigenvalue of [[sxx, sxy], [sxy, syy]]
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let d = [theta.cos(), theta.sin()];
    let worst = pts.iter().map(|p| ((p[0] as f64 - mx) * d[1] - (p[1] as f64 - my) * d[0]).abs()).fold(0.0f64, f64::max);
    Some((Line { c: [mx, my], d }, worst))
}

/// The smallest eigenvalue of `sum (I - d d^T)` over `lines` (for two lines at angle `a`:
/// `1 - cos a`): how well their meeting point is pinned down in its worst direction.
fn spread(lines: &[Line]) -> f64 {
    let (mut a00, mut a01, mut a11) = (0.0f64, 0.0f64, 0.0f64);
    for l in lines {
        a00 += 1.0 - l.d[0] * l.d[0];
        a01 -= l.d[0] * l.d[1];
        a11 += 1.0 - l.d[1] * l.d[1];
    }
    let (tr, det) = (a00 + a11, a00 * a11 - a01 * a01);
    0.5 * (tr - (tr * tr - 4.0 * det).max(0.0).sqrt())
}

/// Distance of `x` from line `l`.
fn line_dist(x: [f64; 2], l: &Line) -> f64 {
    ((x[0] - l.c[0]) * l.d[1] - (x[1] - l.c[1]) * l.d[0]).abs()
}

/// The point nearest all `lines` in the least-squares sense, pulled towards `at` with weight
/// [`PULL`]; `None` where the system is singular.
fn meeting_point(lines: &[Line], at: [f64; 2]) -> Option<[f64; 2]> {
    // sum over lines of (I - d d^T) (x - c) = 0, plus PULL (x - at)
    let (mut a00, mut a01, mut a11) = (PULL, 0.0f64, PULL);
    let (mut b0, mut b1) = (PULL * at[0], PULL * at[1]);
    for l in lines {
        let (p00, p01, p11) = (1.0 - l.d[0] * l.d[0], -l.d[0] * l.d[1], 1.0 - l.d[1] * l.d[1]);
        a00 += p00;
        a01 += p01;
        a11 += p11;
        b0 += p00 * l.c[0] + p01 * l.c[1];
        b1 += p01 * l.c[0] + p11 * l.c[1];
    }
    let det = a00 * a11 - a01 * a01;
    if det.is_nan() || det.abs() <= 1e-12 {
        return None;
    }
    Some([(a11 * b0 - a01 * b1) / det, (a00 * b1 - a01 * b0) / det])
}

impl Work {
    /// Point `i` of branch `k` counted from its end at node `n`.
    fn point_from(&self, k: usize, n: usize, i: usize) -> [f32; 2] {
        let b = &self.branches[k];
        if b.a == n {
            b.pts[i]
        } else {
            b.pts[b.pts.len() - 1 - i]
        }
    }

    /// The centre line of branch `k` near node `n` (step 1), or `None`.
    fn branch_line(&self, k: usize, n: usize, part: &mut Vec<[f32; 2]>) -> Option<Line> {
        let w = self.w;
        let b = &self.branches[k];
        let other = if b.a == n { b.b } else { b.a };
        for (from, to, straight) in FITS {
            let lo = from * w;
            let len = if self.degree(other) >= 3 { b.len - lo } else { b.len };
            let hi = (to * w).min(len);
            if hi - lo < MIN_SPAN * w {
                continue;
            }
            part.clear();
            let mut s = 0.0f32;
            let mut prev = self.point_from(k, n, 0);
            for i in 0..b.pts.len() {
                let q = self.point_from(k, n, i);
                s += dist(prev, q);
                prev = q;
                if s > hi {
                    break;
                }
                if s >= lo {
                    part.push(q);
                }
            }
            if let Some((line, worst)) = fit_line(part) {
                if worst <= (straight * w) as f64 {
                    return Some(line);
                }
            }
        }
        None
    }

    /// Where junction `n` belongs (steps 1-3), or `None` to leave it.
    fn junction_target(&self, n: usize, reach: f32) -> Option<[f32; 2]> {
        let node = &self.nodes[n];
        if !node.alive || node.exit.is_some() || self.degree(n) < 3 {
            return None;
        }
        let ks = &self.at[n];
        if ks.iter().any(|&k| self.branches[k].a == self.branches[k].b) {
            return None; // a loop on the junction: leave it
        }
        let mut part = Vec::new();
        let lines: Vec<Line> = ks.iter().filter_map(|&k| self.branch_line(k, n, &mut part)).collect();
        if lines.len() < 2 {
            return None;
        }
        let j = node.pos();
        let x = meeting_point(&lines, [j[0] as f64, j[1] as f64])?;
        let rms = (lines.iter().map(|l| line_dist(x, l).powi(2)).sum::<f64>() / lines.len() as f64).sqrt();
        let w = self.w;
        let xf = [x[0] as f32, x[1] as f32];
        let shift = dist(j, xf);
        if rms.is_nan() || rms > (RMS_TOL * w) as f64 || shift.is_nan() || shift > reach {
            return None;
        }
        let (xmax, ymax) = (self.width as f32 - 0.5, self.height as f32 - 0.5);
        if !(xf[0] >= -0.5 && xf[0] <= xmax && xf[1] >= -0.5 && xf[1] <= ymax) {
            return None; // the lines meet outside the image: a node stays inside it
        }
        if shift > w {
            // on one of its roads, or on a branch merged into it (the inner branch of a
            // junction that thinning split)
            let on_road = ks
                .iter()
                .chain(&self.merged[n])
                .any(|&k| self.branches[k].pts.windows(2).any(|s| seg_dist(xf, s[0], s[1]) <= 0.5 * w));
            if !on_road {
                return None;
            }
        }
        Some(xf)
    }

    /// The meeting point of the centre lines of node `n`'s roads other than branch `except`
    /// (loops left out), for the merge test: `None` unless at least two lines meet there at
    /// directions at least [`MIN_SPREAD_DEG`] apart, within `RMS_TOL * w` (root mean square) of
    /// all of them and within `reach` px of the node.
    /// With the point, the lines' [`spread`].
    fn meeting_point_without(&self, n: usize, except: usize, reach: f32) -> Option<([f32; 2], f32)> {
        let mut part = Vec::new();
        let lines: Vec<Line> = self.at[n]
            .iter()
            .filter(|&&k| k != except && self.branches[k].a != self.branches[k].b)
            .filter_map(|&k| self.branch_line(k, n, &mut part))
            .collect();
        let s = spread(&lines);
        if lines.len() < 2 || s < 1.0 - MIN_SPREAD_DEG.to_radians().cos() {
            return None;
        }
        let j = self.nodes[n].pos();
        let x = meeting_point(&lines, [j[0] as f64, j[1] as f64])?;
        let rms = (lines.iter().map(|l| line_dist(x, l).powi(2)).sum::<f64>() / lines.len() as f64).sqrt();
        let xf = [x[0] as f32, x[1] as f32];
        let shift = dist(j, xf);
        // written so that a NaN fails
        if !(rms <= (RMS_TOL * self.w) as f64 && shift <= reach) {
            return None;
        }
        Some((xf, s as f32))
    }

    /// The merge test of the clean-up (step 3) for junctions `a` and `b` joined by branch `k`:
    /// `Some(true)` (one junction) where the centre lines of each one's other roads meet at one
    /// point (the two meeting points within [`SAME_POINT`] road widths plus their uncertainty,
    /// [`FIT_PX`]), `Some(false)` (two junctions) where they meet at two points further apart,
    /// `None` where either has no trusted meeting point ([`Work::meeting_point_without`],
    /// `reach` px): the branch's length decides then.
    pub(super) fn one_junction(&self, k: usize, a: usize, b: usize, reach: f32) -> Option<bool> {
        let (x, sa) = self.meeting_point_without(a, k, reach)?;
        let (y, sb) = self.meeting_point_without(b, k, reach)?;
        let (d, same) = (dist(x, y), SAME_POINT * self.w);
        Some(d <= same + FIT_PX * (1.0 / sa + 1.0 / sb).sqrt())
    }

    /// Step 3b: move each junction to where its roads' centre lines meet (see the module
    /// docs); `reach` is the largest move in road widths (0 = off).
    pub(super) fn place_junctions(&mut self, reach: f32) {
        let reach = reach * self.w;
        if reach <= 0.0 {
            return;
        }
        let targets: Vec<(usize, [f32; 2])> =
            (0..self.nodes.len()).filter_map(|n| self.junction_target(n, reach).map(|x| (n, x))).collect();
        for (n, x) in targets {
            self.nodes[n].placed = Some(x);
            for idx in 0..self.at[n].len() {
                let k = self.at[n][idx];
                let b = &mut self.branches[k];
                let at_start = b.a == n;
                if !at_start {
                    b.pts.reverse();
                }
                // the point nearest x within half the branch
                let half = 0.5 * b.len;
                let (mut s, mut best, mut best_d) = (0.0f32, 0usize, f32::INFINITY);
                for i in 0..b.pts.len() {
                    if i > 0 {
                        s += dist(b.pts[i - 1], b.pts[i]);
                    }
                    if s > half {
                        break;
                    }
                    let d = dist(b.pts[i], x);
                    if d < best_d {
                        best_d = d;
                        best = i;
                    }
                }
                b.pts.drain(..best);
                b.pts[0] = x;
                if !at_start {
                    b.pts.reverse();
                }
                b.len = poly_len(&b.pts);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::draw_graph;
    use crate::skeleton::{parse_mask, parse_mask_by_strips, ClassicParams};
    use crate::Graph;

    #[test]
    fn lines_meet_where_they_cross() {
        let h = Line { c: [5.0, 2.0], d: [1.0, 0.0] };
        let v = Line { c: [3.0, 9.0], d: [0.0, 1.0] };
        let x = meeting_point(&[h, v], [0.0, 0.0]).unwrap();
        assert!((x[0] - 3.0).abs() < 0.01 && (x[1] - 2.0).abs() < 0.01, "{x:?}");
        // two halves of one straight road: moved onto it, not along it
        let x = meeting_point(&[h, Line { c: [-4.0, 2.0], d: [-1.0, 0.0] }], [1.0, 5.0]).unwrap();
        assert!((x[0] - 1.0).abs() < 0.01 && (x[1] - 2.0).abs() < 0.01, "{x:?}");
    }

    #[test]
    fn fit_is_the_principal_axis() {
        let pts: Vec<[f32; 2]> = (0..10).map(|i| [i as f32, 0.5 * i as f32 + 1.0]).collect();
        let (l, worst) = fit_line(&pts).unwrap();
        assert!(worst < 1e-4);
        assert!((l.d[1] / l.d[0] - 0.5).abs() < 1e-6);
        assert!(fit_line(&pts[..2]).is_none());
    }

    /// A `size` x `size` map of roads `width` px wide from `c` in the directions `dirs`
    /// (radians), `len` px long each (dead ends).
    fn star(size: u32, c: [f32; 2], dirs: &[f32], len: f32, width: f32) -> Vec<u8> {
        let mut g = Graph::new(size, size);
        g.nodes.push(c);
        for (k, d) in dirs.iter().enumerate() {
            g.nodes.push([c[0] + len * d.cos(), c[1] + len * d.sin()]);
            g.edges.push([0, k as u32 + 1]);
        }
        draw_graph(&g, width).unwrap()
    }

    /// Distance from `c` to the nearest node of degree >= 3 of `g`.
    fn junction_error(g: &Graph, c: [f32; 2]) -> f32 {
        let mut deg = vec![0usize; g.nodes.len()];
        for e in &g.edges {
            deg[e[0] as usize] += 1;
            deg[e[1] as usize] += 1;
        }
        (0..g.nodes.len()).filter(|&i| deg[i] >= 3).map(|i| dist(g.nodes[i], c)).fold(f32::INFINITY, f32::min)
    }

    fn off() -> ClassicParams {
        ClassicParams { junction_reach: 0.0, ..ClassicParams::default() }
    }

    #[test]
    fn shallow_merges_sit_where_the_centre_lines_meet() {
        let p = ClassicParams::default();
        let c = [100.3, 99.6];
        for deg in [20.0f32, 30.0, 45.0] {
            let a = deg.to_radians();
            let m = star(200, c, &[0.0, std::f32::consts::PI + a / 2.0, std::f32::consts::PI - a / 2.0], 90.0, 7.0);
            let on = junction_error(&parse_mask(&m, 200, 200, &p).unwrap(), c);
            let without = junction_error(&parse_mask(&m, 200, 200, &off()).unwrap(), c);
            // thinning splits the roads about w / (2 sin(a / 2)) from where they meet
            assert!(without > 3.0, "{deg} deg: {without} px without the rule");
            assert!(on <= 1.0, "{deg} deg: junction {on} px from the meeting point");
        }
    }

    #[test]
    fn t_and_x_junctions_sit_on_the_centre_lines() {
        let p = ClassicParams::default();
        let c = [90.4, 101.7];
        let pi = std::f32::consts::PI;
        for dirs in [[0.3f32, 0.3 + pi, 0.3 + pi / 2.0].to_vec(), [0.2, 0.2 + pi, 1.3, 1.3 + pi].to_vec()] {
            let m = star(200, c, &dirs, 80.0, 7.0);
            let g = parse_mask(&m, 200, 200, &p).unwrap();
            assert!(junction_error(&g, c) <= 1.0, "{dirs:?}: {} px", junction_error(&g, c));
        }
    }

    #[test]
    fn strips_see_the_same_placement() {
        // shallow merges on and near strip seams: the strip parse equals the whole-map parse
        let pi = std::f32::consts::PI;
        let mut g = Graph::new(256, 256);
        for (k, &(cx, cy, a)) in [(60.0f32, 64.0f32, 0.3f32), (180.0, 100.0, 0.45), (90.0, 190.0, 0.25)].iter().enumerate() {
            let b = g.nodes.len() as u32;
            g.nodes.push([cx, cy]);
            for (j, d) in [0.5 * pi, 1.5 * pi + a / 2.0, 1.5 * pi - a / 2.0].iter().enumerate() {
                let r = 50.0 + 5.0 * (k + j) as f32;
                g.nodes.push([cx + r * d.cos(), cy + r * d.sin()]);
                g.edges.push([b, b + j as u32 + 1]);
            }
        }
        let m = draw_graph(&g, 7.0).unwrap();
        let p = ClassicParams::default();
        let whole = parse_mask(&m, 256, 256, &p).unwrap();
        assert_ne!(whole, parse_mask(&m, 256, 256, &off()).unwrap(), "the rule moved nothing");
        for rows in [16, 37, 64] {
            assert_eq!(parse_mask_by_strips(&m, 256, 256, rows, &p).unwrap(), whole, "rows {rows}");
        }
    }

    /// The junctions (nodes of degree >= 3) of `g`.
    fn junctions(g: &Graph) -> Vec<[f32; 2]> {
        let mut deg = vec![0usize; g.nodes.len()];
        for e in &g.edges {
            deg[e[0] as usize] += 1;
            deg[e[1] as usize] += 1;
        }
        (0..g.nodes.len()).filter(|&i| deg[i] >= 3).map(|i| g.nodes[i]).collect()
    }

    /// A 200 x 200 map of a straight road through `c` in direction `rot` with two side roads
    /// `d` px apart along it, `c -+ d / 2`, on opposite sides (a staggered crossing) or on the
    /// same side (leaning apart), leaving at `s1` / `s2` radians from the road; roads 7 px wide. Returns the
    /// mask and the two true junctions.
    fn side_roads(c: [f32; 2], rot: f32, d: f32, s1: f32, s2: f32, opposite: bool) -> (Vec<u8>, [[f32; 2]; 2]) {
        let u = [rot.cos(), rot.sin()];
        let at = |t: f32| [c[0] + t * u[0], c[1] + t * u[1]];
        let (j1, j2) = (at(-d / 2.0), at(d / 2.0));
        let mut g = Graph::new(200, 200);
        g.nodes.extend([j1, j2, at(-80.0), at(80.0)]);
        g.edges.extend([[0, 1], [0, 2], [1, 3]]);
        // on the same side the side roads lean apart, never across each other
        let (s1, s2, side) = if opposite { (s1, s2, -1.0) } else { (s1.max(s2), s1.min(s2), 1.0) };
        for (j, a) in [(j1, rot + s1), (j2, rot + side * s2)] {
            g.nodes.push([j[0] + 70.0 * a.cos(), j[1] + 70.0 * a.sin()]);
        }
        g.edges.extend([[0, 4], [1, 5]]);
        (draw_graph(&g, 7.0).unwrap(), [j1, j2])
    }

    /// Whether every true junction of `truth` has a parsed junction of `got` within `tol` px,
    /// and they are as many.
    fn same_junctions(got: &[[f32; 2]], truth: &[[f32; 2]], tol: f32) -> bool {
        got.len() == truth.len() && truth.iter().all(|t| got.iter().any(|g| dist(*g, *t) <= tol))
    }

    #[test]
    fn close_side_roads_stay_two_junctions() {
        // side roads 1 - 1.5 road widths apart on opposite sides: their roads meet at two
        // points a road width or more apart, so the branch between them is kept (the length
        // rule alone merged them at under 1.5 widths)
        let p = ClassicParams::default();
        let half = std::f32::consts::FRAC_PI_2;
        for (d, rot) in [(7.0f32, 0.0f32), (8.75, 0.4), (10.0, 1.1), (7.5, 2.6)] {
            let (m, truth) = side_roads([100.3, 99.8], rot, d, half, half + 0.2, true);
            let on = junctions(&parse_mask(&m, 200, 200, &p).unwrap());
            assert!(same_junctions(&on, &truth, 2.0), "d {d}, rot {rot}: {on:?} vs {truth:?}");
            let without = junctions(&parse_mask(&m, 200, 200, &off()).unwrap());
            assert_eq!(without.len(), 1, "d {d}, rot {rot}: the length rule merges them: {without:?}");
        }
    }

    #[test]
    fn wide_junctions_stay_one() {
        // thinning splits a crossing at 25-40 deg into two junctions joined by a branch of
        // 2-4 road widths: both halves' roads meet at the crossing, so they are merged
        let p = ClassicParams::default();
        let c = [100.4, 99.7];
        for (deg, rot) in [(25.0f32, 0.1f32), (30.0, 1.0), (40.0, 2.2), (60.0, 0.5), (90.0, 0.3)] {
            let a = deg.to_radians();
            let pi = std::f32::consts::PI;
            let m = star(200, c, &[rot, rot + pi, rot + a, rot + a + pi], 85.0, 7.0);
            let on = junctions(&parse_mask(&m, 200, 200, &p).unwrap());
            assert!(same_junctions(&on, &[c], 1.5), "{deg} deg: {on:?}");
            if deg <= 30.0 {
                let without = junctions(&parse_mask(&m, 200, 200, &off()).unwrap());
                assert_eq!(without.len(), 2, "{deg} deg: thinning splits it: {without:?}");
            }
        }
        // five roads: thinning splits the junction into several joined by short branches
        let m = star(200, c, &[0.2, 1.3, 2.5, 3.6, 4.9], 85.0, 7.0);
        let on = junctions(&parse_mask(&m, 200, 200, &p).unwrap());
        assert!(same_junctions(&on, &[c], 1.5), "five roads: {on:?}");
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        /// Two side roads 1 - 4 road widths apart (either side, any rotation, 70 - 110 deg off
        /// the road) are two junctions where they are on opposite sides, and, from 1.5 widths
        /// apart (less: one wide side road in the mask), also on the same side; each within
        /// 2 px of where its roads meet.
        #[test]
        fn close_side_roads_are_two_junctions(
            rot in 0.0f32..std::f32::consts::TAU, dw in 1.0f32..4.0, opposite in any::<bool>(),
            s1 in 70.0f32..110.0, s2 in 70.0f32..110.0, dx in -1.0f32..1.0, dy in -1.0f32..1.0,
        ) {
            prop_assume!(opposite || dw >= 1.5);
            let (m, truth) = side_roads([100.0 + dx, 100.0 + dy], rot, dw * 7.0, s1.to_radians(), s2.to_radians(), opposite);
            let got = junctions(&parse_mask(&m, 200, 200, &ClassicParams::default()).unwrap());
            prop_assert!(same_junctions(&got, &truth, 2.0), "{got:?} vs {truth:?}");
        }

        /// A crossing at 25 - 90 deg (any rotation, sub-pixel centre) is one junction, at the
        /// crossing (within half a road width: a digital line's sawtooth tilts the fitted lines,
        /// and lines crossing at 25 deg magnify that about 2.5 times).
        #[test]
        fn a_crossing_is_one_junction(
            deg in 25.0f32..90.0, rot in 0.0f32..std::f32::consts::TAU, dx in -1.0f32..1.0, dy in -1.0f32..1.0,
        ) {
            let c = [100.0 + dx, 100.0 + dy];
            let (a, pi) = (deg.to_radians(), std::f32::consts::PI);
            let m = star(200, c, &[rot, rot + pi, rot + a, rot + a + pi], 85.0, 7.0);
            let got = junctions(&parse_mask(&m, 200, 200, &ClassicParams::default()).unwrap());
            prop_assert!(same_junctions(&got, &[c], 3.5), "{got:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        /// A shallow merge (two roads leaving at 20-45 deg, any rotation, any sub-pixel centre,
        /// either split of the angle): the junction lands near the centre lines' meeting point,
        /// much nearer than the thinning puts it. Not within 1 px everywhere: a digital line
        /// near 45 deg (or near an axis) runs as a sawtooth of about 1 px amplitude and a period
        /// of several road widths, which tilts and shifts a line fitted over a few widths by up
        /// to ~1 px each, and two lines meeting at angle `a` move their meeting point by up to
        /// (1 + 1) / sin(a) px (5.8 px at 20 deg, 2.8 px at 45 deg).
        #[test]
        fn a_shallow_merge_lands_at_its_meeting_point(
            deg in 20.0f32..45.0, rot in 0.0f32..std::f32::consts::TAU, s in 0.35f32..0.65,
            dx in -1.0f32..1.0, dy in -1.0f32..1.0,
        ) {
            let c = [100.0 + dx, 100.0 + dy];
            let a = deg.to_radians();
            let back = rot + std::f32::consts::PI;
            let m = star(200, c, &[rot, back + s * a, back - (1.0 - s) * a], 90.0, 7.0);
            let on = junction_error(&parse_mask(&m, 200, 200, &ClassicParams::default()).unwrap(), c);
            let without = junction_error(&parse_mask(&m, 200, 200, &off()).unwrap(), c);
            // each fitted line off by up to the sawtooth's 1 px: their meeting point moves by up
            // to (1 + 1) / sin(angle)
            let bound = 2.0 / a.sin();
            prop_assert!(on <= bound, "junction {on} px from the meeting point (bound {bound}; {without} px without the rule)");
            prop_assert!(on < 0.5 * without, "{on} px, {without} px without the rule");
        }
    }
}
