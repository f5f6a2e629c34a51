//! `glance experiment learners|transfer|bottleneck|road-users|emergence`: experiments beyond the paper.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Subcommand;
use glance_core::config::Config;
use glance_core::setup::load_map;
use glance_lab::pool::Ended;
use glance_lab::{bottleneck, emergence, learners, road_users, transfer};
use glance_report::experiments as report;

use super::reproduce::start_or_resume;
use crate::args::ExperimentArgs;
use crate::progress::{INTERRUPTED, STOP, bar};

#[derive(Subcommand)]
pub enum Which {
    /// Every learner (Q-learning, SARSA, Expected SARSA, Double Q, Q(λ)) on the map under both critics.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-experiments/learners]")),
        mut_arg("seeds", |a| a.help("Seeds per arm"))
    )]
    Learners {
        #[command(flatten)]
        args: ExperimentArgs,
        /// Add the visual arms: Q-learning from pixels with learned top-down attention and the bottom-up-only baseline, under both critics.
        #[arg(long, conflicts_with = "resume")]
        visual: bool,
        /// Seeds per visual arm [default: 5].
        #[arg(long, value_name = "N", requires = "visual")]
        visual_seeds: Option<usize>,
        /// Learning episodes per visual arm and seed [default: 1000].
        #[arg(long, value_name = "E", requires = "visual")]
        visual_episodes: Option<usize>,
    },
    /// Learn on a chain of maps carrying the Q-table, against the last map from scratch.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-experiments/transfer]")),
        mut_arg("seeds", |a| a.help("Seeds (one chain and one run from scratch per seed)"))
    )]
    Transfer {
        #[command(flatten)]
        args: ExperimentArgs,
        /// The chain of maps, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "a,b,c,d")]
        maps: Vec<String>,
    },
    /// The bottleneck as a variable: attend at most k locations a step (k = 0…6), the oracle, and a sweep of attention_reward.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-experiments/bottleneck]")),
        mut_arg("seeds", |a| a.help("Seeds per arm"))
    )]
    Bottleneck {
        #[command(flatten)]
        args: ExperimentArgs,
        /// The k of the main arms (at most k locations attended per step), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0,1,2,3,4,5,6",
            conflicts_with = "resume"
        )]
        ks: Vec<usize>,
        /// The k at which attention_reward is swept, comma-separated.
        #[arg(
            long = "sweep-k",
            value_delimiter = ',',
            default_value = "1,2",
            conflicts_with = "resume"
        )]
        sweep_ks: Vec<usize>,
        /// The swept values of attention_reward (per attended cell), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_negative_numbers = true,
            default_value = "0,-0.02,-0.05,-0.1,-0.2",
            conflicts_with = "resume"
        )]
        attention_rewards: Vec<f64>,
        /// Run the main arms and the oracle only, without the attention_reward sweep.
        #[arg(long, conflicts_with_all = ["sweep_ks", "attention_rewards", "resume"])]
        no_sweep: bool,
    },
    /// Cars and pedestrians compete with the light for the attended cell (map e): learned sets of k cells, always-N, random, fixed on the light, and the oracle.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-experiments/road-users]")),
        mut_arg("seeds", |a| a.help("Seeds per arm"))
    )]
    RoadUsers {
        #[command(flatten)]
        args: ExperimentArgs,
        /// The k of the learned arms (sets of at most k cells), comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "1,2,3",
            conflicts_with = "resume"
        )]
        ks: Vec<usize>,
    },
    /// When does Table 2's anticipatory attention emerge from consequences alone? Learner × step size × episodes (× stop_reward, light_flip_p, attention_reward) × seeds under the traffic critic, each greedy policy checked against Table 2 and the exact solver.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-experiments/emergence]")),
        mut_arg("seeds", |a| a.help("Seeds per cell of the grid")),
        mut_arg("episodes", |a| a.long("base-episodes").hide(true)),
        mut_arg("light_flip_p", |a| a.help("Probability that each light phase flips after each step (for every cell; --light-flip-ps sweeps it)"))
    )]
    Emergence {
        #[command(flatten)]
        args: ExperimentArgs,
        /// The learners, comma-separated (any of q-learning, sarsa, expected-sarsa, double-q, q-lambda, dyna-q, prioritized-sweeping, monte-carlo, asymmetric, asymmetric-looks).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "q-learning,double-q,q-lambda,dyna-q,prioritized-sweeping",
            conflicts_with = "resume"
        )]
        learners: Vec<String>,
        /// The step sizes, comma-separated: a number is a constant α, 1/n^W the per-pair schedule α = 1/n^ω with ω = W.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0.3,0.1,0.03,0.01",
            conflicts_with = "resume"
        )]
        alphas: Vec<String>,
        /// The learning budgets (episodes), comma-separated.
        #[arg(
            long = "episodes",
            value_name = "E",
            value_delimiter = ',',
            default_value = "2000,5000",
            conflicts_with = "resume"
        )]
        budgets: Vec<usize>,
        /// An extra axis: values of stop_reward, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "resume"
        )]
        stop_rewards: Vec<f64>,
        /// An extra axis: values of light_flip_p, comma-separated.
        #[arg(long, value_delimiter = ',', conflicts_with_all = ["resume", "light_flip_p"])]
        light_flip_ps: Vec<f64>,
        /// An extra axis: values of attention_reward, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "resume"
        )]
        attention_rewards: Vec<f64>,
    },
}

