//! `report.html`: one self-contained page (no network: images as data URIs,
//! script and style inline) for any folder glance writes: a run (`train`), the
//! reproduction, an experiment (`learners`, `transfer`, or one this build does
//! not know), or a sweep. It reads the folder back from disk, so the page a
//! command writes at its end and the one `glance report DIR` writes later are
//! the same.
//!
//! What it shows, as far as the folder holds it: the learning curves with
//! bands, an animated replay of a greedy episode, an attention heat map over
//! the map, the learned rule table, the aliasing table (all three from the
//! greedy evaluation episodes of one run, re-simulated from its Q-table and
//! configuration), every small CSV table, every other plot, the configuration
//! and the list of files. Whatever it cannot read in a folder it does not know
//! is left out with a note; a run it needs and cannot read is an error that
//! names the file.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use base64::Engine as _;
use glance_core::config::{AttentionChoice, Config, LearnerKind};
use glance_core::layout::Layout;
use glance_core::mapview::{self, Canvas, Picture};
use glance_core::metrics::{Looks, SITUATIONS};
use glance_core::qtable_file;
use glance_core::readout::{self, check_rule_in};
use glance_core::replay::{AttentionMap, Episode, FOUND, greedy_episodes};
use glance_core::setup::{Setup, load_map};
use glance_lab::aliasing;
use glance_lab::files::{EVALUATION_FILE, RunFiles, is_finished, read_looks};
use glance_lab::folder::write_file;
use glance_lab::stats::{Band, MA_WINDOW, moving_average};
use glance_learn::QTable;
use glance_world::{Attention, Location, World};

use crate::plot::{self, PALETTE, Panel, Series};
use crate::render::escape;
use crate::replay;
use crate::{Context, ReportError, Result, bail};

/// The file the report is written to, in the folder it reports on.
pub const REPORT_FILE: &str = "report.html";

/// Greedy episodes behind the heat map and the aliasing table (at most).
const ATTENTION_EPISODES: usize = 100;
/// A CSV file with more data rows than this is listed, not shown.
const MAX_TABLE_ROWS: usize = 60;
/// An SVG plot larger than this is shown as its PNG when there is one.
const MAX_INLINE_SVG: u64 = 2 << 20;
/// Series per panel when the report draws curves itself.
const SERIES_PER_PANEL: usize = 8;

const STYLE: &str = include_str!("../assets/report.css");
const SCRIPT: &str = include_str!("../assets/report.js");

/// What a folder holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    /// One training run (`glance train`).
    Run,
    /// An experiment folder (`experiment.toml`): `reproduce`, `learners`,
    /// `transfer`, or another name.
    Experiment(String),
    /// A sweep (`sweep.toml`).
    Sweep,
    /// Anything else: shown as far as it can be.
    Other,
}

impl Kind {
    /// Read the kind of `dir` from the files it holds.
    pub fn of(dir: &Path) -> Result<Kind> {
        let path = dir.join("experiment.toml");
        if path.exists() {
            let text = glance_core::io::read_text(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            let table: toml::Table = toml::from_str(&text).map_err(|e| {
                ReportError::Refused(format!("{}: not TOML: {}", path.display(), e.message()))
            })?;
            let name = table
                .get("experiment")
                .and_then(toml::Value::as_str)
                .unwrap_or("experiment");
            return Ok(Kind::Experiment(name.to_string()));
        }
        if dir.join("sweep.toml").exists() {
            return Ok(Kind::Sweep);
        }
        if is_finished(dir, RunFiles::Table) {
            return Ok(Kind::Run);
        }
        Ok(Kind::Other)
    }

    /// What the folder holds, in a line.
    fn subtitle(&self) -> String {
        match self {
            Kind::Run => "A training run: its learning curve, a greedy episode replayed, where it looks and the rules it learned.".into(),
            Kind::Experiment(name) if name == "reproduce" => "Map c, both critics, many seeds: the paper's Fig. 4 and Table 2.".into(),
            Kind::Experiment(name) if name == "learners" => "Every learner and attention baseline under both critics.".into(),
            Kind::Experiment(name) if name == "transfer" => "Learning on a chain of maps, carrying the Q-table, against the last map from scratch.".into(),
            Kind::Experiment(name) if name == "emergence" => "Learner × step size × episodes × seeds under the traffic critic: when Table 2's attention emerges, against the exact solver.".into(),
            Kind::Experiment(_) => "An experiment folder: what this build can read of it.".into(),
            Kind::Sweep => "The cross product of configuration values × seeds.".into(),
            Kind::Other => "A folder of results: what this build can read of it.".into(),
        }
    }

    /// The page's title.
    fn title(&self) -> String {
        match self {
            Kind::Run => "glance train: one run".into(),
            Kind::Experiment(name) if name == "reproduce" => {
                "glance reproduce: the paper's experiment".into()
            }
            Kind::Experiment(name) => format!("glance experiment {name}"),
            Kind::Sweep => "glance sweep".into(),
            Kind::Other => "glance results".into(),
        }
    }
}

/// Every finished run folder under `dir` (`dir` itself when it is one), as
/// paths relative to `dir`, sorted.
pub fn find_runs(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, rel: &Path, depth: usize, out: &mut Vec<PathBuf>) {
        let here = root.join(rel);
        if is_finished(&here, RunFiles::Table) {
            out.push(rel.to_path_buf());
            return;
        }
        if depth == 0 {
            return;
        }
        let Ok(entries) = std::fs::read_dir(&here) else {
            return;
        };
        let mut subs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
            .map(|e| rel.join(e.file_name()))
            .collect();
        subs.sort();
        for sub in subs {
            walk(root, &sub, depth - 1, out);
        }
    }
    let mut out = Vec::new();
    walk(dir, Path::new(""), 4, &mut out);
    out
}

/// The arm a run belongs to: its path without the `seed-NNN` parts.
fn arm_of(rel: &Path) -> String {
    let parts: Vec<String> = rel
        .components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            _ => None,
        })
        .filter(|s| !s.starts_with("seed-"))
        .collect();
    if parts.is_empty() {
        "run".into()
    } else {
        parts.join("/")
    }
}

/// The run the replay, heat map, rule and aliasing tables are drawn from:
/// `chosen` when given; for a transfer, the last map of the first seed's
/// chain; otherwise the first run of the paper's agent (Q-learning choosing
/// its own attention), else the first run.
fn featured_run(
    dir: &Path,
    kind: &Kind,
    runs: &[PathBuf],
    chosen: Option<&Path>,
) -> Result<Option<PathBuf>> {
    if let Some(rel) = chosen {
        if !is_finished(&dir.join(rel), RunFiles::Table) {
            bail!(
                "--run {}: {} is not a finished run folder (it needs metrics.csv, qtable.json and {})",
                rel.display(),
                dir.join(rel).display(),
                EVALUATION_FILE
            );
        }
        return Ok(Some(rel.to_path_buf()));
    }
    if *kind == Kind::Experiment("transfer".into()) {
        let first_seed = runs
            .iter()
            .filter(|r| r.starts_with("chain"))
            .filter_map(|r| r.parent())
            .next();
        if let Some(seed_dir) = first_seed
            && let Some(last) = runs.iter().rfind(|r| r.parent() == Some(seed_dir))
        {
            return Ok(Some(last.clone()));
        }
    }
    let papers = runs.iter().find(|rel| {
        Config::from_file(&dir.join(rel).join("config.toml")).is_ok_and(|c| {
            c.attention == AttentionChoice::Learned && c.learner == LearnerKind::QLearning
        })
    });
    Ok(papers.or(runs.first()).cloned())
}

