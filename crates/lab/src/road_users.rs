//! `glance experiment road-users` (issue #15): on a map with cars and
//! pedestrians (map `e` by default), under the traffic critic, does one
//! attended cell force a trade-off between the light and the traffic, what
//! does the agent learn to look at, and how much is a second (third) slot worth?
//!
//! Arms, each over the seeds: learned attention with sets of at most k cells
//! (k = 1, 2, 3 by default), and the baselines always-N (never looks),
//! random attention, attention fixed on the light's location, and the oracle
//! (every cell's content, at no cost). For each: greedy evaluation reward,
//! collisions and red lights per 100 evaluation episodes with 95% intervals
//! over seeds, where the greedy policy looked in each situation, and the
//! learning curves.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use glance_core::action::Sight;
use glance_core::config::{AttentionChoice, Config, CriticKind};
use glance_core::metrics::{Looks, SITUATIONS};
use glance_core::setup::Setup;
use glance_world::{Attention, Heading, Location, World};

use crate::experiment::Options;
use crate::files::SightRun;
use crate::folder::write_file;
use crate::learners::run_sight_jobs;
use crate::pool::{Ended, Job};
use crate::stats::{CurveStats, Estimate, MA_WINDOW, moving_average};
use crate::{Result, bail};

/// The settings `road-users` records: the k of the learned arms.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The k of the learned arms (sets of at most k attended cells).
    pub ks: Vec<usize>,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings { ks: vec![1, 2, 3] }
    }
}

/// Learning episodes per run at the defaults: measured so that the whole
/// experiment (7 arms × 10 seeds) stays within 5 minutes on 2 shared cores
/// with the release binary (docs/road-users.md).
pub const DEFAULT_EPISODES: usize = 20000;

/// The experiment's defaults, under any configuration file and flags: map
/// `e`, the traffic critic, [`DEFAULT_EPISODES`].
pub fn defaults() -> Config {
    Config {
        map: "e".into(),
        critic: CriticKind::Traffic,
        episodes: DEFAULT_EPISODES,
        ..Config::default()
    }
}

/// Who chooses the attention in one arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Agent {
    /// The agent learns sets of at most k cells (k = 1: the paper's attention).
    Learned(usize),
    /// Never attends anything.
    AlwaysN,
    /// One location drawn uniformly each step (or nothing).
    Random,
    /// Always the location where a light facing the agent is most often in view.
    FixedLight(Location),
    /// Every cell's content, every step, at no cost.
    Oracle,
}

impl Agent {
    /// The arm's name in tables and its folder.
    pub fn name(self) -> String {
        match self {
            Agent::Learned(k) => format!("learned-k{k}"),
            Agent::AlwaysN => "always-N".into(),
            Agent::Random => "random".into(),
            Agent::FixedLight(loc) => format!("fixed-{}", loc.name()),
            Agent::Oracle => "oracle".into(),
        }
    }

    /// The configuration of one run of this arm.
    pub fn config(self, base: &Config) -> Config {
        let mut c = base.clone();
        match self {
            Agent::Learned(k) => c.attention_cells = k,
            Agent::AlwaysN => c.attention = AttentionChoice::Fixed(Attention::NULL),
            Agent::Random => c.attention = AttentionChoice::Random,
            Agent::FixedLight(loc) => c.attention = AttentionChoice::Fixed(Attention(Some(loc))),
            Agent::Oracle => c.attention = AttentionChoice::Oracle,
        }
        c
    }

    /// The sight of its runs.
    pub fn sight(self) -> Sight {
        match self {
            Agent::Learned(k) => Sight::Cells(k),
            Agent::Oracle => Sight::Oracle,
            _ => Sight::Cells(1),
        }
    }
}

/// The location where a light facing the agent is in view from the most poses
/// of `world` (the first in field-of-view order on ties; `FR` when no light).
pub fn light_location(world: &World) -> Location {
    let state = world.initial_state();
    let mut counts = [0u64; 6];
    let map = world.map();
    for r in 0..map.height() as i32 {
        for c in 0..map.width() as i32 {
            for hd in Heading::ALL {
                let Some(pose) = world.pose_id((r, c), hd) else {
                    continue;
                };
                let ws = glance_world::WorldState {
                    pose,
                    ..state.clone()
                };
                for loc in Location::ALL {
                    if world.sign(&ws, loc).is_some() {
                        counts[loc as usize] += 1;
                    }
                }
            }
        }
    }
    let best = counts.iter().copied().max().unwrap_or(0);
    if best == 0 {
        return Location::FR;
    }
    Location::ALL[counts.iter().position(|&n| n == best).unwrap_or(2)]
}

