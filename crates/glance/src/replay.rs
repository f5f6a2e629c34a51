//! Replays of a trained agent: greedy episodes re-simulated deterministically
//! from a saved Q-table and configuration (the evaluation stream of SPEC §6),
//! as frames for the HTML report's player and as an animated GIF, and where on
//! the map the agent attends.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use glance_learn::{Agent, QTable};
use glance_world::{Action, Attention, Location, Pos, World, WorldState};
use image::{Rgb, RgbImage};

use crate::episode::{Mode, StepRecord, Transition, run_episode};
use crate::mapview::Canvas;
use crate::run::{STREAM_EVAL, Setup, stream};
use crate::state;

/// One greedy episode, step by step.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// Every step, in order.
    pub steps: Vec<StepRecord>,
    /// The world after the last step.
    pub end: WorldState,
}

impl Episode {
    /// The world after `t` steps (0 ≤ t ≤ steps).
    pub fn world_at(&self, t: usize) -> &WorldState {
        self.steps.get(t).map_or(&self.end, |r| &r.before)
    }
}

/// Run `episodes` greedy episodes of `q` on the evaluation stream: the same
/// episodes, step for step, as the run's own evaluation.
pub fn greedy_episodes(setup: &Setup, q: &QTable, episodes: usize) -> Vec<Episode> {
    let mut learner: Agent = setup.learner();
    learner.seed_values(q);
    let mut env = setup.env(STREAM_EVAL);
    // Greedy evaluation draws nothing for the agent; the generator only fills the slot.
    let mut rng = stream(setup.config.seed, STREAM_EVAL + 1);
    (0..episodes)
        .map(|_| {
            let mut steps = Vec::with_capacity(setup.config.episode_steps);
            let mut record = |r: &StepRecord| steps.push(r.clone());
            run_episode(
                &mut env,
                &mut learner,
                Mode::Evaluate,
                setup.config.episode_steps,
                &mut rng,
                Some(&mut record),
            );
            Episode {
                steps,
                end: env.world_state().clone(),
            }
        })
        .collect()
}

/// One frame of a replay: the world after `t` steps, and what the agent does next.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Steps taken so far (0 at the start of the episode).
    pub t: usize,
    /// The world now.
    pub ws: WorldState,
    /// The state the agent perceives now.
    pub state: usize,
    /// The attention that filtered this percept, chosen with the previous
    /// action (none at the start): the cell highlighted.
    pub attended: Attention,
    /// The action the agent takes now (none in the last frame).
    pub action: Option<Action>,
    /// What the previous step did (none in the first frame).
    pub last: Option<Transition>,
}

/// An episode as `steps + 1` frames: the start, and the world after each step.
pub fn frames(episode: &Episode) -> Vec<Frame> {
    let n = episode.steps.len();
    (0..=n)
        .map(|t| {
            let prev = t.checked_sub(1).map(|i| &episode.steps[i]);
            let now = episode.steps.get(t);
            Frame {
                t,
                ws: episode.world_at(t).clone(),
                state: now.map_or_else(|| prev.map_or(0, |p| p.transition.state), |r| r.state),
                attended: prev
                    .and_then(|p| Action::from_index(p.action))
                    .map_or(Attention::NULL, |a| a.attention),
                action: now.and_then(|r| Action::from_index(r.action)),
                last: prev.map(|p| p.transition),
            }
        })
        .collect()
}

/// How often the agent attended, over greedy episodes: per map cell looked at,
/// and per cell the agent stood on when it looked, by location.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttentionMap {
    /// Looks that landed on each map cell.
    pub looked_at: BTreeMap<Pos, u64>,
    /// Per cell the agent stood on when it looked: counts by location (`FL FF FR L F R`).
    pub from: BTreeMap<Pos, [u64; 6]>,
    /// Steps per attention, `FL FF FR L F R N`.
    pub by_location: [u64; Attention::COUNT],
    /// Steps observed.
    pub steps: u64,
}

impl AttentionMap {
    /// Count the looks of `episodes`. The attention chosen with an action
    /// filters the percept after the move (Table 1), so a look at step t is
    /// taken from the pose after step t.
    pub fn of(world: &World, episodes: &[Episode]) -> AttentionMap {
        let mut m = AttentionMap::default();
        for ep in episodes {
            for (t, r) in ep.steps.iter().enumerate() {
                m.steps += 1;
                let Some(a) = Action::from_index(r.action) else {
                    continue;
                };
                m.by_location[a.attention.index()] += 1;
                if let Some(loc) = a.attention.0 {
                    let pose = ep.world_at(t + 1).pose;
                    *m.looked_at.entry(world.cell_at(pose, loc)).or_default() += 1;
                    m.from.entry(world.pose(pose).0).or_default()[loc as usize] += 1;
                }
            }
        }
        m
    }

    /// The location looked at most often from `pos` (lowest on ties), with its count.
    pub fn main_location(&self, pos: Pos) -> Option<(Location, u64)> {
        let counts = self.from.get(&pos)?;
        let (i, n) = counts
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))?;
        (*n > 0).then(|| (Location::ALL[i], *n))
    }
}

/// The caption of a frame: step, state, action, last reward and events.
pub fn caption(f: &Frame, steps: usize) -> String {
    let mut s = format!("step {}/{steps}  state {}", f.t, state::format(f.state));
    if let Some(a) = f.action {
        s.push_str(&format!("  next {a}"));
    }
    if let Some(t) = f.last {
        s.push_str(&format!("  reward {:+.2}", t.reward));
        if t.outcome.red_light {
            s.push_str("  RAN A RED LIGHT");
        }
        if t.outcome.off_road {
            s.push_str("  off-road");
        }
    }
    s
}

