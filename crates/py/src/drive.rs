//! N environments of the paper's world, stepped in one call with the GIL
//! released: the core of `glance/Drive-v0` (N = 1) and of its native vector
//! environment.
//!
//! Observation of one environment: seven integers, the occupancy of
//! `FL FF FR L F R` (0 road, 1 building) and the sign index (0 nothing
//! readable, 1 red, 2 green: the paper's digits 9, 2, 3).

use glance_core::action::{Look, PaperActions};
use glance_core::config::Config;
use glance_core::env::Env;
use glance_core::perception::Symbolic;
use glance_core::setup::{Rng, STREAM_WORLD, Setup, stream};
use glance_core::world::{Action, Location};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use crate::args;
use crate::errors::{detached, setup_error};
use crate::saved;

/// Width of one observation.
pub const OBS_LEN: usize = 7;

/// What a batch step returns, one entry (or row) per environment.
struct Batch {
    obs: Vec<i64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    state: Vec<i64>,
    off_road: Vec<bool>,
    red_light: Vec<bool>,
    signal_entry: Vec<bool>,
    collision: Vec<bool>,
}

impl Batch {
    fn new(n: usize) -> Batch {
        Batch {
            obs: vec![0; n * OBS_LEN],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            state: vec![0; n],
            off_road: vec![false; n],
            red_light: vec![false; n],
            signal_entry: vec![false; n],
            collision: vec![false; n],
        }
    }
}

/// One environment and its episode bookkeeping.
struct Lane<'a> {
    env: Env<'a, Symbolic, PaperActions, Rng>,
    /// Steps taken in the current episode.
    steps: u64,
    /// The cells attended at the last step (for drawing).
    attention: Look,
    /// The episode ended at the last step, and the next step resets (when autoresetting).
    pending_reset: bool,
}

type Lanes<'a> = Vec<Lane<'a>>;

self_cell::self_cell!(
    /// The compiled world and critic, and the environments that borrow them.
    struct Cell {
        owner: Setup,
        #[covariant]
        dependent: Lanes,
    }
);

/// The seven observation integers of a state index.
#[inline]
pub fn observation(state: usize) -> [i64; OBS_LEN] {
    let mut out = [0; OBS_LEN];
    for (i, o) in out[..6].iter_mut().enumerate() {
        *o = (state >> (5 - i) & 1) as i64;
    }
    out[6] = (state >> 6) as i64;
    out
}

/// What one step of one environment returned.
#[derive(Default)]
struct Out {
    state: usize,
    reward: f64,
    truncated: bool,
    outcome: glance_core::world::StepOutcome,
}

impl Lane<'_> {
    /// Step, or (next-step autoreset) reset an environment whose episode ended
    /// at the previous step: then the action is ignored and the reward is 0.
    #[inline]
    fn step(&mut self, action: usize, episode_steps: u64, autoreset: bool) -> Out {
        if self.pending_reset {
            self.pending_reset = false;
            self.steps = 0;
            self.attention = Look::NONE;
            return Out {
                state: self.env.reset(),
                ..Out::default()
            };
        }
        let t = self.env.step(action);
        self.steps += 1;
        self.attention = t.look;
        let truncated = self.steps >= episode_steps;
        self.pending_reset = autoreset && truncated;
        Out {
            state: t.state,
            reward: t.reward,
            truncated,
            outcome: t.outcome,
        }
    }
}

/// What `reset` returns: observations (N × 7) and state indices (N).
type Reset<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>);

/// N environments of one configuration, each with its own random stream.
#[pyclass(module = "glance_rl._core")]
pub struct Drive {
    cell: Cell,
    /// The map drawn once, on the first `rgb`.
    canvas: std::sync::OnceLock<glance_core::mapview::Canvas>,
    n: usize,
    autoreset: bool,
    episode_steps: u64,
    /// The environment's name in messages.
    what: String,
}

/// `n` environments of `setup`, or a `ValueError` when there is no memory for
/// them (instead of an abort).
fn lanes(setup: &Setup, n: usize) -> Result<Lanes<'_>, PyErr> {
    let mut lanes = Vec::new();
    lanes.try_reserve_exact(n).map_err(|_| {
        PyValueError::new_err(format!(
            "num_envs = {n}: there is no memory for {n} environments ({} bytes each)",
            std::mem::size_of::<Lane<'_>>()
        ))
    })?;
    lanes.extend((0..n).map(|_| Lane {
        env: setup.env(STREAM_WORLD),
        steps: 0,
        attention: Look::NONE,
        pending_reset: false,
    }));
    Ok(lanes)
}

