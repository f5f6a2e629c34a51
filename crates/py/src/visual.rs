//! One environment seen through the visual loop (SPEC §8): the core of
//! `glance/DriveVisual-v0`. Each step renders the six FOV cells, and the
//! observation is what the bottleneck lets through: the area of interest the
//! attention selected (pixels) and the GIST of the whole image.
//!
//! On a world with road users (cars, pedestrians) the sensor renders them
//! too, the classifiers learn them, and the perceived state is the road-user
//! state of one attended cell ([`glance_core::perception::RoadView`], k = 1),
//! with the sets of one cell as actions ([`SetActions`]: the paper's 28): the
//! preset `glance train --world visual` runs there ([`glance_core::setup::Preset::VisualRoads`]).

use std::sync::{Arc, Mutex, Weak};

use glance_core::action::{Look, PaperActions, SetActions, Sight};
use glance_core::env::{Env, Transition};
use glance_core::perception::visual::{AttentionMode, Classifiers, Visual, VisualParams};
use glance_core::perception::{Perception, PerceptionState};
use glance_core::setup::{Rng, STREAM_WORLD, Setup, stream};
use glance_core::world::{Action, World, WorldState};
use glance_vision::recognise::{AttendParams, attend_bottom_up, attend_top_down};
use glance_vision::rng::mix;
use glance_vision::saliency::Analysis;
use glance_vision::{Image, Rect, gist};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use crate::args;
use crate::errors::{detached, setup_error};
use crate::saved;

/// The classifiers trained in this process, by parameters and seed, while
/// an environment holds them: a copy or an unpickled environment in the same
/// process shares them instead of training them again.
static TRAINED: Mutex<Vec<(String, Weak<Classifiers>)>> = Mutex::new(Vec::new());

/// The classifiers of `vp` trained from `seed`: those already trained in this
/// process, or newly trained.
fn classifiers(vp: &VisualParams, seed: u64) -> PyResult<Arc<Classifiers>> {
    let key = format!("{vp:?} {seed}");
    let cached = || -> Option<Arc<Classifiers>> {
        let mut trained = TRAINED.lock().ok()?;
        trained.retain(|(_, w)| w.strong_count() > 0);
        trained
            .iter()
            .find(|(k, _)| *k == key)
            .and_then(|(_, w)| w.upgrade())
    };
    if let Some(c) = cached() {
        return Ok(c);
    }
    let c =
        Arc::new(Classifiers::train(vp, seed).map_err(|e| PyValueError::new_err(e.to_string()))?);
    if let Ok(mut trained) = TRAINED.lock() {
        trained.push((key, Arc::downgrade(&c)));
    }
    Ok(c)
}

