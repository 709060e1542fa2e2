//! Synthetic generator binding: `synth_generate_into(images, nodes, adjacency, num_nodes,
//! seed, offset, **params)` fills caller-allocated arrays (the Python facade allocates them
//! with numpy, so an allocation failure is a clean MemoryError) with the GIL released.
//! `fresh=True`: the arrays were just allocated (never touched), which picks plain stores
//! over streaming ones (see `roadgraph_core::synth::generate_into_opts`).

use numpy::{PyArray1, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use roadgraph_core::synth::{generate_into_opts, BatchMut, SynthParams};

use crate::errors::IntoPyResult;
use crate::pool::in_pool;

fn expect_shape(name: &str, got: &[usize], want: &[usize]) -> PyResult<()> {
    if got != want {
        return Err(PyValueError::new_err(format!("out.{name}: expected shape {want:?}, got {got:?}")));
    }
    Ok(())
}

#[pyfunction]
#[pyo3(signature = (images, nodes, adjacency, num_nodes, seed, offset, size, width, width_jitter,
    border_margin, border_inset, center_jitter, p_branch, extra_exits, zigzag, zigzag_amp,
    curvature, dropout, noise, fresh=false))]
#[allow(clippy::too_many_arguments)]
fn synth_generate_into(
    py: Python<'_>,
    images: &Bound<'_, PyArray3<u8>>,
    nodes: &Bound<'_, PyArray3<f32>>,
    adjacency: &Bound<'_, PyArray3<bool>>,
    num_nodes: &Bound<'_, PyArray1<i64>>,
    seed: u64,
    offset: u64,
    size: usize,
    width: f32,
    width_jitter: f32,
    border_margin: f32,
    border_inset: f32,
    center_jitter: f32,
    p_branch: f32,
    extra_exits: usize,
    zigzag: usize,
    zigzag_amp: f32,
    curvature: f32,
    dropout: f32,
    noise: f32,
    fresh: bool,
) -> PyResult<()> {
    let p = SynthParams {
        size,
        width,
        width_jitter,
        border_margin,
        border_inset,
        center_jitter,
        p_branch,
        extra_exits,
        zigzag,
        zigzag_amp,
        curvature,
        dropout,
        noise,
    };
    p.validate().py()?;
    let n = num_nodes.len();
    let k = p.max_nodes();
    expect_shape("images", images.shape(), &[n, size, size])?;
    expect_shape("nodes", nodes.shape(), &[n, k, 2])?;
    expect_shape("adjacency", adjacency.shape(), &[n, k, k])?;
    let mut im = images.try_readwrite().map_err(|e| PyValueError::new_err(format!("out.images: {e}")))?;
    let mut nd = nodes.try_readwrite().map_err(|e| PyValueError::new_err(format!("out.nodes: {e}")))?;
    let mut ad = adjacency.try_readwrite().map_err(|e| PyValueError::new_err(format!("out.adjacency: {e}")))?;
    let mut nn = num_nodes.try_readwrite().map_err(|e| PyValueError::new_err(format!("out.num_nodes: {e}")))?;
    let im = im.as_slice_mut().map_err(|_| PyValueError::new_err("out.images: must be C-contiguous"))?;
    let nd = nd.as_slice_mut().map_err(|_| PyValueError::new_err("out.nodes: must be C-contiguous"))?;
    let ad = ad.as_slice_mut().map_err(|_| PyValueError::new_err("out.adjacency: must be C-contiguous"))?;
    let nn = nn.as_slice_mut().map_err(|_| PyValueError::new_err("out.num_nodes: must be C-contiguous"))?;
    // SAFETY: bool is one byte; the core writes only 0 or 1 into it.
    let ad: &mut [u8] = unsafe { std::slice::from_raw_parts_mut(ad.as_mut_ptr() as *mut u8, ad.len()) };
    py.detach(|| in_pool(|| {
        generate_into_opts(&p, seed, offset, true, fresh, BatchMut { images: im, nodes: nd, adjacency: ad, num_nodes: nn })
    }))
    .py()
}

/// `K` (padded node count) for the given extension parameters.
#[pyfunction]
fn synth_max_nodes(extra_exits: usize, zigzag: usize) -> usize {
    SynthParams { extra_exits, zigzag, ..Default::default() }.max_nodes()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(synth_generate_into, m)?)?;
    m.add_function(wrap_pyfunction!(synth_max_nodes, m)?)?;
    Ok(())
}
