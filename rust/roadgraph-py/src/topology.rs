//! Binding of `roadgraph_core::topology`: the batched road topology rule engine.
//!
//! Graphs cross as one packed batch (`packed.rs`) with sizes (B, 2) int64 `(width, height)`.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use roadgraph_core::topology;

use crate::packed::unpack_graphs;
use crate::pool::in_pool;
use crate::errors::IntoPyResult;

/// Topology labels (uint8, 0..=8) and ego node indices (int64, -1 for label 8) of a packed batch.
#[pyfunction]
#[pyo3(signature = (nodes, node_offsets, edges, edge_offsets, sizes, band = 0.2))]
fn topology_batch<'py>(
    py: Python<'py>,
    nodes: PyReadonlyArray2<'py, f32>,
    node_offsets: PyReadonlyArray1<'py, i64>,
    edges: PyReadonlyArray2<'py, i64>,
    edge_offsets: PyReadonlyArray1<'py, i64>,
    sizes: PyReadonlyArray2<'py, i64>,
    band: f32,
) -> PyResult<(Bound<'py, PyArray1<u8>>, Bound<'py, PyArray1<i64>>)> {
    let graphs = unpack_graphs(&nodes, &node_offsets, &edges, &edge_offsets, &sizes)?;
    let topo = py.detach(|| in_pool(|| topology::topology_batch(&graphs, band))).py()?;
    let labels: Vec<u8> = topo.iter().map(|t| t.label).collect();
    let ego: Vec<i64> = topo.iter().map(|t| t.ego.map_or(-1, |e| e as i64)).collect();
    Ok((PyArray1::from_vec(py, labels), PyArray1::from_vec(py, ego)))
}

/// Node count of the minimal ideal graph of a label (0..=8).
#[pyfunction]
fn minimal_nodes(label: u8) -> PyResult<u32> {
    topology::minimal_nodes(label).py()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(topology_batch, m)?)?;
    m.add_function(wrap_pyfunction!(minimal_nodes, m)?)?;
    Ok(())
}
