//! Binding of the classic parser (`roadgraph_core::skeleton`): `classic_defaults`,
//! `graph_from_skeleton_batch`, `parse_classic_batch`.
//!
//! Parameters cross as a dict of overrides over the core's `ClassicParams::default()` (see
//! `params.rs`). Graphs come back as one packed batch (the layout `packed.rs` documents):
//! nodes (M, 2) float32, node offsets (B + 1) int64, edges (K, 2) int64 with graph-local
//! indices, edge offsets (B + 1) int64.

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::clean::Prob;
use roadgraph_core::skeleton::{self, ClassicParams};

use crate::errors::{contiguous, IntoPyResult};
use crate::input::Input;
use crate::packed::{pack, Packed};
use crate::params;
use crate::pool::in_pool;

/// The core's default classic parser parameters (`ClassicParams::default()`), by field name.
#[pyfunction]
fn classic_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    params::to_dict(py, params::classic_slots(&mut ClassicParams::default()))
}

/// Road-joint graphs of already-thinned skeletons (B, H, W) uint8 with road widths (B,).
#[pyfunction]
#[pyo3(signature = (skeletons, road_widths, masks = None, params = None))]
fn graph_from_skeleton_batch<'py>(
    py: Python<'py>,
    skeletons: PyReadonlyArray3<'py, u8>,
    road_widths: PyReadonlyArray1<'py, f32>,
    masks: Option<PyReadonlyArray3<'py, u8>>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Packed<'py>> {
    let shape = skeletons.shape().to_vec();
    let (n, h, w) = (shape[0], shape[1], shape[2]);
    let s = contiguous(&skeletons, "skeletons")?;
    let rw = road_widths.as_array().to_vec();
    let p = params::classic_from(params)?;
    let m = match &masks {
        Some(m) => Some(contiguous(m, "masks")?),
        None => None,
    };
    let graphs = py.detach(|| in_pool(|| skeleton::graph_from_skeleton_batch(s, m, n, w, h, &rw, &p))).py()?;
    pack(py, &graphs)
}

/// The classic parser's road width estimate (px) of each mask (B, H, W) uint8 and its
/// skeleton (B, H, W) uint8 (nonzero = road / skeleton): (B,) float32.
#[pyfunction]
fn road_width_batch<'py>(
    py: Python<'py>,
    skeletons: PyReadonlyArray3<'py, u8>,
    masks: PyReadonlyArray3<'py, u8>,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let shape = skeletons.shape().to_vec();
    let (n, h, w) = (shape[0], shape[1], shape[2]);
    let s = contiguous(&skeletons, "skeletons")?;
    let m = contiguous(&masks, "masks")?;
    let widths = py.detach(|| in_pool(|| skeleton::road_width_batch(m, s, n, w, h))).py()?;
    Ok(PyArray1::from_vec(py, widths))
}

/// The classic parser on road masks (B, H, W) uint8 (nonzero = road): Rust thinning, then
/// the skeleton graph rules; images in parallel, GIL released. With `clean` (a dict of
/// cleaning parameters over the core defaults, see `clean.rs`) each image is first cleaned
/// (`roadgraph_core::clean`); float32 probabilities and uint8 grey levels (`grey=True`) are
/// thresholded by hysteresis (with `clean=None`: at the default thresholds, nothing else).
#[pyfunction]
#[pyo3(signature = (masks, params = None, clean = None, grey = false))]
fn parse_classic_batch<'py>(
    py: Python<'py>,
    masks: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyDict>>,
    clean: Option<&Bound<'py, PyDict>>,
    grey: bool,
) -> PyResult<Packed<'py>> {
    let p = params::classic_from(params)?;
    let input = Input::extract(masks)?;
    let (n, h, w) = input.shape();
    let src = input.prob(grey)?;
    let graphs = match (src, clean) {
        (Prob::Mask(m), None) => py.detach(|| in_pool(|| skeleton::parse_batch(m, n, w, h, &p))).py()?,
        _ => {
            let cp = if clean.is_some() { params::clean_from(clean)? } else { params::clean_from(None)?.threshold_only() };
            py.detach(|| in_pool(|| roadgraph_core::clean::parse_batch(src, n, w, h, &cp, &p))).py()?
        }
    };
    pack(py, &graphs)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; classic_defaults, graph_from_skeleton_batch, road_width_batch, parse_classic_batch)
}
