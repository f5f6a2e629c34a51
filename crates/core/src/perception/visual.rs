//! The visual world (SPEC §8): the same loop as [`super::Symbolic`], but from pixels. World → visual sensor (render the six FOV cells) → early
//! vision (saliency biased by the attention b, GIST) → AOI = f(I, b) → higher
//! vision (recognise the AOI; layout from GIST) → the same seven-digit state.
//!
//! [`Visual`] implements [`Perception`], so the learner, the critics, the rule
//! read-out and the reports work unchanged; the one training loop
//! ([`crate::trainer`]) runs it like any other preset.

use std::sync::Arc;

use glance_vision::recognise::{
    AttendParams, Layout, Recogniser, aoi_features, attend_bottom_up, attend_top_down,
};
use glance_vision::render::{
    Content, Lamp, RenderParams, Scene, SignClass, Tile, building_or_distractor, random_scene,
    render_into,
};
use glance_vision::rng::{SplitMix, mix};
use glance_vision::saliency::{Analysis, Params, analyse};
use glance_vision::{Image, VisionError, gist};
use glance_world::{Location, SignValue, World, WorldState};
use serde::{Deserialize, Serialize};

use super::{Perception, PerceptionState};
use crate::action::Look;
use crate::state::{self, SignDigit};

/// Where the AOI comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttentionMode {
    /// The learned attention b puts a spatial prior on its tile (the paper's model).
    TopDown,
    /// The baseline: the AOI is at the winner of the unbiased saliency map; b
    /// only says whether to look (Null or not), never where.
    BottomUp,
}

impl AttentionMode {
    pub fn name(self) -> &'static str {
        match self {
            AttentionMode::TopDown => "visual top-down",
            AttentionMode::BottomUp => "visual bottom-up only",
        }
    }
}

/// Everything the visual world adds to a run's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VisualParams {
    /// The sensor.
    pub render: RenderParams,
    /// Probability that a plain building carries a distractor (billboard or car).
    pub distractor_p: f32,
    /// Weight of the saliency outside the attended tile.
    pub outside: f32,
    /// Top-down or bottom-up only.
    pub mode: AttentionMode,
    /// Rendered images the classifiers are trained on.
    pub train_images: usize,
}

impl Default for VisualParams {
    fn default() -> VisualParams {
        VisualParams {
            render: RenderParams::default(),
            distractor_p: 0.5,
            outside: 0.1,
            mode: AttentionMode::TopDown,
            train_images: 1500,
        }
    }
}

impl VisualParams {
    /// Where the AOI goes: its size and the weight of the other tiles.
    pub fn attend(&self) -> AttendParams {
        AttendParams {
            outside: self.outside,
            ..AttendParams::new(self.render.tile)
        }
    }
}

/// Accuracy of higher vision on rendered images it was not trained on.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Accuracy {
    /// Images in the test set.
    pub images: usize,
    /// Recogniser confusion matrix `[truth][predicted]` over none, red, green.
    pub confusion: [[u32; 3]; 3],
    /// Fraction of AOIs whose sign was recognised right.
    pub sign: f64,
    /// Fraction of occupancy digits read right.
    pub digits: f64,
    /// Fraction of images whose six occupancy digits were all right.
    pub layouts: f64,
}

/// The trained higher vision: the AOI recogniser and the layout reader.
#[derive(Clone, Debug)]
pub struct Classifiers {
    pub recogniser: Recogniser,
    pub layout: Layout,
}

/// One training or test scene: the scene, its GIST, and per attended tile the
/// AOI statistics, the content of the tile the AOI fell on, and that tile.
type Sample = (Scene, Vec<f32>, Vec<([f32; 8], Content, usize)>);

/// Render, analyse (into `a`, reusing its buffers) and attend one scene on
/// every tile: the samples higher vision learns from.
fn samples(
    vp: &VisualParams,
    render: &RenderParams,
    seed: u64,
    img: &mut Image,
    a: &mut Analysis,
) -> Result<Sample, VisionError> {
    let scene = random_scene(seed, 0.5, vp.distractor_p);
    render_into(&scene, render, mix(&[seed, 1]), img);
    a.reanalyse(img)?;
    let a = &*a;
    let g = gist::gist(a);
    let ap = vp.attend();
    let mut aois = Vec::with_capacity(6);
    for loc in 0..6 {
        let (t, r) = attend_top_down(a, loc, &ap);
        aois.push((aoi_features(img, r), scene.tiles[t].content, t));
    }
    Ok((scene, g, aois))
}

