//! Training runs, the built-in maps, action and state codes, and drawing an
//! environment, for Python.

use glance_core::action::Look;
use glance_core::critic::Rule;
use glance_core::mapview::Canvas;
use glance_core::metrics::{EPISODE_COLUMNS, EpisodeMetrics, MA_WINDOW, moving_average};
use glance_core::readout::{check_rules, rule_table};
use glance_core::setup::Setup;
use glance_core::trainer::{RunResult, Trainer};
use glance_core::world::{Action, Attention, Location, Motor, World, WorldState};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray3};
use pyo3::exceptions::{PyOverflowError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{detached, setup_error};

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(maps, m)?)?;
    m.add_function(wrap_pyfunction!(decode_action, m)?)?;
    m.add_function(wrap_pyfunction!(encode_action, m)?)?;
    m.add_function(wrap_pyfunction!(state_code, m)?)?;
    m.add_function(wrap_pyfunction!(state_index, m)?)?;
    m.add_function(wrap_pyfunction!(default_config_toml, m)?)?;
    m.add_function(wrap_pyfunction!(crate::errors::_panic_for_tests, m)?)?;
    m.add("N_STATES", glance_core::state::N_STATES)?;
    m.add("N_ACTIONS", Action::COUNT)?;
    m.add(
        "MOTORS",
        Motor::ALL.iter().map(|m| m.name()).collect::<Vec<_>>(),
    )?;
    m.add(
        "ATTENTIONS",
        (0..Attention::COUNT)
            .filter_map(Attention::from_index)
            .map(|a| a.name())
            .collect::<Vec<_>>(),
    )?;
    Ok(())
}

/// `(motor, attention)` names of action index `i` (motor × 7 + attention).
#[pyfunction]
fn decode_action(i: &Bound<'_, PyAny>) -> PyResult<(&'static str, &'static str)> {
    let i = crate::args::signed(i, "i")?;
    usize::try_from(i)
        .ok()
        .and_then(Action::from_index)
        .map(|a| (a.motor.name(), a.attention.name()))
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {i} is not an action: actions are 0 to {} (motor × 7 + attention)",
                Action::COUNT - 1
            ))
        })
}

/// The action index of a motor action (`F`, `TR`, `TL`, `N`) and an attention
/// (`FL`, `FF`, `FR`, `L`, `F`, `R`, `N`).
#[pyfunction]
fn encode_action(motor: &str, attention: &str) -> PyResult<usize> {
    let m = Motor::parse(motor).ok_or_else(|| {
        PyValueError::new_err(format!("motor action {motor:?} is not one of F, TR, TL, N"))
    })?;
    let b = Attention::parse(attention).ok_or_else(|| {
        PyValueError::new_err(format!(
            "attention {attention:?} is not one of FL, FF, FR, L, F, R, N"
        ))
    })?;
    Ok(Action {
        motor: m,
        attention: b,
    }
    .index())
}

/// The seven-digit code of a state index, as the paper prints it (`1010002`).
#[pyfunction]
fn state_code(i: &Bound<'_, PyAny>) -> PyResult<String> {
    crate::args::state_code(i, glance_core::state::N_STATES, glance_core::state::format)
}

/// The state index of a seven-digit code.
#[pyfunction]
fn state_index(code: &str) -> PyResult<usize> {
    crate::args::state_index(
        code,
        glance_core::state::parse(code),
        "",
        crate::args::PAPER_STATE,
    )
}

/// The built-in maps: name, description, size, light timing, whether it has
/// road users, a summary and the drawing.
#[pyfunction]
fn maps(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    glance_core::world::builtin_names()
        .map(|name| {
            let map = glance_core::setup::load_map(name).map_err(setup_error)?;
            let d = PyDict::new(py);
            d.set_item("name", name)?;
            d.set_item("description", &map.description)?;
            d.set_item("width", map.width())?;
            d.set_item("height", map.height())?;
            d.set_item("light_flip_p", map.light_flip_p)?;
            d.set_item("road_users", map.cars > 0 || map.pedestrian_p > 0.0)?;
            d.set_item("summary", glance_core::mapview::summary(&map))?;
            d.set_item("text", glance_core::mapview::render_text(&map, false))?;
            Ok(d)
        })
        .collect()
}

/// Every key of the configuration with its default, as TOML (`glance config`);
/// `light_flip_p`, unset by default (the map's own), is left out.
#[pyfunction]
fn default_config_toml() -> String {
    glance_core::config::Config::default().to_toml()
}

