//! The visual world (SPEC §8): the same loop as [`super::Symbolic`], but from pixels. World → visual sensor (render the six FOV cells) → early
//! vision (saliency biased by the attention b, GIST) → AOI = f(I, b) → higher
//! vision (recognise the AOI; layout from GIST) → the same seven-digit state.
//!
//! On a map with other road users ([`VisualParams::road_users`]) the sensor
//! also renders the cars, crossings and pedestrians on the road tiles, higher
//! vision also tells a car on the road and a pedestrian, and the state is the
//! symbolic world's [`RoadView`] (k = 1): the occupancy read per tile (GIST
//! cannot read it on these scenes; docs/road-users.md), the tile the AOI fell
//! on as the attended cell, and the recognised content there as its digit.
//!
//! [`Visual`] implements [`Perception`], so the learner, the critics, the rule
//! read-out and the reports work unchanged; the one training loop
//! ([`crate::trainer`]) runs it like any other preset.

use std::sync::Arc;

use glance_vision::recognise::{
    AttendParams, FEATURES, Ground, Layout, Recogniser, SIGN_FEATURES, aoi_features,
    attend_bottom_up, attend_top_down,
};
use glance_vision::render::{
    Axis, CarSprite, Content, Lamp, RenderParams, Scene, SignClass, Tile, Travel,
    building_or_distractor, random_scene, random_street_scene, render_into, tile_rect,
};
use glance_vision::rng::{SplitMix, mix};
use glance_vision::saliency::{Analysis, Params, analyse};
use glance_vision::{Image, VisionError, gist};
use glance_world::{Heading, Location, Pos, SignValue, World, WorldState};
use serde::{Deserialize, Serialize};

use super::{Perception, PerceptionState, RoadView};
use crate::action::{Look, Sight};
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
    /// The map has other road users: render them, train higher vision on
    /// scenes with them ([`random_street_scene`]) and perceive [`RoadView`] states.
    pub road_users: bool,
}

