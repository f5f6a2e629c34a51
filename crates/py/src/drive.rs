//! N environments of the paper's world, stepped in one call with the GIL
//! released: the core of `glance/Drive-v0` (N = 1) and of its native vector
//! environment.
//!
//! Observation of one environment on a paper map: seven integers, the
//! occupancy of `FL FF FR L F R` (0 road, 1 building) and the sign index (0
//! nothing readable, 1 red, 2 green: the paper's digits 9, 2, 3).
//!
//! On a world with road users (cars, pedestrians) the observation is the
//! road-user state of the core ([`RoadView`]): the six occupancy integers,
//! then per attention slot of the sight (k slots for at most k cells) the
//! attended location (0–5 for `FL FF FR L F R`, 6 for an unused slot) and its
//! content (0 nothing, 1 red, 2 green, 3 car, 4 pedestrian: the digits 9, 2,
//! 3, 4, 5); for the oracle the six contents in field-of-view order. The
//! actions are then those of the sight's sets ([`SetActions`]; k = 1: the
//! paper's 28).

use glance_core::action::{Look, MAX_K, PaperActions, SetActions, Sight};
use glance_core::config::Config;
use glance_core::env::{Env, Transition};
use glance_core::perception::{Perception, RoadView, Symbolic};
use glance_core::setup::{Preset, Rng, STREAM_WORLD, Setup, stream};
use glance_core::world::{Content, Location, SignValue, World, WorldState};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use crate::args;
use crate::errors::{detached, setup_error};
use crate::saved;

/// Width of one observation on a paper map.
pub const OBS_LEN: usize = 7;

/// An attention slot the agent did not fill: its location integer.
pub const SLOT_UNUSED: i64 = 6;

