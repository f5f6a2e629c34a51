//! The files of a run folder, as data: `config.toml`, `metrics.csv`,
//! `qtable.json` and `evaluation.csv` (written last: it marks a finished run);
//! for the bottleneck's sight runs `policy.csv` and `sight.csv` instead of the
//! Q-table. The report crate adds `rules.md` and the curves from these.
//!
//! On a map with road users `metrics.csv` and `evaluation.csv` end with a
//! `collisions` column, and a run keeps `looks.csv` (where the greedy policy
//! looked in each situation); on other maps neither, so their files are those
//! of before road users existed. A run of `glance train` there keeps its
//! `qtable.json` over the road-user states (`1010002@FR`;
//! [`glance_core::layout::Layout::Roads`]); the road-users experiment's runs
//! keep `policy.csv` and `sight.csv` like the bottleneck's.

use std::fmt::Write as _;
use std::path::Path;

use glance_core::action::Sight;
use glance_core::config::Config;
use glance_core::critic::table2;
use glance_core::layout::Layout;
use glance_core::metrics::{EpisodeMetrics, Evaluation, Looks, SITUATIONS};
use glance_core::perception::visual::AttentionStats;
use glance_core::qtable_file::{qtable_json_in, read_table};
use glance_core::readout::{RowMatch, check_rules, paper_shaped};
use glance_core::setup::Setup;
use glance_core::trainer::{RunResult, VisionStats};
use glance_learn::QTable;
use glance_world::Attention;

use crate::folder::{csv_rows, field, write_file};
use crate::stats::{MA_WINDOW, moving_average};
use crate::{Context, Result, bail};

/// The file holding a run's greedy evaluation; written last, it marks a finished run.
pub const EVALUATION_FILE: &str = "evaluation.csv";
/// The file that marks a finished sight run (written last).
pub const SIGHT_FILE: &str = "sight.csv";

pub use glance_core::metrics::EPISODE_COLUMNS;

/// `metrics.csv` of any run's episodes on a map without road users:
/// [`EPISODE_COLUMNS`], then how often each location was attended and how
/// often nothing was (`att_N`).
pub fn episodes_csv(episodes: &[EpisodeMetrics]) -> String {
    metrics_csv(episodes, false)
}

/// `metrics.csv`: [`episodes_csv`], then, when `collisions` (a map with road
/// users), the collisions of each episode in a last column `collisions`.
pub fn metrics_csv(episodes: &[EpisodeMetrics], collisions: bool) -> String {
    let mut out = String::from(EPISODE_COLUMNS);
    for i in 0..Attention::COUNT {
        out.push_str(&format!(
            ",att_{}",
            Attention::from_index(i).map_or("?", |a| a.name())
        ));
    }
    if collisions {
        out.push_str(",collisions");
    }
    out.push('\n');
    for (row, m) in episode_rows(episodes).iter().zip(episodes) {
        out.push_str(row);
        for c in m.attention {
            let _ = write!(out, ",{c}");
        }
        if collisions {
            let _ = write!(out, ",{}", m.collisions);
        }
        out.push('\n');
    }
    out
}

