//! `glance reproduce`: the paper's experiment (map `c`, α = 0.3, γ = 0.9,
//! ε-greedy) under both critics and many seeds, summarised as SPEC §7 asks.

use std::sync::atomic::AtomicBool;

use glance_core::config::{Config, CriticKind};
use glance_core::critic::Rule;
use glance_core::readout::check_rules;
use glance_core::setup::load_rules;

use crate::Result;
use crate::experiment::Options;
use crate::folder::write_file;
use crate::pool::{Arm, Ended, run_arms};
use crate::stats::{CriticSummary, MA_WINDOW, moving_average};

/// The settings `reproduce` records beyond the common ones (none: the paper fixes them).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {}

/// The whole experiment.
#[derive(Clone, Debug)]
pub struct Reproduction {
    pub options: Options,
    pub critics: Vec<CriticSummary>,
    /// The map's own name and description (from its file).
    pub map_name: String,
    pub map_description: String,
    /// The rules the greedy policies are compared with (Table 2 unless `rules` says otherwise).
    pub rules: Vec<Rule>,
}

/// The map's own name and description, for reports.
pub fn map_text(config: &Config) -> (String, String) {
    glance_core::setup::load_map(&config.map)
        .map(|m| (m.name, m.description))
        .unwrap_or_default()
}

/// Run the paper's experiment: both critics × `options.seeds` seeds (see [`run_arms`]).
pub fn run(
    options: Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<Box<Reproduction>>> {
    let arms: Vec<Arm> = [CriticKind::Rules, CriticKind::Traffic]
        .into_iter()
        .map(|critic| Arm {
            label: critic.name().to_string(),
            config: Config {
                critic,
                ..options.base.clone()
            },
        })
        .collect();
    let ended = run_arms(
        &arms,
        options.seeds,
        options.jobs,
        &options.out,
        options.resume,
        stop,
        progress,
    )?;
    let (map_name, map_description) = map_text(&options.base);
    let rules = load_rules(&options.base.rules)?;
    Ok(ended.map(|runs| {
        let critics = arms
            .iter()
            .zip(runs)
            .map(|(arm, runs)| CriticSummary::of(arm.config.critic, runs, &rules))
            .collect();
        Box::new(Reproduction {
            options,
            critics,
            map_name,
            map_description,
            rules,
        })
    }))
}

impl Reproduction {
    /// Write the CSV summaries (the run folders are written as each run finishes).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        write_file(out, "table2.csv", self.table2_csv().as_bytes())?;
        write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        write_file(out, "curves.csv", self.curves_csv().as_bytes())?;
        Ok(())
    }

    /// `table2.csv`: per critic and row, the fractions of seeds matching.
    pub fn table2_csv(&self) -> String {
        let mut out = String::from(
            "critic,rule,state,action,attention,motor_matched,attention_matched,both_matched\n",
        );
        for c in &self.critics {
            for (row, rec) in self.rules.iter().zip(&c.recovery) {
                out.push_str(&format!(
                    "{},{},{},{},{},{},{},{}\n",
                    c.critic.name(),
                    row.label,
                    glance_core::state::format(row.state),
                    row.action.motor,
                    row.action.attention,
                    rec.fraction(rec.motor),
                    rec.fraction(rec.attention),
                    rec.fraction(rec.both)
                ));
            }
        }
        out
    }

    /// `runs.csv`: one row per run with its evaluation and Table 2 matches.
    pub fn runs_csv(&self) -> String {
        let mut out = String::from(
            "critic,seed,final_ma50,eval_avg_reward,eval_red_lights,eval_signal_entries,eval_off_road",
        );
        for row in &self.rules {
            out.push_str(&format!(",rule{r}_motor,rule{r}_attention", r = row.label));
        }
        out.push('\n');
        for c in &self.critics {
            for run in &c.runs {
                let avg: Vec<f64> = run.episodes.iter().map(|m| m.avg_reward()).collect();
                let ma = moving_average(&avg, MA_WINDOW);
                out.push_str(&format!(
                    "{},{},{},{},{},{},{}",
                    c.critic.name(),
                    run.config.seed,
                    ma.last().copied().unwrap_or(0.0),
                    run.eval.avg_reward,
                    run.eval.red_lights,
                    run.eval.signal_entries,
                    run.eval.off_road
                ));
                for m in check_rules(&self.rules, &run.q).unwrap_or_default() {
                    out.push_str(&format!(",{},{}", m.motor as u8, m.attention as u8));
                }
                out.push('\n');
            }
        }
        out
    }

    /// `curves.csv`: per critic and episode, the mean and s.d. over seeds.
    pub fn curves_csv(&self) -> String {
        let mut out =
            String::from("critic,episode,avg_reward_mean,avg_reward_sd,ma50_mean,ma50_sd\n");
        for c in &self.critics {
            for i in 0..c.curve.mean.len() {
                out.push_str(&format!(
                    "{},{},{},{},{},{}\n",
                    c.critic.name(),
                    i + 1,
                    c.curve.mean[i],
                    c.curve.sd[i],
                    c.curve_ma.mean[i],
                    c.curve_ma.sd[i]
                ));
            }
        }
        out
    }
}