/// Episodes between two looks for Ctrl-C.
const SIGNAL_EVERY: usize = 64;

/// Learn with the configuration `config` (any keys of docs/config-reference.md),
/// then evaluate the greedy policy. Returns a dict: `config` (the resolved
/// configuration as TOML), `episodes` (columns of per-episode metrics),
/// `evaluation`, `rules` (the learned rule table as columns), `table2` (which
/// of Table 2's rows the greedy policy matches, as columns), `q` and `visits`
/// (states × actions arrays), `states` and `actions` (their names).
#[pyfunction]
#[pyo3(signature = (config=None, progress=false))]
fn train<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyDict>>,
    progress: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let config = crate::config::from_dict(config, None)?;
    let setup = Setup::new(config).map_err(setup_error)?;
    let run = detached(py, || {
        let bar = if progress {
            indicatif::ProgressBar::new(setup.config.episodes as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        let mut trainer = Trainer::new(&setup).map_err(setup_error)?;
        while !trainer.finished() {
            // Ctrl-C arrives as KeyboardInterrupt; nothing of the run is kept.
            if trainer.done() % SIGNAL_EVERY == 0 {
                Python::attach(|py| py.check_signals())?;
            }
            trainer
                .episode()
                .map_err(|e| PyOverflowError::new_err(e.to_string()))?;
            bar.inc(1);
        }
        bar.finish_and_clear();
        trainer.finish().map_err(setup_error)
    })?;
    run_dict(py, &run, &setup)
}

/// Per-episode columns, named as in `metrics.csv`.
fn episode_columns<'py>(
    py: Python<'py>,
    episodes: &[EpisodeMetrics],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let avg: Vec<f64> = episodes.iter().map(|m| m.avg_reward()).collect();
    let ma = moving_average(&avg, MA_WINDOW);
    let count = |f: fn(&EpisodeMetrics) -> u32| episodes.iter().map(f).collect::<Vec<u32>>();
    for name in EPISODE_COLUMNS.split(',') {
        match name {
            "episode" => d.set_item(
                name,
                (1..=episodes.len() as u64)
                    .collect::<Vec<_>>()
                    .into_pyarray(py),
            )?,
            "avg_reward" => d.set_item(name, avg.clone().into_pyarray(py))?,
            n if n.starts_with("avg_reward_ma") => d.set_item(name, ma.clone().into_pyarray(py))?,
            "total_reward" => d.set_item(
                name,
                episodes
                    .iter()
                    .map(|m| m.total_reward)
                    .collect::<Vec<_>>()
                    .into_pyarray(py),
            )?,
            "off_road" => d.set_item(name, count(|m| m.off_road).into_pyarray(py))?,
            "red_lights" => d.set_item(name, count(|m| m.red_lights).into_pyarray(py))?,
            "signal_entries" => d.set_item(name, count(|m| m.signal_entries).into_pyarray(py))?,
            other => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "internal error: no Python column for metrics column {other}"
                )));
            }
        }
    }
    for i in 0..Attention::COUNT {
        let name = Attention::from_index(i).map_or("?", |a| a.name());
        d.set_item(
            format!("att_{name}"),
            episodes
                .iter()
                .map(|m| m.attention[i])
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
    }
    Ok(d)
}

/// One column: `f` of every item.
fn col<T, U>(items: &[T], f: impl Fn(&T) -> U) -> Vec<U> {
    items.iter().map(f).collect()
}

fn run_dict<'py>(py: Python<'py>, run: &RunResult, setup: &Setup) -> PyResult<Bound<'py, PyDict>> {
    let table2: &[Rule] = &setup.rules;
    let road_users = setup.world.has_road_users();
    let d = PyDict::new(py);
    d.set_item("config", run.config.to_toml())?;
    let episodes = episode_columns(py, &run.episodes)?;
    if road_users {
        let c: Vec<u32> = run.episodes.iter().map(|m| m.collisions).collect();
        episodes.set_item("collisions", c.into_pyarray(py))?;
    }
    d.set_item("episodes", episodes)?;
    let e = PyDict::new(py);
    e.set_item("episodes", run.eval.episodes)?;
    e.set_item("avg_reward", run.eval.avg_reward)?;
    e.set_item("off_road", run.eval.off_road)?;
    e.set_item("red_lights", run.eval.red_lights)?;
    e.set_item("signal_entries", run.eval.signal_entries)?;
    if road_users {
        e.set_item("collisions", run.eval.collisions)?;
    }
    d.set_item("evaluation", e)?;
    if setup.preset().paper_shaped() {
        paper_readout(py, &d, run, table2)?;
    } else {
        sets_readout(py, &d, run, setup)?;
    }
    arrays(py, &d, run, setup)?;
    Ok(d)
}