impl Default for VisualParams {
    fn default() -> VisualParams {
        VisualParams {
            render: RenderParams::default(),
            distractor_p: 0.5,
            outside: 0.1,
            mode: AttentionMode::TopDown,
            train_images: 1500,
            road_users: false,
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
    /// The classes the recogniser tells apart: 3 (none, red, green), or 5
    /// with car and pedestrian on maps with road users.
    pub classes: usize,
    /// Recogniser confusion matrix `[truth][predicted]` over none, red,
    /// green, car, pedestrian ([`SignClass`] order).
    pub confusion: [[u32; SignClass::COUNT]; SignClass::COUNT],
    /// Fraction of AOIs whose class was recognised right.
    pub sign: f64,
    /// Fraction of occupancy digits read right.
    pub digits: f64,
    /// Fraction of images whose six occupancy digits were all right.
    pub layouts: f64,
}

impl Accuracy {
    /// Per class: the test AOIs of that class, and the fraction recognised as it.
    pub fn per_class(&self) -> Vec<(SignClass, u32, f64)> {
        SignClass::ALL[..self.classes]
            .iter()
            .map(|&c| {
                let row = &self.confusion[c as usize];
                let n: u32 = row.iter().sum();
                (c, n, row[c as usize] as f64 / n.max(1) as f64)
            })
            .collect()
    }
}

/// The trained higher vision: the AOI recogniser and the layout reader.
#[derive(Clone, Debug)]
pub struct Classifiers {
    pub recogniser: Recogniser,
    pub layout: Layout,
    /// On maps with road users: whether a car in the AOI is parked in front
    /// of a building (else on the road).
    pub ground: Option<Ground>,
    /// On maps with road users: whether a tile is a building, from its own
    /// statistics (the occupancy digits; GIST reads them on the paper's scenes).
    pub tiles: Option<Ground>,
}

/// One training or test scene: the scene, its GIST, and per attended tile the
/// AOI statistics, the content of the tile the AOI fell on, and that tile.
///
/// On maps with road users, also the statistics of each whole tile.
type Sample = (
    Scene,
    Vec<f32>,
    Vec<([f32; FEATURES], Content, usize)>,
    Option<[[f32; FEATURES]; 6]>,
);

/// Render, analyse (into `a`, reusing its buffers) and attend one scene on
/// every tile: the samples higher vision learns from.
fn samples(
    vp: &VisualParams,
    render: &RenderParams,
    seed: u64,
    img: &mut Image,
    a: &mut Analysis,
) -> Result<Sample, VisionError> {
    let scene = if vp.road_users {
        random_street_scene(seed, 0.5, vp.distractor_p)
    } else {
        random_scene(seed, 0.5, vp.distractor_p)
    };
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
    let tiles = vp
        .road_users
        .then(|| std::array::from_fn(|i| aoi_features(img, tile_rect(i, render.tile))));
    Ok((scene, g, aois, tiles))
}

/// The class higher vision learns for a tile's content: its
/// [`Content::class`], except that on maps with road users a car parked in
/// front of a building is a car too: the recogniser tells objects, and
/// whether a car is a road user is the ground's to say ([`Ground`]: a car on
/// a road tile is one, a car on a building a distractor).
fn label(vp: &VisualParams, content: Content) -> SignClass {
    match content {
        Content::Car if vp.road_users => SignClass::Car,
        other => other.class(),
    }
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
        let (mut ground, mut tiles) = (Vec::new(), Vec::new());
        for i in 0..vp.train_images {
            let render = if i % 2 == 0 { &clean } else { &vp.render };
            let seed = mix(&[seed, i as u64, 0x7a]);
            let (scene, g, aois, tile_stats) = samples(vp, render, seed, &mut img, &mut a)?;
            lay.push((g, scene.occupancy()));
            if let Some(stats) = tile_stats {
                tiles.extend(
                    stats
                        .into_iter()
                        .zip(scene.tiles)
                        .map(|(f, t)| (f, t.content.occupied())),
                );
            }
            ground.extend(
                aois.iter()
                    .filter(|(_, c, _)| label(vp, *c) == SignClass::Car)
                    .map(|(f, c, _)| (*f, c.occupied())),
            );
            rec.extend(aois.into_iter().map(|(f, c, _)| (f, label(vp, c))));
        }
        Ok(Classifiers {
            recogniser: Recogniser::train(&rec, SIGN_FEATURES),
            layout: Layout::train(&lay, 150),
            ground: vp.road_users.then(|| Ground::train(&ground)),
            tiles: vp.road_users.then(|| Ground::train(&tiles)),
        })
    }

    /// The six occupancy digits of an image (`FL` most significant): on maps
    /// with road users from each tile's statistics ([`Classifiers::tiles`]),
    /// else from its GIST vector.
    pub fn occupancy(&self, img: &Image, gist: &[f32], tile: usize) -> u8 {
        match &self.tiles {
            Some(tiles) => (0..6).fold(0u8, |acc, i| {
                acc << 1 | tiles.building(&aoi_features(img, tile_rect(i, tile))) as u8
            }),
            None => self.layout.occupancy(gist),
        }
    }

    /// What higher vision reads in an AOI with statistics `f`: the
    /// recogniser's class, and on maps with road users a car that
    /// [`Ground`] places in front of a building is none (a distractor).
    pub fn classify(&self, f: &[f32; FEATURES]) -> SignClass {
        match (self.recogniser.classify(f), &self.ground) {
            (SignClass::Car, Some(ground)) if ground.building(f) => SignClass::None,
            (class, _) => class,
        }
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
            classes: if vp.road_users { SignClass::COUNT } else { 3 },
            ..Accuracy::default()
        };
        let (mut digits, mut layouts, mut signs, mut aois) = (0u64, 0u64, 0u64, 0u64);
        for i in 0..n {
            let seed = mix(&[seed, i as u64, 0x7e57]);
            let (scene, g, samples, _) = samples(vp, render, seed, &mut img, &mut a)?;
            let occ = self.occupancy(&img, &g, render.tile);
            let diff = (occ ^ scene.occupancy()).count_ones();
            digits += 6 - diff as u64;
            layouts += (diff == 0) as u64;
            for (f, c, _) in samples {
                let (truth, got) = (c.class(), self.classify(&f));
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

/// How often attention found the light (and on maps with road users, the
/// road users) and higher vision read them right.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttentionStats {
    /// Percepts with a readable light in view and a non-Null attention.
    pub looks_with_light: u64,
    /// Of those, percepts whose AOI lay on the light.
    pub aoi_on_light: u64,
    /// Percepts whose recognised sign digit differs from the symbolic one
    /// (maps with road users: looks whose content digit differs from what is
    /// on the tile the AOI lay on).
    pub sign_errors: u64,
    /// Percepts whose occupancy digits differ from the world's.
    pub layout_errors: u64,
    /// All percepts.
    pub percepts: u64,
    /// Maps with road users: percepts with a non-Null attention.
    #[serde(default)]
    pub looks: u64,
    /// Maps with road users: looks with a car or a pedestrian in view.
    #[serde(default)]
    pub looks_with_road_user: u64,
    /// Of those, looks whose AOI lay on a car or a pedestrian.
    #[serde(default)]
    pub aoi_on_road_user: u64,
    /// Maps with road users: looks whose AOI lay on another tile than the
    /// attended one (top-down: a tile outside the prior won; bottom-up: most).
    #[serde(default)]
    pub aoi_elsewhere: u64,
    /// Maps with road users: looks whose content was a car or a pedestrian
    /// (by the ground truth of the AOI's tile), and of those, the ones read right.
    #[serde(default)]
    pub road_user_reads: u64,
    #[serde(default)]
    pub road_user_reads_right: u64,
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
    /// On maps with road users: the state (k = 1).
    road: Option<RoadView>,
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
            road: params.road_users.then(|| RoadView::new(Sight::Cells(1))),
            stats: AttentionStats::default(),
        })
    }

