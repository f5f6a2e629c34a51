//! The Itti–Koch–Niebur saliency model (1998), written here, with the top-down
//! bias of the paper's eq. 1 applied inside it.
//!
//! Image → intensity I, red–green and blue–yellow opponency, four orientations
//! → dyadic Gaussian pyramids → centre–surround differences (centres c, surrounds
//! s = c + δ) → 42 feature maps → normalisation N(·) → three conspicuity maps →
//! saliency map → winner-take-all with inhibition of return → fixations.
//!
//! Choices made here, each said where it is made:
//! - orientation is an *oriented pyramid*: the rectified steerable second
//!   derivative of each Gaussian-pyramid level of I (even phase only) at 0°, 45°,
//!   90° and 135°, sharpened by subtracting half of the two neighbouring
//!   angles, rather than Gabor pairs;
//! - colour opponency uses chromaticity (r, g, b divided by r + g + b), so that
//!   R, G, B, Y stay in a fixed range; pixels darker than a tenth of the image's
//!   brightest intensity get no colour;
//! - across-scale differences sample the surround at the centre's pixels;
//!   feature maps are carried to the saliency level by further pyramid steps;
//! - the winner-take-all is an exact argmax (ties to the lowest index), not a
//!   network of integrate-and-fire neurons; inhibition of return zeroes a disc.
//! - images too small for a 9-level pyramid shift every centre and surround down
//!   (see [`Scales`]).

use crate::image::{Image, Map, check_size};
use crate::pyramid::{blur_down, down_to, levels_available, pyramid};
use crate::{Rect, VisionError};

/// The normalisation operator N(·).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Normalization {
    /// Scale to [0, 1], then multiply by (1 − m̄)², m̄ the mean of the other
    /// local maxima above a tenth of the maximum (Itti, Koch & Niebur 1998).
    MaxLocal,
    /// Scale to [0, 1], then iterate M ← |M + M ∗ DoG − C_inh|₊ (Itti & Koch
    /// 2001: σ_ex = 2%, σ_inh = 25% of the map's width, c_ex = 0.5, c_inh = 1.5,
    /// C_inh = 0.02).
    Iterative { iterations: usize },
}

/// Parameters of the bottom-up model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// The normalisation operator.
    pub normalization: Normalization,
    /// Radius of the inhibition of return, as a fraction of the image's longer side.
    pub ior_radius: f32,
    /// Pixels whose intensity is below this fraction of the image's maximum get no colour.
    pub colour_threshold: f32,
}

impl Default for Params {
    fn default() -> Params {
        Params {
            normalization: Normalization::MaxLocal,
            ior_radius: 1.0 / 12.0,
            colour_threshold: 0.1,
        }
    }
}

/// The pyramid levels used for an image: centres, surrounds, the saliency level.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Scales {
    /// Pyramid levels built (0 is the image).
    pub levels: usize,
    /// Centre levels c (the paper's {2, 3, 4}, shifted down for small images).
    pub centres: [usize; 3],
    /// Surround level for each centre and δ ∈ {3, 4}, clamped to the last level.
    pub surrounds: [[usize; 2]; 3],
    /// The level of the saliency map (the coarsest centre).
    pub saliency_level: usize,
    /// How many levels every centre and surround moved down (0 for 512-pixel sides and up).
    pub shift: usize,
    /// Whether some surround was clamped to the coarsest level.
    pub clamped: bool,
}

impl Scales {
    /// The levels for an image of this size: the standard ones when its shorter
    /// side has at least 256 pixels (9 levels), else shifted down by up to two
    /// levels, and surrounds clamped when still too deep. Below 8 pixels on a
    /// side there is no centre–surround structure to compute.
    pub fn for_size(width: usize, height: usize) -> Result<Scales, VisionError> {
        check_size(width, height)?;
        let n = levels_available(width, height);
        if n < 4 {
            return Err(VisionError::TooSmall { width, height });
        }
        // One level down for sides of 64–255 pixels, two below 64: the
        // coarsest centres keep at least 4 × 4 pixels per 32-pixel FOV tile.
        let shift = if n >= 9 {
            0
        } else if n >= 7 {
            1
        } else {
            2
        };
        let c0 = 2 - shift;
        let centres = [c0, c0 + 1, c0 + 2];
        let last = n.min(9) - 1;
        let mut clamped = false;
        let surrounds = centres.map(|c| {
            [3, 4].map(|d| {
                if c + d > last {
                    clamped = true;
                }
                (c + d).min(last)
            })
        });
        let levels = surrounds.iter().flatten().copied().max().unwrap_or(last) + 1;
        Ok(Scales {
            levels: levels.max(c0 + 4),
            centres,
            surrounds,
            saliency_level: c0 + 2,
            shift,
            clamped,
        })
    }

