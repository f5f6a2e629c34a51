//! The Itti–Koch–Niebur saliency model (1998), written here, with the top-down
//! bias of the paper's eq. 1 applied inside it.
//!
//! Image → intensity I, red–green and blue–yellow opponency, four orientations
//! → dyadic Gaussian pyramids → centre–surround differences (centres c, surrounds
//! s = c + δ) → 42 feature maps → normalisation N(·) → three conspicuity maps →
//! saliency map → winner-take-all with inhibition of return → fixations.
//!
//! Choices made here, each said where it is made:
//! - orientation comes from Gabor pyramids as in the 1998 paper: each
//!   Gaussian-pyramid level of I filtered by a quadrature pair of Gabor
//!   filters at 0°, 45°, 90° and 135°, reduced to its energy (see
//!   [`crate::gabor`] for the filters and the choices made there), then
//!   centre–surround and N(·) as for the other features;
//! - colour opponency uses chromaticity (r, g, b divided by r + g + b), so that
//!   R, G, B, Y stay in a fixed range; pixels darker than a tenth of the image's
//!   brightest intensity get no colour;
//! - across-scale differences sample the surround at the centre's pixels;
//!   feature maps are carried to the saliency level by further pyramid steps;
//! - the winner-take-all is an exact argmax (ties to the lowest index), not a
//!   network of integrate-and-fire neurons; inhibition of return zeroes a disc.
//! - images too small for a 9-level pyramid shift every centre and surround down
//!   (see [`Scales`]).

use crate::image::{Image, Map, check_size, max_of, min_of};
use crate::pyramid::{blur_down_into, blur_rows, half, levels_available, tap_rows};
use crate::{Rect, VisionError, simd};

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

    /// The six (centre, surround) pairs, centre by centre.
    pub fn pairs(&self) -> [(usize, usize); PAIRS] {
        std::array::from_fn(|k| (self.centres[k / 2], self.surrounds[k / 2][k % 2]))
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
    /// Intensity centre–surround maps |I(c) − I(s)|, six, at their centre
    /// levels (the colour ones are [`Analysis::colour_maps`]; those of the
    /// four orientations are made only inside N(·), when a saliency map is
    /// first asked for).
    pub feature_maps: Vec<Map>,
    /// Gabor energies at the four GIST levels: `[level][orientation]`.
    pub orientation_maps: Vec<[Map; 4]>,
    /// Signed colour centre–surround maps C(c) − S(s) (red–green, then
    /// blue–yellow): red-centre and green-centre cells are their two halves.
    colour_signed: Vec<Map>,
    /// Gaussian pyramids of intensity, red–green and blue–yellow, by level
    /// (level 0 is kept only when it is a centre).
    pyramids: [Vec<Map>; 3],
    /// Gabor energies below the GIST levels (surrounds only).
    deep_orientation: Vec<[Map; 4]>,
    /// Row buffers of the pyramid steps.
    scratch: Vec<f32>,
    /// Per feature map, its largest value (colour: the largest of C − S and
    /// of S − C), taken when it was made, for N(·).
    tops: Vec<[f32; 2]>,
    /// Buffers of the sums, kept from frame to frame.
    kept: KeptBuffers,
    /// At the saliency level: Σ N(I), Σ N(RG), Σ N(BY), and per orientation
    /// N(Σ N(O_θ)); computed when a saliency map is first asked for, so that
    /// GIST alone costs no normalisation.
    sums: std::sync::OnceLock<[Map; 7]>,
}

/// The buffers [`Analysis::sums`] works in: its row scratch, the three
/// accumulators, an orientation centre–surround map and a level step.
#[derive(Debug, Default)]
struct Kept {
    scratch: Vec<f32>,
    acc: [Map; 3],
    cs: Map,
    m: Map,
}

