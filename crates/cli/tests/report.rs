//! `glance report` and `glance replay`: a page for every folder kind, a GIF
//! with one frame per step, escaping, and clear errors for bad folders.

use std::path::Path;

use image::AnimationDecoder;

mod common;
use common::{fails, ok, s};

/// The ids of the sections a page holds, in order.
fn sections(html: &str) -> Vec<String> {
    html.split("<section id=\"")
        .skip(1)
        .filter_map(|rest| rest.split('"').next().map(String::from))
        .collect()
}

fn page(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("report.html")).unwrap()
}

/// A page that needs nothing outside itself: no other host, and every image
/// inline (links to the folder's files are fine).
fn assert_self_contained(html: &str) {
    let html = html.replace("http://www.w3.org/", "");
    for bad in ["http://", "https://", "<link", "@import", "url("] {
        assert!(!html.contains(bad), "the page refers to {bad}");
    }
    for (i, _) in html.match_indices(" src=\"") {
        assert!(
            html[i + 6..].starts_with("data:"),
            "an image not inline: {}",
            &html[i..(i + 60).min(html.len())]
        );
    }
    for (i, _) in html.match_indices(" href=\"") {
        let rest = &html[i + 7..];
        assert!(
            rest.starts_with('#')
                || rest.starts_with("data:")
                || !rest[..rest.find('"').unwrap()].contains('/'),
            "a link out of the folder: {}",
            &html[i..(i + 60).min(html.len())]
        );
    }
}

fn train(dir: &Path, extra: &[&str]) {
    let mut args = vec![
        "train",
        "--map",
        "a",
        "--episodes",
        "60",
        "--steps",
        "30",
        "--out",
        s(dir),
        "-q",
        "--set",
        "eval_episodes=5",
    ];
    args.extend_from_slice(extra);
    ok(&args);
}

#[test]
fn a_run_gets_every_section_and_the_same_page_twice() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train(&run, &[]);
    let text = ok(&["report", s(&run)]);
    assert!(text.contains("report.html"), "{text}");
    let html = page(&run);
    assert_eq!(
        sections(&html),
        [
            "summary",
            "curves",
            "replay",
            "attention",
            "rules",
            "aliasing",
            "tables",
            "configuration",
            "files"
        ]
    );
    assert_self_contained(&html);
    // The replay holds one frame per step and the start: 30 steps.
    let data = html
        .split("<script type=\"application/json\" id=\"replay-data\">")
        .nth(1)
        .and_then(|r| r.split("</script>").next())
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(data).unwrap();
    assert_eq!(v["steps"], 30);
    assert_eq!(v["frames"].as_array().unwrap().len(), 31);
    assert!(
        v["base"]
            .as_str()
            .unwrap()
            .starts_with("data:image/png;base64,")
    );
    assert!(html.contains("<svg"), "the curve is inline");
    assert!(html.contains("<table class=\"rules\">"));
    // Same folder, same page; the page does not depend on where the folder is.
    let moved = tmp.path().join("moved");
    std::fs::rename(&run, &moved).unwrap();
    ok(&["report", s(&moved)]);
    assert!(
        page(&moved) == html,
        "the page changed when the folder moved"
    );
}

#[test]
fn experiments_and_sweeps_write_their_report() {
    let tmp = tempfile::tempdir().unwrap();
    let repro = tmp.path().join("repro");
    ok(&[
        "reproduce",
        "--episodes",
        "30",
        "--steps",
        "30",
        "--seeds",
        "2",
        "--out",
        s(&repro),
        "-q",
    ]);
    let html = page(&repro);
    let ids = sections(&html);
    for id in [
        "summary",
        "comparison",
        "curves",
        "featured",
        "replay",
        "attention",
        "rules",
    ] {
        assert!(
            ids.iter().any(|x| x == id),
            "reproduce: no {id} section in {ids:?}"
        );
    }
    // A folder of many runs leads with what compares them; its tables are
    // there, not in a section of their own below the featured run.
    assert_eq!(&ids[..2], ["summary", "comparison"], "{ids:?}");
    assert!(!ids.iter().any(|x| x == "tables"), "{ids:?}");
    assert!(html.contains("table2.csv") && html.contains("Table 2"));
    assert!(
        html.contains("run rules/seed-001"),
        "the featured run is the paper's agent, the first seed"
    );

    let transfer = tmp.path().join("transfer");
    ok(&[
        "experiment",
        "transfer",
        "--maps",
        "a,b",
        "--episodes",
        "20",
        "--steps",
        "20",
        "--seeds",
        "2",
        "--out",
        s(&transfer),
        "-q",
    ]);
    let html = page(&transfer);
    assert!(html.contains("transfer.csv") && html.contains("id=\"replay-data\""));
    assert!(
        html.contains("chain/seed-001/2-b"),
        "a transfer shows the last map of the chain"
    );

    let file = tmp.path().join("grid.toml");
    std::fs::write(
        &file,
        "seeds = 2\n[base]\nepisodes = 20\nepisode_steps = 20\n[grid]\nalpha = [0.1, 0.5]\n",
    )
    .unwrap();
    let sweep = tmp.path().join("sweep");
    ok(&["sweep", s(&file), "--out", s(&sweep), "-q"]);
    let html = page(&sweep);
    // A sweep draws no curves itself: the report draws them, one band per point.
    assert!(html.contains("000-alpha=0.1 (2 seeds)") && html.contains("001-alpha=0.5 (2 seeds)"));
    assert!(html.contains("summary.csv"));
    assert!(
        html.contains("rows of") && html.contains("sweep.csv"),
        "the tidy CSV is listed, not shown"
    );
}