/// A run read back for the report.
struct Featured {
    rel: PathBuf,
    config: Config,
    q: QTable,
    /// What the table's states and actions are (its `qtable.json` says).
    layout: Layout,
    /// The rules the run's greedy policy is compared with (its rules file,
    /// else Table 2, or on a map with road users `rules/road-users.toml`).
    rules: Vec<glance_core::critic::Rule>,
}

impl Featured {
    fn read(dir: &Path, rel: &Path) -> Result<Featured> {
        let run = dir.join(rel);
        let config = Config::from_file(&run.join("config.toml"))?;
        let table = qtable_file::read_table(&run.join("qtable.json"))?;
        let rules = glance_core::setup::load_rules_for(&config.rules, table.layout.rules_format())?;
        Ok(Featured {
            rel: rel.to_path_buf(),
            config,
            q: table.q,
            layout: table.layout,
            rules,
        })
    }

    /// Whether this is a run on a map with road users.
    fn roads(&self) -> bool {
        !self.layout.is_paper()
    }

    fn name(&self) -> String {
        if self.rel.as_os_str().is_empty() {
            "this run".into()
        } else {
            format!("run {}", self.rel.display())
        }
    }
}

/// The replay of a folder: its featured run's first greedy evaluation episode.
pub struct ReplayFrames {
    /// The run's world.
    pub world: World,
    /// `episode_steps + 1` frames.
    pub frames: Vec<replay::Frame>,
    /// Which run ("this run", or "run SUBFOLDER").
    pub name: String,
    /// The run's map.
    pub map: String,
}

/// The replay the report of `dir` shows (`chosen` picks the run, as for [`page`]).
pub fn replay_frames(dir: &Path, chosen: Option<&Path>) -> Result<ReplayFrames> {
    check_dir(dir)?;
    let kind = Kind::of(dir)?;
    let runs = find_runs(dir);
    let Some(rel) = featured_run(dir, &kind, &runs, chosen)? else {
        bail!(
            "{}: no finished run folder (metrics.csv, qtable.json, {}) here or below",
            dir.display(),
            EVALUATION_FILE
        );
    };
    let f = Featured::read(dir, &rel)?;
    let setup = Setup::new(f.config.clone())
        .with_context(|| dir.join(&rel).join("config.toml").display().to_string())?;
    drawable(&setup).with_context(|| dir.join(&rel).display().to_string())?;
    let episode = greedy_episodes(&setup, &f.q, 1)?
        .into_iter()
        .next()
        .with_context(|| format!("{}: the replay has no episode", dir.display()))?;
    Ok(ReplayFrames {
        frames: replay::frames(&setup, &episode),
        name: f.name(),
        map: f.config.map.clone(),
        world: setup.world,
    })
}

/// Refuse a replay that cannot be drawn, or whose recorded episode would not
/// fit in memory (see [`glance_core::limits::drawing`]).
fn drawable(setup: &Setup) -> Result<()> {
    let map = setup.world.map();
    glance_core::limits::drawing(
        setup.config.episode_steps,
        map.width(),
        map.height(),
        state_bytes(setup),
    )
    .map_err(|e| ReportError::Refused(e.0))
}

/// The memory one world state of `setup`'s episodes takes (as an episode starts).
fn state_bytes(setup: &Setup) -> usize {
    let mut rng = glance_core::setup::stream(setup.config.seed, glance_core::setup::STREAM_EVAL);
    setup.world.reset(&mut rng).bytes()
}

/// The greedy episodes the attention maps observe: the run's evaluation
/// episodes, at most [`ATTENTION_EPISODES`], and no more than fit in
/// [`glance_core::limits::MAX_RECORDED_BYTES`] recorded (one at the least:
/// [`drawable`] checked that one fits).
fn attention_episodes(f: &Featured, setup: &Setup) -> usize {
    let one = glance_core::limits::recorded_bytes(setup.config.episode_steps, state_bytes(setup));
    let fit = (glance_core::limits::MAX_RECORDED_BYTES / one.max(1)) as usize;
    f.config
        .eval_episodes
        .clamp(1, ATTENTION_EPISODES)
        .min(fit.max(1))
}

fn check_dir(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        bail!(
            "{}: no such folder; give a folder written by glance train, reproduce, experiment or sweep",
            dir.display()
        );
    }
    Ok(())
}

/// Write `DIR/report.html` for `dir` (see [`page`]); returns its path.
pub fn write(dir: &Path, chosen: Option<&Path>) -> Result<PathBuf> {
    let html = page(dir, chosen)?;
    Ok(write_file(dir, REPORT_FILE, html.as_bytes())?)
}