    /// A sentence for the user when the levels are not the standard ones.
    pub fn note(&self) -> Option<String> {
        if self.shift == 0 && !self.clamped {
            return None;
        }
        let mut s = format!(
            "image too small for a 9-level pyramid: centres c ∈ {{{}, {}, {}}} instead of {{2, 3, 4}}, saliency map at level {}",
            self.centres[0], self.centres[1], self.centres[2], self.saliency_level
        );
        if self.clamped {
            s.push_str(&format!(", surrounds clamped to level {}", self.levels - 1));
        }
        Some(s)
    }

    /// The orientation levels GIST reads: the three centres and the one below them.
    pub fn gist_orientation_levels(&self) -> [usize; 4] {
        let c0 = self.centres[0];
        [c0, c0 + 1, c0 + 2, c0 + 3]
    }
}

/// The number of centre–surround pairs per feature.
pub const PAIRS: usize = 6;
/// Orientation angles in degrees.
pub const ORIENTATIONS: [u32; 4] = [0, 45, 90, 135];

/// The feature channels that take a top-down gain (eq. 1's parameter vector).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Gains on the three conspicuity maps: intensity, colour, orientation.
    pub channel: [f32; 3],
    /// Inside colour: red–green, blue–yellow.
    pub colour: [f32; 2],
    /// Inside orientation: 0°, 45°, 90°, 135°.
    pub orientation: [f32; 4],
}

impl Default for Gains {
    fn default() -> Gains {
        Gains {
            channel: [1.0; 3],
            colour: [1.0; 2],
            orientation: [1.0; 4],
        }
    }
}

/// A spatial prior: weight 1 inside a rectangle of the image, `outside` elsewhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prior {
    /// The favoured region, in image pixels.
    pub rect: Rect,
    /// The weight of the rest of the image, in [0, 1].
    pub outside: f32,
}

/// The top-down attention signal b as parameters of the bottom-up model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Bias {
    /// A spatial prior toward one region, if any.
    pub prior: Option<Prior>,
    /// Channel gains.
    pub gains: Gains,
}

/// Everything the early visual stage computes from one image, before any bias:
/// the centre–surround feature maps (for GIST) and the normalised feature maps
/// carried to the saliency level (for the biased saliency map).
#[derive(Clone, Debug)]
pub struct Analysis {
    pub width: usize,
    pub height: usize,
    pub scales: Scales,
    pub params: Params,
    /// Centre–surround maps, six per feature, at their centre levels:
    /// intensity, red–green, blue–yellow, then 0°, 45°, 90°, 135° (42 maps).
    pub feature_maps: Vec<Map>,
    /// Oriented responses at the four GIST levels: `[level][orientation]`.
    pub orientation_maps: Vec<[Map; 4]>,
    /// Signed colour centre–surround maps (red–green, then blue–yellow).
    colour_signed: Vec<Map>,
    /// At the saliency level: Σ N(I), Σ N(RG), Σ N(BY), and per orientation
    /// N(Σ N(O_θ)); computed when a saliency map is first asked for, so that
    /// GIST alone costs no normalisation.
    sums: std::cell::OnceCell<[Map; 7]>,
}

/// A saliency map with its conspicuity maps.
#[derive(Clone, Debug)]
pub struct SaliencyMap {
    /// The (biased) saliency map at the saliency level.
    pub map: Map,
    /// The weighted, normalised conspicuity maps that make it (intensity,
    /// colour, orientation), prior applied: `map` is their mean.
    pub channels: [Map; 3],
    /// Image pixels per map pixel, along x and y.
    pub scale: (f32, f32),
    pub image_width: usize,
    pub image_height: usize,
    ior_radius: f32,
}

/// One fixation of the winner-take-all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fixation {
    /// Centre in image pixels.
    pub x: f32,
    pub y: f32,
    /// The saliency at the winner.
    pub value: f32,
    /// The shares of intensity, colour and orientation in that value (sum 1).
    pub contributions: [f32; 3],
}

