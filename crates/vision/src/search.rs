//! Search displays, the saliency model's classic validation (Treisman; Itti &
//! Koch 2000): a target among distractors. A feature target (colour,
//! orientation, luminance) pops out: the first fixation finds it whatever the
//! set size. A conjunction target (colour × orientation) does not: the
//! fixations needed grow with the set size.
//!
//! The displays are drawn from a class, not written out one by one, so that a
//! rate measured on them says something of the model rather than of one
//! layout ([`Spec::sample`]): set sizes 4–40 on a jittered grid, three image
//! sizes (one small enough to shift the pyramid's levels), bars, ellipses,
//! discs and squares, orientation contrasts of 45° and 90° from any of the four
//! channel angles, and distractors that differ among themselves by a few
//! degrees of orientation and a little colour and brightness.
//! [`search_report`] measures the pop-out rates and the search slopes with
//! their 95% intervals.

use crate::VisionError;
use crate::image::Image;
use crate::rng::{SplitMix, mix};
use crate::saliency::{Analysis, Bias, Params, analyse};

/// Which target among which distractors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SearchKind {
    /// A target of another hue: red among green, green among red, blue among
    /// yellow or yellow among blue, all of about the same intensity.
    Colour,
    /// A target tilted 45° or 90° from the distractors (all light grey).
    Orientation,
    /// A bright target among dim distractors of the same hue.
    Luminance,
    /// A target sharing its colour with half the distractors and its
    /// orientation with the other half (red tilted among red upright and green
    /// tilted, say).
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

    /// Whether the target differs from every distractor in one feature (and
    /// should pop out).
    pub fn is_feature(self) -> bool {
        self != SearchKind::Conjunction
    }
}

/// The shape of every item of a display.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    /// A rectangle four times as long as it is wide.
    Bar,
    /// An ellipse four times as long as it is wide.
    Ellipse,
    /// A disc (no orientation).
    Disc,
    /// A square, turned by the item's angle.
    Square,
}

impl Shape {
    /// Whether the shape has an orientation (and can carry an orientation target).
    pub fn oriented(self) -> bool {
        matches!(self, Shape::Bar | Shape::Ellipse)
    }
}

/// The smallest and largest set size (the target included).
pub const SET_SIZES: std::ops::RangeInclusive<usize> = 4..=40;
/// The image sizes of the class: 320 × 240 has too few levels for the full
/// pyramid, so its centres and surrounds shift one level down.
pub const IMAGE_SIZES: [(usize, usize); 3] = [(512, 512), (640, 480), (320, 240)];
/// Grid cells along the shorter side of the image.
const CELLS_SHORT: usize = 8;

/// Everything that makes one display, before the layout's random draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spec {
    pub kind: SearchKind,
    /// Items, the target included (4–40).
    pub set_size: usize,
    pub width: usize,
    pub height: usize,
    pub shape: Shape,
    /// The distractors' orientation, in degrees (long axis, counter-clockwise,
    /// y up); for a conjunction, the orientation of the distractors that share
    /// the target's colour.
    pub base: f32,
    /// The target's orientation minus `base`, in degrees (orientation and
    /// conjunction displays; 0 otherwise).
    pub contrast: f32,
    /// Each item's orientation is off by up to this many degrees (uniform).
    pub angle_noise: f32,
    /// Each item's colour channels are off by up to this much (uniform).
    pub colour_noise: f32,
    /// Each item is off its grid cell's centre by up to this fraction of a
    /// cell, along x and y (uniform).
    pub jitter: f32,
    /// Grey level of the background.
    pub background: f32,
}

impl Spec {
    /// A display of `kind` with `set_size` items drawn from the class by `seed`:
    /// image size, shape, angles, contrast, background.
    pub fn sample(kind: SearchKind, set_size: usize, seed: u64) -> Spec {
        let mut s = SplitMix(mix(&[seed, kind as u64, set_size as u64, 0x5bec]));
        let (width, height) = IMAGE_SIZES[s.below(IMAGE_SIZES.len() as u64) as usize];
        let shape = match kind {
            SearchKind::Orientation | SearchKind::Conjunction => {
                [Shape::Bar, Shape::Ellipse][s.below(2) as usize]
            }
            _ => [Shape::Bar, Shape::Ellipse, Shape::Disc, Shape::Square][s.below(4) as usize],
        };
        let base = 45.0 * s.below(4) as f32 + s.range(-5.0, 5.0);
        let sign = if s.below(2) == 0 { 1.0 } else { -1.0 };
        let contrast = match kind {
            SearchKind::Orientation => sign * [45.0, 90.0][s.below(2) as usize],
            SearchKind::Conjunction => 90.0,
            _ => 0.0,
        };
        Spec {
            kind,
            set_size: set_size.clamp(*SET_SIZES.start(), *SET_SIZES.end()),
            width,
            height,
            shape,
            base,
            contrast,
            angle_noise: 5.0,
            colour_noise: 0.04,
            jitter: 0.1,
            background: s.range(0.0, 0.1),
        }
    }
}

