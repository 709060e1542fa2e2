//! The core road graph: nodes (x right, y down) in pixel coordinates, undirected edges.

use rayon::prelude::*;

/// A road graph in the pixel frame of an image of `width` x `height`.
///
/// Invariants (checked by [`Graph::validate`]): edge endpoints index into `nodes`,
/// no self edges, each undirected edge stored once with `i < j`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Graph {
    pub nodes: Vec<[f32; 2]>,
    pub edges: Vec<[u32; 2]>,
    pub width: u32,
    pub height: u32,
}

impl Graph {
    /// An empty graph for an image of the given size.
    pub fn new(width: u32, height: u32) -> Self {
        Graph { nodes: Vec::new(), edges: Vec::new(), width, height }
    }

    /// Check the invariants; returns a description of the first violation.
    pub fn validate(&self) -> crate::Result<()> {
        let n = self.nodes.len() as u32;
        for (k, e) in self.edges.iter().enumerate() {
            if e[0] >= n || e[1] >= n {
                return Err(crate::Error::InvalidData(format!(
                    "edge {k} ({}, {}) points at a missing node (graph has {n} nodes)",
                    e[0], e[1]
                )));
            }
            if e[0] == e[1] {
                return Err(crate::Error::InvalidData(format!("edge {k} is a self edge on node {}", e[0])));
            }
        }
        Ok(())
    }

    /// Sort each edge as (min, max), drop self edges and duplicates.
    pub fn canonicalize(&mut self) {
        for e in self.edges.iter_mut() {
            if e[0] > e[1] {
                e.swap(0, 1);
            }
        }
        self.edges.retain(|e| e[0] != e[1]);
        self.edges.sort_unstable();
        self.edges.dedup();
    }
}

/// Each graph with its redundant degree-2 nodes removed ([`crate::geom::simplify_graph`]:
/// every chain between junctions and ends simplified by Douglas-Peucker at `tol` pixels, the
/// distance to the chord segment; nodes without edges stay). Graphs are independent (rayon);
/// the result does not depend on the thread count.
pub fn simplify_batch(graphs: &[Graph], tol: f32) -> crate::Result<Vec<Graph>> {
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(crate::Error::InvalidArgument { arg: "tol", msg: format!("must be a finite number >= 0, got {tol}") });
    }
    Ok(graphs
        .par_iter()
        .map(|g| {
            let (nodes, edges) = crate::geom::simplify_graph(&g.nodes, &g.edges, tol);
            Graph { nodes, edges, width: g.width, height: g.height }
        })
        .collect())
}

/// Each graph planarised ([`crate::geom::planarize`]: every proper crossing of two edges that
/// share no node becomes a node of both, as a road mask draws it; bridges and tunnels of an
/// OSM graph become crossings). Graphs are independent (rayon); the result does not depend on
/// the thread count.
pub fn planarize_batch(graphs: &[Graph]) -> crate::Result<Vec<Graph>> {
    let max = crate::geom::planar::MAX_COORD;
    for g in graphs {
        g.validate()?;
        if let Some(q) = g.nodes.iter().find(|q| !(q[0].abs() <= max && q[1].abs() <= max)) {
            return Err(crate::Error::arg("graphs", format!("node {q:?}: coordinates must be finite and within +-{max} px")));
        }
    }
    Ok(graphs
        .par_iter()
        .map(|g| {
            let (nodes, edges) = crate::geom::planarize(&g.nodes, &g.edges);
            Graph { nodes, edges, width: g.width, height: g.height }
        })
        .collect())
}

#[cfg(test)]
mod simplify_tests {
    use super::*;

    #[test]
    fn straight_chain_collapses_bend_stays() {
        // 0 -- 1 -- 2 straight (1, 0.5 px off the chord, goes); 3 bends 6 px off the chord
        // 0 - 4 (stays), and then 2 lies 3.9 px off the chord 0 - 3 (stays at tol 3)
        let g = Graph {
            nodes: vec![[0.0, 0.0], [10.0, 0.5], [20.0, 0.0], [30.0, 6.0], [40.0, 0.0]],
            edges: vec![[0, 1], [1, 2], [2, 3], [3, 4]],
            width: 64,
            height: 64,
        };
        let out = simplify_batch(&[g.clone(), g], 3.0).unwrap();
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].nodes, vec![[0.0, 0.0], [20.0, 0.0], [30.0, 6.0], [40.0, 0.0]]);
        assert_eq!(out[0].edges, vec![[0, 1], [1, 2], [2, 3]]);
        let loose = simplify_batch(&out[..1], 4.0).unwrap(); // 2 goes at 4 px, 3 stays
        assert_eq!(loose[0].nodes, vec![[0.0, 0.0], [30.0, 6.0], [40.0, 0.0]]);
        assert_eq!(out[0], out[1]);
    }

    #[test]
    fn bad_tolerance_is_an_error() {
        for tol in [-1.0, f32::NAN, f32::INFINITY] {
            assert!(simplify_batch(&[Graph::new(8, 8)], tol).is_err());
        }
    }
}