/// The arms of the experiment on `base`'s map: the learned k of `settings`,
/// then always-N, random, fixed on the light's location, and the oracle.
pub fn arms(base: &Config, settings: &Settings) -> Result<Vec<Agent>> {
    if settings.ks.is_empty() {
        bail!("--ks: give at least one k (1 to 6)");
    }
    let map = glance_core::setup::map_of(base)?;
    let world = World::new(map, 0.1);
    if !world.has_road_users() {
        bail!(
            "map {}: has no road users (cars, or crossings with pedestrian_p > 0); the road-users experiment needs a map such as e",
            base.map
        );
    }
    if base.critic != CriticKind::Traffic || base.attention != AttentionChoice::Learned {
        bail!(
            "critic = \"{}\", attention = \"{}\": the road-users arms are judged by the traffic critic and set their own attention; set critic = \"traffic\" and attention = \"learned\"",
            base.critic.name(),
            base.attention
        );
    }
    let mut out: Vec<Agent> = Vec::new();
    for &k in &settings.ks {
        if k == 0 || k > glance_core::action::MAX_K {
            bail!("--ks: k = {k}; give k from 1 to 6 (always-N is the k = 0 arm)");
        }
        if !out.contains(&Agent::Learned(k)) {
            out.push(Agent::Learned(k));
        }
    }
    out.extend([
        Agent::AlwaysN,
        Agent::Random,
        Agent::FixedLight(light_location(&world)),
        Agent::Oracle,
    ]);
    for a in &out {
        a.config(base).validate()?;
    }
    Ok(out)
}

/// One arm's runs and what they measure, with 95% intervals over seeds.
#[derive(Clone, Debug)]
pub struct ArmSummary {
    pub agent: Agent,
    pub runs: Vec<SightRun>,
    /// Average reward per step of the greedy policy in evaluation.
    pub eval_reward: Estimate,
    /// Collisions per 100 evaluation episodes.
    pub collisions: Estimate,
    /// Red lights run per 100 evaluation episodes.
    pub red_lights: Estimate,
    /// Entries into signalised crosses per 100 evaluation episodes (how much it drives through them).
    pub entries: Estimate,
    /// Average reward per step over the last tenth of learning.
    pub final_reward: Estimate,
    /// Where the greedy policies looked, summed over seeds.
    pub looks: Looks,
}

/// The whole experiment.
#[derive(Clone, Debug)]
pub struct RoadUsers {
    pub options: Options,
    pub arms: Vec<ArmSummary>,
}

/// Per 100 episodes.
fn per100(count: u64, episodes: usize) -> f64 {
    100.0 * count as f64 / episodes.max(1) as f64
}