    /// The scene the agent's sensor sees: the six FOV cells of the world, with
    /// each building's looks and distractor fixed by its cell; with
    /// [`VisualParams::road_users`], the road users on the road cells too.
    pub fn scene(&self, world: &World, ws: &WorldState) -> Scene {
        let roads = self.params.road_users && world.has_road_users();
        let tiles = Location::ALL.map(|loc| {
            let cell = world.cell_at(ws.pose, loc);
            let style = mix(&[self.style_seed, cell.0 as u64, cell.1 as u64]);
            let content = match world.map().tile(cell) {
                glance_world::Tile::Road if roads => street(world, ws, cell),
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
        match &self.road {
            Some(road) => road.n_states(),
            None => state::N_STATES,
        }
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
        if let Some(road) = &self.road {
            return perceive_road(
                road,
                &self.params,
                &self.classifiers,
                &self.img,
                &self.analysis,
                &mut self.stats,
                (world, ws, &scene),
                attended,
            );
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
                SignClass::Red => SignDigit::Red,
                SignClass::Green => SignDigit::Green,
                // A recogniser trained on the paper's scenes knows no road
                // users; one trained on others' reads them as no sign here.
                SignClass::None | SignClass::Car | SignClass::Pedestrian => SignDigit::None,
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
        match &self.road {
            Some(road) => road.format(s),
            None => state::format(s),
        }
    }

    fn parse(&self, code: &str) -> Option<usize> {
        match &self.road {
            Some(road) => road.parse(code),
            None => state::parse(code),
        }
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

/// What is on a road cell of a world with road users, as the sensor draws it:
/// the cars in it (each with its direction of travel relative to the agent
/// and a paint fixed by the car), or the pedestrian, on the stripes of a
/// crossing when the cell is one.
fn street(world: &World, ws: &WorldState, cell: Pos) -> Content {
    let (_, heading) = world.pose(ws.pose);
    let crossing = world
        .map()
        .is_crossing(cell)
        .then(|| road_axis(world, cell, heading));
    match world.road_user_at(ws, cell) {
        glance_world::Content::Pedestrian => Content::Crossing {
            road: crossing.unwrap_or(Axis::Vertical),
            pedestrian: true,
        },
        glance_world::Content::Car => {
            let mut cars = [None; 2];
            let here = world
                .car_poses(ws)
                .enumerate()
                .filter(|(_, (pos, _))| *pos == cell);
            for (slot, (i, (_, h))) in cars.iter_mut().zip(here) {
                *slot = Some(CarSprite {
                    travel: Travel::ALL[(h as usize + 4 - heading as usize) % 4],
                    paint: (mix(&[i as u64, 0xca7]) % 251) as u8,
                });
            }
            Content::Cars { cars, crossing }
        }
        _ => match crossing {
            Some(road) => Content::Crossing {
                road,
                pedestrian: false,
            },
            None => Content::Road,
        },
    }
}

/// Which way the road through `cell` runs in the image of an agent heading
/// `heading`: north–south when a cell north or south of it is road (a
/// crossing is next to a junction, on a straight arm), else east–west.
fn road_axis(world: &World, cell: Pos, heading: Heading) -> Axis {
    let road = |p: Pos| world.map().tile(p) == glance_world::Tile::Road;
    let north_south = road((cell.0 - 1, cell.1)) || road((cell.0 + 1, cell.1));
    let agent_north_south = matches!(heading, Heading::N | Heading::S);
    if north_south == agent_north_south {
        Axis::Vertical
    } else {
        Axis::Horizontal
    }
}

/// The road-user state of a rendered and analysed frame (see the module doc):
/// the occupancy per tile ([`Classifiers::occupancy`]); with a look, the AOI's tile as the attended cell
/// and higher vision's class there as its content ([`Classifiers::classify`]),
/// which also sets that tile's occupancy digit (a light is on a building, a
/// road user on the road). The statistics compare with the ground truth.
#[allow(clippy::too_many_arguments)]
fn perceive_road(
    road: &RoadView,
    params: &VisualParams,
    classifiers: &Classifiers,
    img: &Image,
    a: &Analysis,
    st: &mut AttentionStats,
    (world, ws, scene): (&World, &WorldState, &Scene),
    attended: Option<Location>,
) -> usize {
    let occ = classifiers.occupancy(img, &gist::gist(a), params.render.tile);
    let ap = params.attend();
    let looked = attended.map(|loc| match params.mode {
        AttentionMode::TopDown => attend_top_down(a, loc as usize, &ap),
        AttentionMode::BottomUp => attend_bottom_up(a, &ap),
    });
    st.percepts += 1;
    let Some((t, r)) = looked else {
        st.layout_errors += (occ != world.occupancy(ws.pose)) as u64;
        return road.encode(occ, Look::NONE, &[]);
    };
    // What the AOI holds says what its tile is: a light stands on a building,
    // a road user on the road, and the occupancy digit of that tile says so.
    let bit = 1u8 << (5 - t);
    let (seen, occ) = match classifiers.classify(&aoi_features(img, r)) {
        SignClass::None => (glance_world::Content::Nothing, occ),
        SignClass::Red => (glance_world::Content::Sign(SignValue::Red), occ | bit),
        SignClass::Green => (glance_world::Content::Sign(SignValue::Green), occ | bit),
        SignClass::Car => (glance_world::Content::Car, occ & !bit),
        SignClass::Pedestrian => (glance_world::Content::Pedestrian, occ & !bit),
    };
    st.layout_errors += (occ != world.occupancy(ws.pose)) as u64;
    let loc = Location::ALL[t];
    let s = road.encode(occ, Look::of(loc), &[seen]);
    // Bookkeeping against the ground truth (the learner never sees it): the
    // digit printed against what is on the AOI's tile.
    let truth = world.content(ws, loc);
    let printed = road.decode(s).map(|(_, _, c)| c[0]);
    st.looks += 1;
    st.sign_errors += (printed != Some(truth)) as u64;
    st.aoi_elsewhere += (Some(loc) != attended) as u64;
    let user = |c: &Content| matches!(c.class(), SignClass::Car | SignClass::Pedestrian);
    if scene.tiles.iter().any(|t| user(&t.content)) {
        st.looks_with_road_user += 1;
        st.aoi_on_road_user += user(&scene.tiles[t].content) as u64;
    }
    if let Some(l) = scene
        .tiles
        .iter()
        .position(|t| matches!(t.content, Content::LightFront(_)))
    {
        st.looks_with_light += 1;
        st.aoi_on_light += (l == t) as u64;
    }
    if matches!(
        truth,
        glance_world::Content::Car | glance_world::Content::Pedestrian
    ) {
        st.road_user_reads += 1;
        st.road_user_reads_right += (printed == Some(truth)) as u64;
    }
    s
}
