//! Generic geometry and data-structure helpers, written once for the whole core.
//!
//! - [`real`]: the [`Real`] scalar (`f32` or `f64`) every helper is generic over.
//! - [`dist`]: point, segment and line distances, polyline length.
//! - [`simplify`]: Douglas-Peucker (one algorithm; the chord distance is the caller's choice).
//! - [`chains`]: CSR adjacency, walking degree-2 chains, the degree-2 chain simplifier.
//! - [`union_find`]: union-find with path halving.
//! - [`spatial`]: a spatial hash for all close pairs of a point set, without all pairs.
//! - [`hash`]: the fast (non-DoS-resistant) hasher for integer keys.
//!
//! Points are `[T; 2]`. Every helper is deterministic; none depends on the thread count.

pub mod chains;
pub mod dist;
pub mod hash;
pub mod planar;
pub mod real;
pub mod simplify;
pub mod spatial;
pub mod union_find;

pub use chains::{simplify_chains, simplify_graph, walk_chains, Adjacency, ChainRules, Chains, LoopRule};
pub use dist::{dist, dist2, lerp, line_dist, poly_len, seg_closest, seg_dist, seg_dist2};
pub use hash::{FastHash, FastMap, FastSet};
pub use planar::planarize;
pub use real::Real;
pub use simplify::{douglas_peucker, douglas_peucker_by, douglas_peucker_mask};
pub use spatial::{cell_key, sort_big, SpatialHash};
pub use union_find::{find_root, UnionFind};