/// The report page of `dir`; `chosen` picks the run (relative to `dir`) the
/// replay and the per-run sections show.
pub fn page(dir: &Path, chosen: Option<&Path>) -> Result<String> {
    check_dir(dir)?;
    let kind = Kind::of(dir)?;
    let runs = find_runs(dir);
    let files = top_files(dir)?;
    let has_content = !runs.is_empty()
        || files
            .iter()
            .any(|f| ["csv", "svg", "png", "toml"].contains(&ext(f).as_str()));
    if !has_content {
        bail!(
            "{}: nothing to report: no run folder (metrics.csv, qtable.json, {}), CSV table, plot or configuration here",
            dir.display(),
            EVALUATION_FILE
        );
    }
    let mut notes = Vec::new();
    // A run asked for, or the folder's own, must read; in a folder of many
    // runs (maybe of a newer build) one that does not is a note.
    let featured = match featured_run(dir, &kind, &runs, chosen)? {
        Some(rel) => match Featured::read(dir, &rel) {
            Ok(f) => Some(f),
            Err(e) if kind != Kind::Run && chosen.is_none() => {
                notes.push(format!(
                    "The replay, attention maps, rules and aliasing of run {} are left out: {e:#}",
                    rel.display()
                ));
                None
            }
            Err(e) => return Err(e),
        },
        None => None,
    };
    let mut sections: Vec<(&str, &str, String)> = Vec::new();
    // A page of many runs leads with what compares them (the folder's
    // findings, tables and figures, then the curves of every arm); the
    // featured run's sections follow. A single run's page is that run.
    let many = kind != Kind::Run;
    if many {
        sections.push(("summary", "Summary", folder_summary(&runs)));
        let comparison = [
            findings_section(dir)?.unwrap_or_default(),
            tables_section(dir, &files),
            figures_section(dir, &files)?,
        ]
        .concat();
        if !comparison.is_empty() {
            sections.push(("comparison", "Comparison", comparison));
        }
    } else {
        sections.push((
            "summary",
            "Summary",
            run_summary(dir, &kind, featured.as_ref()),
        ));
    }
    let curves = curves_section(dir, &runs, &files)
        .unwrap_or_else(|e| format!("<p class=\"note\">{}</p>", escape(&format!("{e:#}"))));
    sections.push(("curves", "Learning curves", curves));
    if many && featured.is_some() {
        sections.push((
            "featured",
            "Featured run",
            run_summary(dir, &kind, featured.as_ref()),
        ));
    }
    let simulated = match &featured {
        Some(f) => match Setup::new(f.config.clone()) {
            Ok(setup) => match drawable(&setup) {
                Ok(()) => Some((f, setup)),
                Err(e) => {
                    notes.push(format!(
                        "The replay, heat map and aliasing table of {} are left out: {e}",
                        f.name()
                    ));
                    None
                }
            },
            Err(e) => {
                notes.push(format!(
                    "The replay, heat map and aliasing table of {} are left out: {}: {e}",
                    f.name(),
                    f.rel.join("config.toml").display()
                ));
                None
            }
        },
        None => None,
    };
    if let Some((f, _)) = &simulated
        && dir.join(&f.rel).join("vision.md").exists()
    {
        notes.push(format!(
            "{} learned from rendered pixels; its replay, attention maps and aliasing table re-simulate its greedy policy through the same visual pipeline (the classifiers retrained from the run's seed).",
            f.name()
        ));
    }
    if let Some((f, setup)) = &simulated {
        let episodes = greedy_episodes(setup, &f.q, attention_episodes(f, setup))?;
        let canvas = Canvas::new(setup.world.map());
        if let Some(first) = episodes.first() {
            sections.push((
                "replay",
                "Replay",
                replay_section(f, setup, &canvas, first)?,
            ));
        }
        let looks = read_looks(&dir.join(&f.rel))?;
        sections.push((
            "attention",
            "Attention",
            attention_section(f, &setup.world, &canvas, &episodes, looks.as_ref())?,
        ));
    }
    if !many && let Some(findings) = findings_section(dir)? {
        sections.push(("findings", "Findings", findings));
    }
    if let Some(f) = &featured {
        sections.push(("rules", "Learned rules", rules_section(f)?));
    }
    if let Some((f, setup)) = &simulated {
        sections.push(("aliasing", "Aliasing", aliasing_section(f, setup)?));
    }
    if !many {
        let tables = tables_section(dir, &files);
        if !tables.is_empty() {
            sections.push(("tables", "Tables", tables));
        }
        let figures = figures_section(dir, &files)?;
        if !figures.is_empty() {
            sections.push(("figures", "Figures", figures));
        }
    }
    sections.push((
        "configuration",
        "Configuration",
        config_section(dir, &files, featured.as_ref()),
    ));
    sections.push(("files", "Files", files_section(dir, &files, runs.len())));

    let title = kind.title();
    // Nothing in the page depends on where the folder is: the same results
    // give the same page, wherever they were written or moved.
    let mut html = format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta http-equiv=\"Content-Security-Policy\" content=\"{CSP}\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{t}</title>\n<script>{ERRORS}</script>\n<style>{STYLE}</style></head>\n<body data-errors=\"0\">\n<header><h1>{t}</h1><p class=\"folder\">{}</p><nav>",
        escape(&kind.subtitle()),
        t = escape(&title),
    );
    for (id, name, _) in &sections {
        let _ = write!(html, "<a href=\"#{id}\">{name}</a>");
    }
    html.push_str("</nav></header>\n<main>\n<pre id=\"errors\" hidden></pre>\n");
    for note in &notes {
        let _ = writeln!(html, "<p class=\"note\">{}</p>", escape(note));
    }
    for (id, name, body) in &sections {
        let _ = writeln!(
            html,
            "<section id=\"{id}\"><h2>{name}</h2>\n{body}\n</section>"
        );
    }
    let _ = write!(
        html,
        "</main>\n<footer>Written by glance {} from the files in this folder; the page needs no network.</footer>\n<script>{SCRIPT}</script>\n</body></html>\n",
        env!("CARGO_PKG_VERSION")
    );
    Ok(html)
}

/// Records every script error and `console.error` into the page (the body's
/// `data-errors` count and the `#errors` box), before anything else runs.
const ERRORS: &str = "window.glanceErrors=[];(function(){function rec(m){window.glanceErrors.push(String(m));function show(){document.body.dataset.errors=window.glanceErrors.length;var b=document.getElementById('errors');if(b){b.hidden=false;b.textContent=window.glanceErrors.join('\\n');}}if(document.body){show();}else{document.addEventListener('DOMContentLoaded',show);}}window.addEventListener('error',function(e){rec('error: '+e.message+' at '+e.filename+':'+e.lineno);});window.addEventListener('unhandledrejection',function(e){rec('unhandled rejection: '+e.reason);});var ce=console.error;console.error=function(){rec('console.error: '+Array.prototype.join.call(arguments,' '));ce.apply(console,arguments);};})();";

/// The files directly in `dir`, sorted by name.
fn top_files(dir: &Path) -> Result<Vec<String>> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))?;
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != REPORT_FILE)
        .collect();
    names.sort();
    Ok(names)
}

fn ext(name: &str) -> String {
    Path::new(name)
        .extension()
        .map_or(String::new(), |e| e.to_string_lossy().to_lowercase())
}

/// `data:image/png;base64,…` of an image.
fn png_uri(img: &Picture) -> Result<String> {
    let mut bytes = Vec::new();
    crate::images::rgb_image(img)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| ReportError::Refused(format!("cannot encode a PNG: {e}")))?;
    Ok(bytes_uri("image/png", &bytes))
}

fn bytes_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// One headline figure.
fn card(value: &str, label: &str) -> String {
    format!(
        "<div class=\"card\"><div class=\"value\">{}</div><div class=\"label\">{}</div></div>",
        escape(value),
        escape(label)
    )
}

/// The cards of a folder of many runs: how many runs and arms, and which.
fn folder_summary(runs: &[PathBuf]) -> String {
    if runs.is_empty() {
        return no_run_note();
    }
    let arms: std::collections::BTreeSet<String> = runs.iter().map(|r| arm_of(r)).collect();
    let list: Vec<String> = arms
        .iter()
        .map(|a| format!("<code>{}</code>", escape(a)))
        .collect();
    format!(
        "<div class=\"cards\">{}{}</div><p>Arms: {}.</p>",
        card(&runs.len().to_string(), "runs"),
        card(&arms.len().to_string(), "arms"),
        list.join(", ")
    )
}

fn no_run_note() -> String {
    format!(
        "<p>No run folder with a Q-table here (<code>metrics.csv</code>, <code>qtable.json</code>, <code>{EVALUATION_FILE}</code>), so no replay, attention map or rule table; the findings, tables and figures are the folder's own.</p>"
    )
}

