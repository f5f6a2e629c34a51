//! Higher vision: what the area of interest holds (no sign, red light, green
//! light; on maps with road users also a car or a pedestrian), and the layout
//! of the scene (the six occupancy digits) from GIST.
//!
//! All are small hand-written classifiers trained on rendered images with
//! their ground truth: a k-nearest-neighbour recogniser on eight colour and
//! darkness statistics of the AOI, one logistic regression per occupancy
//! digit on the standardised GIST vector, and on maps with road users a
//! second k-nearest-neighbour vote ([`Ground`]) on twelve statistics that
//! tells a car on the road from one parked in front of a building.

use crate::Rect;
use crate::image::{Image, sum_of};
use crate::render::{SignClass, tile_rect};
use crate::saliency::{Analysis, Bias, Prior, aoi};

/// Statistics [`aoi_features`] reads from an AOI.
pub const FEATURES: usize = 12;
/// The statistics the paper's recogniser (none, red, green) uses: the first eight.
pub const SIGN_FEATURES: usize = 8;

/// The AOI statistics: fractions of dark, saturated-red and saturated-green
/// pixels, mean chromaticities, and brightness and contrast relative to the
/// whole image (so that a frame's lighting cancels); then, for telling what
/// stands on a road from what stands on a façade, statistics of the AOI's
/// rim (its outer two pixels, where the tile's ground shows around what
/// stands on it): the saturation of its mean colour, its brightness relative
/// to the image's, the mean brightness step between neighbours along it (a
/// façade's window grid has many, asphalt none), and the same step over the
/// whole AOI.
pub fn aoi_features(img: &Image, r: Rect) -> [f32; FEATURES] {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: the processor has AVX2 (checked at run time just now).
        return unsafe { aoi_features_avx2(img, r) };
    }
    features_of(img, r)
}

/// [`aoi_features`] compiled for AVX2 (see [`crate::simd`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn aoi_features_avx2(img: &Image, r: Rect) -> [f32; FEATURES] {
    features_of(img, r)
}

