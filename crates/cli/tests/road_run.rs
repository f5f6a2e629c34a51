//! A `glance train` run on a map with road users (map `e`, issue #15) keeps its
//! Q-table in `qtable.json` over the road-user states, and everything that
//! reads a run takes it: the run page (collisions, the rule table over
//! road-user states, a replay with the cars and pedestrians moving, what the
//! looks found: lights or traffic), `glance replay`, `glance rules` and
//! `glance aliasing`. The replay is the evaluation re-simulated: the same
//! collisions and the same looks as `evaluation.csv` and `looks.csv` counted.

use std::path::Path;

use glance_core::config::Config;
use glance_core::layout::Layout;
use glance_core::metrics::Looks;
use glance_core::qtable_file::{qtable_json_in, read_table};
use glance_core::replay::greedy_episodes;
use glance_core::setup::Setup;
use glance_lab::files::{read_evaluation, read_looks, read_run_layout};

mod common;
use common::{fails, ok, s};

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

/// The replay data of a page.
fn replay_data(html: &str) -> serde_json::Value {
    let data = html
        .split("<script type=\"application/json\" id=\"replay-data\">")
        .nth(1)
        .and_then(|r| r.split("</script>").next())
        .expect("the page has a replay");
    serde_json::from_str(data).unwrap()
}

/// Train on map e (with `extra` flags) into `dir`.
fn train(dir: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "train",
        "--map",
        "e",
        "--episodes",
        "150",
        "--seed",
        "4",
        "--out",
        s(dir),
        "-q",
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn a_map_e_run_keeps_its_qtable_and_its_page_replay_and_rules_show_the_road_users() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let said = train(&run, &["--critic", "traffic"]);
    assert!(said.contains("road-user rules matched"), "{said}");
    for f in [
        "qtable.json",
        "rules.md",
        "looks.csv",
        "evaluation.csv",
        "curve.png",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    assert!(!run.join("policy.csv").exists() && !run.join("sight.csv").exists());

    // qtable.json: the road-user layout, its states printed as RoadView prints
    // them, and read back to the same table and the same bytes.
    let text = read(&run, "qtable.json");
    assert!(text.contains("\"state_format\": \"road-users\",\n  \"sight\": \"k=1\""));
    assert!(
        text.contains("@F\": {"),
        "no attended state in {}",
        &text[..400]
    );
    let saved = read_table(&run.join("qtable.json")).unwrap();
    assert_eq!(
        saved.layout,
        Layout::roads(glance_core::action::Sight::Cells(1))
    );
    assert_eq!(
        qtable_json_in(&saved.layout, &saved.q, &saved.decisions),
        text
    );
    let config = Config::from_file(&run.join("config.toml")).unwrap();
    let (back, layout) = read_run_layout(&run, &config).unwrap();
    assert_eq!((back.q, layout), (saved.q.clone(), saved.layout.clone()));

    // The replay re-simulates the evaluation: its collisions are the ones
    // evaluation.csv counted, its looks those of looks.csv, every time the same.
    let setup = Setup::new(config.clone()).unwrap();
    let eval = read_evaluation(&run).unwrap();
    let episodes = greedy_episodes(&setup, &saved.q, config.eval_episodes).unwrap();
    assert_eq!(
        episodes,
        greedy_episodes(&setup, &saved.q, config.eval_episodes).unwrap()
    );
    let hits: u64 = episodes
        .iter()
        .flat_map(|e| &e.steps)
        .filter(|r| r.transition.outcome.collision)
        .count() as u64;
    assert_eq!(hits, eval.collisions);
    assert!(
        hits > 0,
        "a 150-episode agent on map e collides at least once in 100 episodes"
    );
    let mut looks = Looks::default();
    for ep in &episodes {
        for (t, r) in ep.steps.iter().enumerate() {
            looks.count(&setup.world, ep.world_at(t + 1), r.transition.look.0);
        }
    }
    assert_eq!(Some(looks), read_looks(&run).unwrap());
    // The cars move: some car is somewhere else a step later.
    let first = &episodes[0];
    let cars = |t: usize| -> Vec<_> { setup.world.car_poses(first.world_at(t)).collect() };
    assert_eq!(cars(0).len(), 8);
    assert!((1..first.steps.len()).any(|t| cars(t) != cars(t - 1)));
    // The frames' captions name a collision exactly where one happened.
    let frames = glance_report::replay::frames(&setup, first);
    let steps = first.steps.len();
    for (t, f) in frames.iter().enumerate().skip(1) {
        let said = glance_report::replay::caption(f, steps).contains("COLLISION");
        assert_eq!(
            said,
            first.steps[t - 1].transition.outcome.collision,
            "step {t}"
        );
        assert!(f.state.len() > 7 || f.state.ends_with('9'), "{}", f.state);
    }

    // The page: the run's sections, collisions, the road users in every frame.
    ok(&["report", s(&run)]);
    let html = read(&run, "report.html");
    let ids: Vec<&str> = html
        .split("<section id=\"")
        .skip(1)
        .filter_map(|r| r.split('"').next())
        .collect();
    for id in ["summary", "replay", "attention", "rules", "aliasing"] {
        assert!(ids.contains(&id), "no {id} section: {ids:?}");
    }
    assert!(html.contains(&format!(
        "<div class=\"value\">{}</div><div class=\"label\">collisions with road users (evaluation)",
        eval.collisions
    )));
    assert!(html.contains("road-user rules matched"));
    assert!(html.contains("<h3>Lights or traffic</h3>") && html.contains("<h3>By situation</h3>"));
    assert!(
        html.contains(&format!("{hits} collision")),
        "the attention section counts them"
    );
    assert!(
        html.contains("@F</code></td>"),
        "no road-user state in the rule table"
    );
    let v = replay_data(&html);
    let shown = v["frames"].as_array().unwrap();
    assert_eq!(shown.len(), steps + 1);
    assert!(
        shown
            .iter()
            .all(|f| f["cars"].as_array().unwrap().len() == 8)
    );
    let marked = shown.iter().filter(|f| f["collision"] == true).count();
    let first_hits = first
        .steps
        .iter()
        .filter(|r| r.transition.outcome.collision)
        .count();
    assert_eq!(marked, first_hits);
    assert!(html.contains(&format!("This episode has <b>{first_hits}</b> collision")));
    // Looks.csv's table: the light share in the light situation is what it counted.
    let l = read_looks(&run).unwrap().unwrap();
    let share = 100.0 * l.on_light[1] as f64 / l.steps[1].max(1) as f64;
    assert!(html.contains(&format!(
        "<tr><td>light</td><td class=\"num\">{}</td><td class=\"num\">{share:.1}%</td>",
        l.steps[1]
    )));

    // glance replay: the same episode as a GIF, byte for byte again.
    let (a, b) = (tmp.path().join("a.gif"), tmp.path().join("b.gif"));
    let said = ok(&["replay", s(&run), "--out", s(&a)]);
    assert!(said.contains(&format!("{} frames", steps + 1)), "{said}");
    ok(&["replay", s(&run), "--out", s(&b)]);
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    // Its caption strip is red exactly after a step that collided or ran a red light.
    use image::AnimationDecoder;
    let gif = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(&a).unwrap(),
    ))
    .unwrap();
    let pictures: Vec<image::RgbaImage> = gif
        .into_frames()
        .map(|f| f.unwrap().into_buffer())
        .collect();
    assert_eq!(pictures.len(), frames.len());
    let mut alerts = 0;
    for (t, (pic, f)) in pictures.iter().zip(&frames).enumerate() {
        let px = pic.get_pixel(2, pic.height() - 2).0;
        let red = px[0] > 100 && px[1] < 80;
        let dark = px[0] < 60 && px[1] < 60;
        assert!(red || dark, "step {t}: strip colour {px:?}");
        assert_eq!(red, glance_report::replay::alert(f), "step {t}");
        alerts += red as usize;
    }
    assert!(alerts >= first_hits);

    // glance rules and glance aliasing read it.
    let rules = ok(&["rules", s(&run)]);
    assert!(rules.contains("| State | Action | Attention |"), "{rules}");
    assert!(rules.contains("@F |"), "{rules}");
    assert!(rules.contains("Road-user rules matched: "), "{rules}");
    assert!(read(&run, "rules.md").contains("collisions with road users"));
    let aliasing = ok(&["aliasing", s(&run), "--episodes", "5"]);
    assert!(aliasing.contains("content digits"), "{aliasing}");
    // A reader of the paper's states alone (the exact solver) says what the file holds.
    let e = fails(&["solve", "--policy", s(&run)]);
    assert!(
        e.contains("holds a Q-table over the states of a map with road users (sight k=1)"),
        "{e}"
    );
}