/// Compute the feature maps of `img`.
pub fn analyse(img: &Image, params: &Params) -> Result<Analysis, VisionError> {
    let scales = Scales::for_size(img.width, img.height)?;
    let (w, h) = (img.width, img.height);
    let n = w * h;
    let mut int = Map::zeros(w, h);
    for i in 0..n {
        int.data[i] = (img.r[i] + img.g[i] + img.b[i]) * (1.0 / 3.0);
    }
    let imax = int.max();
    let thresh = params.colour_threshold * imax;
    let mut rg = Map::zeros(w, h);
    let mut by = Map::zeros(w, h);
    for i in 0..n {
        let s = img.r[i] + img.g[i] + img.b[i];
        if int.data[i] > thresh && s > 0.0 {
            let inv = 1.0 / s;
            let (r, g, b) = (img.r[i] * inv, img.g[i] * inv, img.b[i] * inv);
            let rr = (r - 0.5 * (g + b)).max(0.0);
            let gg = (g - 0.5 * (r + b)).max(0.0);
            let bb = (b - 0.5 * (r + g)).max(0.0);
            let yy = (0.5 * (r + g) - 0.5 * (r - g).abs() - b).max(0.0);
            rg.data[i] = rr - gg;
            by.data[i] = bb - yy;
        }
    }
    let levels = scales.levels;
    let pi = pyramid(int, levels);
    let prg = pyramid(rg, levels);
    let pby = pyramid(by, levels);
    let c0 = scales.centres[0];
    let mut po: Vec<[Map; 4]> = Vec::with_capacity(levels);
    for (l, level) in pi.iter().enumerate() {
        if l < c0 {
            po.push(std::array::from_fn(|_| Map::zeros(0, 0)));
        } else {
            po.push(oriented(level));
        }
    }
    let mut feature_maps = Vec::with_capacity(42);
    let cs = |p: &[&Map], out: &mut Vec<Map>| {
        for (ci, &c) in scales.centres.iter().enumerate() {
            for &s in &scales.surrounds[ci] {
                out.push(across_scale_diff(p[c], p[s]));
            }
        }
    };
    cs(&pi.iter().collect::<Vec<_>>(), &mut feature_maps);
    // Colour keeps the sign of C(c) − S(s): red-centre and green-centre cells
    // (blue and yellow likewise) are normalised apart, so that one red item
    // among green ones is a single peak in its half (double opponency).
    let mut colour_signed = Vec::with_capacity(12);
    for p in [&prg, &pby] {
        for (ci, &c) in scales.centres.iter().enumerate() {
            for &s in &scales.surrounds[ci] {
                let d = signed_diff(&p[c], &p[s]);
                let mut abs = d.clone();
                abs.data.iter_mut().for_each(|v| *v = v.abs());
                feature_maps.push(abs);
                colour_signed.push(d);
            }
        }
    }
    for t in 0..4 {
        cs(
            &po.iter().map(|l| &l[t]).collect::<Vec<_>>(),
            &mut feature_maps,
        );
    }
    let gist_levels = scales.gist_orientation_levels();
    let orientation_maps = gist_levels
        .iter()
        .map(|&l| {
            if l < po.len() {
                po[l].clone()
            } else {
                let base = blur_down(&pi[pi.len() - 1]);
                oriented(&base)
            }
        })
        .collect();
    Ok(Analysis {
        width: w,
        height: h,
        scales,
        params: *params,
        feature_maps,
        orientation_maps,
        colour_signed,
        sums: std::cell::OnceCell::new(),
    })
}

impl Analysis {
    /// The normalised feature maps summed at the saliency level.
    fn sums(&self) -> &[Map; 7] {
        self.sums.get_or_init(|| {
            let sl = self.scales.saliency_level;
            let to_saliency = |m: &Map, c: usize| down_to(m, sl - c);
            let centre_of = |k: usize| self.scales.centres[(k % PAIRS) / 2];
            let norm = |m: &Map| normalize(m, self.params.normalization);
            let sum_of = |feature: usize| {
                let mut acc: Option<Map> = None;
                for k in feature * PAIRS..(feature + 1) * PAIRS {
                    let n = if feature == 1 || feature == 2 {
                        let d = &self.colour_signed[k - PAIRS];
                        let mut on = norm(&rectified(d, 1.0));
                        add_into(&mut on, &norm(&rectified(d, -1.0)), 1.0);
                        on
                    } else {
                        norm(&self.feature_maps[k])
                    };
                    let m = to_saliency(&n, centre_of(k));
                    acc = Some(match acc {
                        None => m,
                        Some(mut a) => {
                            add_into(&mut a, &m, 1.0);
                            a
                        }
                    });
                }
                // PAIRS ≥ 1 maps per feature, so `acc` is always set.
                acc.unwrap_or_default()
            };
            let sums: [Map; 7] = std::array::from_fn(|f| {
                let s = sum_of(f);
                if f >= 3 { norm(&s) } else { s }
            });
            sums
        })
    }