/// One line per episode (no newline) with the fields of [`EPISODE_COLUMNS`].
pub fn episode_rows(episodes: &[EpisodeMetrics]) -> Vec<String> {
    let avg: Vec<f64> = episodes.iter().map(|m| m.avg_reward()).collect();
    let ma = moving_average(&avg, MA_WINDOW);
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

/// `evaluation.csv`: the greedy evaluation in one row.
pub fn evaluation_csv(eval: &Evaluation) -> String {
    evaluation_csv_for(eval, false)
}

/// `evaluation.csv`, with a last column `collisions` when `collisions` (a map with road users).
pub fn evaluation_csv_for(eval: &Evaluation, collisions: bool) -> String {
    let (head, value) = if collisions {
        (",collisions", format!(",{}", eval.collisions))
    } else {
        ("", String::new())
    };
    format!(
        "episodes,avg_reward,off_road,red_lights,signal_entries{head}\n{},{},{},{},{}{value}\n",
        eval.episodes, eval.avg_reward, eval.off_road, eval.red_lights, eval.signal_entries
    )
}

/// The file of a run on a map with road users that keeps where its greedy policy looked.
pub const LOOKS_FILE: &str = "looks.csv";

/// The header of [`LOOKS_FILE`].
const LOOKS_HEADER: &str =
    "situation,steps,att_FL,att_FF,att_FR,att_L,att_F,att_R,att_N,on_light,on_traffic";

/// `looks.csv`: per situation, the steps and where the greedy policy looked.
pub fn looks_csv(looks: &Looks) -> String {
    let mut out = format!("{LOOKS_HEADER}\n");
    for (s, name) in SITUATIONS.iter().enumerate() {
        let _ = write!(out, "{name},{}", looks.steps[s]);
        for c in looks.at[s] {
            let _ = write!(out, ",{c}");
        }
        let _ = writeln!(out, ",{},{}", looks.on_light[s], looks.on_traffic[s]);
    }
    out
}

/// Read `looks.csv` back, if the folder has one.
pub fn read_looks(dir: &Path) -> Result<Option<Looks>> {
    let path = dir.join(LOOKS_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let rows = csv_rows(&path, "situation,steps")?;
    let mut looks = Looks::default();
    for s in 0..SITUATIONS.len() {
        let line = s + 2;
        let row = rows
            .get(s)
            .with_context(|| format!("{}: line {line} is missing", path.display()))?;
        looks.steps[s] = field(&path, row, 1, line)?;
        for i in 0..Attention::COUNT {
            looks.at[s][i] = field(&path, row, 2 + i, line)?;
        }
        looks.on_light[s] = field(&path, row, 2 + Attention::COUNT, line)?;
        looks.on_traffic[s] = field(&path, row, 3 + Attention::COUNT, line)?;
    }
    Ok(Some(looks))
}

/// How a run folder keeps what was learned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunFiles {
    /// `qtable.json` (the paper's states and actions).
    Table,
    /// `policy.csv` and `sight.csv` (the bottleneck's runs, any sight).
    Sight,
}

impl RunFiles {
    /// The file written last, whose presence marks a finished run.
    pub fn marker(self) -> &'static str {
        match self {
            RunFiles::Table => EVALUATION_FILE,
            RunFiles::Sight => SIGHT_FILE,
        }
    }

    /// Every file of a finished run folder.
    pub fn finished(self) -> &'static [&'static str] {
        match self {
            RunFiles::Table => &["metrics.csv", "qtable.json", EVALUATION_FILE],
            RunFiles::Sight => &["metrics.csv", "policy.csv", EVALUATION_FILE, SIGHT_FILE],
        }
    }
}

/// The files a finished run folder of `kind` holds.
pub fn is_finished(dir: &Path, kind: RunFiles) -> bool {
    kind.finished().iter().all(|f| dir.join(f).exists())
}

/// The file of a visual run that keeps what its attention did.
pub const VISION_FILE: &str = "attention.csv";

/// The columns `attention.csv` gains on a map with road users.
const ROAD_VISION_COLUMNS: &str = "looks,looks_with_road_user,aoi_on_road_user,aoi_elsewhere,road_user_reads,road_user_reads_right";

/// `attention.csv` of a visual run: what attention did while learning and in
/// evaluation; on a map with road users (`roads`) six more columns
/// ([`AttentionStats`]: looks, looks with a road user in view and on one,
/// AOIs off the attended tile, road users read and read right), absent
/// otherwise so that the paper's visual runs write what they did.
pub fn vision_csv(v: &VisionStats, roads: bool) -> String {
    let mut out =
        String::from("phase,percepts,looks_with_light,aoi_on_light,sign_errors,layout_errors");
    if roads {
        out.push(',');
        out.push_str(ROAD_VISION_COLUMNS);
    }
    out.push('\n');
    for (phase, s) in [("learning", v.learning), ("evaluation", v.evaluation)] {
        let _ = write!(
            out,
            "{phase},{},{},{},{},{}",
            s.percepts, s.looks_with_light, s.aoi_on_light, s.sign_errors, s.layout_errors
        );
        if roads {
            let _ = write!(
                out,
                ",{},{},{},{},{},{}",
                s.looks,
                s.looks_with_road_user,
                s.aoi_on_road_user,
                s.aoi_elsewhere,
                s.road_user_reads,
                s.road_user_reads_right
            );
        }
        out.push('\n');
    }
    out
}

