//! Higher vision: what the area of interest holds (no sign, red light, green
//! light), and the layout of the scene (the six occupancy digits) from GIST.
//!
//! Both are small hand-written classifiers trained on rendered images with
//! their ground truth: a k-nearest-neighbour recogniser on eight colour and
//! darkness statistics of the AOI, and one logistic regression per occupancy
//! digit on the standardised GIST vector.

use crate::Rect;
use crate::image::Image;
use crate::render::{Content, SignClass, tile_rect};
use crate::saliency::{Analysis, Bias, Prior, aoi};

/// Statistics the recogniser reads from an AOI.
pub const FEATURES: usize = 8;

/// The AOI statistics: fractions of dark, saturated-red and saturated-green
/// pixels, mean chromaticities, and brightness and contrast relative to the
/// whole image (so that a frame's lighting cancels).
pub fn aoi_features(img: &Image, r: Rect) -> [f32; FEATURES] {
    let n_all = img.r.len() as f32;
    let global =
        (img.r.iter().sum::<f32>() + img.g.iter().sum::<f32>() + img.b.iter().sum::<f32>())
            / (3.0 * n_all);
    let g = global.max(1e-3);
    let (mut dark, mut red, mut green) = (0.0f32, 0.0f32, 0.0f32);
    let (mut cr, mut cg, mut cb) = (0.0f32, 0.0f32, 0.0f32);
    let (mut si, mut sii) = (0.0f32, 0.0f32);
    let mut n = 0.0f32;
    for y in r.y0..r.y1.min(img.height) {
        for x in r.x0..r.x1.min(img.width) {
            let [pr, pg, pb] = img.get(x, y);
            let s = pr + pg + pb;
            let i = s / 3.0 / g;
            si += i;
            sii += i * i;
            n += 1.0;
            if i < 0.35 {
                dark += 1.0;
            }
            if s > 1e-3 {
                let (a, b, c) = (pr / s, pg / s, pb / s);
                cr += a;
                cg += b;
                cb += c;
                if i > 0.5 {
                    red += (a > 0.6) as u8 as f32;
                    green += (b > 0.58) as u8 as f32;
                }
            }
        }
    }
    let n = n.max(1.0);
    let mean = si / n;
    [
        dark / n,
        red / n,
        green / n,
        cr / n,
        cg / n,
        cb / n,
        mean,
        (sii / n - mean * mean).max(0.0).sqrt(),
    ]
}

/// How attention picks the AOI in the field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttendParams {
    /// Side of the FOV tiles, in pixels.
    pub tile: usize,
    /// Weight of the saliency outside the attended tile (the spatial prior).
    pub outside: f32,
    /// Side of the AOI window, in pixels.
    pub aoi: usize,
}

impl AttendParams {
    /// The defaults for tiles of `tile` pixels: the prior keeps a tenth of the
    /// salience outside the attended tile, and the AOI is one and a half tiles
    /// wide (so that, kept inside the winner's tile, it covers most of it).
    pub fn new(tile: usize) -> AttendParams {
        AttendParams {
            tile,
            outside: 0.1,
            aoi: tile * 3 / 2,
        }
    }
}

/// Top-down: the spatial prior on tile `loc`, the winner of the biased map, and
/// the AOI around it, kept inside the tile that holds the winner.
pub fn attend_top_down(a: &Analysis, loc: usize, p: &AttendParams) -> (usize, Rect) {
    let rect = tile_rect(loc, p.tile);
    let bias = Bias {
        prior: Some(Prior {
            rect,
            outside: p.outside,
        }),
        ..Bias::default()
    };
    let s = a.saliency(&bias);
    let w = s.winner(rect);
    let t = crate::render::tile_at(w.0, w.1, p.tile);
    (t, aoi(w, p.aoi, tile_rect(t, p.tile)))
}

/// Bottom-up only: the winner of the unbiased map, its tile, and the AOI there.
pub fn attend_bottom_up(a: &Analysis, p: &AttendParams) -> (usize, Rect) {
    let s = a.saliency(&Bias::default());
    let w = s.winner(tile_rect(4, p.tile));
    let t = crate::render::tile_at(w.0, w.1, p.tile);
    (t, aoi(w, p.aoi, tile_rect(t, p.tile)))
}

/// A k-nearest-neighbour recogniser of AOI contents (k = 7, standardised
/// statistics, majority vote over the neighbours' signs).
#[derive(Clone, Debug, PartialEq)]
pub struct Recogniser {
    mean: [f32; FEATURES],
    inv_sd: [f32; FEATURES],
    /// The standardised training samples and their contents.
    samples: Vec<([f32; FEATURES], Content)>,
}

/// Neighbours that vote.
const K: usize = 7;

