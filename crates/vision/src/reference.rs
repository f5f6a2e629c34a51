//! A scalar reference of the whole early visual stage, written from the
//! model's definition with none of the fast path's devices (no row rings,
//! chunks, lane maxima, padded scans, kept maxima, fused rectification,
//! separable Gabor filters, AVX2): each step is the direct loop over pixels.
//! The tests hold the fast path to it within 1e-4 of each map's range, and
//! the AVX2 build to the baseline build bit for bit.

use crate::gabor;
use crate::image::{Image, Map};
use crate::saliency::{Analysis, Bias, Params, Scales, analyse};

fn relu(x: f32) -> f32 {
    x.max(0.0)
}

fn map_from(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Map {
    Map {
        width: w,
        height: h,
        data: (0..w * h).map(|i| f(i % w, i / w)).collect(),
    }
}

/// One pyramid step: the 5 × 5 binomial blur with clamped borders at the
/// even pixels.
fn step(m: &Map) -> Map {
    let k = [1.0f32, 4.0, 6.0, 4.0, 1.0];
    let (w, h) = (m.width, m.height);
    let (w2, h2) = ((w / 2).max(1), (h / 2).max(1));
    map_from(w2, h2, |x2, y2| {
        let (x, y) = (
            if w > 1 { 2 * x2 } else { 0 } as isize,
            if h > 1 { 2 * y2 } else { 0 } as isize,
        );
        let mut s = 0.0;
        for (j, kj) in k.iter().enumerate() {
            for (i, ki) in k.iter().enumerate() {
                let yy = (y + j as isize - 2).clamp(0, h as isize - 1) as usize;
                let xx = (x + i as isize - 2).clamp(0, w as isize - 1) as usize;
                s += kj * ki * m.at(xx, yy);
            }
        }
        s / 256.0
    })
}

/// C(c) − S(s), the surround read at ⌊x·sw/w⌋, ⌊y·sh/h⌋.
fn centre_surround(c: &Map, s: &Map) -> Map {
    map_from(c.width, c.height, |x, y| {
        let sx = (x * s.width / c.width).min(s.width - 1);
        let sy = (y * s.height / c.height).min(s.height - 1);
        c.at(x, y) - s.at(sx, sy)
    })
}

/// N(·) of Itti, Koch & Niebur 1998 on a map of values ≥ 0: scaled to [0, 1]
/// and multiplied by (1 − m̄)², m̄ the mean of the local maxima above a tenth
/// of the maximum other than the global one (a plateau counts once: the
/// neighbours scanned before a pixel must be lower, those after not higher).
fn normalise(m: &Map) -> Map {
    let hi = m.data.iter().fold(0.0f32, |a, &b| a.max(b));
    if hi <= 1e-6 {
        return map_from(m.width, m.height, |_, _| 0.0);
    }
    let (w, h) = (m.width as isize, m.height as isize);
    let at = |x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w || y >= h {
            f32::NEG_INFINITY
        } else {
            m.at(x as usize, y as usize)
        }
    };
    let (mut sum, mut count) = (0.0f64, 0usize);
    for y in 0..h {
        for x in 0..w {
            let v = at(x, y);
            let earlier = [
                at(x - 1, y - 1),
                at(x, y - 1),
                at(x + 1, y - 1),
                at(x - 1, y),
            ];
            let later = [
                at(x + 1, y),
                at(x - 1, y + 1),
                at(x, y + 1),
                at(x + 1, y + 1),
            ];
            if v > 0.1 * hi && earlier.iter().all(|&e| v > e) && later.iter().all(|&l| v >= l) {
                sum += v as f64;
                count += 1;
            }
        }
    }
    let mbar = if count > 1 {
        ((sum - hi as f64) / (count - 1) as f64) as f32 / hi
    } else {
        0.0
    };
    let k = (1.0 - mbar) * (1.0 - mbar) / hi;
    map_from(m.width, m.height, |x, y| k * m.at(x, y))
}

fn sum(a: &Map, b: &Map) -> Map {
    map_from(a.width, a.height, |x, y| a.at(x, y) + b.at(x, y))
}