/// The body of [`aoi_features`].
#[inline(always)]
fn features_of(img: &Image, r: Rect) -> [f32; FEATURES] {
    let n_all = img.r.len() as f32;
    let global = (sum_of(&img.r) + sum_of(&img.g) + sum_of(&img.b)) / (3.0 * n_all);
    let g = global.max(1e-3);
    let (mut dark, mut red, mut green) = (0.0f32, 0.0f32, 0.0f32);
    let (mut cr, mut cg, mut cb) = (0.0f32, 0.0f32, 0.0f32);
    let (mut si, mut sii) = (0.0f32, 0.0f32);
    let mut n = 0.0f32;
    let (x1, y1) = (r.x1.min(img.width), r.y1.min(img.height));
    let rim = |x: usize, y: usize| x < r.x0 + 2 || y < r.y0 + 2 || x + 2 >= x1 || y + 2 >= y1;
    let (mut rim_rgb, mut rim_n, mut rim_steps) = ([0.0f32; 3], 0.0f32, 0.0f32);
    let mut steps = 0.0f32;
    for y in r.y0..y1 {
        let mut left = f32::NAN;
        for x in r.x0..x1 {
            let [pr, pg, pb] = img.get(x, y);
            let s = pr + pg + pb;
            let i = s / 3.0 / g;
            si += i;
            sii += i * i;
            n += 1.0;
            let step = if left.is_finite() {
                (i - left).abs()
            } else {
                0.0
            };
            steps += step;
            left = i;
            if rim(x, y) {
                rim_rgb[0] += pr;
                rim_rgb[1] += pg;
                rim_rgb[2] += pb;
                rim_n += 1.0;
                rim_steps += step;
            }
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
        {
            let m = rim_rgb.map(|c| c / rim_n.max(1.0));
            let (hi, lo) = (m[0].max(m[1]).max(m[2]), m[0].min(m[1]).min(m[2]));
            (hi - lo) / hi.max(1e-3)
        },
        (rim_rgb[0] + rim_rgb[1] + rim_rgb[2]) / (3.0 * rim_n.max(1.0)) / g,
        rim_steps / rim_n.max(1.0),
        steps / n,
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
/// statistics, majority vote over the neighbours' signs), on the first
/// [`SIGN_FEATURES`] statistics (the paper's three classes) or all of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Recogniser {
    /// The statistics it compares: `from..dims` of [`aoi_features`].
    from: usize,
    dims: usize,
    mean: [f32; FEATURES],
    inv_sd: [f32; FEATURES],
    /// The standardised training samples, one column per statistic (so that
    /// the distances to a query vectorise), and their signs.
    columns: [Vec<f32>; FEATURES],
    signs: Vec<SignClass>,
}

/// Neighbours that vote.
const K: usize = 7;
/// Distances computed per block of training samples.
const BLOCK: usize = 256;

impl Recogniser {
    /// Train on (features, class) samples, comparing the first `dims`
    /// statistics (at most [`FEATURES`]).
    pub fn train(samples: &[([f32; FEATURES], SignClass)], dims: usize) -> Recogniser {
        Recogniser::train_on(samples, 0, dims)
    }

    /// Train on (features, class) samples, comparing statistics `from..dims`.
    fn train_on(samples: &[([f32; FEATURES], SignClass)], from: usize, dims: usize) -> Recogniser {
        let dims = dims.clamp(1, FEATURES);
        let from = from.min(dims - 1);
        let n = samples.len().max(1) as f32;
        let mut mean = [0.0; FEATURES];
        for (f, _) in samples {
            for j in 0..dims {
                mean[j] += f[j] / n;
            }
        }
        let mut var = [0.0; FEATURES];
        for (f, _) in samples {
            for j in 0..dims {
                var[j] += (f[j] - mean[j]) * (f[j] - mean[j]) / n;
            }
        }
        let inv_sd = var.map(|v| 1.0 / v.sqrt().max(1e-4));
        let columns = std::array::from_fn(|j| {
            if j >= dims || j < from {
                return Vec::new();
            }
            samples
                .iter()
                .map(|(f, _)| (f[j] - mean[j]) * inv_sd[j])
                .collect()
        });
        Recogniser {
            from,
            dims,
            mean,
            inv_sd,
            columns,
            signs: samples.iter().map(|(_, c)| *c).collect(),
        }
    }

    /// What sign the AOI shows: the majority of the k nearest training AOIs
    /// (ties to the nearest neighbour's sign; equally near samples in
    /// training order).
    pub fn classify(&self, f: &[f32; FEATURES]) -> SignClass {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: the processor has AVX2 (checked at run time just now).
            return unsafe { self.classify_avx2(f) };
        }
        self.nearest(f)
    }

    /// [`Recogniser::classify`] compiled for AVX2 (see [`crate::simd`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn classify_avx2(&self, f: &[f32; FEATURES]) -> SignClass {
        self.nearest(f)
    }

    /// The body of [`Recogniser::classify`].
    #[inline(always)]
    fn nearest(&self, f: &[f32; FEATURES]) -> SignClass {
        let z: [f32; FEATURES] = std::array::from_fn(|j| (f[j] - self.mean[j]) * self.inv_sd[j]);
        let mut best = [(f32::INFINITY, SignClass::None); K];
        let mut d = [0.0f32; BLOCK];
        for start in (0..self.signs.len()).step_by(BLOCK) {
            let end = (start + BLOCK).min(self.signs.len());
            let d = &mut d[..end - start];
            // The first statistic sets the distances, the others add to
            // them (the same numbers as adding all to zeros).
            let f = self.from;
            for (di, x) in d.iter_mut().zip(&self.columns[f][start..end]) {
                *di = (z[f] - x) * (z[f] - x);
            }
            for (col, zj) in self.columns[..self.dims].iter().zip(z).skip(f + 1) {
                for (di, x) in d.iter_mut().zip(&col[start..end]) {
                    *di += (zj - x) * (zj - x);
                }
            }
            // A block none of whose samples is nearer than the k-th best so
            // far cannot change the neighbours (the bound only falls as they
            // are replaced): most blocks, once the first few are seen.
            if crate::image::min_of(d) >= best[K - 1].0 {
                continue;
            }
            for (i, &di) in d.iter().enumerate() {
                if di < best[K - 1].0 {
                    let mut k = K - 1;
                    while k > 0 && best[k - 1].0 > di {
                        best[k] = best[k - 1];
                        k -= 1;
                    }
                    best[k] = (di, self.signs[start + i]);
                }
            }
        }
        let mut votes = [0u32; SignClass::COUNT];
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

/// Whether an area stands on a building's façade or on the road: a
/// k-nearest-neighbour vote as [`Recogniser`]'s, on all the statistics of
/// [`aoi_features`] (the rim's among them). On maps with road users one,
/// trained on AOIs that hold a car, tells a car on the road (a road user)
/// from one parked in front of a building (a distractor); another, trained
/// on whole tiles, reads each tile's occupancy digit.
#[derive(Clone, Debug, PartialEq)]
pub struct Ground(Recogniser);

impl Ground {
    /// Train on (features, the area is on a building) samples.
    pub fn train(samples: &[([f32; FEATURES], bool)]) -> Ground {
        let labelled: Vec<([f32; FEATURES], SignClass)> = samples
            .iter()
            .map(|(f, b)| (*f, if *b { SignClass::Red } else { SignClass::None }))
            .collect();
        Ground(Recogniser::train_on(&labelled, 0, FEATURES))
    }

    /// Whether the area with statistics `f` is on a building (else on the road).
    pub fn building(&self, f: &[f32; FEATURES]) -> bool {
        self.0.classify(f) != SignClass::None
    }
}

/// Σ a·b, with eight partial sums side by side so that it vectorises.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0f32; 8];
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for j in 0..8 {
            lanes[j] += x[j] * y[j];
        }
    }
    let tail: f32 = (n / 8 * 8..n).map(|i| a[i] * b[i]).sum();
    lanes.iter().sum::<f32>() + tail
}

