//! Binding of `roadgraph_core::topology`: the batched road topology rule engine and its
//! tables (`topology_tables`: the facade's only copy of label -> exits, minimal node counts,
//! the "other" class and the default border band).
//!
//! Graphs cross as one packed batch (`packed.rs`) with sizes (B, 2) int64 `(width, height)`.

use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::topology;

use crate::errors::IntoPyResult;
use crate::packed::{on_graphs, PackedIn};

/// Labels (B,) uint8 and ego node indices (B,) int64.
type Labelled<'py> = (Bound<'py, PyArray1<u8>>, Bound<'py, PyArray1<i64>>);

/// Topology labels (uint8, 0..=8) and ego node indices (int64, -1 for label 8) of a packed batch.
#[pyfunction]
fn topology_batch<'py>(
    py: Python<'py>,
    graphs: PackedIn<'py>,
    sizes: PyReadonlyArray2<'py, i64>,
    band: f32,
) -> PyResult<Labelled<'py>> {
    let topo = on_graphs(py, &graphs, &sizes, |g| topology::topology_batch(g, band))?;
    let labels: Vec<u8> = topo.iter().map(|t| t.label).collect();
    let ego: Vec<i64> = topo.iter().map(|t| t.ego.map_or(-1, |e| e as i64)).collect();
    Ok((PyArray1::from_vec(py, labels), PyArray1::from_vec(py, ego)))
}

/// The core's topology tables: `band` (the default border band), `other` (the label without
/// an ego road), `num_classes`, `exits` (per label 0..=8: `(left, front, right)`, `None` for
/// `other`) and `minimal_nodes` (per label: node count of its minimal ideal graph).
#[pyfunction]
fn topology_tables(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let labels = 0..topology::NUM_CLASSES as u8;
    let exits = labels.clone().map(topology::exits).collect::<roadgraph_core::Result<Vec<_>>>().py()?;
    let minimal = labels.map(topology::minimal_nodes).collect::<roadgraph_core::Result<Vec<_>>>().py()?;
    let d = PyDict::new(py);
    d.set_item("band", crate::params::short(topology::DEFAULT_BAND))?;
    d.set_item("other", topology::OTHER)?;
    d.set_item("num_classes", topology::NUM_CLASSES)?;
    d.set_item("exits", exits)?;
    d.set_item("minimal_nodes", minimal)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; topology_batch, topology_tables)
}
