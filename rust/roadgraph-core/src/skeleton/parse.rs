//! Entry points of the classic parser: one skeleton or mask, batches of them, and the staged
//! parse that [`crate::clean`] reads between the clean-up and the output.

use rayon::prelude::*;

use super::params::ClassicParams;
use super::polyline::dist;
use super::width::estimate_width;
use super::work::Work;
use crate::image::check_image;
use crate::{Error, Graph, Result};

/// The road-joint graph of an already-thinned, 8-connected skeleton (nonzero = skeleton)
/// of a `width` x `height` image, for roads `road_width` pixels wide (the parser's estimate
/// is [`super::road_width_of`]). With the road `mask`
/// the skeleton came from, border exits sit at the centre of the road's border crossing.
pub fn graph_from_skeleton(
    skel: &[u8],
    mask: Option<&[u8]>,
    width: usize,
    height: usize,
    road_width: f32,
    p: &ClassicParams,
) -> Result<Graph> {
    check_image("skeleton", skel, width, height)?;
    if let Some(m) = mask {
        check_image("mask", m, width, height)?;
    }
    p.validate()?;
    if !(road_width.is_finite() && road_width > 0.0) {
        return Err(Error::arg("road_width", format!("must be finite and > 0, got {road_width}")));
    }
    let work = Work::trace(skel, width, height, road_width);
    Ok(finish(work, mask, p))
}

/// Skeleton graphs of a batch of skeletons `(n, height, width)` with per-image road widths,
/// in parallel (the result does not depend on the thread count).
pub fn graph_from_skeleton_batch(
    skels: &[u8],
    masks: Option<&[u8]>,
    n: usize,
    width: usize,
    height: usize,
    road_widths: &[f32],
    p: &ClassicParams,
) -> Result<Vec<Graph>> {
    if skels.len() != n * width * height {
        return Err(Error::arg("skeletons", format!("expected {n} x {height} x {width} bytes, got {}", skels.len())));
    }
    if road_widths.len() != n {
        return Err(Error::arg("road_widths", format!("expected {n} values, got {}", road_widths.len())));
    }
    if let Some(m) = masks {
        if m.len() != skels.len() {
            return Err(Error::arg("masks", format!("expected {} bytes like the skeletons, got {}", skels.len(), m.len())));
        }
    }
    let sz = width * height;
    (0..n)
        .into_par_iter()
        .map(|k| {
            let mk = masks.map(|m| &m[k * sz..(k + 1) * sz]);
            graph_from_skeleton(&skels[k * sz..(k + 1) * sz], mk, width, height, road_widths[k], p)
        })
        .collect()
}

fn finish(mut work: Work, mask: Option<&[u8]>, p: &ClassicParams) -> Graph {
    let w = work.w;
    work.mark_exits(p.exit_margin * w + 1.0, mask);
    work.cleanup(p);
    work.retract_ends(p.end_retract * w);
    work.into_graph(p)
}

/// Parse one road mask (nonzero = road) with the classic parser: thinning
/// ([`crate::thin`]), the road width estimate of [`super::road_width_from`], then the rules of
/// [`graph_from_skeleton`].
/// The skeleton of an ego layout or any image parsed whole: the hairs of a ragged wide road
/// are pruned before the width is estimated (see `skeleton::width::estimate_width`).
pub fn parse_mask(mask: &[u8], width: usize, height: usize, p: &ClassicParams) -> Result<Graph> {
    Ok(Staged::new(mask, width, height, p)?.finish(p))
}

/// [`parse_mask`] without the hair pruning: the whole-map parse that the parse by pieces
/// ([`super::parse_mask_by_strips`], [`super::parse_pieces`]) equals, where no piece sees
/// the distances of the whole map.
pub fn parse_map_mask(mask: &[u8], width: usize, height: usize, p: &ClassicParams) -> Result<Graph> {
    Ok(Staged::build(mask, width, height, p, None, false)?.finish(p))
}

/// A dead end of the classic parser's graph (degree 1, not a border exit): its position and
/// the unit direction in which its road leaves it (pointing out of the road's end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DeadEnd {
    pub pos: [f32; 2],
    pub dir: [f32; 2],
}

/// [`parse_mask`] stopped after the clean-up rules (before end retraction and bend nodes),
/// so that [`crate::clean`] can read the road width and the dead ends, then finish it.
pub(crate) struct Staged {
    work: Work,
}

impl Staged {
    /// Thin `mask`, trace, estimate the road width, mark border exits, run the clean-up.
    pub(crate) fn new(mask: &[u8], width: usize, height: usize, p: &ClassicParams) -> Result<Staged> {
        Staged::with_width(mask, width, height, p, None)
    }

    /// [`Staged::new`] with the road width given (`Some(w)`, px) instead of estimated, so that
    /// windows of a map see the same width as the whole map.
    pub(crate) fn with_width(
        mask: &[u8],
        width: usize,
        height: usize,
        p: &ClassicParams,
        road_width: Option<f32>,
    ) -> Result<Staged> {
        Staged::build(mask, width, height, p, road_width, road_width.is_none())
    }

