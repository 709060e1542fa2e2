//! Cleaning binding (`roadgraph_core::clean`): `clean_defaults`, `hysteresis_batch`,
//! `clean_batch` (and the input/parameter helpers `parse.rs` uses for the classic parser on
//! cleaned images).
//! Inputs are C-contiguous (n, h, w) float32 probabilities in [0, 1] or uint8 arrays
//! (grey levels read as `v / 255`, or masks with road = nonzero); outputs are new uint8 0/1
//! arrays. All heavy work runs with the GIL released.

use numpy::{PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::clean::{self as core, CleanParams, Prob};
use roadgraph_core::skeleton::ClassicParams;

use crate::errors::{contiguous, IntoPyResult};
use crate::pool::in_pool;

/// The core's default cleaning parameters, as a dict (the Python facade's defaults).
#[pyfunction]
fn clean_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in CleanParams::default().fields() {
        // the shortest decimal that reads back as this f32 (0.3, not 0.30000001192092896)
        let v: f64 = v.to_string().parse().unwrap_or(v as f64);
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// Cleaning parameters: the core defaults overridden by the entries of `params`
/// (field name -> number); an unknown name or a bad value is a `ValueError` naming it.
pub(crate) fn params_from(params: Option<&Bound<'_, PyDict>>) -> PyResult<CleanParams> {
    let mut kv: Vec<(String, f32)> = Vec::new();
    if let Some(d) = params {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| PyTypeError::new_err("params: keys must be str"))?;
            let v: f32 = v.extract().map_err(|_| PyTypeError::new_err(format!("{k}: expected a number")))?;
            kv.push((k, v));
        }
    }
    let kv: Vec<(&str, f32)> = kv.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    let p = CleanParams::from_fields(&kv).py()?;
    p.validate().py()?;
    Ok(p)
}

/// Read-only views of the two accepted input dtypes.
pub(crate) enum Input<'py> {
    F32(PyReadonlyArray3<'py, f32>),
    U8(PyReadonlyArray3<'py, u8>),
}

impl<'py> Input<'py> {
    pub(crate) fn extract(images: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = images.extract::<PyReadonlyArray3<'py, f32>>() {
            return Ok(Input::F32(a));
        }
        if let Ok(a) = images.extract::<PyReadonlyArray3<'py, u8>>() {
            return Ok(Input::U8(a));
        }
        Err(PyTypeError::new_err("images: expected a 3-D float32 or uint8 numpy array"))
    }

    pub(crate) fn shape(&self) -> (usize, usize, usize) {
        let s = match self {
            Input::F32(a) => a.shape(),
            Input::U8(a) => a.shape(),
        };
        (s[0], s[1], s[2])
    }

    pub(crate) fn prob(&self, grey: bool) -> PyResult<Prob<'_>> {
        Ok(match self {
            Input::F32(a) => Prob::F32(contiguous(a, "images")?),
            Input::U8(a) if grey => Prob::Grey(contiguous(a, "images")?),
            Input::U8(a) => Prob::Mask(contiguous(a, "images")?),
        })
    }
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
    let out = unsafe { PyArray3::<u8>::new(py, [n, h, w], false) };
    // SAFETY: fresh array owned here; hysteresis_batch_into writes every byte (or errors first).
    let dst = unsafe { out.as_slice_mut() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.detach(|| in_pool(|| core::hysteresis_batch_into(src, n, w, h, high, low, dst))).py()?;
    Ok(out)
}

/// Clean a batch (n, h, w) (float32 probabilities, or uint8 grey levels / masks as in
/// `hysteresis_batch`) with the core's cleaning stage; `params` overrides fields of the core
/// defaults. Returns uint8 0/1 (n, h, w).
#[pyfunction]
#[pyo3(signature = (images, grey = true, params = None))]
fn clean_batch<'py>(
    py: Python<'py>,
    images: &Bound<'py, PyAny>,
    grey: bool,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let p = params_from(params)?;
    let input = Input::extract(images)?;
    let (n, h, w) = input.shape();
    let src = input.prob(grey)?;
    let out = unsafe { PyArray3::<u8>::new(py, [n, h, w], false) };
    // SAFETY: fresh array owned here; clean_batch_into writes every byte (or errors first).
    let dst = unsafe { out.as_slice_mut() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let cp = ClassicParams::default();
    py.detach(|| in_pool(|| core::clean_batch_into(src, n, w, h, &p, &cp, dst))).py()?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(clean_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(hysteresis_batch, m)?)?;
    m.add_function(wrap_pyfunction!(clean_batch, m)?)?;
    Ok(())
}