/// Grid means over 4 × 4 cells (a cell without pixels takes the one under its centre).
fn grid(m: &Map, f: impl Fn(f32) -> f32, out: &mut Vec<f32>) {
    let (w, h) = (m.width, m.height);
    for gy in 0..4 {
        for gx in 0..4 {
            let (x0, x1, y0, y1) = (gx * w / 4, (gx + 1) * w / 4, gy * h / 4, (gy + 1) * h / 4);
            if x1 <= x0 || y1 <= y0 {
                let (cx, cy) = (
                    ((2 * gx + 1) * w / 8).min(w - 1),
                    ((2 * gy + 1) * h / 8).min(h - 1),
                );
                out.push(f(m.at(cx, cy)));
                continue;
            }
            let mut s = 0.0f64;
            for y in y0..y1 {
                for x in x0..x1 {
                    s += f(m.at(x, y)) as f64;
                }
            }
            out.push((s / ((x1 - x0) * (y1 - y0)) as f64) as f32);
        }
    }
}

/// The unbiased saliency map and the GIST vector of `img`, with the
/// map-maximum N(·).
pub fn saliency_and_gist(img: &Image, params: &Params) -> (Map, Vec<f32>) {
    let sc = Scales::for_size(img.width, img.height).unwrap();
    let (w, h) = (img.width, img.height);
    let px = |x: usize, y: usize| img.get(x, y);
    let imax = (0..w * h)
        .map(|i| {
            let [r, g, b] = px(i % w, i / w);
            (r + g + b) / 3.0
        })
        .fold(0.0f32, f32::max);
    let thresh = params.colour_threshold * imax;
    let chroma = |x: usize, y: usize| {
        let [r, g, b] = px(x, y);
        let s = r + g + b;
        if s / 3.0 <= thresh || s <= 0.0 {
            return (0.0, 0.0);
        }
        let (r, g, b) = (r / s, g / s, b / s);
        let rr = relu(r - 0.5 * (g + b));
        let gg = relu(g - 0.5 * (r + b));
        let bb = relu(b - 0.5 * (r + g));
        let yy = relu(0.5 * (r + g) - 0.5 * (r - g).abs() - b);
        (rr - gg, bb - yy)
    };
    let base = [
        map_from(w, h, |x, y| {
            let [r, g, b] = px(x, y);
            (r + g + b) / 3.0
        }),
        map_from(w, h, |x, y| chroma(x, y).0),
        map_from(w, h, |x, y| chroma(x, y).1),
    ];
    let pyr: Vec<Vec<Map>> = base
        .into_iter()
        .map(|b| {
            let mut p = vec![b];
            while p.len() < sc.levels {
                let next = step(&p[p.len() - 1]);
                p.push(next);
            }
            p
        })
        .collect();
    let c0 = sc.centres[0];
    let orient: Vec<[Map; 4]> = (0..sc.levels)
        .map(|l| {
            if l < c0 {
                Default::default()
            } else {
                gabor::reference::oriented(&pyr[0][l])
            }
        })
        .collect();
    let pairs = sc.pairs();
    // Per feature (I, RG, BY, O0…O135): the six centre–surround maps.
    let cs = |f: usize, k: usize| -> Map {
        let (c, s) = pairs[k];
        if f < 3 {
            centre_surround(&pyr[f][c], &pyr[f][s])
        } else {
            centre_surround(&orient[c][f - 3], &orient[s][f - 3])
        }
    };
    let sums: Vec<Map> = (0..7)
        .map(|f| {
            let acc: Vec<Map> = (0..3)
                .map(|ci| {
                    let mut a: Option<Map> = None;
                    for k in [2 * ci, 2 * ci + 1] {
                        let d = cs(f, k);
                        let parts = if f == 1 || f == 2 {
                            vec![
                                map_from(d.width, d.height, |x, y| relu(d.at(x, y))),
                                map_from(d.width, d.height, |x, y| relu(-d.at(x, y))),
                            ]
                        } else {
                            vec![map_from(d.width, d.height, |x, y| d.at(x, y).abs())]
                        };
                        for p in parts {
                            let n = normalise(&p);
                            a = Some(match a {
                                None => n,
                                Some(a) => sum(&a, &n),
                            });
                        }
                    }
                    a.unwrap()
                })
                .collect();
            let s = sum(&step(&sum(&step(&acc[0]), &acc[1])), &acc[2]);
            if f >= 3 { normalise(&s) } else { s }
        })
        .collect();
    let colour = sum(&sums[1], &sums[2]);
    let o = sum(&sum(&sums[3], &sums[4]), &sum(&sums[5], &sums[6]));
    let (ni, nc, no) = (normalise(&sums[0]), normalise(&colour), normalise(&o));
    let map = map_from(ni.width, ni.height, |x, y| {
        (ni.at(x, y) + nc.at(x, y) + no.at(x, y)) / 3.0
    });
    let mut g = Vec::new();
    for l in sc.gist_orientation_levels() {
        for m in &orient[l] {
            grid(m, |v| v.max(0.0).sqrt(), &mut g);
        }
    }
    for f in [1, 2, 0] {
        for k in 0..6 {
            grid(&cs(f, k), f32::abs, &mut g);
        }
    }
    (map, g)
}

