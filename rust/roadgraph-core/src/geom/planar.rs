//! Planarisation of a straight-line graph: every proper crossing of two edges becomes a node.
//!
//! A road graph from OpenStreetMap is not planar: a bridge or a tunnel is two ways that cross
//! without a shared node. A road *mask* cannot show that (it draws a crossing), so the graph a
//! mask shows is the planarised one. Candidate pairs come from a uniform grid: each
//! edge is registered in the cells around points along it (so a long diagonal edge costs its
//! length, not its bounding box), keys sorted (no hashing order), so the result is deterministic.

use super::cell_key;

/// Grid cell side, pixels: a few typical map edges long.
const CELL: f64 = 32.0;
/// Largest absolute node coordinate [`planarize`] takes, pixels (2^24: far beyond any map;
/// it bounds the grid cells an edge is registered in).
pub const MAX_COORD: f32 = 16_777_216.0;
/// Crossing parameters closer than this to an edge's ends are touches, not crossings.
const END_EPS: f64 = 1e-6;

/// `(t, u)` with `a + t (b - a) = c + u (d - c)` for a proper crossing (both strictly inside
/// their segments, segments not parallel), else `None`. In f64.
fn crossing(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> Option<(f64, f64)> {
    let r = [b[0] - a[0], b[1] - a[1]];
    let s = [d[0] - c[0], d[1] - c[1]];
    let den = r[0] * s[1] - r[1] * s[0];
    let scale = (r[0].hypot(r[1]) * s[0].hypot(s[1])).max(f64::MIN_POSITIVE);
    if den.abs() <= 1e-12 * scale {
        return None; // parallel or collinear (an overlap is not a crossing point)
    }
    let q = [c[0] - a[0], c[1] - a[1]];
    let t = (q[0] * s[1] - q[1] * s[0]) / den;
    let u = (q[0] * r[1] - q[1] * r[0]) / den;
    let inside = |v: f64| v > END_EPS && v < 1.0 - END_EPS;
    (inside(t) && inside(u)).then_some((t, u))
}

/// The graph with every proper crossing of two edges that share no node split there: one new
/// node per crossing pair, appended after the original nodes (in the order of the sorted
/// pairs `(i, j)`, `i < j` edge indices), and each crossed edge replaced by its pieces.
/// Edges that touch at an end, or overlap collinearly, are left as they are. Three edges
/// through one point give three new nodes there (one per pair). Returns `(nodes, edges)`;
/// edges are `[min, max]`, sorted. Node coordinates must be finite and within
/// [`MAX_COORD`] (checked by [`crate::graph::planarize_batch`]).
pub fn planarize(nodes: &[[f32; 2]], edges: &[[u32; 2]]) -> (Vec<[f32; 2]>, Vec<[u32; 2]>) {
    let p = |i: u32| {
        let q = nodes[i as usize];
        [q[0] as f64, q[1] as f64]
    };
    // (cell, edge) for the 3 x 3 cells around points at most a cell apart along each edge:
    // every point of the edge lies within a cell of one of them, so every cell the edge
    // passes is among those (two crossing edges share the crossing point's cell)
    let mut cells: Vec<(u64, u32)> = Vec::new();
    for (k, e) in edges.iter().enumerate() {
        let (a, b) = (p(e[0]), p(e[1]));
        let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()) / CELL).ceil().max(1.0) as usize;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let (cx, cy) =
                (((a[0] + t * (b[0] - a[0])) / CELL).floor() as i64, ((a[1] + t * (b[1] - a[1])) / CELL).floor() as i64);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    cells.push((cell_key(cx + dx, cy + dy), k as u32));
                }
            }
        }
    }
    cells.sort_unstable();
    cells.dedup();
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let mut s = 0;
    while s < cells.len() {
        let mut t = s + 1;
        while t < cells.len() && cells[t].0 == cells[s].0 {
            t += 1;
        }
        for i in s..t {
            for j in i + 1..t {
                pairs.push((cells[i].1.min(cells[j].1), cells[i].1.max(cells[j].1)));
            }
        }
        s = t;
    }
    pairs.sort_unstable();
    pairs.dedup();
    let mut out_nodes = nodes.to_vec();
    let mut cuts: Vec<(u32, f64, u32)> = Vec::new(); // (edge, parameter, node)
    for (i, j) in pairs {
        let (ei, ej) = (edges[i as usize], edges[j as usize]);
        if ei[0] == ej[0] || ei[0] == ej[1] || ei[1] == ej[0] || ei[1] == ej[1] {
            continue;
        }
        let (a, b) = (p(ei[0]), p(ei[1]));
        if let Some((t, u)) = crossing(a, b, p(ej[0]), p(ej[1])) {
            let id = out_nodes.len() as u32;
            out_nodes.push([(a[0] + t * (b[0] - a[0])) as f32, (a[1] + t * (b[1] - a[1])) as f32]);
            cuts.push((i, t, id));
            cuts.push((j, u, id));
        }
    }
    cuts.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut out_edges: Vec<[u32; 2]> = Vec::with_capacity(edges.len() + cuts.len());
    let mut c = 0;
    for (k, e) in edges.iter().enumerate() {
        let mut prev = e[0];
        while c < cuts.len() && cuts[c].0 as usize == k {
            out_edges.push([prev, cuts[c].2]);
            prev = cuts[c].2;
            c += 1;
        }
        out_edges.push([prev, e[1]]);
    }
    for e in out_edges.iter_mut() {
        if e[0] > e[1] {
            e.swap(0, 1);
        }
    }
    out_edges.retain(|e| e[0] != e[1]);
    out_edges.sort_unstable();
    out_edges.dedup();
    (out_nodes, out_edges)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_diagonal_edge_is_found_at_its_crossings() {
        // 10^5 px across: registered along its length, not over its bounding box
        let nodes = [[0.0, 0.0], [100_000.0, 100_000.0], [60_000.0, 59_990.0], [59_990.0, 60_000.0]];
        let (n, e) = planarize(&nodes, &[[0, 1], [2, 3]]);
        assert_eq!(n.len(), 5);
        assert!((n[4][0] - 59_995.0).abs() < 0.01 && (n[4][1] - 59_995.0).abs() < 0.01);
        assert_eq!(e, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
    }

    #[test]
    fn a_cross_becomes_a_four_way_node() {
        // 0-1 horizontal, 2-3 vertical, crossing at (10, 5)
        let nodes = [[0.0, 5.0], [20.0, 5.0], [10.0, 0.0], [10.0, 30.0]];
        let (n, e) = planarize(&nodes, &[[0, 1], [2, 3]]);
        assert_eq!(n.len(), 5);
        assert_eq!(n[4], [10.0, 5.0]);
        assert_eq!(e, vec![[0, 4], [1, 4], [2, 4], [3, 4]]);
    }

    #[test]
    fn touches_shared_nodes_and_parallels_stay() {
        // a T touching at an end, two edges sharing a node, a collinear overlap
        let nodes = [[0.0, 0.0], [20.0, 0.0], [10.0, 0.0], [10.0, 10.0], [5.0, 0.0], [30.0, 0.0]];
        let edges = [[0, 1], [2, 3], [1, 3], [4, 5]];
        let (n, e) = planarize(&nodes, &edges);
        assert_eq!(n.len(), nodes.len());
        let mut want = edges.to_vec();
        want.sort_unstable();
        assert_eq!(e, want);
    }

    #[test]
    fn one_edge_crossed_twice_is_cut_in_order_far_across_cells() {
        // a long edge (several grid cells) crossed by two short ones
        let nodes = [[0.0, 0.0], [200.0, 0.0], [150.0, -5.0], [150.0, 5.0], [50.0, -5.0], [50.0, 5.0]];
        let (n, e) = planarize(&nodes, &[[0, 1], [2, 3], [4, 5]]);
        assert_eq!(n.len(), 8);
        // pair (0, 1) -> node 6 at x = 150, pair (0, 2) -> node 7 at x = 50
        assert_eq!(n[6], [150.0, 0.0]);
        assert_eq!(n[7], [50.0, 0.0]);
        assert_eq!(e, vec![[0, 7], [1, 6], [2, 6], [3, 6], [4, 7], [5, 7], [6, 7]]);
    }
}
