//! The image commands (issue 3): `saliency`, `gist`, `search-array` and
//! `train --world visual`, on good images and on every kind of bad one.

use std::path::Path;

mod common;
use common::{fails, glance, ok, s};

fn write_png(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) {
    let mut buf = Vec::new();
    for y in 0..h {
        for x in 0..w {
            buf.extend_from_slice(&f(x, y));
        }
    }
    image::save_buffer(path, &buf, w, h, image::ColorType::Rgb8).unwrap();
}

#[test]
fn saliency_writes_map_overlay_and_json_fixations() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("scene.png");
    // Grey with one red square at (150, 40).
    write_png(&img, 200, 120, |x, y| {
        if (145..155).contains(&x) && (35..45).contains(&y) {
            [230, 30, 30]
        } else {
            [120, 120, 120]
        }
    });
    let (map, over) = (dir.path().join("map.png"), dir.path().join("over.png"));
    let out = glance(&[
        "saliency",
        s(&img),
        "--out",
        s(&map),
        "--overlay",
        s(&over),
        "--fixations",
        "3",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = &v["fixations"][0];
    assert!((f["x"].as_f64().unwrap() - 150.0).abs() < 16.0, "{v}");
    assert!((f["y"].as_f64().unwrap() - 40.0).abs() < 16.0, "{v}");
    let c = &f["contributions"];
    let shares = ["intensity", "colour", "orientation"].map(|k| c[k].as_f64().unwrap());
    assert!(shares[1] > 0.1, "the red square has colour contrast: {v}");
    assert!((shares.iter().sum::<f64>() - 1.0).abs() < 1e-4, "{v}");
    assert_eq!(image::image_dimensions(&map).unwrap(), (200, 120));
    assert_eq!(image::image_dimensions(&over).unwrap(), (200, 120));
    // The overlay keeps the scene visible: where nothing is salient and no
    // fixation is drawn the pixels are the scene's own (issue 13: the old
    // overlay dimmed every pixel to grey), and the red square is still red.
    let over = image::open(&over).unwrap().to_rgb8();
    let untouched = over.pixels().filter(|p| p.0 == [120, 120, 120]).count();
    assert!(
        untouched * 2 > 200 * 120,
        "only {untouched} of {} pixels show the scene untouched",
        200 * 120
    );
    let red = (145..155)
        .flat_map(|x| (35..45).map(move |y| (x, y)))
        .filter(|&(x, y)| {
            let p = over.get_pixel(x, y).0;
            p[0] > p[1] && p[0] > p[2]
        })
        .count();
    assert!(
        red >= 50,
        "the red square lost its colour under the heat map and rings: {red} of 100 pixels still red"
    );
}

#[test]
fn gist_prints_544_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("g.png");
    write_png(&img, 64, 48, |x, y| [(x * 4) as u8, (y * 5) as u8, 90]);
    let out = glance(&["gist", s(&img), "--csv"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 545);
    assert!(String::from_utf8_lossy(&out.stderr).contains("too small for a 9-level pyramid"));
}

#[test]
fn bad_images_are_clear_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.png");
    let tiny = dir.path().join("tiny.png");
    write_png(&tiny, 1, 1, |_, _| [10, 20, 30]);
    let full = dir.path().join("full.png");
    write_png(&full, 64, 64, |x, y| [(x * 3) as u8, (y * 3) as u8, 0]);
    let bytes = std::fs::read(&full).unwrap();
    let truncated = dir.path().join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let text = dir.path().join("notes.png");
    std::fs::write(&text, "not an image").unwrap();
    for (path, what) in [
        (&missing, "cannot open"),
        (&tiny, "1×1"),
        (&truncated, "truncated"),
        (&text, "not a readable"),
    ] {
        for cmd in ["saliency", "gist"] {
            let out = glance(&[cmd, s(path)]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} {path:?}: {err}");
            assert!(
                err.contains(s(path)) && err.contains(what),
                "{cmd} {path:?}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
    }
}

#[test]
fn train_in_the_visual_world_writes_its_run_and_vision_note() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = glance(&[
        "train",
        "--world",
        "visual",
        "--map",
        "a",
        "--episodes",
        "3",
        "--steps",
        "20",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&out_dir),
        "-q",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let note = std::fs::read_to_string(out_dir.join("vision.md")).unwrap();
    assert!(note.contains("Confusion matrix"), "{note}");
    assert!(out_dir.join("qtable.json").exists());
}

#[test]
fn search_array_writes_its_table_and_slope_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("search");
    let text = ok(&["search-array", "--trials", "2", "--out", s(&out_dir)]);
    assert!(text.contains("| conjunction |"), "{text}");
    for f in [
        "search.csv",
        "search.md",
        "search-slopes.png",
        "search-slopes.svg",
    ] {
        assert!(out_dir.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out_dir.join("search.csv")).unwrap();
    // Four kinds × six set sizes, and a header.
    assert_eq!(csv.lines().count(), 25, "{csv}");
    assert!(csv.starts_with("target,distractors,mean_fixations,sd_fixations,displays"));
}

#[test]
fn reproduce_visual_writes_the_visual_section() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("repro");
    // Bad flags are refused before anything is run or written.
    for (flag, said) in [
        ("--visual-seeds", "--visual-seeds 0"),
        ("--visual-episodes", "--visual-episodes 0"),
    ] {
        let err = fails(&[
            "reproduce",
            "--visual",
            flag,
            "0",
            "--out",
            s(&out_dir),
            "-q",
        ]);
        assert!(err.contains(said), "{err}");
        assert!(!out_dir.exists(), "nothing is written for a refused flag");
        // A visual budget without --visual is a mistake, not silently ignored.
        let err = fails(&["reproduce", flag, "2", "--out", s(&out_dir), "-q"]);
        assert!(err.contains("--visual"), "{err}");
        assert!(!out_dir.exists(), "nothing is written for a refused flag");
    }
    let text = ok(&[
        "reproduce",
        "--visual",
        "--visual-seeds",
        "1",
        "--visual-episodes",
        "10",
        "--episodes",
        "10",
        "--seeds",
        "1",
        "--out",
        s(&out_dir),
        "-q",
    ]);
    assert!(
        text.contains("visual section (map c, rule critic, 1 seeds × 10 episodes)"),
        "{text}"
    );
    for f in [
        "visual.md",
        "visual-runs.csv",
        "visual-curves.png",
        "visual-curves.svg",
        "search.csv",
        "search-slopes.png",
    ] {
        assert!(out_dir.join(f).exists(), "{f} missing");
    }
    let md = std::fs::read_to_string(out_dir.join("visual.md")).unwrap();
    for part in [
        "visual top-down",
        "visual bottom-up only",
        "search-slopes.png",
        "AOI on the light",
    ] {
        assert!(md.contains(part), "{part}: {md}");
    }
    // One row per agent and seed.
    let csv = std::fs::read_to_string(out_dir.join("visual-runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
}

/// `train --world visual` on map `e` (cars, pedestrians): the run folder of
/// a road-user run (`qtable.json` over the road-user states, the
/// `collisions` column), `attention.csv`
/// with the road-user columns, and `vision.md` with the per-class table
/// (resuming is `crates/lab/tests/presets.rs`'s). On map `a` `attention.csv`
/// keeps the paper's columns.
#[test]
fn train_world_visual_on_map_e_writes_a_road_user_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("e-visual");
    let args = [
        "train",
        "--map",
        "e",
        "--world",
        "visual",
        "--critic",
        "traffic",
        "--episodes",
        "6",
        "--steps",
        "30",
        "--set",
        "train_images=200",
        "--set",
        "eval_episodes=2",
        "--out",
        s(&out),
        "-q",
    ];
    let said = ok(&args);
    assert!(said.contains("road users: per class"), "{said}");
    assert!(said.contains("collisions with road users"), "{said}");
    let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap();
    assert!(out.join("qtable.json").exists() && !out.join("policy.csv").exists());
    let table = read("qtable.json");
    assert!(
        table.contains("\"state_format\": \"road-users\"") && table.contains("\"sight\": \"k=1\""),
        "{}",
        &table[..table.len().min(400)]
    );
    assert!(
        read("metrics.csv")
            .lines()
            .next()
            .unwrap()
            .ends_with(",collisions")
    );
    let attention = read("attention.csv");
    assert!(
        attention.starts_with(
            "phase,percepts,looks_with_light,aoi_on_light,sign_errors,layout_errors,looks,looks_with_road_user,aoi_on_road_user,aoi_elsewhere,road_user_reads,road_user_reads_right\n"
        ),
        "{attention}"
    );
    let note = read("vision.md");
    assert!(
        note.contains("## Road users") && note.contains("| pedestrian |"),
        "{note}"
    );
    // The paper's map keeps its columns.
    let a = dir.path().join("a-visual");
    ok(&[
        "train",
        "--map",
        "a",
        "--world",
        "visual",
        "--episodes",
        "2",
        "--steps",
        "20",
        "--set",
        "train_images=60",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&a),
        "-q",
    ]);
    let paper = std::fs::read_to_string(a.join("attention.csv")).unwrap();
    assert!(
        paper.starts_with(
            "phase,percepts,looks_with_light,aoi_on_light,sign_errors,layout_errors\n"
        )
    );
}