/// [`Kept`] behind a lock, since the sums are made through `&Analysis` (and
/// an analysis may be shared between threads); a clone starts empty.
#[derive(Debug, Default)]
struct KeptBuffers(std::sync::Mutex<Kept>);

impl Clone for KeptBuffers {
    fn clone(&self) -> KeptBuffers {
        KeptBuffers::default()
    }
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
    let mut a = Analysis {
        width: 0,
        height: 0,
        scales: Scales::for_size(img.width, img.height)?,
        params: *params,
        feature_maps: Vec::new(),
        orientation_maps: Vec::new(),
        colour_signed: Vec::new(),
        pyramids: Default::default(),
        deep_orientation: Vec::new(),
        scratch: Vec::new(),
        tops: Vec::new(),
        kept: KeptBuffers::default(),
        sums: std::sync::OnceLock::new(),
    };
    a.reanalyse(img)?;
    Ok(a)
}

/// The largest intensity (r + g + b) / 3 of an image (0 for a black one).
#[inline(always)]
fn intensity_max(img: &Image) -> f32 {
    let n = img.r.len();
    let (r, g, b) = (&img.r[..n], &img.g[..n], &img.b[..n]);
    let mut lanes = [0.0f32; 8];
    let chunks = r
        .chunks_exact(8)
        .zip(g.chunks_exact(8))
        .zip(b.chunks_exact(8));
    for ((r, g), b) in chunks {
        for j in 0..8 {
            lanes[j] = fmax((r[j] + g[j] + b[j]) * (1.0 / 3.0), lanes[j]);
        }
    }
    for i in n / 8 * 8..n {
        lanes[0] = fmax((r[i] + g[i] + b[i]) * (1.0 / 3.0), lanes[0]);
    }
    lanes.into_iter().fold(0.0, fmax)
}