/// One search display.
#[derive(Clone, Debug)]
pub struct Display {
    pub spec: Spec,
    pub image: Image,
    /// Every item's centre, in pixels (the target first).
    pub items: Vec<(f32, f32)>,
    /// Side of a grid cell, in pixels: a fixation lands on an item when it is
    /// the nearest one and within 0.6 of a cell.
    pub cell: f32,
}

impl Display {
    /// The target's centre.
    pub fn target(&self) -> (f32, f32) {
        self.items[0]
    }

    /// The item a fixation at (x, y) lands on (0 is the target): the nearest
    /// one, if it is within 0.6 of a cell.
    pub fn item_at(&self, x: f32, y: f32) -> Option<usize> {
        let d2 = |p: &(f32, f32)| (p.0 - x) * (p.0 - x) + (p.1 - y) * (p.1 - y);
        let i = (0..self.items.len())
            .min_by(|&a, &b| d2(&self.items[a]).total_cmp(&d2(&self.items[b])))?;
        (d2(&self.items[i]) <= (0.6 * self.cell).powi(2)).then_some(i)
    }
}

/// Colours of the colour displays (target, distractor), of about equal intensity.
const HUES: [([f32; 3], [f32; 3]); 4] = [
    ([0.9, 0.15, 0.15], [0.15, 0.9, 0.15]),
    ([0.15, 0.9, 0.15], [0.9, 0.15, 0.15]),
    ([0.25, 0.3, 1.0], [0.7, 0.7, 0.15]),
    ([0.7, 0.7, 0.15], [0.25, 0.3, 1.0]),
];

/// Draw the display of `spec` whose layout and noise come from `seed`.
pub fn generate(spec: &Spec, seed: u64) -> Result<Display, VisionError> {
    let (w, h) = (spec.width, spec.height);
    let mut image = Image::new(w, h)?;
    image.fill_rect(0, 0, w as i64, h as i64, [spec.background; 3]);
    let mut s = SplitMix(mix(&[seed, 0xd15b]));
    let cell = w.min(h) as f32 / CELLS_SHORT as f32;
    // Half a cell of margin all round keeps items off the border, where the
    // pyramid's replicated pixels would give them other surrounds.
    let (cols, rows) = (
        ((w as f32 / cell) - 1.0).floor().max(1.0) as usize,
        ((h as f32 / cell) - 1.0).floor().max(1.0) as usize,
    );
    let (ox, oy) = (
        (w as f32 - cols as f32 * cell) / 2.0,
        (h as f32 - rows as f32 * cell) / 2.0,
    );
    let n = spec.set_size.min(cols * rows).max(1);
    // n cells at random (partial Fisher–Yates).
    let mut cells: Vec<usize> = (0..cols * rows).collect();
    for i in 0..n {
        let j = i + s.below((cells.len() - i) as u64) as usize;
        cells.swap(i, j);
    }
    let hue = HUES[s.below(HUES.len() as u64) as usize];
    let grey = s.range(0.35, 0.5);
    let mut items = Vec::with_capacity(n);
    for (k, &c) in cells[..n].iter().enumerate() {
        let jitter = |s: &mut SplitMix| s.range(-spec.jitter, spec.jitter) * cell;
        let cx = ox + (c % cols) as f32 * cell + cell / 2.0 + jitter(&mut s);
        let cy = oy + (c / cols) as f32 * cell + cell / 2.0 + jitter(&mut s);
        items.push((cx, cy));
        let target = k == 0;
        // Conjunction distractors alternate: the target's colour at the base
        // angle, or the other colour at the target's angle.
        let shares_colour = k % 2 == 1;
        let angle = spec.base
            + s.range(-spec.angle_noise, spec.angle_noise)
            + match spec.kind {
                SearchKind::Orientation if target => spec.contrast,
                SearchKind::Conjunction if target || !shares_colour => spec.contrast,
                _ => 0.0,
            };
        let colour = match spec.kind {
            SearchKind::Colour if target => hue.0,
            SearchKind::Colour => hue.1,
            SearchKind::Orientation => [0.85; 3],
            SearchKind::Luminance if target => [s.range(0.85, 0.95); 3],
            SearchKind::Luminance => [grey + s.range(-0.05, 0.05); 3],
            SearchKind::Conjunction if target || shares_colour => HUES[0].0,
            SearchKind::Conjunction => HUES[0].1,
        };
        // A grey item varies in brightness only: chromatic noise on it would
        // be the colour channel's only structure, and N(·) scales every map
        // to the same range, so that noise would compete with the target.
        let noise = spec.colour_noise;
        let colour = if colour[0] == colour[1] && colour[1] == colour[2] {
            [(colour[0] + s.range(-noise, noise)).clamp(0.0, 1.0); 3]
        } else {
            colour.map(|v| (v + s.range(-noise, noise)).clamp(0.0, 1.0))
        };
        draw(&mut image, spec.shape, cx, cy, 0.35 * cell, angle, colour);
    }
    Ok(Display {
        spec: *spec,
        image,
        items,
        cell,
    })
}

