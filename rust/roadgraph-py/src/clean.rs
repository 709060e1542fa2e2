//! Cleaning binding (`roadgraph_core::clean`): `clean_defaults`, `hysteresis_batch`,
//! `clean_batch` (its input views are `input.rs`'s, its parameter dicts `params.rs`'s). The
//! cleaning reads road ends and roads from the classic parser's clean-up (spurs, junction
//! merges, border exits, specks); `classic` (a dict of overrides over the
//! core's `ClassicParams::default()`, as `parse_classic_batch` takes) sets its rules, so that
//! `clean_batch(x, classic=c)` then parsed with `c` is what `parse_classic_batch(x, c, clean)`
//! gives.
//! Inputs are C-contiguous (n, h, w) float32 probabilities in [0, 1] or uint8 arrays
//! (grey levels read as `v / 255`, or masks with road = nonzero); outputs are new uint8 0/1
//! arrays. All heavy work runs with the GIL released.

use numpy::PyArray3;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::clean::{self as core, CleanParams};

use crate::fresh::fill_new;
use crate::input::Input;
use crate::params;

/// The core's default cleaning parameters (`CleanParams::default()`), by field name.
#[pyfunction]
fn clean_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    params::to_dict(py, params::pairs(&mut CleanParams::default().fields()))
}

/// Hysteresis thresholding of a batch (n, h, w): float32 probabilities, or uint8 grey levels
/// (`grey=True`, `v / 255`) or masks (`grey=False`); returns uint8 0/1 (n, h, w).
#[pyfunction]
#[pyo3(signature = (images, high, low, grey = true))]
fn hysteresis_batch<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    high: f32,
    low: f32,
    grey: bool,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let input = Input::extract(images)?;
    let (n, h, w) = input.shape();
    let src = input.prob(grey)?;
    Ok(fill_new(py, [n, h, w], |dst| core::hysteresis_batch_into(src, n, w, h, high, low, dst))?.0)
}

/// Clean a batch (n, h, w) (float32 probabilities, or uint8 grey levels / masks as in
/// `hysteresis_batch`) with the core's cleaning stage; `params` overrides fields of the core
/// defaults, `classic` those of the classic parser's rules it reads the roads with. Returns
/// uint8 0/1 (n, h, w).
#[pyfunction]
#[pyo3(signature = (images, grey = true, params = None, classic = None))]
fn clean_batch<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    grey: bool,
    params: Option<&Bound<'py, PyDict>>,
    classic: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let p = params::clean_from(params)?;
    let cp = params::classic_from(classic)?;
    let input = Input::extract(images)?;
    let (n, h, w) = input.shape();
    let src = input.prob(grey)?;
    Ok(fill_new(py, [n, h, w], |dst| core::clean_batch_into(src, n, w, h, &p, &cp, dst))?.0)
}

/// Clean one window (1, h, w) of a map (inputs as in `clean_batch`) with the map's road
/// width `road_width` (px) and `open` = (top, bottom, left, right) its inner edges (cut by the
/// window, not the map's border); returns uint8 0/1 (1, h, w) and the overlap (px) that makes
/// a window's core exact for these parameters (`Window::overlap`); `classic` as in
/// `clean_batch`.
#[pyfunction]
#[pyo3(signature = (images, road_width, open, grey = true, params = None, classic = None))]
fn clean_window<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    road_width: f32,
    open: (bool, bool, bool, bool),
    grey: bool,
    params: Option<&Bound<'py, PyDict>>,
    classic: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Bound<'py, PyArray3<u8>>, usize)> {
    let p = params::clean_from(params)?;
    let cp = params::classic_from(classic)?;
    let input = Input::extract(images)?;
    let (n, h, w) = input.shape();
    if n != 1 {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("images: expected one window (1, h, w), got {n}")));
    }
    let src = input.prob(grey)?;
    let open = [open.0, open.1, open.2, open.3];
    let out = fill_new(py, [n, h, w], |dst| core::clean_window_into(src, w, h, road_width, open, &p, &cp, dst))?.0;
    let overlap = if road_width.is_finite() && road_width > 0.0 { core::Window::overlap(&p, road_width) } else { 0 };
    Ok((out, overlap))
}

/// The overlap (px) that makes windows exact for cleaning parameters `params` and road width
/// `road_width` (`Window::overlap`).
#[pyfunction]
#[pyo3(signature = (road_width, params = None))]
fn clean_window_overlap(road_width: f32, params: Option<&Bound<'_, PyDict>>) -> PyResult<usize> {
    let p = params::clean_from(params)?;
    if !(road_width.is_finite() && road_width > 0.0) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("road_width: must be finite and > 0, got {road_width}")));
    }
    Ok(core::Window::overlap(&p, road_width))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; clean_defaults, hysteresis_batch, clean_batch, clean_window, clean_window_overlap)
}