/// The visual environment of a paper map (its 28 actions), or of a world
/// with road users (the sets of one cell: the same 28 actions, the road-user
/// states). Boxed: the pipeline's buffers are large.
enum VisualEnv<'a> {
    Paper(Box<Env<'a, Visual, PaperActions, Rng>>),
    Roads(Box<Env<'a, Visual, SetActions, Rng>>),
}

/// Forward a call to the environment inside, whatever its preset.
macro_rules! each {
    ($env:expr, $e:ident => $body:expr) => {
        match $env {
            VisualEnv::Paper($e) => $body,
            VisualEnv::Roads($e) => $body,
        }
    };
}

impl<'a> VisualEnv<'a> {
    /// The environment of `setup`'s world seen through `perception`, its
    /// world drawn from `rng`.
    fn new(setup: &'a Setup, perception: Visual, rng: Rng) -> VisualEnv<'a> {
        if setup.world.has_road_users() {
            VisualEnv::Roads(Box::new(Env::new(
                &setup.world,
                perception,
                SetActions::new(Sight::Cells(1)),
                &setup.critic,
                rng,
            )))
        } else {
            VisualEnv::Paper(Box::new(Env::new(
                &setup.world,
                perception,
                PaperActions,
                &setup.critic,
                rng,
            )))
        }
    }

    fn perception(&self) -> &Visual {
        each!(self, e => e.perception())
    }

    fn perception_mut(&mut self) -> &mut Visual {
        each!(self, e => e.perception_mut())
    }

    fn restore(&mut self, ws: WorldState, look: Look) -> usize {
        each!(self, e => e.restore(ws, look))
    }

    fn reset(&mut self) -> usize {
        each!(self, e => e.reset())
    }

    fn step(&mut self, action: usize) -> Transition {
        each!(self, e => e.step(action))
    }

    fn state(&self) -> usize {
        each!(self, e => e.state())
    }

    fn rng(&self) -> &Rng {
        each!(self, e => e.rng())
    }

    fn world(&self) -> &'a World {
        each!(self, e => e.world())
    }

    fn world_state(&self) -> &WorldState {
        each!(self, e => e.world_state())
    }
}

self_cell::self_cell!(
    struct Cell {
        owner: Setup,
        #[covariant]
        dependent: VisualEnv,
    }
);

/// What the bottleneck let through at the last percept.
struct Percept {
    /// The AOI's pixels (`aoi × aoi × 3`; zeros when nothing was attended).
    fovea: Vec<u8>,
    /// The GIST vector of the whole image.
    periphery: Vec<f32>,
    /// The whole field-of-view image (`height × width × 3`).
    image: Vec<u8>,
}

/// What `step` returns: observation, reward, truncated, the whole image, info.
type Step<'py> = (
    Bound<'py, PyDict>,
    f64,
    bool,
    Bound<'py, PyArray3<u8>>,
    Bound<'py, PyDict>,
);

/// One visual environment.
#[pyclass(module = "glance_rl._core")]
pub struct DriveVisual {
    cell: Cell,
    /// The map drawn once, on the first `rgb`.
    canvas: std::sync::OnceLock<glance_core::mapview::Canvas>,
    vp: VisualParams,
    classifiers: Arc<Classifiers>,
    attend: AttendParams,
    steps: u64,
    attention: Look,
    /// What the perception carried before the last percept (to perceive it
    /// again in a copy).
    before: PerceptionState,
    train_images: usize,
    classifier_seed: u64,
}

/// The visual parameters of an environment (`road_users`: of a world with
/// road users).
fn params(bottom_up: bool, train_images: usize, road_users: bool) -> VisualParams {
    VisualParams {
        mode: if bottom_up {
            AttentionMode::BottomUp
        } else {
            AttentionMode::TopDown
        },
        train_images,
        road_users,
        ..VisualParams::default()
    }
}

