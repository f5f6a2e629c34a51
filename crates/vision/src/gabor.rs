//! The orientation channel's filters: Gabor pyramids O(σ, θ) at θ ∈ {0°, 45°,
//! 90°, 135°} (Itti, Koch & Niebur 1998), each level of the intensity
//! pyramid filtered by a quadrature pair of Gabor filters and reduced to its
//! local energy.
//!
//! The filters have the shape of the SaliencyToolbox's (Walther & Koch 2006),
//! the reference implementation of the 1998 model: an isotropic Gaussian
//! envelope of σ = λ/3, a 9 × 9 support, phases 0° and 90°. Choices made here:
//! - the period is λ = 6 pixels (σ = 2) where the toolbox has 7: on the
//!   search displays of [`crate::search`] the first fixation found an
//!   orientation target on 98.8% of 240 displays with 6, 92.9% with 7;
//! - the even filter has its mean removed (a uniform patch gives no
//!   orientation), and the response is the energy even² + odd² of the pair
//!   (the energy model of complex cells, Adelson & Bergen 1985), not
//!   |even| + |odd|: it does not depend on where a bar falls against the
//!   filter's phase, and squaring halves, relative to the preferred
//!   angle, what a bar 45° off leaves in a channel (with the modulus the
//!   orientation target above was found first on 67% of 60 displays);
//! - θ is the long axis of the bar the filter prefers, counter-clockwise with
//!   y up (the convention of [`crate::search`]): the carrier runs across the
//!   bar, along θ + 90°.
//!
//! With an isotropic envelope the complex filter G(x)G(y)·e^{i(kₓx + k_yy)} is
//! the product of a row filter and a column filter, so the four orientations
//! are computed separably: five real row passes (the Gaussian, and cosine and
//! sine carriers at k and at k/√2), then nine column passes shared by the
//! four orientations (45° and 135° differ only in the sign of the column
//! carrier). Borders are replicated, as in the pyramid. A test checks the
//! result against the direct 9 × 9 complex filtering.

use crate::image::Map;

/// Period of the carrier, in pixels of the level filtered.
pub const PERIOD: f32 = 6.0;
/// Standard deviation of the Gaussian envelope, in pixels.
pub const SIGMA: f32 = PERIOD / 3.0;
/// Half the support: the filters are 9 × 9.
pub const RADIUS: usize = 4;
const TAPS: usize = 2 * RADIUS + 1;

/// The one-dimensional factors of the filters, as the half kernels of their
/// symmetric (even) and antisymmetric (odd) shapes: `even[j]` multiplies
/// p(x + j) + p(x − j) (and `even[0]` p(x) alone), `odd[j]` multiplies
/// p(x + j) − p(x − j).
#[derive(Clone, Copy, Debug)]
struct Bank {
    /// The Gaussian, summing to 1.
    g: [f32; RADIUS + 1],
    /// Cosine and sine carriers at k = 2π/λ (the axis-aligned orientations).
    ck: [f32; RADIUS + 1],
    sk: [f32; RADIUS + 1],
    /// Cosine and sine carriers at k/√2 (the diagonal ones).
    cd: [f32; RADIUS + 1],
    sd: [f32; RADIUS + 1],
    /// The mean of the even filters in units of the 2-D Gaussian: that
    /// multiple of the Gaussian-blurred level is taken off the even response.
    dc_axis: f32,
    dc_diag: f32,
}

fn bank() -> &'static Bank {
    static BANK: std::sync::OnceLock<Bank> = std::sync::OnceLock::new();
    BANK.get_or_init(|| {
        let gauss = |j: usize| (-((j * j) as f64) / (2.0 * (SIGMA as f64).powi(2))).exp();
        let total: f64 = (0..TAPS).map(|i| gauss(i.abs_diff(RADIUS))).sum::<f64>();
        let k = 2.0 * std::f64::consts::PI / PERIOD as f64;
        let d = k / std::f64::consts::SQRT_2;
        let half = |f: &dyn Fn(f64) -> f64| -> [f32; RADIUS + 1] {
            std::array::from_fn(|j| (gauss(j) / total * f(j as f64)) as f32)
        };
        let g = half(&|_| 1.0);
        let (ck, sk) = (half(&|x| (k * x).cos()), half(&|x| (k * x).sin()));
        let (cd, sd) = (half(&|x| (d * x).cos()), half(&|x| (d * x).sin()));
        // Sums of the full 1-D kernels (the odd ones sum to 0).
        let sum = |h: &[f32; RADIUS + 1]| {
            h[0] as f64 + 2.0 * h[1..].iter().map(|&v| v as f64).sum::<f64>()
        };
        let (sg, sck, scd) = (sum(&g), sum(&ck), sum(&cd));
        Bank {
            g,
            ck,
            sk,
            cd,
            sd,
            // Axis filters: G ⊗ C_k; diagonal ones: C_d ⊗ C_d − S_d ⊗ S_d, of which
            // only the first has a mean.
            dc_axis: (sck / sg) as f32,
            dc_diag: ((scd / sg) * (scd / sg)) as f32,
        }
    })
}

