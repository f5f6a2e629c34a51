//! The largest map glance accepts (512 × 512 cells) through every command
//! that draws it (issue 11): `map show --png`, `train`, `report` and `replay`
//! draw it with smaller cells, within 4096 pixels a side, one frame at a
//! time; a map longer than 512 cells on a side is refused by name. Its own
//! test binary, so that the peak memory of the commands it runs (the
//! children of this process) is theirs alone.

mod common;

use std::path::Path;

use common::{glance, ok, s};

/// A 512 × 512 map: roads every 16 cells both ways inside a border of
/// buildings, a light on every approach of every fourth cross.
fn big_map(dir: &Path) -> std::path::PathBuf {
    let n = 512;
    let mut grid = vec![vec!['#'; n]; n];
    let lines: Vec<usize> = (1..n - 1).step_by(16).collect();
    let (first, last) = (lines[0], lines[lines.len() - 1]);
    for &a in &lines {
        grid[a][first..=last].fill('.');
        for row in &mut grid[first..=last] {
            row[a] = '.';
        }
    }
    for (i, &r) in lines.iter().enumerate() {
        for (j, &c) in lines.iter().enumerate() {
            let inner = r > first && r < last && c > first && c < last;
            if inner && (i + j) % 4 == 0 {
                // One light on each approach, on its right-hand corner.
                grid[r - 1][c - 1] = 'T';
                grid[r - 1][c + 1] = 'T';
                grid[r + 1][c - 1] = 'T';
                grid[r + 1][c + 1] = 'T';
            }
        }
    }
    let text: String = grid
        .iter()
        .map(|r| r.iter().collect::<String>() + "\n")
        .collect();
    write_map(dir, "big", "the largest map", &text)
}

/// The map file `DIR/NAME.toml` of `grid`.
fn write_map(dir: &Path, name: &str, description: &str, grid: &str) -> std::path::PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\ndescription = \"{description}\"\ngrid = \"\"\"\n{grid}\"\"\"\n"
        ),
    )
    .unwrap();
    path
}

/// The largest resident memory of any command this test ran, in MiB.
fn children_peak_mib() -> i64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage fills the struct it is given.
    let usage = unsafe {
        assert_eq!(
            libc::getrusage(libc::RUSAGE_CHILDREN, usage.as_mut_ptr()),
            0
        );
        usage.assume_init()
    };
    usage.ru_maxrss / 1024
}

#[test]
fn the_largest_map_is_drawn_scaled_by_every_command_that_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let map = big_map(dir.path());
    let text = ok(&["map", "check", s(&map)]);
    assert!(text.contains("512 × 512 cells"), "{text}");

    let png = dir.path().join("big.png");
    ok(&["map", "show", s(&map), "--png", s(&png)]);
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (4096, 4096), "8 pixels a cell");

    let run = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        s(&map),
        "--episodes",
        "3",
        "--set",
        "episode_steps=40",
        "--set",
        "eval_episodes=2",
        "--out",
        s(&run),
        "-q",
    ]);
    ok(&["report", s(&run)]);
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(
        page.contains("id=\"replay-data\"")
            && page.contains("\"tile\":8")
            && page.contains("\"width\":4096"),
        "the page's replay draws the map at 8 pixels a cell"
    );
    assert!(
        !page.contains("are left out"),
        "nothing left out of the page"
    );

    let gif = dir.path().join("episode.gif");
    let text = ok(&["replay", s(&run), "--out", s(&gif)]);
    assert!(text.contains("41 frames"), "{text}");
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let decoder = image::codecs::gif::GifDecoder::new(file).unwrap();
    use image::ImageDecoder as _;
    let (w, h) = decoder.dimensions();
    assert_eq!(w, 4096);
    assert!(
        h > 4096 && h < 4096 + 64,
        "the map and a caption strip: {h}"
    );

    // Before, one replay of this map took ~24 GB (every frame drawn at 32
    // pixels a cell, 805 MB, and all held at once).
    let peak = children_peak_mib();
    assert!(peak < 1500, "a command took {peak} MiB");
    eprintln!("largest resident memory of a command: {peak} MiB");
}

#[test]
fn a_map_longer_than_512_cells_on_a_side_is_refused_where_it_would_be_drawn() {
    let dir = tempfile::tempdir().unwrap();
    // A ring road 5 cells wide and 52,000 long: a valid map, too long to draw.
    let n = 52_000;
    let mut text = String::from("#####\n#...#\n");
    for _ in 0..n - 4 {
        text.push_str("#.#.#\n");
    }
    text.push_str("#...#\n#####\n");
    let map = write_map(dir.path(), "long", "a long ring", &text);
    ok(&["map", "check", s(&map)]);
    let png = dir.path().join("long.png");
    let o = glance(&["map", "show", s(&map), "--png", s(&png)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--png")
            && err.contains("5 × 52000")
            && err.contains("at most 512 cells a side"),
        "{err}"
    );
    assert!(!png.exists());
    // A run on it trains; its page leaves the drawings out, saying why; a replay is refused.
    let run = dir.path().join("run");
    ok(&[
        "train",
        "--map",
        s(&map),
        "--episodes",
        "2",
        "--set",
        "episode_steps=20",
        "--set",
        "eval_episodes=1",
        "--out",
        s(&run),
        "-q",
    ]);
    ok(&["report", s(&run)]);
    let page = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(page.contains("are left out") && page.contains("at most 512 cells a side"));
    let o = glance(&["replay", s(&run), "--out", s(&dir.path().join("e.gif"))]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("at most 512 cells a side"), "{err}");
}