/// max(a, b) as one instruction (a NaN in `a` gives `b`).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// max(x, 0).
#[inline(always)]
fn relu(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

/// Intensity and the two opponency signals of image row `y`. Colour uses
/// chromaticity (r, g, b divided by r + g + b); pixels no brighter than
/// `thresh` get none.
#[inline(always)]
fn colour_row(img: &Image, y: usize, thresh: f32, int: &mut [f32], rg: &mut [f32], by: &mut [f32]) {
    let w = img.width;
    let o = y * w;
    let (r, g, b) = (&img.r[o..o + w], &img.g[o..o + w], &img.b[o..o + w]);
    let (int, rg, by) = (&mut int[..w], &mut rg[..w], &mut by[..w]);
    // Branch-free, so that the loop vectorises: the division runs for every
    // pixel (a black one has chromaticity 0 whatever it is divided by), and
    // dark pixels are zeroed by a bit mask.
    for x in 0..w {
        let s = r[x] + g[x] + b[x];
        let i = s * (1.0 / 3.0);
        int[x] = i;
        let inv = 1.0 / (s + 1e-30);
        let (cr, cg, cb) = (r[x] * inv, g[x] * inv, b[x] * inv);
        // Broadly tuned R, G, B, Y (Itti, Koch & Niebur 1998).
        let rr = relu(cr - 0.5 * (cg + cb));
        let gg = relu(cg - 0.5 * (cr + cb));
        let bb = relu(cb - 0.5 * (cr + cg));
        let yy = relu(0.5 * (cr + cg) - 0.5 * (cr - cg).abs() - cb);
        let keep = 0u32.wrapping_sub((i > thresh) as u32);
        rg[x] = f32::from_bits((rr - gg).to_bits() & keep);
        by[x] = f32::from_bits((bb - yy).to_bits() & keep);
    }
}

/// Level 1 of the intensity, red–green and blue–yellow pyramids straight from
/// the image: each image row's channels are computed once, into a ring of
/// five rows, and blurred down from there, so that no full-size map is
/// written. Level 0 is kept (as maps) only when it is a centre; without
/// `keep_level1`, level 1 goes the same way (a ring of five of its rows) and
/// level 2 is made instead.
#[inline(always)]
fn first_step(
    img: &Image,
    thresh: f32,
    pyramids: &mut [Vec<Map>; 3],
    keep_level0: bool,
    keep_level1: bool,
    scratch: &mut Vec<f32>,
) {
    let (w, h) = (img.width, img.height);
    if keep_level0 {
        let [pi, prg, pby] = pyramids;
        for p in [&mut *pi, &mut *prg, &mut *pby] {
            p[0].reshape(w, h);
        }
        for y in 0..h {
            let row = y * w..(y + 1) * w;
            colour_row(
                img,
                y,
                thresh,
                &mut pi[0].data[row.clone()],
                &mut prg[0].data[row.clone()],
                &mut pby[0].data[row],
            );
        }
        for p in pyramids.iter_mut() {
            let (lo, hi) = p.split_at_mut(1);
            blur_down_into(&lo[0], &mut hi[0], scratch);
        }
        return;
    }
    let (w1, h1) = half(w, h);
    let (w2, h2) = half(w1, h1);
    for p in pyramids.iter_mut() {
        p[0].reshape(0, 0);
        if keep_level1 {
            p[1].reshape(w1, h1);
        } else {
            p[1].reshape(0, 0);
            p[2].reshape(w2, h2);
        }
    }
    // Rings of five rows: the image's channels, and (when level 1 is not
    // kept) level 1's.
    let buf = crate::image::scratch(scratch, 15 * w + 15 * w1 + 2 * w + 8);
    let (ring0, rest) = buf.split_at_mut(15 * w);
    let (ring1, v) = rest.split_at_mut(15 * w1);
    let mut ring = Ring {
        img,
        thresh,
        rows: ring0,
        tags: [usize::MAX; 5],
    };
    if keep_level1 {
        let [pi, prg, pby] = pyramids;
        for y1 in 0..h1 {
            let r = y1 * w1..(y1 + 1) * w1;
            let out = [
                &mut pi[1].data[r.clone()],
                &mut prg[1].data[r.clone()],
                &mut pby[1].data[r],
            ];
            ring.level1_row(y1, out, v);
        }
        return;
    }
    // Level 2 straight from the level-1 rows, which are never stored whole.
    let mut tags1 = [usize::MAX; 5];
    for y2 in 0..h2 {
        let rows = tap_rows(y2, h1);
        for &y1 in &rows {
            let slot = y1 % 5;
            if tags1[slot] != y1 {
                let chunk = &mut ring1[slot * 3 * w1..(slot + 1) * 3 * w1];
                let (int, rest) = chunk.split_at_mut(w1);
                let (rg, by) = rest.split_at_mut(w1);
                ring.level1_row(y1, [int, rg, by], v);
                tags1[slot] = y1;
            }
        }
        for (k, p) in pyramids.iter_mut().enumerate() {
            let row = |y: usize| &ring1[((y % 5) * 3 + k) * w1..((y % 5) * 3 + k + 1) * w1];
            let src = [
                row(rows[0]),
                row(rows[1]),
                row(rows[2]),
                row(rows[3]),
                row(rows[4]),
            ];
            blur_rows(src, w1, v, &mut p[2].data[y2 * w2..(y2 + 1) * w2]);
        }
    }
}

/// Five image rows of the three channels, for the level-1 rows made from them.
struct Ring<'a> {
    img: &'a Image,
    thresh: f32,
    rows: &'a mut [f32],
    tags: [usize; 5],
}