/// Run `glance experiment road-users`: every arm × seeds, in parallel, resumable.
pub fn road_users(
    options: Options,
    settings: &Settings,
    stop: &AtomicBool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Ended<RoadUsers>> {
    let agents = arms(&options.base, settings)?;
    let mut todo = Vec::new();
    for agent in &agents {
        for i in 0..options.seeds as u64 {
            let seed = options.base.seed.wrapping_add(i);
            let config = agent.config(&Config {
                seed,
                ..options.base.clone()
            });
            todo.push(Job {
                setup: Setup::new(config)?,
                dir: dir_of(&options, *agent, seed),
            });
        }
    }
    let runs = match run_sight_jobs(&todo, &options, stop, progress)? {
        Ended::Done(runs) => runs,
        Ended::Interrupted { finished, total } => {
            return Ok(Ended::Interrupted { finished, total });
        }
    };
    Ok(Ended::Done(RoadUsers::of(options, agents, runs)))
}

fn dir_of(options: &Options, agent: Agent, seed: u64) -> PathBuf {
    options
        .out
        .join(agent.name())
        .join(format!("seed-{seed:03}"))
}

/// Average reward per step of each episode.
pub fn curve(run: &SightRun) -> Vec<f64> {
    run.episodes.iter().map(|m| m.avg_reward()).collect()
}

/// Collisions of each episode.
pub fn collision_curve(run: &SightRun) -> Vec<f64> {
    run.episodes.iter().map(|m| m.collisions as f64).collect()
}

impl RoadUsers {
    fn of(options: Options, agents: Vec<Agent>, runs: Vec<SightRun>) -> RoadUsers {
        let mut it = runs.into_iter();
        let arms = agents
            .into_iter()
            .map(|agent| {
                let runs: Vec<SightRun> = it.by_ref().take(options.seeds).collect();
                let est = |f: &dyn Fn(&SightRun) -> f64| {
                    Estimate::of(&runs.iter().map(f).collect::<Vec<_>>())
                };
                let mut looks = Looks::default();
                for r in &runs {
                    if let Some(l) = &r.looks {
                        looks.add(l);
                    }
                }
                ArmSummary {
                    agent,
                    eval_reward: est(&|r| r.eval.avg_reward),
                    collisions: est(&|r| per100(r.eval.collisions, r.eval.episodes)),
                    red_lights: est(&|r| per100(r.eval.red_lights, r.eval.episodes)),
                    entries: est(&|r| per100(r.eval.signal_entries, r.eval.episodes)),
                    final_reward: est(&|r| CurveStats::of(&curve(r)).final_reward),
                    looks,
                    runs,
                }
            })
            .collect();
        RoadUsers { options, arms }
    }

    /// The arm of `agent`, if the experiment has it.
    pub fn arm(&self, agent: Agent) -> Option<&ArmSummary> {
        self.arms.iter().find(|a| a.agent == agent)
    }

    /// The arm of a kind (any fixed-light location).
    pub fn fixed_light(&self) -> Option<&ArmSummary> {
        self.arms
            .iter()
            .find(|a| matches!(a.agent, Agent::FixedLight(_)))
    }

    /// `road-users.csv`: one row per arm, every measure's mean and 95% half-width.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "arm,sight,seeds,eval_reward_mean,eval_reward_ci95,collisions_per100_mean,collisions_per100_ci95,red_lights_per100_mean,red_lights_per100_ci95,final_reward_mean,final_reward_ci95,signal_entries_per100_mean,signal_entries_per100_ci95\n",
        );
        for a in &self.arms {
            let _ = write!(
                out,
                "{},{},{}",
                a.agent.name(),
                a.agent.sight().name(),
                a.runs.len()
            );
            for e in [
                a.eval_reward,
                a.collisions,
                a.red_lights,
                a.final_reward,
                a.entries,
            ] {
                let _ = write!(out, ",{},{}", e.mean, e.ci95);
            }
            out.push('\n');
        }
        out
    }

    /// `runs.csv`: one row per run.
    pub fn runs_csv(&self) -> String {
        let mut out = String::from(
            "arm,seed,eval_episodes,eval_reward,eval_collisions,eval_red_lights,eval_signal_entries,eval_off_road,final_reward,states_visited,eval_states\n",
        );
        for a in &self.arms {
            for r in &a.runs {
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{},{},{}",
                    a.agent.name(),
                    r.config.seed,
                    r.eval.episodes,
                    r.eval.avg_reward,
                    r.eval.collisions,
                    r.eval.red_lights,
                    r.eval.signal_entries,
                    r.eval.off_road,
                    CurveStats::of(&curve(r)).final_reward,
                    r.states_visited,
                    r.eval_states
                );
            }
        }
        out
    }

    /// `looks.csv`: per arm and situation, the share of steps attending each
    /// location (`N`: nothing), and the shares of attended cells that held the
    /// light or a road user, over every seed's greedy evaluation.
    pub fn looks_csv(&self) -> String {
        let mut out = String::from(
            "arm,situation,steps,share_FL,share_FF,share_FR,share_L,share_F,share_R,share_N,looks_on_light,looks_on_traffic\n",
        );
        for a in &self.arms {
            for (s, name) in SITUATIONS.iter().enumerate() {
                let steps = a.looks.steps[s];
                let _ = write!(out, "{},{name},{steps}", a.agent.name());
                for c in a.looks.at[s] {
                    let _ = write!(out, ",{}", share(c, steps));
                }
                let looks: u64 = a.looks.at[s][..6].iter().sum();
                let _ = writeln!(
                    out,
                    ",{},{}",
                    share(a.looks.on_light[s], looks),
                    share(a.looks.on_traffic[s], looks)
                );
            }
        }
        out
    }

    /// `curves.csv`: per episode and arm, the mean over seeds of the
    /// 50-episode averages of the reward per step and of the collisions.
    pub fn curves_csv(&self) -> String {
        let mut out = String::from("episode");
        for a in &self.arms {
            let n = a.agent.name();
            let _ = write!(
                out,
                ",{n}_reward_ma{MA_WINDOW},{n}_collisions_ma{MA_WINDOW}"
            );
        }
        out.push('\n');
        let mean_ma = |runs: &[SightRun], f: fn(&SightRun) -> Vec<f64>| -> Vec<f64> {
            let curves: Vec<Vec<f64>> = runs
                .iter()
                .map(|r| moving_average(&f(r), MA_WINDOW))
                .collect();
            let len = curves.iter().map(Vec::len).min().unwrap_or(0);
            (0..len)
                .map(|i| curves.iter().map(|c| c[i]).sum::<f64>() / curves.len() as f64)
                .collect()
        };
        let columns: Vec<(Vec<f64>, Vec<f64>)> = self
            .arms
            .iter()
            .map(|a| (mean_ma(&a.runs, curve), mean_ma(&a.runs, collision_curve)))
            .collect();
        let len = columns
            .iter()
            .map(|(r, c)| r.len().min(c.len()))
            .min()
            .unwrap_or(0);
        for i in 0..len {
            let _ = write!(out, "{}", i + 1);
            for (r, c) in &columns {
                let _ = write!(out, ",{},{}", r[i], c[i]);
            }
            out.push('\n');
        }
        out
    }

    /// Write the CSV files (the run folders are already written).
    pub fn write(&self) -> Result<()> {
        let out = &self.options.out;
        write_file(out, "road-users.csv", self.csv().as_bytes())?;
        write_file(out, "runs.csv", self.runs_csv().as_bytes())?;
        write_file(out, "looks.csv", self.looks_csv().as_bytes())?;
        write_file(out, "curves.csv", self.curves_csv().as_bytes())?;
        Ok(())
    }
}

/// `count / of`, 0 when `of` is 0.
pub fn share(count: u64, of: u64) -> f64 {
    if of == 0 {
        0.0
    } else {
        count as f64 / of as f64
    }
}
