//! The files of a run folder: `config.toml`, `metrics.csv`, `qtable.json`,
//! `rules.md`, `curve.png`, `curve.svg`; and reading a Q-table back.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use glance_learn::QTable;
use glance_world::{Action, Attention};
use serde_json::{Map, Value, json};

use crate::config::Config;
use crate::episode::EpisodeMetrics;
use crate::io::{read_text, write_atomic};
use crate::plot::{self, PALETTE, Panel, Series};
use crate::readout::{TABLE2, check_table2, format_rule_table};
use crate::run::{Evaluation, RunResult};
use crate::state;

/// The format name and version written into every Q-table file.
pub const QTABLE_FORMAT: &str = "glance-qtable";
/// The Q-table file version this build reads and writes.
pub const QTABLE_VERSION: u64 = 1;
/// The window of the moving average (Fig. 4, bottom row).
pub const MA_WINDOW: usize = 50;
/// The file holding a run's greedy evaluation; written last, it marks a finished run.
pub const EVALUATION_FILE: &str = "evaluation.csv";

/// Refuse to write into a folder that already holds results (any of
/// `markers`), unless `force`.
pub fn prepare_dir(dir: &Path, force: bool, markers: &[&str]) -> Result<()> {
    if let Some(marker) = markers.iter().find(|m| dir.join(m).exists())
        && !force
    {
        bail!(
            "{} already holds results ({marker}); pass --resume {} to continue it, --force to replace it, or choose another --out",
            dir.display(),
            dir.display()
        );
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the folder", dir.display()))
}

/// Write `contents` to `dir/name` atomically (see [`write_atomic`]).
pub fn write_file(dir: &Path, name: &str, contents: &[u8]) -> Result<PathBuf> {
    let path = dir.join(name);
    write_atomic(&path, contents).with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(path)
}

/// `metrics.csv`: one row per episode.
pub fn metrics_csv(run: &RunResult) -> String {
    episodes_csv(&run.episodes)
}

/// `metrics.csv` of any run's episodes: [`EPISODE_COLUMNS`], then how often
/// each location was attended and how often nothing was (`att_N`).
pub fn episodes_csv(episodes: &[EpisodeMetrics]) -> String {
    let mut out = String::from(EPISODE_COLUMNS);
    for i in 0..Attention::COUNT {
        out.push_str(&format!(
            ",att_{}",
            Attention::from_index(i).map_or("?", |a| a.name())
        ));
    }
    out.push('\n');
    for (row, m) in rows_of(episodes).iter().zip(episodes) {
        out.push_str(row);
        for c in m.attention {
            let _ = write!(out, ",{c}");
        }
        out.push('\n');
    }
    out
}

/// The columns every per-episode CSV starts with.
pub const EPISODE_COLUMNS: &str =
    "episode,avg_reward,avg_reward_ma50,total_reward,off_road,red_lights,signal_entries";

/// One line per episode (no newline) with the fields of [`EPISODE_COLUMNS`].
pub fn episode_rows(run: &RunResult) -> Vec<String> {
    rows_of(&run.episodes)
}

fn rows_of(episodes: &[EpisodeMetrics]) -> Vec<String> {
    let avg: Vec<f64> = episodes.iter().map(|m| m.avg_reward()).collect();
    let ma = plot::moving_average(&avg, MA_WINDOW);
    episodes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            format!(
                "{},{},{},{},{},{},{}",
                i + 1,
                avg[i],
                ma[i],
                m.total_reward,
                m.off_road,
                m.red_lights,
                m.signal_entries
            )
        })
        .collect()
}

/// `qtable.json`: every visited state by its seven-digit code, values and visits by action name.
pub fn qtable_json(q: &QTable) -> String {
    let names: Vec<String> = Action::all().map(|a| a.to_string()).collect();
    let mut states = Map::new();
    for s in 0..q.n_states() {
        if q.state_visits(s) == 0 {
            continue;
        }
        let mut values = Map::new();
        let mut visits = Map::new();
        for (a, name) in names.iter().enumerate() {
            values.insert(name.clone(), json!(q.get(s, a)));
            visits.insert(name.clone(), json!(q.visits(s, a)));
        }
        states.insert(
            state::format(s),
            json!({
                "greedy": names[q.greedy(s)],
                "visits": q.state_visits(s),
                "q": values,
                "action_visits": visits,
            }),
        );
    }
    let doc = json!({
        "format": QTABLE_FORMAT,
        "version": QTABLE_VERSION,
        "actions": names,
        "states": states,
    });
    let mut text = serde_json::to_string_pretty(&doc).unwrap_or_default();
    text.push('\n');
    text
}

