//! Dyadic Gaussian pyramids with the 5-tap binomial kernel [1 4 6 4 1] / 16.
//!
//! One step blurs separably (borders replicated) and keeps every second pixel,
//! computing only the kept rows and columns: the vertical pass runs at the
//! kept rows only, over whole rows (contiguous, so the compiler vectorises
//! it), then the horizontal pass at the kept columns of that one row.

use crate::image::{Map, scratch};

/// The size of the next level: halved, a side of 1 staying 1.
pub fn half(width: usize, height: usize) -> (usize, usize) {
    ((width / 2).max(1), (height / 2).max(1))
}

/// The five source rows of output row `y2` (replicated at the borders).
#[inline(always)]
pub(crate) fn tap_rows(y2: usize, h: usize) -> [usize; 5] {
    let y = if h > 1 { 2 * y2 } else { 0 } as isize;
    let clamp = |i: isize| i.clamp(0, h as isize - 1) as usize;
    [
        clamp(y - 2),
        clamp(y - 1),
        clamp(y),
        clamp(y + 1),
        clamp(y + 2),
    ]
}

/// Blur five rows vertically and decimate the result horizontally into `out`
/// (`out.len()` = the halved width of the rows, `w`). `v` is scratch of at
/// least 2`w` + 8 values. The vertical pass runs over whole rows into a row
/// with two replicated columns at each end; that row is split into even and
/// odd positions, so that the horizontal pass reads contiguous memory with no
/// border case (each of the three loops vectorises).
#[inline(always)]
pub(crate) fn blur_rows(rows: [&[f32]; 5], w: usize, v: &mut [f32], out: &mut [f32]) {
    let (col, rest) = v[..2 * w + 8].split_at_mut(w + 4);
    // Explicit slices, not `rows.map(…)`: `array::map` is not always inlined,
    // and would run outside the AVX2 build.
    let [r0, r1, r2, r3, r4] = rows;
    let (r0, r1, r2, r3, r4) = (&r0[..w], &r1[..w], &r2[..w], &r3[..w], &r4[..w]);
    let vertical = |x: usize| (r0[x] + r4[x]) + 4.0 * (r1[x] + r3[x]) + 6.0 * r2[x];
    if w < SHORT {
        // A short row: eight columns at a time, then one by one (the
        // compiler's own vector loop takes 32 at a time and would leave most
        // of such a row to its scalar tail).
        let mut x = 0;
        while x + 8 <= w {
            let (a, b, c, d, e) = (ld8(r0, x), ld8(r1, x), ld8(r2, x), ld8(r3, x), ld8(r4, x));
            let mut o = [0.0f32; 8];
            for j in 0..8 {
                o[j] = (a[j] + e[j]) + 4.0 * (b[j] + d[j]) + 6.0 * c[j];
            }
            col[2 + x..10 + x].copy_from_slice(&o);
            x += 8;
        }
        for x in x..w {
            col[2 + x] = vertical(x);
        }
    } else {
        for (x, c) in col[2..w + 2].iter_mut().enumerate() {
            *c = vertical(x);
        }
    }
    (col[0], col[1]) = (col[2], col[2]);
    (col[w + 2], col[w + 3]) = (col[w + 1], col[w + 1]);
    // Padded position p is image column p − 2; even ones go to `e`, odd to `o`.
    let (e, o) = rest.split_at_mut((w + 4).div_ceil(2));
    let pairs = col.chunks_exact(2);
    if let [last] = pairs.remainder() {
        e[(w + 4) / 2] = *last;
    }
    for (j, p) in pairs.enumerate() {
        e[j] = p[0];
        o[j] = p[1];
    }
    // out[i] = [1 4 6 4 1] around column 2i (padded positions 2i … 2i + 4),
    // with the vertical pass's 1/16 folded into 1/256.
    let n = out.len();
    let (e0, e1, e2) = (&e[..n], &e[1..n + 1], &e[2..n + 2]);
    let (o0, o1) = (&o[..n], &o[1..n + 1]);
    let horizontal =
        |k: usize| ((e0[k] + e2[k]) + 4.0 * (o0[k] + o1[k]) + 6.0 * e1[k]) * (1.0 / 256.0);
    if n < SHORT {
        let mut k = 0;
        while k + 8 <= n {
            let (a, b, c, d, f) = (ld8(e0, k), ld8(e1, k), ld8(e2, k), ld8(o0, k), ld8(o1, k));
            let mut r = [0.0f32; 8];
            for j in 0..8 {
                r[j] = ((a[j] + c[j]) + 4.0 * (d[j] + f[j]) + 6.0 * b[j]) * (1.0 / 256.0);
            }
            out[k..k + 8].copy_from_slice(&r);
            k += 8;
        }
        for k in k..n {
            out[k] = horizontal(k);
        }
    } else {
        for (k, dst) in out.iter_mut().enumerate() {
            *dst = horizontal(k);
        }
    }
}

/// Rows shorter than this are filtered in chunks of eight; longer ones by
/// the compiler's vector loop (fewer bounds checks per pixel).
const SHORT: usize = 64;