/// The cards of one run: the featured run of a folder of many, or the folder's own.
fn run_summary(dir: &Path, kind: &Kind, featured: Option<&Featured>) -> String {
    let mut out = String::new();
    let Some(f) = featured else {
        return no_run_note();
    };
    let c = &f.config;
    if *kind != Kind::Run {
        let _ = write!(
            out,
            "<h3>{}</h3><p>The replay, attention maps, rules and aliasing below are those of this run; <code>glance report DIR --run SUBFOLDER</code> picks another.</p>",
            escape(&f.name())
        );
    }
    let eval = read_table(&dir.join(&f.rel).join(EVALUATION_FILE)).ok();
    let get = |col: &str| {
        let eval = eval.as_ref()?;
        eval.column(col)
            .and_then(|i| eval.rows.first().and_then(|r| r.get(i)).cloned())
    };
    out.push_str("<div class=\"cards\">");
    out.push_str(&card(&c.map, "map"));
    out.push_str(&card(c.critic.name(), "critic"));
    out.push_str(&card(c.learner.name(), "learner"));
    if c.attention != AttentionChoice::Learned {
        out.push_str(&card(c.attention.name(), "attention"));
    }
    out.push_str(&card(&c.seed.to_string(), "seed"));
    out.push_str(&card(&c.episodes.to_string(), "episodes"));
    if f.roads() {
        out.push_str(&card(&f.layout.sight().name(), "sight"));
    }
    let m: Vec<bool> = f
        .rules
        .iter()
        .map(|r| check_rule_in(&f.layout, r, &f.q).is_ok_and(|m| m.full()))
        .collect();
    out.push_str(&card(
        &format!("{} / {}", m.iter().filter(|m| **m).count(), m.len()),
        if f.roads() {
            "road-user rules matched"
        } else {
            "Table 2 rows matched"
        },
    ));
    if let Some(v) = get("avg_reward") {
        out.push_str(&card(&number(&v), "greedy reward per step"));
    }
    if let Some(v) = get("red_lights") {
        out.push_str(&card(&v, "red lights run (evaluation)"));
    }
    if let Some(v) = get("collisions") {
        out.push_str(&card(&v, "collisions with road users (evaluation)"));
    }
    out.push_str("</div>");
    if let Ok(map) = load_map(&c.map) {
        let _ = write!(
            out,
            "<p>Map <b>{}</b>: {}</p>",
            escape(&map.name),
            escape(&map.description)
        );
    }
    out
}

/// The folder's own `report.md` (its findings), without its title.
fn findings_section(dir: &Path) -> Result<Option<String>> {
    let md = dir.join("report.md");
    if !md.exists() {
        return Ok(None);
    }
    let text = glance_core::io::read_text(&md)
        .with_context(|| format!("{}: cannot read", md.display()))?;
    let body = match text.strip_prefix("# ") {
        Some(rest) => rest.split_once('\n').map_or("", |(_, b)| b),
        None => &text,
    };
    Ok(Some(format!(
        "<div class=\"markdown\">{}</div>",
        markdown(body)
    )))
}

/// Markdown as HTML, with any HTML in it shown as text and images left out
/// (the page shows the plots itself).
fn markdown(text: &str) -> String {
    use pulldown_cmark::{Event, Options, Parser, Tag, TagEnd};
    let mut in_image = 0usize;
    let events = Parser::new_ext(text, Options::ENABLE_TABLES).filter_map(|e| match e {
        Event::Start(Tag::Image { .. }) => {
            in_image += 1;
            None
        }
        Event::End(TagEnd::Image) => {
            in_image = in_image.saturating_sub(1);
            None
        }
        _ if in_image > 0 => None,
        Event::Html(h) | Event::InlineHtml(h) => Some(Event::Text(h)),
        e => Some(e),
    });
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, events);
    out
}

/// The player of one greedy episode: the map drawn once, the lights, agent,
/// field of view and attended cell drawn by the page's script each frame.
fn replay_section(
    f: &Featured,
    setup: &Setup,
    canvas: &Canvas,
    episode: &Episode,
) -> Result<String> {
    let world = &setup.world;
    let frames = replay::frames(setup, episode);
    let steps = frames.len().saturating_sub(1);
    let lights: Vec<serde_json::Value> = canvas
        .lights()
        .iter()
        .map(|(pos, [red, green])| {
            let (x, y) = canvas.cell_xy(*pos);
            Ok(serde_json::json!([x, y, png_uri(red)?, png_uri(green)?]))
        })
        .collect::<Result<_>>()?;
    let frame_data: Vec<serde_json::Value> = frames
        .iter()
        .map(|fr| {
            let (pos, heading) = world.pose(fr.ws.pose);
            let (x, y) = canvas.cell_xy(pos);
            let (fy, fx) = heading.forward();
            let att: Vec<serde_json::Value> = fr
                .attended
                .locations()
                .map(|loc| {
                    let (ax, ay) = canvas.cell_xy(world.cell_at(fr.ws.pose, loc));
                    serde_json::json!([ax, ay])
                })
                .collect();
            // The other road users: each car by its cell and heading, each pedestrian by its cell.
            let cars: Vec<serde_json::Value> = world
                .car_poses(&fr.ws)
                .map(|(pos, heading)| {
                    let (cx, cy) = canvas.cell_xy(pos);
                    let (hy, hx) = heading.forward();
                    serde_json::json!([cx, cy, hx, hy])
                })
                .collect();
            let pedestrians: Vec<serde_json::Value> = world
                .pedestrian_cells(&fr.ws)
                .map(|pos| {
                    let (px, py) = canvas.cell_xy(pos);
                    serde_json::json!([px, py])
                })
                .collect();
            let green: Vec<u8> = canvas
                .lights()
                .iter()
                .map(|(p, _)| {
                    (world.light_value_at(&fr.ws, *p) == Some(glance_world::SignValue::Green)) as u8
                })
                .collect();
            serde_json::json!({
                "agent": [x, y, fx, fy],
                "fov": canvas.fov_rect(world, fr.ws.pose),
                "att": att,
                "lights": green,
                "cars": cars,
                "pedestrians": pedestrians,
                "caption": replay::caption(fr, steps),
                "red": fr.last.is_some_and(|t| t.outcome.red_light),
                "collision": fr.last.is_some_and(|t| t.outcome.collision),
            })
        })
        .collect();
    let (w, h) = canvas.base().dimensions();
    let colour = |c: mapview::Rgb| format!("rgb({},{},{})", c[0], c[1], c[2]);
    let data = serde_json::json!({
        "tile": canvas.tile(),
        "width": w,
        "height": h,
        "steps": steps,
        "base": png_uri(canvas.base())?,
        "lights": lights,
        "colours": {
            "fov": colour(mapview::FOV_COLOUR),
            "attend": colour(mapview::ATTEND_COLOUR),
            "agent": colour(mapview::AGENT_COLOUR),
            "outline": colour(mapview::OUTLINE),
            "car": colour(mapview::CAR_COLOUR),
            "pedestrian": colour(mapview::PEDESTRIAN_COLOUR),
        },
        "frames": frame_data,
    });
    // `<` never appears raw inside the script element.
    let json = serde_json::to_string(&data)
        .with_context(|| "cannot encode the replay")?
        .replace('<', "\\u003c");
    let c = &f.config;
    let road_users = if world.has_road_users() {
        let hits = episode
            .steps
            .iter()
            .filter(|r| r.transition.outcome.collision)
            .count();
        let at: Vec<String> = episode
            .steps
            .iter()
            .enumerate()
            .filter(|(_, r)| r.transition.outcome.collision)
            .map(|(t, _)| (t + 1).to_string())
            .collect();
        format!(
            " The other road users move as they did: cars (blue arrow-heads, in their lane) and pedestrians on the crossings (magenta squares). This episode has <b>{hits}</b> collision{}{}; the caption of a step with a collision says so and turns red.",
            if hits == 1 { "" } else { "s" },
            if at.is_empty() {
                String::new()
            } else {
                format!(" (after step {})", at.join(", "))
            }
        )
    } else {
        String::new()
    };
    Ok(format!(
        "<p>The first greedy evaluation episode of {} on map <code>{}</code> ({} steps), re-simulated from its Q-table: the agent (orange arrow), its six-cell field of view (blue) and the cell whose content its state holds (yellow: the attention chosen with the previous action, Table 1).{road_users} <code>glance replay DIR --out episode.gif</code> writes the same episode as a GIF.</p>\n<div class=\"player\" id=\"player\"><canvas id=\"replay-canvas\" width=\"{w}\" height=\"{h}\"></canvas>\n<div class=\"controls\"><button id=\"replay-first\" title=\"first step (Home)\">|◀</button><button id=\"replay-prev\" title=\"step back (←)\">◀</button><button id=\"replay-play\" title=\"play / pause (space)\">▶ play</button><button id=\"replay-next\" title=\"step forward (→)\">▶</button><button id=\"replay-last\" title=\"last step (End)\">▶|</button><input id=\"replay-slider\" type=\"range\" min=\"0\" max=\"{steps}\" value=\"0\"><label>speed <select id=\"replay-speed\"><option value=\"2\">2</option><option value=\"4\" selected>4</option><option value=\"8\">8</option><option value=\"16\">16</option></select> steps/s</label><span class=\"counter\">step <b id=\"replay-step\">0</b> / {steps}</span></div>\n<div class=\"caption\" id=\"replay-caption\"></div></div>\n<script type=\"application/json\" id=\"replay-data\">{json}</script>",
        escape(&f.name()),
        escape(&c.map),
        steps
    ))
}

