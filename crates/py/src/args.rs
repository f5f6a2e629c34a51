//! Integer arguments from Python, checked once with the parameter's name:
//! Python ints and NumPy integer scalars (anything with `__index__`, as
//! `operator.index` takes it) are accepted, floats and strings are a
//! `TypeError`, a negative value for a count a `ValueError` and a value past
//! the type's range an `OverflowError`, each naming the parameter.

use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt};

/// `v` as a Python int through `__index__`, or `None` for a value that is
/// not an integer (floats, which have no `__index__`, and the rest).
pub fn as_int<'py>(v: &Bound<'py, PyAny>) -> Option<Bound<'py, PyInt>> {
    if v.is_instance_of::<PyFloat>() {
        return None;
    }
    if let Ok(i) = v.cast::<PyInt>() {
        return Some(i.clone());
    }
    let index = v.py().import("operator").ok()?.getattr("index").ok()?;
    index.call1((v,)).ok()?.cast_into::<PyInt>().ok()
}

/// Whether `v` is a bool (Python's or NumPy's).
pub fn is_bool(v: &Bound<'_, PyAny>) -> bool {
    v.is_instance_of::<PyBool>()
        || (v
            .get_type()
            .name()
            .is_ok_and(|n| n.to_string().starts_with("bool"))
            && v.extract::<bool>().is_ok())
}

/// The integer `v` for the parameter `name`, or the `TypeError` naming it.
fn int<'py>(v: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyInt>> {
    if is_bool(v) {
        return Err(PyTypeError::new_err(format!(
            "{name} = {v}: give an integer, not a bool"
        )));
    }
    as_int(v).ok_or_else(|| {
        let kind = v
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        PyTypeError::new_err(format!("{name} = {v}: give an integer, not a {kind}"))
    })
}

/// A non-negative integer argument: a `u64`.
pub fn unsigned(v: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    let i = int(v, name)?;
    if i.lt(0)? {
        return Err(PyValueError::new_err(format!(
            "{name} = {i}: give an integer ≥ 0"
        )));
    }
    i.extract::<u64>().map_err(|_| {
        PyOverflowError::new_err(format!("{name} = {i} is too large: at most {}", u64::MAX))
    })
}

/// A count or index argument: a `usize`.
pub fn count(v: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    let u = unsigned(v, name)?;
    usize::try_from(u).map_err(|_| {
        PyOverflowError::new_err(format!("{name} = {u} is too large: at most {}", usize::MAX))
    })
}

/// A count of at least one.
pub fn positive(v: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<usize> {
    match count(v, name)? {
        0 => Err(PyValueError::new_err(format!("{name} = 0: {what}"))),
        n => Ok(n),
    }
}

/// A signed integer argument (an action or state index, checked by the caller).
pub fn signed(v: &Bound<'_, PyAny>, name: &str) -> PyResult<i64> {
    let i = int(v, name)?;
    i.extract::<i64>().map_err(|_| {
        PyOverflowError::new_err(format!(
            "{name} = {i} is out of range: {} to {}",
            i64::MIN,
            i64::MAX
        ))
    })
}

/// A seed: any integer ≥ 0 below 2⁶⁴.
pub fn seed(v: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    unsigned(v, name)
}

/// One seed per item of a sequence (`seeds[i]` named in errors).
pub fn seeds(v: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<u64>> {
    let mut out = Vec::new();
    for (i, item) in v.try_iter()?.enumerate() {
        out.push(seed(&item?, &format!("{name}[{i}]"))?);
    }
    Ok(out)
}

/// A bool argument: Python's or NumPy's, nothing else.
pub fn flag(v: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
    if is_bool(v) {
        v.extract::<bool>()
    } else {
        Err(PyTypeError::new_err(format!(
            "{name} = {v}: give True or False"
        )))
    }
}

/// A float argument: Python floats and ints, NumPy floating and integer scalars.
pub fn real(v: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if is_bool(v) {
        return Err(PyTypeError::new_err(format!(
            "{name} = {v}: give a number, not a bool"
        )));
    }
    if let Some(i) = as_int(v) {
        return i.extract::<f64>().map_err(|_| {
            PyOverflowError::new_err(format!("{name} = {i} is too large for a float"))
        });
    }
    v.extract::<f64>()
        .map_err(|_| PyTypeError::new_err(format!("{name} = {v}: give a number")))
}

/// What a paper state looks like, for the message of a code that is not one.
pub const PAPER_STATE: &str =
    "six 0/1 occupancy digits (FL FF FR L F R) and a sign digit 9, 2 or 3";
/// What a road-user state looks like, for the same message.
pub const ROAD_STATE: &str = "six 0/1 occupancy digits (FL FF FR L F R), then 9 (nothing attended) or D@LOC per attended cell, D one of 9 2 3 (on a building) or 9 4 5 (on a road)";

/// The state index `i` (the parameter `i`) of `n` states, in its printed
/// form by `format`, or the `ValueError` giving the range.
pub fn state_code(
    i: &Bound<'_, PyAny>,
    n: usize,
    format: impl FnOnce(usize) -> String,
) -> PyResult<String> {
    let i = signed(i, "i")?;
    match usize::try_from(i) {
        Ok(s) if s < n => Ok(format(s)),
        _ => Err(PyValueError::new_err(format!(
            "state {i} is not a state: states are 0 to {}",
            n - 1
        ))),
    }
}

/// The index `parsed` of the printed state `code`, or the `ValueError`
/// saying what a state of `whose` (`""` or `" of …"`) looks like (`form`).
pub fn state_index(code: &str, parsed: Option<usize>, whose: &str, form: &str) -> PyResult<usize> {
    parsed.ok_or_else(|| PyValueError::new_err(format!("{code:?} is not a state{whose}: {form}")))
}
