//! Binding of the classic parse of a map by pieces (`roadgraph_core::skeleton::{thin_piece,
//! parse_pieces, parse_mask_by_strips}`): equal to the whole-map classic parse.
//!
//! A piece crosses as a dict (picklable, so Dask can ship it): `core` (x0, y0, x1, y1),
//! `pixels` int64 (map indices `y * width + x`, ascending), `area`, `iterations`, `overlap`
//! (-1: the window reaches the map border on every side), and the border lines `top`,
//! `bottom`, `left`, `right` (uint8, empty where the core does not touch that border).
//! Graphs come back packed (`packed.rs`), one graph.

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::skeleton::{self, PieceSkeleton};

use crate::errors::{contiguous, IntoPyResult};
use crate::packed::{pack, Packed};
use crate::params::classic_from;
use crate::pool::in_pool;

type Rect = (usize, usize, usize, usize);

fn rect(r: Rect) -> [usize; 4] {
    [r.0, r.1, r.2, r.3]
}

/// The skeleton piece of core `core` from the map window `window` (uint8 (h, w), nonzero =
/// road) covering `window_rect` (x0, y0, x1, y1) of a map of `map_size` (width, height).
#[pyfunction]
fn classic_piece<'py>(
    py: Python<'py>,
    window: PyReadonlyArray2<'py, u8>,
    window_rect: Rect,
    core: Rect,
    map_size: (usize, usize),
) -> PyResult<Bound<'py, PyDict>> {
    let shape = window.shape().to_vec();
    let (win, c) = (rect(window_rect), rect(core));
    if shape != [win[3].saturating_sub(win[1]), win[2].saturating_sub(win[0])] {
        return Err(PyValueError::new_err(format!(
            "window: shape {shape:?} does not match window_rect {window_rect:?} (x0, y0, x1, y1)"
        )));
    }
    let buf = contiguous(&window, "window")?;
    let pc = py.detach(|| skeleton::thin_piece(buf, win, c, map_size.0, map_size.1)).py()?;
    let d = PyDict::new(py);
    d.set_item("core", (pc.core[0], pc.core[1], pc.core[2], pc.core[3]))?;
    d.set_item("pixels", PyArray1::from_vec(py, pc.pixels.iter().map(|&i| i as i64).collect()))?;
    d.set_item("area", pc.area)?;
    d.set_item("iterations", pc.iterations)?;
    d.set_item("overlap", if pc.overlap == usize::MAX { -1i64 } else { pc.overlap as i64 })?;
    for (k, v) in [("top", pc.top), ("bottom", pc.bottom), ("left", pc.left), ("right", pc.right)] {
        d.set_item(k, PyArray1::from_vec(py, v))?;
    }
    Ok(d)
}

fn item<'py>(d: &Bound<'py, PyDict>, k: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("pieces: a piece has no {k:?}")))
}

fn piece_from(d: &Bound<'_, PyDict>) -> PyResult<PieceSkeleton> {
    let core: Rect = item(d, "core")?.extract()?;
    let pixels: PyReadonlyArray1<'_, i64> = item(d, "pixels")?.extract()?;
    let pixels = pixels
        .as_array()
        .iter()
        .map(|&v| u64::try_from(v).map_err(|_| PyValueError::new_err(format!("pieces: negative pixel index {v}"))))
        .collect::<PyResult<Vec<u64>>>()?;
    let overlap: i64 = item(d, "overlap")?.extract()?;
    let line = |k: &str| -> PyResult<Vec<u8>> {
        let a: PyReadonlyArray1<'_, u8> = item(d, k)?.extract()?;
        Ok(a.as_array().to_vec())
    };
    Ok(PieceSkeleton {
        core: rect(core),
        pixels,
        area: item(d, "area")?.extract()?,
        iterations: item(d, "iterations")?.extract()?,
        overlap: if overlap < 0 { usize::MAX } else { overlap as usize },
        top: line("top")?,
        bottom: line("bottom")?,
        left: line("left")?,
        right: line("right")?,
    })
}

/// The classic parse of a `map_size` (width, height) map from its pieces (dicts of
/// `classic_piece`); `params`: classic parser overrides. Packed, one graph.
#[pyfunction]
#[pyo3(signature = (pieces, map_size, params = None))]
fn parse_classic_pieces<'py>(
    py: Python<'py>,
    pieces: Vec<Bound<'py, PyDict>>,
    map_size: (usize, usize),
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Packed<'py>> {
    let p = classic_from(params)?;
    let pcs = pieces.iter().map(piece_from).collect::<PyResult<Vec<_>>>()?;
    let g = py.detach(|| skeleton::parse_pieces(map_size.0, map_size.1, &pcs, &p)).py()?;
    pack(py, [&g])
}

/// The classic parse of a whole mask (uint8 (h, w), nonzero = road) by strips of `rows`
/// core rows (`None`: the core's `STRIP_ROWS`), strips in parallel (GIL released). Packed,
/// one graph.
#[pyfunction]
#[pyo3(signature = (mask, rows = None, params = None))]
fn parse_classic_strips<'py>(
    py: Python<'py>,
    mask: PyReadonlyArray2<'py, u8>,
    rows: Option<usize>,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Packed<'py>> {
    let p = classic_from(params)?;
    let rows = rows.unwrap_or(skeleton::STRIP_ROWS);
    let shape = mask.shape().to_vec();
    let m = contiguous(&mask, "mask")?;
    let g = py.detach(|| in_pool(|| skeleton::parse_mask_by_strips(m, shape[1], shape[0], rows, &p))).py()?;
    pack(py, [&g])
}

/// Overlap (px) every piece needs for a largest thinning iteration count `iterations`.
#[pyfunction]
fn classic_required_overlap(iterations: usize) -> usize {
    skeleton::required_overlap(iterations)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; classic_piece, parse_classic_pieces, parse_classic_strips, classic_required_overlap)
}