    /// The saliency map under the top-down signal `bias` (the unbiased map with
    /// `Bias::default()`).
    pub fn saliency(&self, bias: &Bias) -> SaliencyMap {
        let g = &bias.gains;
        let norm = |m: &Map| normalize(m, self.params.normalization);
        let sums = self.sums();
        let mut colour = sums[1].clone();
        scale(&mut colour, g.colour[0]);
        add_into(&mut colour, &sums[2], g.colour[1]);
        let mut orient = sums[3].clone();
        scale(&mut orient, g.orientation[0]);
        for t in 1..4 {
            add_into(&mut orient, &sums[3 + t], g.orientation[t]);
        }
        let mut channels = [norm(&sums[0]), norm(&colour), norm(&orient)];
        let (mw, mh) = (sums[0].width, sums[0].height);
        let sx = self.width as f32 / mw as f32;
        let sy = self.height as f32 / mh as f32;
        for (c, gain) in channels.iter_mut().zip(g.channel) {
            scale(c, gain / 3.0);
        }
        if let Some(p) = bias.prior {
            for c in channels.iter_mut() {
                for y in 0..mh {
                    let cy = (y as f32 + 0.5) * sy;
                    for x in 0..mw {
                        let cx = (x as f32 + 0.5) * sx;
                        if !p.rect.contains(cx, cy) {
                            c.data[y * mw + x] *= p.outside;
                        }
                    }
                }
            }
        }
        let mut map = channels[0].clone();
        add_into(&mut map, &channels[1], 1.0);
        add_into(&mut map, &channels[2], 1.0);
        SaliencyMap {
            map,
            channels,
            scale: (sx, sy),
            image_width: self.width,
            image_height: self.height,
            ior_radius: self.params.ior_radius * self.width.max(self.height) as f32,
        }
    }
}

impl SaliencyMap {
    /// The first `k` fixations of the winner-take-all with inhibition of return
    /// (fewer if the map runs out of salience).
    pub fn fixations(&self, k: usize) -> Vec<Fixation> {
        let mut m = self.map.clone();
        let mut out = Vec::with_capacity(k);
        let (w, h) = (m.width, m.height);
        for _ in 0..k {
            let (i, v) = m.argmax();
            if v <= 0.0 {
                break;
            }
            let (x, y) = (i % w, i / w);
            let parts: [f32; 3] = std::array::from_fn(|c| self.channels[c].data[i]);
            let total: f32 = parts.iter().sum();
            out.push(Fixation {
                x: (x as f32 + 0.5) * self.scale.0,
                y: (y as f32 + 0.5) * self.scale.1,
                value: v,
                contributions: parts.map(|p| if total > 0.0 { p / total } else { 0.0 }),
            });
            // Inhibition of return: zero a disc of the IOR radius around the winner.
            let rx = self.ior_radius / self.scale.0;
            let ry = self.ior_radius / self.scale.1;
            let (x0, x1) = (
                (x as f32 - rx).floor().max(0.0) as usize,
                ((x as f32 + rx).ceil() as usize).min(w - 1),
            );
            let (y0, y1) = (
                (y as f32 - ry).floor().max(0.0) as usize,
                ((y as f32 + ry).ceil() as usize).min(h - 1),
            );
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    let dx = (xx as f32 - x as f32) / rx.max(1e-6);
                    let dy = (yy as f32 - y as f32) / ry.max(1e-6);
                    if dx * dx + dy * dy <= 1.0 {
                        m.data[yy * w + xx] = 0.0;
                    }
                }
            }
        }
        out
    }

    /// The winner of the map in image pixels. A map with no salience anywhere
    /// (a flat image) wins at the centre of `fallback`.
    pub fn winner(&self, fallback: Rect) -> (f32, f32) {
        let (i, v) = self.map.argmax();
        if v <= 0.0 {
            return fallback.centre();
        }
        let w = self.map.width;
        (
            ((i % w) as f32 + 0.5) * self.scale.0,
            ((i / w) as f32 + 0.5) * self.scale.1,
        )
    }

    /// The map resampled to the image size (nearest pixel), scaled to [0, 1].
    pub fn upsampled(&self) -> Map {
        let unit = self.map.to_unit();
        let mut out = Map::zeros(self.image_width, self.image_height);
        for y in 0..self.image_height {
            let my = ((y as f32 / self.scale.1) as usize).min(unit.height - 1);
            for x in 0..self.image_width {
                let mx = ((x as f32 / self.scale.0) as usize).min(unit.width - 1);
                out.data[y * self.image_width + x] = unit.at(mx, my);
            }
        }
        out
    }
}

