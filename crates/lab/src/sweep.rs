//! `glance sweep FILE.toml`: the cross product of any configuration keys ×
//! seeds, every run in its own folder, one tidy CSV of every episode of every
//! run, and a summary per point. A sweep stopped and started again skips the
//! runs already finished.
//!
//! A sweep can be split for a job array: `--shard I/N` runs every N-th run
//! (the I-th of each N, in point-then-seed order) into its own folder, and
//! [`merge`] gathers the finished shards' folders into one, from which the
//! tidy CSV and the summary are written as if the sweep had run in one go.
//!
//! ```toml
//! seeds = 5          # seeds per point (default 10)
//! seed = 1           # the first seed (default 1)
//! [base]             # any configuration keys, for every run
//! episodes = 500
//! [grid]             # each key a list of values; every combination is a point
//! alpha = [0.1, 0.3]
//! critic = ["rules", "traffic"]
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::AtomicBool;

use glance_core::config::Config;
use glance_core::critic::Rule;
use glance_core::readout::check_rules;
use glance_core::setup::load_rules;
use glance_core::trainer::RunResult;
use serde::Deserialize;

use crate::files::{EPISODE_COLUMNS, RunFiles, episode_rows, is_finished};
use crate::folder::{RunFolder, copy_file, write_file};
use crate::pool::{Arm, Ended, run_arms, seed_dir};
use crate::stats::{Estimate, final_reward};
use crate::{Context, LabError, Result, bail};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    #[serde(default = "ten")]
    seeds: usize,
    #[serde(default = "one")]
    seed: u64,
    #[serde(default)]
    base: toml::Table,
    grid: toml::Table,
}

fn ten() -> usize {
    10
}

fn one() -> u64 {
    1
}

/// A parsed sweep: its points (each a label, the swept values and a configuration) and seeds.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The swept keys, in order.
    pub keys: Vec<String>,
    /// Per point, in grid order: the values of the swept keys (as TOML text)
    /// and the configuration. A point's folder is named by [`Sweep::label`].
    pub points: Vec<(Vec<String>, Config)>,
    pub seeds: usize,
    pub seed: u64,
}

/// The largest number of runs one sweep may ask for.
pub const MAX_RUNS: usize = glance_core::limits::MAX_RUNS;

impl Sweep {
    /// Parse a sweep file; `file` names it in every error.
    pub fn parse(file: &str, src: &str) -> Result<Sweep> {
        let parsed: SweepFile = toml::from_str(src).map_err(|e| {
            let (line, col) = glance_core::config::line_col(src, e.span().map_or(0, |s| s.start));
            LabError::Refused(format!(
                "{file}:{line}:{col}: {}; a sweep file has seeds, seed, [base] and [grid]",
                e.message().trim().replace("field", "key")
            ))
        })?;
        if parsed.seeds == 0 {
            bail!("{file}: seeds = 0: a sweep needs at least one seed");
        }
        glance_core::limits::count(
            &format!("{file}: seeds ="),
            parsed.seeds,
            glance_core::limits::MAX_SEEDS,
        )?;
        glance_core::limits::seed_range(&format!("{file}: seed ="), parsed.seed, parsed.seeds)?;
        let mut base = toml::Table::try_from(Config::default())
            .map_err(|e| LabError::Refused(format!("{file}: {e}")))?;
        base.extend(parsed.base);
        let keys: Vec<String> = parsed.grid.keys().cloned().collect();
        let mut values: Vec<Vec<toml::Value>> = Vec::new();
        for (key, v) in &parsed.grid {
            match v {
                toml::Value::Array(list) if !list.is_empty() => values.push(list.clone()),
                _ => bail!(
                    "{file}: [grid] {key} must be a non-empty list of values, like {key} = [0.1, 0.3]"
                ),
            }
        }
        let count = values
            .iter()
            .try_fold(1usize, |n, v| n.checked_mul(v.len()));
        if count
            .and_then(|c| c.checked_mul(parsed.seeds))
            .is_none_or(|n| n > MAX_RUNS)
        {
            bail!(
                "{file}: the sweep asks for more than {MAX_RUNS} runs; sweep fewer values or seeds"
            );
        }
        let mut points = Vec::new();
        let mut index = vec![0usize; values.len()];
        loop {
            let mut table = base.clone();
            let mut shown = Vec::new();
            for (k, key) in keys.iter().enumerate() {
                let v = values[k][index[k]].clone();
                shown.push(match &v {
                    toml::Value::String(s) => s.clone(),
                    other => other.to_string(),
                });
                table.insert(key.clone(), v);
            }
            let config: Config = table.try_into().map_err(|e: toml::de::Error| {
                LabError::Refused(format!(
                    "{file}: {} (at {})",
                    e.message().trim().replace("field", "key"),
                    describe(&keys, &shown)
                ))
            })?;
            config.validate().map_err(|e| {
                LabError::Refused(format!("{file}: {e} (at {})", describe(&keys, &shown)))
            })?;
            points.push((shown, config));
            // Next combination, the last key fastest.
            let mut k = values.len();
            loop {
                if k == 0 {
                    let sweep = Sweep {
                        keys,
                        points,
                        seeds: parsed.seeds,
                        seed: parsed.seed,
                    };
                    return Ok(sweep);
                }
                k -= 1;
                index[k] += 1;
                if index[k] < values[k].len() {
                    break;
                }
                index[k] = 0;
            }
        }
    }

