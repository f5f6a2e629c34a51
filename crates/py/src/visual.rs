//! One environment seen through the visual loop (SPEC §8): the core of
//! `glance/DriveVisual-v0`. Each step renders the six FOV cells, and the
//! observation is what the bottleneck lets through: the area of interest the
//! attention selected (pixels) and the GIST of the whole image.

use std::sync::Arc;

use glance_core::action::{Look, PaperActions};
use glance_core::env::Env;
use glance_core::perception::visual::{AttentionMode, Classifiers, Visual, VisualParams};
use glance_core::setup::{Rng, STREAM_WORLD, Setup, stream};
use glance_vision::recognise::{AttendParams, attend_bottom_up, attend_top_down};
use glance_vision::rng::mix;
use glance_vision::saliency::Analysis;
use glance_vision::{Image, Rect, gist};
use glance_world::Action;
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{detached, setup_error};

type VisualEnv<'a> = Env<'a, Visual, PaperActions, Rng>;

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
#[pyclass(module = "glance._core")]
pub struct DriveVisual {
    cell: Cell,
    /// The map drawn once, on the first `rgb`.
    canvas: std::sync::OnceLock<glance_core::mapview::Canvas>,
    vp: VisualParams,
    classifiers: Arc<Classifiers>,
    attend: AttendParams,
    steps: u64,
    attention: Look,
}

impl DriveVisual {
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
    #[pyo3(signature = (config=None, bottom_up=false, train_images=None, classifier_seed=1))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyDict>>,
        bottom_up: bool,
        train_images: Option<usize>,
        classifier_seed: u64,
    ) -> PyResult<DriveVisual> {
        let config = crate::config::from_dict(
            config,
            Some(("glance/DriveVisual-v0", &crate::config::ENV_KEYS)),
        )?;
        let setup = Setup::new(config).map_err(setup_error)?;
        let mut vp = VisualParams {
            mode: if bottom_up {
                AttentionMode::BottomUp
            } else {
                AttentionMode::TopDown
            },
            ..VisualParams::default()
        };
        if let Some(n) = train_images {
            if n == 0 {
                return Err(PyValueError::new_err(
                    "train_images = 0: the classifiers need at least one image",
                ));
            }
            glance_core::limits::count("train_images =", n, glance_core::config::MAX_TRAIN_IMAGES)
                .map_err(|e| PyValueError::new_err(e.0))?;
            vp.train_images = n;
        }
        let classifiers = detached(py, || {
            Classifiers::train(&vp, classifier_seed)
                .map_err(|e| PyValueError::new_err(e.to_string()))
        })?;
        let classifiers = Arc::new(classifiers);
        let perception = Visual::new(vp, classifiers.clone(), 0)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let cell = Cell::new(setup, |s| {
            Env::new(
                &s.world,
                perception,
                PaperActions,
                &s.critic,
                stream(s.config.seed, STREAM_WORLD),
            )
        });
        Ok(DriveVisual {
            cell,
            canvas: std::sync::OnceLock::new(),
            attend: vp.attend(),
            vp,
            classifiers,
            steps: 0,
            attention: Look::NONE,
        })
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
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyArray3<u8>>, usize)> {
        let (vp, classifiers) = (self.vp, self.classifiers.clone());
        let (percept, state) = detached(py, || {
            if let Some(seed) = seed {
                let perception = Visual::new(vp, classifiers, mix(&[seed, STREAM_WORLD]))
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                self.cell.with_dependent_mut(|s, env| {
                    *env = Env::new(
                        &s.world,
                        perception,
                        PaperActions,
                        &s.critic,
                        stream(seed, STREAM_WORLD),
                    );
                });
            }
            let state = self.cell.with_dependent_mut(|_, env| env.reset());
            self.steps = 0;
            self.attention = Look::NONE;
            Ok((self.percept().map_err(PyValueError::new_err)?, state))
        })?;
        let (obs, image) = self.output(py, percept)?;
        Ok((obs, image, state))
    }

    /// Take action `action`. Returns `(obs, reward, truncated, image, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<Step<'py>> {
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
            let t = self.cell.with_dependent_mut(|_, env| env.step(a));
            self.steps += 1;
            self.attention = t.look;
            Ok((t, self.percept().map_err(PyValueError::new_err)?))
        })?;
        let (obs, image) = self.output(py, percept)?;
        let info = PyDict::new(py);
        info.set_item("state_index", t.state)?;
        info.set_item("state", glance_core::state::format(t.state))?;
        info.set_item("off_road", t.outcome.off_road)?;
        info.set_item("red_light", t.outcome.red_light)?;
        info.set_item("signal_entry", t.outcome.signal_entry)?;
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
                glance_core::state::format(env.state())
            ),
        )
    }
}