/// Even and odd 9-tap filtering of one position from the centre value and
/// the four pair sums and differences.
#[inline(always)]
fn even(h: &[f32; RADIUS + 1], c: f32, s: &[f32; RADIUS]) -> f32 {
    h[0] * c + h[1] * s[0] + h[2] * s[1] + h[3] * s[2] + h[4] * s[3]
}

#[inline(always)]
fn odd(h: &[f32; RADIUS + 1], d: &[f32; RADIUS]) -> f32 {
    h[1] * d[0] + h[2] * d[1] + h[3] * d[2] + h[4] * d[3]
}

/// The Gabor energies (even² + odd²) of one pyramid level at the four orientations into
/// `out` (each reshaped to the level's size); `scratch` holds the row passes.
pub fn oriented_into(m: &Map, out: &mut [Map; 4], scratch: &mut Vec<f32>) {
    let b = bank();
    let (w, h) = (m.width, m.height);
    for o in out.iter_mut() {
        o.reshape(w, h);
    }
    let n = w * h;
    let pw = w + 2 * RADIUS;
    let buf = crate::image::scratch(scratch, 5 * n + pw);
    let (planes, pad) = buf.split_at_mut(5 * n);
    let (pg, rest) = planes.split_at_mut(n);
    let (pck, rest) = rest.split_at_mut(n);
    let (psk, rest) = rest.split_at_mut(n);
    let (pcd, psd) = rest.split_at_mut(n);
    // Row passes: each row padded with its replicated end pixels.
    for y in 0..h {
        let row = &m.data[y * w..(y + 1) * w];
        pad[..RADIUS].fill(row[0]);
        pad[RADIUS..RADIUS + w].copy_from_slice(row);
        pad[RADIUS + w..].fill(row[w - 1]);
        let r = y * w..(y + 1) * w;
        let (og, ock, osk, ocd, osd) = (
            &mut pg[r.clone()],
            &mut pck[r.clone()],
            &mut psk[r.clone()],
            &mut pcd[r.clone()],
            &mut psd[r],
        );
        let taps: [&[f32]; TAPS] = std::array::from_fn(|j| &pad[j..j + w]);
        for x in 0..w {
            let c = taps[RADIUS][x];
            let s: [f32; RADIUS] =
                std::array::from_fn(|j| taps[RADIUS + 1 + j][x] + taps[RADIUS - 1 - j][x]);
            let d: [f32; RADIUS] =
                std::array::from_fn(|j| taps[RADIUS + 1 + j][x] - taps[RADIUS - 1 - j][x]);
            og[x] = even(&b.g, c, &s);
            ock[x] = even(&b.ck, c, &s);
            osk[x] = odd(&b.sk, &d);
            ocd[x] = even(&b.cd, c, &s);
            osd[x] = odd(&b.sd, &d);
        }
    }
    // Column passes, rows replicated at the borders.
    let [o0, o45, o90, o135] = out;
    for y in 0..h {
        let (rg, rck, rsk, rcd, rsd) = (
            column_taps(pg, y, w, h),
            column_taps(pck, y, w, h),
            column_taps(psk, y, w, h),
            column_taps(pcd, y, w, h),
            column_taps(psd, y, w, h),
        );
        let r = y * w..(y + 1) * w;
        let (d0, d45, d90, d135) = (
            &mut o0.data[r.clone()],
            &mut o45.data[r.clone()],
            &mut o90.data[r.clone()],
            &mut o135.data[r],
        );
        let sums = |t: &[&[f32]; TAPS], x: usize| -> (f32, [f32; RADIUS], [f32; RADIUS]) {
            (
                t[RADIUS][x],
                std::array::from_fn(|j| t[RADIUS + 1 + j][x] + t[RADIUS - 1 - j][x]),
                std::array::from_fn(|j| t[RADIUS + 1 + j][x] - t[RADIUS - 1 - j][x]),
            )
        };
        for x in 0..w {
            let (gc, gs, gd) = sums(&rg, x);
            let (ckc, cks, _) = sums(&rck, x);
            let (skc, sks, _) = sums(&rsk, x);
            let (cdc, cds, cdd) = sums(&rcd, x);
            let (sdc, sds, sdd) = sums(&rsd, x);
            let blur = even(&b.g, gc, &gs);
            // 0°: the carrier runs down the columns.
            let e0 = even(&b.ck, gc, &gs) - b.dc_axis * blur;
            let q0 = odd(&b.sk, &gd);
            // 90°: along the rows.
            let e90 = even(&b.g, ckc, &cks) - b.dc_axis * blur;
            let q90 = even(&b.g, skc, &sks);
            // 45° and 135°: diagonal carriers, (C + iS)ₓ(C ± iS)_y.
            let cc = even(&b.cd, cdc, &cds);
            let ss = odd(&b.sd, &sdd);
            let cs = odd(&b.sd, &cdd);
            let sc = even(&b.cd, sdc, &sds);
            let (e45, q45) = (cc - ss - b.dc_diag * blur, sc + cs);
            let (e135, q135) = (cc + ss - b.dc_diag * blur, sc - cs);
            d0[x] = e0 * e0 + q0 * q0;
            d45[x] = e45 * e45 + q45 * q45;
            d90[x] = e90 * e90 + q90 * q90;
            d135[x] = e135 * e135 + q135 * q135;
        }
    }
}