/// Six logistic regressions on the standardised GIST vector, one per occupancy digit.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Per digit (`FL` first): weights on the raw GIST vector (the
    /// standardisation folded in), then the bias.
    weights: Vec<Vec<f32>>,
}

impl Layout {
    /// Train by full-batch gradient descent on (GIST, occupancy bits) samples.
    pub fn train(samples: &[(Vec<f32>, u8)], iterations: usize) -> Layout {
        let samples: Vec<(Vec<f32>, u8)> = samples
            .iter()
            .map(|(x, bits)| (log_features(x), *bits))
            .collect();
        let samples = &samples[..];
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
                    let s = w[d] + dot(&w[..d], zi);
                    let y = (bits >> (5 - b) & 1) as f32;
                    let e = sigmoid(s) - y;
                    let g = &mut grad[b];
                    for (gj, zj) in g[..d].iter_mut().zip(zi) {
                        *gj += e * zj;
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
        // w·z + c with z = (x − mean)·inv_sd is (w·inv_sd)·x + c − Σ w·inv_sd·mean.
        for w in &mut weights {
            let mut bias = w[d];
            for j in 0..d {
                w[j] *= inv_sd[j];
                bias -= w[j] * mean[j];
            }
            w[d] = bias;
        }
        Layout { weights }
    }

    /// The six occupancy bits read from a GIST vector, `FL` most significant.
    pub fn occupancy(&self, gist: &[f32]) -> u8 {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: the processor has AVX2 (checked at run time just now).
            return unsafe { self.occupancy_avx2(gist) };
        }
        self.occupancy_of(gist)
    }

    /// [`Layout::occupancy`] compiled for AVX2 (see [`crate::simd`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn occupancy_avx2(&self, gist: &[f32]) -> u8 {
        self.occupancy_of(gist)
    }

    /// The body of [`Layout::occupancy`].
    #[inline(always)]
    fn occupancy_of(&self, gist: &[f32]) -> u8 {
        let x = log_features(gist);
        let mut out = 0u8;
        for w in &self.weights {
            let d = w.len() - 1;
            let s = w[d] + dot(&w[..d], &x);
            out = out << 1 | (s > 0.0) as u8;
        }
        out
    }
}

/// Scale below which the layout reader's compression is linear.
const LOG_SCALE: f32 = 1e-4;

/// The GIST numbers as the layout reader sees them: asinh(v / 10⁻⁴), their
/// logarithm above 10⁻⁴, so that the regressions weigh ratios of Gabor
/// amplitudes (a road's weak texture against a façade's) rather than their
/// differences, which the brightest tiles dominate.
///
/// Computed here rather than by `f32::asinh`, which calls the C library's
/// `log1pf` and `hypotf` once per number (a tenth of a visual step's time),
/// and whose last bits differ between C libraries: four numbers at a time in
/// f64, asinh a = ln(a + √(a² + 1)) with the logarithm from the exponent and
/// 2 atanh((m − 1)/(m + 1)) for the mantissa m ∈ [√½, √2) (a series to s¹¹,
/// relative error below 10⁻¹⁰), and asinh a = a below 10⁻⁴ (relative error
/// below 2·10⁻⁹), then rounded to f32. Plain arithmetic, no fused
/// multiply–add: the same bits on every x86-64 processor and build (a test
/// holds it within 2 ulp of `f32::asinh`, checks that it is odd, and that
/// its AVX2 build gives the baseline's bits).
#[inline(always)]
pub(crate) fn log_features(v: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0f32; v.len()];
    let chunks = out.chunks_exact_mut(4).zip(v.chunks_exact(4));
    for (o, x) in chunks {
        let mut a = [0.0f64; 4];
        for j in 0..4 {
            a[j] = x[j] as f64 * (1.0 / LOG_SCALE as f64);
        }
        let r = asinh4(a);
        for j in 0..4 {
            o[j] = r[j] as f32;
        }
    }
    let done = v.len() / 4 * 4;
    for (o, x) in out[done..].iter_mut().zip(&v[done..]) {
        let mut a = [0.0f64; 4];
        a[0] = *x as f64 * (1.0 / LOG_SCALE as f64);
        *o = asinh4(a)[0] as f32;
    }
    out
}

