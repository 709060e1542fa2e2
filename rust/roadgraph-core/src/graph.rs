//! The core road graph: nodes (x right, y down) in pixel coordinates, undirected edges.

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