    fn build(
        mask: &[u8],
        width: usize,
        height: usize,
        p: &ClassicParams,
        road_width: Option<f32>,
        hairs: bool,
    ) -> Result<Staged> {
        check_image("mask", mask, width, height)?;
        p.validate()?;
        let mut skel = vec![0u8; width * height];
        crate::thin::thin_into(mask, width, height, &mut skel, false)?;
        let mut work = Work::trace(&skel, width, height, 1.0);
        let w = road_width.unwrap_or_else(|| estimate_width(mask, width, height, &mut work, hairs));
        work.w = w;
        work.mark_exits(p.exit_margin * w + 1.0, Some(mask));
        work.cleanup(p);
        Ok(Staged { work })
    }

    /// The road width estimate (px).
    pub(crate) fn road_width(&self) -> f32 {
        self.work.w
    }

    /// The dead ends; each direction is taken from the point `along` px back along its road
    /// (or the road's other end when it is shorter).
    pub(crate) fn dead_ends(&self, along: f32) -> Vec<DeadEnd> {
        let wk = &self.work;
        let mut out = Vec::new();
        for (n, node) in wk.nodes.iter().enumerate() {
            if !node.alive || node.exit.is_some() || wk.at[n].len() != 1 {
                continue;
            }
            let b = &wk.branches[wk.at[n][0]];
            if b.a == b.b {
                continue;
            }
            let pos = node.pos();
            let fwd = b.a == n;
            let pts = &b.pts;
            let k = pts.len();
            let at = |i: usize| if fwd { pts[i] } else { pts[k - 1 - i] };
            let (mut acc, mut q) = (0.0f32, at(k - 1));
            for i in 1..k {
                acc += dist(at(i - 1), at(i));
                if acc >= along {
                    q = at(i);
                    break;
                }
            }
            let (dx, dy) = (pos[0] - q[0], pos[1] - q[1]);
            let l = (dx * dx + dy * dy).sqrt();
            if l > 1e-3 {
                out.push(DeadEnd { pos, dir: [dx / l, dy / l] });
            }
        }
        out
    }

    /// One skeleton pixel of each road (branch) the parse keeps: the middle of its polyline.
    pub(crate) fn road_points(&self) -> Vec<[f32; 2]> {
        self.work.branches.iter().filter(|b| b.alive).map(|b| b.pts[b.pts.len() / 2]).collect()
    }

    /// The rest of the parse: end retraction and bend nodes.
    pub(crate) fn finish(mut self, p: &ClassicParams) -> Graph {
        let w = self.work.w;
        self.work.retract_ends(p.end_retract * w);
        self.work.into_graph(p)
    }
}