/// Eight values from `s` at `i`.
#[inline(always)]
fn ld8(s: &[f32], i: usize) -> [f32; 8] {
    let mut v = [0.0; 8];
    v.copy_from_slice(&s[i..i + 8]);
    v
}

/// One pyramid step from `src` into `dst` (resized; its buffer is reused).
/// `buf` is a row buffer, grown as needed.
#[inline(always)]
pub fn blur_down_into(src: &Map, dst: &mut Map, buf: &mut Vec<f32>) {
    let (w, h) = (src.width, src.height);
    let (w2, h2) = half(w, h);
    dst.reshape(w2, h2);
    let v = scratch(buf, 2 * w + 8);
    for y2 in 0..h2 {
        let [a, b, c, d, e] = tap_rows(y2, h);
        let row = |y: usize| &src.data[y * w..(y + 1) * w];
        let rows = [row(a), row(b), row(c), row(d), row(e)];
        blur_rows(rows, w, v, &mut dst.data[y2 * w2..(y2 + 1) * w2]);
    }
}

/// One pyramid step: blur with the separable binomial kernel (borders
/// replicated) and keep every second pixel. A side of 1 stays 1.
pub fn blur_down(src: &Map) -> Map {
    let mut out = Map::default();
    blur_down_into(src, &mut out, &mut Vec::new());
    out
}

/// Levels 0..`levels` of the pyramid of `base` (level 0 is `base` itself).
pub fn pyramid(base: Map, levels: usize) -> Vec<Map> {
    let mut out = vec![base];
    let mut scratch = Vec::new();
    while out.len() < levels {
        let mut next = Map::default();
        if let Some(last) = out.last() {
            blur_down_into(last, &mut next, &mut scratch);
        }
        out.push(next);
    }
    out
}

/// Number of dyadic levels an image of this size has: halving until a side is 1.
pub fn levels_available(width: usize, height: usize) -> usize {
    let m = width.min(height).max(1);
    (usize::BITS - m.leading_zeros()) as usize
}

/// Map `src` `times` pyramid steps down.
pub fn down_to(src: &Map, times: usize) -> Map {
    let mut m = src.clone();
    let mut next = Map::default();
    let mut scratch = Vec::new();
    for _ in 0..times {
        blur_down_into(&m, &mut next, &mut scratch);
        std::mem::swap(&mut m, &mut next);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_stays_constant_and_sizes_halve() {
        let m = Map {
            width: 13,
            height: 8,
            data: vec![0.25; 104],
        };
        let p = pyramid(m, 5);
        assert_eq!(
            p.iter().map(|m| (m.width, m.height)).collect::<Vec<_>>(),
            [(13, 8), (6, 4), (3, 2), (1, 1), (1, 1)]
        );
        for level in &p {
            assert!(level.data.iter().all(|v| (v - 0.25).abs() < 1e-7));
        }
        assert_eq!(levels_available(96, 64), 7);
        assert_eq!(levels_available(640, 480), 9);
        assert_eq!(levels_available(1, 1), 1);
    }

    /// The direct form: blur every pixel with clamped indices, then keep the
    /// even ones.
    fn reference(src: &Map) -> Map {
        let (w, h) = (src.width as isize, src.height as isize);
        let k = [1.0, 4.0, 6.0, 4.0, 1.0];
        let (w2, h2) = half(src.width, src.height);
        let mut out = Map::zeros(w2, h2);
        for y2 in 0..h2 {
            for x2 in 0..w2 {
                let (x, y) = (
                    if w > 1 { 2 * x2 as isize } else { 0 },
                    if h > 1 { 2 * y2 as isize } else { 0 },
                );
                let mut s = 0.0f64;
                for (j, kj) in k.iter().enumerate() {
                    for (i, ki) in k.iter().enumerate() {
                        let yy = (y + j as isize - 2).clamp(0, h - 1);
                        let xx = (x + i as isize - 2).clamp(0, w - 1);
                        s += kj * ki * src.data[(yy * w + xx) as usize] as f64;
                    }
                }
                out.data[y2 * w2 + x2] = (s / 256.0) as f32;
            }
        }
        out
    }

    #[test]
    fn one_step_equals_the_direct_blur_and_subsample_at_every_size() {
        for (w, h) in [
            (1, 1),
            (1, 7),
            (2, 2),
            (3, 5),
            (4, 9),
            (5, 6),
            (13, 8),
            (40, 3),
        ] {
            let data = (0..w * h)
                .map(|i| ((i * 37 % 101) as f32 / 101.0).sin())
                .collect();
            let m = Map {
                width: w,
                height: h,
                data,
            };
            let (fast, slow) = (blur_down(&m), reference(&m));
            assert_eq!((fast.width, fast.height), (slow.width, slow.height));
            for (a, b) in fast.data.iter().zip(&slow.data) {
                assert!((a - b).abs() < 1e-5, "{w}×{h}: {a} vs {b}");
            }
        }
    }
}
