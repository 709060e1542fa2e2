//! Corruption binding: `corrupt_batch` (binary) and `corrupt_batch_soft` (probabilities) of a
//! C-contiguous uint8 batch (n, h, w) (road = nonzero; `roadgraph._validate.as_mask` makes
//! it), and `corrupt_ranges` (the parameter table of the core). Parameters travel as one
//! sequence of 11 floats in `corrupt_ranges()` order. All heavy work runs with the GIL released.

use numpy::{PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use roadgraph_core::corrupt::{self as core, CorruptParams, RANGES};
use roadgraph_core::raster;

use crate::errors::{contiguous, IntoPyResult};
use crate::pool::in_pool;

/// `(name, min, max)` of every corruption parameter, in the order `corrupt_batch` takes them.
#[pyfunction]
fn corrupt_ranges() -> Vec<(&'static str, f32, f32)> {
    RANGES.to_vec()
}

/// The shared body of both bindings: check, allocate a fresh (n, h, w) array of `T` and let
/// `fill` (a core corruption call) write every element with the GIL released.
fn corrupt_new<'py, T: numpy::Element + Send>(
    py: Python<'py>,
    masks: PyReadonlyArray3<'py, u8>,
    params: [f32; 11],
    fill: impl FnOnce(&[u8], usize, usize, usize, &CorruptParams, &mut [T]) -> roadgraph_core::Result<()> + Send,
) -> PyResult<Bound<'py, PyArray3<T>>> {
    let (n, h, w) = (masks.shape()[0], masks.shape()[1], masks.shape()[2]);
    raster::check_size("masks", w, h).py()?;
    let p = CorruptParams::from_values(params);
    p.validate().py()?;
    let src = contiguous(&masks, "masks")?;
    let out = unsafe { PyArray3::<T>::new(py, [n, h, w], false) };
    // SAFETY: `out` is a fresh array owned here; every element is written by `fill` (a core
    // corruption call, which writes all of `out` or returns an error first).
    let dst = unsafe { out.as_slice_mut() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.detach(|| in_pool(|| fill(src, n, w, h, &p, dst))).py()?;
    Ok(out)
}

/// Corrupt a batch (n, h, w) uint8 into a new (n, h, w) uint8 0/1 batch.
#[pyfunction]
fn corrupt_batch<'py>(
    py: Python<'py>,
    masks: PyReadonlyArray3<'py, u8>,
    params: [f32; 11],
    seed: u64,
    offset: u64,
    ego: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    corrupt_new(py, masks, params, |s, n, w, h, p, d| core::corrupt_batch_into(s, n, w, h, p, seed, offset, ego, d))
}

/// Corrupt a batch (n, h, w) uint8 into a new (n, h, w) float32 probability batch in [0, 1].
#[pyfunction]
fn corrupt_batch_soft<'py>(
    py: Python<'py>,
    masks: PyReadonlyArray3<'py, u8>,
    params: [f32; 11],
    seed: u64,
    offset: u64,
    ego: bool,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    corrupt_new(py, masks, params, |s, n, w, h, p, d| core::corrupt_batch_soft_into(s, n, w, h, p, seed, offset, ego, d))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(corrupt_ranges, m)?)?;
    m.add_function(wrap_pyfunction!(corrupt_batch, m)?)?;
    m.add_function(wrap_pyfunction!(corrupt_batch_soft, m)?)?;
    Ok(())
}
