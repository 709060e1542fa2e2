//! Core errors -> Python exceptions. The only place that decides the mapping.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::PyErr;
use roadgraph_core::Error;

/// Convert a core error into the Python exception a user expects.
pub fn to_py(e: Error) -> PyErr {
    match e {
        Error::InvalidArgument { .. } | Error::InvalidData(_) => PyValueError::new_err(e.to_string()),
        Error::Io(io) => PyOSError::new_err(io.to_string()),
    }
}

/// `result.map_err(to_py)` as a trait, so call sites read `core_call().py()?`.
pub trait IntoPyResult<T> {
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T> IntoPyResult<T> for roadgraph_core::Result<T> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(to_py)
    }
}

/// The elements of a read-only numpy array as one slice, or a `ValueError` naming `name`
/// when the array is not C-contiguous.
pub fn contiguous<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a numpy::PyReadonlyArray<'_, T, D>,
    name: &str,
) -> pyo3::PyResult<&'a [T]> {
    a.as_slice().map_err(|_| PyValueError::new_err(format!("{name}: must be C-contiguous")))
}
