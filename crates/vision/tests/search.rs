//! Search displays drawn from the class (issue 16): feature targets pop out on
//! the first fixation, a conjunction target takes more fixations as the set
//! grows, and a tilted target is the orientation channel's own peak. No
//! learning; every display is seeded.

use glance_vision::saliency::{Bias, Params, analyse};
use glance_vision::search::{
    IMAGE_SIZES, SET_SIZES, SearchKind, Shape, Spec, generate, ols, summarise, trials, wilson,
};

const SEED: u64 = 16;

#[test]
fn feature_targets_pop_out_on_the_first_fixation_of_generated_displays() {
    // Every set size from 4 to 40, six displays each: 222 displays per kind,
    // of every image size, shape, contrast and base angle of the class.
    let sizes: Vec<usize> = SET_SIZES.collect();
    for (kind, least) in [
        (SearchKind::Orientation, 0.95),
        (SearchKind::Colour, 0.98),
        (SearchKind::Luminance, 0.98),
    ] {
        let t = trials(kind, &sizes, 6, SEED, &Params::default()).unwrap();
        let r = summarise(kind, &sizes, &t);
        println!(
            "{}: first fixation on the target {}/{} = {:.3} [{:.3}, {:.3}]",
            kind.name(),
            r.first,
            r.displays,
            r.rate,
            r.rate_ci.0,
            r.rate_ci.1
        );
        assert!(r.displays >= 200);
        assert!(r.rate >= least, "{}: {r:?}", kind.name());
    }
}

#[test]
fn a_conjunction_target_takes_more_fixations_as_the_set_grows() {
    let sizes = [5, 10, 20, 30, 40];
    let t = trials(
        SearchKind::Conjunction,
        &sizes,
        40,
        SEED,
        &Params::default(),
    )
    .unwrap();
    let conj = summarise(SearchKind::Conjunction, &sizes, &t);
    let t = trials(SearchKind::Colour, &sizes, 8, SEED, &Params::default()).unwrap();
    let colour = summarise(SearchKind::Colour, &sizes, &t);
    println!(
        "conjunction: slope {:.3} [{:.3}, {:.3}] fixations per item over {} displays, means {:?}; colour slope {:.4}",
        conj.slope, conj.slope_ci.0, conj.slope_ci.1, conj.displays, conj.mean, colour.slope
    );
    assert!(conj.displays >= 200);
    assert!(conj.slope >= 0.2, "{conj:?}");
    assert!(conj.slope_ci.0 > 0.0, "{conj:?}");
    assert!(colour.slope.abs() < 0.02, "{colour:?}");
}

#[test]
fn a_bar_tilted_45_degrees_among_level_bars_is_the_peak_of_the_orientation_conspicuity_map() {
    for set_size in [8, 16, 32] {
        for seed in 0..4 {
            let spec = Spec {
                kind: SearchKind::Orientation,
                set_size,
                width: 512,
                height: 512,
                shape: Shape::Bar,
                base: 0.0,
                contrast: 45.0,
                angle_noise: 0.0,
                colour_noise: 0.0,
                jitter: 0.1,
                background: 0.0,
            };
            let d = generate(&spec, seed).unwrap();
            let s = analyse(&d.image, &Params::default())
                .unwrap()
                .saliency(&Bias::default());
            let o = &s.channels[2];
            let (i, v) = o.argmax();
            let (x, y) = (
                ((i % o.width) as f32 + 0.5) * s.scale.0,
                ((i / o.width) as f32 + 0.5) * s.scale.1,
            );
            assert!(v > 0.0);
            assert_eq!(
                d.item_at(x, y),
                Some(0),
                "{set_size} items, layout {seed}: orientation peak at ({x}, {y}), target at {:?}",
                d.target()
            );
        }
    }
}

#[test]
fn the_class_covers_its_sizes_shapes_and_contrasts_and_items_never_touch() {
    let (mut sizes, mut shapes, mut contrasts) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 0..200 {
        let kind = SearchKind::ALL[seed as usize % 4];
        let spec = Spec::sample(kind, 4 + seed as usize % 37, seed);
        sizes.push((spec.width, spec.height));
        shapes.push(spec.shape);
        if kind == SearchKind::Orientation {
            contrasts.push(spec.contrast.abs() as u32);
            assert!(spec.shape.oriented());
        }
    }
    for s in IMAGE_SIZES {
        assert!(sizes.contains(&s), "{s:?} never drawn");
    }
    for s in [Shape::Bar, Shape::Ellipse, Shape::Disc, Shape::Square] {
        assert!(shapes.contains(&s), "{s:?} never drawn");
    }
    assert!(
        contrasts.contains(&45) && contrasts.contains(&90),
        "{contrasts:?}"
    );
    // Items lie inside the image and at least 0.8 of a cell apart: a bar is
    // 0.7 of a cell long, so no two items touch.
    for seed in 0..20 {
        let d = generate(&Spec::sample(SearchKind::Conjunction, 40, seed), seed).unwrap();
        assert_eq!(d.items.len(), 40);
        for (i, a) in d.items.iter().enumerate() {
            assert!(a.0 > 0.0 && a.1 > 0.0);
            assert!(a.0 < d.image.width as f32 && a.1 < d.image.height as f32);
            for b in &d.items[i + 1..] {
                let dist = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
                assert!(dist >= 0.8 * d.cell - 1e-3, "{a:?} {b:?} cell {}", d.cell);
            }
        }
        assert_eq!(d.item_at(d.target().0 + 1.0, d.target().1), Some(0));
        assert_eq!(d.item_at(-5.0 * d.cell, -5.0 * d.cell), None);
    }
}

#[test]
fn the_intervals_match_hand_computed_values() {
    // Wilson 95%: 8 of 10 is [0.490, 0.943]; 0 of 10 is [0, 0.278].
    let (lo, hi) = wilson(8, 10);
    assert!(
        (lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3,
        "{lo} {hi}"
    );
    let (lo, hi) = wilson(0, 10);
    assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{hi}");
    // y = 1 + 2x ± 1 alternating over x = 0…9: the ±1 pull the slope down
    // by Σ(x − 4.5)·(±1) / Σ(x − 4.5)² = 5 / 82.5.
    let xs: Vec<f64> = (0..10).map(f64::from).collect();
    let ys: Vec<f64> = xs
        .iter()
        .enumerate()
        .map(|(i, x)| 1.0 + 2.0 * x + if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let f = ols(&xs, &ys);
    assert!((f.slope - (2.0 - 5.0 / 82.5)).abs() < 1e-12, "{f:?}");
    let sxx: f64 = xs.iter().map(|x| (x - 4.5).powi(2)).sum();
    let sse: f64 = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (y - f.intercept - f.slope * x).powi(2))
        .sum();
    assert!((f.se - (sse / 8.0 / sxx).sqrt()).abs() < 1e-12);
    assert!(f.ci.0 < 2.0 && f.ci.1 > 2.0);
}