impl Ring<'_> {
    /// Level-1 row `y1` of the three channels into `out` (rows of half the
    /// image's width); `v` is the blur's scratch. A function, not a closure,
    /// so that it is inlined (and compiled for AVX2 under that entry point).
    #[inline(always)]
    fn level1_row(&mut self, y1: usize, out: [&mut [f32]; 3], v: &mut [f32]) {
        let (w, h) = (self.img.width, self.img.height);
        let rows = tap_rows(y1, h);
        // Five consecutive rows fall in five different slots, and rows are
        // asked for in increasing order, so no row still needed is overwritten.
        for &y in &rows {
            let slot = y % 5;
            if self.tags[slot] != y {
                let chunk = &mut self.rows[slot * 3 * w..(slot + 1) * 3 * w];
                let (int, rest) = chunk.split_at_mut(w);
                let (rg, by) = rest.split_at_mut(w);
                colour_row(self.img, y, self.thresh, int, rg, by);
                self.tags[slot] = y;
            }
        }
        for (k, o) in out.into_iter().enumerate() {
            let at = |y: usize| ((y % 5) * 3 + k) * w;
            let row = |y: usize| &self.rows[at(y)..at(y) + w];
            let src = [
                row(rows[0]),
                row(rows[1]),
                row(rows[2]),
                row(rows[3]),
                row(rows[4]),
            ];
            blur_rows(src, w, v, o);
        }
    }
}

/// The oriented maps of pyramid level `l`.
fn orientation_at<'a>(
    gist: &'a [[Map; 4]],
    deep: &'a [[Map; 4]],
    c0: usize,
    l: usize,
) -> &'a [Map; 4] {
    if l < c0 + 4 {
        &gist[l - c0]
    } else {
        &deep[l - c0 - 4]
    }
}

impl Analysis {
    /// Analyse another image into this analysis, with the same parameters,
    /// reusing its buffers (the visual loop analyses one frame per step).
    pub fn reanalyse(&mut self, img: &Image) -> Result<(), VisionError> {
        let scales = Scales::for_size(img.width, img.height)?;
        let n = img.width * img.height;
        for len in [img.r.len(), img.g.len(), img.b.len()] {
            if len != n {
                return Err(VisionError::BufferSize {
                    expected: n,
                    got: len,
                });
            }
        }
        self.width = img.width;
        self.height = img.height;
        self.sums = std::sync::OnceLock::new();
        #[cfg(target_arch = "x86_64")]
        if simd::avx2() {
            // SAFETY: the processor has AVX2 (checked at run time just now).
            unsafe { compute_avx2(self, img, scales) };
            return Ok(());
        }
        compute(self, img, scales);
        Ok(())
    }

    /// The signed colour centre–surround maps C(c) − S(s), six red–green then
    /// six blue–yellow, at their centre levels.
    pub fn colour_maps(&self) -> &[Map] {
        &self.colour_signed
    }

    /// The same analysis and sums without the AVX2 code path, for the test
    /// that both paths agree bit for bit.
    #[cfg(test)]
    pub(crate) fn reanalyse_baseline(&mut self, img: &Image) -> Result<(), VisionError> {
        let scales = Scales::for_size(img.width, img.height)?;
        self.width = img.width;
        self.height = img.height;
        self.sums = std::sync::OnceLock::new();
        compute(self, img, scales);
        let _ = self.sums.set(sums(self));
        Ok(())
    }

    /// The normalised feature maps summed at the saliency level.
    fn sums(&self) -> &[Map; 7] {
        self.sums.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            if simd::avx2() {
                // SAFETY: the processor has AVX2 (checked at run time just now).
                return unsafe { sums_avx2(self) };
            }
            sums(self)
        })
    }
}