impl Drive {
    /// The whole state, as `saved::Drive`.
    fn save(&self) -> saved::Drive {
        let setup = self.cell.borrow_owner();
        saved::Drive {
            version: saved::VERSION,
            kind: "Drive".into(),
            config: setup.config.clone(),
            map_text: saved::map_text(&setup.world),
            autoreset: self.autoreset,
            what: self.what.clone(),
            lanes: self
                .cell
                .borrow_dependent()
                .iter()
                .map(|lane| saved::Lane {
                    rng: lane.env.rng().clone(),
                    world: lane.env.world_state().clone(),
                    look: lane.attention.0,
                    state: lane.env.state(),
                    steps: lane.steps,
                    pending_reset: lane.pending_reset,
                })
                .collect(),
        }
    }

    /// The environments a `save` describes.
    fn restore(s: saved::Drive) -> PyResult<Drive> {
        let n = s.lanes.len();
        if n == 0 {
            return Err(PyValueError::new_err("a saved Drive without environments"));
        }
        let setup = Setup::new(s.config).map_err(setup_error)?;
        paper_percepts(&setup, false)?;
        let episode_steps = setup.config.episode_steps as u64;
        let cell = Cell::try_new(setup, |setup| -> PyResult<Lanes<'_>> {
            let mut lanes = Vec::with_capacity(n);
            for l in &s.lanes {
                saved::check(&setup.world, &s.map_text, &l.world)?;
                let mut env = Env::new(
                    &setup.world,
                    Symbolic,
                    PaperActions,
                    &setup.critic,
                    l.rng.clone(),
                );
                if env.restore(l.world.clone(), l.look()) != l.state {
                    return Err(PyValueError::new_err(
                        "the saved environment perceives another state than it saved",
                    ));
                }
                lanes.push(Lane {
                    env,
                    steps: l.steps,
                    attention: l.look(),
                    pending_reset: l.pending_reset,
                });
            }
            Ok(lanes)
        })?;
        Ok(Drive {
            cell,
            canvas: std::sync::OnceLock::new(),
            n,
            autoreset: s.autoreset,
            episode_steps,
            what: s.what,
        })
    }

    /// The resolved configuration.
    pub fn config(&self) -> &Config {
        &self.cell.borrow_owner().config
    }

    fn check_index(&self, i: usize) -> PyResult<()> {
        if i < self.n {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "environment {i} does not exist: there are {}",
                self.n
            )))
        }
    }

    fn lane(&self, i: usize) -> PyResult<&Lane<'_>> {
        self.check_index(i)?;
        Ok(&self.cell.borrow_dependent()[i])
    }
}

#[pymethods]
impl Drive {
    /// `num_envs` environments of the configuration `config` (environment keys
    /// only, see `ENV_KEYS`). With `autoreset`, a step after the end of an
    /// episode resets that environment (Gymnasium's next-step autoreset).
    #[new]
    #[pyo3(signature = (config=None, num_envs=None, autoreset=false, what="glance/Drive-v0"))]
    fn new(
        config: Option<&Bound<'_, PyDict>>,
        num_envs: Option<&Bound<'_, PyAny>>,
        autoreset: bool,
        what: &str,
    ) -> PyResult<Drive> {
        let num_envs = match num_envs {
            None => 1,
            Some(n) => args::positive(n, "num_envs", "give at least one environment")?,
        };
        glance_core::limits::count("num_envs =", num_envs, glance_core::limits::MAX_ENVS)
            .map_err(|e| PyValueError::new_err(e.0))?;
        let config = crate::config::from_dict(config, Some((what, &crate::config::ENV_KEYS)))?;
        let setup = Setup::new(config).map_err(setup_error)?;
        paper_percepts(&setup, false)?;
        let episode_steps = setup.config.episode_steps as u64;
        let cell = Cell::try_new(setup, |s| lanes(s, num_envs))?;
        Ok(Drive {
            cell,
            canvas: std::sync::OnceLock::new(),
            n: num_envs,
            autoreset,
            episode_steps,
            what: what.to_string(),
        })
    }