impl Classifiers {
    /// Train on `vp.train_images` rendered scenes (half noise-free, half with the
    /// sensor's noise), drawn from `seed`.
    pub fn train(vp: &VisualParams, seed: u64) -> Result<Classifiers, VisionError> {
        vp.render.validate()?;
        let (w, h) = vp.render.size();
        let mut img = Image::new(w, h)?;
        let mut a = analyse(&img, &Params::default())?;
        let clean = RenderParams::clean(vp.render.tile);
        let mut rec = Vec::new();
        let mut lay = Vec::new();
        for i in 0..vp.train_images {
            let render = if i % 2 == 0 { &clean } else { &vp.render };
            let seed = mix(&[seed, i as u64, 0x7a]);
            let (scene, g, aois) = samples(vp, render, seed, &mut img, &mut a)?;
            lay.push((g, scene.occupancy()));
            rec.extend(aois.into_iter().map(|(f, c, _)| (f, c)));
        }
        Ok(Classifiers {
            recogniser: Recogniser::train(&rec),
            layout: Layout::train(&lay, 150),
        })
    }

    /// Accuracy on `n` fresh scenes rendered with `render`.
    pub fn accuracy(
        &self,
        vp: &VisualParams,
        render: &RenderParams,
        n: usize,
        seed: u64,
    ) -> Result<Accuracy, VisionError> {
        let (w, h) = render.size();
        let mut img = Image::new(w, h)?;
        let mut a = analyse(&img, &Params::default())?;
        let mut acc = Accuracy {
            images: n,
            ..Accuracy::default()
        };
        let (mut digits, mut layouts, mut signs, mut aois) = (0u64, 0u64, 0u64, 0u64);
        for i in 0..n {
            let seed = mix(&[seed, i as u64, 0x7e57]);
            let (scene, g, samples) = samples(vp, render, seed, &mut img, &mut a)?;
            let occ = self.layout.occupancy(&g);
            let diff = (occ ^ scene.occupancy()).count_ones();
            digits += 6 - diff as u64;
            layouts += (diff == 0) as u64;
            for (f, c, _) in samples {
                let (truth, got) = (c.sign(), self.recogniser.classify(&f));
                acc.confusion[truth as usize][got as usize] += 1;
                signs += (truth == got) as u64;
                aois += 1;
            }
        }
        acc.sign = signs as f64 / aois.max(1) as f64;
        acc.digits = digits as f64 / (6 * n.max(1)) as f64;
        acc.layouts = layouts as f64 / n.max(1) as f64;
        Ok(acc)
    }
}

/// How often attention found the light.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttentionStats {
    /// Percepts with a readable light in view and a non-Null attention.
    pub looks_with_light: u64,
    /// Of those, percepts whose AOI lay on the light.
    pub aoi_on_light: u64,
    /// Percepts whose recognised sign digit differs from the symbolic one.
    pub sign_errors: u64,
    /// Percepts whose occupancy digits differ from the world's.
    pub layout_errors: u64,
    /// All percepts.
    pub percepts: u64,
}

/// The visual perception pipeline.
#[derive(Clone, Debug)]
pub struct Visual {
    params: VisualParams,
    classifiers: Arc<Classifiers>,
    img: Image,
    /// The early-vision analysis of the last frame (its buffers reused frame to frame).
    analysis: Analysis,
    frames: SplitMix,
    style_seed: u64,
    /// What attention did so far.
    pub stats: AttentionStats,
}

impl Visual {
    /// A pipeline whose frames (noise, lighting) come from `seed`.
    pub fn new(
        params: VisualParams,
        classifiers: Arc<Classifiers>,
        seed: u64,
    ) -> Result<Visual, VisionError> {
        params.render.validate()?;
        let (w, h) = params.render.size();
        let img = Image::new(w, h)?;
        Ok(Visual {
            params,
            classifiers,
            analysis: analyse(&img, &Params::default())?,
            img,
            frames: SplitMix(mix(&[seed, 0xf4a3e])),
            style_seed: 0x5eed,
            stats: AttentionStats::default(),
        })
    }