/// The normalised feature maps summed at the saliency level (see
/// [`Analysis::sums`]); inlined like [`compute`].
#[inline(always)]
fn sums(a: &Analysis) -> [Map; 7] {
    let how = a.params.normalization;
    let mut kept = a.kept.0.lock().unwrap_or_else(|e| e.into_inner());
    let Kept {
        scratch,
        acc,
        cs,
        m,
    } = &mut *kept;
    let pairs = a.scales.pairs();
    // A plain loop, not `array::from_fn`: a closure is not inlined for sure,
    // and would run in the baseline build under the AVX2 entry point.
    let mut out: [Map; 7] = Default::default();
    for (f, out) in out.iter_mut().enumerate() {
        // One accumulator per centre level, its buffer kept from frame to
        // frame; the first map added to it overwrites it.
        for (ci, acc) in acc.iter_mut().enumerate() {
            let m = &a.feature_maps[2 * ci];
            acc.reshape(m.width, m.height);
        }
        for k in 0..PAIRS {
            let (acc, first) = (&mut acc[k / 2], k % 2 == 0);
            if f == 1 || f == 2 {
                let d = &a.colour_signed[(f - 1) * PAIRS + k];
                let top = a.tops[f * PAIRS + k];
                add_normalized_half(acc, first, d, 1.0, top[0], how, scratch);
                add_normalized_half(acc, false, d, -1.0, top[1], how, scratch);
            } else if f == 0 {
                let (m, top) = (&a.feature_maps[k], a.tops[k][0]);
                add_normalized_half(acc, first, m, 1.0, top, how, scratch);
            } else {
                // |O_θ(c) − O_θ(s)|, made here into one reused map.
                let (c, s) = pairs[k];
                let (g, d, c0) = (
                    &a.orientation_maps,
                    &a.deep_orientation,
                    a.scales.centres[0],
                );
                let (oc, os) = (orientation_at(g, d, c0, c), orientation_at(g, d, c0, s));
                let top = across_scale(&oc[f - 3], &os[f - 3], cs, false, scratch);
                add_normalized_half(acc, first, cs, 1.0, top[0], how, scratch);
            }
        }
        // Across-scale addition at the saliency level (the coarsest
        // centre). A pyramid step is linear, so stepping the sum of
        // two levels down equals stepping each down and adding.
        let [a0, a1, a2] = &*acc;
        blur_down_into(a0, m, scratch);
        add_into(m, a1, 1.0);
        let mut s = Map::default();
        blur_down_into(m, &mut s, scratch);
        add_into(&mut s, a2, 1.0);
        *out = if f >= 3 { normalize(&s, how) } else { s };
    }
    out
}

/// [`sums`] compiled for AVX2 (see [`compute_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sums_avx2(a: &Analysis) -> [Map; 7] {
    sums(a)
}

