//! Step 1: skeleton pixels -> nodes (8-connected clusters of non-path pixels) and the pixel
//! branches between them.

use super::work::{Branch, Node, Work};
use crate::{Error, Result};

/// Images up to this many (padded) pixels reuse per-thread scratch buffers.
const SCRATCH_MAX: usize = 1 << 20;

thread_local! {
    /// Per-thread (grid, mark) buffers, all zero between calls.
    static SCRATCH: std::cell::RefCell<(Vec<u8>, Vec<u32>)> = const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// The 8-connected clusters of node pixels (`is_node`; `nbr(i, k)` is pixel `i`'s neighbour
/// `k` of 8), found from `starts` in order: each pixel's `mark` set to its cluster's index + 1
/// (`mark` 0 = unmarked), a node's `sum` / `count` the sum and number of its pixels' `pt`.
#[inline(always)]
pub(super) fn cluster_nodes(
    starts: impl Iterator<Item = usize>,
    mark: &mut [u32],
    is_node: impl Fn(usize) -> bool,
    nbr: impl Fn(usize, usize) -> usize,
    pt: impl Fn(usize) -> [f32; 2],
) -> Vec<Node> {
    const NONE: u32 = 0;
    let mut nodes: Vec<Node> = Vec::new();
    let mut stack = Vec::new();
    for start in starts {
        if !is_node(start) || mark[start] != NONE {
            continue;
        }
        let id = nodes.len() as u32 + 1;
        let mut node = Node { sum: [0.0; 2], count: 0.0, exit: None, end: None, placed: None, alive: true };
        mark[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let p = pt(i);
            node.sum[0] += p[0] as f64;
            node.sum[1] += p[1] as f64;
            node.count += 1.0;
            for k in 0..8 {
                let j = nbr(i, k);
                if is_node(j) && mark[j] == NONE {
                    mark[j] = id;
                    stack.push(j);
                }
            }
        }
        nodes.push(node);
    }
    nodes
}

/// The pixel branches of a skeleton whose node clusters are marked ([`cluster_nodes`]):
/// every walk from a node pixel into a path pixel (`pixels` in order, neighbours in the order
/// of `nbr`) that ends at a node pixel, then every ring without node pixels (its first pixel
/// becomes a node, pushed onto `nodes`). `grid[i]`: 0 = background, else 1 + the number of
/// neighbours (3 = a path pixel); `step(p, k, j)`: the coordinates of neighbour `k` (pixel `j`)
/// of the pixel at `p`. Path pixels walked are marked [`VISITED`].
#[inline(always)]
fn trace_branches(
    pixels: impl Iterator<Item = usize> + Clone,
    grid: &[u8],
    mark: &mut [u32],
    nodes: &mut Vec<Node>,
    nbr: impl Fn(usize, usize) -> usize,
    pt: impl Fn(usize) -> [f32; 2],
    step: impl Fn([f32; 2], usize, usize) -> [f32; 2],
) -> Vec<Branch> {
    let is_node = |i: usize| grid[i] != 0 && grid[i] != 3;
    // walk from node pixel `q` into path pixel `r`; returns the polyline and the last pixel
    let walk = |q: usize, r: usize, mark: &mut [u32]| -> (Vec<[f32; 2]>, usize) {
        let mut p = pt(r);
        let mut pts = Vec::with_capacity(32);
        pts.push(pt(q));
        pts.push(p);
        mark[r] = VISITED;
        let (mut prev, mut cur) = (q, r);
        loop {
            let mut next: Option<(usize, usize)> = None;
            for k in 0..8 {
                let j = nbr(cur, k);
                if grid[j] != 0 && j != prev && (next.is_none() || is_node(j)) {
                    next = Some((j, k));
                }
            }
            let Some((nxt, k)) = next else { return (pts, cur) };
            p = step(p, k, nxt);
            pts.push(p);
            if is_node(nxt) || mark[nxt] == VISITED {
                return (pts, nxt);
            }
            mark[nxt] = VISITED;
            prev = cur;
            cur = nxt;
        }
    };
    let mut branches: Vec<Branch> = Vec::new();
    for q in pixels.clone() {
        if !is_node(q) {
            continue;
        }
        for k in 0..8 {
            let r = nbr(q, k);
            if grid[r] == 0 || is_node(r) || mark[r] == VISITED {
                continue;
            }
            let (pts, end) = walk(q, r, mark);
            if is_node(end) {
                branches.push(Branch::new(mark[q] as usize - 1, mark[end] as usize - 1, pts));
            }
        }
    }
    // rings without node pixels
    for s0 in pixels {
        if is_node(s0) || mark[s0] == VISITED {
            continue;
        }
        let id = nodes.len();
        let p = pt(s0);
        nodes.push(Node { sum: [p[0] as f64, p[1] as f64], count: 1.0, exit: None, end: None, placed: None, alive: true });
        mark[s0] = VISITED;
        let first = (0..8).map(|k| nbr(s0, k)).find(|&j| grid[j] != 0);
        if let Some(r) = first {
            if mark[r] != VISITED {
                let (mut pts, _) = walk(s0, r, mark);
                *pts.last_mut().unwrap() = p;
                branches.push(Branch::new(id, id, pts));
            }
        }
    }
    branches
}

/// `mark` of a walked path pixel (node pixels hold their cluster's index + 1, 0 = unmarked).
const VISITED: u32 = u32::MAX;

/// Appends `base + i` for every nonzero byte `row[i]`, ascending (skeletons are sparse: 8
/// background bytes are skipped at a time).
pub(super) fn push_nonzero(row: &[u8], base: u64, out: &mut Vec<u64>) {
    let mut chunks = row.chunks_exact(8);
    let mut at = base;
    for chunk in &mut chunks {
        if u64::from_ne_bytes(chunk.try_into().unwrap()) != 0 {
            out.extend(chunk.iter().enumerate().filter(|(_, &v)| v != 0).map(|(j, _)| at + j as u64));
        }
        at += 8;
    }
    out.extend(chunks.remainder().iter().enumerate().filter(|(_, &v)| v != 0).map(|(j, _)| at + j as u64));
}

impl Work {
    pub(super) fn trace(skel: &[u8], width: usize, height: usize, w: f32) -> Work {
        let n = (width + 2) * (height + 2);
        if n > SCRATCH_MAX {
            // a large image (a map strip): the same trace on its skeleton pixels only, instead
            // of two zeroed buffers of 5 bytes per pixel (the page faults cost more than the walk)
            let mut idx = Vec::new();
            push_nonzero(skel, 0, &mut idx);
            if let Ok(mut work) = trace_sparse(&idx, width, height) {
                work.w = w;
                return work;
            }
            let (mut grid, mut mark) = (vec![0u8; n], vec![0u32; n]);
            return Self::trace_in(skel, width, height, w, &mut grid, &mut mark);
        }
        SCRATCH.with(|c| {
            let mut c = c.borrow_mut();
            let (grid, mark) = &mut *c;
            if grid.len() < n {
                grid.resize(n, 0);
                mark.resize(n, 0);
            }
            Self::trace_in(skel, width, height, w, &mut grid[..n], &mut mark[..n])
        })
    }

    /// Trace with zeroed work buffers `grid` and `mark` of `(width + 2) * (height + 2)`
    /// entries; they are left zeroed again.
    fn trace_in(skel: &[u8], width: usize, height: usize, w: f32, gridm: &mut [u8], mark: &mut [u32]) -> Work {
        let grid = &mut *gridm;
        // A padded copy (1 px of background around) so the 8 neighbours of any skeleton
        // pixel are constant offsets; grid value = 0 off the skeleton, else 1 + #neighbours.
        let w2 = width + 2;
        let mut pix: Vec<usize> = Vec::new();
        for y in 0..height {
            let row = &skel[y * width..(y + 1) * width];
            let base = (y + 1) * w2 + 1;
            // skeletons are sparse: skip 8 background bytes at a time
            let mut x = 0;
            for chunk in row.chunks_exact(8) {
                if u64::from_ne_bytes(chunk.try_into().unwrap()) != 0 {
                    for (j, &v) in chunk.iter().enumerate() {
                        if v != 0 {
                            grid[base + x + j] = 1;
                            pix.push(base + x + j);
                        }
                    }
                }
                x += 8;
            }
            for (j, &v) in row[x..].iter().enumerate() {
                if v != 0 {
                    grid[base + x + j] = 1;
                    pix.push(base + x + j);
                }
            }
        }
        let off: [isize; 8] =
            [-(w2 as isize) - 1, -(w2 as isize), -(w2 as isize) + 1, -1, 1, w2 as isize - 1, w2 as isize, w2 as isize + 1];
        let nbr = |i: usize, k: usize| (i as isize + off[k]) as usize;
        for &i in &pix {
            let c = (0..8).filter(|&k| grid[nbr(i, k)] != 0).count();
            grid[i] = 1 + c as u8;
        }
        let grid: &[u8] = &*grid;
        let is_node = |i: usize| grid[i] != 0 && grid[i] != 3;
        let pt = |i: usize| [((i % w2) - 1) as f32, ((i / w2) - 1) as f32];
        // mark: cluster id for node pixels, VISITED for traced path pixels
        let mut nodes = cluster_nodes(pix.iter().copied(), mark, is_node, nbr, pt);
        // neighbour k's offset in (x, y), in the order of `off`: coordinates step with it
        // (no division per pixel)
        const DXY: [[f32; 2]; 8] =
            [[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0], [-1.0, 0.0], [1.0, 0.0], [-1.0, 1.0], [0.0, 1.0], [1.0, 1.0]];
        let step = |p: [f32; 2], k: usize, _: usize| [p[0] + DXY[k][0], p[1] + DXY[k][1]];
        let branches = trace_branches(pix.iter().copied(), grid, mark, &mut nodes, nbr, pt, step);
        let tips = pix.iter().filter(|&&i| grid[i] == 2).count();
        // leave the buffers zeroed (only skeleton pixels were written)
        for &i in &pix {
            mark[i] = 0;
            gridm[i] = 0;
        }
        Work::new(nodes, branches, w, (width, height), pix.len(), tips)
    }
}

/// [`Work::trace`] on a sparse skeleton: its pixels as map indices `y * width + x`,
/// ascending. The same walk as the dense trace (pixels in row-major order, neighbours in the
/// same order), on a neighbour table instead of a padded grid; position `n` (one past the
/// last pixel) is the background.
pub(super) fn trace_sparse(idx: &[u64], width: usize, height: usize) -> Result<Work> {
    let n = idx.len();
    if n >= u32::MAX as usize {
        return Err(Error::arg("pieces", format!("{n} skeleton pixels: too many")));
    }
    let bg = n as u32;
    let xs: Vec<u32> = idx.iter().map(|&i| (i % width as u64) as u32).collect();
    let ys: Vec<u32> = idx.iter().map(|&i| (i / width as u64) as u32).collect();
    // row_start[y] .. row_start[y + 1]: the pixels of row y
    let mut row_start = vec![0u32; height + 1];
    for &y in &ys {
        row_start[y as usize + 1] += 1;
    }
    for y in 0..height {
        row_start[y + 1] += row_start[y];
    }
    // neighbours in the dense trace's order: NW N NE W E SW S SE
    let mut nb: Vec<[u32; 8]> = Vec::new();
    nb.try_reserve_exact(n)
        .map_err(|_| Error::arg("pieces", format!("cannot allocate the neighbour table of {n} skeleton pixels")))?;
    nb.resize(n, [bg; 8]);
    for y in 0..height {
        let (s, e) = (row_start[y] as usize, row_start[y + 1] as usize);
        if s == e {
            continue;
        }
        for (dy, ks) in [(-1isize, [0usize, 1, 2]), (1, [5, 6, 7])] {
            let yy = y as isize + dy;
            if yy < 0 || yy >= height as isize {
                continue;
            }
            let (mut j, je) = (row_start[yy as usize] as usize, row_start[yy as usize + 1] as usize);
            for i in s..e {
                let x = xs[i] as i64;
                while j < je && (xs[j] as i64) < x - 1 {
                    j += 1;
                }
                let mut t = j;
                while t < je && (xs[t] as i64) <= x + 1 {
                    nb[i][ks[(xs[t] as i64 - x + 1) as usize]] = t as u32;
                    t += 1;
                }
            }
        }
        for i in s..e {
            if i > s && xs[i - 1] + 1 == xs[i] {
                nb[i][3] = (i - 1) as u32;
            }
            if i + 1 < e && xs[i + 1] == xs[i] + 1 {
                nb[i][4] = (i + 1) as u32;
            }
        }
    }
    // grid value: 0 = background, else 1 + number of neighbours
    let mut grid = vec![0u8; n + 1];
    for i in 0..n {
        grid[i] = 1 + nb[i].iter().filter(|&&j| j != bg).count() as u8;
    }
    let mut mark = vec![0u32; n + 1];
    let grid: &[u8] = &grid;
    let nbr = |i: usize, k: usize| nb[i][k] as usize;
    let is_node = |i: usize| grid[i] != 0 && grid[i] != 3;
    let pt = |i: usize| [xs[i] as f32, ys[i] as f32];
    let mut nodes = cluster_nodes(0..n, &mut mark, is_node, nbr, pt);
    let branches = trace_branches(0..n, grid, &mut mark, &mut nodes, nbr, pt, |_, _, j| pt(j));
    let tips = (0..n).filter(|&i| grid[i] == 2).count();
    Ok(Work::new(nodes, branches, 1.0, (width, height), n, tips))
}

#[cfg(test)]
mod tests {
    use super::super::work::Work;
    use super::super::{graph_from_skeleton, ClassicParams};

    type Summary = (Vec<([f32; 2], f64)>, Vec<(usize, usize, Vec<[f32; 2]>)>);

    /// Nodes (position, count) and branches (ends, polyline) of a trace, for comparison.
    fn summary(w: &Work) -> Summary {
        (w.nodes.iter().map(|n| (n.pos(), n.count)).collect(), w.branches.iter().map(|b| (b.a, b.b, b.pts.clone())).collect())
    }

    #[test]
    fn large_images_trace_sparse_like_the_dense_walk() {
        // > SCRATCH_MAX pixels: lines, crossings, a dead end, a ring without node pixels
        let (w, h) = (1100usize, 1000usize);
        let mut s = vec![0u8; w * h];
        (0..w).for_each(|x| s[500 * w + x] = 1);
        (100..900).for_each(|y| s[y * w + 300] = 1);
        (0..600).for_each(|t| s[(200 + t) * w + 400 + t] = 1);
        (0..300).for_each(|t| s[(700 - t) * w + 800 + t / 2] = 1);
        for t in 0..40 {
            for (x, y) in [(900 + t, 140 - t), (940 + t, 100 + t), (980 - t, 140 + t), (940 - t, 180 - t)] {
                s[y * w + x] = 1;
            }
        }
        let n = (w + 2) * (h + 2);
        assert!(n > super::SCRATCH_MAX);
        let (mut grid, mut mark) = (vec![0u8; n], vec![0u32; n]);
        let dense = Work::trace_in(&s, w, h, 3.0, &mut grid, &mut mark);
        let sparse = Work::trace(&s, w, h, 3.0);
        assert_eq!(summary(&sparse), summary(&dense));
        assert_eq!((sparse.skel_len, sparse.tips, sparse.w), (dense.skel_len, dense.tips, dense.w));
        assert!(dense.nodes.len() >= 6 && dense.branches.iter().any(|b| b.a == b.b));
    }

    #[test]
    fn scratch_buffers_are_left_clean() {
        let (w, h) = (40, 30);
        let mut a = vec![0u8; w * h];
        (0..30).for_each(|y| a[y * w + 20] = 1);
        (0..40).for_each(|x| a[15 * w + x] = 1);
        let mut b = vec![0u8; w * h];
        (3..31).for_each(|x| b[5 * w + x] = 1);
        let p = ClassicParams::default();
        let ga = graph_from_skeleton(&a, None, w, h, 3.0, &p).unwrap();
        let gb = graph_from_skeleton(&b, None, w, h, 3.0, &p).unwrap();
        assert_eq!(graph_from_skeleton(&a, None, w, h, 3.0, &p).unwrap(), ga);
        // a larger, then a smaller image on the same thread
        let big = vec![0u8; 90 * 70];
        graph_from_skeleton(&big, None, 90, 70, 3.0, &p).unwrap();
        assert_eq!(graph_from_skeleton(&b, None, w, h, 3.0, &p).unwrap(), gb);
    }
}