/// [`parse_mask`] over a batch `(n, height, width)`, images in parallel (the result does
/// not depend on the thread count).
pub fn parse_batch(masks: &[u8], n: usize, width: usize, height: usize, p: &ClassicParams) -> Result<Vec<Graph>> {
    if width == 0 || height == 0 || masks.len() != n * width * height {
        return Err(Error::arg("masks", format!("expected {n} x {height} x {width} bytes, got {}", masks.len())));
    }
    p.validate()?;
    let sz = width * height;
    (0..n).into_par_iter().with_max_len(1).map(|k| parse_mask(&masks[k * sz..(k + 1) * sz], width, height, p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canvas(w: usize, h: usize) -> Vec<u8> {
        vec![0u8; w * h]
    }

    fn hline(s: &mut [u8], w: usize, y: usize, x0: usize, x1: usize) {
        for x in x0..=x1 {
            s[y * w + x] = 1;
        }
    }

    fn vline(s: &mut [u8], w: usize, x: usize, y0: usize, y1: usize) {
        for y in y0..=y1 {
            s[y * w + x] = 1;
        }
    }

    #[test]
    fn straight_road_two_exits() {
        let (w, h) = (64, 64);
        let mut s = canvas(w, h);
        vline(&mut s, w, 32, 2, 61);
        let g = graph_from_skeleton(&s, None, w, h, 5.0, &ClassicParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 2);
        assert_eq!(g.edges.len(), 1);
        let ys: Vec<f32> = g.nodes.iter().map(|p| p[1]).collect();
        assert!(ys.contains(&0.0) && ys.contains(&63.0), "exits snapped to the border: {ys:?}");
    }

    #[test]
    fn cross_with_spur_is_five_nodes() {
        let (w, h) = (64, 64);
        let mut s = canvas(w, h);
        vline(&mut s, w, 32, 0, 63);
        hline(&mut s, w, 32, 0, 63);
        // a short spur off the vertical road, not at the border
        hline(&mut s, w, 50, 33, 37);
        let g = graph_from_skeleton(&s, None, w, h, 5.0, &ClassicParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 5, "{g:?}");
        assert_eq!(g.edges.len(), 4);
    }

    #[test]
    fn a_wide_road_with_a_ragged_border_is_one_road() {
        // a T of roads 60 px wide at 384 px, a 4 x 4 px bump every 8 px along two borders:
        // thinning draws a hair to every bump (the width estimate must not count them)
        let (w, h) = (384, 384);
        let mut m = canvas(w, h);
        for y in 100..160 {
            hline(&mut m, w, y, 0, w - 1);
        }
        for y in 160..h {
            for x in 162..222 {
                m[y * w + x] = 1;
            }
        }
        for x in (4..w - 8).step_by(8) {
            for y in 96..100 {
                hline(&mut m, w, y, x, x + 3);
            }
        }
        for y in (180..h - 8).step_by(8) {
            for x in 222..226 {
                m[y * w + x] = 1;
                m[(y + 1) * w + x] = 1;
                m[(y + 2) * w + x] = 1;
                m[(y + 3) * w + x] = 1;
            }
        }
        let g = parse_mask(&m, w, h, &ClassicParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 4, "{g:?}");
        assert_eq!(g.edges.len(), 3);
        let staged = Staged::new(&m, w, h, &ClassicParams::default()).unwrap();
        assert!((staged.road_width() - 60.0).abs() < 9.0, "width {}", staged.road_width());
    }

    #[test]
    fn l_turn_gets_a_bend() {
        let (w, h) = (64, 64);
        let mut s = canvas(w, h);
        vline(&mut s, w, 32, 32, 63);
        hline(&mut s, w, 32, 0, 32);
        let g = graph_from_skeleton(&s, None, w, h, 5.0, &ClassicParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 3, "{g:?}");
        assert_eq!(g.edges.len(), 2);
    }

    #[test]
    fn ring_has_three_nodes_and_bad_input_errors() {
        let (w, h) = (64, 64);
        let mut s = canvas(w, h);
        hline(&mut s, w, 10, 10, 50);
        hline(&mut s, w, 50, 10, 50);
        vline(&mut s, w, 10, 10, 50);
        vline(&mut s, w, 50, 10, 50);
        let g = graph_from_skeleton(&s, None, w, h, 3.0, &ClassicParams::default()).unwrap();
        assert!(g.nodes.len() >= 3);
        g.validate().unwrap();
        assert!(graph_from_skeleton(&s[1..], None, w, h, 3.0, &ClassicParams::default()).is_err());
        assert!(graph_from_skeleton(&s, None, w, h, f32::NAN, &ClassicParams::default()).is_err());
        let bad = ClassicParams { spur_factor: -1.0, ..Default::default() };
        assert!(graph_from_skeleton(&s, None, w, h, 3.0, &bad).is_err());
    }

    #[test]
    fn exit_stays_near_its_end_on_a_road_along_the_border() {
        // a road hugging the left border from y = 20 down to the bottom
        let (w, h) = (64, 64);
        let mut s = canvas(w, h);
        let mut m = canvas(w, h);
        vline(&mut s, w, 1, 20, 63);
        for y in 18..64 {
            for x in 0..3 {
                m[y * w + x] = 1;
            }
        }
        let g = graph_from_skeleton(&s, Some(&m), w, h, 3.0, &ClassicParams::default()).unwrap();
        // its top end stays near y = 20 (not moved to the middle of the long left-border run)
        assert!(g.nodes.iter().any(|p| p[1] < 25.0), "{g:?}");
    }

    #[test]
    fn empty_is_empty() {
        let g = graph_from_skeleton(&canvas(8, 8), None, 8, 8, 1.0, &ClassicParams::default()).unwrap();
        assert!(g.nodes.is_empty() && g.edges.is_empty());
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// Any mask (random blobs and noise): no panic, a valid canonical graph, nodes inside
        /// the image, the same result on a second call and in a batch.
        #[test]
        fn any_mask_gives_a_valid_graph(
            w in 2usize..48, h in 2usize..48,
            seed in any::<u64>(), density in 0u32..100,
        ) {
            let mut x = seed | 1;
            let mut m = vec![0u8; w * h];
            for v in m.iter_mut() {
                x ^= x << 13; x ^= x >> 7; x ^= x << 17;
                *v = ((x % 100) < density as u64) as u8 * 255;
            }
            let p = ClassicParams::default();
            let g = parse_mask(&m, w, h, &p).unwrap();
            g.validate().unwrap();
            let mut c = g.clone();
            c.canonicalize();
            prop_assert_eq!(&c, &g);
            for q in &g.nodes {
                prop_assert!(q[0] >= -0.5 && q[0] <= w as f32 - 0.5 && q[1] >= -0.5 && q[1] <= h as f32 - 0.5, "{q:?}");
            }
            prop_assert_eq!(&parse_mask(&m, w, h, &p).unwrap(), &g);
            let mut two = m.clone();
            two.extend_from_slice(&m);
            let b = parse_batch(&two, 2, w, h, &p).unwrap();
            prop_assert_eq!(&b[0], &g);
            prop_assert_eq!(&b[1], &g);
        }
    }

    #[test]
    fn parse_mask_errors() {
        let p = ClassicParams::default();
        assert!(parse_mask(&[0u8; 10], 4, 4, &p).is_err());
        assert!(parse_mask(&[], 0, 0, &p).is_err());
        assert!(parse_batch(&[0u8; 31], 2, 4, 4, &p).is_err());
        assert!(graph_from_skeleton_batch(&[0u8; 32], None, 2, 4, 4, &[1.0], &p).is_err());
    }
}