/// The default folder of experiment `name`.
fn folder(name: &str) -> PathBuf {
    PathBuf::from("glance-experiments").join(name)
}

/// What ending an experiment prints: the interrupted line, or the table and the files.
fn finish(
    name: &str,
    out: &std::path::Path,
    started: std::time::Instant,
    ended: Ended<String>,
    files: &str,
) -> Result<ExitCode> {
    match ended {
        Ended::Done(table) => {
            print!("{table}");
            println!(
                "\nwrote {} ({files}) in {:.1} s",
                out.display(),
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} runs finished, the others hold checkpoints; resume with: glance experiment {name} --resume {}",
                out.display()
            );
            Ok(ExitCode::from(INTERRUPTED))
        }
    }
}

pub fn run(which: Which) -> Result<ExitCode> {
    match which {
        Which::Learners {
            args,
            visual,
            visual_seeds,
            visual_episodes,
        } => run_learners(args, visual, visual_seeds, visual_episodes),
        Which::Transfer { args, maps } => run_transfer(args, maps),
        Which::Bottleneck {
            args,
            ks,
            sweep_ks,
            attention_rewards,
            no_sweep,
        } => {
            let settings = bottleneck::Settings {
                ks,
                sweep_ks: if no_sweep { vec![] } else { sweep_ks },
                attention_rewards: if no_sweep { vec![] } else { attention_rewards },
            };
            run_bottleneck(args, settings)
        }
        Which::RoadUsers { args, ks } => run_road_users(args, road_users::Settings { ks }),
        Which::Emergence {
            args,
            learners,
            alphas,
            budgets,
            stop_rewards,
            light_flip_ps,
            attention_rewards,
        } => run_emergence(
            args,
            emergence::Settings {
                learners,
                alphas,
                episodes: budgets,
                stop_rewards,
                light_flip_ps,
                attention_rewards,
            },
        ),
    }
}