/// The area of interest AOI = f(I, b) (eq. 2): a `size × size` window around the
/// winner, clipped to `within`.
pub fn aoi(winner: (f32, f32), size: usize, within: Rect) -> Rect {
    let half = size as f32 / 2.0;
    let r = Rect {
        x0: (winner.0 - half).max(0.0).round() as usize,
        y0: (winner.1 - half).max(0.0).round() as usize,
        x1: (winner.0 + half).max(0.0).round() as usize,
        y1: (winner.1 + half).max(0.0).round() as usize,
    };
    let clipped = r.intersect(&within);
    if clipped.is_empty() { within } else { clipped }
}

/// |C(c) − S(s)|, the surround sampled at the centre's pixels.
fn across_scale_diff(centre: &Map, surround: &Map) -> Map {
    let (w, h) = (centre.width, centre.height);
    let mut out = Map::zeros(w, h);
    // Surround pixel of a centre pixel: proportional position, so that
    // rounding of odd sides never reads outside the surround map.
    let xs: Vec<usize> = (0..w)
        .map(|x| (x * surround.width / w).min(surround.width - 1))
        .collect();
    for y in 0..h {
        let sy = (y * surround.height / h).min(surround.height - 1);
        let srow = &surround.data[sy * surround.width..(sy + 1) * surround.width];
        let crow = &centre.data[y * w..(y + 1) * w];
        let orow = &mut out.data[y * w..(y + 1) * w];
        for x in 0..w {
            orow[x] = (crow[x] - srow[xs[x]]).abs();
        }
    }
    out
}

/// C(c) − S(s), signed, the surround sampled at the centre's pixels.
fn signed_diff(centre: &Map, surround: &Map) -> Map {
    let (w, h) = (centre.width, centre.height);
    let mut out = Map::zeros(w, h);
    for y in 0..h {
        let sy = (y * surround.height / h).min(surround.height - 1);
        for x in 0..w {
            let sx = (x * surround.width / w).min(surround.width - 1);
            out.data[y * w + x] = centre.data[y * w + x] - surround.data[sy * surround.width + sx];
        }
    }
    out
}

/// max(0, sign · m).
fn rectified(m: &Map, sign: f32) -> Map {
    let mut out = m.clone();
    out.data.iter_mut().for_each(|v| *v = (*v * sign).max(0.0));
    out
}

/// Rectified steerable second derivatives of a pyramid level at 0°, 45°, 90°
/// and 135° (the bar's long axis, angles counter-clockwise with y up),
/// sharpened by subtracting the neighbouring angles.
fn oriented(m: &Map) -> [Map; 4] {
    let (w, h) = (m.width, m.height);
    let mut out: [Map; 4] = std::array::from_fn(|_| Map::zeros(w, h));
    let d = &m.data;
    for y in 0..h {
        let (ym, yp) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let (rm, r0, rp) = (
            &d[ym * w..ym * w + w],
            &d[y * w..y * w + w],
            &d[yp * w..yp * w + w],
        );
        for x in 0..w {
            let (xm, xp) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let c = r0[x];
            let ixx = r0[xm] - 2.0 * c + r0[xp];
            let iyy = rm[x] - 2.0 * c + rp[x];
            let ixy = 0.25 * (rp[xp] + rm[xm] - rm[xp] - rp[xm]);
            let mean = 0.5 * (ixx + iyy);
            // A bar along θ curves most across it, along θ + 90°. With y down,
            // the direction across a 45° bar is (1, 1)/√2.
            let e = [iyy.abs(), (mean + ixy).abs(), ixx.abs(), (mean - ixy).abs()];
            // The second derivative is tuned as cos²: a bar 45° off still gives
            // half the response. Subtracting half the two neighbouring angles
            // leaves each channel to bars within about 22° of its own angle.
            let i = y * w + x;
            out[0].data[i] = (e[0] - 0.5 * (e[1] + e[3])).max(0.0);
            out[1].data[i] = (e[1] - 0.5 * (e[2] + e[0])).max(0.0);
            out[2].data[i] = (e[2] - 0.5 * (e[3] + e[1])).max(0.0);
            out[3].data[i] = (e[3] - 0.5 * (e[0] + e[2])).max(0.0);
        }
    }
    out
}