#[test]
fn cars_on_a_paper_map_and_sets_of_two_cells_keep_their_qtable_too() {
    let tmp = tempfile::tempdir().unwrap();
    let c = tmp.path().join("c");
    ok(&[
        "train",
        "--map",
        "c",
        "--critic",
        "traffic",
        "--episodes",
        "60",
        "--set",
        "cars=3",
        "--out",
        s(&c),
        "-q",
    ]);
    assert!(read(&c, "qtable.json").contains("\"state_format\": \"road-users\""));
    assert!(
        read(&c, "evaluation.csv")
            .starts_with("episodes,avg_reward,off_road,red_lights,signal_entries,collisions\n")
    );
    let k2 = tmp.path().join("k2");
    train(&k2, &["--critic", "traffic", "--set", "attention_cells=2"]);
    let saved = read_table(&k2.join("qtable.json")).unwrap();
    assert_eq!(saved.layout.sight().name(), "k=2");
    assert!(read(&k2, "qtable.json").contains("\"sight\": \"k=2\""));
    ok(&["report", s(&k2)]);
    ok(&["replay", s(&k2), "--out", s(&tmp.path().join("k2.gif"))]);
    let rules = ok(&["rules", s(&k2)]);
    assert!(rules.contains("sight k=2"), "{rules}");
    // A run folder of the road-users experiment keeps policy.csv: said so.
    let old = tmp.path().join("old");
    std::fs::create_dir_all(&old).unwrap();
    std::fs::write(old.join("policy.csv"), "state,visits,greedy_action,q\n").unwrap();
    let e = fails(&["rules", s(&old)]);
    assert!(e.contains("a sight run (policy.csv and sight.csv"), "{e}");
    // The paper's run keeps the paper's file.
    let paper = tmp.path().join("paper");
    ok(&[
        "train",
        "--map",
        "c",
        "--episodes",
        "30",
        "--out",
        s(&paper),
        "-q",
    ]);
    let text = read(&paper, "qtable.json");
    assert!(!text.contains("state_format") && !text.contains("\"sight\""));
}
