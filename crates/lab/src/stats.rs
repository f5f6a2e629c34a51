//! Statistics over seeds: bands, confidence intervals, the paper's curve
//! criterion (SPEC §7), how often a rule was recovered, and the measures of a
//! learning curve.

use glance_core::config::CriticKind;
use glance_core::critic::Rule;
use glance_core::readout::{check_rule, paper_shaped};
use glance_core::state;
use glance_core::trainer::RunResult;
use glance_world::Action;

pub use glance_core::metrics::{MA_WINDOW, moving_average};

/// Average reward per step of each episode of a run.
pub fn curve(run: &RunResult) -> Vec<f64> {
    run.episodes.iter().map(|m| m.avg_reward()).collect()
}

/// Mean and standard deviation over seeds, per episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
}

impl Band {
    /// The band of curves of equal length.
    pub fn of(curves: &[Vec<f64>]) -> Band {
        let n = curves.first().map_or(0, Vec::len);
        let k = curves.len().max(1) as f64;
        let mut mean = vec![0.0; n];
        let mut sd = vec![0.0; n];
        for i in 0..n {
            let m = curves.iter().map(|c| c[i]).sum::<f64>() / k;
            let var = curves.iter().map(|c| (c[i] - m) * (c[i] - m)).sum::<f64>() / k;
            mean[i] = m;
            sd[i] = libm::sqrt(var);
        }
        Band { mean, sd }
    }
}

/// SPEC §7's test that a learning curve rises and levels off.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveCheck {
    /// Mean over seeds and over the first tenth of the episodes.
    pub first_tenth: f64,
    /// Mean over seeds and over the last tenth.
    pub last_tenth: f64,
    /// The band over seeds: the larger standard deviation, over seeds, of the
    /// per-seed means of the first and of the last tenth.
    pub band: f64,
    /// |mean of the ninth tenth − mean of the tenth tenth|.
    pub last_two_gap: f64,
    /// Range (max − min) of the mean curve.
    pub range: f64,
}

impl CurveCheck {
    /// The last tenth is above the first by more than the band.
    pub fn rises(&self) -> bool {
        self.last_tenth - self.first_tenth > self.band
    }

    /// The last two tenths differ by less than 5% of the range.
    pub fn levels_off(&self) -> bool {
        self.last_two_gap < 0.05 * self.range
    }

    pub fn of(curves: &[Vec<f64>]) -> CurveCheck {
        let n = curves.first().map_or(0, Vec::len);
        let tenth = (n / 10).max(1);
        let part = |c: &[f64], from: usize, to: usize| {
            let to = to.min(c.len()).max(from + 1).min(c.len());
            let from = from.min(to.saturating_sub(1));
            c[from..to].iter().sum::<f64>() / (to - from).max(1) as f64
        };
        let sd = |xs: &[f64]| {
            let m = xs.iter().sum::<f64>() / xs.len().max(1) as f64;
            libm::sqrt(xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len().max(1) as f64)
        };
        let firsts: Vec<f64> = curves.iter().map(|c| part(c, 0, tenth)).collect();
        let lasts: Vec<f64> = curves.iter().map(|c| part(c, n - tenth, n)).collect();
        let ninths: Vec<f64> = curves
            .iter()
            .map(|c| part(c, n.saturating_sub(2 * tenth), n - tenth))
            .collect();
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        let band = Band::of(curves);
        let hi = band.mean.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lo = band.mean.iter().copied().fold(f64::INFINITY, f64::min);
        CurveCheck {
            first_tenth: mean(&firsts),
            last_tenth: mean(&lasts),
            band: sd(&firsts).max(sd(&lasts)),
            last_two_gap: (mean(&ninths) - mean(&lasts)).abs(),
            range: hi - lo,
        }
    }
}

/// Per Table 2 row: how many seeds' greedy policies match it, of how many.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowRecovery {
    pub motor: usize,
    pub attention: usize,
    pub both: usize,
    pub seeds: usize,
}

impl RowRecovery {
    /// `count` of `seeds` as a fraction.
    pub fn fraction(&self, count: usize) -> f64 {
        count as f64 / self.seeds.max(1) as f64
    }
}

/// At least 90% of `n` (in whole numbers, so that 9 of 10 counts).
pub fn at_least_90_percent(count: usize, n: usize) -> bool {
    count * 10 >= n * 9
}

/// One critic's part of the experiment.
#[derive(Clone, Debug)]
pub struct CriticSummary {
    pub critic: CriticKind,
    pub runs: Vec<RunResult>,
    /// Average reward per step, over seeds.
    pub curve: Band,
    /// Its 50-episode moving average, over seeds.
    pub curve_ma: Band,
    pub check: CurveCheck,
    /// Per rule of the run's rules file (Table 2 by default).
    pub recovery: Vec<RowRecovery>,
    /// Seeds whose greedy policy ran no red light in evaluation.
    pub no_red_seeds: usize,
    /// Mean over seeds of red lights and off-road moves in evaluation.
    pub mean_red_lights: f64,
    pub mean_off_road: f64,
    /// Mean over seeds of entries into signalised intersections in evaluation.
    pub mean_signal_entries: f64,
    /// Mean over seeds of the evaluation's average reward per step.
    pub mean_eval_reward: f64,
}

