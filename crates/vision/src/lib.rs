//! # glance-vision: the visual units of the paper's Fig. 1
//!
//! The paper draws these boxes with dashed lines ("not implemented yet"); this
//! crate implements them, and knows nothing of maps, learning or states:
//!
//! ```text
//! visual sensor ──► image I ──► early vision: saliency (biased by b) ──► AOI = f(I, b) ──► higher vision
//!  (render)                                   GIST ───────────────────────────────────────►  (recognise)
//! ```
//!
//! - [`render`]: the visual sensor: a 2 × 3-tile field of view as an RGB image,
//!   with its ground truth;
//! - [`saliency`]: the Itti–Koch–Niebur model with the top-down [`saliency::Bias`];
//! - [`gabor`]: the Gabor pyramids of its orientation channel;
//! - [`gist`]: the 544-number GIST vector from the same feature maps;
//! - [`recognise`]: what an AOI holds (no sign, red, green) and the layout from GIST;
//! - [`search`]: search displays for pop-out and conjunction search.
//!
//! The model works on any image:
//!
//! ```
//! use glance_vision::{Image, saliency::{analyse, Bias, Params}};
//!
//! // A grey image with one red square.
//! let mut img = Image::new(128, 96).unwrap();
//! img.fill_rect(0, 0, 128, 96, [0.5, 0.5, 0.5]);
//! img.fill_rect(90, 20, 100, 30, [0.9, 0.1, 0.1]);
//! let analysis = analyse(&img, &Params::default()).unwrap();
//! let fix = analysis.saliency(&Bias::default()).fixations(1);
//! assert!((fix[0].x - 95.0).abs() < 12.0 && (fix[0].y - 25.0).abs() < 12.0);
//! assert_eq!(glance_vision::gist::gist(&analysis).len(), 544);
//! ```

#![allow(clippy::needless_range_loop)]
// Nothing that comes from a file, a flag or an image may panic the library.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod gabor;
pub mod gist;
pub mod image;
pub mod pyramid;
pub mod recognise;
#[cfg(test)]
mod reference;
pub mod render;
pub mod rng;
pub mod saliency;
pub mod search;
mod simd;

pub use image::{Image, Map};

/// What can go wrong with an image.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VisionError {
    #[error("the image is {width}×{height}: it has no pixels")]
    Empty { width: usize, height: usize },
    #[error(
        "the image is {width}×{height}: too small for centre–surround differences; the saliency model needs at least 8×8 pixels"
    )]
    TooSmall { width: usize, height: usize },
    #[error(
        "the image is {width}×{height}: larger than the {} megapixels the model accepts; scale it down first",
        image::MAX_PIXELS >> 20
    )]
    TooLarge { width: usize, height: usize },
    #[error("the pixel buffer holds {got} bytes where {expected} were expected")]
    BufferSize { expected: usize, got: usize },
    #[error("a tile of {0} pixels is too small: use at least 8")]
    TileSize(usize),
}

/// A rectangle `[x0, x1) × [y0, y1)` of image pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Rect {
    /// Whether the point (x, y) lies inside.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        x >= self.x0 as f32 && x < self.x1 as f32 && y >= self.y0 as f32 && y < self.y1 as f32
    }

    /// The centre.
    pub fn centre(&self) -> (f32, f32) {
        (
            (self.x0 + self.x1) as f32 / 2.0,
            (self.y0 + self.y1) as f32 / 2.0,
        )
    }

    /// The overlap of two rectangles (maybe empty).
    pub fn intersect(&self, o: &Rect) -> Rect {
        let x0 = self.x0.max(o.x0);
        let y0 = self.y0.max(o.y0);
        Rect {
            x0,
            y0,
            x1: self.x1.min(o.x1).max(x0),
            y1: self.y1.min(o.y1).max(y0),
        }
    }

    /// No pixel inside.
    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }
}
