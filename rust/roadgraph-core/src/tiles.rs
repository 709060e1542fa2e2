//! Large maps: splitting a map into overlapping tiles, and merging the tile graphs back into
//! one map graph.
//!
//! # Tiling
//! A [`TileGrid`] places `tile` x `tile` tiles with stride `tile - overlap` along each axis;
//! the last tile of a row / column is aligned to the map border, so every tile is full size
//! and every pixel is covered. Origins are `(x0, y0)` (column, row of the tile's top-left
//! pixel), row-major.
//!
//! # Merging
//! Every tile *owns* a core rectangle: the map is cut in the middle of each overlap, so the
//! cores partition the map (half-open, in continuous pixel coordinates where pixel centres
//! are integers) and each keeps the part of its tile farthest from the tile's own borders,
//! where a parser sees the most context. [`merge_tiles`] then
//! 1. shifts each tile graph into map coordinates and clips its edges to the tile's core
//!    (rayon, one task per tile); an edge leaving the core ends in a *cut node* on the cut
//!    line;
//! 2. joins roads across cuts: a cut node is fused with its mutually nearest cut node of
//!    another tile within `join_radius`;
//! 3. fuses any two nodes within `fuse_radius` (union-find; the fused position is the mean
//!    of the non-cut members, or of all members where all are cut nodes);
//! 4. removes second copies of roads near cuts: where a road runs along a cut, both tiles
//!    may keep a piece of it; a dead end starting at an unjoined cut that runs within
//!    `dedup_radius` of the rest of the graph all along is such a copy, and goes;
//! 5. bridges gaps along cuts: where a road runs along a cut, each tile may drop the stretch
//!    on the other side, and copies of a road crossing a cut at a shallow angle end far
//!    apart along it; dead ends at cuts still unjoined are fused (at their midpoint) with the
//!    mutually nearest such dead end of another tile within `bridge_radius`;
//! 6. removes redundant degree-2 nodes: each chain of degree-2 nodes between two other nodes
//!    is simplified by Douglas-Peucker with tolerance `simplify_tol` (parallel chains and
//!    cycles keep enough nodes to stay distinct).
//!
//! Neighbour search is by spatial hashing (points sorted by grid cell, 3 x 3 cell lookups),
//! never all pairs. Results do not depend on the thread count.

use rayon::prelude::*;

use crate::{Error, Graph, Result};

/// The tile layout of a `width` x `height` map.
#[derive(Debug, Clone, PartialEq)]
pub struct TileGrid {
    pub width: u32,
    pub height: u32,
    pub tile: u32,
    pub overlap: u32,
    /// Tile start columns.
    pub xs: Vec<u32>,
    /// Tile start rows.
    pub ys: Vec<u32>,
}

fn axis_starts(len: u32, tile: u32, stride: u32) -> Vec<u32> {
    let mut v = Vec::new();
    let mut s = 0u32;
    loop {
        if s as u64 + tile as u64 >= len as u64 {
            v.push(len - tile);
            break;
        }
        v.push(s);
        s += stride;
    }
    v
}

/// Cut positions of one axis: `cuts[i]..cuts[i + 1]` is tile `i`'s core (continuous coords).
fn axis_cuts(starts: &[u32], tile: u32) -> Vec<f32> {
    let n = starts.len();
    let mut c = Vec::with_capacity(n + 1);
    c.push(f32::NEG_INFINITY);
    for i in 1..n {
        // Middle of the overlap of tiles i-1 and i: [s_i - 0.5, s_{i-1} + tile - 0.5].
        c.push((starts[i] as f64 + starts[i - 1] as f64 + tile as f64 - 1.0) as f32 * 0.5);
    }
    c.push(f32::INFINITY);
    c
}

impl TileGrid {
    /// The grid for a map of `width` x `height` pixels.
    ///
    /// Errors: an empty map, `tile == 0`, `overlap >= tile`, a map smaller than one tile.
    pub fn new(width: u32, height: u32, tile: u32, overlap: u32) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::InvalidData(format!("map is empty ({width} x {height} pixels)")));
        }
        if tile == 0 {
            return Err(Error::arg("tile", "must be at least 1 pixel"));
        }
        if overlap >= tile {
            return Err(Error::arg("overlap", format!("must be smaller than the tile size {tile}, got {overlap}")));
        }
        if width < tile || height < tile {
            return Err(Error::arg(
                "tile",
                format!("map of {width} x {height} pixels is smaller than one {tile} x {tile} tile"),
            ));
        }
        let stride = tile - overlap;
        Ok(TileGrid {
            width,
            height,
            tile,
            overlap,
            xs: axis_starts(width, tile, stride),
            ys: axis_starts(height, tile, stride),
        })
    }

    /// Number of tiles.
    pub fn len(&self) -> usize {
        self.xs.len() * self.ys.len()
    }

    /// Always false (a grid has at least one tile).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Tile origins `(x0, y0)`, row-major.
    pub fn origins(&self) -> Vec<[u32; 2]> {
        let mut v = Vec::with_capacity(self.len());
        for &y in &self.ys {
            for &x in &self.xs {
                v.push([x, y]);
            }
        }
        v
    }

    /// Grid indices `(ix, iy)` of a tile origin, or `None` where it is not on the grid.
    pub fn index_of(&self, origin: [u32; 2]) -> Option<(usize, usize)> {
        let ix = self.xs.binary_search(&origin[0]).ok()?;
        let iy = self.ys.binary_search(&origin[1]).ok()?;
        Some((ix, iy))
    }

    /// Core rectangle `[x_lo, x_hi, y_lo, y_hi]` of tile `(ix, iy)`: the half-open region
    /// `x_lo <= x < x_hi, y_lo <= y < y_hi` it owns (infinite at the map borders).
    pub fn core(&self, ix: usize, iy: usize) -> [f32; 4] {
        let cx = axis_cuts(&self.xs, self.tile);
        let cy = axis_cuts(&self.ys, self.tile);
        [cx[ix], cx[ix + 1], cy[iy], cy[iy + 1]]
    }
}

/// Copy tiles out of a row-major `width` x `height` map into `out` (`origins.len()` tiles of
/// `tile * tile` bytes each, row-major), binarised: 1 where the map is nonzero, else 0.
pub fn extract_tiles(
    map: &[u8],
    width: u32,
    height: u32,
    origins: &[[u32; 2]],
    tile: u32,
    out: &mut [u8],
) -> Result<()> {
    let (w, h, t) = (width as usize, height as usize, tile as usize);
    if map.len() != w * h {
        return Err(Error::arg("map", format!("expected {w} x {h} = {} bytes, got {}", w * h, map.len())));
    }
    if out.len() != origins.len() * t * t {
        return Err(Error::arg("out", format!("expected {} bytes, got {}", origins.len() * t * t, out.len())));
    }
    if t == 0 {
        return Err(Error::arg("tile", "must be at least 1 pixel"));
    }
    for (k, o) in origins.iter().enumerate() {
        if o[0] as usize + t > w || o[1] as usize + t > h {
            return Err(Error::arg(
                "origins",
                format!("tile {k} at ({}, {}) does not fit in the {w} x {h} map", o[0], o[1]),
            ));
        }
    }
    out.par_chunks_mut(t * t).zip(origins.par_iter()).for_each(|(dst, o)| {
        let (x0, y0) = (o[0] as usize, o[1] as usize);
        for r in 0..t {
            let src = &map[(y0 + r) * w + x0..(y0 + r) * w + x0 + t];
            for (d, s) in dst[r * t..(r + 1) * t].iter_mut().zip(src) {
                *d = (*s != 0) as u8;
            }
        }
    });
    Ok(())
}