/// Heat maps over the map: which cells the agent looked at, and where it
/// stood when it looked (with the location it used most there).
fn attention_section(
    f: &Featured,
    world: &World,
    canvas: &Canvas,
    episodes: &[Episode],
    looks: Option<&Looks>,
) -> Result<String> {
    let m = AttentionMap::of(world, episodes);
    let base = png_uri(canvas.base())?;
    let (w, h) = canvas.base().dimensions();
    let t = canvas.tile() as i64;
    let heat = |counts: &BTreeMap<glance_world::Pos, u64>,
                label: &dyn Fn(glance_world::Pos, u64) -> (String, String)| {
        let max = counts.values().copied().max().unwrap_or(1).max(1) as f64;
        let mut svg = format!(
            "<svg class=\"heat\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" xmlns=\"http://www.w3.org/2000/svg\"><image href=\"{base}\" width=\"{w}\" height=\"{h}\"/><rect width=\"{w}\" height=\"{h}\" fill=\"#000\" opacity=\"0.35\"/>"
        );
        for (&pos, &n) in counts {
            let (x, y) = canvas.cell_xy(pos);
            let v = n as f64 / max;
            let (tip, text) = label(pos, n);
            let _ = write!(
                svg,
                "<g><title>{}</title><rect x=\"{x}\" y=\"{y}\" width=\"{t}\" height=\"{t}\" fill=\"{}\" opacity=\"{:.2}\" stroke=\"#fff\" stroke-opacity=\"0.5\"/>",
                escape(&tip),
                heat_colour(v),
                0.45 + 0.5 * v
            );
            if !text.is_empty() {
                let _ = write!(
                    svg,
                    "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" dominant-baseline=\"central\">{}</text>",
                    x + t / 2,
                    y + t / 2,
                    escape(&text)
                );
            }
            svg.push_str("</g>");
        }
        svg.push_str("</svg>");
        svg
    };
    let looked = heat(&m.looked_at, &|pos, n| {
        (
            format!(
                "cell (row {}, column {}): looked at {n} times",
                pos.0, pos.1
            ),
            n.to_string(),
        )
    });
    let stood: BTreeMap<glance_world::Pos, u64> =
        m.from.iter().map(|(p, c)| (*p, c.iter().sum())).collect();
    let from = heat(&stood, &|pos, n| {
        let counts = m.from.get(&pos).copied().unwrap_or_default();
        let by: Vec<String> = Location::ALL
            .iter()
            .zip(counts)
            .filter(|(_, k)| *k > 0)
            .map(|(l, k)| format!("{} {k}", l.name()))
            .collect();
        (
            format!(
                "agent at (row {}, column {}): looked {n} times: {}",
                pos.0,
                pos.1,
                by.join(", ")
            ),
            m.main_location(pos)
                .map_or(String::new(), |(l, _)| l.name().to_string()),
        )
    });
    let total = m.steps.max(1) as f64;
    let mut bars =
        String::from("<table class=\"bars\"><tr><th>attention</th><th>steps</th><th></th></tr>");
    for (i, n) in m.by_location.iter().enumerate() {
        let name = Attention::from_index(i).map_or("?", |a| a.name());
        let _ = write!(
            bars,
            "<tr><td>{name}</td><td class=\"num\">{n}</td><td><div class=\"bar\" style=\"width:{:.1}%\"></div> {:.1}%</td></tr>",
            100.0 * *n as f64 / total,
            100.0 * *n as f64 / total
        );
    }
    bars.push_str("</table>");
    let mut out = format!(
        "<p>Over {} greedy episodes of {} ({} steps). Left: the cells the agent looked at (the number of looks in each). Right: where the agent stood when it looked, with the location it used most there. Hover a cell for the counts.</p>\n<div class=\"heatmaps\"><figure>{looked}<figcaption>cells looked at</figcaption></figure><figure>{from}<figcaption>where the agent looked from, and to which location</figcaption></figure></div>\n{bars}",
        episodes.len(),
        escape(&f.name()),
        m.steps
    );
    if world.has_road_users() {
        out.push_str(&traffic_attention(&m, looks, &|counts, what| {
            heat(counts, &|pos, n| {
                (
                    format!(
                        "cell (row {}, column {}): {n} looks found {what}",
                        pos.0, pos.1
                    ),
                    n.to_string(),
                )
            })
        }));
    }
    Ok(out)
}

