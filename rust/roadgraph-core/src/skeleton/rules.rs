//! Step 3: the clean-up rules (spurs, junction merges, small loops, dissolved degree-2
//! nodes, small components), applied shortest branch first until nothing changes.

use super::params::ClassicParams;
use super::work::{Branch, Work};

/// What the clean-up does with one branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    /// Prune a spur (junction to a free end that is not a border exit).
    PruneSpur,
    /// Merge the two junctions the branch joins.
    MergeJunctions,
    /// Remove a small loop (a branch from a node to itself).
    RemoveLoop,
}

impl Work {
    /// A copy of branch `k`'s points (one end at node `n`), ending at `n` if `end_at_n`, else
    /// starting there; and the node at its other end.
    fn oriented(&self, k: usize, n: usize, end_at_n: bool) -> (Vec<[f32; 2]>, usize) {
        let b = &self.branches[k];
        let mut pts = b.pts.clone();
        if (b.b == n) != end_at_n {
            pts.reverse();
        }
        (pts, if b.a == n { b.b } else { b.a })
    }

    /// Remove the hairs of a ragged road border: branches from a junction to a free end (not
    /// within 2 px of the image border) no longer than `factor` times the junction's distance
    /// to the background (`dist`, chamfer units of [`super::width::chamfer`]) plus 2 px. Such
    /// a branch only reaches from a road's centre line to its own border. Returns how many.
    pub(super) fn prune_hairs(&mut self, dist: &[u32], factor: f32) -> usize {
        let (w, h) = (self.width, self.height);
        let (wmax, hmax) = ((w - 1) as f32, (h - 1) as f32);
        let mut hairs = Vec::new();
        for (k, b) in self.branches.iter().enumerate() {
            if !b.alive || b.a == b.b {
                continue;
            }
            let (da, db) = (self.degree(b.a), self.degree(b.b));
            let (end, base) = match (da, db) {
                (1, d) if d >= 3 => (b.a, b.b),
                (d, 1) if d >= 3 => (b.b, b.a),
                _ => continue,
            };
            let e = self.nodes[end].pos();
            if e[0] < 2.0 || e[1] < 2.0 || e[0] > wmax - 2.0 || e[1] > hmax - 2.0 {
                continue;
            }
            let q = self.nodes[base].pos();
            let (x, y) = ((q[0].round().max(0.0) as usize).min(w - 1), (q[1].round().max(0.0) as usize).min(h - 1));
            let reach = dist[y * w + x] as f32 / 3.0;
            if b.len <= factor * reach + 2.0 {
                hairs.push((k, end));
            }
        }
        let mut bases = Vec::new();
        for &(k, end) in &hairs {
            let b = &self.branches[k];
            bases.push(if b.a == end { b.b } else { b.a });
            self.kill_branch(k);
            self.nodes[end].alive = false;
        }
        for n in bases {
            self.dissolve(n);
        }
        hairs.len()
    }

    /// Dissolve a node with exactly two branch ends (not a loop on itself) into one branch.
    fn dissolve(&mut self, n: usize) -> bool {
        if !self.nodes[n].alive || self.nodes[n].exit.is_some() || self.at[n].len() != 2 {
            return false;
        }
        let (k1, k2) = (self.at[n][0], self.at[n][1]);
        if k1 == k2 {
            return false; // a loop hanging on this node alone
        }
        let (mut p1, o1) = self.oriented(k1, n, true); // p1 ends at n
        let (p2, o2) = self.oriented(k2, n, false); // p2 starts at n
        let pos = self.nodes[n].pos();
        p1.pop();
        p1.push(pos);
        p1.extend_from_slice(&p2[1..]);
        self.kill_branch(k1);
        self.kill_branch(k2);
        self.nodes[n].alive = false;
        let k = self.branches.len();
        self.branches.push(Branch::new(o1, o2, p1));
        self.at[o1].push(k);
        self.at[o2].push(k);
        true
    }

    /// Merge node `m` into node `n` through branch `k` (removed).
    fn merge(&mut self, k: usize, n: usize, m: usize) {
        self.kill_branch(k);
        let moved: Vec<usize> = std::mem::take(&mut self.at[m]);
        for &j in &moved {
            let b = &mut self.branches[j];
            if b.a == m {
                b.a = n;
            }
            if b.b == m {
                b.b = n;
            }
        }
        self.at[n].extend(moved);
        let inner = std::mem::take(&mut self.merged[m]);
        self.merged[n].push(k);
        self.merged[n].extend(inner);
        let (s, c) = (self.nodes[m].sum, self.nodes[m].count);
        let node = &mut self.nodes[n];
        node.sum[0] += s[0];
        node.sum[1] += s[1];
        node.count += c;
        self.nodes[m].alive = false;
    }