/// Height of the caption strip under each GIF frame.
const CAPTION_PX: u32 = 28;

/// Write `frames` as an animated GIF (`delay_ms` a frame, looping), each
/// frame the top-down map with a caption strip. One palette serves every
/// frame, so colours do not flicker.
pub fn write_gif(path: &Path, world: &World, frames: &[Frame], delay_ms: u16) -> Result<()> {
    let canvas = Canvas::new(world.map());
    let steps = frames.len().saturating_sub(1);
    let images: Vec<RgbImage> = frames
        .iter()
        .map(|f| with_caption(&canvas.frame(world, &f.ws, f.attended), &caption(f, steps)))
        .collect::<Result<_>>()?;
    let Some(first) = images.first() else {
        anyhow::bail!("{}: an episode without frames", path.display());
    };
    let (w, h) = first.dimensions();
    let (w16, h16) = (u16::try_from(w), u16::try_from(h));
    let (Ok(w16), Ok(h16)) = (w16, h16) else {
        anyhow::bail!(
            "{}: the map is too large for a GIF ({w} × {h} pixels)",
            path.display()
        );
    };
    // The palette is learnt from a sample of every frame's pixels.
    let mut sample = Vec::new();
    for img in images.iter().step_by((images.len() / 8).max(1)) {
        for px in img.pixels().step_by(3) {
            sample.extend_from_slice(&[px.0[0], px.0[1], px.0[2], 255]);
        }
    }
    // 255 colours; index 255 is transparent: a pixel unchanged since the previous frame.
    let quant = color_quant::NeuQuant::new(10, 255, &sample);
    let mut palette = quant.color_map_rgb();
    palette.extend_from_slice(&[0, 0, 0]);
    const CLEAR: u8 = 255;
    let mut cache: std::collections::HashMap<[u8; 3], u8> = std::collections::HashMap::new();
    let file = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create the GIF", path.display()))?;
    let gif_err = || format!("{}: cannot write the GIF", path.display());
    let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), w16, h16, &palette)
        .with_context(gif_err)?;
    enc.set_repeat(gif::Repeat::Infinite)
        .with_context(gif_err)?;
    let mut previous: Option<Vec<u8>> = None;
    for img in &images {
        let indexed: Vec<u8> = img
            .pixels()
            .map(|p| {
                *cache
                    .entry(p.0)
                    .or_insert_with(|| quant.index_of(&[p.0[0], p.0[1], p.0[2], 255]) as u8)
            })
            .collect();
        // Only the rectangle that changed is stored, its unchanged pixels transparent.
        let (x0, y0, x1, y1) = match &previous {
            None => (0, 0, w, h),
            Some(prev) => changed_box(prev, &indexed, w, h).unwrap_or((0, 0, 1, 1)),
        };
        let mut buffer = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
        for y in y0..y1 {
            let row = (y * w) as usize;
            for i in row + x0 as usize..row + x1 as usize {
                let same = previous.as_ref().is_some_and(|p| p[i] == indexed[i]);
                buffer.push(if same { CLEAR } else { indexed[i] });
            }
        }
        let frame = gif::Frame {
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            delay: delay_ms / 10,
            dispose: gif::DisposalMethod::Keep,
            transparent: previous.is_some().then_some(CLEAR),
            buffer: std::borrow::Cow::Owned(buffer),
            ..gif::Frame::default()
        };
        enc.write_frame(&frame).with_context(gif_err)?;
        previous = Some(indexed);
    }
    Ok(())
}

/// The smallest rectangle `[x0, x1) × [y0, y1)` holding every pixel that differs.
fn changed_box(a: &[u8], b: &[u8], w: u32, h: u32) -> Option<(u32, u32, u32, u32)> {
    let mut bbox: Option<(u32, u32, u32, u32)> = None;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if a[i] != b[i] {
                let bb = bbox.get_or_insert((x, y, x + 1, y + 1));
                bb.0 = bb.0.min(x);
                bb.1 = bb.1.min(y);
                bb.2 = bb.2.max(x + 1);
                bb.3 = bb.3.max(y + 1);
            }
        }
    }
    bbox
}

/// The frame with a dark strip under it holding `text`.
fn with_caption(frame: &RgbImage, text: &str) -> Result<RgbImage> {
    use plotters::prelude::*;
    let (w, h) = frame.dimensions();
    let mut out = RgbImage::from_pixel(w, h + CAPTION_PX, Rgb([24, 26, 32]));
    image::imageops::replace(&mut out, frame, 0, 0);
    crate::plot::register_font();
    {
        let mut strip = vec![0u8; (w * CAPTION_PX * 3) as usize];
        for px in strip.chunks_exact_mut(3) {
            px.copy_from_slice(&[24, 26, 32]);
        }
        {
            let root = BitMapBackend::with_buffer(&mut strip, (w, CAPTION_PX)).into_drawing_area();
            let style = ("sans-serif", 15)
                .into_font()
                .color(&RGBColor(235, 235, 235));
            root.draw_text(text, &style, (8, 6))
                .map_err(|e| anyhow::anyhow!("cannot draw the caption: {e}"))?;
            root.present()
                .map_err(|e| anyhow::anyhow!("cannot draw the caption: {e}"))?;
        }
        let strip = RgbImage::from_raw(w, CAPTION_PX, strip)
            .ok_or_else(|| anyhow::anyhow!("cannot draw the caption"))?;
        image::imageops::replace(&mut out, &strip, 0, h as i64);
    }
    Ok(out)
}