    /// The whole state as bytes (`pickle`, `copy`): the configuration, and per
    /// environment its random stream, world state and episode bookkeeping.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &saved::encode(&self.save())?))
    }

    /// The environments `state` (from `__getstate__`) describes.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &[u8]) -> PyResult<Drive> {
        let s: saved::Drive = saved::decode(state, "Drive")?;
        detached(py, || Drive::restore(s))
    }

    /// Pickling: rebuilt by `Drive._from_state` from `__getstate__`'s bytes.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let state = slf.borrow().__getstate__(py)?;
        let from = slf.get_type().getattr("_from_state")?;
        PyTuple::new(py, [from, PyTuple::new(py, [state])?.into_any()])
    }

    /// An independent copy that continues identically.
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Drive> {
        let s = self.save();
        detached(py, || Drive::restore(s))
    }

    fn __copy__(&self, py: Python<'_>) -> PyResult<Drive> {
        self.__deepcopy__(py, &py.None().into_bound(py))
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n
    }

    /// Steps per episode (the time limit).
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.episode_steps
    }

    /// The resolved configuration as TOML (as `glance train` writes `config.toml`).
    #[getter]
    fn config_toml(&self) -> String {
        self.config().to_toml()
    }

    /// Start a new episode in every environment. `seeds`, one per environment,
    /// restart each environment's random stream as a training run with that
    /// seed would; without them each stream goes on. Returns the observations
    /// (N × 7) and the state indices (N).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Reset<'py>> {
        let seeds = seeds.map(|s| args::seeds(s, "seed")).transpose()?;
        let n = self.n;
        if let Some(s) = &seeds
            && s.len() != n
        {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} environments: give one seed per environment",
                s.len()
            )));
        }
        let (obs, states) = detached(py, || {
            let mut obs = vec![0i64; n * OBS_LEN];
            let mut states = vec![0i64; n];
            self.cell.with_dependent_mut(|setup, lanes| {
                for (i, lane) in lanes.iter_mut().enumerate() {
                    if let Some(seeds) = &seeds {
                        lane.env = Env::new(
                            &setup.world,
                            Symbolic,
                            PaperActions,
                            &setup.critic,
                            stream(seeds[i], STREAM_WORLD),
                        );
                    }
                    let s = lane.env.reset();
                    (lane.steps, lane.attention, lane.pending_reset) = (0, Look::NONE, false);
                    states[i] = s as i64;
                    obs[i * OBS_LEN..(i + 1) * OBS_LEN].copy_from_slice(&observation(s));
                }
            });
            Ok((obs, states))
        })?;
        let obs = Array2::from_shape_vec((n, OBS_LEN), obs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((obs.into_pyarray(py), states.into_pyarray(py)))
    }

    /// Start a new episode in the environments `indices` only, their random
    /// streams going on (as an unseeded `reset`), and cancel a pending
    /// autoreset there: Stable-Baselines3's same-step reset. Returns their
    /// observations (k × 7) and state indices (k), in the order given.
    fn reset_at<'py>(
        &mut self,
        py: Python<'py>,
        indices: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Reset<'py>> {
        let n = self.n;
        let indices: Vec<usize> = indices
            .as_slice()?
            .iter()
            .map(|&i| {
                usize::try_from(i).ok().filter(|&i| i < n).ok_or_else(|| {
                    PyValueError::new_err(format!("environment {i} does not exist: there are {n}"))
                })
            })
            .collect::<PyResult<_>>()?;
        let k = indices.len();
        let (obs, states) = detached(py, || {
            let mut obs = vec![0i64; k * OBS_LEN];
            let mut states = vec![0i64; k];
            self.cell.with_dependent_mut(|_, lanes| {
                for (j, &i) in indices.iter().enumerate() {
                    let lane = &mut lanes[i];
                    let s = lane.env.reset();
                    (lane.steps, lane.attention, lane.pending_reset) = (0, Look::NONE, false);
                    states[j] = s as i64;
                    obs[j * OBS_LEN..(j + 1) * OBS_LEN].copy_from_slice(&observation(s));
                }
            });
            Ok((obs, states))
        })?;
        let obs = Array2::from_shape_vec((k, OBS_LEN), obs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((obs.into_pyarray(py), states.into_pyarray(py)))
    }

    /// Take one action (index motor × 7 + attention) in every environment.
    /// Returns `(obs, reward, terminated, truncated, info)`, NumPy arrays with
    /// one row per environment, and `info` a dict of arrays: `state_index`,
    /// `off_road`, `red_light`, `signal_entry` and, on a world with road
    /// users, `collision`, each with its `_key` mask.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let n = self.n;
        let actions = actions.as_slice()?;
        if actions.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions for {n} environments: give one action per environment",
                actions.len()
            )));
        }
        if let Some(bad) = actions
            .iter()
            .find(|&&a| !(0..Action::COUNT as i64).contains(&a))
        {
            return Err(PyValueError::new_err(format!(
                "action {bad} is not an action: actions are 0 to {} (motor × 7 + attention)",
                Action::COUNT - 1
            )));
        }
        let actions = actions.to_vec();
        let road_users = self.cell.borrow_owner().world.has_road_users();
        let batch = detached(py, || Ok(self.step_batch(&actions)))?;
        let info = PyDict::new(py);
        let all = PyArray1::from_vec(py, vec![true; n]);
        info.set_item("state_index", batch.state.into_pyarray(py))?;
        info.set_item("_state_index", &all)?;
        let collision = road_users.then_some(("collision", batch.collision));
        for (key, v) in [
            ("off_road", batch.off_road),
            ("red_light", batch.red_light),
            ("signal_entry", batch.signal_entry),
        ]
        .into_iter()
        .chain(collision)
        {
            info.set_item(key, v.into_pyarray(py))?;
            info.set_item(format!("_{key}"), &all)?;
        }
        let obs = Array2::from_shape_vec((n, OBS_LEN), batch.obs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        pyo3::types::PyTuple::new(
            py,
            [
                obs.into_pyarray(py).into_any(),
                batch.reward.into_pyarray(py).into_any(),
                batch.terminated.into_pyarray(py).into_any(),
                batch.truncated.into_pyarray(py).into_any(),
                info.into_any(),
            ],
        )
    }

    /// Environment `i` drawn as text: the map, the agent as an arrow, its field
    /// of view (blue) and the attended cell (yellow), then one status line.
    #[pyo3(signature = (i=None))]
    fn ansi(&self, i: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
        let lane = self.lane(index(i)?)?;
        Ok(crate::core::ansi(
            lane.env.world(),
            lane.env.world_state(),
            lane.attention,
            &format!(
                "step {}/{}  state {}",
                lane.steps,
                self.episode_steps,
                glance_core::state::format(lane.env.state())
            ),
        ))
    }

    /// Environment `i` drawn top-down as an RGB image (height × width × 3).
    #[pyo3(signature = (i=None))]
    fn rgb<'py>(
        &self,
        py: Python<'py>,
        i: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let lane = self.lane(index(i)?)?;
        let world = lane.env.world();
        let canvas = self
            .canvas
            .get_or_init(|| glance_core::mapview::Canvas::new(world.map()));
        crate::core::rgb(py, canvas, world, lane.env.world_state(), lane.attention)
    }

    /// Environment `i`'s pose: (row, column, heading name).
    #[pyo3(signature = (i=None))]
    fn pose(&self, i: Option<&Bound<'_, PyAny>>) -> PyResult<(i32, i32, &'static str)> {
        let env = &self.lane(index(i)?)?.env;
        let ((r, c), h) = env.world().pose(env.world_state().pose);
        Ok((r, c, h.name()))
    }

    /// The cells of environment `i`'s field of view, `FL FF FR L F R`, as (row, column).
    #[pyo3(signature = (i=None))]
    fn field_of_view(&self, i: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<(i32, i32)>> {
        let env = &self.lane(index(i)?)?.env;
        Ok(Location::ALL
            .iter()
            .map(|&loc| env.world().cell_at(env.world_state().pose, loc))
            .collect())
    }
}

