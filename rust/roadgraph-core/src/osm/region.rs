//! The whole region as one binary map, with its ground-truth graph in pixel coordinates and
//! the pixel <-> metre transform (for large-map parsing and its metrics).
//!
//! Pixel `(x, y)` (x right, y down, pixel centres at integers) is at local metres
//! `east = x0_m + x * mpp`, `north = y0_m - y * mpp` of the network's [`Projection`].

use super::local::{simplify, Local};
use super::network::RoadNetwork;
use super::project::Projection;
use crate::raster::{check_size, try_zeroed, Canvas, Capsule};
use crate::{Error, Graph, Result};

/// Settings of [`rasterize_region`].
#[derive(Debug, Clone, PartialEq)]
pub struct RegionConfig {
    /// Metres per pixel (projected metres, true at the region's centre latitude).
    pub mpp: f64,
    /// Drawn road width, pixels (unless `by_class`).
    pub width_px: f32,
    /// Draw each road at its carriageway width instead, `WayInfo::carriageway_m() / mpp` px
    /// (its `width` or `lanes` tag where present, its class default otherwise).
    pub by_class: bool,
    /// Empty border around the roads, pixels.
    pub margin_px: u32,
    /// Douglas-Peucker tolerance for bend nodes, pixels.
    pub simplify_px: f64,
    /// Nodes closer than this are merged, pixels.
    pub merge_px: f64,
    /// Refuse maps with more pixels than this.
    pub max_pixels: u64,
}

impl Default for RegionConfig {
    fn default() -> Self {
        RegionConfig {
            mpp: 0.3125,
            width_px: 7.0,
            by_class: false,
            margin_px: 16,
            simplify_px: 1.5,
            merge_px: 2.0,
            max_pixels: 1 << 32,
        }
    }
}

/// A rasterised region.
#[derive(Debug, Clone)]
pub struct RegionRaster {
    /// `width * height` bytes, row-major, road 1, background 0.
    pub image: Vec<u8>,
    pub width: u32,
    pub height: u32,
    /// Ground truth: junctions, dead ends, bends; in pixels of `image`.
    pub graph: Graph,
    pub mpp: f64,
    /// Local metres of the centre of pixel (0, 0).
    pub x0_m: f64,
    pub y0_m: f64,
    pub projection: Projection,
}

impl RegionRaster {
    /// Pixel -> (lat, lon) degrees.
    pub fn pixel_to_latlon(&self, x: f64, y: f64) -> (f64, f64) {
        self.projection.inverse(self.x0_m + x * self.mpp, self.y0_m - y * self.mpp)
    }
}