impl DriveVisual {
    /// A visual environment of a checked configuration; `lane` restores a saved one.
    fn build(
        config: glance_core::config::Config,
        bottom_up: bool,
        train_images: usize,
        classifier_seed: u64,
        restore: Option<(&saved::Lane, &PerceptionState, &str)>,
    ) -> PyResult<DriveVisual> {
        let setup = Setup::new(config).map_err(setup_error)?;
        crate::drive::visual_percepts(&setup)?;
        let vp = params(bottom_up, train_images, setup.world.has_road_users());
        let classifiers = classifiers(&vp, classifier_seed)?;
        let perception = Visual::new(vp, classifiers.clone(), 0)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut before = perception.save();
        let (rng, steps, attention) = match restore {
            Some((lane, _, _)) => (lane.rng.clone(), lane.steps, lane.look()),
            None => (stream(setup.config.seed, STREAM_WORLD), 0, Look::NONE),
        };
        let cell = Cell::try_new(setup, |s| -> PyResult<VisualEnv<'_>> {
            let mut env = VisualEnv::new(s, perception, rng);
            if let Some((lane, saved_before, map_text)) = restore {
                saved::check(&s.world, map_text, &lane.world)?;
                env.perception_mut()
                    .restore(saved_before)
                    .map_err(PyValueError::new_err)?;
                if env.restore(lane.world.clone(), lane.look()) != lane.state {
                    return Err(PyValueError::new_err(
                        "the saved environment perceives another state than it saved",
                    ));
                }
                before = saved_before.clone();
            }
            Ok(env)
        })?;
        Ok(DriveVisual {
            cell,
            canvas: std::sync::OnceLock::new(),
            attend: vp.attend(),
            vp,
            classifiers,
            steps,
            attention,
            before,
            train_images,
            classifier_seed,
        })
    }

    fn save(&self) -> saved::Visual {
        let setup = self.cell.borrow_owner();
        let env = self.cell.borrow_dependent();
        saved::Visual {
            version: saved::VERSION,
            kind: "DriveVisual".into(),
            config: setup.config.clone(),
            map_text: saved::map_text(&setup.world),
            bottom_up: self.vp.mode == AttentionMode::BottomUp,
            train_images: self.train_images,
            classifier_seed: self.classifier_seed,
            lane: saved::Lane {
                rng: env.rng().clone(),
                world: env.world_state().clone(),
                look: self.attention.0,
                state: env.state(),
                steps: self.steps,
                pending_reset: false,
            },
            before: self.before.clone(),
        }
    }

    fn restore(s: saved::Visual) -> PyResult<DriveVisual> {
        DriveVisual::build(
            s.config,
            s.bottom_up,
            s.train_images,
            s.classifier_seed,
            Some((&s.lane, &s.before, &s.map_text)),
        )
    }

    /// The image just perceived, what the AOI of `attention` holds, and its GIST.
    fn percept(&self) -> Result<Percept, String> {
        // The analysis the pipeline made of this frame when it perceived it.
        let perception = self.cell.borrow_dependent().perception();
        let (img, a): (&Image, &Analysis) = (perception.image(), perception.analysis());
        let side = self.attend.aoi;
        let mut fovea = vec![0u8; side * side * 3];
        if let Some(loc) = self.attention.first() {
            let (_, r) = match self.vp.mode {
                AttentionMode::TopDown => attend_top_down(a, loc as usize, &self.attend),
                AttentionMode::BottomUp => attend_bottom_up(a, &self.attend),
            };
            crop(img, r, side, &mut fovea);
        }
        Ok(Percept {
            fovea,
            periphery: gist::gist(a),
            image: img.to_rgb8(),
        })
    }

    /// The printed form of state `s` (`1010002`; `1010002@FR` on a world
    /// with road users).
    fn format(&self, s: usize) -> String {
        self.cell.borrow_dependent().perception().format(s)
    }

    fn output<'py>(
        &self,
        py: Python<'py>,
        percept: Percept,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArray3<u8>>)> {
        let side = self.attend.aoi;
        let (w, h) = self.vp.render.size();
        let shape = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
        let obs = PyDict::new(py);
        obs.set_item(
            "fovea",
            Array3::from_shape_vec((side, side, 3), percept.fovea)
                .map_err(shape)?
                .into_pyarray(py),
        )?;
        obs.set_item("periphery", PyArray1::from_vec(py, percept.periphery))?;
        let image = Array3::from_shape_vec((h, w, 3), percept.image)
            .map_err(shape)?
            .into_pyarray(py);
        Ok((obs, image))
    }
}

/// Copy the `side × side` window `r` of `img` into `out` (the part inside the image).
fn crop(img: &Image, r: Rect, side: usize, out: &mut [u8]) {
    let rgb = img.to_rgb8();
    for y in 0..side.min(r.y1.saturating_sub(r.y0)) {
        for x in 0..side.min(r.x1.saturating_sub(r.x0)) {
            let (sx, sy) = (r.x0 + x, r.y0 + y);
            if sx < img.width && sy < img.height {
                let s = (sy * img.width + sx) * 3;
                let d = (y * side + x) * 3;
                out[d..d + 3].copy_from_slice(&rgb[s..s + 3]);
            }
        }
    }
}

