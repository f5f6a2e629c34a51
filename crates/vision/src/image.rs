//! The two buffer types of the visual loop: an RGB image with channels in
//! [0, 1], and a single-channel map (a pyramid level, a feature map, a
//! saliency map).

use crate::VisionError;

/// The largest image the model accepts, in pixels (a 64-megapixel photo).
pub const MAX_PIXELS: usize = 1 << 26;

/// An RGB image, planar, each channel in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub r: Vec<f32>,
    pub g: Vec<f32>,
    pub b: Vec<f32>,
}

impl Image {
    /// A black image; refuses an empty or oversized one.
    pub fn new(width: usize, height: usize) -> Result<Image, VisionError> {
        check_size(width, height)?;
        let n = width * height;
        Ok(Image {
            width,
            height,
            r: vec![0.0; n],
            g: vec![0.0; n],
            b: vec![0.0; n],
        })
    }

    /// From interleaved 8-bit RGB (`width × height × 3` bytes).
    pub fn from_rgb8(width: usize, height: usize, data: &[u8]) -> Result<Image, VisionError> {
        let mut img = Image::new(width, height)?;
        if data.len() != width * height * 3 {
            return Err(VisionError::BufferSize {
                expected: width * height * 3,
                got: data.len(),
            });
        }
        for (i, px) in data.chunks_exact(3).enumerate() {
            img.r[i] = px[0] as f32 / 255.0;
            img.g[i] = px[1] as f32 / 255.0;
            img.b[i] = px[2] as f32 / 255.0;
        }
        Ok(img)
    }

    /// Interleaved 8-bit RGB, each channel clamped to [0, 1] first.
    pub fn to_rgb8(&self) -> Vec<u8> {
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        let mut out = Vec::with_capacity(self.r.len() * 3);
        for i in 0..self.r.len() {
            out.extend_from_slice(&[q(self.r[i]), q(self.g[i]), q(self.b[i])]);
        }
        out
    }

    /// Paint one pixel; outside the image nothing happens.
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, rgb: [f32; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = y as usize * self.width + x as usize;
            self.r[i] = rgb[0];
            self.g[i] = rgb[1];
            self.b[i] = rgb[2];
        }
    }

    /// The pixel at (x, y).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> [f32; 3] {
        let i = y * self.width + x;
        [self.r[i], self.g[i], self.b[i]]
    }

    /// Fill a rectangle `[x0, x1) × [y0, y1)` (clipped).
    #[inline(always)]
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, rgb: [f32; 3]) {
        let (x0, x1) = (x0.max(0) as usize, x1.clamp(0, self.width as i64) as usize);
        let (y0, y1) = (y0.max(0) as usize, y1.clamp(0, self.height as i64) as usize);
        if x1 <= x0 {
            return;
        }
        for y in y0..y1 {
            let row = y * self.width;
            self.r[row + x0..row + x1].fill(rgb[0]);
            self.g[row + x0..row + x1].fill(rgb[1]);
            self.b[row + x0..row + x1].fill(rgb[2]);
        }
    }
}

/// Refuse images the model cannot or should not process.
pub fn check_size(width: usize, height: usize) -> Result<(), VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::Empty { width, height });
    }
    if width.saturating_mul(height) > MAX_PIXELS {
        return Err(VisionError::TooLarge { width, height });
    }
    Ok(())
}

/// A single-channel map.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Map {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Map {
    /// A map of zeros.
    pub fn zeros(width: usize, height: usize) -> Map {
        Map {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// Give the map a new size, keeping its buffer; the values are left as
    /// they are (every caller overwrites them).
    pub fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0.0);
    }

    /// The value at (x, y).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// The largest value, and 0 if every value is below 0 or the map is empty.
    #[inline(always)]
    pub fn max(&self) -> f32 {
        max_of(&self.data).max(0.0)
    }

    /// The index and value of the largest element; ties go to the lowest index.
    pub fn argmax(&self) -> (usize, f32) {
        let mut best = (0, f32::NEG_INFINITY);
        for (i, &v) in self.data.iter().enumerate() {
            if v > best.1 {
                best = (i, v);
            }
        }
        best
    }

    /// The map rescaled to [0, 1] (all zeros when it is flat).
    pub fn to_unit(&self) -> Map {
        let lo = self.data.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = self.data.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut out = self.clone();
        if hi - lo > 0.0 {
            out.data.iter_mut().for_each(|v| *v = (*v - lo) / (hi - lo));
        } else {
            out.data.iter_mut().for_each(|v| *v = 0.0);
        }
        out
    }
}

/// The largest value of a slice (−∞ when empty; NaNs are passed over). Eight
/// running maxima side by side, so that the compiler can vectorise the scan.
#[inline(always)]
pub fn max_of(data: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; 8];
    let chunks = data.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for j in 0..8 {
            lanes[j] = if c[j] > lanes[j] { c[j] } else { lanes[j] };
        }
    }
    for &v in rest {
        lanes[0] = if v > lanes[0] { v } else { lanes[0] };
    }
    lanes.into_iter().fold(f32::NEG_INFINITY, f32::max)
}

/// The smallest value of a slice (+∞ when empty; NaNs are passed over),
/// eight running minima side by side as in [`max_of`].
#[inline(always)]
pub fn min_of(data: &[f32]) -> f32 {
    let mut lanes = [f32::INFINITY; 8];
    let chunks = data.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for j in 0..8 {
            lanes[j] = if c[j] < lanes[j] { c[j] } else { lanes[j] };
        }
    }
    for &v in rest {
        lanes[0] = if v < lanes[0] { v } else { lanes[0] };
    }
    lanes.into_iter().fold(f32::INFINITY, f32::min)
}

/// The sum of a slice, with eight partial sums side by side so that it vectorises.
#[inline(always)]
pub fn sum_of(data: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let chunks = data.chunks_exact(8);
    let rest: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for j in 0..8 {
            lanes[j] += c[j];
        }
    }
    lanes.iter().sum::<f32>() + rest
}

/// The first `n` values of a scratch buffer, grown when too short (and never
/// shrunk, so that alternating sizes cost no refill).
#[inline(always)]
pub(crate) fn scratch(buf: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if buf.len() < n {
        buf.resize(n, 0.0);
    }
    &mut buf[..n]
}