/// Parameters of [`merge_tiles`], in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MergeParams {
    /// Any two nodes closer than this are fused.
    pub fuse_radius: f32,
    /// Cut nodes of different tiles closer than this (mutually nearest) are joined.
    pub join_radius: f32,
    /// Douglas-Peucker tolerance for removing degree-2 nodes (0: only exactly straight runs).
    pub simplify_tol: f32,
    /// A dead-end road starting at an unjoined cut that runs within this distance of the rest
    /// of the graph all along is a second tile's copy of a road near a cut: removed
    /// (0: never).
    pub dedup_radius: f32,
    /// Dead ends at cuts left unjoined (and not copies) are fused with the mutually nearest
    /// such dead end of another tile within this distance (0: never).
    pub bridge_radius: f32,
}

impl Default for MergeParams {
    fn default() -> Self {
        MergeParams { fuse_radius: 2.0, join_radius: 12.0, simplify_tol: 1.0, dedup_radius: 6.0, bridge_radius: 36.0 }
    }
}

impl MergeParams {
    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("fuse_radius", self.fuse_radius),
            ("join_radius", self.join_radius),
            ("simplify_tol", self.simplify_tol),
            ("dedup_radius", self.dedup_radius),
            ("bridge_radius", self.bridge_radius),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::arg(name, format!("must be a finite number >= 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// Tile graphs in tile coordinates, concatenated: tile `k` has nodes
/// `nodes[node_offsets[k]..node_offsets[k + 1]]` and edges (indices local to the tile)
/// `edges[edge_offsets[k]..edge_offsets[k + 1]]`, and its top-left pixel at `origins[k]`.
#[derive(Debug, Clone, Copy)]
pub struct TileGraphs<'a> {
    pub origins: &'a [[u32; 2]],
    pub nodes: &'a [[f32; 2]],
    pub edges: &'a [[u32; 2]],
    pub node_offsets: &'a [usize],
    pub edge_offsets: &'a [usize],
}

impl TileGraphs<'_> {
    fn validate(&self, grid: &TileGrid) -> Result<()> {
        let t = self.origins.len();
        for (name, off, total) in [
            ("node_offsets", self.node_offsets, self.nodes.len()),
            ("edge_offsets", self.edge_offsets, self.edges.len()),
        ] {
            if off.len() != t + 1 || off[0] != 0 || off[t] != total || off.windows(2).any(|w| w[0] > w[1]) {
                return Err(Error::arg(name, format!("must be {} non-decreasing offsets from 0 to {total}", t + 1)));
            }
        }
        for (k, o) in self.origins.iter().enumerate() {
            if grid.index_of(*o).is_none() {
                return Err(Error::arg("origins", format!("tile {k} at ({}, {}) is not on the tile grid", o[0], o[1])));
            }
            let n = (self.node_offsets[k + 1] - self.node_offsets[k]) as u32;
            for e in &self.edges[self.edge_offsets[k]..self.edge_offsets[k + 1]] {
                if e[0] >= n || e[1] >= n {
                    return Err(Error::InvalidData(format!(
                        "tile {k}: edge ({}, {}) points at a missing node (tile graph has {n} nodes)",
                        e[0], e[1]
                    )));
                }
            }
        }
        // Nodes must lie in (or near) their tile: finite, within one tile size of it.
        let (lo, hi) = (-(grid.tile as f32), 2.0 * grid.tile as f32);
        if let Some(p) = self.nodes.iter().find(|p| !(p[0] >= lo && p[0] <= hi && p[1] >= lo && p[1] <= hi)) {
            return Err(Error::InvalidData(format!(
                "tile graph node ({}, {}) is not finite or lies far outside its {} x {} tile",
                p[0], p[1], grid.tile, grid.tile
            )));
        }
        Ok(())
    }
}

/// Clip segment `p + t (q - p)`, `t in [0, 1]`, to the closed rectangle
/// `[x_lo, x_hi] x [y_lo, y_hi]` (Liang-Barsky). Returns `(t0, t1)` or `None`.
fn clip_segment(p: [f32; 2], q: [f32; 2], r: [f32; 4]) -> Option<(f32, f32)> {
    let d = [q[0] - p[0], q[1] - p[1]];
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for (pk, qk) in [
        (-d[0], p[0] - r[0]),
        (d[0], r[1] - p[0]),
        (-d[1], p[1] - r[2]),
        (d[1], r[3] - p[1]),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let t = qk / pk;
            if pk < 0.0 {
                if t > t1 {
                    return None;
                }
                if t > t0 {
                    t0 = t;
                }
            } else {
                if t < t0 {
                    return None;
                }
                if t < t1 {
                    t1 = t;
                }
            }
        }
    }
    Some((t0, t1))
}

#[inline]
fn inside(p: [f32; 2], r: [f32; 4]) -> bool {
    p[0] >= r[0] && p[0] < r[1] && p[1] >= r[2] && p[1] < r[3]
}

/// One tile's contribution in map coordinates.
#[derive(Default)]
struct Piece {
    nodes: Vec<[f32; 2]>,
    cut: Vec<bool>,
    edges: Vec<[u32; 2]>,
}

fn clip_tile(nodes: &[[f32; 2]], edges: &[[u32; 2]], origin: [u32; 2], core: [f32; 4]) -> Piece {
    let (ox, oy) = (origin[0] as f32, origin[1] as f32);
    let shifted: Vec<[f32; 2]> = nodes.iter().map(|p| [p[0] + ox, p[1] + oy]).collect();
    let mut piece = Piece::default();
    let mut idx = vec![u32::MAX; nodes.len()];
    for (i, p) in shifted.iter().enumerate() {
        if inside(*p, core) {
            idx[i] = piece.nodes.len() as u32;
            piece.nodes.push(*p);
            piece.cut.push(false);
        }
    }
    for e in edges {
        let (a, b) = (e[0] as usize, e[1] as usize);
        if a == b {
            continue;
        }
        if idx[a] != u32::MAX && idx[b] != u32::MAX {
            piece.edges.push([idx[a], idx[b]]);
            continue;
        }
        let (p, q) = (shifted[a], shifted[b]);
        let Some((t0, t1)) = clip_segment(p, q, core) else { continue };
        let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        if (t1 - t0) * len <= 1e-4 {
            continue;
        }
        let mut end = |t: f32, own: u32, at_end: bool| -> u32 {
            if own != u32::MAX && ((at_end && t >= 1.0) || (!at_end && t <= 0.0)) {
                return own;
            }
            piece.nodes.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            piece.cut.push(true);
            (piece.nodes.len() - 1) as u32
        };
        let i0 = end(t0, idx[a], false);
        let i1 = end(t1, idx[b], true);
        if i0 != i1 {
            piece.edges.push([i0, i1]);
        }
    }
    piece
}

struct UnionFind(Vec<u32>);

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind((0..n as u32).collect())
    }
    fn find(&mut self, mut i: u32) -> u32 {
        while self.0[i as usize] != i {
            let g = self.0[self.0[i as usize] as usize];
            self.0[i as usize] = g;
            i = g;
        }
        i
    }
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        // Smaller index becomes the root: deterministic.
        if ra < rb {
            self.0[rb as usize] = ra;
        } else if rb < ra {
            self.0[ra as usize] = rb;
        }
    }
}

/// Points bucketed by grid cell (sorted by cell key, CSR over the occupied cells), for radius
/// queries without all pairs: a query visits the 3 x 3 cells around a cell.
struct SpatialHash {
    /// Occupied cells, sorted; key = (cx << 32) | cy, so the cells (cx, cy - 1..=cy + 1) are
    /// consecutive keys.
    cells: Vec<u64>,
    /// Points of cell k: `order[start[k]..start[k + 1]]`.
    start: Vec<u32>,
    order: Vec<u32>,
}