/// Read a `qtable.json` back; every problem names the file.
pub fn read_qtable(path: &Path) -> Result<QTable> {
    let text =
        read_text(path).with_context(|| format!("{}: cannot read the Q-table", path.display()))?;
    parse_qtable(&path.display().to_string(), &text)
}

/// Parse the text of a `qtable.json`; `name` names it in every error.
pub fn parse_qtable(name: &str, text: &str) -> Result<QTable> {
    let bad = |what: &str| anyhow::anyhow!("{name}: {what}");
    let doc: Value = serde_json::from_str(text)
        .map_err(|e| bad(&format!("not a glance Q-table (invalid JSON: {e})")))?;
    if doc.get("format").and_then(Value::as_str) != Some(QTABLE_FORMAT) {
        return Err(bad(
            "not a glance Q-table (no \"format\": \"glance-qtable\")",
        ));
    }
    match doc.get("version").and_then(Value::as_u64) {
        Some(QTABLE_VERSION) => {}
        Some(v) => {
            return Err(bad(&format!(
                "Q-table format version {v}; this glance reads version {QTABLE_VERSION}"
            )));
        }
        None => return Err(bad("the Q-table has no format version")),
    }
    let states = doc
        .get("states")
        .and_then(Value::as_object)
        .ok_or_else(|| bad("the Q-table has no \"states\" object"))?;
    let mut values = vec![0.0; state::N_STATES * Action::COUNT];
    let mut visits = vec![0u32; state::N_STATES * Action::COUNT];
    for (code, entry) in states {
        let s = state::parse(code)
            .ok_or_else(|| bad(&format!("state {code:?} is not a seven-digit state")))?;
        let qv = entry.get("q").and_then(Value::as_object);
        let nv = entry.get("action_visits").and_then(Value::as_object);
        let (Some(qv), Some(nv)) = (qv, nv) else {
            return Err(bad(&format!(
                "state {code} lacks \"q\" or \"action_visits\""
            )));
        };
        for a in Action::all() {
            let name = a.to_string();
            let v = qv
                .get(&name)
                .and_then(Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("state {code}: no finite number for action {name}")))?;
            let n = nv
                .get(&name)
                .and_then(Value::as_u64)
                .ok_or_else(|| bad(&format!("state {code}: no visit count for action {name}")))?;
            values[s * Action::COUNT + a.index()] = v;
            visits[s * Action::COUNT + a.index()] = u32::try_from(n).unwrap_or(u32::MAX);
        }
    }
    QTable::from_parts(state::N_STATES, Action::COUNT, values, visits)
        .ok_or_else(|| bad("the Q-table has the wrong shape"))
}

/// `rules.md`: the learned rule table and the Table 2 check.
pub fn rules_md(run: &RunResult) -> String {
    let mut out = format!(
        "# Learned rules: map {}, {} critic, seed {}\n\nThe greedy action of every visited state (lowest action index on ties).\n\n",
        run.config.map,
        run.config.critic.name(),
        run.config.seed
    );
    out.push_str(&format_rule_table(&run.q));
    out.push_str(
        "\n## Table 2\n\n| Rule | State | Expected | Motor | Attention |\n|---|---|---|---|---|\n",
    );
    for (row, m) in TABLE2.iter().zip(check_table2(&run.q)) {
        let yes = |b: bool| if b { "matched" } else { "not matched" };
        out.push_str(&format!(
            "| {} | {} | {}+{} | {} | {} |\n",
            row.rule,
            row.state,
            row.motor,
            row.attention,
            yes(m.motor),
            yes(m.attention)
        ));
    }
    out.push_str(&format!(
        "\n## Evaluation\n\n{} greedy episodes: average reward per step {:.4}, off-road moves {}, red lights run {} in {} entries into signalised intersections.\n",
        run.eval.episodes, run.eval.avg_reward, run.eval.off_road, run.eval.red_lights, run.eval.signal_entries
    ));
    out
}

/// The two panels of Fig. 4 for one run.
pub fn run_panels(run: &RunResult) -> Vec<Panel> {
    let avg: Vec<f64> = run.episodes.iter().map(|m| m.avg_reward()).collect();
    let ma = plot::moving_average(&avg, MA_WINDOW);
    let series = |label: &str, mean: Vec<f64>| Series {
        label: label.into(),
        mean,
        band: None,
        color: PALETTE[0],
    };
    vec![
        Panel {
            title: "Average reward per step in each episode".into(),
            y_label: "avg reward".into(),
            series: vec![series(&format!("seed {}", run.config.seed), avg)],
        },
        Panel {
            title: format!("Average over a {MA_WINDOW}-episode window"),
            y_label: "avg reward".into(),
            series: vec![series(&format!("seed {}", run.config.seed), ma)],
        },
    ]
}

