//! Binding of the core's operations on whole graphs (`roadgraph_core::graph`): batched
//! simplification of degree-2 chains, planarisation. Graphs cross as one packed batch (`packed.rs`).

use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::errors::IntoPyResult;
use crate::packed::{pack, unpack_graphs, Packed, PackedIn};
use crate::pool::in_pool;

/// The packed batch with each graph's redundant degree-2 nodes removed (Douglas-Peucker of
/// every chain at `tol` px, the distance to the chord segment).
#[pyfunction]
fn simplify_graph_batch<'py>(
    py: Python<'py>,
    graphs: PackedIn<'py>,
    sizes: PyReadonlyArray2<'py, i64>,
    tol: f32,
) -> PyResult<Packed<'py>> {
    let graphs = unpack_graphs(&graphs, &sizes)?;
    let out = py.detach(|| in_pool(|| roadgraph_core::graph::simplify_batch(&graphs, tol))).py()?;
    pack(py, &out)
}

/// The packed batch with every proper crossing of two edges made a node of both.
#[pyfunction]
fn planarize_graph_batch<'py>(
    py: Python<'py>,
    graphs: PackedIn<'py>,
    sizes: PyReadonlyArray2<'py, i64>,
) -> PyResult<Packed<'py>> {
    let graphs = unpack_graphs(&graphs, &sizes)?;
    let out = py.detach(|| in_pool(|| roadgraph_core::graph::planarize_batch(&graphs))).py()?;
    pack(py, &out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    add_functions!(m; simplify_graph_batch, planarize_graph_batch)
}
