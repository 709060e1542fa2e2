//! The drivable road network in local metres: OSM nodes, one edge per way segment, ways as
//! node sequences (for headings along a road), and a uniform grid over the edges.

use super::project::Projection;
use super::read::{read_raw, RawRoads, WayInfo};
use crate::geom::FastMap;
use crate::{Error, Result};
use std::path::Path;

/// One way segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadEdge {
    pub a: u32,
    pub b: u32,
    pub info: WayInfo,
    /// Index of its way in [`RoadNetwork::ways`] and position: `ways[way][pos] == a`,
    /// `ways[way][pos + 1] == b`.
    pub way: u32,
    pub pos: u32,
    pub length: f64,
}

/// The drivable road network of a region.
#[derive(Debug, Clone)]
pub struct RoadNetwork {
    pub projection: Projection,
    /// Node positions, metres (x east, y north).
    pub nodes: Vec<[f64; 2]>,
    pub osm_ids: Vec<i64>,
    pub edges: Vec<RoadEdge>,
    /// Ways as node index sequences (OSM ways split where the extract lacks a node).
    pub ways: Vec<Vec<u32>>,
    /// Arc length at each node of each way, metres.
    pub way_arc: Vec<Vec<f64>>,
    pub(crate) grid: Grid,
}

/// Uniform grid over edge bounding boxes (CSR layout).
#[derive(Debug, Clone)]
pub(crate) struct Grid {
    pub x0: f64,
    pub y0: f64,
    pub cell: f64,
    pub nx: usize,
    pub ny: usize,
    pub start: Vec<u32>,
    pub items: Vec<u32>,
}

impl Grid {
    fn cell_range(&self, lo: f64, hi: f64, o: f64, n: usize) -> (usize, usize) {
        let a = ((lo - o) / self.cell).floor().max(0.0) as usize;
        let b = ((hi - o) / self.cell).floor().max(0.0) as usize;
        (a.min(n - 1), b.min(n - 1))
    }

