//! Search displays, the saliency model's classic validation (Treisman; Itti &
//! Koch 2000): a target among N distractors. A feature target (colour,
//! orientation, luminance) pops out: the first fixation finds it whatever N. A
//! conjunction target (colour × orientation) does not: the fixations needed
//! grow with N.

use crate::image::Image;
use crate::rng::{SplitMix, mix};
use crate::saliency::{Bias, Params, analyse};
use crate::{VisionError, render::disc};

/// Which target among which distractors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SearchKind {
    /// A red bar among green bars (all vertical).
    Colour,
    /// A 45° bar among 0° bars (all white).
    Orientation,
    /// A bright disc among dim discs.
    Luminance,
    /// A red vertical bar among red horizontal and green vertical bars.
    Conjunction,
}

impl SearchKind {
    pub const ALL: [SearchKind; 4] = [
        SearchKind::Colour,
        SearchKind::Orientation,
        SearchKind::Luminance,
        SearchKind::Conjunction,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SearchKind::Colour => "colour",
            SearchKind::Orientation => "orientation",
            SearchKind::Luminance => "luminance",
            SearchKind::Conjunction => "conjunction",
        }
    }
}

/// One search display.
#[derive(Clone, Debug)]
pub struct Display {
    pub image: Image,
    /// The target's centre, in pixels.
    pub target: (f32, f32),
    /// Every item's centre (the target first).
    pub items: Vec<(f32, f32)>,
}

impl Display {
    /// The item a fixation at (x, y) lands on: the nearest one (0 is the target).
    pub fn nearest_item(&self, x: f32, y: f32) -> Option<usize> {
        let d2 = |p: &(f32, f32)| (p.0 - x) * (p.0 - x) + (p.1 - y) * (p.1 - y);
        (0..self.items.len()).min_by(|&a, &b| d2(&self.items[a]).total_cmp(&d2(&self.items[b])))
    }
}

/// Side of the square display, in pixels.
pub const SIZE: usize = 512;
/// Grid cells per side: room for up to 48 distractors.
const CELLS: usize = 7;

const RED: [f32; 3] = [0.9, 0.15, 0.15];
const GREEN: [f32; 3] = [0.15, 0.9, 0.15];
const WHITE: [f32; 3] = [0.9, 0.9, 0.9];

/// A display with `n` distractors (at most 48) laid out on a jittered grid by `seed`.
pub fn display(kind: SearchKind, n: usize, seed: u64) -> Result<Display, VisionError> {
    let mut img = Image::new(SIZE, SIZE)?;
    let mut s = SplitMix(mix(&[seed, kind as u64, n as u64]));
    let n = n.min(CELLS * CELLS - 1);
    // Choose n + 1 cells at random (partial Fisher–Yates).
    let mut cells: Vec<usize> = (0..CELLS * CELLS).collect();
    for i in 0..=n {
        let j = i + s.below((cells.len() - i) as u64) as usize;
        cells.swap(i, j);
    }
    // A margin keeps items off the border, where replicated pixels would make
    // the pyramid's surrounds unlike those of the other items.
    let margin = 48.0;
    let cell = (SIZE as f32 - 2.0 * margin) / CELLS as f32;
    let mut items = Vec::with_capacity(n + 1);
    for (k, &c) in cells[..=n].iter().enumerate() {
        let cx = margin + (c % CELLS) as f32 * cell + cell / 2.0 + s.range(-0.15, 0.15) * cell;
        let cy = margin + (c / CELLS) as f32 * cell + cell / 2.0 + s.range(-0.15, 0.15) * cell;
        items.push((cx, cy));
        let target = k == 0;
        match kind {
            SearchKind::Colour => bar(&mut img, cx, cy, 90.0, if target { RED } else { GREEN }),
            SearchKind::Orientation => {
                bar(&mut img, cx, cy, if target { 45.0 } else { 0.0 }, WHITE)
            }
            SearchKind::Luminance => disc(
                &mut img,
                cx,
                cy,
                12.0,
                if target { [0.95; 3] } else { [0.4; 3] },
            ),
            SearchKind::Conjunction => {
                let (angle, colour) = if target {
                    (90.0, RED)
                } else if k % 2 == 0 {
                    (0.0, RED)
                } else {
                    (90.0, GREEN)
                };
                bar(&mut img, cx, cy, angle, colour);
            }
        }
    }
    Ok(Display {
        image: img,
        target: items[0],
        items,
    })
}

/// A bar 52 × 14 pixels, its long axis at `deg` degrees (counter-clockwise, y up).
fn bar(img: &mut Image, cx: f32, cy: f32, deg: f32, rgb: [f32; 3]) {
    let (len, wid) = (26.0f32, 7.0f32);
    let (sin, cos) = deg.to_radians().sin_cos();
    // Coverage by 4 × 4 samples per pixel, so that a tilted bar carries the
    // same light as an upright one.
    for y in (cy - len - 1.0) as i64..=(cy + len + 1.0) as i64 {
        for x in (cx - len - 1.0) as i64..=(cx + len + 1.0) as i64 {
            let mut cover = 0.0;
            for sy in 0..4 {
                for sx in 0..4 {
                    let dx = x as f32 + (sx as f32 + 0.5) / 4.0 - cx;
                    let dy = -(y as f32 + (sy as f32 + 0.5) / 4.0 - cy);
                    let u = dx * cos + dy * sin;
                    let v = -dx * sin + dy * cos;
                    if u.abs() <= len && v.abs() <= wid {
                        cover += 1.0 / 16.0;
                    }
                }
            }
            if cover > 0.0
                && x >= 0
                && y >= 0
                && (x as usize) < img.width
                && (y as usize) < img.height
            {
                let old = img.get(x as usize, y as usize);
                img.put(
                    x,
                    y,
                    std::array::from_fn(|c| old[c] * (1.0 - cover) + rgb[c] * cover),
                );
            }
        }
    }
}

/// How many fixations of the unbiased model it takes to land on the target
/// (1 = the first), or `None` if it is not found within `max` fixations.
pub fn fixations_to_target(d: &Display, params: &Params, max: usize) -> Option<usize> {
    let a = analyse(&d.image, params).ok()?;
    let fix = a.saliency(&Bias::default()).fixations(max);
    fix.iter()
        .position(|f| d.nearest_item(f.x, f.y) == Some(0))
        .map(|i| i + 1)
}

/// Fixations to the target on each of `trials` displays with `n` distractors;
/// a display whose target is never reached counts as `n + 1` fixations.
pub fn fixation_counts(kind: SearchKind, n: usize, trials: usize, seed: u64) -> Vec<usize> {
    let params = Params::default();
    (0..trials)
        .filter_map(|t| display(kind, n, mix(&[seed, t as u64])).ok())
        .map(|d| fixations_to_target(&d, &params, n + 1).unwrap_or(n + 1))
        .collect()
}

/// Mean fixations to the target over `trials` displays (see [`fixation_counts`]).
pub fn mean_fixations(kind: SearchKind, n: usize, trials: usize, seed: u64) -> f64 {
    let c = fixation_counts(kind, n, trials, seed);
    c.iter().sum::<usize>() as f64 / c.len().max(1) as f64
}

/// The least-squares slope of `ys` against `xs`.
pub fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    let n = xs.len().min(ys.len()) as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}