/// The learned rule table and Table 2's rows, of the paper's states and actions.
fn paper_readout(
    py: Python<'_>,
    d: &Bound<'_, PyDict>,
    run: &RunResult,
    table2: &[Rule],
) -> PyResult<()> {
    let readout = |e: glance_core::readout::NotPaperShaped| PyValueError::new_err(e.to_string());
    let lines = rule_table(&run.q).map_err(readout)?;
    let rules = PyDict::new(py);
    let codes: Vec<String> = lines
        .iter()
        .map(|l| glance_core::state::format(l.state))
        .collect();
    let table2_of = |s: usize| {
        table2
            .iter()
            .find(|r| r.state == s)
            .map_or(String::new(), |r| r.label.clone())
    };
    rules.set_item(
        "table2_rule",
        lines.iter().map(|l| table2_of(l.state)).collect::<Vec<_>>(),
    )?;
    rules.set_item("state", codes)?;
    rules.set_item("action", col(&lines, |l| l.action.to_string()))?;
    rules.set_item("motor", col(&lines, |l| l.action.motor.name()))?;
    rules.set_item("attention", col(&lines, |l| l.action.attention.name()))?;
    rules.set_item("q", col(&lines, |l| l.q).into_pyarray(py))?;
    rules.set_item("visits", col(&lines, |l| l.visits).into_pyarray(py))?;
    d.set_item("rules", rules)?;

    let matches = check_rules(table2, &run.q).map_err(readout)?;
    let t2 = PyDict::new(py);
    t2.set_item("rule", col(table2, |r| r.label.clone()))?;
    t2.set_item(
        "state",
        col(table2, |r| glance_core::state::format(r.state)),
    )?;
    t2.set_item("expected", col(table2, |r| r.action.to_string()))?;
    t2.set_item("visited", col(&matches, |m| m.visited))?;
    t2.set_item("motor_matched", col(&matches, |m| m.motor))?;
    t2.set_item("attention_matched", col(&matches, |m| m.attention))?;
    t2.set_item("matched", col(&matches, |m| m.full()))?;
    d.set_item("table2", t2)?;
    Ok(())
}

/// The learned rule table and the rules' rows of a run whose states or
/// actions are not the paper's (a world with road users, the bottleneck's
/// sets): states and actions as the run prints them (`policy.csv`), the
/// attention a set of cells (`FL+FF`); the rules are the run's (on a world
/// with road users `rules/road-users.toml` unless `rules` names a file).
fn sets_readout(
    py: Python<'_>,
    d: &Bound<'_, PyDict>,
    run: &RunResult,
    setup: &Setup,
) -> PyResult<()> {
    let q = &run.q;
    let decode = |a: usize| setup.decode(a).unwrap_or((Motor::N, Look::NONE));
    let visited: Vec<usize> = (0..q.n_states())
        .filter(|&s| q.state_visits(s) > 0)
        .collect();
    let greedy: Vec<usize> = visited.iter().map(|&s| q.greedy(s)).collect();
    let label_of = |s: usize| {
        setup
            .rules
            .iter()
            .find(|r| r.state == s)
            .map_or(String::new(), |r| r.label.clone())
    };
    let rules = PyDict::new(py);
    rules.set_item("table2_rule", col(&visited, |&s| label_of(s)))?;
    rules.set_item("state", col(&visited, |&s| setup.format_state(s)))?;
    rules.set_item("action", col(&greedy, |&a| setup.format_action(a)))?;
    rules.set_item("motor", col(&greedy, |&a| decode(a).0.name()))?;
    rules.set_item("attention", col(&greedy, |&a| decode(a).1.name()))?;
    let values: Vec<f64> = visited
        .iter()
        .zip(&greedy)
        .map(|(&s, &a)| q.get(s, a))
        .collect();
    rules.set_item("q", values.into_pyarray(py))?;
    let visits: Vec<u64> = visited.iter().map(|&s| q.state_visits(s)).collect();
    rules.set_item("visits", visits.into_pyarray(py))?;
    d.set_item("rules", rules)?;

    let t2 = PyDict::new(py);
    let rows = &setup.rules;
    let chosen = |r: &Rule| decode(q.greedy(r.state.min(q.n_states().saturating_sub(1))));
    let wanted = |r: &Rule| (r.action.motor, Look::attention(r.action.attention));
    let seen = |r: &Rule| r.state < q.n_states() && q.state_visits(r.state) > 0;
    t2.set_item("rule", col(rows, |r| r.label.clone()))?;
    t2.set_item("state", col(rows, |r| setup.format_state(r.state)))?;
    t2.set_item("expected", col(rows, |r| r.action.to_string()))?;
    t2.set_item("visited", col(rows, seen))?;
    t2.set_item(
        "motor_matched",
        col(rows, |r| seen(r) && chosen(r).0 == wanted(r).0),
    )?;
    t2.set_item(
        "attention_matched",
        col(rows, |r| seen(r) && chosen(r).1 == wanted(r).1),
    )?;
    t2.set_item("matched", col(rows, |r| seen(r) && chosen(r) == wanted(r)))?;
    d.set_item("table2", t2)?;
    Ok(())
}