/// Values of a content integer: nothing, red, green, car, pedestrian.
pub const CONTENTS: i64 = 5;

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
    fn new(n: usize, width: usize) -> Batch {
        Batch {
            obs: vec![0; n * width],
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

/// One environment of the core: the paper's seven digits and 28 actions, or on
/// a world with road users the road-user state and the sight's sets (the
/// preset `glance train` runs there, [`Preset::Roads`]).
/// The road-user environment is boxed: its perception's tables would make
/// every paper lane (a batch's stride) two and a half times larger.
#[derive(Clone)]
enum Sim<'a> {
    Paper(Env<'a, Symbolic, PaperActions, Rng>),
    Roads(Box<Env<'a, RoadView, SetActions, Rng>>),
}

/// Forward a call to the environment inside, whatever its preset.
macro_rules! each {
    ($sim:expr, $env:ident => $body:expr) => {
        match $sim {
            Sim::Paper($env) => $body,
            Sim::Roads($env) => $body,
        }
    };
}

impl<'a> Sim<'a> {
    /// An environment of `setup`'s preset whose world draws from `rng`.
    fn new(setup: &'a Setup, rng: Rng) -> Sim<'a> {
        match setup.preset() {
            Preset::Roads(sight) => Sim::Roads(Box::new(Env::new(
                &setup.world,
                RoadView::new(sight),
                SetActions::new(sight),
                &setup.critic,
                rng,
            ))),
            _ => Sim::Paper(Env::new(
                &setup.world,
                Symbolic,
                PaperActions,
                &setup.critic,
                rng,
            )),
        }
    }

    #[inline]
    fn reset(&mut self) -> usize {
        each!(self, e => e.reset())
    }

    #[inline(always)]
    fn step(&mut self, action: usize) -> Transition {
        each!(self, e => e.step(action))
    }

    fn restore(&mut self, ws: WorldState, look: Look) -> usize {
        each!(self, e => e.restore(ws, look))
    }

    fn state(&self) -> usize {
        each!(self, e => e.state())
    }

    fn world_state(&self) -> &WorldState {
        each!(self, e => e.world_state())
    }

    fn world(&self) -> &'a World {
        each!(self, e => e.world())
    }

    fn rng(&self) -> &Rng {
        each!(self, e => e.rng())
    }
}

/// What an observation is made of: the paper's seven digits, or the road-user
/// state of a sight (module doc).
#[derive(Clone, Debug)]
enum Layout {
    Paper,
    /// The sight, and the observation of every state index (`width` integers
    /// each), shared by every environment of that sight in the process.
    Roads(Sight, &'static [u8]),
}

/// The road-user observations of every state, per sight (k = 0 … 6, then the
/// oracle), made on first use: a table lookup per step instead of decoding the
/// state (at most 4.7 MB, for k = 6).
static ROAD_TABLES: [std::sync::OnceLock<Vec<u8>>; MAX_K + 2] =
    [const { std::sync::OnceLock::new() }; MAX_K + 2];

/// Integers per road-user observation of `sight`.
fn road_width(sight: Sight) -> usize {
    match sight {
        Sight::Oracle => 6 + MAX_K,
        Sight::Cells(k) => 6 + 2 * k,
    }
}

/// The observation table of `sight` ([`ROAD_TABLES`]).
fn road_table(sight: Sight) -> &'static [u8] {
    let slot = match sight {
        Sight::Cells(k) => k.min(MAX_K),
        Sight::Oracle => MAX_K + 1,
    };
    ROAD_TABLES[slot].get_or_init(|| {
        let view = RoadView::new(sight);
        let w = road_width(sight);
        let mut row = vec![0i64; w];
        let mut out = Vec::with_capacity(view.n_states() * w);
        for s in 0..view.n_states() {
            road_observation(&view, s, &mut row);
            // Every integer is below 7.
            out.extend(row.iter().map(|&x| x as u8));
        }
        out
    })
}

impl Layout {
    fn of(setup: &Setup) -> Layout {
        match setup.preset() {
            Preset::Roads(sight) => Layout::Roads(sight, road_table(sight)),
            _ => Layout::Paper,
        }
    }

    /// Integers per observation.
    fn width(&self) -> usize {
        match self {
            Layout::Paper => OBS_LEN,
            Layout::Roads(sight, _) => road_width(*sight),
        }
    }

    /// The number of values of each integer (Gymnasium's `MultiDiscrete` nvec).
    fn nvec(&self) -> Vec<i64> {
        let mut out = vec![2; 6];
        match self {
            Layout::Paper => out.push(3),
            Layout::Roads(sight, _) => match sight {
                Sight::Oracle => out.extend([CONTENTS; MAX_K]),
                Sight::Cells(k) => {
                    for _ in 0..*k {
                        out.extend([SLOT_UNUSED + 1, CONTENTS]);
                    }
                }
            },
        }
        out
    }

    /// The observation of state index `state` into `out` (`width()` integers).
    #[inline]
    fn write(&self, state: usize, out: &mut [i64]) {
        match self {
            Layout::Paper => out.copy_from_slice(&observation(state)),
            Layout::Roads(_, table) => {
                let w = out.len();
                match table.get(state * w..(state + 1) * w) {
                    Some(row) => {
                        for (o, &x) in out.iter_mut().zip(row) {
                            *o = x as i64;
                        }
                    }
                    None => out.fill(0),
                }
            }
        }
    }
}

/// The content integer of what is on an attended cell.
fn content_index(c: Content) -> i64 {
    match c {
        Content::Nothing => 0,
        Content::Sign(SignValue::Red) => 1,
        Content::Sign(SignValue::Green) => 2,
        Content::Car => 3,
        Content::Pedestrian => 4,
    }
}

/// The road-user observation of a state index (module doc).
fn road_observation(view: &RoadView, state: usize, out: &mut [i64]) {
    out.fill(0);
    let Some((occ, look, contents)) = view.decode(state) else {
        return;
    };
    for (i, o) in out[..6].iter_mut().enumerate() {
        *o = (occ >> (5 - i) & 1) as i64;
    }
    let slots = &mut out[6..];
    if view.sight() == Sight::Oracle {
        for (o, c) in slots.iter_mut().zip(&contents) {
            *o = content_index(*c);
        }
        return;
    }
    for pair in slots.chunks_exact_mut(2) {
        pair[0] = SLOT_UNUSED;
    }
    for (pair, (loc, c)) in slots
        .chunks_exact_mut(2)
        .zip(look.locations().zip(&contents))
    {
        pair[0] = loc as i64;
        pair[1] = content_index(*c);
    }
}

/// One environment and its episode bookkeeping.
struct Lane<'a> {
    env: Sim<'a>,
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

/// What `reset` returns: observations (N × the observation width: 7 on a
/// paper map) and state indices (N).
type Reset<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>);

/// N environments of one configuration, each with its own random stream.
#[pyclass(module = "glance_rl._core")]
pub struct Drive {
    cell: Cell,
    /// What an observation is made of.
    layout: Layout,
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
        env: Sim::new(setup, stream(setup.config.seed, STREAM_WORLD)),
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
        drive_percepts(&setup)?;
        let episode_steps = setup.config.episode_steps as u64;
        let layout = Layout::of(&setup);
        let cell = Cell::try_new(setup, |setup| -> PyResult<Lanes<'_>> {
            let mut lanes = Vec::with_capacity(n);
            for l in &s.lanes {
                saved::check(&setup.world, &s.map_text, &l.world)?;
                let mut env = Sim::new(setup, l.rng.clone());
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
            layout,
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

    /// How action indices are laid out, for messages.
    fn action_layout(&self) -> String {
        let setup = self.cell.borrow_owner();
        match setup.preset() {
            Preset::Roads(Sight::Cells(1)) | Preset::Paper => "motor × 7 + attention".into(),
            Preset::Roads(Sight::Oracle) => {
                "the four motor actions F TR TL N: the oracle attends every cell".into()
            }
            _ => format!(
                "motor × {} + attention set",
                setup.n_actions() / glance_core::world::Motor::ALL.len()
            ),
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
        drive_percepts(&setup)?;
        let episode_steps = setup.config.episode_steps as u64;
        let layout = Layout::of(&setup);
        let cell = Cell::try_new(setup, |s| lanes(s, num_envs))?;
        Ok(Drive {
            cell,
            layout,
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

    /// Number of actions: 28 (motor × 7 + attention) on a paper map and with
    /// one cell, 4 × the attention sets of the sight otherwise.
    #[getter]
    fn n_actions(&self) -> usize {
        self.cell.borrow_owner().n_actions()
    }

    /// Number of states (state indices are 0 to `n_states - 1`).
    #[getter]
    fn n_states(&self) -> usize {
        self.cell.borrow_owner().n_states()
    }

    /// The values of each observation integer (a `MultiDiscrete`'s nvec).
    #[getter]
    fn observation_nvec(&self) -> Vec<i64> {
        self.layout.nvec()
    }

    /// Whether the world has road users (cars, pedestrians): then the
    /// observation is the road-user state.
    #[getter]
    fn road_users(&self) -> bool {
        self.cell.borrow_owner().world.has_road_users()
    }

    /// The printed form of a state index, as `glance train` writes states
    /// (`policy.csv`, rules files): `1010002` on a paper map, `1010002@FR` on a
    /// world with road users.
    fn state_code(&self, i: &Bound<'_, PyAny>) -> PyResult<String> {
        let setup = self.cell.borrow_owner();
        args::state_code(i, setup.n_states(), |s| setup.format_state(s))
    }

    /// The state index of a printed state ([`Drive::state_code`]).
    fn state_index(&self, code: &str) -> PyResult<usize> {
        let form = if self.road_users() {
            args::ROAD_STATE
        } else {
            args::PAPER_STATE
        };
        let parsed = self.cell.borrow_owner().parse_state(code);
        args::state_index(code, parsed, &format!(" of {}", self.what), form)
    }

    /// The name of action `a`: `F+FR` (motor, then the attended cells, `N`
    /// for none; `F+FL+R` for a set of two).
    fn action_name(&self, a: &Bound<'_, PyAny>) -> PyResult<String> {
        let a = args::signed(a, "a")?;
        let setup = self.cell.borrow_owner();
        match usize::try_from(a) {
            Ok(i) if i < setup.n_actions() => Ok(setup.format_action(i)),
            _ => Err(PyValueError::new_err(format!(
                "action {a} is not an action: actions are 0 to {} ({})",
                setup.n_actions() - 1,
                self.action_layout()
            ))),
        }
    }

    /// The action index of a name ([`Drive::action_name`]).
    fn action_index(&self, name: &str) -> PyResult<usize> {
        self.cell
            .borrow_owner()
            .parse_action(name)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "{name:?} is not an action of {}: a motor action (F, TR, TL, N), `+`, then the attended cells ({})",
                    self.what,
                    self.action_layout()
                ))
            })
    }

    /// Start a new episode in every environment. `seeds`, one per environment,
    /// restart each environment's random stream as a training run with that
    /// seed would; without them each stream goes on. Returns the observations
    /// (N × the observation width) and the state indices (N).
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
        let w = self.layout.width();
        let (obs, states) = detached(py, || {
            let mut obs = vec![0i64; n * w];
            let mut states = vec![0i64; n];
            let layout = &self.layout;
            self.cell.with_dependent_mut(|setup, lanes| {
                for (i, lane) in lanes.iter_mut().enumerate() {
                    if let Some(seeds) = &seeds {
                        lane.env = Sim::new(setup, stream(seeds[i], STREAM_WORLD));
                    }
                    let s = lane.env.reset();
                    (lane.steps, lane.attention, lane.pending_reset) = (0, Look::NONE, false);
                    states[i] = s as i64;
                    layout.write(s, &mut obs[i * w..(i + 1) * w]);
                }
            });
            Ok((obs, states))
        })?;
        let obs = Array2::from_shape_vec((n, w), obs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((obs.into_pyarray(py), states.into_pyarray(py)))
    }

    /// Start a new episode in the environments `indices` only, their random
    /// streams going on (as an unseeded `reset`), and cancel a pending
    /// autoreset there: Stable-Baselines3's same-step reset. Returns their
    /// observations (k × the observation width) and state indices (k), in the order given.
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
        let w = self.layout.width();
        let (obs, states) = detached(py, || {
            let mut obs = vec![0i64; k * w];
            let mut states = vec![0i64; k];
            let layout = &self.layout;
            self.cell.with_dependent_mut(|_, lanes| {
                for (j, &i) in indices.iter().enumerate() {
                    let lane = &mut lanes[i];
                    let s = lane.env.reset();
                    (lane.steps, lane.attention, lane.pending_reset) = (0, Look::NONE, false);
                    states[j] = s as i64;
                    layout.write(s, &mut obs[j * w..(j + 1) * w]);
                }
            });
            Ok((obs, states))
        })?;
        let obs = Array2::from_shape_vec((k, w), obs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((obs.into_pyarray(py), states.into_pyarray(py)))
    }

    /// Take one action (motor × 7 + attention; on a world with road users,
    /// motor × attention sets + set) in every environment.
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
        let n_actions = self.cell.borrow_owner().n_actions();
        if let Some(bad) = actions
            .iter()
            .find(|&&a| !(0..n_actions as i64).contains(&a))
        {
            return Err(PyValueError::new_err(format!(
                "action {bad} is not an action: actions are 0 to {} ({})",
                n_actions - 1,
                self.action_layout()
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
        let obs = Array2::from_shape_vec((n, self.layout.width()), batch.obs)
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
                self.cell.borrow_owner().format_state(lane.env.state())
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
        let w = self.layout.width();
        let mut b = Batch::new(actions.len(), w);
        let layout = &self.layout;
        // One thread: splitting a batch across the cores with rayon measured no
        // faster on this 2-core machine (README, Python, Speed).
        self.cell.with_dependent_mut(|_, lanes| {
            for (i, (lane, &a)) in lanes.iter_mut().zip(actions).enumerate() {
                let o = lane.step(a as usize, episode_steps, autoreset);
                layout.write(o.state, &mut b.obs[i * w..(i + 1) * w]);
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

/// What `Drive` runs: the paper's preset, or on a world with road users the
/// road-user state ([`Preset::Roads`]). The bottleneck's sets on a paper map
/// ([`Preset::Sets`]) and the attention baselines (a learner's restriction,
/// not an environment's) are refused with what to use instead.
fn drive_percepts(setup: &Setup) -> PyResult<()> {
    let config = &setup.config;
    if config.attention.is_forced() {
        return Err(PyValueError::new_err(format!(
            "attention = \"{}\" is a learner's baseline (glance_rl.train, glance train): an environment takes attention = \"learned\" (the agent chooses) or \"oracle\" (every cell in view, no choice)",
            config.attention
        )));
    }
    if let Preset::Sets(sight) = setup.preset() {
        return Err(PyValueError::new_err(format!(
            "{} on map {}: the environments' attention sets are those of worlds with road users (map e, or cars = N); on a map without road users the observation is the paper's seven digits (attention_cells = 1); glance_rl.train and glance train run the bottleneck's sets there",
            match sight {
                Sight::Oracle => "attention = \"oracle\"".to_string(),
                Sight::Cells(k) => format!("attention_cells = {k}"),
            },
            config.map
        )));
    }
    Ok(())
}

/// The visual environment attends one cell (on a world with road users, the
/// road-user state of k = 1, as `glance train --world visual`): another
/// sight is refused.
pub(crate) fn visual_percepts(setup: &Setup) -> PyResult<()> {
    if setup.config.sight() != Sight::Cells(1) {
        return Err(PyValueError::new_err(
            "the visual environment attends one cell: attention_cells = 1 and attention = \"learned\" only (DriveEnv takes the others on worlds with road users)",
        ));
    }
    Ok(())
}