impl CriticSummary {
    /// Summarise the runs (one per seed) of one critic.
    pub fn of(critic: CriticKind, runs: Vec<RunResult>, rules: &[Rule]) -> CriticSummary {
        let avg: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| r.episodes.iter().map(|m| m.avg_reward()).collect())
            .collect();
        let ma: Vec<Vec<f64>> = avg.iter().map(|c| moving_average(c, MA_WINDOW)).collect();
        let k = runs.len().max(1) as f64;
        // Table 2 names the paper's states: only runs on them are compared.
        let paper: Vec<&RunResult> = runs.iter().filter(|r| paper_shaped(&r.q)).collect();
        let mut recovery = vec![
            RowRecovery {
                seeds: paper.len(),
                ..RowRecovery::default()
            };
            rules.len()
        ];
        for run in paper {
            for (rec, rule) in recovery.iter_mut().zip(rules) {
                // Paper-shaped tables were filtered above: the check cannot refuse them.
                if let Ok(m) = check_rule(rule, &run.q) {
                    rec.motor += m.motor as usize;
                    rec.attention += m.attention as usize;
                    rec.both += m.full() as usize;
                }
            }
        }
        CriticSummary {
            critic,
            curve: Band::of(&avg),
            curve_ma: Band::of(&ma),
            check: CurveCheck::of(&avg),
            recovery,
            no_red_seeds: runs.iter().filter(|r| r.eval.red_lights == 0).count(),
            mean_red_lights: runs.iter().map(|r| r.eval.red_lights as f64).sum::<f64>() / k,
            mean_off_road: runs.iter().map(|r| r.eval.off_road as f64).sum::<f64>() / k,
            mean_signal_entries: runs
                .iter()
                .map(|r| r.eval.signal_entries as f64)
                .sum::<f64>()
                / k,
            mean_eval_reward: runs.iter().map(|r| r.eval.avg_reward).sum::<f64>() / k,
            runs,
        }
    }

    /// The paper's success criterion for this critic (the "done when"):
    /// rules: every row matched in ≥ 90% of seeds; traffic: every row's motor
    /// action matched, and no red light run, each in ≥ 90% of seeds.
    pub fn reproduced(&self) -> bool {
        let n = self.runs.len();
        match self.critic {
            CriticKind::Rules => self.recovery.iter().all(|r| at_least_90_percent(r.both, n)),
            CriticKind::Traffic => {
                self.recovery
                    .iter()
                    .all(|r| at_least_90_percent(r.motor, n))
                    && at_least_90_percent(self.no_red_seeds, n)
            }
        }
    }

    /// The most common greedy action of every state visited by any seed, with
    /// the fraction of seeds that agree: (state, action, agreement, seeds visiting).
    pub fn consensus_rules(&self) -> Vec<(usize, Action, f64, usize)> {
        let mut out = Vec::new();
        for s in 0..state::N_STATES {
            let mut counts = [0usize; Action::COUNT];
            let mut visiting = 0;
            for run in self.runs.iter().filter(|r| paper_shaped(&r.q)) {
                if run.q.state_visits(s) > 0 {
                    visiting += 1;
                    counts[run.q.greedy(s)] += 1;
                }
            }
            if visiting == 0 {
                continue;
            }
            let (best, n) = counts
                .iter()
                .enumerate()
                .fold((0, 0), |acc, (a, &n)| if n > acc.1 { (a, n) } else { acc });
            if let Some(action) = Action::from_index(best) {
                out.push((s, action, n as f64 / visiting as f64, visiting));
            }
        }
        out.sort_by_key(|(s, ..)| state::format(*s));
        out
    }
}

/// Mean and the half-width of a 95% confidence interval (Student's t) over seeds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    pub mean: f64,
    pub ci95: f64,
    pub n: usize,
}

impl Estimate {
    /// The estimate of a sample.
    pub fn of(xs: &[f64]) -> Estimate {
        let n = xs.len();
        if n == 0 {
            return Estimate::default();
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        if n < 2 {
            return Estimate {
                mean,
                ci95: f64::NAN,
                n,
            };
        }
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        Estimate {
            mean,
            ci95: t975(n - 1) * libm::sqrt(var / n as f64),
            n,
        }
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.ci95.is_finite() {
            write!(f, "{:.3} ± {:.3}", self.mean, self.ci95)
        } else {
            write!(f, "{:.3}", self.mean)
        }
    }
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    T.get(df.wrapping_sub(1)).copied().unwrap_or(1.96)
}

/// Mean average reward per step over the last tenth of a run's episodes.
pub fn final_reward(run: &RunResult) -> f64 {
    let avg: Vec<f64> = run.episodes.iter().map(|m| m.avg_reward()).collect();
    let tenth = (avg.len() / 10).max(1);
    avg[avg.len().saturating_sub(tenth)..].iter().sum::<f64>() / tenth.min(avg.len()).max(1) as f64
}

/// What transfer measures on one learning curve (average reward per step per episode).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CurveStats {
    /// Mean over the first 50 episodes (or the first tenth when shorter).
    pub jump_start: f64,
    /// First episode (1-based) whose 50-episode average closes 95% of the way
    /// from the curve's start to its final reward.
    pub to_95: f64,
    /// Mean over every episode (the area under the curve, per episode).
    pub auc: f64,
    /// Mean over the last tenth.
    pub final_reward: f64,
}

impl CurveStats {
    /// Measure one curve.
    pub fn of(avg: &[f64]) -> CurveStats {
        let n = avg.len().max(1);
        let first = MA_WINDOW.min((n / 10).max(1)).min(avg.len()).max(1);
        let tenth = (n / 10).max(1).min(avg.len()).max(1);
        let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        let jump_start = mean(&avg[..first.min(avg.len())]);
        let final_reward = mean(&avg[avg.len() - tenth.min(avg.len())..]);
        let ma = moving_average(avg, MA_WINDOW);
        let goal = jump_start + 0.95 * (final_reward - jump_start);
        let rising = final_reward >= jump_start;
        let to_95 = ma
            .iter()
            .position(|&v| if rising { v >= goal } else { v <= goal })
            .map_or(n as f64, |i| (i + 1) as f64);
        CurveStats {
            jump_start,
            to_95,
            auc: mean(avg),
            final_reward,
        }
    }
}