/// The Q-table and its visits as arrays, and the names of their axes.
fn arrays(py: Python<'_>, d: &Bound<'_, PyDict>, run: &RunResult, setup: &Setup) -> PyResult<()> {
    let (ns, na) = (run.q.n_states(), run.q.n_actions());
    let shape = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
    d.set_item(
        "q",
        Array2::from_shape_vec((ns, na), run.q.values().to_vec())
            .map_err(shape)?
            .into_pyarray(py),
    )?;
    d.set_item(
        "visits",
        Array2::from_shape_vec((ns, na), run.q.all_visits().to_vec())
            .map_err(shape)?
            .into_pyarray(py),
    )?;
    d.set_item(
        "states",
        (0..ns).map(|s| setup.format_state(s)).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "actions",
        (0..na).map(|a| setup.format_action(a)).collect::<Vec<_>>(),
    )?;
    Ok(())
}

/// The world as text: the map, the agent as an arrow, its field of view on a
/// blue ground and the attended cells on a yellow one, other cars as `c` and
/// pedestrians as `p` (on a world with road users), then `status`.
pub fn ansi(world: &World, ws: &WorldState, attention: Look, status: &str) -> String {
    let text = glance_core::mapview::render_text(world.map(), false);
    let (pos, heading) = world.pose(ws.pose);
    let fov: Vec<(i32, i32)> = Location::ALL
        .iter()
        .map(|&l| world.cell_at(ws.pose, l))
        .collect();
    let attended: Vec<(i32, i32)> = attention
        .locations()
        .map(|l| world.cell_at(ws.pose, l))
        .collect();
    let cars: Vec<(i32, i32)> = world.car_poses(ws).map(|(p, _)| p).collect();
    let pedestrians: Vec<(i32, i32)> = world.pedestrian_cells(ws).collect();
    let mut out = String::new();
    for (r, line) in text.lines().enumerate() {
        for (c, ch) in line.chars().enumerate() {
            let cell = (r as i32, c as i32);
            let ch = if cars.contains(&cell) {
                'c'
            } else if pedestrians.contains(&cell) {
                'p'
            } else {
                ch
            };
            let (ground, shown) = if cell == pos {
                ("\x1b[1;31m", heading_arrow(heading))
            } else if attended.contains(&cell) {
                ("\x1b[30;43m", ch)
            } else if fov.contains(&cell) {
                ("\x1b[37;44m", ch)
            } else {
                ("", ch)
            };
            if ground.is_empty() {
                out.push(shown);
            } else {
                out.push_str(ground);
                out.push(shown);
                out.push_str("\x1b[0m");
            }
        }
        out.push('\n');
    }
    out.push_str(status);
    out.push_str(&format!(
        "  heading {}  attended {}\n",
        heading.name(),
        attention.name()
    ));
    out
}

fn heading_arrow(h: glance_core::world::Heading) -> char {
    match h {
        glance_core::world::Heading::N => '^',
        glance_core::world::Heading::E => '>',
        glance_core::world::Heading::S => 'v',
        glance_core::world::Heading::W => '<',
    }
}

/// The world drawn top-down as an RGB array (height × width × 3) by `canvas`
/// (the map drawn once): the visual sensor's tiles, the lights in their
/// phases, the agent, its field of view and the attended cell.
pub fn rgb<'py>(
    py: Python<'py>,
    canvas: &Canvas,
    world: &World,
    ws: &WorldState,
    attention: Look,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let img = canvas.frame(world, ws, attention);
    let (w, h) = (img.width() as usize, img.height() as usize);
    Array3::from_shape_vec((h, w, 3), img.into_raw())
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
