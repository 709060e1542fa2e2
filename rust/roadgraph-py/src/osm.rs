//! Binding of `roadgraph_core::osm`: reading `.osm.pbf`, ego patches, region rasters.
//!
//! `osm_read(path)` / `osm_read_bytes(data)` return an `OsmNetwork`; its `patches(...)` returns
//! one packed batch as a dict of numpy arrays (images (N, S, S) uint8 0/255; graphs as stacked
//! nodes (M, 2) float32 + node_offsets (N + 1) int64, edges (K, 2) int64 graph-local +
//! edge_offsets (N + 1) int64; labels (N,) uint8; ego (N, 3) float64 lat, lon, heading;
//! widths (N,) float32; tries (N,) uint32) plus rejection counts; `rasterize(...)` returns the
//! whole region (image (H, W) uint8, nodes, edges, and the pixel -> metre transform).

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::osm::{self, Patch, PatchConfig, PatchStats, RegionConfig, RoadNetwork};

use crate::errors::IntoPyResult;
use crate::packed::pack;
use crate::params::{self, Slot};
use crate::pool::in_pool;

/// A drivable road network read from OpenStreetMap, in local metres.
#[pyclass(name = "OsmNetwork", module = "roadgraph._native", frozen)]
pub struct PyOsmNetwork {
    inner: Arc<RoadNetwork>,
}

fn shape_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The binding's one table of the patch settings (`width_px` is `width` in Python).
fn patch_slots(c: &mut PatchConfig) -> Vec<(&'static str, Slot<'_>)> {
    slots!(c; U32 size, F64 extent_m, F32 width_px as width, F32 width_jitter_px as width_jitter, F64 simplify_px,
        F64 merge_px, Range lane_offset_m, F64 heading_jitter_deg, Bool ego_on_service, F64 min_ego_road_m,
        Bool inside_data, U32 max_tries)
}

/// The binding's one table of the region raster settings.
fn raster_slots(c: &mut RegionConfig) -> Vec<(&'static str, Slot<'_>)> {
    slots!(c; F64 mpp, F32 width_px as width, Bool by_class, U32 margin_px, F64 simplify_px, F64 merge_px, U64 max_pixels)
}

/// The patch settings of `patches` and `export_chunk`: `params` over the core's defaults,
/// with `count` checked.
fn patch_config(count: i64, params: Option<&Bound<'_, PyDict>>) -> PyResult<PatchConfig> {
    if count < 1 {
        return Err(PyValueError::new_err(format!("count: must be >= 1, got {count}")));
    }
    let mut cfg = PatchConfig::default();
    params::apply(params, "osm patch", patch_slots(&mut cfg))?;
    Ok(cfg)
}

/// The core's default patch settings (`PatchConfig::default()`), by Python keyword.
#[pyfunction]
fn osm_patch_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    params::to_dict(py, patch_slots(&mut PatchConfig::default()))
}

/// The core's default region raster settings (`RegionConfig::default()`), by Python keyword.
#[pyfunction]
fn osm_raster_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    params::to_dict(py, raster_slots(&mut RegionConfig::default()))
}

/// Per-patch metadata (labels, ego, widths, tries) and the rejection counts, into `d`.
fn set_patch_meta(d: &Bound<'_, PyDict>, ps: &[Patch], st: &PatchStats) -> PyResult<()> {
    let py = d.py();
    let ego: Vec<f64> = ps.iter().flat_map(|p| [p.ego_lat, p.ego_lon, p.heading_deg]).collect();
    d.set_item("labels", Array1::from_vec(ps.iter().map(|p| p.label).collect()).into_pyarray(py))?;
    d.set_item("ego", Array2::from_shape_vec((ps.len(), 3), ego).map_err(shape_err)?.into_pyarray(py))?;
    d.set_item("widths", Array1::from_vec(ps.iter().map(|p| p.width_px).collect()).into_pyarray(py))?;
    d.set_item("tries", Array1::from_vec(ps.iter().map(|p| p.tries).collect()).into_pyarray(py))?;
    let sd = PyDict::new(py);
    sd.set_item("accepted", st.accepted)?;
    sd.set_item("crossing", st.crossing)?;
    sd.set_item("touching", st.touching)?;
    sd.set_item("no_ego", st.no_ego)?;
    sd.set_item("short", st.short)?;
    sd.set_item("outside", st.outside)?;
    d.set_item("rejected", sd)
}