    fn build(nodes: &[[f64; 2]], edges: &[RoadEdge], cell: f64) -> Grid {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in nodes {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        // Each edge goes into every cell of its bounding box: long edges (a stranger's file can
        // hold ways 1000 km long) would fill millions of cells, so the cell grows until all the
        // entries fit a budget linear in the number of edges. Real road data never reaches it,
        // and a coarser grid only makes the "may meet" answers of `query` larger.
        let budget = 8 * edges.len() as u64 + (1 << 22);
        let mut cell = cell;
        let mut g = loop {
            let nx = (((x1 - x0) / cell).floor() as usize + 1).clamp(1, 4096);
            let ny = (((y1 - y0) / cell).floor() as usize + 1).clamp(1, 4096);
            let c = cell.max((x1 - x0) / nx as f64).max((y1 - y0) / ny as f64) * (1.0 + 1e-9);
            let g = Grid { x0, y0, cell: c, nx, ny, start: Vec::new(), items: Vec::new() };
            let entries: u64 = edges
                .iter()
                .map(|e| {
                    let (p, q) = (nodes[e.a as usize], nodes[e.b as usize]);
                    let (cx0, cx1) = g.cell_range(p[0].min(q[0]), p[0].max(q[0]), x0, nx);
                    let (cy0, cy1) = g.cell_range(p[1].min(q[1]), p[1].max(q[1]), y0, ny);
                    ((cx1 - cx0 + 1) * (cy1 - cy0 + 1)) as u64
                })
                .sum();
            if entries <= budget || (nx == 1 && ny == 1) {
                break g;
            }
            cell = c * 2.0;
        };
        let (nx, ny) = (g.nx, g.ny);
        g.start = vec![0; nx * ny + 1];
        let mut per: Vec<(u32, u32)> = Vec::new();
        for (k, e) in edges.iter().enumerate() {
            let (p, q) = (nodes[e.a as usize], nodes[e.b as usize]);
            let (cx0, cx1) = g.cell_range(p[0].min(q[0]), p[0].max(q[0]), x0, nx);
            let (cy0, cy1) = g.cell_range(p[1].min(q[1]), p[1].max(q[1]), y0, ny);
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    per.push(((cy * nx + cx) as u32, k as u32));
                }
            }
        }
        per.sort_unstable();
        for &(c, _) in &per {
            g.start[c as usize + 1] += 1;
        }
        for i in 0..nx * ny {
            g.start[i + 1] += g.start[i];
        }
        g.items = per.into_iter().map(|(_, k)| k).collect();
        g
    }

    /// Edges whose bounding box may meet the box `[x0, x1] x [y0, y1]`, each once, sorted.
    pub fn query(&self, b: [f64; 4], out: &mut Vec<u32>) {
        out.clear();
        if b[2] < self.x0 || b[3] < self.y0 {
            return;
        }
        let (cx0, cx1) = self.cell_range(b[0], b[2], self.x0, self.nx);
        let (cy0, cy1) = self.cell_range(b[1], b[3], self.y0, self.ny);
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                let c = cy * self.nx + cx;
                out.extend_from_slice(&self.items[self.start[c] as usize..self.start[c + 1] as usize]);
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

impl RoadNetwork {
    /// Build from nodes (metres) and ways (node index sequences with their info). Consecutive
    /// repeated nodes and zero-length segments are dropped. Errors when no edge remains.
    pub fn from_parts(
        projection: Projection,
        nodes: Vec<[f64; 2]>,
        osm_ids: Vec<i64>,
        ways: Vec<(WayInfo, Vec<u32>)>,
        what: &str,
    ) -> Result<RoadNetwork> {
        let mut edges = Vec::new();
        let mut out_ways = Vec::new();
        let mut way_arc = Vec::new();
        for (info, seq) in ways {
            let mut w: Vec<u32> = Vec::with_capacity(seq.len());
            for &n in &seq {
                if n as usize >= nodes.len() {
                    return Err(Error::InvalidData(format!("{what}: way references missing node {n}")));
                }
                if let Some(&last) = w.last() {
                    let (p, q) = (nodes[last as usize], nodes[n as usize]);
                    if last == n || (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-6 {
                        continue;
                    }
                }
                w.push(n);
            }
            if w.len() < 2 {
                continue;
            }
            let wi = out_ways.len() as u32;
            let mut arc = vec![0.0];
            for (pos, s) in w.windows(2).enumerate() {
                let (p, q) = (nodes[s[0] as usize], nodes[s[1] as usize]);
                let length = (p[0] - q[0]).hypot(p[1] - q[1]);
                arc.push(arc[pos] + length);
                edges.push(RoadEdge { a: s[0], b: s[1], info, way: wi, pos: pos as u32, length });
            }
            out_ways.push(w);
            way_arc.push(arc);
        }
        if edges.is_empty() {
            return Err(Error::InvalidData(format!(
                "{what}: no drivable roads (highway=motorway ... residential, unclassified, service) in this file"
            )));
        }
        let grid = Grid::build(&nodes, &edges, 32.0);
        Ok(RoadNetwork { projection, nodes, osm_ids, edges, ways: out_ways, way_arc, grid })
    }

    pub(crate) fn from_raw(raw: RawRoads, what: &str) -> Result<RoadNetwork> {
        let RawRoads { ways, nodes } = raw;
        let ok = |ll: &(f64, f64)| ll.0.is_finite() && ll.1.is_finite() && ll.0.abs() <= 90.0 && ll.1.abs() <= 180.0;
        let (mut la0, mut la1, mut lo0, mut lo1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for (_, refs) in &ways {
            for id in refs {
                if let Some(ll) = nodes.get(id).filter(|ll| ok(ll)) {
                    la0 = la0.min(ll.0);
                    la1 = la1.max(ll.0);
                    lo0 = lo0.min(ll.1);
                    lo1 = lo1.max(ll.1);
                }
            }
        }
        if la0 > la1 {
            return Err(Error::InvalidData(format!(
                "{what}: no drivable roads (highway=motorway ... residential, unclassified, service) in this file"
            )));
        }
        let projection = Projection::new((la0 + la1) / 2.0, (lo0 + lo1) / 2.0);
        let mut index: FastMap<i64, u32> = FastMap::default();
        let mut pts = Vec::new();
        let mut ids = Vec::new();
        let mut out = Vec::new();
        for (info, refs) in ways {
            let mut run: Vec<u32> = Vec::new();
            for id in refs {
                match nodes.get(&id).filter(|ll| ok(ll)) {
                    Some(&(lat, lon)) => {
                        let k = *index.entry(id).or_insert_with(|| {
                            pts.push(projection.forward(lat, lon));
                            ids.push(id);
                            (pts.len() - 1) as u32
                        });
                        run.push(k);
                    }
                    None => {
                        if run.len() >= 2 {
                            out.push((info, std::mem::take(&mut run)));
                        }
                        run.clear();
                    }
                }
            }
            if run.len() >= 2 {
                out.push((info, run));
            }
        }
        RoadNetwork::from_parts(projection, pts, ids, out, what)
    }

    /// Total drivable length, metres.
    pub fn total_length(&self) -> f64 {
        self.edges.iter().map(|e| e.length).sum()
    }

    /// Bounding box of the nodes `[x0, y0, x1, y1]`, metres.
    pub fn bounds(&self) -> [f64; 4] {
        let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for p in &self.nodes {
            b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
        }
        b
    }

    /// Point of way `w` at arc length `s` (clamped to the way).
    pub fn way_point(&self, w: usize, s: f64) -> [f64; 2] {
        let (seq, arc) = (&self.ways[w], &self.way_arc[w]);
        let s = s.clamp(0.0, *arc.last().unwrap_or(&0.0));
        let i = match arc.binary_search_by(|a| a.partial_cmp(&s).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(seq.len() - 2),
            Err(i) => i.saturating_sub(1).min(seq.len() - 2),
        };
        let (p, q) = (self.nodes[seq[i] as usize], self.nodes[seq[i + 1] as usize]);
        let len = arc[i + 1] - arc[i];
        let t = if len > 0.0 { ((s - arc[i]) / len).clamp(0.0, 1.0) } else { 0.0 };
        [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]
    }
}

/// Read the drivable road network of an `.osm.pbf` file, projected to local metres.
///
/// Errors: [`Error::Io`] when the file cannot be read, [`Error::InvalidData`] when it is not a
/// valid PBF (truncated, another format) or holds no drivable road.
pub fn read_pbf(path: impl AsRef<Path>, minor_service: bool) -> Result<RoadNetwork> {
    let path = path.as_ref();
    let what = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| Error::Io(std::io::Error::new(e.kind(), format!("{what}: {e}"))))?;
    if f.metadata().map(|m| m.is_dir()).unwrap_or(false) {
        return Err(Error::InvalidData(format!("{what}: is a folder, not an .osm.pbf file")));
    }
    let raw = read_raw(std::io::BufReader::new(f), &what, minor_service)?;
    RoadNetwork::from_raw(raw, &what)
}

/// [`read_pbf`] on the bytes of a PBF file held in memory.
pub fn read_pbf_bytes(bytes: &[u8], minor_service: bool) -> Result<RoadNetwork> {
    let raw = read_raw(std::io::Cursor::new(bytes), "<bytes>", minor_service)?;
    RoadNetwork::from_raw(raw, "<bytes>")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::osm::read::{RoadClass, WayInfo};

    pub fn info(class: RoadClass) -> WayInfo {
        WayInfo { class, link: false, oneway: 0, layer: 0, elevated: false, lanes: 0, width_dm: 0 }
    }

    /// A plus-shaped crossing of two 200 m roads at the origin, plus a way with a repeat.
    pub fn cross() -> RoadNetwork {
        let nodes = vec![[0.0, -100.0], [0.0, 0.0], [0.0, 100.0], [-100.0, 0.0], [100.0, 0.0]];
        let ways = vec![(info(RoadClass::Primary), vec![0, 1, 1, 2]), (info(RoadClass::Residential), vec![3, 1, 4])];
        RoadNetwork::from_parts(Projection::new(60.0, 25.0), nodes, vec![1, 2, 3, 4, 5], ways, "test").unwrap()
    }

    #[test]
    fn parts_and_grid() {
        let n = cross();
        assert_eq!(n.edges.len(), 4);
        assert_eq!(n.ways.len(), 2);
        assert!((n.total_length() - 400.0).abs() < 1e-9);
        let mut out = Vec::new();
        n.grid.query([5.0, 5.0, 10.0, 90.0], &mut out);
        assert!(out.contains(&1), "{out:?}");
        n.grid.query([1000.0, 1000.0, 1010.0, 1010.0], &mut out);
        assert!(out.is_empty());
        let p = n.way_point(0, 150.0);
        assert!((p[1] - 50.0).abs() < 1e-9);
    }

    #[test]
    fn empty_is_an_error() {
        let r = RoadNetwork::from_parts(
            Projection::new(0.0, 0.0),
            vec![[0.0, 0.0]],
            vec![1],
            vec![(info(RoadClass::Primary), vec![0, 0])],
            "x",
        );
        assert!(matches!(r, Err(Error::InvalidData(_))));
    }

    fn fixture(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures").join(name)
    }

    #[test]
    fn reads_the_fixture_and_rejects_its_truncations() {
        let net = read_pbf(fixture("helsinki-small.osm.pbf"), false).unwrap();
        assert!(net.edges.len() > 200, "{}", net.edges.len());
        assert!((net.projection.lat0 - 60.1717).abs() < 0.01);
        let all = read_pbf(fixture("helsinki-small.osm.pbf"), true).unwrap();
        assert!(all.edges.len() >= net.edges.len());
        let bytes = std::fs::read(fixture("helsinki-small.osm.pbf")).unwrap();
        assert_eq!(read_pbf_bytes(&bytes, false).unwrap().edges.len(), net.edges.len());
        for cut in [10, 100, 1000, bytes.len() / 3, bytes.len() - 1] {
            assert!(read_pbf_bytes(&bytes[..cut], false).is_err(), "cut at {cut}");
        }
        let mut flipped = bytes.clone();
        for i in (200..flipped.len()).step_by(97) {
            flipped[i] ^= 0x5a;
        }
        let _ = read_pbf_bytes(&flipped, false); // error or not, never a panic
        match read_pbf(fixture("helsinki-footways.osm.pbf"), false) {
            Err(Error::InvalidData(m)) => assert!(m.contains("no drivable roads"), "{m}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_bytes_are_errors_not_panics() {
        for bytes in [&b""[..], b"hello world, this is not a pbf", &[0u8, 0, 0, 9, 1, 2, 3][..], &[0xff; 64][..]] {
            assert!(read_pbf_bytes(bytes, false).is_err());
        }
        assert!(matches!(read_pbf("/nonexistent/x.osm.pbf", false), Err(Error::Io(_))));
    }
}