#[pymethods]
impl DriveVisual {
    /// A visual environment of `config` (environment keys only). The
    /// recogniser and layout classifiers are trained first on
    /// `train_images` rendered scenes, from `classifier_seed`.
    #[new]
    #[pyo3(signature = (config=None, bottom_up=false, train_images=None, classifier_seed=None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyDict>>,
        bottom_up: bool,
        train_images: Option<&Bound<'_, PyAny>>,
        classifier_seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<DriveVisual> {
        let config = crate::config::from_dict(
            config,
            Some(("glance/DriveVisual-v0", &crate::config::ENV_KEYS)),
        )?;
        let train_images = match train_images {
            None => VisualParams::default().train_images,
            Some(n) => {
                args::positive(n, "train_images", "the classifiers need at least one image")?
            }
        };
        glance_core::limits::count(
            "train_images =",
            train_images,
            glance_core::config::MAX_TRAIN_IMAGES,
        )
        .map_err(|e| PyValueError::new_err(e.0))?;
        let classifier_seed = match classifier_seed {
            None => 1,
            Some(s) => args::seed(s, "classifier_seed")?,
        };
        detached(py, || {
            DriveVisual::build(config, bottom_up, train_images, classifier_seed, None)
        })
    }

    /// The whole state as bytes (`pickle`, `copy`): the configuration, the
    /// classifiers' parameters and seed (they are trained again, or shared
    /// within a process), the random streams, the world state and the look.
    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &saved::encode(&self.save())?))
    }

    /// The environment `state` (from `__getstate__`) describes.
    #[classmethod]
    fn _from_state(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        state: &[u8],
    ) -> PyResult<DriveVisual> {
        let s: saved::Visual = saved::decode(state, "DriveVisual")?;
        detached(py, || DriveVisual::restore(s))
    }

    /// Pickling: rebuilt by `DriveVisual._from_state` from `__getstate__`'s bytes.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let state = slf.borrow().__getstate__(py)?;
        let from = slf.get_type().getattr("_from_state")?;
        PyTuple::new(py, [from, PyTuple::new(py, [state])?.into_any()])
    }

    /// An independent copy that continues identically (sharing the classifiers).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<DriveVisual> {
        let s = self.save();
        detached(py, || DriveVisual::restore(s))
    }

    fn __copy__(&self, py: Python<'_>) -> PyResult<DriveVisual> {
        self.__deepcopy__(py, &py.None().into_bound(py))
    }

    /// The resolved configuration as TOML.
    #[getter]
    fn config_toml(&self) -> String {
        self.cell.borrow_owner().config.to_toml()
    }

    /// Scenes the classifiers were trained on.
    #[getter]
    fn train_images(&self) -> usize {
        self.train_images
    }

    /// The seed the classifiers were trained from.
    #[getter]
    fn classifier_seed(&self) -> u64 {
        self.classifier_seed
    }

    /// The agent's pose: (row, column, heading name).
    fn pose(&self) -> (i32, i32, &'static str) {
        let env = self.cell.borrow_dependent();
        let ((r, c), h) = env.world().pose(env.world_state().pose);
        (r, c, h.name())
    }

    /// Side of the fovea (the AOI window), in pixels.
    #[getter]
    fn fovea_side(&self) -> usize {
        self.attend.aoi
    }

    /// (height, width) of the field-of-view image.
    #[getter]
    fn image_shape(&self) -> (usize, usize) {
        let (w, h) = self.vp.render.size();
        (h, w)
    }

    /// Length of the GIST vector.
    #[getter]
    fn periphery_len(&self) -> usize {
        gist::LEN
    }

    /// Whether the world has road users (cars, pedestrians): then they are
    /// rendered and the state is the road-user state of one attended cell.
    #[getter]
    fn road_users(&self) -> bool {
        self.cell.borrow_owner().world.has_road_users()
    }

    /// Number of states (state indices are 0 to `n_states - 1`).
    #[getter]
    fn n_states(&self) -> usize {
        self.cell.borrow_dependent().perception().n_states()
    }

    /// The printed form of a state index, as `glance train` writes states:
    /// `1010002` on a paper map, `1010002@FR` on a world with road users.
    fn state_code(&self, i: &Bound<'_, PyAny>) -> PyResult<String> {
        args::state_code(i, self.n_states(), |s| self.format(s))
    }

    /// The state index of a printed state ([`DriveVisual::state_code`]).
    fn state_index(&self, code: &str) -> PyResult<usize> {
        let form = if self.road_users() {
            args::ROAD_STATE
        } else {
            args::PAPER_STATE
        };
        let parsed = self.cell.borrow_dependent().perception().parse(code);
        args::state_index(code, parsed, " of the visual environment", form)
    }

    /// Steps per episode.
    #[getter]
    fn episode_steps(&self) -> usize {
        self.cell.borrow_owner().config.episode_steps
    }

    /// Start an episode; `seed` restarts the world's and the frames' random
    /// streams. Returns `(obs, image, state_index)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArray3<u8>>, usize)> {
        let seed = seed.map(|s| args::seed(s, "seed")).transpose()?;
        let (vp, classifiers) = (self.vp, self.classifiers.clone());
        let (percept, state) = detached(py, || {
            if let Some(seed) = seed {
                let perception = Visual::new(vp, classifiers, mix(&[seed, STREAM_WORLD]))
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                self.cell.with_dependent_mut(|s, env| {
                    *env = VisualEnv::new(s, perception, stream(seed, STREAM_WORLD));
                });
            }
            let (before, state) = self
                .cell
                .with_dependent_mut(|_, env| (env.perception().save(), env.reset()));
            self.before = before;
            self.steps = 0;
            self.attention = Look::NONE;
            Ok((self.percept().map_err(PyValueError::new_err)?, state))
        })?;
        let (obs, image) = self.output(py, percept)?;
        Ok((obs, image, state))
    }

    /// Take action `action`. Returns `(obs, reward, truncated, image, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: &Bound<'py, PyAny>) -> PyResult<Step<'py>> {
        let action = args::signed(action, "action")?;
        let a = usize::try_from(action)
            .ok()
            .filter(|&a| a < Action::COUNT)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "action {action} is not an action: actions are 0 to {} (motor × 7 + attention)",
                    Action::COUNT - 1
                ))
            })?;
        let episode_steps = self.episode_steps() as u64;
        let (t, percept) = detached(py, || {
            let (before, t) = self
                .cell
                .with_dependent_mut(|_, env| (env.perception().save(), env.step(a)));
            self.before = before;
            self.steps += 1;
            self.attention = t.look;
            Ok((t, self.percept().map_err(PyValueError::new_err)?))
        })?;
        let (obs, image) = self.output(py, percept)?;
        let info = PyDict::new(py);
        info.set_item("state_index", t.state)?;
        info.set_item("state", self.format(t.state))?;
        info.set_item("off_road", t.outcome.off_road)?;
        info.set_item("red_light", t.outcome.red_light)?;
        info.set_item("signal_entry", t.outcome.signal_entry)?;
        if self.road_users() {
            info.set_item("collision", t.outcome.collision)?;
        }
        Ok((obs, t.reward, self.steps >= episode_steps, image, info))
    }

    /// The world drawn top-down as an RGB image (height × width × 3).
    fn rgb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let env = self.cell.borrow_dependent();
        let canvas = self
            .canvas
            .get_or_init(|| glance_core::mapview::Canvas::new(env.world().map()));
        crate::core::rgb(py, canvas, env.world(), env.world_state(), self.attention)
    }

    /// The world as text (see `Drive.ansi`).
    fn ansi(&self) -> String {
        let env = self.cell.borrow_dependent();
        crate::core::ansi(
            env.world(),
            env.world_state(),
            self.attention,
            &format!(
                "step {}/{}  perceived state {}",
                self.steps,
                self.episode_steps(),
                self.format(env.state())
            ),
        )
    }
}
