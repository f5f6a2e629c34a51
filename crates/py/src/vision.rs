//! The early visual stage on any RGB image from Python: Itti–Koch saliency
//! with its fixations, and GIST.

use glance_vision::saliency::{Analysis, Bias, Normalization, Params, analyse};
use glance_vision::{Image, gist};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::detached;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(saliency, m)?)?;
    m.add_function(wrap_pyfunction!(gist_vector, m)?)?;
    Ok(())
}

/// An `H × W × 3` `uint8` array as the model's image.
pub fn image_of(array: &PyReadonlyArray3<'_, u8>) -> PyResult<Image> {
    let shape = array.shape();
    if shape[2] != 3 {
        return Err(PyValueError::new_err(format!(
            "the image is {}×{}×{}: give an RGB image, height × width × 3",
            shape[0], shape[1], shape[2]
        )));
    }
    let data: Vec<u8> = array.as_array().iter().copied().collect();
    Image::from_rgb8(shape[1], shape[0], &data).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Analyse `image` with the GIL released; `then` reads what it needs from the analysis.
fn analysed<T: Send>(
    py: Python<'_>,
    image: &PyReadonlyArray3<'_, u8>,
    params: Params,
    then: impl FnOnce(Analysis) -> T + Send,
) -> PyResult<T> {
    let img = image_of(image)?;
    detached(py, move || {
        analyse(&img, &params)
            .map(then)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    })
}

/// The bottom-up saliency of `image` (`H × W × 3`, `uint8`) and its first
/// `fixations` fixations (winner-take-all with inhibition of return).
/// `normalization` is `"max-local"` (Itti's N(·)) or `"iterative"`. Returns a
/// dict: `map` (the saliency map resampled to the image, `H × W`, in [0, 1]),
/// `fixations` (columns `x`, `y`, `value`, `intensity`, `colour`,
/// `orientation`), `level` (the pyramid level of the map) and `note` (a
/// remark on small images, or `None`).
#[pyfunction]
#[pyo3(signature = (image, fixations=None, normalization="max-local"))]
fn saliency<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
    fixations: Option<&Bound<'py, PyAny>>,
    normalization: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let fixations = match fixations {
        None => 5,
        Some(k) => crate::args::count(k, "fixations")?,
    };
    glance_core::limits::at_most("fixations =", fixations, glance_core::limits::MAX_FIXATIONS)
        .map_err(|e| PyValueError::new_err(e.0))?;
    // Each fixation inhibits at least its own pixel: an image has at most as
    // many fixations as pixels.
    let pixels = image.shape()[0].saturating_mul(image.shape()[1]);
    if fixations > pixels {
        return Err(PyValueError::new_err(format!(
            "fixations = {fixations}: an image of {}×{} pixels has at most {pixels}",
            image.shape()[1],
            image.shape()[0]
        )));
    }
    let normalization = match normalization {
        "max-local" => Normalization::MaxLocal,
        "iterative" => Normalization::Iterative { iterations: 5 },
        other => {
            return Err(PyValueError::new_err(format!(
                "normalization {other:?} is not one of max-local, iterative"
            )));
        }
    };
    let params = Params {
        normalization,
        ..Params::default()
    };
    let (map, fix, level, note) = analysed(py, &image, params, |a| {
        let s = a.saliency(&Bias::default());
        (
            s.upsampled(),
            s.fixations(fixations),
            a.scales.saliency_level,
            a.scales.note(),
        )
    })?;
    let d = PyDict::new(py);
    let arr = Array2::from_shape_vec((map.height, map.width), map.data)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("map", arr.into_pyarray(py))?;
    let f = PyDict::new(py);
    f.set_item(
        "x",
        fix.iter().map(|f| f.x).collect::<Vec<_>>().into_pyarray(py),
    )?;
    f.set_item(
        "y",
        fix.iter().map(|f| f.y).collect::<Vec<_>>().into_pyarray(py),
    )?;
    f.set_item(
        "value",
        fix.iter()
            .map(|f| f.value)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    for (k, name) in ["intensity", "colour", "orientation"].iter().enumerate() {
        f.set_item(
            name,
            fix.iter()
                .map(|f| f.contributions[k])
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
    }
    d.set_item("fixations", f)?;
    d.set_item("level", level)?;
    d.set_item("note", note)?;
    Ok(d)
}

/// The GIST vector of `image` (`H × W × 3`, `uint8`): the mean of each of 34
/// feature maps over a 4 × 4 grid, 544 numbers (`glance gist --csv` names them).
#[pyfunction(name = "gist")]
fn gist_vector<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
) -> PyResult<Bound<'py, numpy::PyArray1<f32>>> {
    Ok(analysed(py, &image, Params::default(), |a| gist::gist(&a))?.into_pyarray(py))
}