impl Analysis {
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

/// The analysis proper: pyramids, Gabor pyramids, centre–surround maps.
/// Inlined into the baseline and the AVX2 entry points alike, with every
/// loop it calls, so that each is compiled for both.
#[inline(always)]
fn compute(a: &mut Analysis, img: &Image, scales: Scales) {
    let levels = scales.levels;
    let c0 = scales.centres[0];
    let thresh = a.params.colour_threshold * intensity_max(img);
    for p in a.pyramids.iter_mut() {
        p.resize_with(levels, Map::default);
    }
    // Level 1 is kept when it is a centre or makes level 0's successor;
    // otherwise level 2 is made from it row by row.
    let keep_level1 = c0 <= 1;
    first_step(
        img,
        thresh,
        &mut a.pyramids,
        c0 == 0,
        keep_level1,
        &mut a.scratch,
    );
    for p in a.pyramids.iter_mut() {
        for l in if keep_level1 { 2 } else { 3 }..levels {
            let (lo, hi) = p.split_at_mut(l);
            blur_down_into(&lo[l - 1], &mut hi[0], &mut a.scratch);
        }
    }
    // The Gabor pyramids, from the centres down (levels ≥ c0 + 4 always exist).
    a.orientation_maps.resize_with(4, Default::default);
    a.deep_orientation
        .resize_with(levels - c0 - 4, Default::default);
    for l in c0..levels {
        let out = if l < c0 + 4 {
            &mut a.orientation_maps[l - c0]
        } else {
            &mut a.deep_orientation[l - c0 - 4]
        };
        crate::gabor::oriented_into(&a.pyramids[0][l], out, &mut a.scratch);
    }
    let pairs = scales.pairs();
    a.feature_maps.resize_with(PAIRS, Map::default);
    a.colour_signed.resize_with(2 * PAIRS, Map::default);
    a.tops.resize(3 * PAIRS, [0.0; 2]);
    let (fm, sc, tops) = (&mut a.feature_maps, &mut a.scratch, &mut a.tops);
    for (k, &(c, s)) in pairs.iter().enumerate() {
        let p = &a.pyramids[0];
        tops[k] = across_scale(&p[c], &p[s], &mut fm[k], false, sc);
    }
    // Colour keeps the sign of C(c) − S(s): red-centre and green-centre cells
    // (blue and yellow likewise) are normalised apart, so that one red item
    // among green ones is a single peak in its half (double opponency).
    for f in 1..3 {
        for (k, &(c, s)) in pairs.iter().enumerate() {
            let p = &a.pyramids[f];
            let i = (f - 1) * PAIRS + k;
            let out = &mut a.colour_signed[i];
            tops[PAIRS + i] = across_scale(&p[c], &p[s], out, true, sc);
        }
    }
    // The orientation centre–surround maps are made when the sums are (only
    // N(·) reads them, and GIST alone does not need them).
    a.scales = scales;
}

/// [`compute`] compiled for AVX2: eight lanes per instruction instead of
/// four. The arithmetic is the same, operation for operation (no fused
/// multiply–add), so the results are the same bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn compute_avx2(a: &mut Analysis, img: &Image, scales: Scales) {
    compute(a, img, scales)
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

/// |C(c) − S(s)| into `out`, the surround sampled at the centre's pixels
/// (proportional position, so that rounding of odd sides never reads outside
/// the surround); with `signed`, C(c) − S(s) instead. Returns the largest
/// value of `out`, or with `signed` the largest of C − S and of S − C (N(·)
/// needs them, and so does not scan the maps for them again).
#[inline(always)]
fn across_scale(
    centre: &Map,
    surround: &Map,
    out: &mut Map,
    signed: bool,
    scratch: &mut Vec<f32>,
) -> [f32; 2] {
    let (w, h) = (centre.width, centre.height);
    let (sw, sh) = (surround.width, surround.height);
    out.reshape(w, h);
    let up = crate::image::scratch(scratch, w);
    let mut last = usize::MAX;
    for y in 0..h {
        let sy = (y * sh / h).min(sh - 1);
        if sy != last {
            // The surround row stretched to the centre's width: column x
            // takes surround column ⌊x·sw/w⌋ (< sw), so surround column s
            // fills x ∈ [⌈s·w/sw⌉, ⌈(s + 1)·w/sw⌉).
            let srow = &surround.data[sy * sw..(sy + 1) * sw];
            let mut x0 = 0;
            for (s, &v) in srow.iter().enumerate() {
                let x1 = ((s + 1) * w).div_ceil(sw).min(w);
                up[x0..x1].fill(v);
                x0 = x1;
            }
            last = sy;
        }
        let row = y * w..(y + 1) * w;
        let c = &centre.data[row.clone()];
        let o = &mut out.data[row];
        if signed {
            for x in 0..w {
                o[x] = c[x] - up[x];
            }
        } else {
            for x in 0..w {
                o[x] = (c[x] - up[x]).abs();
            }
        }
    }
    // The maxima over the whole map once it is made (one reduction, not one
    // per row; the maps are small enough to be still in cache).
    if signed {
        [max_of(&out.data), -min_of(&out.data)]
    } else {
        [max_of(&out.data), f32::NEG_INFINITY]
    }
}

/// max(0, sign · m) into `out`.
#[inline(always)]
fn rectified_into(m: &Map, sign: f32, out: &mut Map) {
    out.reshape(m.width, m.height);
    for (o, v) in out.data.iter_mut().zip(&m.data) {
        *o = relu(*v * sign);
    }
}

#[inline(always)]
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
#[inline(always)]
pub fn normalize(m: &Map, how: Normalization) -> Map {
    match how {
        Normalization::MaxLocal => {
            let mut out = Map::zeros(m.width, m.height);
            add_normalized(&mut out, m, how, &mut Vec::new());
            out
        }
        Normalization::Iterative { iterations } => normalize_iterative(m, iterations),
    }
}

/// `acc += N(m)`. The map-maximum form is a scale factor, N(m) = m · (1 − m̄)² / max,
/// so it is applied without building N(m).
#[inline(always)]
fn add_normalized(acc: &mut Map, m: &Map, how: Normalization, scratch: &mut Vec<f32>) {
    add_normalized_half(acc, false, m, 1.0, max_of(&m.data), how, scratch)
}

/// `acc += N(max(0, sign · m))`, `top` being the largest value of sign · m
/// (known from [`across_scale`]), without building the rectified map; with
/// `first`, `acc = N(…)` (the same numbers as adding to zeros).
#[inline(always)]
fn add_normalized_half(
    acc: &mut Map,
    first: bool,
    m: &Map,
    sign: f32,
    top: f32,
    how: Normalization,
    scratch: &mut Vec<f32>,
) {
    match how {
        Normalization::MaxLocal => {
            let k = max_local_factor(m, sign, top.max(0.0), scratch);
            if k > 0.0 {
                let pairs = acc.data.iter_mut().zip(&m.data);
                if first {
                    pairs.for_each(|(a, v)| *a = k * relu(*v * sign));
                } else {
                    pairs.for_each(|(a, v)| *a += k * relu(*v * sign));
                }
            } else if first {
                acc.data.fill(0.0);
            }
        }
        Normalization::Iterative { iterations } => {
            let mut half = Map::default();
            rectified_into(m, sign, &mut half);
            let n = normalize_iterative(&half, iterations);
            if first {
                acc.data.copy_from_slice(&n.data);
            } else {
                add_into(acc, &n, 1.0)
            }
        }
    }
}

/// The factor of the map-maximum normalisation of max(0, sign · m), whose
/// largest value is `hi`: scale to [0, 1], then multiply by (1 − m̄)², m̄
/// the mean of the other local maxima above a tenth of the maximum (Itti,
/// Koch & Niebur 1998). 0 for a flat map.
#[inline(always)]
fn max_local_factor(m: &Map, sign: f32, hi: f32, scratch: &mut Vec<f32>) -> f32 {
    if hi <= FLAT || !hi.is_finite() {
        return 0.0;
    }
    let mbar = mean_other_local_maxima(m, sign, hi, 0.1 * hi, scratch) / hi;
    (1.0 - mbar) * (1.0 - mbar) / hi
}

/// Iterate M ← |M + M ∗ DoG − C_inh|₊ on M scaled to [0, 1].
fn normalize_iterative(m: &Map, iterations: usize) -> Map {
    let hi = m.max();
    let mut out = m.clone();
    if hi <= FLAT || !hi.is_finite() {
        out.data.iter_mut().for_each(|v| *v = 0.0);
        return out;
    }
    let inv = 1.0 / hi;
    out.data.iter_mut().for_each(|v| *v = relu(*v * inv));
    let w = out.width as f32;
    let (sx, si) = ((0.02 * w).max(0.5), (0.25 * w).max(1.0));
    for _ in 0..iterations {
        let ex = gauss_blur(&out, sx);
        let inh = gauss_blur(&out, si);
        for i in 0..out.data.len() {
            out.data[i] = relu(out.data[i] + 0.25 * ex.data[i] - 2.25 * inh.data[i] - 0.02);
        }
    }
    out
}

/// Mean of the local maxima of max(0, sign · m) above `thresh` (> 0),
/// leaving out the global maximum `gmax`. A plateau counts once: a pixel is a maximum when it beats its
/// neighbours already scanned (row by row) and is not beaten by those still
/// to come. The first pixel holding the global maximum is always such a
/// maximum, so it is left out by subtracting it from the sum.
#[inline(always)]
fn mean_other_local_maxima(
    m: &Map,
    sign: f32,
    gmax: f32,
    thresh: f32,
    scratch: &mut Vec<f32>,
) -> f32 {
    let (w, h) = (m.width, m.height);
    if w == 0 || h == 0 {
        return 0.0;
    }
    // The map laid out flat with a border of −∞ (one column between rows, a
    // row above and below), so that one loop over the whole buffer visits
    // every pixel with all eight neighbours at fixed offsets; beside it, the
    // 3-wide maximum at each position.
    let pw = w + 1;
    let len = pw * (h + 2) + 1;
    let (pad, r3) = crate::image::scratch(scratch, 2 * len).split_at_mut(len);
    pad[..pw + 1].fill(f32::NEG_INFINITY);
    for y in 0..h {
        let at = (y + 1) * pw + 1;
        for (p, v) in pad[at..at + w].iter_mut().zip(&m.data[y * w..(y + 1) * w]) {
            *p = relu(*v * sign);
        }
        pad[at + w] = f32::NEG_INFINITY;
    }
    pad[(h + 1) * pw + 1..].fill(f32::NEG_INFINITY);
    r3[0] = f32::NEG_INFINITY;
    r3[len - 1] = f32::NEG_INFINITY;
    let inner = len - 2;
    for (o, ((l, c), r)) in r3[1..len - 1]
        .iter_mut()
        .zip(pad[..inner].iter().zip(&pad[1..inner + 1]).zip(&pad[2..]))
    {
        *o = fmax(fmax(*l, *c), *r);
    }
    // Pixels are at positions pw + 1 .. len − pw − 1 (border cells included,
    // which never count: they hold −∞).
    let (start, n) = (pw + 1, len - 2 * pw - 2);
    let mid = &pad[start..start + n];
    let (left, right) = (
        &pad[start - 1..start - 1 + n],
        &pad[start + 1..start + 1 + n],
    );
    let (up, down) = (
        &r3[start - pw..start - pw + n],
        &r3[start + pw..start + pw + n],
    );
    // Eight partial sums and counts side by side, so that the scan
    // vectorises; the counts are kept as floats (exact below 2²⁴) and the
    // test as selects, which the compiler turns into vector compares and
    // masks (boolean arithmetic it left scalar).
    let (mut sum, mut count) = ([0.0f32; 8], [0.0f32; 8]);
    #[inline(always)]
    fn visit(v: f32, earlier: f32, later: f32, thresh: f32, sum: &mut f32, count: &mut f32) {
        // Earlier neighbours must be strictly lower, later ones not higher.
        let hit = v > thresh && v > earlier && v >= later;
        *sum += if hit { v } else { 0.0 };
        *count += if hit { 1.0 } else { 0.0 };
    }
    let chunks = mid
        .chunks_exact(8)
        .zip(left.chunks_exact(8))
        .zip(right.chunks_exact(8))
        .zip(up.chunks_exact(8).zip(down.chunks_exact(8)));
    for (((m, l), r), (u, d)) in chunks {
        for j in 0..8 {
            let (earlier, later) = (fmax(u[j], l[j]), fmax(r[j], d[j]));
            visit(m[j], earlier, later, thresh, &mut sum[j], &mut count[j]);
        }
    }
    for x in n / 8 * 8..n {
        let (earlier, later) = (fmax(up[x], left[x]), fmax(right[x], down[x]));
        visit(mid[x], earlier, later, thresh, &mut sum[0], &mut count[0]);
    }
    let (sum, count) = (sum.iter().sum::<f32>(), count.iter().sum::<f32>() as u32);
    if count <= 1 || gmax <= thresh {
        return 0.0;
    }
    (sum - gmax) / (count - 1) as f32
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
