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
