//! `glance sweep FILE.toml`: the cross product of any configuration keys ×
//! seeds, every run in its own folder, one tidy CSV of every episode of every
//! run, and a summary per point. A sweep stopped and started again skips the
//! runs already finished.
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
use std::path::Path;
use std::sync::atomic::AtomicBool;

use anyhow::{Result, bail};
use serde::Deserialize;

use crate::config::Config;
use crate::experiment::{Ended, Estimate, final_reward};
use crate::output;
use crate::readout::{TABLE2, check_table2};
use crate::reproduce::{Arm, run_arms};
use crate::run::RunResult;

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
    /// Per point: the values of the swept keys (as TOML text) and the configuration.
    pub points: Vec<(Vec<String>, Config)>,
    pub seeds: usize,
    pub seed: u64,
}

/// The largest number of runs one sweep may ask for.
pub const MAX_RUNS: usize = 100_000;

impl Sweep {
    /// Parse a sweep file; `file` names it in every error.
    pub fn parse(file: &str, src: &str) -> Result<Sweep> {
        let parsed: SweepFile = toml::from_str(src).map_err(|e| {
            let (line, col) = crate::config::line_col(src, e.span().map_or(0, |s| s.start));
            anyhow::anyhow!(
                "{file}:{line}:{col}: {}; a sweep file has seeds, seed, [base] and [grid]",
                e.message().trim().replace("field", "key")
            )
        })?;
        if parsed.seeds == 0 {
            bail!("{file}: seeds = 0: a sweep needs at least one seed");
        }
        let mut base = toml::Table::try_from(Config::default())?;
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
                anyhow::anyhow!(
                    "{file}: {} (at {})",
                    e.message().trim().replace("field", "key"),
                    describe(&keys, &shown)
                )
            })?;
            config
                .validate()
                .map_err(|e| anyhow::anyhow!("{file}: {e} (at {})", describe(&keys, &shown)))?;
            points.push((shown, config));
            // Next combination, the last key fastest.
            let mut k = values.len();
            loop {
                if k == 0 {
                    return Ok(Sweep {
                        keys,
                        points,
                        seeds: parsed.seeds,
                        seed: parsed.seed,
                    });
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

    /// The folder name of a point: `key-value_key-value`, safe on any file system.
    pub fn label(&self, shown: &[String]) -> String {
        let raw = self
            .keys
            .iter()
            .zip(shown)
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
}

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
    let arms: Vec<Arm> = sweep
        .points
        .iter()
        .map(|(shown, config)| Arm {
            label: sweep.label(shown),
            config: Config {
                seed: sweep.seed,
                ..config.clone()
            },
        })
        .collect();
    Ok(
        run_arms(&arms, sweep.seeds, jobs, out, resume, stop, progress)?
            .map(|runs| Swept { sweep, runs }),
    )
}

impl Swept {
    /// `sweep.csv`: one row per run and episode, every swept key a column.
    pub fn tidy_csv(&self) -> String {
        let mut out = String::new();
        for k in &self.sweep.keys {
            let _ = write!(out, "{k},");
        }
        let _ = writeln!(out, "seed,{}", output::EPISODE_COLUMNS);
        for ((shown, _), runs) in self.sweep.points.iter().zip(&self.runs) {
            let prefix: String = shown.iter().map(|v| format!("{},", csv_field(v))).collect();
            for run in runs {
                for row in output::episode_rows(run) {
                    let _ = writeln!(out, "{prefix}{},{row}", run.config.seed);
                }
            }
        }
        out
    }

    fn head(&self) -> Vec<String> {
        let mut h = self.sweep.keys.clone();
        h.extend(["seeds", "final reward", "eval reward", "eval red lights"].map(String::from));
        h.extend(TABLE2.iter().map(|r| format!("rule {}", r.rule)));
        h
    }

    /// Per point: swept values, rewards with 95% intervals, red lights, Table 2 rows fully matched.
    pub fn rows(&self) -> Vec<Vec<String>> {
        self.sweep
            .points
            .iter()
            .zip(&self.runs)
            .map(|((shown, _), runs)| {
                let mut row = shown.clone();
                row.push(runs.len().to_string());
                row.push(
                    Estimate::of(&runs.iter().map(final_reward).collect::<Vec<_>>()).to_string(),
                );
                row.push(
                    Estimate::of(&runs.iter().map(|r| r.eval.avg_reward).collect::<Vec<_>>())
                        .to_string(),
                );
                row.push(
                    Estimate::of(
                        &runs
                            .iter()
                            .map(|r| r.eval.red_lights as f64)
                            .collect::<Vec<_>>(),
                    )
                    .to_string(),
                );
                let mut full = [0usize; 4];
                for run in runs {
                    for (f, m) in full.iter_mut().zip(check_table2(&run.q)) {
                        *f += m.full() as usize;
                    }
                }
                row.extend(full.iter().map(|f| format!("{f}/{}", runs.len())));
                row
            })
            .collect()
    }

    /// `summary.csv`: the rows with numbers in their own columns.
    pub fn summary_csv(&self) -> String {
        let mut out: String = self.sweep.keys.iter().map(|k| format!("{k},")).collect();
        out.push_str("seeds,final_reward_mean,final_reward_ci95,eval_reward_mean,eval_reward_ci95,eval_red_lights_mean");
        for r in TABLE2 {
            let _ = write!(out, ",rule{}_matched", r.rule);
        }
        out.push('\n');
        for ((shown, _), runs) in self.sweep.points.iter().zip(&self.runs) {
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
            let mut full = [0usize; 4];
            for run in runs {
                for (x, m) in full.iter_mut().zip(check_table2(&run.q)) {
                    *x += m.full() as usize;
                }
            }
            for x in full {
                let _ = write!(out, ",{}", x as f64 / runs.len().max(1) as f64);
            }
            out.push('\n');
        }
        out
    }

    /// The summary for the terminal.
    pub fn terminal(&self) -> String {
        crate::experiment::text_table(&self.head(), &self.rows())
    }

    /// Write `sweep.csv`, `summary.csv` and `report.html`.
    pub fn write(&self, out: &Path) -> Result<()> {
        output::write_file(out, "sweep.csv", self.tidy_csv().as_bytes())?;
        output::write_file(out, "summary.csv", self.summary_csv().as_bytes())?;
        crate::html::write(out, None)?;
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
            "seeds = 2\n[base]\nepisodes = 5\n[grid]\nalpha = [0.1, 0.5]\ncritic = [\"rules\", \"traffic\", \"rules\"]\n",
        )
        .unwrap();
        assert_eq!(s.points.len(), 6);
        assert_eq!(
            s.points[1].0,
            vec!["0.1".to_string(), "traffic".to_string()]
        );
        assert_eq!(s.points[5].1.alpha, 0.5);
        assert_eq!(s.points[0].1.episodes, 5);
        assert_eq!(s.label(&s.points[1].0), "alpha-0.1_critic-traffic");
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
        ] {
            let e = Sweep::parse("s.toml", text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text:?}: {e}");
        }
    }
}
