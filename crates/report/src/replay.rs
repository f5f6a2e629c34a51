//! Replays of a trained agent as pictures: the frames of a greedy episode
//! re-simulated by the core ([`glance_core::replay`]), their captions, and an
//! animated GIF drawn frame by frame on the top-down map.

use std::path::Path;

use glance_core::action::Look;
use glance_core::env::Transition;
use glance_core::mapview::{Canvas, Picture};
use glance_core::replay::Episode;
use glance_core::setup::Setup;
use glance_world::{World, WorldState};

use crate::images::rgb_image;
use crate::{Context, Result, bail};

/// One frame of a replay: the world after `t` steps, and what the agent does next.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Steps taken so far (0 at the start of the episode).
    pub t: usize,
    /// The world now.
    pub ws: WorldState,
    /// The state the agent perceives now, as a person reads it.
    pub state: String,
    /// The cells whose attention filtered this percept, chosen with the
    /// previous action (none at the start): the cells highlighted.
    pub attended: Look,
    /// The action the agent takes now, by name (none in the last frame).
    pub action: Option<String>,
    /// What the previous step did (none in the first frame).
    pub last: Option<Transition>,
}

/// An episode of `setup`'s run as `steps + 1` frames: the start, and the world after each step.
pub fn frames(setup: &Setup, episode: &Episode) -> Vec<Frame> {
    let n = episode.steps.len();
    (0..=n)
        .map(|t| {
            let prev = t.checked_sub(1).and_then(|i| episode.steps.get(i));
            let now = episode.steps.get(t);
            Frame {
                t,
                ws: episode.world_at(t).clone(),
                state: setup.format_state(episode.state_at(t)),
                attended: prev.map_or(Look::NONE, |p| p.transition.look),
                action: now.map(|r| setup.format_action(r.action)),
                last: prev.map(|p| p.transition),
            }
        })
        .collect()
}

/// The caption of a frame: step, state, action, last reward and events.
pub fn caption(f: &Frame, steps: usize) -> String {
    let mut s = format!("step {}/{steps}  state {}", f.t, f.state);
    if let Some(a) = &f.action {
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
        if t.outcome.collision {
            s.push_str("  COLLISION");
        }
    }
    s
}

/// Height of the caption strip under each GIF frame.
const CAPTION_PX: u32 = 28;

/// Frames the GIF's palette is learnt from, spread over the episode.
const PALETTE_FRAMES: usize = 8;