impl SpatialHash {
    fn key(cx: i64, cy: i64) -> u64 {
        (((cx + (1 << 31)) as u64) << 32) | ((cy + (1 << 31)) as u64 & 0xffff_ffff)
    }
    fn new(points: &[[f32; 2]], cell: f32) -> Self {
        let inv = 1.0 / cell;
        let mut keys: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (Self::key((p[0] * inv).floor() as i64, (p[1] * inv).floor() as i64), i as u32))
            .collect();
        sort_big(&mut keys);
        let mut cells = Vec::new();
        let mut start = Vec::new();
        for (k, e) in keys.iter().enumerate() {
            if cells.last() != Some(&e.0) {
                cells.push(e.0);
                start.push(k as u32);
            }
        }
        start.push(keys.len() as u32);
        SpatialHash { cells, start, order: keys.into_iter().map(|e| e.1).collect() }
    }
    /// Calls `f(i, j)` once for every pair of points i != j in neighbouring cells (both orders).
    fn for_pairs(&self, mut f: impl FnMut(u32, u32)) {
        // Cells are visited in key order, so for each column offset the first / past-last
        // neighbouring cell only move forward: three pairs of cursors, no searching.
        let nc = self.cells.len();
        let mut lo_ptr = [0usize; 3];
        let mut hi_ptr = [0usize; 3];
        for (c, &key) in self.cells.iter().enumerate() {
            let (cx, cy) = ((key >> 32) as i64 - (1 << 31), (key & 0xffff_ffff) as i64 - (1 << 31));
            let mine = &self.order[self.start[c] as usize..self.start[c + 1] as usize];
            for d in 0..3 {
                let dx = d as i64 - 1;
                let lo = Self::key(cx + dx, cy - 1);
                let hi = Self::key(cx + dx, cy + 1);
                while lo_ptr[d] < nc && self.cells[lo_ptr[d]] < lo {
                    lo_ptr[d] += 1;
                }
                if hi_ptr[d] < lo_ptr[d] {
                    hi_ptr[d] = lo_ptr[d];
                }
                while hi_ptr[d] < nc && self.cells[hi_ptr[d]] <= hi {
                    hi_ptr[d] += 1;
                }
                let (a, b) = (lo_ptr[d], hi_ptr[d]);
                if a == b {
                    continue;
                }
                let others = &self.order[self.start[a] as usize..self.start[b] as usize];
                for &i in mine {
                    for &j in others {
                        if i != j {
                            f(i, j);
                        }
                    }
                }
            }
        }
    }
}

/// Sort in parallel where it pays (the result is the same either way: a total order).
fn sort_big<T: Ord + Send>(v: &mut [T]) {
    if v.len() > 16_384 {
        v.par_sort_unstable();
    } else {
        v.sort_unstable();
    }
}

fn seg_dist2(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 { (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (x, y) = (a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]);
    x * x + y * y
}

/// Douglas-Peucker on `chain` (node indices); marks kept interior points in `keep`.
/// With `min_one`, keeps at least the farthest interior point (if there is one).
fn douglas_peucker(chain: &[u32], pts: &[[f32; 2]], tol2: f32, min_one: bool, keep: &mut [bool]) {
    let mut stack = vec![(0usize, chain.len() - 1, min_one)];
    while let Some((i, j, force)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (a, b) = (pts[chain[i] as usize], pts[chain[j] as usize]);
        let (mut best, mut bd) = (i + 1, -1.0f32);
        for k in i + 1..j {
            let d = seg_dist2(pts[chain[k] as usize], a, b);
            if d > bd {
                bd = d;
                best = k;
            }
        }
        if bd > tol2 || force {
            keep[chain[best] as usize] = true;
            stack.push((i, best, false));
            stack.push((best, j, false));
        }
    }
}

/// A small multiplicative hasher for integer keys (deterministic, no DoS concerns here).
#[derive(Default, Clone, Copy)]
struct FastHash;

#[derive(Default)]
struct FastHasher(u64);

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.0 = (self.0.rotate_left(32) ^ v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0 ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

impl std::hash::BuildHasher for FastHash {
    type Hasher = FastHasher;
    fn build_hasher(&self) -> FastHasher {
        FastHasher(0)
    }
}

/// Remove redundant degree-2 nodes (see the module docs). Returns the simplified graph.
pub fn simplify(nodes: &[[f32; 2]], edges: &[[u32; 2]], tol: f32) -> (Vec<[f32; 2]>, Vec<[u32; 2]>) {
    let n = nodes.len();
    // CSR adjacency.
    let mut deg = vec![0u32; n + 1];
    for e in edges {
        deg[e[0] as usize] += 1;
        deg[e[1] as usize] += 1;
    }
    let mut start = vec![0usize; n + 1];
    for i in 0..n {
        start[i + 1] = start[i] + deg[i] as usize;
    }
    let mut fill = start.clone();
    let mut adj = vec![(0u32, 0u32); start[n]]; // (neighbour, edge id)
    for (k, e) in edges.iter().enumerate() {
        adj[fill[e[0] as usize]] = (e[1], k as u32);
        fill[e[0] as usize] += 1;
        adj[fill[e[1] as usize]] = (e[0], k as u32);
        fill[e[1] as usize] += 1;
    }
    let mut keep: Vec<bool> = (0..n).map(|i| deg[i] != 2).collect();
    let mut used = vec![false; edges.len()];
    let tol2 = tol * tol;
    let mut out_edges: Vec<[u32; 2]> = Vec::with_capacity(edges.len());
    let mut direct: std::collections::HashSet<(u32, u32), FastHash> = Default::default();
    let mut chain: Vec<u32> = Vec::new();

    let walk = |s: u32, first: (u32, u32), used: &mut [bool], chain: &mut Vec<u32>| {
        chain.clear();
        chain.push(s);
        let (mut prev, mut cur) = (s, first.0);
        used[first.1 as usize] = true;
        chain.push(cur);
        while deg[cur as usize] == 2 && cur != s {
            let nb = &adj[start[cur as usize]..start[cur as usize + 1]];
            let next = if !used[nb[0].1 as usize] { nb[0] } else if !used[nb[1].1 as usize] { nb[1] } else { break };
            used[next.1 as usize] = true;
            prev = cur;
            cur = next.0;
            chain.push(cur);
        }
        let _ = prev;
    };

    let mut emit = |chain: &[u32], keep: &mut [bool], out: &mut Vec<[u32; 2]>| {
        let (s, e) = (chain[0], *chain.last().unwrap());
        let closed = s == e;
        if chain.len() > 2 {
            if closed {
                // Split at the interior point farthest from s; keep one more in each half.
                let ps = nodes[s as usize];
                let far = (1..chain.len() - 1)
                    .max_by(|&a, &b| {
                        let da = seg_dist2(nodes[chain[a] as usize], ps, ps);
                        let db = seg_dist2(nodes[chain[b] as usize], ps, ps);
                        da.partial_cmp(&db).unwrap().then(b.cmp(&a))
                    })
                    .unwrap();
                keep[chain[far] as usize] = true;
                douglas_peucker(&chain[..=far], nodes, tol2, true, keep);
                douglas_peucker(&chain[far..], nodes, tol2, false, keep);
            } else {
                let key = (s.min(e), s.max(e));
                douglas_peucker(chain, nodes, tol2, false, keep);
                let any_inner = chain[1..chain.len() - 1].iter().any(|&v| keep[v as usize]);
                if !any_inner && !direct.insert(key) {
                    // A parallel chain already joins s and e directly: keep this one distinct.
                    douglas_peucker(chain, nodes, f32::INFINITY, true, keep);
                }
            }
        } else if !closed {
            direct.insert((s.min(e), s.max(e)));
        }
        let mut last = s;
        for &v in &chain[1..] {
            if keep[v as usize] || v == e {
                if v != last {
                    out.push([last.min(v), last.max(v)]);
                }
                last = v;
            }
        }
    };

    // Chains starting at nodes of degree != 2.
    for s in 0..n as u32 {
        if deg[s as usize] == 2 {
            continue;
        }
        for k in start[s as usize]..start[s as usize + 1] {
            let nb = adj[k];
            if used[nb.1 as usize] {
                continue;
            }
            walk(s, nb, &mut used, &mut chain);
            emit(&chain, &mut keep, &mut out_edges);
        }
    }
    // Pure cycles of degree-2 nodes.
    for s in 0..n as u32 {
        if deg[s as usize] != 2 {
            continue;
        }
        let k = start[s as usize];
        if used[adj[k].1 as usize] {
            continue;
        }
        keep[s as usize] = true;
        walk(s, adj[k], &mut used, &mut chain);
        emit(&chain, &mut keep, &mut out_edges);
    }
    // Re-index the kept nodes.
    let mut new_idx = vec![u32::MAX; n];
    let mut out_nodes = Vec::new();
    for i in 0..n {
        if keep[i] {
            new_idx[i] = out_nodes.len() as u32;
            out_nodes.push(nodes[i]);
        }
    }
    let mut out: Vec<[u32; 2]> = out_edges
        .iter()
        .map(|e| {
            let (a, b) = (new_idx[e[0] as usize], new_idx[e[1] as usize]);
            [a.min(b), a.max(b)]
        })
        .filter(|e| e[0] != e[1])
        .collect();
    out.sort_unstable();
    out.dedup();
    (out_nodes, out)
}

/// Fuse nodes: any two within `fuse_radius`, and mutually nearest cut nodes of different tiles
/// within `join_radius`. Returns the fused nodes and the edges remapped (canonical, unique).
fn fuse(
    nodes: &[[f32; 2]],
    cut: &[bool],
    tile_of: &[u32],
    edges: &[[u32; 2]],
    fuse_radius: f32,
    join_radius: f32,
) -> (Vec<[f32; 2]>, Vec<[u32; 2]>, Vec<bool>, Vec<u32>) {
    let n = nodes.len();
    let mut uf = UnionFind::new(n);
    let cell = fuse_radius.max(join_radius);
    if cell > 0.0 && n > 1 {
        let cell = cell.max(1e-2); // a coarser cell is still correct, and keeps keys in range
        let hash = SpatialHash::new(nodes, cell);
        let (f2, j2) = (fuse_radius * fuse_radius, join_radius * join_radius);
        // Nearest cut partner of each cut node (another tile's, within join radius).
        let mut best: Vec<(f32, u32)> = vec![(f32::INFINITY, u32::MAX); n];
        // The partition union-find ends with does not depend on the union order (and the
        // root of each set is its smallest index), so pairs are united as they are found.
        hash.for_pairs(|i, j| {
            let (p, q) = (nodes[i as usize], nodes[j as usize]);
            let d2 = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]);
            if d2 <= f2 && i < j {
                uf.union(i, j);
            }
            if d2 <= j2 && cut[i as usize] && cut[j as usize] && tile_of[i as usize] != tile_of[j as usize] {
                let b = &mut best[i as usize];
                if d2 < b.0 || (d2 == b.0 && j < b.1) {
                    *b = (d2, j);
                }
            }
        });
        for i in 0..n {
            let j = best[i].1;
            if j != u32::MAX && (j as usize) > i && best[j as usize].1 == i as u32 {
                uf.union(i as u32, j);
            }
        }
    }
    // Fused positions: mean of non-cut members, else of all members.
    let mut root_idx = vec![u32::MAX; n];
    let mut sums: Vec<[f64; 4]> = Vec::new(); // sum non-cut x, y, count non-cut; count all
    let mut sums_cut: Vec<[f64; 2]> = Vec::new();
    let mut map = vec![0u32; n];
    let mut tiles: Vec<u32> = Vec::new();
    for i in 0..n {
        let r = uf.find(i as u32) as usize;
        if root_idx[r] == u32::MAX {
            root_idx[r] = sums.len() as u32;
            sums.push([0.0; 4]);
            sums_cut.push([0.0; 2]);
            tiles.push(tile_of[i]);
        }
        let k = root_idx[r] as usize;
        map[i] = k as u32;
        if tiles[k] != tile_of[i] {
            tiles[k] = u32::MAX;
        }
        let p = nodes[i];
        if cut[i] {
            sums_cut[k][0] += p[0] as f64;
            sums_cut[k][1] += p[1] as f64;
        } else {
            sums[k][0] += p[0] as f64;
            sums[k][1] += p[1] as f64;
            sums[k][2] += 1.0;
        }
        sums[k][3] += 1.0;
    }
    let out_nodes: Vec<[f32; 2]> = sums
        .iter()
        .zip(&sums_cut)
        .map(|(s, c)| {
            if s[2] > 0.0 {
                [(s[0] / s[2]) as f32, (s[1] / s[2]) as f32]
            } else {
                [(c[0] / s[3]) as f32, (c[1] / s[3]) as f32]
            }
        })
        .collect();
    let mut out_edges: Vec<[u32; 2]> = edges
        .iter()
        .map(|e| {
            let (a, b) = (map[e[0] as usize], map[e[1] as usize]);
            [a.min(b), a.max(b)]
        })
        .filter(|e| e[0] != e[1])
        .collect();
    sort_big(&mut out_edges);
    out_edges.dedup();
    let cut_only = sums.iter().map(|s| s[2] == 0.0).collect();
    (out_nodes, out_edges, cut_only, tiles)
}