/// Paint one item: `shape` centred at (cx, cy), its long half-axis `half`
/// pixels at `deg` degrees (counter-clockwise, y up), anti-aliased by the
/// distance of each pixel centre to the outline.
fn draw(img: &mut Image, shape: Shape, cx: f32, cy: f32, half: f32, deg: f32, rgb: [f32; 3]) {
    let (a, b) = match shape {
        Shape::Bar | Shape::Ellipse => (half, half / 4.0),
        Shape::Disc => (0.6 * half, 0.6 * half),
        Shape::Square => (0.55 * half, 0.55 * half),
    };
    let (sin, cos) = deg.to_radians().sin_cos();
    let reach = half + 1.0;
    let (x0, x1) = ((cx - reach).floor() as i64, (cx + reach).ceil() as i64);
    let (y0, y1) = ((cy - reach).floor() as i64, (cy + reach).ceil() as i64);
    for y in y0.max(0)..y1.min(img.height as i64) {
        for x in x0.max(0)..x1.min(img.width as i64) {
            let dx = x as f32 + 0.5 - cx;
            let dy = -(y as f32 + 0.5 - cy);
            let (u, v) = (dx * cos + dy * sin, -dx * sin + dy * cos);
            // Signed distance to the outline in pixels, negative inside.
            let sd = match shape {
                Shape::Bar | Shape::Square => (u.abs() - a).max(v.abs() - b),
                Shape::Disc => (u * u + v * v).sqrt() - a,
                Shape::Ellipse => {
                    let rho = ((u / a).powi(2) + (v / b).powi(2)).sqrt();
                    let grad = ((u / (a * a)).powi(2) + (v / (b * b)).powi(2)).sqrt();
                    if grad > 0.0 {
                        (rho - 1.0) * rho / grad
                    } else {
                        -b
                    }
                }
            };
            let cover = (0.5 - sd).clamp(0.0, 1.0);
            if cover > 0.0 {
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
pub fn fixations_to_target(d: &Display, a: &Analysis, max: usize) -> Option<usize> {
    let fix = a.saliency(&Bias::default()).fixations(max);
    fix.iter()
        .position(|f| d.item_at(f.x, f.y) == Some(0))
        .map(|i| i + 1)
}

/// One display's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trial {
    pub set_size: usize,
    /// Fixations until the target, at most the set size; a display whose
    /// target is not reached within as many fixations as it has items counts
    /// as that many (a lower bound).
    pub fixations: usize,
    /// Whether the target was reached within that many fixations.
    pub found: bool,
}

/// Generate, analyse and search one display.
pub fn trial(spec: &Spec, seed: u64, params: &Params) -> Result<Trial, VisionError> {
    let d = generate(spec, seed)?;
    let a = analyse(&d.image, params)?;
    let found = fixations_to_target(&d, &a, spec.set_size);
    Ok(Trial {
        set_size: spec.set_size,
        fixations: found.unwrap_or(spec.set_size),
        found: found.is_some(),
    })
}

/// `f(0), …, f(n − 1)` on every available core, in index order (each item is
/// seeded by its index, so the result does not depend on the core count).
fn par_map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |p| p.get())
        .min(n.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut parts: Vec<(usize, T)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= n {
                            return out;
                        }
                        out.push((i, f(i)));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    parts.sort_by_key(|p| p.0);
    parts.into_iter().map(|p| p.1).collect()
}

/// The trials of `kind` at each of `set_sizes`, `per_size` displays each, the
/// displays drawn from the class by `seed`.
pub fn trials(
    kind: SearchKind,
    set_sizes: &[usize],
    per_size: usize,
    seed: u64,
    params: &Params,
) -> Result<Vec<Trial>, VisionError> {
    par_map(set_sizes.len() * per_size, |i| {
        let (n, t) = (set_sizes[i / per_size.max(1)], i % per_size.max(1));
        let seed = mix(&[seed, kind as u64, n as u64, t as u64]);
        trial(&Spec::sample(kind, n, seed), seed, params)
    })
    .into_iter()
    .collect()
}

/// z of the two-sided 95% normal interval.
const Z95: f64 = 1.959_964;

/// The Wilson score interval (95%) of `k` successes in `n` trials.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// A least-squares line through points, with the standard error of its slope.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    pub slope: f64,
    pub intercept: f64,
    /// Standard error of the slope (residuals' variance over n − 2).
    pub se: f64,
    /// The 95% interval of the slope, slope ± 1.96 se (normal approximation:
    /// every fit here has well over a hundred points).
    pub ci: (f64, f64),
    pub points: usize,
}

/// The ordinary least-squares fit of `ys` against `xs`.
pub fn ols(xs: &[f64], ys: &[f64]) -> Fit {
    let n = xs.len().min(ys.len());
    let nf = n.max(1) as f64;
    let mx = xs[..n].iter().sum::<f64>() / nf;
    let my = ys[..n].iter().sum::<f64>() / nf;
    let sxx: f64 = xs[..n].iter().map(|x| (x - mx) * (x - mx)).sum();
    let sxy: f64 = xs[..n]
        .iter()
        .zip(&ys[..n])
        .map(|(x, y)| (x - mx) * (y - my))
        .sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let intercept = my - slope * mx;
    let sse: f64 = xs[..n]
        .iter()
        .zip(&ys[..n])
        .map(|(x, y)| (y - intercept - slope * x).powi(2))
        .sum();
    let se = if n > 2 && sxx > 0.0 {
        (sse / (n - 2) as f64 / sxx).sqrt()
    } else {
        f64::INFINITY
    };
    Fit {
        slope,
        intercept,
        se,
        ci: (slope - Z95 * se, slope + Z95 * se),
        points: n,
    }
}

/// The least-squares slope of `ys` against `xs`.
pub fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    ols(xs, ys).slope
}