/// Rasterise the whole network (see the module docs).
pub fn rasterize_region(net: &RoadNetwork, cfg: &RegionConfig) -> Result<RegionRaster> {
    if !(cfg.mpp.is_finite() && cfg.mpp > 0.0) {
        return Err(Error::arg("mpp", format!("must be > 0, got {}", cfg.mpp)));
    }
    if !(cfg.width_px.is_finite() && cfg.width_px > 0.0 && cfg.width_px <= 1000.0) {
        return Err(Error::arg("width", format!("must be in (0, 1000] px, got {}", cfg.width_px)));
    }
    let b = net.bounds();
    let m = cfg.margin_px as f64;
    let wf = ((b[2] - b[0]) / cfg.mpp).ceil() + 1.0 + 2.0 * m;
    let hf = ((b[3] - b[1]) / cfg.mpp).ceil() + 1.0 + 2.0 * m;
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail too
    if !(wf * hf <= cfg.max_pixels as f64) {
        return Err(Error::arg(
            "mpp",
            format!("the map would be {wf} x {hf} px (more than {} pixels); use a larger --mpp", cfg.max_pixels),
        ));
    }
    let (w, h) = (wf as usize, hf as usize);
    let n = check_size("map", w, h)?;
    let mut image = try_zeroed("map", n)?;
    let x0_m = b[0] - m * cfg.mpp;
    let y0_m = b[3] + m * cfg.mpp;
    let to_px = |p: [f64; 2]| [(p[0] - x0_m) / cfg.mpp, (y0_m - p[1]) / cfg.mpp];
    let mut l = Local::default();
    l.pts = net.nodes.iter().map(|&p| to_px(p)).collect();
    l.border = vec![false; l.pts.len()];
    // each edge once, at the widest of its ways' widths (px)
    let px_of = |e: &super::RoadEdge| -> f64 {
        if cfg.by_class {
            (e.info.carriageway_m() / cfg.mpp).clamp(1.0, 1000.0)
        } else {
            cfg.width_px as f64
        }
    };
    let mut drawn: Vec<([u32; 2], f64)> =
        net.edges.iter().map(|e| (if e.a < e.b { [e.a, e.b] } else { [e.b, e.a] }, px_of(e))).collect();
    drawn.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(y.1.total_cmp(&x.1)));
    drawn.dedup_by_key(|d| d.0);
    {
        let mut canvas = Canvas::new(&mut image, w, h)?;
        for (e, wpx) in &drawn {
            canvas.capsule(&Capsule::new_f64(l.pts[e[0] as usize], l.pts[e[1] as usize], wpx / 2.0), 1);
        }
    }
    let edges: Vec<[u32; 2]> = drawn.into_iter().map(|d| d.0).collect();
    l.edges = edges;
    let graph = simplify(&l, w as u32, h as u32, cfg.simplify_px, cfg.merge_px);
    Ok(RegionRaster { image, width: w as u32, height: h as u32, graph, mpp: cfg.mpp, x0_m, y0_m, projection: net.projection })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::osm::network::tests::cross;

    #[test]
    fn cross_region() {
        let net = cross();
        let r = rasterize_region(&net, &RegionConfig { mpp: 1.0, ..RegionConfig::default() }).unwrap();
        assert_eq!((r.width, r.height), (233, 233));
        // a plus: centre junction + 4 ends
        assert_eq!(r.graph.nodes.len(), 5);
        assert_eq!(r.graph.edges.len(), 4);
        let c = r.graph.nodes.iter().position(|p| (p[0] - 116.0).abs() < 1e-3 && (p[1] - 116.0).abs() < 1e-3).unwrap();
        assert_eq!(r.image[116 * 233 + 116], 1);
        assert!(r.image.iter().all(|&v| v <= 1));
        let (lat, lon) = r.pixel_to_latlon(r.graph.nodes[c][0] as f64, r.graph.nodes[c][1] as f64);
        let [x, y] = net.projection.forward(lat, lon);
        assert!(x.abs() < 1e-6 && y.abs() < 1e-6);
        assert!(rasterize_region(&net, &RegionConfig { mpp: 0.0, ..RegionConfig::default() }).is_err());
        assert!(rasterize_region(&net, &RegionConfig { mpp: 1e-4, ..RegionConfig::default() }).is_err());
    }

    #[test]
    fn widths_by_class() {
        // the cross: a primary road north-south (10 m two-way), a residential one east-west (6 m)
        let net = cross();
        let cfg = RegionConfig { mpp: 0.5, by_class: true, ..RegionConfig::default() };
        let r = rasterize_region(&net, &cfg).unwrap();
        let (w, h) = (r.width as usize, r.height as usize);
        let (cx, cy) = (w / 2, h / 2);
        let across_primary: usize = (0..w).map(|x| r.image[(cy - 100) * w + x] as usize).sum();
        let across_residential: usize = (0..h).map(|y| r.image[y * w + cx + 100] as usize).sum();
        assert!((across_primary as f64 - 20.0).abs() <= 1.0, "{across_primary}");
        assert!((across_residential as f64 - 12.0).abs() <= 1.0, "{across_residential}");
        // the graph does not depend on the widths
        let plain = rasterize_region(&net, &RegionConfig { by_class: false, ..cfg }).unwrap();
        assert_eq!(plain.graph.edges, r.graph.edges);
        let thin: usize = (0..w).map(|x| plain.image[(cy - 100) * w + x] as usize).sum();
        assert!((thin as f64 - 7.0).abs() <= 1.0, "{thin}");
    }
}
