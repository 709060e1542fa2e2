//! Domain stage binding: `road_widths`, the road width of each mask as the domain stage
//! measures it (`roadgraph_core::skeleton::road_widths`: thinned, length along the skeleton's
//! links). Inputs are C-contiguous uint8 masks (road = nonzero); the GIL is released.

use numpy::{PyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use roadgraph_core::{raster, skeleton};

use crate::errors::{contiguous, IntoPyResult};
use crate::pool::in_pool;

/// Road width (px) of each mask (n, h, w) uint8: (n,) float32, 0 where a mask has no road.
#[pyfunction]
fn road_widths<'py>(py: Python<'py>, masks: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let (n, h, w) = (masks.shape()[0], masks.shape()[1], masks.shape()[2]);
    raster::check_size("masks", w, h).py()?;
    let src = contiguous(&masks, "masks")?;
    let widths = py.detach(|| in_pool(|| skeleton::road_widths(src, n, w, h))).py()?;
    Ok(PyArray1::from_vec(py, widths))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; road_widths)
}