/// The fast path's unbiased saliency map and GIST vector.
fn fast(a: &Analysis) -> (Map, Vec<f32>) {
    (a.saliency(&Bias::default()).map, crate::gist::gist(a))
}

/// Each value of `got` within `tol` of `want`'s, in units of the largest
/// magnitude of `want` in its block of `block` values.
fn close(got: &[f32], want: &[f32], block: usize, tol: f32) -> Result<(), String> {
    if got.len() != want.len() {
        return Err(format!("{} values, {} expected", got.len(), want.len()));
    }
    for (b, (g, w)) in got.chunks(block).zip(want.chunks(block)).enumerate() {
        let range = w.iter().fold(0.0f32, |a, v| a.max(v.abs())).max(1e-12);
        for (i, (x, y)) in g.iter().zip(w).enumerate() {
            if (x - y).abs() > tol * range {
                return Err(format!("block {b} value {i}: {x} vs {y} (range {range})"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{RenderParams, random_scene, render};
    use crate::search::{SearchKind, Spec, generate};

    /// Images of each pyramid layout: 256 × 256 (centres 2–4, level 1 made
    /// row by row), the visual loop's 96 × 64 (centres 1–3), 40 × 30 (centres
    /// 0–2), and a search display of 320 × 240.
    fn images() -> Vec<Image> {
        let mut out = Vec::new();
        for (tile, seed) in [(32, 3), (85, 4)] {
            out.push(
                render(
                    &random_scene(seed, 0.5, 0.5),
                    &RenderParams {
                        tile,
                        ..RenderParams::default()
                    },
                    seed,
                )
                .unwrap()
                .0,
            );
        }
        let mut sq = Image::new(256, 256).unwrap();
        let street = &out[1];
        for y in 0..256 {
            for x in 0..255 {
                sq.put(x as i64, y as i64, street.get(x, y.min(street.height - 1)));
            }
        }
        out[1] = sq;
        let mut small = Image::new(40, 30).unwrap();
        small.fill_rect(0, 0, 40, 30, [0.3, 0.35, 0.3]);
        small.fill_rect(25, 5, 31, 11, [0.9, 0.2, 0.1]);
        small.fill_rect(4, 18, 16, 21, [0.8, 0.8, 0.8]);
        out.push(small);
        let mut spec = Spec::sample(SearchKind::Conjunction, 20, 9);
        (spec.width, spec.height) = (320, 240);
        out.push(generate(&spec, 9).unwrap().image);
        out
    }

    #[test]
    fn the_fast_path_agrees_with_the_scalar_reference() {
        for img in images() {
            let params = Params::default();
            let a = analyse(&img, &params).unwrap();
            let ((fm, fg), (rm, rg)) = (fast(&a), saliency_and_gist(&img, &params));
            let at = format!("{}×{}", img.width, img.height);
            assert_eq!((fm.width, fm.height), (rm.width, rm.height), "{at}");
            close(&fm.data, &rm.data, rm.data.len(), 1e-4)
                .map_err(|e| format!("{at} saliency: {e}"))
                .unwrap();
            close(&fg, &rg, 16, 1e-4)
                .map_err(|e| format!("{at} GIST: {e}"))
                .unwrap();
        }
    }

    #[test]
    fn the_avx2_and_baseline_builds_agree_bit_for_bit() {
        for img in images() {
            let params = Params::default();
            let fast_build = analyse(&img, &params).unwrap();
            let mut baseline = analyse(&img, &params).unwrap();
            baseline.reanalyse_baseline(&img).unwrap();
            let ((am, ag), (bm, bg)) = (fast(&fast_build), fast(&baseline));
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&am.data),
                bits(&bm.data),
                "{}×{}",
                img.width,
                img.height
            );
            assert_eq!(bits(&ag), bits(&bg), "{}×{}", img.width, img.height);
        }
        // Say which builds were compared (on a machine without AVX2 both are
        // the baseline, and the test compares the baseline with itself).
        #[cfg(target_arch = "x86_64")]
        println!("AVX2 available: {}", crate::simd::avx2());
    }
}