/// An environment index argument (0 when not given).
fn index(i: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    i.map_or(Ok(0), |i| args::count(i, "i"))
}

impl Drive {
    fn step_batch(&mut self, actions: &[i64]) -> Batch {
        let (episode_steps, autoreset) = (self.episode_steps, self.autoreset);
        let mut b = Batch::new(actions.len());
        // One thread: splitting a batch across the cores with rayon measured no
        // faster on this 2-core machine (README, Python, Speed).
        self.cell.with_dependent_mut(|_, lanes| {
            for (i, (lane, &a)) in lanes.iter_mut().zip(actions).enumerate() {
                let o = lane.step(a as usize, episode_steps, autoreset);
                b.obs[i * OBS_LEN..(i + 1) * OBS_LEN].copy_from_slice(&observation(o.state));
                b.state[i] = o.state as i64;
                b.reward[i] = o.reward;
                b.truncated[i] = o.truncated;
                b.off_road[i] = o.outcome.off_road;
                b.red_light[i] = o.outcome.red_light;
                b.signal_entry[i] = o.outcome.signal_entry;
                b.collision[i] = o.outcome.collision;
            }
        });
        b
    }
}

/// The Python environments perceive the paper's seven digits. On a map with
/// road users the rule critic's rules are over the road-user states (the
/// attended cell and what is on it), and the visual world draws no cars, so
/// both are refused here rather than run with rewards or images that do not
/// match; the traffic critic's rewards do not depend on the state and run
/// (the cars are then felt through collisions, not seen).
pub(crate) fn paper_percepts(setup: &Setup, visual: bool) -> PyResult<()> {
    use glance_core::config::CriticKind;
    if !setup.world.has_road_users() {
        return Ok(());
    }
    let map = &setup.config.map;
    if visual {
        return Err(PyValueError::new_err(format!(
            "map {map} has road users (cars, pedestrians): the visual environment does not render them; use DriveEnv with critic='traffic', or the command line (glance train --map {map})"
        )));
    }
    if setup.config.critic == CriticKind::Rules {
        return Err(PyValueError::new_err(format!(
            "map {map} has road users: its rules are over the road-user states (the attended cell and what is on it), which the Python environments do not perceive (their observation is the paper's seven digits); use critic='traffic', or the command line (glance train --map {map} --critic rules)"
        )));
    }
    Ok(())
}