    /// The folder name of point `index`: its position in the grid, zero-padded
    /// to at least three digits, then a readable slug of its values,
    /// `003-alpha=0.3_critic=rules`. The position alone makes names unique, so
    /// values that print the same (`alpha = [0.3, 0.3]`, the maps `m1/a.toml`
    /// and `m1_a.toml`) are two points with two folders; the slug keeps only
    /// characters safe on any file system and at most [`SLUG_CHARS`] of them.
    pub fn label(&self, index: usize) -> String {
        let width = self.points.len().saturating_sub(1).to_string().len().max(3);
        let shown = &self.points[index].0;
        let raw = self
            .keys
            .iter()
            .zip(shown)
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join("_");
        let slug: String = raw
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.=".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .take(SLUG_CHARS)
            .collect();
        format!("{index:0width$}-{slug}")
    }

    /// The folder name a point had before names began with the point's
    /// position (`alpha-0.1_critic-rules`): only to recognise, and refuse to
    /// resume, a folder an older glance wrote.
    fn old_label(&self, index: usize) -> String {
        let raw = self
            .keys
            .iter()
            .zip(&self.points[index].0)
            .map(|(k, v)| format!("{k}-{v}"))
            .collect::<Vec<_>>()
            .join("_");
        raw.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// Refuse to continue in `dir` a sweep whose run folders an older glance
    /// named (without the point's position): resuming would run every point
    /// again beside them.
    pub fn check_layout(&self, dir: &Path) -> Result<()> {
        for index in 0..self.points.len() {
            let old = dir.join(self.old_label(index));
            if old.is_dir() && !dir.join(self.label(index)).exists() {
                bail!(
                    "{}: a run folder named as glance named them before sweep folders began with the point's position; this glance would not find it. Rename it {} (and likewise the others), or run the sweep again into a new folder",
                    old.display(),
                    self.label(index)
                );
            }
        }
        Ok(())
    }
}

/// The longest readable part of a sweep run's folder name, in characters
/// (the name stays far below the 255 bytes file systems allow).
pub const SLUG_CHARS: usize = 100;

fn describe(keys: &[String], shown: &[String]) -> String {
    keys.iter()
        .zip(shown)
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A finished sweep: per point, its runs by seed.
#[derive(Clone, Debug)]
pub struct Swept {
    pub sweep: Sweep,
    pub runs: Vec<Vec<RunResult>>,
    /// The rules the greedy policies are compared with (those of the first point).
    pub rules: Vec<Rule>,
}

/// Run every (point, seed) in parallel in `out` (see [`run_arms`]).
pub fn run(
    sweep: Sweep,
    jobs: Option<usize>,
    out: &Path,
    resume: bool,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Swept>> {
    if resume {
        sweep.check_layout(out)?;
    }
    let arms = sweep.run_arms();
    let rules = match sweep.points.first() {
        Some((_, c)) => load_rules(&c.rules)?,
        None => Vec::new(),
    };
    Ok(
        run_arms(&arms, 1, jobs, out, resume, stop, progress)?.map(|runs| {
            let mut runs = runs.into_iter().flatten();
            let runs = (0..sweep.points.len())
                .map(|_| runs.by_ref().take(sweep.seeds).collect())
                .collect();
            Swept { sweep, runs, rules }
        }),
    )
}

/// One part of a sweep split `count` ways: the runs whose position in
/// point-then-seed order is `index − 1` modulo `count` (`index` from 1, as
/// job arrays number their tasks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// The file of a shard's folder that says which shard it holds.
pub const SHARD_FILE: &str = "shard.txt";

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Shard, String> {
        let bad =
            || format!("{text:?} is not a shard: write I/N, like 2/8 for the second of 8 shards");
        let (i, n) = text.trim().split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(format!(
                "shard {index}/{count}: I must be from 1 to N (and N at least 1)"
            ));
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Sweep {
    /// Every run as an arm of one seed, in point-then-seed order: its folder is
    /// the one [`run`] gives it.
    pub fn run_arms(&self) -> Vec<Arm> {
        self.points
            .iter()
            .enumerate()
            .flat_map(|(index, (_, config))| {
                (0..self.seeds).map(move |i| Arm {
                    label: self.label(index),
                    config: Config {
                        seed: self.seed.wrapping_add(i as u64),
                        ..config.clone()
                    },
                })
            })
            .collect()
    }

    /// The runs of `shard`, each as an arm of one seed.
    pub fn shard_arms(&self, shard: Shard) -> Vec<Arm> {
        self.run_arms()
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % shard.count == shard.index - 1)
            .map(|(_, arm)| arm)
            .collect()
    }
}

/// The folder of one run of a sweep in `out`.
fn run_dir(out: &Path, arm: &Arm) -> PathBuf {
    seed_dir(out, &arm.label, arm.config.seed)
}

/// Run the runs of `shard` in parallel in `out`; the number of runs when done.
pub fn run_shard(
    sweep: &Sweep,
    shard: Shard,
    jobs: Option<usize>,
    out: &Path,
    resume: bool,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<usize>> {
    if resume {
        sweep.check_layout(out)?;
    }
    let arms = sweep.shard_arms(shard);
    Ok(run_arms(&arms, 1, jobs, out, resume, stop, progress)?.map(|runs| runs.len()))
}

/// The shard a folder holds, if it holds one.
pub fn read_shard(dir: &Path) -> Result<Option<Shard>> {
    let path = dir.join(SHARD_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = glance_core::io::read_text(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    text.parse()
        .map(Some)
        .map_err(|e| LabError::Refused(format!("{}: {e}", path.display())))
}

/// Gather the folders of every finished shard of one sweep into `out`, which
/// then holds every run, as if the sweep had run there; returns the sweep
/// file's text and the sweep. Refused, before anything is written, when a
/// folder is not a shard, the shards are of different sweeps, a shard is
/// missing or given twice, or a run is unfinished. The shards' folders are
/// only read; `claim` claims `out` once they are checked (see
/// [`RunFolder::make`]), given the sweep file's text.
pub fn merge(
    shards: &[PathBuf],
    out: &Path,
    claim: impl FnOnce(&str) -> Result<RunFolder>,
) -> Result<(String, Sweep, RunFolder)> {
    let Some(first) = shards.first() else {
        bail!("--merge needs the folders of the shards");
    };
    let mut text: Option<String> = None;
    let mut found: Vec<Option<&PathBuf>> = Vec::new();
    for dir in shards {
        let sweep_file = dir.join("sweep.toml");
        let t = glance_core::io::read_text(&sweep_file).with_context(|| {
            format!(
                "{}: not a sweep folder (cannot read its sweep.toml)",
                dir.display()
            )
        })?;
        let shard = read_shard(dir)?.with_context(|| {
            format!(
                "{}: not a shard (no {SHARD_FILE}): it was not run with --shard",
                dir.display()
            )
        })?;
        match &text {
            None => {
                text = Some(t);
                found = vec![None; shard.count];
            }
            Some(t0) if *t0 != t => bail!(
                "{}: its sweep.toml differs from that of {}: the shards are of different sweeps",
                dir.display(),
                first.display()
            ),
            Some(_) if found.len() != shard.count => bail!(
                "{} holds shard {shard}, but {} is one of {} shards",
                dir.display(),
                first.display(),
                found.len()
            ),
            Some(_) => {}
        }
        if let Some(other) = found[shard.index - 1] {
            bail!(
                "shard {shard} is given twice: {} and {}",
                other.display(),
                dir.display()
            );
        }
        found[shard.index - 1] = Some(dir);
    }
    let count = found.len();
    if let Some(i) = found.iter().position(Option::is_none) {
        bail!(
            "shard {}/{count} is missing: give the folder of every one of the {count} shards",
            i + 1
        );
    }
    let text = text.unwrap_or_default();
    let sweep = Sweep::parse(&first.join("sweep.toml").display().to_string(), &text)?;
    let mut copies = Vec::new();
    for (i, dir) in found.iter().flatten().enumerate() {
        if dir.canonicalize().ok() == out.canonicalize().ok() {
            bail!(
                "--out {} is one of the shards' folders: merge into a new folder",
                out.display()
            );
        }
        sweep.check_layout(dir)?;
        for arm in sweep.shard_arms(Shard {
            index: i + 1,
            count,
        }) {
            let from = run_dir(dir, &arm);
            if !is_finished(&from, RunFiles::Table) {
                bail!(
                    "{}: this run of shard {}/{count} is not finished; finish the shard with glance sweep --resume {}",
                    from.display(),
                    i + 1,
                    dir.display()
                );
            }
            copies.push((from, run_dir(out, &arm)));
        }
    }
    let folder = claim(&text)?;
    for (from, to) in &copies {
        copy_dir(from, to)?;
    }
    write_file(out, "sweep.toml", text.as_bytes())?;
    Ok((text, sweep, folder))
}

/// Copy the files of folder `from` (one level: a run folder has no subfolders) into `to`.
fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)
        .with_context(|| format!("{}: cannot create the folder", to.display()))?;
    for entry in
        std::fs::read_dir(from).with_context(|| format!("{}: cannot read", from.display()))?
    {
        let entry = entry.with_context(|| format!("{}: cannot read", from.display()))?;
        let temp = glance_core::io::is_temp_name(&entry.file_name().to_string_lossy());
        if entry.file_type().is_ok_and(|t| t.is_file()) && !temp {
            copy_file(&entry.path(), &to.join(entry.file_name()))?;
        }
    }
    Ok(())
}

impl Swept {
    /// `sweep.csv`: one row per run and episode, every swept key a column.
    pub fn tidy_csv(&self) -> String {
        let mut out = String::new();
        for k in &self.sweep.keys {
            let _ = write!(out, "{k},");
        }
        let _ = writeln!(out, "seed,{EPISODE_COLUMNS}");
        for ((shown, _), runs) in self.sweep.points.iter().zip(&self.runs) {
            let prefix: String = shown.iter().map(|v| format!("{},", csv_field(v))).collect();
            for run in runs {
                for row in episode_rows(&run.episodes) {
                    let _ = writeln!(out, "{prefix}{},{row}", run.config.seed);
                }
            }
        }
        out
    }

    /// Per point, per rule: how many seeds' greedy policies match it fully.
    pub fn full_matches(&self) -> Vec<Vec<usize>> {
        self.runs
            .iter()
            .map(|runs| {
                let mut full = vec![0usize; self.rules.len()];
                for run in runs {
                    for (f, m) in full
                        .iter_mut()
                        .zip(check_rules(&self.rules, &run.q).unwrap_or_default())
                    {
                        *f += m.full() as usize;
                    }
                }
                full
            })
            .collect()
    }

    /// `summary.csv`: the rows with numbers in their own columns.
    pub fn summary_csv(&self) -> String {
        let mut out: String = self.sweep.keys.iter().map(|k| format!("{k},")).collect();
        out.push_str("seeds,final_reward_mean,final_reward_ci95,eval_reward_mean,eval_reward_ci95,eval_red_lights_mean");
        for r in &self.rules {
            let _ = write!(out, ",rule{}_matched", r.label);
        }
        out.push('\n');
        for (((shown, _), runs), full) in self
            .sweep
            .points
            .iter()
            .zip(&self.runs)
            .zip(self.full_matches())
        {
            let f = Estimate::of(&runs.iter().map(final_reward).collect::<Vec<_>>());
            let e = Estimate::of(&runs.iter().map(|r| r.eval.avg_reward).collect::<Vec<_>>());
            let red = Estimate::of(
                &runs
                    .iter()
                    .map(|r| r.eval.red_lights as f64)
                    .collect::<Vec<_>>(),
            );
            for v in shown {
                let _ = write!(out, "{},", csv_field(v));
            }
            let _ = write!(
                out,
                "{},{},{},{},{},{}",
                runs.len(),
                f.mean,
                f.ci95,
                e.mean,
                e.ci95,
                red.mean
            );
            for x in full {
                let _ = write!(out, ",{}", x as f64 / runs.len().max(1) as f64);
            }
            out.push('\n');
        }
        out
    }

    /// Write `sweep.csv` and `summary.csv`.
    pub fn write(&self, out: &Path) -> Result<()> {
        write_file(out, "sweep.csv", self.tidy_csv().as_bytes())?;
        write_file(out, "summary.csv", self.summary_csv().as_bytes())?;
        Ok(())
    }
}

/// Quote a CSV field when it needs it.
fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_the_cross_product_in_file_order() {
        let s = Sweep::parse(
            "s.toml",
            "seeds = 2\n[base]\nepisodes = 5\n[grid]\nalpha = [0.1, 0.5, 0.9]\ncritic = [\"rules\", \"traffic\"]\n",
        )
        .unwrap();
        assert_eq!(s.points.len(), 6);
        assert_eq!(
            s.points[1].0,
            vec!["0.1".to_string(), "traffic".to_string()]
        );
        assert_eq!(s.points[5].1.alpha, 0.9);
        assert_eq!(s.points[0].1.episodes, 5);
        assert_eq!(s.label(1), "001-alpha=0.1_critic=traffic");
        assert_eq!(s.run_arms()[3].label, "001-alpha=0.1_critic=traffic");
    }

    #[test]
    fn values_that_print_the_same_are_two_points_in_two_folders() {
        for (text, names) in [
            (
                "[grid]\nalpha = [0.3, 0.3]\n",
                ["000-alpha=0.3", "001-alpha=0.3"],
            ),
            (
                "[grid]\nmap = [\"m1/a.toml\", \"m1_a.toml\"]\n",
                ["000-map=m1_a.toml", "001-map=m1_a.toml"],
            ),
        ] {
            let s = Sweep::parse("s.toml", text).unwrap();
            assert_eq!(s.points.len(), 2, "{text:?}");
            assert_eq!([s.label(0), s.label(1)], names, "{text:?}");
        }
    }

    #[test]
    fn folder_names_are_short_safe_and_padded_to_the_grid() {
        let values: Vec<String> = (0..1001)
            .map(|i| format!("{}", 0.5 + i as f64 * 1e-4))
            .collect();
        let s = Sweep::parse(
            "s.toml",
            &format!("seeds = 1\n[grid]\nalpha = [{}]\n", values.join(", ")),
        )
        .unwrap();
        assert_eq!(s.label(0), "0000-alpha=0.5");
        assert_eq!(s.label(1000), "1000-alpha=0.6");
        let mut sweep = Sweep::parse("s.toml", "[grid]\nalpha = [0.1]\n").unwrap();
        sweep.points[0].0 = vec!["a b/c:d\u{e9}".repeat(50)];
        let name = sweep.label(0);
        assert_eq!(name.chars().count(), 4 + SLUG_CHARS, "{name}");
        assert!(name.starts_with("000-alpha=a_b_c_d_a_b"), "{name}");
        assert!(
            name.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.=".contains(c))
        );
    }

    #[test]
    fn bad_sweeps_name_the_key() {
        for (text, expected) in [
            ("[grid]\nalfa = [1]\n", "unknown key `alfa`"),
            (
                "[grid]\nalpha = 0.3\n",
                "[grid] alpha must be a non-empty list",
            ),
            (
                "[grid]\nalpha = [2.0]\n",
                "alpha = 2 is outside (0, 1] (at alpha = 2.0)",
            ),
            ("seeds = 0\n[grid]\nalpha = [0.1]\n", "seeds = 0"),
            ("[base]\nalpha = 0.2\n", "missing key `grid`"),
            (
                "seeds = 1000000\n[grid]\nalpha = [0.1]\n",
                "seeds = 1000000: more than the 10000",
            ),
            (
                "seed = 9223372036854775807\nseeds = 2\n[grid]\nalpha = [0.1]\n",
                "0 ≤ seed < 2^63",
            ),
        ] {
            let e = Sweep::parse("s.toml", text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text:?}: {e}");
        }
    }
}
