//! The classic parser: road mask -> thinning -> pixel graph -> road-joint graph.
//!
//! Steps (all lengths relative to the road width `w`, so the same rules hold at any
//! resolution and road width; [`parse_mask`] estimates `w` from the road area `A`, the
//! skeleton length `L` and its number of tips `t` as the solution of `A = w (L + t w / 2)`,
//! thinning stopping about `w / 2` short of each road end):
//!
//! 1. **Pixel graph.** Skeleton pixels with exactly two 8-neighbours are *path* pixels;
//!    all others (ends, junctions, clumps) are *node* pixels, and 8-connected node pixels
//!    form one node (a junction cluster). Branches are traced from node to node along
//!    path pixels; closed rings without node pixels get one node.
//! 2. **Border exits.** An end within `exit_margin * w` (+ 1 px) of the image border is a
//!    border exit: it is moved onto the border, at the centre of the road's crossing of it
//!    (the run of road pixels on that border line nearest the end), and never pruned.
//! 3. **Clean-up**, shortest first and repeated until nothing changes: spurs (a branch
//!    from a junction to a free end that is not a border exit) shorter than
//!    `spur_factor * w` are removed; two junctions joined by a branch are merged into one
//!    where the centre lines of their other roads (fitted as in 3b) meet at one point (the
//!    two meeting points within `w / 2` plus their uncertainty), for a branch shorter than
//!    `junction_reach * w`, and kept apart where they meet at two points further apart (a
//!    staggered crossing: side roads 1-1.5 widths apart); where either junction's roads do
//!    not pin a meeting point down (fewer than two straight roads, lines within 20 deg of
//!    each other), junctions joined by a branch shorter than `merge_factor * w` are merged
//!    (`junction_reach = 0`: that length rule alone); loops shorter than `loop_factor * w`
//!    (small holes in the mask) are removed; nodes left with two branches are dissolved into
//!    one branch; components shorter than `min_component * w` are dropped. (The merge test
//!    was chosen on exact synthetic pairs and single junctions, `benches/bench_junction_pairs.py`:
//!    at 7 px roads, pairs 1-4 widths apart parsed right 69 -> 89 %, single junctions 81 -> 99 %
//!    (crossings at 20-90 deg that thinning splits into two junctions 2-4 widths apart).)
//! 4. **Bends.** Each branch is simplified with Douglas-Peucker at tolerance
//!    `bend_factor * w`; the vertices it keeps become bend nodes (a loop is first split at
//!    its farthest point so it is drawn with at least three nodes).
//!
//! 3b. **Junction placement.** Each junction moves to the least-squares meeting point of
//!    its roads' centre lines (straight lines fitted `w .. 4 w` along each branch), where
//!    they do meet there and the move is at most `junction_reach * w` (a shallow merge:
//!    thinning splits the roads where they stop overlapping, several widths from there).
//!
//! 5. Optionally (`end_retract`, off by default) dead ends are moved back along their road.
//!
//! The result has nodes at junctions, dead ends, border exits and where a road turns.
//!
//! # Modules
//! - `params`: [`ClassicParams`], the rules' factors.
//! - `work`: the multigraph of nodes and branches the rules edit (shared by the steps below).
//! - `trace`: step 1, skeleton pixels -> nodes and pixel branches.
//! - `ends`: step 2 (border exits) and step 5 (dead-end retraction).
//! - `rules`: step 3, the clean-up rules as one `Action` per branch.
//! - `junctions`: step 3b, junctions moved to where their roads' centre lines meet.
//! - `output`: step 4, bend nodes and the final [`Graph`](crate::Graph).
//! - `polyline`: the polyline helpers (length, Douglas-Peucker) the steps use.
//! - `width`: the road width estimate.
//! - `tiled`: the parse of a large map by pieces (strips / tiles), equal to the whole-map parse.
//! - `parse`: the entry points (one image, batches, and the staged parse of [`crate::clean`]).

mod ends;
mod junctions;
mod output;
mod params;
mod parse;
mod polyline;
mod rules;
mod tiled;
mod trace;
mod width;
mod work;

pub use params::ClassicParams;
pub use parse::{graph_from_skeleton, graph_from_skeleton_batch, parse_batch, parse_map_mask, parse_mask};
pub(crate) use parse::{DeadEnd, Staged};
pub use polyline::douglas_peucker;
pub use tiled::{parse_mask_by_strips, parse_pieces, required_overlap, thin_piece, PieceSkeleton, FIRST_OVERLAP, STRIP_ROWS};
pub use width::{road_width_along, road_width_batch, road_width_from, road_width_of, road_widths};