/// On a map with road users: what the looks found (a light, a car or
/// pedestrian, nothing), as three heat maps over the map and by location, and
/// per situation of the run's whole evaluation (`looks.csv`) how the agent
/// spent its attention between the light and the traffic.
fn traffic_attention(
    m: &AttentionMap,
    looks: Option<&Looks>,
    heat: &dyn Fn(&BTreeMap<glance_world::Pos, u64>, &str) -> String,
) -> String {
    let mut out = String::from(
        "<h3>Lights or traffic</h3><p>What each look found on the attended cell after the move (what the state then held): a light facing the agent, a road user (a car or a pedestrian), or nothing (empty road, a building, a light facing away).</p><div class=\"heatmaps\">",
    );
    for (i, what_found) in ["a light", "a car or pedestrian", "nothing"]
        .into_iter()
        .enumerate()
    {
        let counts: BTreeMap<glance_world::Pos, u64> = m
            .found_at
            .iter()
            .filter(|(_, c)| c[i] > 0)
            .map(|(p, c)| (*p, c[i]))
            .collect();
        let total: u64 = counts.values().sum();
        let _ = write!(
            out,
            "<figure>{}<figcaption>looks that found {what_found} ({total})</figcaption></figure>",
            heat(&counts, what_found)
        );
    }
    out.push_str("</div><table><tr><th>location</th><th>looks</th>");
    for what in FOUND {
        let _ = write!(out, "<th>found {what}</th>");
    }
    out.push_str("</tr>");
    for (loc, found) in Location::ALL.iter().zip(&m.found_by_location) {
        let n: u64 = found.iter().sum();
        let _ = write!(out, "<tr><td>{}</td><td class=\"num\">{n}</td>", loc.name());
        for k in found {
            let _ = write!(out, "<td class=\"num\">{k} ({:.1}%)</td>", percent(*k, n));
        }
        out.push_str("</tr>");
    }
    let all: [u64; 3] = std::array::from_fn(|i| m.found_by_location.iter().map(|f| f[i]).sum());
    let n: u64 = all.iter().sum();
    let _ = write!(out, "<tr><td><b>all</b></td><td class=\"num\">{n}</td>");
    for k in all {
        let _ = write!(out, "<td class=\"num\">{k} ({:.1}%)</td>", percent(k, n));
    }
    let _ = write!(
        out,
        "</tr></table><p>{} collision{} in these episodes.</p>",
        m.collisions,
        if m.collisions == 1 { "" } else { "s" }
    );
    let Some(l) = looks else {
        out.push_str("<p class=\"note\">No <code>looks.csv</code> in the run folder: no table by situation.</p>");
        return out;
    };
    out.push_str(
        "<h3>By situation</h3><p>From <code>looks.csv</code> (every greedy evaluation episode): per situation (what the six cells held after the move, by ground truth), the steps, then the share of those steps whose attention found the light, found a road user, looked at a cell with nothing on it, or attended nothing. With more than one attended cell a step can count under several.</p><table><tr><th>situation</th><th>steps</th><th>looked at the light</th><th>looked at traffic</th><th>looked at an empty cell</th><th>attended nothing</th></tr>",
    );
    for (s, name) in SITUATIONS.iter().enumerate() {
        let steps = l.steps[s];
        let looks_on: u64 = l.at[s][..6].iter().sum();
        let empty = looks_on.saturating_sub(l.on_light[s] + l.on_traffic[s]);
        let none = l.at[s][Attention::NULL.index()];
        let _ = write!(out, "<tr><td>{name}</td><td class=\"num\">{steps}</td>");
        for k in [l.on_light[s], l.on_traffic[s], empty, none] {
            let _ = write!(out, "<td class=\"num\">{:.1}%</td>", percent(k, steps));
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
    out
}

/// `100 k / n`, 0 when `n` is 0.
fn percent(k: u64, n: u64) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

/// From dark blue (rare) through yellow to red (most).
fn heat_colour(v: f64) -> String {
    let v = v.clamp(0.0, 1.0);
    let (r, g, b) = if v < 0.5 {
        let k = v / 0.5;
        (40.0 + 215.0 * k, 90.0 + 130.0 * k, 200.0 - 170.0 * k)
    } else {
        let k = (v - 0.5) / 0.5;
        (255.0, 220.0 - 180.0 * k, 30.0)
    };
    format!("rgb({:.0},{:.0},{:.0})", r, g, b)
}

/// The curves the folder drew itself (`curves.svg`, `curve.svg`), else bands
/// over seeds drawn here from every run's `metrics.csv`, one series per arm.
fn curves_section(dir: &Path, runs: &[PathBuf], files: &[String]) -> Result<String> {
    for name in ["curves", "curve"] {
        if files
            .iter()
            .any(|f| *f == format!("{name}.svg") || *f == format!("{name}.png"))
        {
            return Ok(format!(
                "<p>Average reward per step in each episode and its {MA_WINDOW}-episode average; bands are ±1 s.d. over seeds where there are several.</p>{}",
                figure(dir, name, files)?
            ));
        }
    }
    if runs.is_empty() {
        return Ok("<p class=\"note\">No run folder here: no learning curves.</p>".into());
    }
    let mut arms: BTreeMap<String, Vec<Vec<f64>>> = BTreeMap::new();
    for rel in runs {
        let path = dir.join(rel).join("metrics.csv");
        let table = read_table(&path)?;
        let col = table
            .column("avg_reward")
            .with_context(|| format!("{}: no avg_reward column", path.display()))?;
        let avg: Vec<f64> = table
            .rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.get(col).and_then(|v| v.parse().ok()).ok_or_else(|| {
                    ReportError::Refused(format!(
                        "{}:{}: avg_reward is not a number",
                        path.display(),
                        i + 2
                    ))
                })
            })
            .collect::<Result<_>>()?;
        arms.entry(arm_of(rel))
            .or_default()
            .push(moving_average(&avg, MA_WINDOW));
    }
    let series: Vec<Series> = arms
        .iter()
        .enumerate()
        .map(|(i, (arm, curves))| {
            let n = curves.iter().map(Vec::len).min().unwrap_or(0);
            let cut: Vec<Vec<f64>> = curves.iter().map(|c| c[..n].to_vec()).collect();
            let b = Band::of(&cut);
            Series {
                label: format!(
                    "{arm} ({} seed{})",
                    curves.len(),
                    if curves.len() == 1 { "" } else { "s" }
                ),
                band: (curves.len() > 1).then(|| {
                    (
                        b.mean.iter().zip(&b.sd).map(|(m, s)| m - s).collect(),
                        b.mean.iter().zip(&b.sd).map(|(m, s)| m + s).collect(),
                    )
                }),
                mean: b.mean,
                color: PALETTE[i % PALETTE.len()],
            }
        })
        .collect();
    let panels: Vec<Panel> = series
        .chunks(SERIES_PER_PANEL)
        .map(|chunk| Panel {
            title: format!("{MA_WINDOW}-episode average reward, mean ± 1 s.d. over seeds"),
            y_label: "avg reward".into(),
            series: chunk.to_vec(),
        })
        .collect();
    let svg = plot::svg_string(
        &format!("{} runs in {} arms", runs.len(), arms.len()),
        &panels,
    )
    .map_err(|e| {
        crate::error::draw_error(format!("{}: cannot draw the curves", dir.display()), e)
    })?;
    Ok(format!(
        "<p>Drawn from every run's <code>metrics.csv</code>: per arm, the {MA_WINDOW}-episode average reward per step, mean and ±1 s.d. over seeds.</p><div class=\"plot\">{}</div>",
        svg_body(&svg)
    ))
}

/// An SVG document from its `<svg` on (no XML prologue inside HTML).
fn svg_body(svg: &str) -> &str {
    svg.find("<svg").map_or("", |i| &svg[i..])
}

