//! The visual world on maps with other road users (issue #15): higher
//! vision's accuracy on the new classes against the renderer's ground truth,
//! and a visual run on map `e`.

use std::sync::{Arc, OnceLock};

use glance_core::config::{Config, CriticKind, PerceptionKind};
use glance_core::perception::visual::{Accuracy, AttentionMode, Classifiers, VisualParams};
use glance_core::setup::{Preset, Setup};
use glance_core::trainer::train;
use glance_vision::render::{RenderParams, SignClass};

/// Scenes higher vision is trained on for these tests: the configuration's default.
const TRAIN_IMAGES: usize = 1500;

fn road_params() -> VisualParams {
    VisualParams {
        road_users: true,
        train_images: TRAIN_IMAGES,
        ..VisualParams::default()
    }
}

fn classifiers() -> Arc<Classifiers> {
    static C: OnceLock<Arc<Classifiers>> = OnceLock::new();
    C.get_or_init(|| Arc::new(Classifiers::train(&road_params(), 1).unwrap()))
        .clone()
}

fn print(name: &str, a: &Accuracy) {
    println!(
        "{name}: {} scenes, {:.2}% of AOIs, occupancy digits {:.2}%, whole layouts {:.2}%",
        a.images,
        100.0 * a.sign,
        100.0 * a.digits,
        100.0 * a.layouts
    );
    for (class, n, f) in a.per_class() {
        println!("  {:>10}: {:.2}% of {n}", class.name(), 100.0 * f);
    }
    println!("  confusion [truth][recognised]: {:?}", a.confusion);
}

/// Every class, the new ones (car, pedestrian) among them, is recognised on
/// at least 98% of its AOIs in fresh scenes (1000 scenes, six AOIs each),
/// noise-free and with the sensor's noise. A parked car on a building is a
/// distractor (class none), a car on the road a road user (class car).
#[test]
fn higher_vision_reads_cars_and_pedestrians_on_fresh_renders() {
    let vp = road_params();
    let c = classifiers();
    let clean = c.accuracy(&vp, &RenderParams::clean(32), 1000, 77).unwrap();
    let noisy = c.accuracy(&vp, &vp.render, 1000, 78).unwrap();
    print("noise-free", &clean);
    print("default noise", &noisy);
    for a in [&clean, &noisy] {
        assert_eq!(a.classes, SignClass::COUNT);
        for (class, n, f) in a.per_class() {
            assert!(n >= 300, "{}: only {n} test AOIs", class.name());
            assert!(f >= 0.98, "{}: {:.4} of {n} AOIs", class.name(), f);
        }
    }
}
