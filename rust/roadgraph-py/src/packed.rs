//! The packed graph batch that crosses the boundary, one layout for every binding: all nodes
//! stacked (M, 2) float32, per-graph node offsets (B + 1) int64, all edges stacked (K, 2)
//! int64 with graph-local indices, per-graph edge offsets (B + 1) int64 (and, going in,
//! sizes (B, 2) int64 `(width, height)`).

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use roadgraph_core::Graph;

use crate::errors::IntoPyResult;

pub(crate) type Packed<'py> =
    (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>);

/// A packed batch coming in: `(nodes, node_offsets, edges, edge_offsets)` as one argument.
pub(crate) type PackedIn<'py> =
    (PyReadonlyArray2<'py, f32>, PyReadonlyArray1<'py, i64>, PyReadonlyArray2<'py, i64>, PyReadonlyArray1<'py, i64>);

/// Pack graphs (see the module docs) into numpy arrays.
pub(crate) fn pack<'py, 'g>(py: Python<'py>, graphs: impl IntoIterator<Item = &'g Graph>) -> PyResult<Packed<'py>> {
    let mut nodes = Vec::new();
    let mut edges = Vec::new();
    let mut no = vec![0i64];
    let mut eo = vec![0i64];
    for g in graphs {
        for p in &g.nodes {
            nodes.extend_from_slice(p);
        }
        for e in &g.edges {
            edges.push(e[0] as i64);
            edges.push(e[1] as i64);
        }
        no.push(no.last().unwrap() + g.nodes.len() as i64);
        eo.push(eo.last().unwrap() + g.edges.len() as i64);
    }
    let m = nodes.len() / 2;
    let k = edges.len() / 2;
    let nodes = PyArray1::from_vec(py, nodes).reshape([m, 2])?;
    let edges = PyArray1::from_vec(py, edges).reshape([k, 2])?;
    Ok((nodes, PyArray1::from_vec(py, no), edges, PyArray1::from_vec(py, eo)))
}

fn offsets(name: &str, o: &[i64], total: usize, batch: usize) -> PyResult<()> {
    if o.len() != batch + 1 {
        return Err(PyValueError::new_err(format!("{name}: expected {} offsets, got {}", batch + 1, o.len())));
    }
    if o[0] != 0 || o[batch] as usize != total || o.windows(2).any(|w| w[1] < w[0]) {
        return Err(PyValueError::new_err(format!("{name}: must start at 0, be non-decreasing and end at {total}")));
    }
    Ok(())
}

/// Unpack a packed batch and run the core's batch operation `f` on its graphs, without the GIL
/// and in the fork-safe pool (`pool.rs`): what every binding of a batch of graphs does.
pub(crate) fn on_graphs<R: Send>(
    py: Python<'_>,
    packed: &PackedIn<'_>,
    sizes: &PyReadonlyArray2<'_, i64>,
    f: impl FnOnce(&[Graph]) -> roadgraph_core::Result<R> + Send,
) -> PyResult<R> {
    let graphs = unpack_graphs(packed, sizes)?;
    py.detach(|| crate::pool::in_pool(|| f(&graphs))).py()
}

/// Unpack a packed batch (see the module docs) into core graphs.
pub(crate) fn unpack_graphs(packed: &PackedIn<'_>, sizes: &PyReadonlyArray2<'_, i64>) -> PyResult<Vec<Graph>> {
    let (nodes, node_offsets, edges, edge_offsets) = packed;
    let nodes = nodes.as_array();
    let edges = edges.as_array();
    let sizes = sizes.as_array();
    let no = node_offsets.as_array().to_vec();
    let eo = edge_offsets.as_array().to_vec();
    if nodes.ncols() != 2 || edges.ncols() != 2 || sizes.ncols() != 2 {
        return Err(PyValueError::new_err("nodes, edges and sizes must have 2 columns"));
    }
    let b = sizes.nrows();
    offsets("node_offsets", &no, nodes.nrows(), b)?;
    offsets("edge_offsets", &eo, edges.nrows(), b)?;
    let mut out = Vec::with_capacity(b);
    for k in 0..b {
        let (w, h) = (sizes[[k, 0]], sizes[[k, 1]]);
        if w <= 0 || h <= 0 || w > u32::MAX as i64 || h > u32::MAX as i64 {
            return Err(PyValueError::new_err(format!("graph {k}: width/height must be positive, got {w} x {h}")));
        }
        let n = no[k + 1] - no[k];
        let ns = (no[k] as usize..no[k + 1] as usize).map(|i| [nodes[[i, 0]], nodes[[i, 1]]]).collect();
        let mut es = Vec::with_capacity((eo[k + 1] - eo[k]) as usize);
        for i in eo[k] as usize..eo[k + 1] as usize {
            let (a, c) = (edges[[i, 0]], edges[[i, 1]]);
            if a < 0 || c < 0 || a >= n || c >= n {
                return Err(PyValueError::new_err(format!(
                    "graph {k}: edge ({a}, {c}) points at a missing node (graph has {n} nodes)"
                )));
            }
            es.push([a as u32, c as u32]);
        }
        out.push(Graph { nodes: ns, edges: es, width: w as u32, height: h as u32 });
    }
    Ok(out)
}
