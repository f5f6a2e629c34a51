//! GIST (Siagian & Itti 2007): the rough layout of a scene from the same
//! feature maps as saliency: the means over a 4 × 4 grid of 34 maps (16
//! orientation: the Gabor amplitudes at 4 angles × 4 levels; 12 colour: the
//! magnitudes of the red–green and blue–yellow centre–surround maps; 6
//! intensity centre–surround maps): 544 numbers.

use crate::image::Map;
use crate::saliency::{Analysis, PAIRS};

/// Grid cells per side.
pub const GRID: usize = 4;
/// Maps read: 16 orientation, 12 colour, 6 intensity.
pub const MAPS: usize = 34;
/// Length of the GIST vector.
pub const LEN: usize = MAPS * GRID * GRID;

/// The names of the 34 maps, in vector order (each gives 16 numbers, row by row).
pub fn map_names(a: &Analysis) -> Vec<String> {
    let mut names = Vec::with_capacity(MAPS);
    for l in a.scales.gist_orientation_levels() {
        for t in crate::saliency::ORIENTATIONS {
            names.push(format!("orientation {t}° level {l}"));
        }
    }
    for f in ["red-green", "blue-yellow", "intensity"] {
        for (ci, c) in a.scales.centres.iter().enumerate() {
            for s in a.scales.surrounds[ci] {
                names.push(format!("{f} {c}-{s}"));
            }
        }
    }
    names
}

/// The GIST vector of an analysed image.
pub fn gist(a: &Analysis) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: the processor has AVX2 (checked at run time just now).
        return unsafe { gist_avx2(a) };
    }
    gist_of(a)
}

/// [`gist`] compiled for AVX2 (see [`crate::simd`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gist_avx2(a: &Analysis) -> Vec<f32> {
    gist_of(a)
}

/// The body of [`gist`].
#[inline(always)]
fn gist_of(a: &Analysis) -> Vec<f32> {
    let mut out = Vec::with_capacity(LEN);
    // The Gabor maps hold energies (even² + odd², for saliency); GIST reads
    // their amplitude √(even² + odd²), closer to Siagian & Itti's
    // orientation maps: averaged energies are ruled by a tile's few
    // strongest edges. On 400 noise-free scenes the layout reader read
    // 98.7% of the occupancy digits (92.8% of whole layouts) right from
    // amplitudes, 98.4% (91.3%) from energies.
    for level in &a.orientation_maps {
        for m in level {
            grid_means(m, Read::Sqrt, &mut out);
        }
    }
    // The colour maps are kept signed; GIST reads their magnitude |C − S|.
    for m in a.colour_maps() {
        grid_means(m, Read::Abs, &mut out);
    }
    for m in &a.feature_maps[..PAIRS] {
        grid_means(m, Read::Value, &mut out);
    }
    out
}

/// How a map's values are read into the grid means.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Read {
    Value,
    Abs,
    Sqrt,
}

impl Read {
    #[inline(always)]
    fn of(self, v: f32) -> f32 {
        match self {
            Read::Value => v,
            Read::Abs => v.abs(),
            Read::Sqrt => v.max(0.0).sqrt(),
        }
    }
}

/// Means over a 4 × 4 grid of the values read by `read`; a cell with no pixel of its own (maps narrower
/// than 4) takes the pixel under its centre. Each band of rows is first
/// summed column by column (a vectorised loop), then split into cells.
#[inline(always)]
fn grid_means(m: &Map, read: Read, out: &mut Vec<f32>) {
    let (w, h) = (m.width, m.height);
    let mut cols = [0.0f32; 64];
    let mut heap = Vec::new();
    let cols: &mut [f32] = if w <= cols.len() {
        &mut cols[..w]
    } else {
        heap.resize(w, 0.0);
        &mut heap
    };
    for gy in 0..GRID {
        let (y0, y1) = (gy * h / GRID, (gy + 1) * h / GRID);
        cols.fill(0.0);
        for y in y0..y1 {
            let row = cols.iter_mut().zip(&m.data[y * w..(y + 1) * w]);
            match read {
                Read::Value => row.for_each(|(c, v)| *c += v),
                Read::Abs => row.for_each(|(c, v)| *c += v.abs()),
                Read::Sqrt => row.for_each(|(c, v)| *c += v.max(0.0).sqrt()),
            }
        }
        for gx in 0..GRID {
            let (x0, x1) = (gx * w / GRID, (gx + 1) * w / GRID);
            if x1 <= x0 || y1 <= y0 {
                let cx = ((2 * gx + 1) * w / (2 * GRID)).min(w - 1);
                let cy = ((2 * gy + 1) * h / (2 * GRID)).min(h - 1);
                out.push(read.of(m.at(cx, cy)));
                continue;
            }
            let s: f32 = cols[x0..x1].iter().sum();
            out.push(s / ((x1 - x0) * (y1 - y0)) as f32);
        }
    }
}