/// One target kind of the search experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchRow {
    pub kind: SearchKind,
    /// Mean fixations to the target at each set size.
    pub mean: Vec<f64>,
    /// Their standard deviation over the displays.
    pub sd: Vec<f64>,
    /// The 95% interval of each mean (mean ± 1.96 s.d./√n).
    pub mean_ci: Vec<(f64, f64)>,
    /// Displays whose first fixation landed on the target, of `displays`.
    pub first: usize,
    pub displays: usize,
    /// `first / displays` and its Wilson 95% interval.
    pub rate: f64,
    pub rate_ci: (f64, f64),
    /// Displays whose target was not reached within as many fixations as items.
    pub misses: usize,
    /// Least-squares slope of the fixations against the set size, over every
    /// display, in fixations per item, with its 95% interval.
    pub slope: f64,
    pub slope_ci: (f64, f64),
    pub slope_se: f64,
}

/// Pop-out rates and search slopes per target kind.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchReport {
    /// The set sizes measured (items, the target included).
    pub set_sizes: Vec<usize>,
    /// Displays per (kind, set size).
    pub trials: usize,
    pub seed: u64,
    pub rows: Vec<SearchRow>,
}

/// The set sizes of [`search_report`].
pub const REPORT_SET_SIZES: [usize; 6] = [5, 10, 15, 20, 30, 40];