    /// The scene the agent's sensor sees: the six FOV cells of the world, with
    /// each building's looks and distractor fixed by its cell.
    pub fn scene(&self, world: &World, ws: &WorldState) -> Scene {
        let tiles = Location::ALL.map(|loc| {
            let cell = world.cell_at(ws.pose, loc);
            let style = mix(&[self.style_seed, cell.0 as u64, cell.1 as u64]);
            let content = match world.map().tile(cell) {
                glance_world::Tile::Road => Content::Road,
                glance_world::Tile::Light => match world.sign(ws, loc) {
                    Some(SignValue::Red) => Content::LightFront(Lamp::Red),
                    Some(SignValue::Green) => Content::LightFront(Lamp::Green),
                    None => Content::LightBack,
                },
                glance_world::Tile::Building => {
                    let mut r = SplitMix(mix(&[style, 0xd157]));
                    building_or_distractor(&mut r, self.params.distractor_p)
                }
            };
            Tile { content, style }
        });
        Scene { tiles }
    }

    /// The last rendered image.
    pub fn image(&self) -> &Image {
        &self.img
    }

    /// The early-vision analysis of the last rendered image (saliency, GIST maps).
    pub fn analysis(&self) -> &Analysis {
        &self.analysis
    }
}

impl Perception for Visual {
    fn n_states(&self) -> usize {
        state::N_STATES
    }

    fn perceive(&mut self, world: &World, ws: &WorldState, look: Look) -> usize {
        let attended = look.first();
        let scene = self.scene(world, ws);
        let seed = self.frames.next_u64();
        render_into(&scene, &self.params.render, seed, &mut self.img);
        // The image size was checked when the pipeline was built.
        if let Err(e) = self.analysis.reanalyse(&self.img) {
            unreachable!("validated FOV image refused: {e}");
        }
        let a = &self.analysis;
        let occ = self.classifiers.layout.occupancy(&gist::gist(a));
        let ap = self.params.attend();
        let looked = attended.map(|loc| match self.params.mode {
            AttentionMode::TopDown => attend_top_down(a, loc as usize, &ap),
            AttentionMode::BottomUp => attend_bottom_up(a, &ap),
        });
        let sign = match looked {
            None => SignDigit::None,
            Some((_, r)) => match self
                .classifiers
                .recogniser
                .classify(&aoi_features(&self.img, r))
            {
                SignClass::None => SignDigit::None,
                SignClass::Red => SignDigit::Red,
                SignClass::Green => SignDigit::Green,
            },
        };
        // Bookkeeping against the ground truth (the learner never sees it).
        let st = &mut self.stats;
        st.percepts += 1;
        st.layout_errors += (occ != world.occupancy(ws.pose)) as u64;
        let truth = match attended {
            Some(loc) => SignDigit::of(world.sign(ws, loc)),
            None => SignDigit::None,
        };
        st.sign_errors += (truth != sign) as u64;
        if let Some((t, _)) = looked {
            let light = scene
                .tiles
                .iter()
                .position(|t| matches!(t.content, Content::LightFront(_)));
            if let Some(l) = light {
                st.looks_with_light += 1;
                st.aoi_on_light += (l == t) as u64;
            }
        }
        state::encode(occ, sign)
    }

    fn format(&self, s: usize) -> String {
        state::format(s)
    }

    fn parse(&self, code: &str) -> Option<usize> {
        state::parse(code)
    }

    fn save(&self) -> PerceptionState {
        PerceptionState::Visual {
            frames: self.frames.0,
            stats: self.stats,
        }
    }

    fn restore(&mut self, state: &PerceptionState) -> Result<(), String> {
        match state {
            PerceptionState::Visual { frames, stats } => {
                self.frames = SplitMix(*frames);
                self.stats = *stats;
                Ok(())
            }
            other => Err(format!(
                "it holds the state of another perception ({other:?}), not the visual one"
            )),
        }
    }
}