#[pymethods]
impl PyOsmNetwork {
    #[getter]
    fn num_nodes(&self) -> usize {
        self.inner.nodes.len()
    }
    #[getter]
    fn num_edges(&self) -> usize {
        self.inner.edges.len()
    }
    #[getter]
    fn num_ways(&self) -> usize {
        self.inner.ways.len()
    }
    /// Total drivable length, metres.
    #[getter]
    fn total_length_m(&self) -> f64 {
        self.inner.total_length()
    }
    /// Projection centre `(lat0, lon0)` in degrees.
    #[getter]
    fn origin(&self) -> (f64, f64) {
        (self.inner.projection.lat0, self.inner.projection.lon0)
    }
    /// `(x0, y0, x1, y1)` metres.
    #[getter]
    fn bounds_m(&self) -> (f64, f64, f64, f64) {
        let b = self.inner.bounds();
        (b[0], b[1], b[2], b[3])
    }
    /// Node positions (N, 2) float64, metres (x east, y north).
    fn nodes_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let v: Vec<f64> = self.inner.nodes.iter().flat_map(|p| [p[0], p[1]]).collect();
        Ok(Array2::from_shape_vec((self.inner.nodes.len(), 2), v).map_err(shape_err)?.into_pyarray(py))
    }
    /// Node OSM ids (N,) int64.
    fn osm_ids<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<i64>> {
        Array1::from_vec(self.inner.osm_ids.clone()).into_pyarray(py)
    }
    /// Edges (E, 2) int64 and their road class index (E,) uint8 into `CLASSES`.
    #[expect(clippy::type_complexity, reason = "the (edges, classes) pair of arrays Python gets")]
    fn edges<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, numpy::PyArray2<i64>>, Bound<'py, numpy::PyArray1<u8>>)> {
        let e = &self.inner.edges;
        let v: Vec<i64> = e.iter().flat_map(|e| [e.a as i64, e.b as i64]).collect();
        let c: Vec<u8> =
            e.iter().map(|e| osm::RoadClass::ALL.iter().position(|&k| k == e.info.class).unwrap_or(0) as u8).collect();
        Ok((Array2::from_shape_vec((e.len(), 2), v).map_err(shape_err)?.into_pyarray(py), Array1::from_vec(c).into_pyarray(py)))
    }
    /// Local metres (N, 2) -> (lat, lon) degrees (N, 2).
    fn to_latlon<'py>(
        &self,
        py: Python<'py>,
        xy: numpy::PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let a = xy.as_array();
        if a.ncols() != 2 {
            return Err(PyValueError::new_err(format!("xy: expected shape (N, 2), got {:?}", a.shape())));
        }
        let p = self.inner.projection;
        let v: Vec<f64> = a
            .rows()
            .into_iter()
            .flat_map(|r| {
                let (la, lo) = p.inverse(r[0], r[1]);
                [la, lo]
            })
            .collect();
        Ok(Array2::from_shape_vec((a.nrows(), 2), v).map_err(shape_err)?.into_pyarray(py))
    }

    /// Ego patches; `params` overrides fields of `osm_patch_defaults()`; see the module docs
    /// for the returned dict.
    #[pyo3(signature = (count, seed = 0, first = 0, params = None))]
    fn patches<'py>(
        &self,
        py: Python<'py>,
        count: i64,
        seed: u64,
        first: u64,
        params: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let cfg = patch_config(count, params)?;
        let net = self.inner.clone();
        let s = cfg.size as usize;
        let total = (count as usize).checked_mul(s * s).ok_or_else(|| PyValueError::new_err("count: too large"))?;
        let mut images: Vec<u8> = Vec::new();
        images
            .try_reserve_exact(total)
            .map_err(|_| PyValueError::new_err(format!("count: cannot allocate {total} bytes of images")))?;
        images.resize(total, 0);
        let (ps, st) = py.detach(|| in_pool(|| osm::extract_patches_into(&net, &cfg, seed, first, &mut images))).py()?;
        let n = ps.len();
        let (nodes, no, edges, eo) = pack(py, ps.iter().map(|p| &p.graph))?;
        let d = PyDict::new(py);
        d.set_item("images", Array3::from_shape_vec((n, s, s), images).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item("nodes", nodes)?;
        d.set_item("node_offsets", no)?;
        d.set_item("edges", edges)?;
        d.set_item("edge_offsets", eo)?;
        set_patch_meta(&d, &ps, &st)?;
        Ok(d)
    }

    /// Make patches `first .. first + names.len()` (`params` as in `patches`) and write patch
    /// `first + i` as `dir/{names[i]}.png` and `.json` (in parallel, GIL released); returns the
    /// per-patch metadata as in `patches` (without images and graphs).
    #[pyo3(signature = (dir, names, seed = 0, first = 0, params = None))]
    fn export_chunk<'py>(
        &self,
        py: Python<'py>,
        dir: PathBuf,
        names: Vec<String>,
        seed: u64,
        first: u64,
        params: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let count = names.len();
        let cfg = patch_config(count as i64, params)?;
        let size = cfg.size;
        let net = self.inner.clone();
        let (ps, st) = py
            .detach(|| {
                in_pool(|| -> roadgraph_core::Result<_> {
                    let (ps, st) = osm::extract_patches(&net, &cfg, seed, first, count)?;
                    osm::write_patch_files(&dir, &names, &ps, size)?;
                    Ok((ps, st))
                })
            })
            .py()?;
        let d = PyDict::new(py);
        set_patch_meta(&d, &ps, &st)?;
        Ok(d)
    }

    /// The whole region as one map; `params` overrides fields of `osm_raster_defaults()`; see
    /// the module docs.
    #[pyo3(signature = (params = None))]
    fn rasterize<'py>(&self, py: Python<'py>, params: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
        let mut cfg = RegionConfig::default();
        params::apply(params, "osm raster", raster_slots(&mut cfg))?;
        let net = self.inner.clone();
        let r = py.detach(|| in_pool(|| osm::rasterize_region(&net, &cfg))).py()?;
        let d = PyDict::new(py);
        let (w, h) = (r.width as usize, r.height as usize);
        let nodes: Vec<f32> = r.graph.nodes.iter().flat_map(|q| [q[0], q[1]]).collect();
        let edges: Vec<i64> = r.graph.edges.iter().flat_map(|e| [e[0] as i64, e[1] as i64]).collect();
        d.set_item("nodes", Array2::from_shape_vec((r.graph.nodes.len(), 2), nodes).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item("edges", Array2::from_shape_vec((r.graph.edges.len(), 2), edges).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item("image", Array2::from_shape_vec((h, w), r.image).map_err(shape_err)?.into_pyarray(py))?;
        d.set_item("mpp", r.mpp)?;
        d.set_item("x0_m", r.x0_m)?;
        d.set_item("y0_m", r.y0_m)?;
        d.set_item("lat0", r.projection.lat0)?;
        d.set_item("lon0", r.projection.lon0)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "OsmNetwork(num_nodes={}, num_edges={}, length_km={:.1})",
            self.inner.nodes.len(),
            self.inner.edges.len(),
            self.inner.total_length() / 1000.0
        )
    }
}