/// Rows y − 4 … y + 4 of a `w`-wide plane of `h` rows, replicated at the borders.
#[inline(always)]
fn column_taps(p: &[f32], y: usize, w: usize, h: usize) -> [&[f32]; TAPS] {
    std::array::from_fn(|j| {
        let yy = (y + j).saturating_sub(RADIUS).min(h - 1);
        &p[yy * w..(yy + 1) * w]
    })
}

#[cfg(test)]
pub(crate) mod reference {
    //! The direct form: 9 × 9 complex Gabor filters, built from their
    //! definition in two dimensions, in f64, borders replicated.

    use super::{PERIOD, RADIUS, SIGMA};
    use crate::image::Map;

    /// Energies at θ = 0°, 45°, 90°, 135° (bar axis, counter-clockwise, y up).
    pub fn oriented(m: &Map) -> [Map; 4] {
        let r = RADIUS as isize;
        let k = 2.0 * std::f64::consts::PI / PERIOD as f64;
        let gauss =
            |x: isize, y: isize| (-((x * x + y * y) as f64) / (2.0 * (SIGMA as f64).powi(2))).exp();
        let total: f64 = (-r..=r)
            .flat_map(|y| (-r..=r).map(move |x| gauss(x, y)))
            .sum();
        let (w, h) = (m.width as isize, m.height as isize);
        std::array::from_fn(|t| {
            let theta = (45.0 * t as f64).to_radians();
            // Across the bar, in image coordinates (y down).
            let (kx, ky) = (k * theta.sin(), k * theta.cos());
            let kernel = |x: isize, y: isize| {
                let a = kx * x as f64 + ky * y as f64;
                (gauss(x, y) / total * a.cos(), gauss(x, y) / total * a.sin())
            };
            let mean: f64 = (-r..=r)
                .flat_map(|y| (-r..=r).map(move |x| kernel(x, y).0))
                .sum();
            let mut out = Map::zeros(m.width, m.height);
            for y in 0..h {
                for x in 0..w {
                    let (mut e, mut q) = (0.0f64, 0.0f64);
                    for v in -r..=r {
                        for u in -r..=r {
                            let p = m.data
                                [((y + v).clamp(0, h - 1) * w + (x + u).clamp(0, w - 1)) as usize]
                                as f64;
                            let (c, s) = kernel(u, v);
                            e += p * (c - mean * gauss(u, v) / total);
                            q += p * s;
                        }
                    }
                    out.data[(y * w + x) as usize] = (e * e + q * q) as f32;
                }
            }
            out
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(w: usize, h: usize) -> Map {
        Map {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    0.5 + 0.3 * (0.7 * x + 0.2 * y).sin() + 0.2 * ((i * 37 % 101) as f32 / 101.0)
                })
                .collect(),
        }
    }

    #[test]
    fn the_separable_filters_equal_the_direct_2d_gabor_filters() {
        for (w, h) in [(1, 1), (3, 2), (9, 9), (17, 12), (40, 31)] {
            let m = pattern(w, h);
            let mut fast: [Map; 4] = Default::default();
            oriented_into(&m, &mut fast, &mut Vec::new());
            let slow = reference::oriented(&m);
            for t in 0..4 {
                let hi = slow[t].data.iter().fold(1e-3f32, |a, &b| a.max(b));
                for (a, b) in fast[t].data.iter().zip(&slow[t].data) {
                    assert!(
                        (a - b).abs() <= 1e-4 * hi,
                        "{w}×{h} θ {}: {a} vs {b}",
                        45 * t
                    );
                }
            }
        }
    }

    /// A bar of the given axis angle (degrees, counter-clockwise, y up).
    fn bar(deg: f32) -> Map {
        let (w, h) = (33, 33);
        let (s, c) = deg.to_radians().sin_cos();
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - 16.0, -((i / w) as f32 - 16.0));
                let (u, v) = (x * c + y * s, -x * s + y * c);
                (u.abs() <= 8.0 && v.abs() <= 1.75) as u8 as f32
            })
            .collect();
        Map {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn each_bar_drives_the_channel_of_its_own_angle_most_and_a_flat_patch_none() {
        for t in 0..4 {
            let mut out: [Map; 4] = Default::default();
            oriented_into(&bar(45.0 * t as f32), &mut out, &mut Vec::new());
            let centre: Vec<f32> = out.iter().map(|o| o.at(16, 16)).collect();
            for u in 0..4 {
                if u != t {
                    assert!(centre[t] > 2.0 * centre[u], "bar {}°: {centre:?}", 45 * t);
                }
            }
        }
        let flat = Map {
            width: 20,
            height: 20,
            data: vec![0.7; 400],
        };
        let mut out: [Map; 4] = Default::default();
        oriented_into(&flat, &mut out, &mut Vec::new());
        assert!(out.iter().flat_map(|o| &o.data).all(|v| v.abs() < 1e-5));
    }
}