/// Write `frames` as an animated GIF (`delay_ms` a frame, looping), each
/// frame the top-down map with a caption strip. One palette serves every
/// frame, so colours do not flicker. Frames are drawn one at a time (a few
/// sampled first for the palette): memory holds two frames, not the episode's.
/// A frame's pixels that are as they were in the previous frame keep their
/// palette index without a look-up, so a frame costs about what changed.
pub fn write_gif(path: &Path, world: &World, frames: &[Frame], delay_ms: u16) -> Result<()> {
    let canvas = Canvas::new(world.map());
    let steps = frames.len().saturating_sub(1);
    let draw = |f: &Frame| {
        with_caption(
            &canvas.frame(world, &f.ws, f.attended),
            &caption(f, steps),
            alert(f),
        )
    };
    if frames.is_empty() {
        bail!("{}: an episode without frames", path.display());
    }
    let step = (frames.len() / PALETTE_FRAMES).max(1);
    // The palette is learnt from a sample of some frames' pixels.
    let mut sample = Vec::new();
    let mut size = (0, 0);
    for f in frames.iter().step_by(step) {
        let img = draw(f)?;
        size = img.dimensions();
        // Every third pixel, or fewer on a large map: at most about a million a frame.
        let stride = (img.pixels().len() >> 20).max(3);
        for px in img.pixels().step_by(stride) {
            sample.extend_from_slice(&[px.0[0], px.0[1], px.0[2], 255]);
        }
    }
    let (w, h) = size;
    // The red strip of a step that collided or ran a red light keeps its colour
    // even when no sampled frame has one: one strip of it joins the sample.
    if frames.iter().any(alert) {
        for _ in 0..(w * CAPTION_PX / 3) {
            sample.extend_from_slice(&[STRIP_ALERT[0], STRIP_ALERT[1], STRIP_ALERT[2], 255]);
        }
    }
    let (w16, h16) = (u16::try_from(w), u16::try_from(h));
    let (Ok(w16), Ok(h16)) = (w16, h16) else {
        bail!(
            "{}: the map is too large for a GIF ({w} × {h} pixels)",
            path.display()
        );
    };
    // 255 colours; index 255 is transparent: a pixel unchanged since the previous frame.
    let quant = color_quant::NeuQuant::new(10, 255, &sample);
    drop(sample);
    let mut palette = quant.color_map_rgb();
    palette.extend_from_slice(&[0, 0, 0]);
    const CLEAR: u8 = 255;
    let mut cache: std::collections::HashMap<[u8; 3], u8> = std::collections::HashMap::new();
    let gif_err = || format!("{}: cannot write the GIF", path.display());
    // Streamed into a temporary file that is renamed when whole (a full disk leaves no half GIF).
    glance_lab::folder::write_with(path, |out| {
        let mut enc = gif::Encoder::new(out, w16, h16, &palette).map_err(std::io::Error::other)?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(std::io::Error::other)?;
        let mut previous: Option<Vec<u8>> = None;
        let mut previous_rgb: Option<image::RgbImage> = None;
        for f in frames {
            let img = draw(f).map_err(std::io::Error::other)?;
            let mut index = |p: &image::Rgb<u8>| {
                *cache
                    .entry(p.0)
                    .or_insert_with(|| quant.index_of(&[p.0[0], p.0[1], p.0[2], 255]) as u8)
            };
            // A pixel as it was in the previous frame keeps its index (most do).
            let indexed: Vec<u8> = match (&previous_rgb, &previous) {
                (Some(rgb), Some(prev)) => img
                    .pixels()
                    .zip(rgb.pixels())
                    .zip(prev)
                    .map(|((p, q), &i)| if p == q { i } else { index(p) })
                    .collect(),
                _ => img.pixels().map(&mut index).collect(),
            };
            previous_rgb = Some(img);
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
            enc.write_frame(&frame).map_err(std::io::Error::other)?;
            previous = Some(indexed);
        }
        Ok(())
    })
    .with_context(gif_err)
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

/// Whether the step that led to a frame ran a red light or collided: its
/// caption strip is then red (as the report's player shows it).
pub fn alert(f: &Frame) -> bool {
    f.last
        .is_some_and(|t| t.outcome.red_light || t.outcome.collision)
}

/// The caption strip's colour: dark, or red on an alert.
const STRIP: [u8; 3] = [24, 26, 32];
const STRIP_ALERT: [u8; 3] = [140, 29, 24];

/// The frame with a strip under it holding `text`: dark, red when `alert`.
fn with_caption(frame: &Picture, text: &str, alert: bool) -> Result<image::RgbImage> {
    use plotters::prelude::*;
    let frame = rgb_image(frame);
    let (w, h) = frame.dimensions();
    let bg = if alert { STRIP_ALERT } else { STRIP };
    let mut out = image::RgbImage::from_pixel(w, h + CAPTION_PX, image::Rgb(bg));
    image::imageops::replace(&mut out, &frame, 0, 0);
    crate::plot::register_font();
    {
        let mut strip = vec![0u8; (w * CAPTION_PX * 3) as usize];
        for px in strip.chunks_exact_mut(3) {
            px.copy_from_slice(&bg);
        }
        {
            let root = BitMapBackend::with_buffer(&mut strip, (w, CAPTION_PX)).into_drawing_area();
            let style = ("sans-serif", 15)
                .into_font()
                .color(&RGBColor(235, 235, 235));
            root.draw_text(text, &style, (8, 6))
                .map_err(|e| crate::error::draw_error("cannot draw the caption", e))?;
            root.present()
                .map_err(|e| crate::error::draw_error("cannot draw the caption", e))?;
        }
        let strip = image::RgbImage::from_raw(w, CAPTION_PX, strip)
            .with_context(|| "cannot draw the caption")?;
        image::imageops::replace(&mut out, &strip, 0, h as i64);
    }
    Ok(out)
}