/// Bridge gaps along cuts: a dead end made only of cut nodes (degree 1, or degree 0: a
/// fragment a tile kept of a road clipping its core's corner) is fused, at the midpoint, with
/// the mutually nearest such node of another tile within `radius`. Two tiles' copies of a road
/// crossing a cut at a shallow angle, or running along it, end at points of the cut far
/// apart; fusing them joins the road without a detour. Two rounds, so that a fragment fused
/// with one end can take the next. Returns the new graph.
fn bridge(
    nodes: Vec<[f32; 2]>,
    edges: Vec<[u32; 2]>,
    cut_only: &[bool],
    tile: &[u32],
    radius: f32,
) -> (Vec<[f32; 2]>, Vec<[u32; 2]>) {
    if radius <= 0.0 {
        return (nodes, edges);
    }
    let (mut nodes, mut edges) = (nodes, edges);
    let mut cut_only = cut_only.to_vec();
    let mut tile = tile.to_vec();
    for _round in 0..2 {
        let mut deg = vec![0u32; nodes.len()];
        for e in edges.iter() {
            deg[e[0] as usize] += 1;
            deg[e[1] as usize] += 1;
        }
        let ends: Vec<u32> =
            (0..nodes.len() as u32).filter(|&i| deg[i as usize] <= 1 && cut_only[i as usize]).collect();
        if ends.len() < 2 {
            break;
        }
        let pts: Vec<[f32; 2]> = ends.iter().map(|&i| nodes[i as usize]).collect();
        let hash = SpatialHash::new(&pts, radius.max(1e-2));
        let r2 = radius * radius;
        let mut best = vec![(f32::INFINITY, u32::MAX); ends.len()];
        hash.for_pairs(|a, b| {
            let (i, j) = (ends[a as usize] as usize, ends[b as usize] as usize);
            // Another tile's (a node already fused across tiles may pair with any).
            if tile[i] == tile[j] && tile[i] != u32::MAX {
                return;
            }
            let (p, q) = (pts[a as usize], pts[b as usize]);
            let d2 = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]);
            let bb = &mut best[a as usize];
            if d2 <= r2 && (d2 < bb.0 || (d2 == bb.0 && b < bb.1)) {
                *bb = (d2, b);
            }
        });
        let mut target: Vec<u32> = (0..nodes.len() as u32).collect();
        let mut any = false;
        for a in 0..ends.len() {
            let b = best[a].1;
            if b != u32::MAX && (b as usize) > a && best[b as usize].1 == a as u32 {
                let (i, j) = (ends[a] as usize, ends[b as usize] as usize);
                let (p, q) = (nodes[i], nodes[j]);
                nodes[i] = [(p[0] + q[0]) * 0.5, (p[1] + q[1]) * 0.5];
                target[j] = i as u32;
                tile[i] = u32::MAX;
                any = true;
            }
        }
        if !any {
            break;
        }
        let mut idx = vec![u32::MAX; nodes.len()];
        let mut out_nodes = Vec::with_capacity(nodes.len());
        let (mut out_cut, mut out_tile) = (Vec::with_capacity(nodes.len()), Vec::with_capacity(nodes.len()));
        for i in 0..nodes.len() {
            if target[i] == i as u32 {
                idx[i] = out_nodes.len() as u32;
                out_nodes.push(nodes[i]);
                out_cut.push(cut_only[i]);
                out_tile.push(tile[i]);
            }
        }
        let mut out_edges: Vec<[u32; 2]> = edges
            .iter()
            .map(|e| {
                let (a, b) = (idx[target[e[0] as usize] as usize], idx[target[e[1] as usize] as usize]);
                [a.min(b), a.max(b)]
            })
            .filter(|e| e[0] != e[1])
            .collect();
        out_edges.sort_unstable();
        out_edges.dedup();
        nodes = out_nodes;
        edges = out_edges;
        cut_only = out_cut;
        tile = out_tile;
    }
    // Fragments left alone (degree 0, only cut nodes) are dropped.
    let mut deg = vec![0u32; nodes.len()];
    for e in edges.iter() {
        deg[e[0] as usize] += 1;
        deg[e[1] as usize] += 1;
    }
    if (0..nodes.len()).any(|i| deg[i] == 0 && cut_only[i]) {
        let mut idx = vec![u32::MAX; nodes.len()];
        let mut out_nodes = Vec::with_capacity(nodes.len());
        for i in 0..nodes.len() {
            if !(deg[i] == 0 && cut_only[i]) {
                idx[i] = out_nodes.len() as u32;
                out_nodes.push(nodes[i]);
            }
        }
        edges = edges.iter().map(|e| [idx[e[0] as usize], idx[e[1] as usize]]).collect();
        nodes = out_nodes;
    }
    (nodes, edges)
}

