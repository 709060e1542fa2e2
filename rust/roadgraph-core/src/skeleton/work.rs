//! The multigraph of nodes (junction clusters, ends) and branches (pixel polylines) that
//! the classic parser builds from a skeleton and cleans up in place.

use super::polyline::poly_len;

#[derive(Debug, Clone)]
pub(super) struct Node {
    /// Sum of the member pixel coordinates and their count (the position is the mean).
    pub(super) sum: [f64; 2],
    pub(super) count: f64,
    /// Snapped position of a border exit.
    pub(super) exit: Option<[f32; 2]>,
    /// Retracted position of a dead end.
    pub(super) end: Option<[f32; 2]>,
    /// Position of a junction placed where its roads' centre lines meet
    /// ([`Work::place_junctions`]).
    pub(super) placed: Option<[f32; 2]>,
    pub(super) alive: bool,
}

impl Node {
    pub(super) fn pos(&self) -> [f32; 2] {
        match (self.exit, self.end, self.placed) {
            (Some(p), _, _) | (None, Some(p), _) | (None, None, Some(p)) => p,
            _ => [(self.sum[0] / self.count) as f32, (self.sum[1] / self.count) as f32],
        }
    }
}

#[derive(Debug, Clone)]
pub(super) struct Branch {
    pub(super) a: usize,
    pub(super) b: usize,
    /// Pixel polyline from node `a` to node `b` (end points are pixels of the two nodes).
    pub(super) pts: Vec<[f32; 2]>,
    /// Polyline length (cached).
    pub(super) len: f32,
    pub(super) alive: bool,
}

impl Branch {
    pub(super) fn new(a: usize, b: usize, pts: Vec<[f32; 2]>) -> Branch {
        let len = poly_len(&pts);
        Branch { a, b, pts, len, alive: true }
    }
}

/// The multigraph of nodes and branches built from a skeleton, cleaned up in place.
#[derive(Clone)]
pub(super) struct Work {
    pub(super) nodes: Vec<Node>,
    pub(super) branches: Vec<Branch>,
    /// Branch ids at each node (a loop appears twice).
    pub(super) at: Vec<Vec<usize>>,
    /// Ids of the (dead) branches merged into each node by the clean-up: where its junction's
    /// roads met before the merge ([`Work::place_junctions`] counts them as the junction's road).
    pub(super) merged: Vec<Vec<usize>>,
    pub(super) w: f32,
    pub(super) width: usize,
    pub(super) height: usize,
    /// Skeleton pixels, and those with exactly one neighbour (tips).
    pub(super) skel_len: usize,
    pub(super) tips: usize,
}

impl Work {
    /// A traced skeleton: its nodes and branches, with the branch ids at each node (`at`)
    /// derived from the branches.
    pub(super) fn new(
        nodes: Vec<Node>,
        branches: Vec<Branch>,
        w: f32,
        size: (usize, usize),
        skel_len: usize,
        tips: usize,
    ) -> Work {
        let mut at = vec![Vec::new(); nodes.len()];
        for (k, b) in branches.iter().enumerate() {
            at[b.a].push(k);
            at[b.b].push(k);
        }
        let merged = vec![Vec::new(); nodes.len()];
        Work { nodes, branches, at, merged, w, width: size.0, height: size.1, skel_len, tips }
    }

    pub(super) fn degree(&self, n: usize) -> usize {
        self.at[n].len()
    }

    /// Skeleton pixels and tips of what the branches still alive cover: [`Work::skel_len`] and
    /// [`Work::tips`] without the removed branches (a branch's end pixels are its nodes').
    pub(super) fn kept_len_and_tips(&self) -> (usize, usize) {
        let inner: usize = self.branches.iter().filter(|b| b.alive).map(|b| b.pts.len().saturating_sub(2)).sum();
        let (mut nodes, mut tips) = (0usize, 0usize);
        for (n, node) in self.nodes.iter().enumerate() {
            if node.alive && !self.at[n].is_empty() {
                nodes += 1;
                tips += (self.at[n].len() == 1) as usize;
            }
        }
        (inner + nodes, tips)
    }

    pub(super) fn kill_branch(&mut self, k: usize) {
        self.branches[k].alive = false;
        let (a, b) = (self.branches[k].a, self.branches[k].b);
        if let Some(p) = self.at[a].iter().position(|&x| x == k) {
            self.at[a].swap_remove(p);
        }
        if let Some(p) = self.at[b].iter().position(|&x| x == k) {
            self.at[b].swap_remove(p);
        }
    }
}
