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

/// Lanes per chunk: every loop below works on eight pixels at a time, as
/// `[f32; 8]` values that the compiler keeps in vector registers (one AVX2
/// register, or two SSE2 ones).
const L: usize = 8;
type V = [f32; L];

#[inline(always)]
fn ld(s: &[f32], i: usize) -> V {
    let mut v = [0.0; L];
    v.copy_from_slice(&s[i..i + L]);
    v
}

#[inline(always)]
fn add(a: V, b: V) -> V {
    let mut o = [0.0; L];
    for j in 0..L {
        o[j] = a[j] + b[j];
    }
    o
}

#[inline(always)]
fn sub(a: V, b: V) -> V {
    let mut o = [0.0; L];
    for j in 0..L {
        o[j] = a[j] - b[j];
    }
    o
}

/// The even 9-tap filter with half kernel `h` on the centre `c` and the
/// pair sums `s`, the terms added left to right (as a scalar loop would).
#[inline(always)]
fn even(h: &[f32; RADIUS + 1], c: V, s: &[V; RADIUS]) -> V {
    let mut o = [0.0; L];
    for j in 0..L {
        o[j] = h[0] * c[j] + h[1] * s[0][j] + h[2] * s[1][j] + h[3] * s[2][j] + h[4] * s[3][j];
    }
    o
}

/// The odd 9-tap filter with half kernel `h` on the pair differences `d`.
#[inline(always)]
fn odd(h: &[f32; RADIUS + 1], d: &[V; RADIUS]) -> V {
    let mut o = [0.0; L];
    for j in 0..L {
        o[j] = h[1] * d[0][j] + h[2] * d[1][j] + h[3] * d[2][j] + h[4] * d[3][j];
    }
    o
}

/// Nine taps around eight positions: the centres, and the sums and
/// differences of the pairs ± j, from nine slices at offsets −4 … +4.
#[inline(always)]
fn pairs(t: &[&[f32]; TAPS], x: usize) -> (V, [V; RADIUS], [V; RADIUS]) {
    let v: [V; TAPS] = [
        ld(t[0], x),
        ld(t[1], x),
        ld(t[2], x),
        ld(t[3], x),
        ld(t[4], x),
        ld(t[5], x),
        ld(t[6], x),
        ld(t[7], x),
        ld(t[8], x),
    ];
    let s = [
        add(v[5], v[3]),
        add(v[6], v[2]),
        add(v[7], v[1]),
        add(v[8], v[0]),
    ];
    let d = [
        sub(v[5], v[3]),
        sub(v[6], v[2]),
        sub(v[7], v[1]),
        sub(v[8], v[0]),
    ];
    (v[4], s, d)
}

/// Rows y − 4 … y + 4 (replicated at the borders) of a plane of `h` rows
/// kept in a ring of nine rows `stride` apart, row r in slot r mod 9.
#[inline(always)]
fn column(p: &[f32], y: usize, stride: usize, h: usize) -> [&[f32]; TAPS] {
    let at = |j: usize| {
        let slot = (y + j).saturating_sub(RADIUS).min(h - 1) % TAPS;
        &p[slot * stride..(slot + 1) * stride]
    };
    [
        at(0),
        at(1),
        at(2),
        at(3),
        at(4),
        at(5),
        at(6),
        at(7),
        at(8),
    ]
}

/// Store a chunk at `x` of a row of width `w`, only its lanes inside the row.
#[inline(always)]
fn put(row: &mut [f32], x: usize, v: V) {
    let n = (row.len() - x).min(L);
    row[x..x + n].copy_from_slice(&v[..n]);
}

