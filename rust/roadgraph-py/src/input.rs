//! Read-only views of the input arrays the cleaning and classic-parser bindings accept:
//! C-contiguous (n, h, w) float32 probabilities or uint8 grey levels / masks.

use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use roadgraph_core::clean::Prob;

use crate::errors::contiguous;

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
