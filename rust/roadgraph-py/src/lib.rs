//! Thin pyo3 binding of roadgraph-core, exposed to Python as `roadgraph._native`.
//!
//! One file per concept; each has `register(m)` adding its functions. This crate only
//! converts numpy arrays <-> core types, maps core errors to Python exceptions
//! (see [`errors`]) and releases the GIL (`py.detach`) around heavy work. Parameter structs
//! cross as dicts over the core's defaults ([`params`]); fresh output arrays are made in one
//! place ([`fresh`]).

use pyo3::prelude::*;

/// `add_functions!(m; f, g, ...)`: register the `#[pyfunction]`s `f, g, ...` on module `m`
/// (each binding file's `register`).
macro_rules! add_functions {
    ($m:expr; $($f:ident),+ $(,)?) => {{
        $($m.add_function(pyo3::wrap_pyfunction!($f, $m)?)?;)+
        Ok(())
    }};
}

/// `slots!(p; F32 a, Usize b, ...)`: the field table `vec![("a", Slot::F32(&mut p.a)), ...]`
/// of a parameter struct (see [`params`]), each field named once; `F32 width_px as width`
/// gives the field another name in Python.
macro_rules! slots {
    ($p:expr; $($kind:ident $field:ident $(as $name:ident)?),+ $(,)?) => {
        vec![$((slots!(@name $field $($name)?), $crate::params::Slot::$kind(&mut $p.$field))),+]
    };
    (@name $field:ident) => { stringify!($field) };
    (@name $field:ident $name:ident) => { stringify!($name) };
}

mod clean;
mod components;
mod corrupt;
mod domain;
mod errors;
mod fresh;
mod graph;
mod input;
mod mapparse;
mod osm;
mod packed;
mod params;
mod parse;
mod pool;
mod raster;
mod synth;
mod thin;
mod tiles;
mod topology;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    pool::init();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    raster::register(m)?;
    synth::register(m)?;
    thin::register(m)?;
    domain::register(m)?;
    clean::register(m)?;
    corrupt::register(m)?;
    components::register(m)?;
    parse::register(m)?;
    topology::register(m)?;
    graph::register(m)?;
    tiles::register(m)?;
    mapparse::register(m)?;
    osm::register(m)?;
    Ok(())
}