impl Recogniser {
    /// Train on (features, content) samples.
    pub fn train(samples: &[([f32; FEATURES], Content)]) -> Recogniser {
        let n = samples.len().max(1) as f32;
        let mut mean = [0.0; FEATURES];
        for (f, _) in samples {
            for j in 0..FEATURES {
                mean[j] += f[j] / n;
            }
        }
        let mut var = [0.0; FEATURES];
        for (f, _) in samples {
            for j in 0..FEATURES {
                var[j] += (f[j] - mean[j]) * (f[j] - mean[j]) / n;
            }
        }
        let inv_sd = var.map(|v| 1.0 / v.sqrt().max(1e-4));
        let samples = samples
            .iter()
            .map(|(f, c)| (std::array::from_fn(|j| (f[j] - mean[j]) * inv_sd[j]), *c))
            .collect();
        Recogniser {
            mean,
            inv_sd,
            samples,
        }
    }

    /// What sign the AOI shows: the majority of the k nearest training AOIs
    /// (ties to the nearest neighbour's sign).
    pub fn classify(&self, f: &[f32; FEATURES]) -> SignClass {
        let z: [f32; FEATURES] = std::array::from_fn(|j| (f[j] - self.mean[j]) * self.inv_sd[j]);
        let mut best = [(f32::INFINITY, SignClass::None); K];
        for (x, c) in &self.samples {
            let mut d = 0.0;
            for j in 0..FEATURES {
                d += (z[j] - x[j]) * (z[j] - x[j]);
            }
            if d < best[K - 1].0 {
                let mut i = K - 1;
                while i > 0 && best[i - 1].0 > d {
                    best[i] = best[i - 1];
                    i -= 1;
                }
                best[i] = (d, c.sign());
            }
        }
        let mut votes = [0u32; 3];
        for (d, c) in best {
            if d.is_finite() {
                votes[c as usize] += 1;
            }
        }
        let top = *votes.iter().max().unwrap_or(&0);
        if votes.iter().filter(|&&v| v == top).count() > 1 {
            return best[0].1;
        }
        SignClass::ALL[votes.iter().position(|&v| v == top).unwrap_or(0)]
    }
}

/// Six logistic regressions on the standardised GIST vector, one per occupancy digit.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    mean: Vec<f32>,
    inv_sd: Vec<f32>,
    /// Per digit (`FL` first): weights, then the bias.
    weights: Vec<Vec<f32>>,
}

impl Layout {
    /// Train by full-batch gradient descent on (GIST, occupancy bits) samples.
    pub fn train(samples: &[(Vec<f32>, u8)], iterations: usize) -> Layout {
        let d = samples.first().map_or(0, |s| s.0.len());
        let n = samples.len().max(1) as f32;
        let mut mean = vec![0.0f32; d];
        for (x, _) in samples {
            for j in 0..d {
                mean[j] += x[j] / n;
            }
        }
        let mut var = vec![0.0f32; d];
        for (x, _) in samples {
            for j in 0..d {
                var[j] += (x[j] - mean[j]) * (x[j] - mean[j]) / n;
            }
        }
        let inv_sd: Vec<f32> = var.iter().map(|v| 1.0 / v.sqrt().max(1e-6)).collect();
        let z: Vec<Vec<f32>> = samples
            .iter()
            .map(|(x, _)| (0..d).map(|j| (x[j] - mean[j]) * inv_sd[j]).collect())
            .collect();
        let mut weights = vec![vec![0.0f32; d + 1]; 6];
        let lr = 0.5;
        let l2 = 1e-3;
        let mut grad = vec![vec![0.0f32; d + 1]; 6];
        for _ in 0..iterations {
            grad.iter_mut()
                .for_each(|g| g.iter_mut().for_each(|v| *v = 0.0));
            for (zi, (_, bits)) in z.iter().zip(samples) {
                for b in 0..6 {
                    let w = &weights[b];
                    let mut s = w[d];
                    for j in 0..d {
                        s += w[j] * zi[j];
                    }
                    let y = (bits >> (5 - b) & 1) as f32;
                    let e = sigmoid(s) - y;
                    let g = &mut grad[b];
                    for j in 0..d {
                        g[j] += e * zi[j];
                    }
                    g[d] += e;
                }
            }
            for b in 0..6 {
                for j in 0..=d {
                    let reg = if j < d { l2 * weights[b][j] } else { 0.0 };
                    weights[b][j] -= lr * (grad[b][j] / n + reg);
                }
            }
        }
        Layout {
            mean,
            inv_sd,
            weights,
        }
    }

    /// The six occupancy bits read from a GIST vector, `FL` most significant.
    pub fn occupancy(&self, gist: &[f32]) -> u8 {
        let d = self.mean.len();
        let mut out = 0u8;
        for w in &self.weights {
            let mut s = w[d];
            for j in 0..d.min(gist.len()) {
                s += w[j] * (gist[j] - self.mean[j]) * self.inv_sd[j];
            }
            out = out << 1 | (s > 0.0) as u8;
        }
        out
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}