fn add_into(a: &mut Map, b: &Map, k: f32) {
    for (x, y) in a.data.iter_mut().zip(&b.data) {
        *x += k * y;
    }
}

fn scale(a: &mut Map, k: f32) {
    a.data.iter_mut().for_each(|v| *v *= k);
}

/// Maps whose maximum is below this hold no structure (rounding of a flat image).
const FLAT: f32 = 1e-6;

/// The normalisation operator N(·).
pub fn normalize(m: &Map, how: Normalization) -> Map {
    let hi = m.max();
    let mut out = m.clone();
    if hi <= FLAT || !hi.is_finite() {
        out.data.iter_mut().for_each(|v| *v = 0.0);
        return out;
    }
    let inv = 1.0 / hi;
    out.data.iter_mut().for_each(|v| *v = (*v * inv).max(0.0));
    match how {
        Normalization::MaxLocal => {
            let mbar = mean_other_local_maxima(&out, 0.1);
            let f = (1.0 - mbar) * (1.0 - mbar);
            out.data.iter_mut().for_each(|v| *v *= f);
        }
        Normalization::Iterative { iterations } => {
            let w = out.width as f32;
            let (sx, si) = ((0.02 * w).max(0.5), (0.25 * w).max(1.0));
            for _ in 0..iterations {
                let ex = gauss_blur(&out, sx);
                let inh = gauss_blur(&out, si);
                for i in 0..out.data.len() {
                    out.data[i] =
                        (out.data[i] + 0.25 * ex.data[i] - 2.25 * inh.data[i] - 0.02).max(0.0);
                }
            }
        }
    }
    out
}

/// Mean of the local maxima above `thresh`, leaving out the global maximum.
/// A plateau counts once: a pixel is a maximum when it beats its neighbours
/// already scanned and is not beaten by those still to come.
fn mean_other_local_maxima(m: &Map, thresh: f32) -> f32 {
    let (w, h) = (m.width, m.height);
    let pw = w + 2;
    // Pad with −∞ so that every pixel has eight neighbours.
    let mut p = vec![f32::NEG_INFINITY; pw * (h + 2)];
    for y in 0..h {
        p[(y + 1) * pw + 1..(y + 1) * pw + 1 + w].copy_from_slice(&m.data[y * w..(y + 1) * w]);
    }
    let gmax = m.max();
    let mut sum = 0.0;
    let mut count = 0usize;
    let mut global_seen = false;
    for y in 1..=h {
        let (up, row, down) = (
            &p[(y - 1) * pw..y * pw],
            &p[y * pw..(y + 1) * pw],
            &p[(y + 1) * pw..(y + 2) * pw],
        );
        for x in 1..=w {
            let v = row[x];
            if v <= thresh {
                continue;
            }
            // Earlier neighbours must be strictly lower, later ones not higher.
            if up[x - 1] >= v || up[x] >= v || up[x + 1] >= v || row[x - 1] >= v {
                continue;
            }
            if row[x + 1] > v || down[x - 1] > v || down[x] > v || down[x + 1] > v {
                continue;
            }
            if !global_seen && v >= gmax {
                global_seen = true;
                continue;
            }
            sum += v;
            count += 1;
        }
    }
    if count == 0 { 0.0 } else { sum / count as f32 }
}

/// Separable Gaussian blur, borders replicated, kernel cut at 3σ.
fn gauss_blur(m: &Map, sigma: f32) -> Map {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let ks: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / ks).collect();
    let (w, h) = (m.width as isize, m.height as isize);
    let mut tmp = Map::zeros(m.width, m.height);
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let xx = (x + j as isize - r).clamp(0, w - 1);
                s += kv * m.data[(y * w + xx) as usize];
            }
            tmp.data[(y * w + x) as usize] = s;
        }
    }
    let mut out = Map::zeros(m.width, m.height);
    for y in 0..h {
        for x in 0..w {
            let mut s = 0.0;
            for (j, kv) in k.iter().enumerate() {
                let yy = (y + j as isize - r).clamp(0, h - 1);
                s += kv * tmp.data[(yy * w + x) as usize];
            }
            out.data[(y * w + x) as usize] = s;
        }
    }
    out
}
