//! Binding of the core's operations on whole graphs (`roadgraph_core::graph`): batched
//! simplification of degree-2 chains, planarisation. Graphs cross as one packed batch (`packed.rs`).

use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::packed::{on_graphs, pack, Packed, PackedIn};

/// The packed batch with each graph's redundant degree-2 nodes removed (Douglas-Peucker of
/// every chain at `tol` px, the distance to the chord segment).
#[pyfunction]
fn simplify_graph_batch<'py>(
    py: Python<'py>,
    graphs: PackedIn<'py>,
    sizes: PyReadonlyArray2<'py, i64>,
    tol: f32,
) -> PyResult<Packed<'py>> {
    let out = on_graphs(py, &graphs, &sizes, |g| roadgraph_core::graph::simplify_batch(g, tol))?;
    pack(py, &out)
}

/// The packed batch with every proper crossing of two edges made a node of both.
#[pyfunction]
fn planarize_graph_batch<'py>(
    py: Python<'py>,
    graphs: PackedIn<'py>,
    sizes: PyReadonlyArray2<'py, i64>,
) -> PyResult<Packed<'py>> {
    let out = on_graphs(py, &graphs, &sizes, roadgraph_core::graph::planarize_batch)?;
    pack(py, &out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; simplify_graph_batch, planarize_graph_batch)
}