/// `evaluation.csv`: the greedy evaluation in one row.
pub fn evaluation_csv(eval: &Evaluation) -> String {
    format!(
        "episodes,avg_reward,off_road,red_lights,signal_entries\n{},{},{},{},{}\n",
        eval.episodes, eval.avg_reward, eval.off_road, eval.red_lights, eval.signal_entries
    )
}

/// The data rows of a CSV file of ours, split into fields, after checking its header.
pub fn csv_rows(path: &Path, header_start: &str) -> Result<Vec<Vec<String>>> {
    let text = read_text(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines();
    if !lines.next().is_some_and(|h| h.starts_with(header_start)) {
        bail!(
            "{}: not a file glance wrote (its header does not start with {header_start:?})",
            path.display()
        );
    }
    Ok(lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect())
}

pub fn field<T: std::str::FromStr>(
    path: &Path,
    row: &[String],
    i: usize,
    line: usize,
) -> Result<T> {
    row.get(i).and_then(|v| v.parse().ok()).ok_or_else(|| {
        anyhow::anyhow!(
            "{}:{}: field {} is missing or not a number",
            path.display(),
            line,
            i + 1
        )
    })
}

/// Read a finished run folder back, checking that it holds `config`'s run.
pub fn read_run(dir: &Path, config: &Config) -> Result<RunResult> {
    let episodes = read_metrics(dir, config)?;
    let q = read_qtable(&dir.join("qtable.json"))?;
    Ok(RunResult {
        config: config.clone(),
        episodes,
        q,
        eval: read_evaluation(dir)?,
    })
}

/// The episodes of `dir/metrics.csv`, after checking that `dir/config.toml` is `config`.
pub fn read_metrics(dir: &Path, config: &Config) -> Result<Vec<EpisodeMetrics>> {
    let written = Config::from_file(&dir.join("config.toml"))?;
    if &written != config {
        bail!(
            "{}: holds a run with another configuration; use another --out, or --force to replace it",
            dir.display()
        );
    }
    let path = dir.join("metrics.csv");
    let mut episodes = Vec::new();
    for (i, row) in csv_rows(&path, "episode,avg_reward")?.iter().enumerate() {
        let line = i + 2;
        let mut m = EpisodeMetrics {
            total_reward: field(&path, row, 3, line)?,
            steps: config.episode_steps as u32,
            off_road: field(&path, row, 4, line)?,
            red_lights: field(&path, row, 5, line)?,
            signal_entries: field(&path, row, 6, line)?,
            attention: [0; Attention::COUNT],
        };
        for k in 0..Attention::COUNT {
            m.attention[k] = field(&path, row, 7 + k, line)?;
        }
        episodes.push(m);
    }
    if episodes.len() != config.episodes {
        bail!(
            "{}: holds {} episodes, not {}",
            path.display(),
            episodes.len(),
            config.episodes
        );
    }
    Ok(episodes)
}

/// The greedy evaluation of `dir/evaluation.csv`.
pub fn read_evaluation(dir: &Path) -> Result<Evaluation> {
    let path = dir.join(EVALUATION_FILE);
    let rows = csv_rows(&path, "episodes,avg_reward")?;
    let row = rows
        .first()
        .ok_or_else(|| anyhow::anyhow!("{}: no data row", path.display()))?;
    Ok(Evaluation {
        episodes: field(&path, row, 0, 2)?,
        avg_reward: field(&path, row, 1, 2)?,
        off_road: field(&path, row, 2, 2)?,
        red_lights: field(&path, row, 3, 2)?,
        signal_entries: field(&path, row, 4, 2)?,
    })
}

/// Write every file of a run into `dir` (which must exist); `evaluation.csv`
/// comes last and marks the run finished.
pub fn write_run(dir: &Path, run: &RunResult) -> Result<()> {
    write_file(dir, "config.toml", run.config.to_toml().as_bytes())?;
    write_file(dir, "metrics.csv", metrics_csv(run).as_bytes())?;
    write_file(dir, "qtable.json", qtable_json(&run.q).as_bytes())?;
    write_file(dir, "rules.md", rules_md(run).as_bytes())?;
    let title = format!(
        "map {}, {} critic, seed {}",
        run.config.map,
        run.config.critic.name(),
        run.config.seed
    );
    plot::write_curves(
        &dir.join("curve.png"),
        &dir.join("curve.svg"),
        &title,
        &run_panels(run),
    )
    .map_err(|e| anyhow::anyhow!("{}: cannot draw the learning curve: {e}", dir.display()))?;
    write_file(dir, EVALUATION_FILE, evaluation_csv(&run.eval).as_bytes())?;
    Ok(())
}