    /// What the clean-up does with branch `k` now; `None` = keep it.
    fn action(&self, k: usize, p: &ClassicParams) -> Option<Action> {
        let br = &self.branches[k];
        if !br.alive {
            return None;
        }
        let (a, b, l, w) = (br.a, br.b, br.len, self.w);
        if a == b {
            return (l < p.loop_factor * w).then_some(Action::RemoveLoop);
        }
        let (da, db) = (self.degree(a), self.degree(b));
        let free = |n: usize, d: usize| d == 1 && self.nodes[n].exit.is_none();
        if (free(a, da) && db >= 3) || (free(b, db) && da >= 3) {
            (l < p.spur_factor * w).then_some(Action::PruneSpur)
        } else if da >= 3 && db >= 3 {
            // one junction where the two's roads meet at one point, two where they meet at
            // two (both within the placement's reach); else the branch's length decides
            let reach = p.junction_reach * w;
            let one = if l < reach { self.one_junction(k, a, b, reach) } else { None };
            one.unwrap_or(l < p.merge_factor * w).then_some(Action::MergeJunctions)
        } else {
            None
        }
    }

    pub(super) fn cleanup(&mut self, p: &ClassicParams) {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        // clumps with two branches (staircase corners) are not junctions: dissolve them
        // first, so a spur split by one is still seen whole
        for n in 0..self.nodes.len() {
            self.dissolve(n);
        }
        // Shortest applicable branch first. Lengths never change, so each branch sits in
        // the heap under a fixed key; a popped branch is re-checked (its ends may have
        // changed) and branches at a node whose degree changes are pushed again.
        // Lengths are >= 0, so their bit patterns order like the values.
        let mut heap: BinaryHeap<Reverse<(u32, usize)>> = BinaryHeap::new();
        for (k, b) in self.branches.iter().enumerate() {
            if b.alive {
                heap.push(Reverse((b.len.to_bits(), k)));
            }
        }
        while let Some(Reverse((_, k))) = heap.pop() {
            let Some(action) = self.action(k, p) else { continue };
            let (a, b) = (self.branches[k].a, self.branches[k].b);
            let before = self.branches.len();
            let touched = match action {
                Action::PruneSpur => {
                    let (end, junction) = if self.degree(a) == 1 && self.nodes[a].exit.is_none() { (a, b) } else { (b, a) };
                    self.kill_branch(k);
                    self.nodes[end].alive = false;
                    self.dissolve(junction);
                    junction
                }
                Action::MergeJunctions => {
                    self.merge(k, a, b);
                    self.dissolve(a);
                    a
                }
                Action::RemoveLoop => {
                    self.kill_branch(k);
                    if self.at[a].is_empty() {
                        self.nodes[a].alive = false;
                    } else {
                        self.dissolve(a);
                    }
                    a
                }
            };
            if self.nodes[touched].alive {
                for &j in &self.at[touched] {
                    heap.push(Reverse((self.branches[j].len.to_bits(), j)));
                }
            }
            for j in before..self.branches.len() {
                if self.branches[j].alive {
                    heap.push(Reverse((self.branches[j].len.to_bits(), j)));
                }
            }
        }
        for n in 0..self.nodes.len() {
            self.dissolve(n);
        }
        self.drop_small_components(p.min_component * self.w);
        self.place_junctions(p.junction_reach);
    }

    fn drop_small_components(&mut self, min_len: f32) {
        let n = self.nodes.len();
        let mut comp = vec![usize::MAX; n];
        let mut c = 0;
        for s in 0..n {
            if !self.nodes[s].alive || comp[s] != usize::MAX {
                continue;
            }
            let mut stack = vec![s];
            comp[s] = c;
            while let Some(i) = stack.pop() {
                for &k in &self.at[i] {
                    let b = &self.branches[k];
                    let o = if b.a == i { b.b } else { b.a };
                    if comp[o] == usize::MAX {
                        comp[o] = c;
                        stack.push(o);
                    }
                }
            }
            c += 1;
        }
        let mut lens = vec![0.0f32; c];
        for b in self.branches.iter().filter(|b| b.alive && comp[b.a] != usize::MAX) {
            lens[comp[b.a]] += b.len;
        }
        for s in 0..n {
            if self.nodes[s].alive && lens[comp[s]] < min_len {
                self.nodes[s].alive = false;
                for k in std::mem::take(&mut self.at[s]) {
                    self.branches[k].alive = false;
                }
            }
        }
    }
}
