//! Corruption binding: `corrupt_defaults` and `corrupt_ranges` (the core's parameter table),
//! and `corrupt_batch` of a C-contiguous uint8 batch (n, h, w) (road = nonzero;
//! `roadgraph._validate.as_mask` makes it), binary or soft (probabilities), and
//! `upsample_batch` of float32 probabilities (prediction-like maps at 2-8x the size). Parameters cross
//! as a dict of overrides over `CorruptParams::NONE` (see `params.rs`). All heavy work runs
//! with the GIL released.

use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::IntoPyObjectExt;
use roadgraph_core::corrupt::{self as core, CorruptParams, N_PARAMS, RANGES};
use roadgraph_core::raster;

use crate::errors::{contiguous, IntoPyResult};
use crate::fresh::fill_new;
use crate::params;

/// `(name, value)` of every field in [`RANGES`] order, starting from `p`.
fn named(p: &CorruptParams) -> Vec<(&'static str, f32)> {
    RANGES.iter().zip(p.values()).map(|(r, v)| (r.0, v)).collect()
}

fn from_named(kv: &[(&'static str, f32)]) -> CorruptParams {
    let mut v = [0.0f32; N_PARAMS];
    for (d, (_, s)) in v.iter_mut().zip(kv) {
        *d = *s;
    }
    CorruptParams::from_values(v)
}

/// The core's default corruption parameters (`CorruptParams::NONE`: no corruption), by name.
#[pyfunction]
fn corrupt_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    params::to_dict(py, params::pairs(&mut named(&CorruptParams::NONE)))
}

/// `(name, min, max)` of every corruption parameter (the core's `RANGES`).
#[pyfunction]
fn corrupt_ranges() -> Vec<(&'static str, f32, f32)> {
    RANGES.to_vec()
}

/// Corrupt a batch (n, h, w) uint8 into a new (n, h, w) batch: uint8 0/1, or with `soft`
/// float32 probabilities in [0, 1] (`>= 0.5` is the binary output).
#[pyfunction]
#[pyo3(signature = (masks, params, seed, offset, ego, soft = false))]
fn corrupt_batch<'py>(
    py: Python<'py>,
    masks: PyReadonlyArray3<'py, u8>,
    params: Option<&Bound<'py, PyDict>>,
    seed: u64,
    offset: u64,
    ego: bool,
    soft: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (n, h, w) = (masks.shape()[0], masks.shape()[1], masks.shape()[2]);
    raster::check_size("masks", w, h).py()?;
    let mut kv = named(&CorruptParams::NONE);
    params::apply(params, "corruption", params::pairs(&mut kv))?;
    let p = from_named(&kv);
    p.validate().py()?;
    let s = contiguous(&masks, "masks")?;
    if soft {
        fill_new(py, [n, h, w], |d: &mut [f32]| core::corrupt_batch_into(s, n, w, h, &p, seed, offset, ego, d))?
            .0
            .into_bound_py_any(py)
    } else {
        fill_new(py, [n, h, w], |d: &mut [u8]| core::corrupt_batch_into(s, n, w, h, &p, seed, offset, ego, d))?
            .0
            .into_bound_py_any(py)
    }
}

/// Resize a batch (n, h, w) of float32 probabilities in [0, 1] by an integer `scale` into a new
/// (n, scale h, scale w) float32 batch: bilinear, then a Gaussian of `blur` output px.
#[pyfunction]
fn upsample_batch<'py>(
    py: Python<'py>,
    probs: PyReadonlyArray3<'py, f32>,
    scale: usize,
    blur: f32,
) -> PyResult<Bound<'py, PyAny>> {
    let (n, h, w) = (probs.shape()[0], probs.shape()[1], probs.shape()[2]);
    raster::check_size("masks", w, h).py()?;
    if !(1..=core::MAX_SCALE).contains(&scale) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "scale: must be an integer in [1, {}], got {scale}",
            core::MAX_SCALE
        )));
    }
    raster::check_size("output", w * scale, h * scale).py()?;
    let s = contiguous(&probs, "masks")?;
    fill_new(py, [n, h * scale, w * scale], |d: &mut [f32]| core::upsample_batch_into(s, n, w, h, scale, blur, d))?
        .0
        .into_bound_py_any(py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; corrupt_defaults, corrupt_ranges, corrupt_batch, upsample_batch)
}