/// The Gabor energies (even² + odd²) of one pyramid level at the four
/// orientations into `out` (each reshaped to the level's size); `scratch`
/// holds the row passes (a ring of the nine rows the column passes read)
/// and the column passes of one row. Rows are worked in chunks of eight
/// pixels, padded to a whole number of chunks (the padding columns are
/// computed from replicated pixels and never stored).
#[inline(always)]
pub fn oriented_into(m: &Map, out: &mut [Map; 4], scratch: &mut Vec<f32>) {
    let b = bank();
    let (w, h) = (m.width, m.height);
    for o in out.iter_mut() {
        o.reshape(w, h);
    }
    let wp = w.div_ceil(L) * L;
    let n = wp * TAPS;
    let pw = wp + 2 * RADIUS;
    let buf = crate::image::scratch(scratch, 5 * n + pw + 9 * wp);
    let (planes, rest) = buf.split_at_mut(5 * n);
    let (pad, rows) = rest.split_at_mut(pw);
    let (pg, rest) = planes.split_at_mut(n);
    let (pck, rest) = rest.split_at_mut(n);
    let (psk, rest) = rest.split_at_mut(n);
    let (pcd, psd) = rest.split_at_mut(n);
    // Row passes, each into its slot of the ring when a column pass first
    // needs it (rows are asked for in increasing order, nine at a time).
    let mut next = 0;
    // Column passes, rows replicated at the borders; one loop per plane pair
    // (few enough streams for the registers), then the energies.
    let (blur, rest) = rows.split_at_mut(wp);
    let (e0, rest) = rest.split_at_mut(wp);
    let (q0, rest) = rest.split_at_mut(wp);
    let (e90, rest) = rest.split_at_mut(wp);
    let (q90, rest) = rest.split_at_mut(wp);
    let (cc, rest) = rest.split_at_mut(wp);
    let (ss, rest) = rest.split_at_mut(wp);
    let (cs, sc) = rest.split_at_mut(wp);
    let [o0, o45, o90, o135] = out;
    for y in 0..h {
        while next < h.min(y + RADIUS + 1) {
            let row = &m.data[next * w..(next + 1) * w];
            pad[..RADIUS].fill(row[0]);
            pad[RADIUS..RADIUS + w].copy_from_slice(row);
            pad[RADIUS + w..].fill(row[w - 1]);
            let at = |j: usize| &pad[j..j + wp];
            let taps = [
                at(0),
                at(1),
                at(2),
                at(3),
                at(4),
                at(5),
                at(6),
                at(7),
                at(8),
            ];
            let r = next % TAPS * wp..(next % TAPS + 1) * wp;
            let (og, ock, osk, ocd, osd) = (
                &mut pg[r.clone()],
                &mut pck[r.clone()],
                &mut psk[r.clone()],
                &mut pcd[r.clone()],
                &mut psd[r],
            );
            for x in (0..wp).step_by(L) {
                let (c, s, d) = pairs(&taps, x);
                og[x..x + L].copy_from_slice(&even(&b.g, c, &s));
                ock[x..x + L].copy_from_slice(&even(&b.ck, c, &s));
                osk[x..x + L].copy_from_slice(&odd(&b.sk, &d));
                ocd[x..x + L].copy_from_slice(&even(&b.cd, c, &s));
                osd[x..x + L].copy_from_slice(&odd(&b.sd, &d));
            }
            next += 1;
        }
        // 0°, the carrier down the columns, and the blur for the means.
        let (pg, pck, psk, pcd, psd) = (&*pg, &*pck, &*psk, &*pcd, &*psd);
        let t = column(pg, y, wp, h);
        for x in (0..wp).step_by(L) {
            let (c, s, d) = pairs(&t, x);
            blur[x..x + L].copy_from_slice(&even(&b.g, c, &s));
            e0[x..x + L].copy_from_slice(&even(&b.ck, c, &s));
            q0[x..x + L].copy_from_slice(&odd(&b.sk, &d));
        }
        // 90°, the carrier along the rows.
        let (tc, ts) = (column(pck, y, wp, h), column(psk, y, wp, h));
        for x in (0..wp).step_by(L) {
            let ((c1, s1, _), (c2, s2, _)) = (pairs(&tc, x), pairs(&ts, x));
            e90[x..x + L].copy_from_slice(&even(&b.g, c1, &s1));
            q90[x..x + L].copy_from_slice(&even(&b.g, c2, &s2));
        }
        // 45° and 135°: diagonal carriers, (C + iS)ₓ(C ± iS)_y.
        let (tc, ts) = (column(pcd, y, wp, h), column(psd, y, wp, h));
        for x in (0..wp).step_by(L) {
            let ((c1, s1, d1), (c2, s2, d2)) = (pairs(&tc, x), pairs(&ts, x));
            cc[x..x + L].copy_from_slice(&even(&b.cd, c1, &s1));
            cs[x..x + L].copy_from_slice(&odd(&b.sd, &d1));
            sc[x..x + L].copy_from_slice(&even(&b.cd, c2, &s2));
            ss[x..x + L].copy_from_slice(&odd(&b.sd, &d2));
        }
        let r = y * w..(y + 1) * w;
        let (d0, d45, d90, d135) = (
            &mut o0.data[r.clone()],
            &mut o45.data[r.clone()],
            &mut o90.data[r.clone()],
            &mut o135.data[r],
        );
        for x in (0..wp).step_by(L) {
            let (bl, a0, z0, a90, z90) =
                (ld(blur, x), ld(e0, x), ld(q0, x), ld(e90, x), ld(q90, x));
            let (vcc, vss, vcs, vsc) = (ld(cc, x), ld(ss, x), ld(cs, x), ld(sc, x));
            let mut v: [V; 4] = [[0.0; L]; 4];
            for j in 0..L {
                let (ea, ed) = (b.dc_axis * bl[j], b.dc_diag * bl[j]);
                let (a, c) = (a0[j] - ea, a90[j] - ea);
                let (e45, q45) = (vcc[j] - vss[j] - ed, vsc[j] + vcs[j]);
                let (e135, q135) = (vcc[j] + vss[j] - ed, vsc[j] - vcs[j]);
                v[0][j] = a * a + z0[j] * z0[j];
                v[1][j] = e45 * e45 + q45 * q45;
                v[2][j] = c * c + z90[j] * z90[j];
                v[3][j] = e135 * e135 + q135 * q135;
            }
            put(d0, x, v[0]);
            put(d45, x, v[1]);
            put(d90, x, v[2]);
            put(d135, x, v[3]);
        }
    }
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