fn run_emergence(args: ExperimentArgs, settings: emergence::Settings) -> Result<ExitCode> {
    if args.common.episodes.is_some() {
        bail!(
            "--base-episodes: the emergence grid sets the episodes of each cell; give them with --episodes E1,E2,…"
        );
    }
    let (options, settings, _folder) = start_or_resume(
        "experiment emergence",
        "emergence",
        &args,
        &emergence::defaults(),
        settings,
        |base, s| s.plan(base).map(|_| ()).map_err(Into::into),
        &[],
        folder("emergence"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let plan = settings.plan(&options.base)?;
    if !args.quiet {
        eprintln!(
            "emergence: solving {} setting{} exactly, then {} cells × {} seeds…",
            plan.extras.len(),
            if plan.extras.len() == 1 { "" } else { "s" },
            plan.cells().len(),
            options.seeds
        );
    }
    let pb = bar(plan.total_episodes(options.seeds), args.quiet, "emergence");
    let ended = emergence::emergence(options, plan, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let e = match ended? {
        Ended::Done(e) => e,
        Ended::Interrupted { finished, total } => {
            return finish(
                "emergence",
                &out,
                started,
                Ended::Interrupted { finished, total },
                "",
            );
        }
    };
    e.write()?;
    report::emergence::write(&e)?;
    glance_report::html::write(&out, e.first_run().as_deref())?;
    finish(
        "emergence",
        &out,
        started,
        Ended::Done(report::emergence::terminal(&e)),
        "report.md, report.html, emergence.csv, summary.csv, solver.csv, heatmap-rule1.png, heatmap-rule2.png, heatmap-value.png",
    )
}

fn run_road_users(args: ExperimentArgs, settings: road_users::Settings) -> Result<ExitCode> {
    let (options, settings, _folder) = start_or_resume(
        "experiment road-users",
        "road-users",
        &args,
        &road_users::defaults(),
        settings,
        |base, s| road_users::arms(base, s).map(|_| ()).map_err(Into::into),
        &[],
        folder("road-users"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let arms = road_users::arms(&options.base, &settings)?.len();
    let total = (options.base.episodes * options.seeds * arms) as u64;
    let pb = bar(total, args.quiet, "road users");
    let ended = road_users::road_users(options, &settings, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let r = match ended? {
        Ended::Done(r) => r,
        Ended::Interrupted { finished, total } => {
            return finish(
                "road-users",
                &out,
                started,
                Ended::Interrupted { finished, total },
                "",
            );
        }
    };
    r.write()?;
    report::road_users::write(&r)?;
    glance_report::html::write(&out, None)?;
    finish(
        "road-users",
        &out,
        started,
        Ended::Done(report::road_users::terminal(&r)),
        "report.md, report.html, road-users.csv, runs.csv, looks.csv, curves.csv, curves.png",
    )
}

fn run_learners(
    args: ExperimentArgs,
    visual: bool,
    seeds: Option<usize>,
    episodes: Option<usize>,
) -> Result<ExitCode> {
    let settings = if visual {
        let d = learners::VISUAL_BUDGET;
        let (seeds, episodes) = (seeds.unwrap_or(d.seeds), episodes.unwrap_or(d.episodes));
        if seeds == 0 {
            bail!("--visual-seeds 0: the visual arms need at least one seed");
        }
        if episodes == 0 {
            bail!("--visual-episodes 0: the visual arms need at least one episode");
        }
        use glance_core::limits;
        limits::count("--visual-seeds", seeds, limits::MAX_SEEDS)?;
        limits::count("--visual-episodes", episodes, limits::MAX_EPISODES)?;
        learners::Settings {
            visual_seeds: Some(seeds),
            visual_episodes: Some(episodes),
        }
    } else {
        learners::Settings::default()
    };
    let (options, settings, _folder) = start_or_resume(
        "experiment learners",
        "learners",
        &args,
        &Config::default(),
        settings,
        |_, _| Ok(()),
        &[],
        folder("learners"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let total = (options.base.episodes * options.seeds * learners::LEARNERS_ARMS) as u64;
    let pb = bar(total, args.quiet, "learners");
    let ended = learners::learners(options, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let mut l = match ended? {
        Ended::Done(l) => l,
        Ended::Interrupted { finished, total } => {
            return finish(
                "learners",
                &out,
                started,
                Ended::Interrupted { finished, total },
                "",
            );
        }
    };
    if let Some(budget) = settings.visual_budget() {
        if !args.quiet {
            eprintln!(
                "visual arms: training higher vision, then {} seeds × {} episodes per arm…",
                budget.seeds, budget.episodes
            );
        }
        let pb = bar(learners::visual_episodes(budget), args.quiet, "visual arms");
        let ended = learners::visual_arms(&l.options, budget, &STOP, &|n| pb.inc(n));
        pb.finish_and_clear();
        match ended? {
            Ended::Done(v) => l.visual = Some(v),
            Ended::Interrupted { finished, total } => {
                let symbolic = l.options.seeds * learners::LEARNERS_ARMS;
                return finish(
                    "learners",
                    &out,
                    started,
                    Ended::Interrupted {
                        finished: symbolic + finished,
                        total: symbolic + total,
                    },
                    "",
                );
            }
        }
    }
    l.write()?;
    glance_report::run::render_runs(&out)?;
    report::learners::write(&l)?;
    glance_report::html::write(&out, None)?;
    finish(
        "learners",
        &out,
        started,
        Ended::Done(report::learners::terminal(&l)),
        "report.md, report.html, curves.png",
    )
}

fn run_transfer(args: ExperimentArgs, maps: Vec<String>) -> Result<ExitCode> {
    let (options, settings, _folder) = start_or_resume(
        "experiment transfer",
        "transfer",
        &args,
        &transfer::defaults(),
        transfer::Settings { maps: maps.clone() },
        |_, s| {
            for m in &s.maps {
                load_map(m).map_err(|e| anyhow::anyhow!("--maps: {e}"))?;
            }
            Ok(())
        },
        &maps,
        folder("transfer"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let total = (options.base.episodes * options.seeds * (settings.maps.len() + 1)) as u64;
    let pb = bar(total, args.quiet, "transfer");
    let ended = transfer::transfer(options, settings.maps, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let t = match ended? {
        Ended::Done(t) => t,
        Ended::Interrupted { finished, total } => {
            return finish(
                "transfer",
                &out,
                started,
                Ended::Interrupted { finished, total },
                "",
            );
        }
    };
    t.write()?;
    glance_report::run::render_runs(&out)?;
    report::transfer::write(&t)?;
    glance_report::html::write(&out, None)?;
    finish(
        "transfer",
        &out,
        started,
        Ended::Done(report::transfer::terminal(&t)),
        "report.md, report.html, curves.png",
    )
}

fn run_bottleneck(args: ExperimentArgs, settings: bottleneck::Settings) -> Result<ExitCode> {
    let (options, settings, _folder) = start_or_resume(
        "experiment bottleneck",
        "bottleneck",
        &args,
        &bottleneck::defaults(),
        settings,
        |base, s| Ok(s.plan().check(base)?),
        &[],
        folder("bottleneck"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let plan = settings.plan();
    let arms = plan.arms(&options.base)?.len();
    let total = (options.base.episodes * options.seeds * arms) as u64;
    let pb = bar(total, args.quiet, "bottleneck");
    let ended = bottleneck::bottleneck(options, plan, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let b = match ended? {
        Ended::Done(b) => b,
        Ended::Interrupted { finished, total } => {
            return finish(
                "bottleneck",
                &out,
                started,
                Ended::Interrupted { finished, total },
                "",
            );
        }
    };
    b.write()?;
    report::bottleneck::write(&b)?;
    glance_report::html::write(&out, None)?;
    finish(
        "bottleneck",
        &out,
        started,
        Ended::Done(report::bottleneck::terminal(&b)),
        "report.md, report.html, bottleneck.csv, runs.csv, reward-vs-k.png, speed-vs-k.png, curves.png",
    )
}
