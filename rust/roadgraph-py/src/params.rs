//! Parameter structs of the core <-> Python dicts `{field name: number}`.
//!
//! The core's `Default` impls (and `CorruptParams::NONE`) are the only copy of every default:
//! each binding exports them as `<concept>_defaults()` (the Python facade's dataclass
//! defaults) and takes `params: dict | None`, overrides of single fields over those defaults.
//! A binding names the fields once, as a table of [`Slot`]s into a struct.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use roadgraph_core::clean::CleanParams;
use roadgraph_core::skeleton::ClassicParams;

use crate::errors::IntoPyResult;

/// One field of a parameter struct, by reference.
pub(crate) enum Slot<'a> {
    F32(&'a mut f32),
    F64(&'a mut f64),
    Usize(&'a mut usize),
    U32(&'a mut u32),
    U64(&'a mut u64),
    Bool(&'a mut bool),
    /// A `(lo, hi)` range, a tuple in Python.
    Range(&'a mut [f64; 2]),
}

/// The shortest decimal that reads back as this f32 (0.3, not 0.30000001192092896).
pub(crate) fn short(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// The fields as a Python dict, in table order.
pub(crate) fn to_dict<'py>(py: Python<'py>, slots: Vec<(&'static str, Slot<'_>)>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, s) in slots {
        match s {
            Slot::F32(v) => d.set_item(k, short(*v))?,
            Slot::F64(v) => d.set_item(k, *v)?,
            Slot::Usize(v) => d.set_item(k, *v)?,
            Slot::U32(v) => d.set_item(k, *v)?,
            Slot::U64(v) => d.set_item(k, *v)?,
            Slot::Bool(v) => d.set_item(k, *v)?,
            Slot::Range(v) => d.set_item(k, (v[0], v[1]))?,
        }
    }
    Ok(d)
}

/// Write the entries of `params` into their slots; an unknown name is a `ValueError` and a
/// value of the wrong type a `TypeError`, both naming it (`what` names the struct).
pub(crate) fn apply(params: Option<&Bound<'_, PyDict>>, what: &str, mut slots: Vec<(&'static str, Slot<'_>)>) -> PyResult<()> {
    let Some(d) = params else { return Ok(()) };
    for (k, v) in d.iter() {
        let k: String = k.extract().map_err(|_| PyTypeError::new_err(format!("{what} params: keys must be str")))?;
        let Some((_, slot)) = slots.iter_mut().find(|(n, _)| *n == k) else {
            let known: Vec<&str> = slots.iter().map(|(n, _)| *n).collect();
            return Err(PyValueError::new_err(format!("params: unknown {what} parameter {k:?} (known: {})", known.join(", "))));
        };
        let number = || PyTypeError::new_err(format!("{k}: expected a number"));
        let count = || PyTypeError::new_err(format!("{k}: expected a non-negative integer"));
        match slot {
            Slot::F32(f) => **f = v.extract().map_err(|_| number())?,
            Slot::F64(f) => **f = v.extract().map_err(|_| number())?,
            Slot::Usize(u) => **u = v.extract().map_err(|_| count())?,
            Slot::U32(u) => **u = v.extract().map_err(|_| count())?,
            Slot::U64(u) => **u = v.extract().map_err(|_| count())?,
            Slot::Bool(b) => **b = v.extract().map_err(|_| PyTypeError::new_err(format!("{k}: expected a bool")))?,
            Slot::Range(r) => {
                let (lo, hi): (f64, f64) =
                    v.extract().map_err(|_| PyTypeError::new_err(format!("{k}: expected a pair of numbers")))?;
                **r = [lo, hi];
            }
        }
    }
    Ok(())
}

/// Slots over `(name, value)` pairs (the core's own field tables, e.g. `CleanParams::fields`).
pub(crate) fn pairs<'a>(kv: &'a mut [(&'static str, f32)]) -> Vec<(&'static str, Slot<'a>)> {
    kv.iter_mut().map(|(k, v)| (*k, Slot::F32(v))).collect()
}

/// The binding's one table of the classic parser's fields.
pub(crate) fn classic_slots(p: &mut ClassicParams) -> Vec<(&'static str, Slot<'_>)> {
    slots!(p; F32 spur_factor, F32 merge_factor, F32 bend_factor, F32 exit_margin, F32 loop_factor,
        F32 min_component, F32 end_retract, F32 junction_reach)
}

/// Classic parser parameters: the core defaults overridden by the entries of `params`.
pub(crate) fn classic_from(params: Option<&Bound<'_, PyDict>>) -> PyResult<ClassicParams> {
    let mut p = ClassicParams::default();
    apply(params, "classic parser", classic_slots(&mut p))?;
    p.validate().py()?;
    Ok(p)
}

/// Cleaning parameters: the core defaults overridden by the entries of `params`
/// (field name -> number); an unknown name or a bad value is an error naming it.
pub(crate) fn clean_from(params: Option<&Bound<'_, PyDict>>) -> PyResult<CleanParams> {
    let mut kv = CleanParams::default().fields();
    apply(params, "cleaning", pairs(&mut kv))?;
    let p = CleanParams::from_fields(&kv).py()?;
    p.validate().py()?;
    Ok(p)
}