/// A dense set of grid cells over a bounding box (cells outside it are never in the set).
struct CellMask {
    inv: f32,
    x0: i64,
    y0: i64,
    nx: i64,
    ny: i64,
    bits: Vec<bool>,
}

impl CellMask {
    fn new(nodes: &[[f32; 2]], cell: f32) -> Self {
        let inv = 1.0 / cell;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in nodes {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        if nodes.is_empty() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let x0 = (lo[0] * inv).floor() as i64 - 1;
        let y0 = (lo[1] * inv).floor() as i64 - 1;
        let nx = (hi[0] * inv).floor() as i64 + 2 - x0;
        let ny = (hi[1] * inv).floor() as i64 + 2 - y0;
        CellMask { inv, x0, y0, nx, ny, bits: vec![false; (nx * ny) as usize] }
    }
    fn cell(&self, p: [f32; 2]) -> (i64, i64) {
        ((p[0] * self.inv).floor() as i64, (p[1] * self.inv).floor() as i64)
    }
    fn slot(&self, cx: i64, cy: i64) -> Option<usize> {
        let (x, y) = (cx - self.x0, cy - self.y0);
        (x >= 0 && y >= 0 && x < self.nx && y < self.ny).then(|| (y * self.nx + x) as usize)
    }
    /// Mark the cell of `p` and the 8 around it.
    fn mark_around(&mut self, p: [f32; 2]) {
        let (cx, cy) = self.cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(k) = self.slot(cx + dx, cy + dy) {
                    self.bits[k] = true;
                }
            }
        }
    }
    fn contains(&self, cx: i64, cy: i64) -> bool {
        self.slot(cx, cy).is_some_and(|k| self.bits[k])
    }
}

/// Edges bucketed by grid cell: each edge is sampled every `cell / 2` and listed in the cells
/// of its samples. With `cell >= 2 radius`, every edge within `radius` of a point is listed in
/// the 3 x 3 cells around the point's cell.
struct EdgeGrid {
    cell: f32,
    keys: Vec<(u64, u32)>,
}

