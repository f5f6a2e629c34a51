//! The report page in a real browser: Debian's headless Chromium opens it,
//! the page loads without script or console errors, the replay advances when
//! played, and a screenshot is taken. Nothing is installed here: without
//! `/usr/bin/chromium` the test says so and passes, except under CI (the
//! environment variable `CI` set), where `.ci/run` installs it and its absence
//! is a failure. `GLANCE_SCREENSHOTS=DIR` keeps the screenshots.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{ok, s};

const CHROMIUM: &str = "/usr/bin/chromium";

/// Chromium, or `None` (after saying why) when it is not installed outside CI.
fn chromium() -> Option<PathBuf> {
    let path = PathBuf::from(CHROMIUM);
    if path.exists() {
        return Some(path);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{CHROMIUM} is missing under CI: .ci/run installs Debian's chromium with apt"
    );
    eprintln!(
        "SKIPPED: {CHROMIUM} is not installed (apt-get install chromium); the report was not opened in a browser"
    );
    None
}

/// Run headless Chromium on `url` with `extra` flags in a fresh profile; its
/// standard output and error. Killed after two minutes.
fn run_chromium(chromium: &Path, profile: &Path, url: &str, extra: &[String]) -> (String, String) {
    let mut cmd = Command::new(chromium);
    cmd.args([
        "--headless",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    // As root Chromium refuses to start without this.
    if cfg!(unix) && is_root() {
        cmd.arg("--no-sandbox");
    }
    cmd.args(extra)
        .arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("chromium starts");
    let deadline = Instant::now() + Duration::from_secs(120);
    // Read both pipes on threads so that a full pipe cannot stall the browser.
    let mut stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut v = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut v).ok();
        v
    });
    let err = std::thread::spawn(move || {
        let mut v = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut v).ok();
        v
    });
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within two minutes on {url}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (out.join().unwrap(), err.join().unwrap())
}

/// Whether this process runs as root (the owner of `/proc/self` is uid 0).
fn is_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0)
}

/// The value of `data-NAME` on the dumped page's `<body>`.
fn body_attr(dom: &str, name: &str) -> Option<String> {
    let start = dom.find("<body")?;
    let body = &dom[start..start + dom[start..].find('>')?];
    let key = format!("data-{name}=\"");
    let i = body.find(&key)? + key.len();
    Some(body[i..i + body[i..].find('"')?].to_string())
}

fn check_page(chromium: &Path, dir: &Path, work: &Path, what: &str) {
    let url = format!("file://{}#play", dir.join("report.html").display());
    let (dom, log) = run_chromium(
        chromium,
        &work.join(format!("profile-dom-{what}")),
        &url,
        &["--virtual-time-budget=4000".into(), "--dump-dom".into()],
    );
    assert!(
        dom.contains("<main>"),
        "{what}: no page dumped; chromium said:\n{log}"
    );
    let errors = dom
        .split("<pre id=\"errors\"")
        .nth(1)
        .and_then(|r| r.split("</pre>").next())
        .unwrap_or("");
    assert_eq!(
        body_attr(&dom, "errors").as_deref(),
        Some("0"),
        "{what}: the page recorded errors: {errors}"
    );
    assert!(
        !log.contains("Uncaught"),
        "{what}: an uncaught exception in the console:\n{log}"
    );
    assert_eq!(
        body_attr(&dom, "replay-ready").as_deref(),
        Some("1"),
        "{what}: the replay's images did not load"
    );
    let step: usize = body_attr(&dom, "replay-step")
        .and_then(|v| v.parse().ok())
        .expect("the player writes its step");
    assert!(
        step >= 2,
        "{what}: the replay did not advance when played (step {step})"
    );
    // The counter the reader sees says the same.
    assert!(
        dom.contains(&format!("<b id=\"replay-step\">{step}</b>")),
        "{what}: the step counter does not show step {step}"
    );

    let shot = work.join(format!("{what}.png"));
    run_chromium(
        chromium,
        &work.join(format!("profile-shot-{what}")),
        &url,
        &[
            "--virtual-time-budget=2000".into(),
            "--window-size=1280,1800".into(),
            format!("--screenshot={}", shot.display()),
        ],
    );
    let bytes = std::fs::read(&shot).expect("chromium wrote the screenshot");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{what}: not a PNG");
    let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1280, 1800));
    let first = *img.get_pixel(0, 0);
    assert!(
        img.pixels().any(|p| *p != first),
        "{what}: the screenshot is blank"
    );
    // GLANCE_SCREENSHOTS=DIR keeps the pictures for a person to look at.
    if let Some(keep) = std::env::var_os("GLANCE_SCREENSHOTS") {
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&shot, Path::new(&keep).join(format!("{what}.png"))).unwrap();
    }
}

#[test]
fn the_report_loads_without_errors_and_its_replay_plays() {
    let Some(chromium) = chromium() else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    ok(&[
        "train",
        "--map",
        "a",
        "--episodes",
        "80",
        "--steps",
        "40",
        "--out",
        s(&run),
        "-q",
    ]);
    ok(&["report", s(&run)]);
    check_page(&chromium, &run, tmp.path(), "run");

    // A run on a map with road users: the player draws the cars and
    // pedestrians of every frame too, without an error.
    let roads = tmp.path().join("roads");
    ok(&[
        "train",
        "--map",
        "e",
        "--episodes",
        "80",
        "--steps",
        "40",
        "--out",
        s(&roads),
        "-q",
    ]);
    ok(&["report", s(&roads)]);
    check_page(&chromium, &roads, tmp.path(), "road-users run");

    let repro = tmp.path().join("repro");
    ok(&[
        "reproduce",
        "--episodes",
        "40",
        "--steps",
        "40",
        "--seeds",
        "2",
        "--out",
        s(&repro),
        "-q",
    ]);
    check_page(&chromium, &repro, tmp.path(), "reproduce");
    comparison_comes_first(&repro, "reproduce");

    let exp = tmp.path().join("learners");
    ok(&[
        "experiment",
        "learners",
        "--episodes",
        "30",
        "--steps",
        "40",
        "--seeds",
        "2",
        "--out",
        s(&exp),
        "-q",
    ]);
    ok(&["report", s(&exp)]);
    check_page(&chromium, &exp, tmp.path(), "experiment");
    comparison_comes_first(&exp, "experiment");
}

/// A page of many runs leads with what compares them: after the summary's
/// cards, the first section is the comparison and it holds a table; the
/// featured run comes after it (issue 13).
fn comparison_comes_first(dir: &Path, what: &str) {
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let ids: Vec<&str> = page
        .split("<section id=\"")
        .skip(1)
        .filter_map(|r| r.split('"').next())
        .collect();
    assert_eq!(
        ids.get(..2),
        Some(&["summary", "comparison"][..]),
        "{what}: sections {ids:?}"
    );
    let comparison = page
        .split("<section id=\"comparison\">")
        .nth(1)
        .and_then(|r| r.split("</section>").next())
        .unwrap();
    assert!(
        comparison.contains("<table"),
        "{what}: the comparison holds no table"
    );
    let at = |id: &str| ids.iter().position(|i| *i == id);
    assert!(
        at("featured").is_none_or(|f| f > 1),
        "{what}: the featured run comes before the comparison: {ids:?}"
    );
}
