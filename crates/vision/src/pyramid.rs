//! Dyadic Gaussian pyramids with the 5-tap binomial kernel [1 4 6 4 1] / 16.

use crate::image::Map;

/// One pyramid step: blur with the separable binomial kernel (borders
/// replicated) and keep every second pixel. A side of 1 stays 1.
pub fn blur_down(src: &Map) -> Map {
    let (w, h) = (src.width, src.height);
    let (w2, h2) = ((w / 2).max(1), (h / 2).max(1));
    let step_x = if w > 1 { 2 } else { 1 };
    let step_y = if h > 1 { 2 } else { 1 };
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    // Horizontal pass, only at the kept columns.
    let mut tmp = vec![0.0f32; w2 * h];
    for y in 0..h {
        let row = &src.data[y * w..(y + 1) * w];
        let out = &mut tmp[y * w2..(y + 1) * w2];
        for (x2, o) in out.iter_mut().enumerate() {
            let x = (x2 * step_x) as isize;
            if x >= 2 && (x as usize) + 2 < w {
                let x = x as usize;
                *o = (row[x - 2] + row[x + 2] + 4.0 * (row[x - 1] + row[x + 1]) + 6.0 * row[x])
                    * (1.0 / 16.0);
            } else {
                *o = (row[clamp(x - 2, w)]
                    + row[clamp(x + 2, w)]
                    + 4.0 * (row[clamp(x - 1, w)] + row[clamp(x + 1, w)])
                    + 6.0 * row[clamp(x, w)])
                    * (1.0 / 16.0);
            }
        }
    }
    // Vertical pass, only at the kept rows.
    let mut out = Map::zeros(w2, h2);
    for y2 in 0..h2 {
        let y = (y2 * step_y) as isize;
        let rows = [
            clamp(y - 2, h),
            clamp(y - 1, h),
            clamp(y, h),
            clamp(y + 1, h),
            clamp(y + 2, h),
        ];
        let o = &mut out.data[y2 * w2..(y2 + 1) * w2];
        let r: [&[f32]; 5] = rows.map(|ry| &tmp[ry * w2..(ry + 1) * w2]);
        for x in 0..w2 {
            o[x] = (r[0][x] + r[4][x] + 4.0 * (r[1][x] + r[3][x]) + 6.0 * r[2][x]) * (1.0 / 16.0);
        }
    }
    out
}

/// Levels 0..`levels` of the pyramid of `base` (level 0 is `base` itself).
pub fn pyramid(base: Map, levels: usize) -> Vec<Map> {
    let mut out = Vec::with_capacity(levels);
    out.push(base);
    while out.len() < levels {
        let Some(next) = out.last().map(blur_down) else {
            break;
        };
        out.push(next);
    }
    out
}

/// Number of dyadic levels an image of this size has: halving until a side is 1.
pub fn levels_available(width: usize, height: usize) -> usize {
    let m = width.min(height).max(1);
    (usize::BITS - m.leading_zeros()) as usize
}

/// Map `src`, at level `from`, down to level `to` ≥ `from` of the same pyramid.
pub fn down_to(src: &Map, times: usize) -> Map {
    let mut m = src.clone();
    for _ in 0..times {
        m = blur_down(&m);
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
}