#[test]
fn an_unknown_folder_shows_what_it_can() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bottleneck");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("experiment.toml"),
        "experiment = \"bottleneck\"\nseeds = 2\nk = [0, 1]\nnote = \"</pre><script>x()</script>\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("bottleneck.csv"),
        "k,final_reward,extra <b>column</b>\n0,0.5,x\n1,0.75,\"a, quoted <i>cell</i>\"\n",
    )
    .unwrap();
    image::RgbImage::from_pixel(40, 30, image::Rgb([200, 30, 30]))
        .save(dir.join("reward-vs-k.png"))
        .unwrap();
    std::fs::write(
        dir.join("report.md"),
        "# Bottleneck\n\nThe shape of <script>bounded</script> rationality.\n",
    )
    .unwrap();
    // No run folder: the page shows the table, the plot and the summary.
    ok(&["report", s(&dir)]);
    let html = page(&dir);
    assert!(html.contains("glance experiment bottleneck"));
    assert!(
        html.contains("extra &lt;b&gt;column&lt;/b&gt;"),
        "headers are escaped"
    );
    assert!(
        html.contains("a, quoted &lt;i&gt;cell&lt;/i&gt;"),
        "quoted cells are read whole"
    );
    assert!(
        html.contains("&lt;script&gt;bounded&lt;/script&gt;"),
        "markup in report.md is text"
    );
    assert!(!html.contains("<script>bounded"));
    assert!(
        html.contains("&lt;/pre&gt;&lt;script&gt;x()&lt;/script&gt;")
            && !html.contains("<script>x()"),
        "configuration text is escaped"
    );
    assert!(html.contains("reward-vs-k") && html.contains("data:image/png;base64,"));
    assert!(!sections(&html).contains(&"replay".to_string()));
    // Run folders inside: one of a newer format is a note, not a failure.
    let newer = dir.join("k-0").join("seed-001");
    train(&newer, &[]);
    let q = std::fs::read_to_string(newer.join("qtable.json")).unwrap();
    std::fs::write(
        newer.join("qtable.json"),
        q.replacen("\"version\": 1", "\"version\": 2", 1),
    )
    .unwrap();
    train(&dir.join("k-1").join("seed-001"), &[]);
    ok(&["report", s(&dir)]);
    let html = page(&dir);
    assert!(
        html.contains("run k-0/seed-001 are left out") && html.contains("version 2"),
        "the note names the run and the problem"
    );
    assert!(
        html.contains("k-0 (1 seed)") && html.contains("k-1 (1 seed)"),
        "both curves"
    );
    // --run picks the readable one: its replay and rules appear.
    ok(&["report", s(&dir), "--run", "k-1/seed-001"]);
    let ids = sections(&page(&dir));
    assert!(
        ids.contains(&"replay".into()) && ids.contains(&"rules".into()),
        "{ids:?}"
    );
    let err = fails(&["report", s(&dir), "--run", "k-0/seed-001"]);
    assert!(
        err.contains("qtable.json") && err.contains("version 2"),
        "{err}"
    );
}

#[test]
fn the_replay_gif_has_one_frame_per_step_and_the_start() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train(&run, &[]);
    let gif = tmp.path().join("episode.gif");
    let text = ok(&["replay", s(&run), "--out", s(&gif)]);
    assert!(text.contains("31 frames"), "{text}");
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 31);
    let map = glance_core::setup::load_map("a").unwrap();
    let t = glance_core::mapview::FRAME_TILE;
    let (w, h) = frames[0].buffer().dimensions();
    assert_eq!(w, map.width() as u32 * t);
    assert!(h > map.height() as u32 * t, "a caption strip under the map");
    assert!(
        frames.windows(2).any(|f| f[0].buffer() != f[1].buffer()),
        "the agent moves"
    );
    // The same run gives the same GIF.
    let again = tmp.path().join("again.gif");
    ok(&["replay", s(&run), "--out", s(&again)]);
    assert!(std::fs::read(&gif).unwrap() == std::fs::read(&again).unwrap());
    let err = fails(&["replay", s(&run), "--out", s(&tmp.path().join("e.png"))]);
    assert!(err.contains("--out") && err.contains(".gif"), "{err}");
}

#[test]
fn bad_folders_are_refused_by_name_and_keep_the_old_report() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nowhere");
    let err = fails(&["report", s(&missing)]);
    assert!(
        err.contains("nowhere") && err.contains("no such folder"),
        "{err}"
    );
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = fails(&["report", s(&empty)]);
    assert!(err.contains("nothing to report"), "{err}");
    let err = fails(&["replay", s(&empty), "--out", s(&tmp.path().join("x.gif"))]);
    assert!(err.contains("no finished run folder"), "{err}");

    let run = tmp.path().join("run");
    train(&run, &[]);
    ok(&["report", s(&run)]);
    let before = page(&run);
    std::fs::write(
        run.join("qtable.json"),
        "{\"format\": \"glance-qtable\", \"ver",
    )
    .unwrap();
    let err = fails(&["report", s(&run)]);
    assert!(err.contains("qtable.json"), "{err}");
    assert!(page(&run) == before, "a failed report leaves the old one");
    let err = fails(&["replay", s(&run), "--out", s(&tmp.path().join("x.gif"))]);
    assert!(err.contains("qtable.json"), "{err}");
    assert!(!tmp.path().join("x.gif").exists());
    std::fs::write(run.join("config.toml"), "alpha = \"high\"\n").unwrap();
    let err = fails(&["report", s(&run)]);
    assert!(err.contains("config.toml"), "{err}");
    let err = fails(&["report", s(tmp.path()), "--run", "elsewhere"]);
    assert!(err.contains("--run elsewhere"), "{err}");
}