impl EdgeGrid {
    /// Only cells in `interest` are listed.
    fn new(nodes: &[[f32; 2]], edges: &[[u32; 2]], cell: f32, interest: &CellMask) -> Self {
        let inv = 1.0 / cell;
        let mut keys = Vec::new();
        for (k, e) in edges.iter().enumerate() {
            let (a, b) = (nodes[e[0] as usize], nodes[e[1] as usize]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let steps = ((len / (0.5 * cell)).ceil() as usize).max(1);
            let mut last = u64::MAX;
            for j in 0..=steps {
                let t = j as f32 / steps as f32;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                let (cx, cy) = ((p[0] * inv).floor() as i64, (p[1] * inv).floor() as i64);
                let key = SpatialHash::key(cx, cy);
                if key != last {
                    if interest.contains(cx, cy) {
                        keys.push((key, k as u32));
                    }
                    last = key;
                }
            }
        }
        keys.sort_unstable();
        keys.dedup();
        EdgeGrid { cell, keys }
    }
    /// Edges listed in the 3 x 3 cells around `p` (an edge may come more than once).
    fn near(&self, p: [f32; 2], mut f: impl FnMut(u32) -> bool) -> bool {
        let inv = 1.0 / self.cell;
        let (cx, cy) = ((p[0] * inv).floor() as i64, (p[1] * inv).floor() as i64);
        for dx in -1..=1 {
            let lo = SpatialHash::key(cx + dx, cy - 1);
            let hi = SpatialHash::key(cx + dx, cy + 1);
            let s = self.keys.partition_point(|e| e.0 < lo);
            for e in self.keys[s..].iter().take_while(|e| e.0 <= hi) {
                if f(e.1) {
                    return true;
                }
            }
        }
        false
    }
}

/// Remove second copies of roads near cuts (see [`MergeParams::dedup_radius`]): a chain of
/// edges from a degree-1 node made only of cut nodes to the next node of degree != 2 is
/// removed where every point along it (sampled every `radius / 2`) lies within `radius` of
/// an edge outside the chain. Chains are visited in node order against the current graph,
/// so of two copies at most one goes. Nodes left without edges are dropped.
fn prune_duplicates(
    nodes: Vec<[f32; 2]>,
    edges: Vec<[u32; 2]>,
    cut_only: &[bool],
    radius: f32,
) -> (Vec<[f32; 2]>, Vec<[u32; 2]>, Option<Vec<u32>>) {
    let n = nodes.len();
    let mut deg = vec![0u32; n];
    for e in &edges {
        deg[e[0] as usize] += 1;
        deg[e[1] as usize] += 1;
    }
    let starts: Vec<u32> = (0..n as u32).filter(|&i| deg[i as usize] == 1 && cut_only[i as usize]).collect();
    if radius <= 0.0 || starts.is_empty() {
        return (nodes, edges, None);
    }
    let mut start = vec![0usize; n + 1];
    for i in 0..n {
        start[i + 1] = start[i] + deg[i] as usize;
    }
    let mut fill = start.clone();
    let mut adj = vec![(0u32, 0u32); start[n]];
    for (k, e) in edges.iter().enumerate() {
        adj[fill[e[0] as usize]] = (e[1], k as u32);
        fill[e[0] as usize] += 1;
        adj[fill[e[1] as usize]] = (e[0], k as u32);
        fill[e[1] as usize] += 1;
    }
    let cell = (2.0 * radius).max(64.0);
    // Cells the chains can query (their cells and the 8 around): only those are indexed.
    let mut interest = CellMask::new(&nodes, cell);
    {
        let mut mark = |p: [f32; 2]| interest.mark_around(p);
        for &s0 in &starts {
            let (mut prev, mut cur, mut steps) = (u32::MAX, s0, 0usize);
            mark(nodes[s0 as usize]);
            loop {
                let Some(&(v, k)) = adj[start[cur as usize]..start[cur as usize + 1]].iter().find(|(_, k)| *k != prev) else {
                    break;
                };
                let (a, b) = (nodes[cur as usize], nodes[v as usize]);
                let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                let n_s = ((len / (0.5 * cell)).ceil() as usize).max(1);
                for j in 1..=n_s {
                    let t = j as f32 / n_s as f32;
                    mark([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
                }
                prev = k;
                cur = v;
                steps += 1;
                if deg[v as usize] != 2 || steps > edges.len() {
                    break;
                }
            }
        }
    }
    let grid = EdgeGrid::new(&nodes, &edges, cell, &interest);
    let r2 = radius * radius;
    let mut deleted = vec![false; edges.len()];
    let had_edges: Vec<bool> = deg.iter().map(|&d| d > 0).collect();
    let mut chain_edges: Vec<u32> = Vec::new();
    let mut chain_nodes: Vec<u32> = Vec::new();
    for &s in &starts {
        if deg[s as usize] != 1 {
            continue;
        }
        chain_edges.clear();
        chain_nodes.clear();
        chain_nodes.push(s);
        let mut cur = s;
        let mut prev_edge = u32::MAX;
        loop {
            let next = adj[start[cur as usize]..start[cur as usize + 1]]
                .iter()
                .find(|(_, k)| !deleted[*k as usize] && *k != prev_edge)
                .copied();
            let Some((v, k)) = next else { break };
            chain_edges.push(k);
            chain_nodes.push(v);
            prev_edge = k;
            cur = v;
            if deg[v as usize] != 2 || chain_edges.len() > edges.len() {
                break;
            }
        }
        if chain_edges.is_empty() {
            continue;
        }
        let end = *chain_nodes.last().unwrap();
        let end_is_junction = deg[end as usize] > 2;
        let covered = |p: [f32; 2]| -> bool {
            grid.near(p, |k| {
                !deleted[k as usize]
                    && !chain_edges.contains(&k)
                    && seg_dist2(p, nodes[edges[k as usize][0] as usize], nodes[edges[k as usize][1] as usize]) <= r2
            })
        };
        let mut redundant = true;
        'outer: for pair in chain_nodes.windows(2) {
            let (a, b) = (nodes[pair[0] as usize], nodes[pair[1] as usize]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let steps = ((len / (radius * 0.5)).ceil() as usize).max(1);
            for j in 0..=steps {
                let t = j as f32 / steps as f32;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                // Near a junction end the junction's other edges cover the chain trivially.
                if end_is_junction {
                    let e = nodes[end as usize];
                    if (p[0] - e[0]).powi(2) + (p[1] - e[1]).powi(2) <= r2 {
                        continue;
                    }
                }
                if !covered(p) {
                    redundant = false;
                    break 'outer;
                }
            }
        }
        if redundant {
            for &k in &chain_edges {
                deleted[k as usize] = true;
                let e = edges[k as usize];
                deg[e[0] as usize] -= 1;
                deg[e[1] as usize] -= 1;
            }
        }
    }
    let keep_node: Vec<bool> = (0..n).map(|i| deg[i] > 0 || !had_edges[i]).collect();
    let mut idx = vec![u32::MAX; n];
    let mut out_nodes = Vec::with_capacity(n);
    let mut kept = Vec::with_capacity(n);
    for i in 0..n {
        if keep_node[i] {
            idx[i] = out_nodes.len() as u32;
            out_nodes.push(nodes[i]);
            kept.push(i as u32);
        }
    }
    let out_edges = edges
        .iter()
        .enumerate()
        .filter(|(k, _)| !deleted[*k])
        .map(|(_, e)| [idx[e[0] as usize], idx[e[1] as usize]])
        .collect();
    (out_nodes, out_edges, Some(kept))
}

/// Merge tile graphs (in tile coordinates) into one graph of the `width` x `height` map laid
/// out by `grid` (see the module docs for the steps).
pub fn merge_tiles(grid: &TileGrid, tiles: TileGraphs<'_>, params: MergeParams) -> Result<Graph> {
    params.validate()?;
    tiles.validate(grid)?;
    let cx = axis_cuts(&grid.xs, grid.tile);
    let cy = axis_cuts(&grid.ys, grid.tile);
    let pieces: Vec<Piece> = (0..tiles.origins.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|k| {
            let o = tiles.origins[k];
            let (ix, iy) = grid.index_of(o).expect("validated");
            let core = [cx[ix], cx[ix + 1], cy[iy], cy[iy + 1]];
            let nodes = &tiles.nodes[tiles.node_offsets[k]..tiles.node_offsets[k + 1]];
            let edges = &tiles.edges[tiles.edge_offsets[k]..tiles.edge_offsets[k + 1]];
            clip_tile(nodes, edges, o, core)
        })
        .collect();
    let total_n: usize = pieces.iter().map(|p| p.nodes.len()).sum();
    let total_e: usize = pieces.iter().map(|p| p.edges.len()).sum();
    let mut nodes = Vec::with_capacity(total_n);
    let mut cut = Vec::with_capacity(total_n);
    let mut tile_of = Vec::with_capacity(total_n);
    let mut edges = Vec::with_capacity(total_e);
    for (k, p) in pieces.iter().enumerate() {
        let off = nodes.len() as u32;
        nodes.extend_from_slice(&p.nodes);
        cut.extend_from_slice(&p.cut);
        tile_of.extend(std::iter::repeat(k as u32).take(p.nodes.len()));
        edges.extend(p.edges.iter().map(|e| [e[0] + off, e[1] + off]));
    }
    drop(pieces);
    let (fn_, fe, cut_only, tiles_of) = fuse(&nodes, &cut, &tile_of, &edges, params.fuse_radius, params.join_radius);
    let (fn_, fe, kept) = prune_duplicates(fn_, fe, &cut_only, params.dedup_radius);
    let (cut_only, tiles_of) = match kept {
        None => (cut_only, tiles_of),
        Some(k) => (
            k.iter().map(|&i| cut_only[i as usize]).collect(),
            k.iter().map(|&i| tiles_of[i as usize]).collect(),
        ),
    };
    let (fn_, fe) = bridge(fn_, fe, &cut_only, &tiles_of, params.bridge_radius);
    let (sn, se) = simplify(&fn_, &fe, params.simplify_tol);
    let mut g = Graph { nodes: sn, edges: se, width: grid.width, height: grid.height };
    g.canonicalize();
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn total_length(g: &Graph) -> f64 {
        g.edges
            .iter()
            .map(|e| {
                let (a, b) = (g.nodes[e[0] as usize], g.nodes[e[1] as usize]);
                (((a[0] - b[0]) as f64).powi(2) + ((a[1] - b[1]) as f64).powi(2)).sqrt()
            })
            .sum()
    }

    fn components(n: usize, edges: &[[u32; 2]]) -> usize {
        let mut uf = UnionFind::new(n);
        for e in edges {
            uf.union(e[0], e[1]);
        }
        (0..n as u32).filter(|&i| uf.find(i) == i).count()
    }

    /// A perfect parser: the map graph clipped to each tile's full extent, in tile coords.
    fn perfect_tiles(g: &Graph, grid: &TileGrid) -> (Vec<[u32; 2]>, Vec<[f32; 2]>, Vec<[u32; 2]>, Vec<usize>, Vec<usize>) {
        let origins = grid.origins();
        let (mut nodes, mut edges, mut no, mut eo) = (Vec::new(), Vec::new(), vec![0], vec![0]);
        let t = grid.tile as f32;
        for o in &origins {
            let (ox, oy) = (o[0] as f32, o[1] as f32);
            let local: Vec<[f32; 2]> = g.nodes.iter().map(|p| [p[0] - ox, p[1] - oy]).collect();
            let r0 = [-0.5, t - 0.5, -0.5, t - 0.5];
            // Reuse clip_tile with the tile's own extent (treating every node as in-tile).
            let piece = clip_tile(&local, &g.edges, [0, 0], r0);
            nodes.extend_from_slice(&piece.nodes);
            edges.extend_from_slice(&piece.edges);
            no.push(nodes.len());
            eo.push(edges.len());
        }
        (origins, nodes, edges, no, eo)
    }

    #[test]
    fn grid_basic() {
        let g = TileGrid::new(300, 128, 128, 16).unwrap();
        assert_eq!(g.xs, vec![0, 112, 172]);
        assert_eq!(g.ys, vec![0]);
        assert_eq!(g.len(), 3);
        let c = g.core(1, 0);
        assert_eq!(c[0], (112.0 + 0.0 + 127.0) / 2.0);
        assert_eq!(c[1], (172.0 + 112.0 + 127.0) / 2.0);
        assert!(c[2].is_infinite() && c[3].is_infinite());
        assert_eq!(TileGrid::new(128, 128, 128, 0).unwrap().len(), 1);
    }

    #[test]
    fn grid_errors() {
        assert!(TileGrid::new(0, 10, 4, 1).is_err());
        assert!(TileGrid::new(100, 100, 0, 0).is_err());
        assert!(TileGrid::new(100, 100, 16, 16).is_err());
        assert!(TileGrid::new(100, 50, 64, 8).is_err());
    }

    #[test]
    fn extract_binarises() {
        let (w, h) = (6u32, 5u32);
        let map: Vec<u8> = (0..w * h).map(|i| if i % 3 == 0 { 7 } else { 0 }).collect();
        let mut out = vec![0u8; 2 * 4];
        extract_tiles(&map, w, h, &[[0, 0], [4, 3]], 2, &mut out).unwrap();
        assert_eq!(&out[..4], &[1, 0, 1, 0]);
        assert_eq!(&out[4..], &[(map[22] != 0) as u8, (map[23] != 0) as u8, (map[28] != 0) as u8, (map[29] != 0) as u8]);
        assert!(extract_tiles(&map, w, h, &[[5, 0]], 2, &mut out[..4]).is_err());
    }

    #[test]
    fn road_across_border_is_joined() {
        // A horizontal road through a 2-tile map, seen by both tiles in their own coordinates.
        let grid = TileGrid::new(240, 128, 128, 16).unwrap();
        assert_eq!(grid.xs, vec![0, 112]);
        let origins = vec![[0, 0], [112, 0]];
        let nodes = vec![[5.0, 60.0], [127.0, 60.5], [0.0, 60.5], [120.0, 61.0]];
        let edges = vec![[0, 1], [0, 1]];
        let tiles = TileGraphs { origins: &origins, nodes: &nodes, edges: &edges, node_offsets: &[0, 2, 4], edge_offsets: &[0, 1, 2] };
        let g = merge_tiles(&grid, tiles, MergeParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 2, "{g:?}");
        assert_eq!(g.edges, vec![[0, 1]]);
        assert!((g.nodes[0][0] - 5.0).abs() < 1e-4 && (g.nodes[1][0] - 232.0).abs() < 1e-4);
    }

    #[test]
    fn fuse_duplicates_and_simplify_straight() {
        let nodes = vec![[0.0, 0.0], [10.0, 0.1], [20.0, 0.0], [20.5, 0.5], [30.0, 10.0]];
        let edges = vec![[0, 1], [1, 2], [3, 4]];
        let cut = vec![false; 5];
        let tile_of = vec![0; 5];
        let (fnodes, fedges, _, _) = fuse(&nodes, &cut, &tile_of, &edges, 1.0, 0.0);
        assert_eq!(fnodes.len(), 4);
        assert_eq!(fedges.len(), 3);
        let (sn, se) = simplify(&fnodes, &fedges, 0.5);
        assert_eq!(sn.len(), 3);
        assert_eq!(se.len(), 2);
    }

    #[test]
    fn simplify_keeps_cycles_and_parallel_chains() {
        // Square cycle of 4 collinear-ish points, plus two parallel straight chains a-b.
        let nodes = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let edges = vec![[0, 1], [1, 2], [2, 3], [0, 3]];
        let (sn, se) = simplify(&nodes, &edges, 100.0);
        assert_eq!(sn.len(), 3);
        assert_eq!(se.len(), 3);
        let nodes = vec![[0.0, 0.0], [5.0, 0.1], [10.0, 0.0], [5.0, -0.1], [-5.0, 0.0], [15.0, 0.0]];
        let edges = vec![[0, 1], [1, 2], [2, 3], [0, 3], [0, 4], [2, 5]];
        let (sn, se) = simplify(&nodes, &edges, 1.0);
        assert_eq!(components(sn.len(), &se), 1);
        assert_eq!(se.len(), 5, "{sn:?} {se:?}");
    }

    #[test]
    fn copy_of_a_road_along_a_cut_is_removed() {
        // A road along the cut y = 119.5 between two tiles stacked vertically: the upper tile
        // keeps it above the cut, the lower one a copy 2 px below, between x = 20 and 80.
        let grid = TileGrid::new(128, 240, 128, 16).unwrap();
        assert_eq!(grid.ys, vec![0, 112]);
        let origins = vec![[0, 0], [0, 112]];
        // Upper tile (origin y 0): road at y = 118 from x = 0 to 127, and a side road down.
        // Lower tile (origin y 112): its copy at map y = 121.5 from x = 20 to 80, crossing
        // the cut at both ends (so its ends are cut nodes that find nothing to join).
        let nodes = vec![
            [0.0, 118.0], [127.0, 118.0],
            [20.0, 118.0 - 112.0], [21.0, 121.5 - 112.0], [79.0, 121.5 - 112.0], [80.0, 118.0 - 112.0],
        ];
        let edges = vec![[0, 1], [0, 1], [1, 2], [2, 3]];
        let tiles = TileGraphs { origins: &origins, nodes: &nodes, edges: &edges, node_offsets: &[0, 2, 6], edge_offsets: &[0, 1, 4] };
        let keep = merge_tiles(&grid, tiles, MergeParams { dedup_radius: 0.0, ..Default::default() }).unwrap();
        assert_eq!(components(keep.nodes.len(), &keep.edges), 2);
        let g = merge_tiles(&grid, tiles, MergeParams::default()).unwrap();
        assert_eq!(g.nodes.len(), 2, "{g:?}");
        assert_eq!(g.edges.len(), 1);
        // A genuine dead end from the cut, 10 px from a parallel road, stays.
        let nodes = vec![[0.0, 111.0], [127.0, 111.0], [20.0, 3.0], [25.0, 9.0], [80.0, 9.0]];
        let edges = vec![[0, 1], [0, 1], [1, 2]];
        let tiles = TileGraphs { origins: &origins, nodes: &nodes, edges: &edges, node_offsets: &[0, 2, 5], edge_offsets: &[0, 1, 3] };
        let g = merge_tiles(&grid, tiles, MergeParams::default()).unwrap();
        assert_eq!(g.edges.len(), 2, "{g:?}");
        assert!(g.nodes.iter().any(|p| (p[0] - 80.0).abs() < 1e-3 && (p[1] - 121.0).abs() < 1e-3));
    }

    #[test]
    fn gap_along_a_cut_is_bridged() {
        // A road along the cut y = 119.5: the upper tile keeps it until x = 20, the lower one
        // from x = 40; 20 px apart, beyond the join radius.
        let grid = TileGrid::new(128, 240, 128, 16).unwrap();
        let origins = vec![[0, 0], [0, 112]];
        let nodes = vec![[0.0, 118.0], [40.0, 121.0], [30.0, 6.0], [50.0, 9.0], [127.0, 9.0]];
        let edges = vec![[0, 1], [0, 1], [1, 2]];
        let tiles = TileGraphs { origins: &origins, nodes: &nodes, edges: &edges, node_offsets: &[0, 2, 5], edge_offsets: &[0, 1, 3] };
        let p = MergeParams { join_radius: 12.0, ..Default::default() };
        let g = merge_tiles(&grid, tiles, MergeParams { bridge_radius: 0.0, ..p }).unwrap();
        assert_eq!(components(g.nodes.len(), &g.edges), 2);
        let g = merge_tiles(&grid, tiles, p).unwrap();
        assert_eq!(components(g.nodes.len(), &g.edges), 1, "{g:?}");
        let g = merge_tiles(&grid, tiles, MergeParams { bridge_radius: 15.0, ..p }).unwrap();
        assert_eq!(components(g.nodes.len(), &g.edges), 2);
    }

    #[test]
    fn lone_corner_fragment_is_dropped() {
        // A tile whose edge only clips the corner of its core by 1.7 px: both ends are cut
        // nodes, fused into one isolated node, which is no road of its own.
        let grid = TileGrid::new(240, 240, 128, 16).unwrap();
        let origins = vec![[112, 112]];
        let nodes = vec![[20.0, 0.0], [0.0, 13.5]];
        let edges = vec![[0, 1]];
        let tiles = TileGraphs { origins: &origins, nodes: &nodes, edges: &edges, node_offsets: &[0, 2], edge_offsets: &[0, 1] };
        let g = merge_tiles(&grid, tiles, MergeParams { bridge_radius: 0.0, ..Default::default() }).unwrap();
        assert_eq!((g.nodes.len(), g.edges.len()), (1, 0));
        let g = merge_tiles(&grid, tiles, MergeParams::default()).unwrap();
        assert_eq!((g.nodes.len(), g.edges.len()), (0, 0), "{g:?}");
    }

    #[test]
    fn bad_tile_graphs_are_errors() {
        let grid = TileGrid::new(128, 128, 128, 16).unwrap();
        let nodes = vec![[1.0, 1.0]];
        let edges = vec![[0, 3]];
        let t = TileGraphs { origins: &[[0, 0]], nodes: &nodes, edges: &edges, node_offsets: &[0, 1], edge_offsets: &[0, 1] };
        assert!(merge_tiles(&grid, t, MergeParams::default()).is_err());
        let t = TileGraphs { origins: &[[3, 0]], nodes: &nodes, edges: &[], node_offsets: &[0, 1], edge_offsets: &[0, 0] };
        assert!(merge_tiles(&grid, t, MergeParams::default()).is_err());
        let t = TileGraphs { origins: &[[0, 0]], nodes: &nodes, edges: &[], node_offsets: &[0, 2], edge_offsets: &[0, 0] };
        assert!(merge_tiles(&grid, t, MergeParams::default()).is_err());
        let far = vec![[1e30f32, 1.0]];
        let t = TileGraphs { origins: &[[0, 0]], nodes: &far, edges: &[], node_offsets: &[0, 1], edge_offsets: &[0, 0] };
        assert!(merge_tiles(&grid, t, MergeParams::default()).is_err());
        let nan = vec![[f32::NAN, 1.0]];
        let t = TileGraphs { origins: &[[0, 0]], nodes: &nan, edges: &[], node_offsets: &[0, 1], edge_offsets: &[0, 0] };
        assert!(merge_tiles(&grid, t, MergeParams::default()).is_err());
        let bad = MergeParams { fuse_radius: f32::NAN, ..Default::default() };
        let t = TileGraphs { origins: &[[0, 0]], nodes: &nodes, edges: &[], node_offsets: &[0, 1], edge_offsets: &[0, 0] };
        assert!(merge_tiles(&grid, t, bad).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn cores_partition_the_map(w in 1u32..400, h in 1u32..400, tile in 1u32..130, ov in 0u32..64) {
            match TileGrid::new(w, h, tile, ov) {
                Err(_) => prop_assert!(w < tile || h < tile || ov >= tile),
                Ok(g) => {
                    for &x in &g.xs { prop_assert!(x + tile <= w); }
                    prop_assert_eq!(*g.xs.last().unwrap() + tile, w);
                    let cx = axis_cuts(&g.xs, tile);
                    for px in 0..w {
                        let owners = (0..g.xs.len()).filter(|&i| (px as f32) >= cx[i] && (px as f32) < cx[i + 1]).count();
                        prop_assert_eq!(owners, 1);
                        let i = (0..g.xs.len()).find(|&i| (px as f32) >= cx[i] && (px as f32) < cx[i + 1]).unwrap();
                        prop_assert!(px >= g.xs[i] && px < g.xs[i] + tile, "pixel {} owned by tile {} not covering it", px, i);
                    }
                }
            }
        }

        #[test]
        fn spatial_hash_finds_exactly_the_close_pairs(
            pts in proptest::collection::vec((-50.0f32..300.0, -50.0f32..300.0), 0..300),
            r in 0.5f32..20.0,
        ) {
            let pts: Vec<[f32; 2]> = pts.into_iter().map(|(x, y)| [x, y]).collect();
            let hash = SpatialHash::new(&pts, r);
            let mut found = std::collections::BTreeSet::new();
            let mut dup = false;
            hash.for_pairs(|i, j| {
                let (p, q) = (pts[i as usize], pts[j as usize]);
                if (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) <= r * r && !found.insert((i, j)) {
                    dup = true;
                }
            });
            prop_assert!(!dup, "a pair was visited twice");
            let mut brute = std::collections::BTreeSet::new();
            for i in 0..pts.len() {
                for j in 0..pts.len() {
                    let (p, q) = (pts[i], pts[j]);
                    if i != j && (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) <= r * r {
                        brute.insert((i as u32, j as u32));
                    }
                }
            }
            prop_assert_eq!(found, brute);
        }

        #[test]
        fn perfect_tiles_merge_back(seed in 0u64..10_000, ov in 0u32..24, tile in 40u32..90) {
            // Jittered lattice, random subset of 4-neighbour edges.
            let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let mut rnd = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 11) as f64 / (1u64 << 53) as f64 };
            let (cols, rows, sp) = (9usize, 7usize, 24.0f32);
            let mut nodes = Vec::new();
            for r in 0..rows { for c in 0..cols {
                nodes.push([8.0 + c as f32 * sp + (rnd() as f32 - 0.5) * 6.0, 8.0 + r as f32 * sp + (rnd() as f32 - 0.5) * 6.0]);
            }}
            let mut edges = Vec::new();
            for r in 0..rows { for c in 0..cols {
                let i = (r * cols + c) as u32;
                if c + 1 < cols && rnd() < 0.7 { edges.push([i, i + 1]); }
                if r + 1 < rows && rnd() < 0.7 { edges.push([i, i + cols as u32]); }
            }}
            let (w, h) = (cols as u32 * 24 + 8, rows as u32 * 24 + 8);
            let gt = Graph { nodes, edges, width: w, height: h };
            let grid = TileGrid::new(w, h, tile, ov.min(tile - 1)).unwrap();
            let (o, n, e, no, eo) = perfect_tiles(&gt, &grid);
            let tiles = TileGraphs { origins: &o, nodes: &n, edges: &e, node_offsets: &no, edge_offsets: &eo };
            let params = MergeParams { fuse_radius: 0.5, join_radius: 1.0, simplify_tol: 1e-3, dedup_radius: 0.0, bridge_radius: 0.0 };
            let g = merge_tiles(&grid, tiles, params).unwrap();
            g.validate().unwrap();
            let (l0, l1) = (total_length(&gt), total_length(&g));
            prop_assert!((l0 - l1).abs() < 1e-3 * l0 + 1.0, "length {} -> {}", l0, l1);
            // Components among nodes with edges, plus isolated ones.
            prop_assert_eq!(components(g.nodes.len(), &g.edges), components(gt.nodes.len(), &gt.edges));
            let deg_gt = |gr: &Graph| { let mut d = vec![0; gr.nodes.len()]; for e in &gr.edges { d[e[0] as usize] += 1; d[e[1] as usize] += 1; } d.iter().filter(|&&x| x != 2).count() };
            prop_assert_eq!(deg_gt(&g), deg_gt(&gt));
            // The default parameters (dedup, bridge, coarser radii) keep a perfect merge intact.
            let gd = merge_tiles(&grid, tiles, MergeParams::default()).unwrap();
            prop_assert_eq!(components(gd.nodes.len(), &gd.edges), components(gt.nodes.len(), &gt.edges));
            let ld = total_length(&gd);
            prop_assert!((l0 - ld).abs() < 0.02 * l0, "length {} -> {} (defaults)", l0, ld);
            // Same result whatever the thread count.
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            let g1 = pool.install(|| merge_tiles(&grid, tiles, params).unwrap());
            prop_assert_eq!(g1, g);
        }
    }
}
