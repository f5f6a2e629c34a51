//! A Python dict of configuration keys as a [`Config`]: every key and message
//! is the Rust configuration's (README "Configuration").

use glance_core::config::Config;
use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyString};

/// The keys that shape an environment (world, critic, episode length); the
/// other keys of a configuration are about learning and belong to `glance_rl.train`.
pub const ENV_KEYS: [&str; 18] = [
    "map",
    "critic",
    "rules",
    "episode_steps",
    "light_flip_p",
    "cars",
    "car_red_run_p",
    "pedestrian_p",
    "collision_reward",
    "attention_cells",
    "attention",
    "off_road_reward",
    "wrong_rule_reward",
    "default_reward",
    "move_reward",
    "stop_reward",
    "red_light_reward",
    "attention_reward",
];

/// A Python value as a TOML value: bool, int, float, str or path, NumPy
/// scalars included (an `np.int64` is an integer, an `np.bool_` a bool);
/// `None` means "unset".
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Option<toml::Value>> {
    if v.is_none() {
        return Ok(None);
    }
    if crate::args::is_bool(v) {
        return Ok(Some(toml::Value::Boolean(v.extract()?)));
    }
    if let Some(i) = crate::args::as_int(v) {
        let n: i64 = i.extract().map_err(|_| {
            PyOverflowError::new_err(format!("{key} = {i} is too large: at most {}", i64::MAX))
        })?;
        return Ok(Some(toml::Value::Integer(n)));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(v.extract()?)));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Some(toml::Value::String(v.extract()?)));
    }
    // pathlib.Path and other path-likes.
    if let Ok(path) = v.extract::<std::path::PathBuf>() {
        return Ok(Some(toml::Value::String(path.display().to_string())));
    }
    // NumPy floating scalars other than float64, and other numbers.
    if let Ok(f) = v.extract::<f64>() {
        return Ok(Some(toml::Value::Float(f)));
    }
    Err(PyTypeError::new_err(format!(
        "{key}: a {} is not a configuration value; give a number, a string or a bool",
        v.get_type().name()?
    )))
}

/// Whether `key` is a key of the configuration.
fn is_config_key(key: &str) -> bool {
    // light_flip_p is left out of the table while unset.
    key == "light_flip_p"
        || toml::Table::try_from(Config::default()).is_ok_and(|t| t.contains_key(key))
}

/// The configuration the dict describes, over the defaults. With `only`, keys
/// outside it are refused (`TypeError`, as for an unexpected keyword argument),
/// naming `what` and the keys it takes. Bad values raise `ValueError` with the
/// Rust message.
pub fn from_dict(
    dict: Option<&Bound<'_, PyDict>>,
    only: Option<(&str, &[&str])>,
) -> PyResult<Config> {
    let mut config = Config::default();
    let Some(dict) = dict else {
        return Ok(config);
    };
    for (k, v) in dict.iter() {
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!("configuration keys are strings, not {k}"))
        })?;
        if let Some((what, keys)) = only
            && !keys.contains(&key.as_str())
        {
            let hint = if is_config_key(&key) {
                "a learning key: give it to glance_rl.train"
            } else {
                "not a configuration key"
            };
            return Err(PyTypeError::new_err(format!(
                "{what} got an unexpected keyword `{key}` ({hint}); its keywords are {}",
                keys.join(", ")
            )));
        }
        if let Some(value) = toml_value(&key, &v)? {
            config
                .set_value(&key, value)
                .map_err(|e| PyValueError::new_err(e.0))?;
        }
    }
    config.validate().map_err(|e| PyValueError::new_err(e.0))?;
    Ok(config)
}