/// The row of one kind from its trials.
pub fn summarise(kind: SearchKind, set_sizes: &[usize], trials: &[Trial]) -> SearchRow {
    let (mut mean, mut sd, mut mean_ci) = (Vec::new(), Vec::new(), Vec::new());
    for &n in set_sizes {
        let f: Vec<f64> = trials
            .iter()
            .filter(|t| t.set_size == n)
            .map(|t| t.fixations as f64)
            .collect();
        let k = f.len().max(1) as f64;
        let m = f.iter().sum::<f64>() / k;
        let s = (f.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (k - 1.0).max(1.0)).sqrt();
        let half = Z95 * s / k.sqrt();
        mean.push(m);
        sd.push(s);
        mean_ci.push((m - half, m + half));
    }
    let first = trials
        .iter()
        .filter(|t| t.found && t.fixations == 1)
        .count();
    let xs: Vec<f64> = trials.iter().map(|t| t.set_size as f64).collect();
    let ys: Vec<f64> = trials.iter().map(|t| t.fixations as f64).collect();
    let fit = ols(&xs, &ys);
    SearchRow {
        kind,
        mean,
        sd,
        mean_ci,
        first,
        displays: trials.len(),
        rate: first as f64 / trials.len().max(1) as f64,
        rate_ci: wilson(first, trials.len()),
        misses: trials.iter().filter(|t| !t.found).count(),
        slope: fit.slope,
        slope_ci: fit.ci,
        slope_se: fit.se,
    }
}

/// The search experiment: `trials` displays per target kind and set size of
/// [`REPORT_SET_SIZES`], drawn from the class by `seed`, searched by the
/// unbiased model, on every core.
pub fn search_report(trials: usize, seed: u64) -> Result<SearchReport, VisionError> {
    let params = Params::default();
    let rows = SearchKind::ALL
        .iter()
        .map(|&kind| {
            let t = self::trials(kind, &REPORT_SET_SIZES, trials, seed, &params)?;
            Ok(summarise(kind, &REPORT_SET_SIZES, &t))
        })
        .collect::<Result<_, VisionError>>()?;
    Ok(SearchReport {
        set_sizes: REPORT_SET_SIZES.to_vec(),
        trials,
        seed,
        rows,
    })
}

impl SearchReport {
    /// A Markdown summary: pop-out rates and slopes, then mean fixations per set size.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Search with the unbiased model on displays drawn from the class ({} per kind and set size, seed {}; \
             intervals 95%: Wilson for rates, least squares ± 1.96 s.e. for slopes):\n\n\
             | target | first fixation on the target | slope (fixations per item) | not found |\n|---|---|---|---|\n",
            self.trials, self.seed
        );
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {:.1}% [{:.1}, {:.1}] ({}/{}) | {:.3} [{:.3}, {:.3}] | {} |\n",
                r.kind.name(),
                100.0 * r.rate,
                100.0 * r.rate_ci.0,
                100.0 * r.rate_ci.1,
                r.first,
                r.displays,
                r.slope,
                r.slope_ci.0,
                r.slope_ci.1,
                r.misses
            ));
        }
        s.push_str("\nMean fixations until the target (± s.d.; a target not found within as many fixations as items counts as that many):\n\n| target | ");
        for n in &self.set_sizes {
            s.push_str(&format!("{n} items | "));
        }
        s.push_str("\n|---|");
        for _ in &self.set_sizes {
            s.push_str("---|");
        }
        s.push('\n');
        for r in &self.rows {
            s.push_str(&format!("| {} | ", r.kind.name()));
            for (m, sd) in r.mean.iter().zip(&r.sd) {
                s.push_str(&format!("{m:.2} ± {sd:.2} | "));
            }
            s.push('\n');
        }
        s
    }

    /// CSV, one row per kind and set size.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "target,distractors,mean_fixations,sd_fixations,displays,set_size,mean_lo,mean_hi,\
             first_fixation_rate,rate_lo,rate_hi,slope,slope_lo,slope_hi\n",
        );
        for r in &self.rows {
            for (i, n) in self.set_sizes.iter().enumerate() {
                s.push_str(&format!(
                    "{},{},{},{},{},{n},{},{},{},{},{},{},{},{}\n",
                    r.kind.name(),
                    n - 1,
                    r.mean[i],
                    r.sd[i],
                    self.trials,
                    r.mean_ci[i].0,
                    r.mean_ci[i].1,
                    r.rate,
                    r.rate_ci.0,
                    r.rate_ci.1,
                    r.slope,
                    r.slope_ci.0,
                    r.slope_ci.1
                ));
            }
        }
        s
    }
}