/// Read `attention.csv` back, if the folder has one.
pub fn read_vision(dir: &Path) -> Result<Option<VisionStats>> {
    let path = dir.join(VISION_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let rows = csv_rows(&path, "phase,percepts")?;
    let stats = |i: usize| -> Result<AttentionStats> {
        let row = rows
            .get(i)
            .with_context(|| format!("{}: line {} is missing", path.display(), i + 2))?;
        // The road-user columns, when the file has them (a longer row).
        let road = |j: usize| -> Result<u64> {
            if row.len() > 6 {
                field(&path, row, 6 + j, i + 2)
            } else {
                Ok(0)
            }
        };
        Ok(AttentionStats {
            percepts: field(&path, row, 1, i + 2)?,
            looks_with_light: field(&path, row, 2, i + 2)?,
            aoi_on_light: field(&path, row, 3, i + 2)?,
            sign_errors: field(&path, row, 4, i + 2)?,
            layout_errors: field(&path, row, 5, i + 2)?,
            looks: road(0)?,
            looks_with_road_user: road(1)?,
            aoi_on_road_user: road(2)?,
            aoi_elsewhere: road(3)?,
            road_user_reads: road(4)?,
            road_user_reads_right: road(5)?,
        })
    };
    Ok(Some(VisionStats {
        learning: stats(0)?,
        evaluation: stats(1)?,
    }))
}

/// Write every data file of a run into `dir` (which must exist); the marker comes last.
pub fn write_run(dir: &Path, setup: &Setup, run: &RunResult, kind: RunFiles) -> Result<()> {
    let roads = setup.world.has_road_users();
    write_file(dir, "config.toml", run.config.to_toml().as_bytes())?;
    write_file(
        dir,
        "metrics.csv",
        metrics_csv(&run.episodes, roads).as_bytes(),
    )?;
    if let Some(v) = &run.vision {
        write_file(dir, VISION_FILE, vision_csv(v, roads).as_bytes())?;
    }
    if let Some(l) = &run.looks {
        write_file(dir, LOOKS_FILE, looks_csv(l).as_bytes())?;
    }
    let evaluation = evaluation_csv_for(&run.eval, roads);
    match kind {
        RunFiles::Table => {
            let Some(layout) = setup
                .layout()
                .filter(|l| l.fits(run.q.n_states(), run.q.n_actions()))
            else {
                bail!(
                    "{}: a run of {} × {} values has no qtable.json; it is a sight run",
                    dir.display(),
                    run.q.n_states(),
                    run.q.n_actions()
                );
            };
            write_file(
                dir,
                "qtable.json",
                qtable_json_in(&layout, &run.q, &run.decisions).as_bytes(),
            )?;
            write_file(dir, EVALUATION_FILE, evaluation.as_bytes())?;
        }
        RunFiles::Sight => {
            write_file(dir, "policy.csv", policy_csv(setup, &run.q).as_bytes())?;
            write_file(dir, EVALUATION_FILE, evaluation.as_bytes())?;
            let sight = SightRun::of(run)?;
            write_file(dir, SIGHT_FILE, sight_csv(setup, &sight).as_bytes())?;
        }
    }
    Ok(())
}

/// Read a finished run folder back, checking that it holds `config`'s run.
pub fn read_run(dir: &Path, config: &Config) -> Result<RunResult> {
    read_run_layout(dir, config).map(|(run, _)| run)
}

/// [`read_run`], with what the states and actions of its `qtable.json` are.
pub fn read_run_layout(dir: &Path, config: &Config) -> Result<(RunResult, Layout)> {
    let episodes = read_metrics(dir, config)?;
    let path = dir.join("qtable.json");
    let table = read_table(&path)?;
    if table.layout.sight() != config.sight() {
        bail!(
            "{}: holds a Q-table of sight {}, but config.toml asks for sight {}",
            path.display(),
            table.layout.sight().name(),
            config.sight().name()
        );
    }
    let (q, decisions) = (table.q, table.decisions);
    let run = RunResult {
        config: config.clone(),
        episodes,
        q,
        decisions,
        eval: read_evaluation(dir)?,
        eval_states: 0,
        vision: read_vision(dir)?,
        looks: read_looks(dir)?,
    };
    Ok((run, table.layout))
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
            collisions: 0,
            attention: [0; Attention::COUNT],
        };
        for k in 0..Attention::COUNT {
            m.attention[k] = field(&path, row, 7 + k, line)?;
        }
        // The `collisions` column of a map with road users, after the attention counts.
        if row.len() > 7 + Attention::COUNT {
            m.collisions = field(&path, row, 7 + Attention::COUNT, line)?;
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
        .with_context(|| format!("{}: no data row", path.display()))?;
    Ok(Evaluation {
        episodes: field(&path, row, 0, 2)?,
        avg_reward: field(&path, row, 1, 2)?,
        off_road: field(&path, row, 2, 2)?,
        red_lights: field(&path, row, 3, 2)?,
        signal_entries: field(&path, row, 4, 2)?,
        collisions: if row.len() > 5 {
            field(&path, row, 5, 2)?
        } else {
            0
        },
    })
}

/// A run of the bottleneck experiment, as its folder keeps it.
#[derive(Clone, Debug, PartialEq)]
pub struct SightRun {
    pub sight: Sight,
    /// The resolved configuration.
    pub config: Config,
    /// Per learning episode.
    pub episodes: Vec<EpisodeMetrics>,
    /// The greedy policy in evaluation.
    pub eval: Evaluation,
    /// Distinct states the agent acted in while learning.
    pub states_visited: usize,
    /// Distinct states the greedy policy acted in during evaluation.
    pub eval_states: usize,
    /// On the paper's states only: the rows of Table 2 its greedy policy
    /// matches (the bottleneck compares with Table 2 itself, whatever `rules` says).
    pub table2: Option<Vec<RowMatch>>,
    /// On a map with road users: where the greedy policy looked in each situation.
    pub looks: Option<Looks>,
}

impl SightRun {
    /// The summary of a run just trained (Table 2 compared, whatever the run's rules file).
    pub fn of(run: &RunResult) -> Result<SightRun> {
        let q = &run.q;
        Ok(SightRun {
            sight: run.config.sight(),
            config: run.config.clone(),
            episodes: run.episodes.clone(),
            eval: run.eval.clone(),
            states_visited: (0..q.n_states()).filter(|&s| q.state_visits(s) > 0).count(),
            eval_states: run.eval_states,
            table2: if paper_shaped(q) {
                Some(check_rules(&table2(), q)?)
            } else {
                None
            },
            looks: run.looks.clone(),
        })
    }
}

/// The header of `sight.csv`; its rule columns are Table 2's four rows.
const SIGHT_HEADER: &str = "sight,digits,states,actions,states_visited,eval_states,rule1_motor,rule1_attention,rule2_motor,rule2_attention,rule3_motor,rule3_attention,rule4-5_motor,rule4-5_attention";

/// `policy.csv`: the greedy action of every state visited in learning (lowest index on ties).
pub fn policy_csv(setup: &Setup, q: &QTable) -> String {
    let mut rows: Vec<(String, String)> = (0..q.n_states())
        .filter(|&s| q.state_visits(s) > 0)
        .map(|s| {
            let a = q.greedy(s);
            (
                setup.format_state(s),
                format!(
                    "{},{},{}",
                    q.state_visits(s),
                    setup.format_action(a),
                    q.get(s, a)
                ),
            )
        })
        .collect();
    rows.sort();
    let mut out = String::from("state,visits,greedy_action,q\n");
    for (s, rest) in rows {
        let _ = writeln!(out, "{s},{rest}");
    }
    out
}

fn sight_csv(setup: &Setup, run: &SightRun) -> String {
    let s = run.sight;
    let mut out = format!(
        "{SIGHT_HEADER}\n{},{},{},{},{},{}",
        s.name(),
        s.digits(),
        setup.n_states(),
        setup.n_actions(),
        run.states_visited,
        run.eval_states
    );
    match &run.table2 {
        Some(t) => {
            for m in t.iter().take(4) {
                let _ = write!(out, ",{},{}", m.motor as u8, m.attention as u8);
            }
        }
        None => out.push_str(",,,,,,,,"),
    }
    out.push('\n');
    out
}

/// Read a finished sight run folder back, checking it holds `config`'s run.
pub fn read_sight_run(dir: &Path, config: &Config) -> Result<SightRun> {
    let sight = config.sight();
    let episodes = read_metrics(dir, config)?;
    let eval = read_evaluation(dir)?;
    let path = dir.join(SIGHT_FILE);
    let rows = csv_rows(&path, "sight,digits")?;
    let row = rows
        .first()
        .with_context(|| format!("{}: no data row", path.display()))?;
    if row.first().map(String::as_str) != Some(sight.name().as_str()) {
        bail!(
            "{}: holds a run with sight {:?}, not {}; use another --out, or --force to replace it",
            dir.display(),
            row.first().cloned().unwrap_or_default(),
            sight.name()
        );
    }
    let table2 = if row.get(6).is_some_and(|v| !v.is_empty()) {
        let mut t = vec![RowMatch::default(); 4];
        for (i, m) in t.iter_mut().enumerate() {
            let motor: u8 = field(&path, row, 6 + 2 * i, 2)?;
            let attention: u8 = field(&path, row, 7 + 2 * i, 2)?;
            *m = RowMatch {
                visited: true,
                motor: motor == 1,
                attention: attention == 1,
            };
        }
        Some(t)
    } else {
        None
    };
    Ok(SightRun {
        sight,
        config: config.clone(),
        episodes,
        eval,
        states_visited: field(&path, row, 4, 2)?,
        eval_states: field(&path, row, 5, 2)?,
        table2,
        looks: read_looks(dir)?,
    })
}