/// Read the drivable roads of an `.osm.pbf` file.
#[pyfunction]
#[pyo3(signature = (path, minor_service = false))]
fn osm_read(py: Python<'_>, path: PathBuf, minor_service: bool) -> PyResult<PyOsmNetwork> {
    let net = py.detach(|| in_pool(|| osm::read_pbf(&path, minor_service))).py()?;
    Ok(PyOsmNetwork { inner: Arc::new(net) })
}

/// [`osm_read`] on the bytes of a PBF file.
#[pyfunction]
#[pyo3(signature = (data, minor_service = false))]
fn osm_read_bytes(py: Python<'_>, data: pyo3::pybacked::PyBackedBytes, minor_service: bool) -> PyResult<PyOsmNetwork> {
    // PyBackedBytes borrows a `bytes` object's buffer (a `bytearray` is copied once), no
    // per-element extraction.
    let bytes: &[u8] = &data;
    let net = py.detach(|| in_pool(|| osm::read_pbf_bytes(bytes, minor_service))).py()?;
    Ok(PyOsmNetwork { inner: Arc::new(net) })
}

/// Lat/lon -> local metres of a projection centred at (lat0, lon0): (N, 2) -> (N, 2).
#[pyfunction]
fn osm_project<'py>(
    py: Python<'py>,
    lat0: f64,
    lon0: f64,
    latlon: numpy::PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let a = latlon.as_array();
    if a.ncols() != 2 {
        return Err(PyValueError::new_err(format!("latlon: expected shape (N, 2), got {:?}", a.shape())));
    }
    let p = osm::Projection::new(lat0, lon0);
    let v: Vec<f64> = a.rows().into_iter().flat_map(|r| p.forward(r[0], r[1])).collect();
    Ok(Array2::from_shape_vec((a.nrows(), 2), v).map_err(shape_err)?.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOsmNetwork>()?;
    m.add_function(wrap_pyfunction!(osm_read, m)?)?;
    m.add_function(wrap_pyfunction!(osm_read_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(osm_project, m)?)?;
    m.add_function(wrap_pyfunction!(osm_patch_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(osm_raster_defaults, m)?)?;
    m.add("OSM_CLASSES", osm::RoadClass::ALL.iter().map(|c| c.name()).collect::<Vec<_>>())?;
    Ok(())
}