/// The plot `stem` of the folder: inline SVG when it is not too large, else the PNG.
fn figure(dir: &Path, stem: &str, files: &[String]) -> Result<String> {
    let svg = format!("{stem}.svg");
    let png = format!("{stem}.png");
    let svg_path = dir.join(&svg);
    let small = std::fs::metadata(&svg_path).is_ok_and(|m| m.len() <= MAX_INLINE_SVG);
    if files.contains(&svg) && (small || !files.contains(&png)) {
        let text = std::fs::read_to_string(&svg_path)
            .with_context(|| format!("{}: cannot read", svg_path.display()))?;
        // An SVG from a folder we did not write may hold script: show it as an image.
        if text.contains("<script") || text.contains("javascript:") {
            return Ok(format!(
                "<div class=\"plot\"><img alt=\"{}\" src=\"{}\"></div>",
                escape(&svg),
                bytes_uri("image/svg+xml", text.as_bytes())
            ));
        }
        return Ok(format!("<div class=\"plot\">{}</div>", svg_body(&text)));
    }
    let path = dir.join(&png);
    let bytes = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(format!(
        "<div class=\"plot\"><img alt=\"{}\" src=\"{}\"></div>",
        escape(&png),
        bytes_uri("image/png", &bytes)
    ))
}

/// Every plot of the folder other than the learning curves.
fn figures_section(dir: &Path, files: &[String]) -> Result<String> {
    let mut stems: Vec<String> = files
        .iter()
        .filter(|f| ["svg", "png"].contains(&ext(f).as_str()))
        .filter_map(|f| {
            Path::new(f)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .filter(|s| s != "curves" && s != "curve")
        .collect();
    stems.dedup();
    let mut out = String::new();
    for stem in stems {
        let _ = write!(
            out,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            figure(dir, &stem, files)?,
            escape(&stem)
        );
    }
    Ok(out)
}

fn rules_section(f: &Featured) -> Result<String> {
    let layout = &f.layout;
    let intro = if f.roads() {
        format!(
            "<p>The greedy action of every state {} visited (lowest action index on ties), over the states of a map with road users: six occupancy digits (<code>FL FF FR L F R</code>), then the attended cell and what was on it (<code>2</code> red, <code>3</code> green, <code>4</code> a car, <code>5</code> a pedestrian, <code>9</code> nothing; <code>9</code> alone when nothing was attended). The rows the rules file names (<code>{}</code>) are marked.</p>",
            escape(&f.name()),
            escape(if f.config.rules.is_empty() {
                "rules/road-users.toml"
            } else {
                &f.config.rules
            })
        )
    } else {
        format!(
            "<p>The greedy action of every state {} visited (lowest action index on ties), as the paper's Table 2 prints rules; the rows Table 2 names are marked.</p>",
            escape(&f.name())
        )
    };
    let mut out = format!(
        "{intro}<table class=\"rules\"><tr><th>state</th><th>motor</th><th>attention</th><th>Q-value</th><th>visits</th><th>{}</th></tr>",
        if layout.is_paper() { "Table 2" } else { "Rule" }
    );
    let cells: Vec<Option<(usize, usize)>> = f.rules.iter().map(|r| layout.rule_cell(r)).collect();
    for line in readout::rule_table_in(layout, &f.q, &[])? {
        let code = layout.format_state(line.state);
        let ruled = f
            .rules
            .iter()
            .zip(&cells)
            .find(|(_, c)| c.is_some_and(|(s, _)| s == line.state))
            .map(|(r, _)| r);
        let (class, mark) = match ruled {
            Some(rule) if check_rule_in(layout, rule, &f.q)?.full() => {
                ("ok", format!("rule {}: matched", rule.label))
            }
            Some(rule) => (
                "no",
                format!("rule {}: expects {}", rule.label, rule.action),
            ),
            None => ("", String::new()),
        };
        let _ = write!(
            out,
            "<tr class=\"{class}\"><td><code>{}</code></td><td>{}</td><td>{}</td><td class=\"num\">{:.3}</td><td class=\"num\">{}</td><td>{}</td></tr>",
            escape(&code),
            line.motor,
            escape(&line.look.name()),
            line.q,
            line.visits,
            escape(&mark)
        );
    }
    for rule in &f.rules {
        if !check_rule_in(layout, rule, &f.q)?.visited {
            let _ = write!(
                out,
                "<tr class=\"no\"><td><code>{}</code></td><td>–</td><td>–</td><td>–</td><td class=\"num\">0</td><td>rule {}: never visited</td></tr>",
                escape(&layout.rules_format().format(rule.state)),
                escape(&rule.label)
            );
        }
    }
    out.push_str("</table>");
    Ok(out)
}

fn aliasing_section(f: &Featured, setup: &Setup) -> Result<String> {
    let episodes = f.config.eval_episodes.clamp(1, ATTENTION_EPISODES);
    let rows = aliasing::aliasing(setup, &f.q, episodes)?;
    if rows.is_empty() {
        return Ok(format!(
            "<p>No state of {} stood for more than one world situation in {episodes} greedy episodes.</p>",
            escape(&f.name())
        ));
    }
    let mut out = format!(
        "<p>States of {} that stood for more than one world situation in {episodes} greedy episodes (a situation: the sign digits of all six locations as the world is, <code>FL FF FR L F R</code>, 9 where no light faces the agent), and the attention that would have told them apart.</p><table><tr><th>state</th><th>steps</th><th>situations (steps)</th><th>attend to tell apart</th></tr>",
        escape(&f.name())
    );
    for r in &rows {
        let sits: Vec<String> = r
            .situations
            .iter()
            .map(|(s, n)| format!("<code>{}</code>: {n}", escape(s)))
            .collect();
        let _ = write!(
            out,
            "<tr><td><code>{}</code></td><td class=\"num\">{}</td><td>{}</td><td>{}</td></tr>",
            setup.format_state(r.state),
            r.occurrences,
            sits.join(", "),
            aliasing::names(&r.tells_apart)
        );
    }
    out.push_str("</table>");
    Ok(out)
}

/// A CSV file: its header and rows.
struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn column(&self, name: &str) -> Option<usize> {
        self.head.iter().position(|h| h == name)
    }
}

/// Read a CSV file; every problem names it.
fn read_table(path: &Path) -> Result<Table> {
    let text = glance_core::io::read_text(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .from_reader(text.as_bytes());
    let head = reader
        .headers()
        .map_err(|e| ReportError::Refused(format!("{}: not a CSV table: {e}", path.display())))?
        .iter()
        .map(str::to_string)
        .collect();
    let rows = reader
        .records()
        .map(|r| {
            r.map(|r| r.iter().map(str::to_string).collect())
                .map_err(|e| {
                    ReportError::Refused(format!("{}: not a CSV table: {e}", path.display()))
                })
        })
        .collect::<Result<_>>()?;
    Ok(Table { head, rows })
}

/// A number shown to four decimals at most; anything else as it is.
fn number(v: &str) -> String {
    match v.parse::<f64>() {
        Ok(x) if v.contains(['.', 'e', 'E']) && x.is_finite() => {
            let s = format!("{x:.4}");
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        }
        _ => v.to_string(),
    }
}

/// Every small CSV file of the folder as a table; a larger one by its size.
fn tables_section(dir: &Path, files: &[String]) -> String {
    let mut out = String::new();
    for name in files.iter().filter(|f| ext(f) == "csv") {
        let path = dir.join(name);
        let table = match read_table(&path) {
            Ok(t) => t,
            Err(e) => {
                let _ = write!(out, "<p class=\"note\">{}</p>", escape(&format!("{e:#}")));
                continue;
            }
        };
        let link = format!(
            "<a href=\"{}\"><code>{}</code></a>",
            relative_href(name),
            escape(name)
        );
        if table.rows.len() > MAX_TABLE_ROWS {
            let _ = write!(
                out,
                "<h3>{link}</h3><p>{} rows of {} columns ({}): open it in a spreadsheet or pandas.</p>",
                table.rows.len(),
                table.head.len(),
                escape(&table.head.join(", "))
            );
            continue;
        }
        let _ = write!(out, "<h3>{link}</h3><div class=\"scroll\"><table><tr>");
        for h in &table.head {
            let _ = write!(out, "<th>{}</th>", escape(h));
        }
        out.push_str("</tr>");
        for row in &table.rows {
            out.push_str("<tr>");
            for cell in row {
                let class = if cell.parse::<f64>().is_ok() {
                    " class=\"num\""
                } else {
                    ""
                };
                let _ = write!(out, "<td{class}>{}</td>", escape(&number(cell)));
            }
            out.push_str("</tr>");
        }
        out.push_str("</table></div>");
    }
    out
}

fn config_section(dir: &Path, files: &[String], featured: Option<&Featured>) -> String {
    let mut out = String::new();
    for name in files.iter().filter(|f| ext(f) == "toml") {
        let text = std::fs::read_to_string(dir.join(name)).unwrap_or_default();
        let _ = write!(
            out,
            "<details open><summary><code>{}</code></summary><pre>{}</pre></details>",
            escape(name),
            escape(&text)
        );
    }
    if let Some(f) = featured
        && !f.rel.as_os_str().is_empty()
    {
        let _ = write!(
            out,
            "<details><summary>{} (<code>{}</code>)</summary><pre>{}</pre></details>",
            escape(&f.name()),
            escape(&f.rel.join("config.toml").display().to_string()),
            escape(&f.config.to_toml())
        );
    }
    if out.is_empty() {
        out.push_str("<p class=\"note\">No configuration file here.</p>");
    }
    out
}

/// The link to a file of the folder: its name percent-encoded (`:` too), so
/// that it is always a relative path (a file named `javascript:alert(1).csv`
/// links to `javascript%3Aalert%281%29.csv`, a file, never a script URL).
pub fn relative_href(name: &str) -> String {
    let mut out = String::new();
    for b in name.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' | b'/' => {
                out.push(b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}

/// The page's Content-Security-Policy: nothing from the network, no plugins,
/// no forms, no base URL; its own inline script and style, and images from
/// the folder or inline.
pub const CSP: &str = "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src 'self' data:; media-src 'self' data:; object-src 'none'; base-uri 'none'; form-action 'none'";

fn files_section(dir: &Path, files: &[String], runs: usize) -> String {
    let mut out = String::from("<ul class=\"files\">");
    for name in files {
        let size = std::fs::metadata(dir.join(name)).map_or(0, |m| m.len());
        let _ = write!(
            out,
            "<li><a href=\"{}\"><code>{}</code></a> <span class=\"size\">{}</span></li>",
            relative_href(name),
            escape(name),
            human_size(size)
        );
    }
    out.push_str("</ul>");
    if runs > 1 {
        let _ = write!(
            out,
            "<p>and {runs} run folders, each with its own <code>config.toml</code>, <code>metrics.csv</code>, <code>qtable.json</code>, <code>rules.md</code> and curves.</p>"
        );
    }
    out
}

fn human_size(n: u64) -> String {
    match n {
        0..1024 => format!("{n} B"),
        1024..1_048_576 => format!("{:.1} KiB", n as f64 / 1024.0),
        _ => format!("{:.1} MiB", n as f64 / 1_048_576.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_in_markdown_is_text_and_images_are_left_out() {
        let html = markdown(
            "A <b>bold</b> claim.\n\n<script>alert(1)</script>\n\n![curves](curves.png)\n\n| a | b |\n|---|---|\n| 1 | <i>2</i> |\n",
        );
        assert!(!html.contains("<b>") && !html.contains("<script") && !html.contains("<i>"));
        assert!(html.contains("&lt;b&gt;bold&lt;/b&gt;") && html.contains("&lt;script&gt;"));
        assert!(!html.contains("curves.png") && !html.contains("<img"));
        assert!(html.contains("<table>"), "tables are rendered: {html}");
    }

    #[test]
    fn arms_drop_the_seed_and_numbers_are_rounded() {
        assert_eq!(arm_of(Path::new("chain/seed-003/2-b")), "chain/2-b");
        assert_eq!(
            arm_of(Path::new("q-learning-rules/seed-001")),
            "q-learning-rules"
        );
        assert_eq!(arm_of(Path::new("")), "run");
        assert_eq!(number("0.123456789"), "0.1235");
        assert_eq!(number("2.50"), "2.5");
        assert_eq!(number("17"), "17");
        assert_eq!(number("rules"), "rules");
        assert_eq!(number("1e-9"), "0");
    }

    #[test]
    fn the_kind_comes_from_the_files() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        assert_eq!(Kind::of(dir).unwrap(), Kind::Other);
        std::fs::write(dir.join("sweep.toml"), "[grid]\nalpha = [0.1]\n").unwrap();
        assert_eq!(Kind::of(dir).unwrap(), Kind::Sweep);
        std::fs::write(dir.join("experiment.toml"), "experiment = \"bottleneck\"\n").unwrap();
        assert_eq!(
            Kind::of(dir).unwrap(),
            Kind::Experiment("bottleneck".into())
        );
        std::fs::write(dir.join("experiment.toml"), "experiment = [").unwrap();
        let err = Kind::of(dir).unwrap_err().to_string();
        assert!(
            err.contains("experiment.toml") && err.contains("not TOML"),
            "{err}"
        );
    }

    #[test]
    fn links_are_relative_the_page_has_a_csp_and_no_machine_path() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(dir.join("javascript:alert(1).csv"), "a,b\n1,2\n").unwrap();
        std::fs::write(dir.join("notes.csv"), "a,b\n1,2\n").unwrap();
        let page = std::fs::read_to_string(write(dir, None).unwrap()).unwrap();
        assert!(!page.contains("href=\"javascript:"), "a live script link");
        assert!(
            page.contains("href=\"javascript%3Aalert%281%29.csv\""),
            "{page}"
        );
        assert!(page.contains("href=\"notes.csv\""));
        assert!(page.contains(&format!(
            "http-equiv=\"Content-Security-Policy\" content=\"{CSP}\""
        )));
        let full = dir.canonicalize().unwrap();
        assert!(
            !page.contains(&*dir.to_string_lossy()) && !page.contains(&*full.to_string_lossy())
        );
        assert_eq!(relative_href("a b/c.csv"), "a%20b/c.csv");
    }
}