/// asinh of four numbers (see [`log_features`]), stage by stage over the
/// four lanes, so that the compiler vectorises each stage (a lane loop with
/// the whole formula in it stayed scalar).
#[inline(always)]
fn asinh4(x: [f64; 4]) -> [f64; 4] {
    const SQRT_2: f64 = std::f64::consts::SQRT_2;
    const LN_2: f64 = std::f64::consts::LN_2;
    // 2⁵², whose bit pattern turns a small integer or-ed into its mantissa
    // into that integer plus 2⁵² (an integer-to-float conversion that
    // vectorises).
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let a = x.map(f64::abs);
    // t = a + √(a² + 1) ≥ 1, so its sign bit is 0 and its biased exponent
    // is bits >> 52.
    let mut t = [0.0f64; 4];
    for j in 0..4 {
        t[j] = a[j] + (a[j] * a[j] + 1.0).sqrt();
    }
    let (mut m, mut e) = ([0.0f64; 4], [0.0f64; 4]);
    for j in 0..4 {
        let bits = t[j].to_bits();
        m[j] = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
        e[j] = f64::from_bits(TWO52.to_bits() | (bits >> 52)) - TWO52 - 1023.0;
    }
    // m ∈ [1, 2); above √2 halve it and count one more power of two.
    for j in 0..4 {
        let big = m[j] > SQRT_2;
        m[j] = if big { 0.5 * m[j] } else { m[j] };
        e[j] = if big { e[j] + 1.0 } else { e[j] };
    }
    let mut out = [0.0f64; 4];
    for j in 0..4 {
        let s = (m[j] - 1.0) / (m[j] + 1.0);
        let z = s * s;
        let series = 1.0
            + z * (1.0 / 3.0
                + z * (1.0 / 5.0 + z * (1.0 / 7.0 + z * (1.0 / 9.0 + z * (1.0 / 11.0)))));
        let ln = e[j] * LN_2 + 2.0 * s * series;
        // Below 10⁻⁴ asinh a = a; ±∞ and NaN are their own asinh.
        let r = if a[j] < 1e-4 { a[j] } else { ln };
        let r = if a[j] < f64::INFINITY { r } else { a[j] };
        out[j] = if x[j] < 0.0 { -r } else { r };
    }
    out
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between two f32 of the same sign.
    fn ulps(a: f32, b: f32) -> u32 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    #[test]
    fn the_layout_readers_asinh_is_within_two_ulp_of_the_c_librarys() {
        // GIST numbers from 0 to far beyond any map's range, 40 per decade,
        // and a pseudo-random spread; odd lengths exercise the tail.
        let mut v = vec![0.0f32];
        for k in -480..=320 {
            v.push(10f32.powf(k as f32 / 40.0));
        }
        let mut s = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..20_001 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            v.push((s >> 40) as f32 / (1u64 << 24) as f32 * 2.0);
        }
        let fast = log_features(&v);
        // The AVX2 build (the one `Layout::occupancy` runs) gives the same bits.
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            #[target_feature(enable = "avx2")]
            unsafe fn log_features_avx2(v: &[f32]) -> Vec<f32> {
                log_features(v)
            }
            // SAFETY: the processor has AVX2 (checked just now).
            let wide = unsafe { log_features_avx2(&v) };
            assert!(
                wide.iter()
                    .zip(&fast)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        let mut worst = 0;
        for (x, f) in v.iter().zip(&fast) {
            let slow = (x / LOG_SCALE).asinh();
            worst = worst.max(ulps(*f, slow));
            assert!(ulps(*f, slow) <= 2, "asinh({x} / 1e-4): {f} against {slow}");
        }
        println!("largest difference: {worst} ulp over {} numbers", v.len());
        // Odd, and the non-finite ones as the library has them.
        let neg: Vec<f32> = v.iter().map(|x| -x).collect();
        for (a, b) in log_features(&neg).iter().zip(&fast) {
            assert_eq!(*a, -*b);
        }
        let odd = log_features(&[f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1.0, 3.0]);
        assert_eq!(odd[..2], [f32::INFINITY, f32::NEG_INFINITY]);
        assert!(odd[2].is_nan());
        // A non-finite number leaves the others of its chunk of four alone.
        assert_eq!(odd[3..], [log_features(&[1.0])[0], log_features(&[3.0])[0]]);
    }
}
