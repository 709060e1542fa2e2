//! OpenStreetMap: reading `.osm.pbf`, the drivable-road filter, a local metric projection,
//! the road network, ego-centric BEV patches with exact ground-truth graphs, and whole-region
//! rasters.
//!
//! Flow: [`read`] (the PBF decoder, the drivable filter [`RoadClass::from_tags`]) ->
//! [`read_pbf`] / [`read_pbf_bytes`] -> [`RoadNetwork`] ([`network`]: nodes in local metres from [`Projection`], one edge per way
//! segment, a grid index) -> [`extract_patches`] ([`patch`]: 40 m x 40 m ego patches, clipped,
//! simplified ground-truth [`crate::Graph`], raster, label) or [`rasterize_region`]
//! ([`region`]: the whole network as one binary map with its graph in pixels).
//!
//! Everything is deterministic: patch `i` of seed `s` depends only on `(s, i)`, never on the
//! number of threads.

pub mod geom;
mod local;
pub mod network;
pub mod patch;
pub mod project;
pub mod read;
pub mod region;
pub mod write;

pub use network::{read_pbf, read_pbf_bytes, RoadEdge, RoadNetwork};
pub use patch::{extract_patch, extract_patches, extract_patches_into, Patch, PatchConfig, PatchStats};
pub use project::Projection;
pub use read::{RoadClass, WayInfo};
pub use region::{rasterize_region, RegionConfig, RegionRaster};
pub use write::{encode_png_1bit, graph_json, write_patch_files};
