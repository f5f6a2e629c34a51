//! The `glance` command line: a table of contents of what the tool does.

#![deny(clippy::unwrap_used, clippy::expect_used)]

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use glance::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use glance::config::{Config, CriticKind};
use glance::experiment::{self, Settings};
use glance::run::{Setup, load_map};
use glance::session::{self, Outcome, SessionOptions};
use glance::{mapview, output, readout, report, reproduce};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "glance",
    version,
    about = "Learn where to look and what to do: the paper's attention-and-action agent in a driving grid world."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's experiment (map c, both critics, many seeds) and write its report.
    Reproduce(ReproduceArgs),
    /// Train one agent and write its run folder.
    Train(TrainArgs),
    /// Run the cross product of configuration values × seeds from a sweep file.
    Sweep(SweepArgs),
    /// Experiments beyond the paper: every learner, knowledge transfer, the bottleneck.
    #[command(subcommand)]
    Experiment(ExperimentCommand),
    /// Print the greedy rule table of a trained run, Table 2 rows marked.
    Rules {
        /// A run folder (holding qtable.json).
        dir: PathBuf,
    },
    /// Perceptual aliasing of a trained run: states that stand for several world situations.
    Aliasing {
        /// A run folder (holding config.toml and qtable.json).
        dir: PathBuf,
        /// Greedy episodes to observe.
        #[arg(long, default_value_t = 100)]
        episodes: usize,
    },
    /// Write DIR/report.html: one self-contained page for a run, experiment or sweep folder.
    Report {
        /// A folder written by glance train, reproduce, experiment or sweep.
        dir: PathBuf,
        /// The run (a sub-folder of DIR) whose replay, attention map, rules and aliasing the page shows.
        #[arg(long, value_name = "SUBFOLDER")]
        run: Option<PathBuf>,
    },
    /// Write a greedy episode of a trained run as an animated GIF (the report's replay).
    Replay {
        /// A run folder, or an experiment or sweep folder (its featured run, or --run).
        dir: PathBuf,
        /// The GIF to write.
        #[arg(long, value_name = "FILE.gif")]
        out: PathBuf,
        /// The run (a sub-folder of DIR) to replay.
        #[arg(long, value_name = "SUBFOLDER")]
        run: Option<PathBuf>,
        /// Milliseconds each frame shows.
        #[arg(long, default_value_t = 250, value_name = "MS")]
        delay: u16,
    },
    /// Show or check a map.
    #[command(subcommand)]
    Map(MapCommand),
    /// List the built-in maps.
    Maps,
    /// Print the default configuration: every key with its default value.
    Config,
    /// Itti–Koch–Niebur saliency of any PNG or JPEG: map, overlay, fixations.
    Saliency(SaliencyArgs),
    /// The 544-number GIST vector of any PNG or JPEG.
    Gist(GistArgs),
    /// Pop-out and conjunction search: fixations to the target against the number of distractors.
    SearchArray(SearchArgs),
}

#[derive(Args)]
struct SaliencyArgs {
    /// A PNG or JPEG image.
    image: PathBuf,
    /// Write the saliency map (image size, grey) here.
    #[arg(long, value_name = "MAP.png")]
    out: Option<PathBuf>,
    /// Write the map over the image with the numbered fixation path here.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Fixations of the winner-take-all with inhibition of return.
    #[arg(long, default_value_t = 5, value_name = "K")]
    fixations: usize,
    /// The normalisation operator N(·).
    #[arg(long, default_value = "max-local", value_parser = ["max-local", "iterative"])]
    normalization: String,
    /// Print fixations and per-channel contributions as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct GistArgs {
    /// A PNG or JPEG image.
    image: PathBuf,
    /// Print as JSON (map names and values).
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print as CSV: map, row, col, value.
    #[arg(long)]
    csv: bool,
}

#[derive(Args)]
struct SearchArgs {
    /// Displays per (target kind, set size): 6 set sizes, so 240 per kind by default.
    #[arg(long, default_value_t = 40)]
    trials: usize,
    /// Seed of the display layouts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write search.csv, search.md and the plot search-slopes.png/.svg into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct SweepArgs {
    /// The sweep file (TOML: seeds, seed, [base] keys, [grid] lists of values).
    #[arg(required_unless_present_any = ["resume", "merge"])]
    file: Option<PathBuf>,
    /// Run only shard I of N (I from 1): every N-th run, for one task of a job
    /// array [default --out: glance-sweeps/FILE-STEM-shard-I-of-N]. Merge the
    /// finished shards with --merge.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<glance::sweep::Shard>,
    /// Merge the folders of every finished shard of one sweep into --out, and
    /// write sweep.csv and summary.csv there as the unsharded sweep would.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["file", "resume", "shard"], requires = "out")]
    merge: Vec<PathBuf>,
    /// Output folder [default: glance-sweeps/FILE-STEM].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// Continue the sweep in DIR: finished runs are kept, interrupted ones continue.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "out", "force"])]
    resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// Every learner (Q-learning, SARSA, Expected SARSA, Double Q, Q(λ)) on the map under both critics.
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
    Transfer {
        #[command(flatten)]
        args: ExperimentArgs,
        /// The chain of maps, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "a,b,c,d")]
        maps: Vec<String>,
    },
    /// The bottleneck as a variable: attend at most k locations a step (k = 0…6), the oracle, and a sweep of attention_reward.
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
}

#[derive(Args)]
struct ExperimentArgs {
    #[command(flatten)]
    common: ConfigArgs,
    /// Output folder [default: glance-reproduce, or glance-experiments/NAME].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seeds per arm (per critic for reproduce).
    #[arg(long, default_value_t = 10)]
    seeds: usize,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// Continue the experiment in DIR: finished runs are kept, interrupted ones continue (bottleneck: start again; learners --visual: the visual arms run again).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "episodes", "steps", "light_flip_p", "seeds", "seed", "out", "force"])]
    resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Subcommand)]
enum MapCommand {
    /// Draw a map in the terminal (and as a PNG with --png).
    Show {
        /// A built-in map name (a–d) or a map file.
        map: String,
        /// Also write the map as a PNG image here.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
    },
    /// Check a map file and report every problem with its line and column.
    Check {
        /// A map file (or a built-in name).
        file: String,
    },
}

/// Flags shared by the commands that build a configuration.
#[derive(Args, Clone)]
struct ConfigArgs {
    /// A configuration file (TOML; any subset of the keys of `glance config`).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Override one configuration key, e.g. --set alpha=0.5 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Learning episodes.
    #[arg(long)]
    episodes: Option<usize>,
    /// Steps per episode.
    #[arg(long)]
    steps: Option<usize>,
    /// Probability that each light phase flips after each step.
    #[arg(long, value_name = "P")]
    light_flip_p: Option<f64>,
}

#[derive(Args)]
struct TrainArgs {
    #[command(flatten)]
    common: ConfigArgs,
    /// A built-in map name (a–d) or a map file.
    #[arg(long)]
    map: Option<String>,
    /// The critic.
    #[arg(long, value_parser = ["rules", "traffic"])]
    critic: Option<String>,
    /// The seed of every random stream.
    #[arg(long)]
    seed: Option<u64>,
    /// The world the agent perceives: the paper's symbols, or rendered pixels
    /// through saliency and recognition (top-down, or bottom-up-only attention).
    #[arg(long, default_value = "symbolic", value_parser = ["symbolic", "visual", "visual-bottom-up"])]
    world: String,
    /// Output folder [default: glance-runs/MAP-CRITIC-seedSEED].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// Write a checkpoint every N episodes (Ctrl-C always writes one).
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<usize>,
    /// Continue the run in DIR from its checkpoint, with the configuration it was started with.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "episodes", "steps", "light_flip_p", "map", "critic", "seed", "out", "force", "world"])]
    resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct ReproduceArgs {
    #[command(flatten)]
    exp: ExperimentArgs,
    /// Add the visual section: symbolic vs visual top-down vs bottom-up-only on the map, and search arrays.
    #[arg(long)]
    visual: bool,
    /// Seeds per agent in the visual section.
    #[arg(long, default_value_t = glance::visual_report::Budget::default().seeds, requires = "visual")]
    visual_seeds: usize,
    /// Learning episodes per agent and seed in the visual section.
    #[arg(long, default_value_t = glance::visual_report::Budget::default().episodes, requires = "visual")]
    visual_episodes: usize,
}

/// Set by Ctrl-C or SIGTERM: runs stop at the end of their current episode.
static STOP: AtomicBool = AtomicBool::new(false);

/// The exit code of a run stopped by a signal (128 + SIGINT).
const INTERRUPTED: u8 = 130;

fn install_interrupt_handler() {
    let result = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\nstopping now, without a checkpoint");
            std::process::exit(INTERRUPTED as i32);
        }
        eprintln!(
            "\nstopping at the end of the current episode (press Ctrl-C again to stop at once)"
        );
    });
    if let Err(e) = result {
        eprintln!("warning: Ctrl-C will stop at once, without a checkpoint: {e}");
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    install_interrupt_handler();
    let result = match cli.command {
        Command::Reproduce(args) => cmd_reproduce(args),
        Command::Train(args) => cmd_train(args),
        Command::Sweep(args) => cmd_sweep(args),
        Command::Experiment(ExperimentCommand::Learners {
            args,
            visual,
            visual_seeds,
            visual_episodes,
        }) => visual_settings(visual, visual_seeds, visual_episodes)
            .and_then(|settings| cmd_experiment("learners", args, settings)),
        Command::Experiment(ExperimentCommand::Transfer { args, maps }) => cmd_experiment(
            "transfer",
            args,
            Settings {
                maps,
                ..Settings::default()
            },
        ),
        Command::Experiment(ExperimentCommand::Bottleneck {
            args,
            ks,
            sweep_ks,
            attention_rewards,
            no_sweep,
        }) => cmd_experiment(
            "bottleneck",
            args,
            Settings {
                ks,
                sweep_ks: if no_sweep { vec![] } else { sweep_ks },
                attention_rewards: if no_sweep { vec![] } else { attention_rewards },
                ..Settings::default()
            },
        ),
        Command::Rules { dir } => cmd_rules(&dir).map(|()| ExitCode::SUCCESS),
        Command::Aliasing { dir, episodes } => {
            cmd_aliasing(&dir, episodes).map(|()| ExitCode::SUCCESS)
        }
        Command::Report { dir, run } => {
            cmd_report(&dir, run.as_deref()).map(|()| ExitCode::SUCCESS)
        }
        Command::Replay {
            dir,
            out,
            run,
            delay,
        } => cmd_replay(&dir, &out, run.as_deref(), delay).map(|()| ExitCode::SUCCESS),
        Command::Map(MapCommand::Show { map, png }) => {
            cmd_map_show(&map, png.as_deref()).map(|()| ExitCode::SUCCESS)
        }
        Command::Map(MapCommand::Check { file }) => {
            cmd_map_check(&file).map(|()| ExitCode::SUCCESS)
        }
        Command::Maps => cmd_maps().map(|()| ExitCode::SUCCESS),
        Command::Config => {
            print!("{}", Config::default().to_toml());
            Ok(ExitCode::SUCCESS)
        }
        Command::Saliency(args) => cmd_saliency(args).map(|()| ExitCode::SUCCESS),
        Command::Gist(args) => cmd_gist(args).map(|()| ExitCode::SUCCESS),
        Command::SearchArray(args) => cmd_search(args).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Defaults < configuration file < flags.
fn build_config(args: &ConfigArgs, extra: &[(&str, Option<String>)]) -> Result<Config> {
    build_config_over(&Config::default(), args, extra)
}

/// `defaults` < configuration file < flags.
fn build_config_over(
    defaults: &Config,
    args: &ConfigArgs,
    extra: &[(&str, Option<String>)],
) -> Result<Config> {
    let mut config = match &args.config {
        Some(path) => Config::from_file_over(path, defaults)?,
        None => defaults.clone(),
    };
    let mut sets: Vec<String> = Vec::new();
    if let Some(n) = args.episodes {
        sets.push(format!("episodes={n}"));
    }
    if let Some(n) = args.steps {
        sets.push(format!("episode_steps={n}"));
    }
    if let Some(p) = args.light_flip_p {
        sets.push(format!("light_flip_p={p:?}"));
    }
    for (key, value) in extra {
        if let Some(v) = value {
            sets.push(format!("{key}={}", toml::Value::String(v.clone())));
        }
    }
    for s in sets.iter().chain(&args.set) {
        config.set(s)?;
    }
    config.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(config)
}

fn progress_bar(total: u64, quiet: bool, what: &str) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} episodes ({eta} left)")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    pb.set_style(style);
    pb.set_message(what.to_string());
    pb
}

/// The folder a run's files go to, when `--out` is not given.
fn default_run_dir(cfg: &Config) -> PathBuf {
    let map = Path::new(&cfg.map)
        .file_stem()
        .map_or(cfg.map.clone(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("glance-runs").join(format!("{map}-{}-seed{}", cfg.critic.name(), cfg.seed))
}

fn cmd_train(args: TrainArgs) -> Result<ExitCode> {
    let (config, out, resume) = match &args.resume {
        Some(dir) => {
            let config = match Checkpoint::read(dir)? {
                Some(ckpt) => ckpt.config,
                None if session::is_finished(dir) => {
                    bail!(
                        "{}: the run there is finished; there is nothing to resume",
                        dir.display()
                    )
                }
                None => bail!(
                    "{}: no {CHECKPOINT_FILE} to resume from; start a run with `glance train --out {}`",
                    dir.display(),
                    dir.display()
                ),
            };
            (config, dir.clone(), true)
        }
        None => {
            let critic = args.critic.clone();
            let mut config = build_config(
                &args.common,
                &[("map", args.map.clone()), ("critic", critic)],
            )?;
            if let Some(seed) = args.seed {
                config.seed = seed;
            }
            let out = args.out.clone().unwrap_or_else(|| default_run_dir(&config));
            (config, out, false)
        }
    };
    if args.checkpoint_every == Some(0) {
        bail!("--checkpoint-every 0: give a number of episodes, at least 1");
    }
    if args.world != "symbolic" && args.checkpoint_every.is_some() {
        bail!(
            "--checkpoint-every works with --world symbolic only: the visual world keeps no checkpoints yet"
        );
    }
    // Everything is checked before the folder is touched.
    let setup = Setup::new(config)?;
    if !resume {
        output::prepare_dir(
            &out,
            args.force,
            &["config.toml", "metrics.csv", CHECKPOINT_FILE],
        )?;
    }
    let cfg = &setup.config;
    let pb = progress_bar(cfg.episodes as u64, args.quiet, "training");
    let outcome = if args.world == "symbolic" {
        let options = SessionOptions {
            checkpoint_every: args.checkpoint_every,
            resume,
        };
        session::run_in_dir(&setup, &out, options, &STOP, &|n| pb.inc(n))
    } else {
        // The visual world keeps no checkpoints: it is trained and written in one go.
        visual_train(&setup, &args.world, &out, args.quiet, &pb).and_then(|run| {
            output::write_run(&out, &run)?;
            Ok(Outcome::Finished(Box::new(run)))
        })
    };
    pb.finish_and_clear();
    let result = match outcome? {
        Outcome::Finished(run) => run,
        Outcome::Interrupted { done, of } => {
            eprintln!(
                "interrupted after episode {done} of {of}; the checkpoint is in {}; resume with: glance train --resume {}",
                out.join(CHECKPOINT_FILE).display(),
                out.display()
            );
            return Ok(ExitCode::from(INTERRUPTED));
        }
    };
    if !args.quiet {
        let matches = readout::check_table2(&result.q);
        let avg: Vec<f64> = result.episodes.iter().map(|m| m.avg_reward()).collect();
        println!(
            "map {}, {} critic, seed {}: {} episodes; final 50-episode average reward {:.3}",
            cfg.map,
            cfg.critic.name(),
            cfg.seed,
            cfg.episodes,
            glance::plot::moving_average(&avg, output::MA_WINDOW)
                .last()
                .copied()
                .unwrap_or(0.0)
        );
        println!(
            "Table 2 rows matched: {} of 4 (motor {}, attention {}); evaluation: {} red lights in {} entries into signalised intersections, {} off-road moves, in {} episodes",
            matches.iter().filter(|m| m.full()).count(),
            matches.iter().filter(|m| m.motor).count(),
            matches.iter().filter(|m| m.attention).count(),
            result.eval.red_lights,
            result.eval.signal_entries,
            result.eval.off_road,
            result.eval.episodes
        );
        println!("wrote {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Start an experiment (`reproduce`, `learners`, `transfer`, `bottleneck`) in
/// a new folder, recording its settings there (`wanted`, with the seeds of
/// `args`), or read them back with `--resume DIR`.
fn start_or_resume(
    name: &str,
    args: &ExperimentArgs,
    wanted: Settings,
    default_out: PathBuf,
) -> Result<(experiment::Options, Settings)> {
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    if let Some(dir) = &args.resume {
        let base = Config::from_file(&dir.join("config.toml"))?;
        let path = dir.join("experiment.toml");
        let text = glance::io::read_text(&path).with_context(|| {
            format!(
                "{}: cannot read; is {} an experiment folder?",
                path.display(),
                dir.display()
            )
        })?;
        let settings: Settings = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message()))?;
        if settings.experiment != name {
            bail!(
                "{}: holds a `{}` experiment, not `{name}`",
                dir.display(),
                settings.experiment
            );
        }
        return Ok((options(base, &settings, args, dir.clone()), settings));
    }
    if args.seeds == 0 {
        bail!("--seeds 0: the experiment needs at least one seed");
    }
    let mut base = build_config_over(&experiment::defaults(name), &args.common, &[])?;
    base.seed = args.seed;
    Setup::new(base.clone())?;
    for m in &wanted.maps {
        load_map(m).with_context(|| "--maps")?;
    }
    if name == "bottleneck" {
        wanted.plan().check(&base)?;
    }
    let out = args.out.clone().unwrap_or(default_out);
    output::prepare_dir(&out, args.force, &["experiment.toml", "report.md"])?;
    let settings = Settings {
        experiment: name.to_string(),
        seeds: args.seeds,
        seed: args.seed,
        ..wanted
    };
    output::write_file(&out, "config.toml", base.to_toml().as_bytes())?;
    output::write_file(
        &out,
        "experiment.toml",
        toml::to_string(&settings).unwrap_or_default().as_bytes(),
    )?;
    Ok((options(base, &settings, args, out), settings))
}

/// What an experiment runs with: the base configuration at the settings' first
/// seed, the seeds, the workers and the folder.
fn options(
    base: Config,
    settings: &Settings,
    args: &ExperimentArgs,
    out: PathBuf,
) -> experiment::Options {
    experiment::Options {
        base: Config {
            seed: settings.seed,
            ..base
        },
        seeds: settings.seeds,
        jobs: args.jobs,
        out,
        resume: args.resume.is_some(),
    }
}

fn cmd_reproduce(reproduce_args: ReproduceArgs) -> Result<ExitCode> {
    let args = &reproduce_args.exp;
    let budget = glance::visual_report::Budget {
        seeds: reproduce_args.visual_seeds,
        episodes: reproduce_args.visual_episodes,
    };
    if reproduce_args.visual && budget.seeds == 0 {
        bail!("--visual-seeds 0: the visual section needs at least one seed");
    }
    if reproduce_args.visual && budget.episodes == 0 {
        bail!("--visual-episodes 0: the visual agents need at least one episode");
    }
    let (options, settings) = start_or_resume(
        "reproduce",
        args,
        Settings::default(),
        PathBuf::from("glance-reproduce"),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let total = (options.base.episodes * settings.seeds * 2) as u64;
    let pb = progress_bar(total, args.quiet, "reproducing");
    let ended = reproduce::run(options, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    let repro = match ended? {
        reproduce::Ended::Done(r) => r,
        reproduce::Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} runs finished, the others hold checkpoints; resume with: glance reproduce --resume {}",
                out.display()
            );
            return Ok(ExitCode::from(INTERRUPTED));
        }
    };
    repro.write()?;
    print!("{}", report::terminal(&repro));
    if reproduce_args.visual {
        let pb = progress_bar(budget.total_episodes(), args.quiet, "visual section");
        let v = glance::visual_report::run(&repro.options, budget, args.quiet, &|| pb.inc(1));
        pb.finish_and_clear();
        let v = v?;
        v.write(&out)?;
        // The page again, now with the visual section's files.
        glance::html::write(&out, None)?;
        print!("{}", v.terminal());
    }
    println!(
        "\nwrote {} (report.md, report.html, curves.png) in {:.1} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// The learners experiment's settings for `--visual [--visual-seeds N] [--visual-episodes E]`,
/// checked before anything is written.
fn visual_settings(
    visual: bool,
    seeds: Option<usize>,
    episodes: Option<usize>,
) -> Result<Settings> {
    if !visual {
        return Ok(Settings::default());
    }
    let default = glance::experiment::VISUAL_BUDGET;
    let (seeds, episodes) = (
        seeds.unwrap_or(default.seeds),
        episodes.unwrap_or(default.episodes),
    );
    if seeds == 0 {
        bail!("--visual-seeds 0: the visual arms need at least one seed");
    }
    if episodes == 0 {
        bail!("--visual-episodes 0: the visual arms need at least one episode");
    }
    Ok(Settings {
        visual_seeds: Some(seeds),
        visual_episodes: Some(episodes),
        ..Settings::default()
    })
}

fn cmd_experiment(name: &str, args: ExperimentArgs, wanted: Settings) -> Result<ExitCode> {
    use glance::experiment::Ended;
    let (options, settings) = start_or_resume(
        name,
        &args,
        wanted,
        PathBuf::from("glance-experiments").join(name),
    )?;
    let out = options.out.clone();
    let started = std::time::Instant::now();
    let runs_per_seed = match name {
        "learners" => experiment::LEARNERS_ARMS,
        "bottleneck" => settings.plan().arms(&options.base)?.len(),
        _ => settings.maps.len() + 1,
    };
    let total = (options.base.episodes * settings.seeds * runs_per_seed) as u64;
    let pb = progress_bar(total, args.quiet, name);
    // Each experiment writes its files and hands back its table for the terminal.
    let ended = match name {
        "learners" => match experiment::learners(options, &STOP, &|n| pb.inc(n))? {
            Ended::Done(r) => {
                pb.finish_and_clear();
                learners_visual(r, settings.visual_budget(), args.quiet)?
                    .map(|r| r.write().map(|()| r.terminal()))
            }
            Ended::Interrupted { finished, total } => Ended::Interrupted { finished, total },
        },
        "bottleneck" => {
            glance::bottleneck::bottleneck(options, settings.plan(), &STOP, &|n| pb.inc(n))?
                .map(|r| r.write().map(|()| r.terminal()))
        }
        _ => experiment::transfer(options, settings.maps.clone(), &STOP, &|n| pb.inc(n))?
            .map(|r| r.write().map(|()| r.terminal())),
    };
    pb.finish_and_clear();
    let (unfinished, files) = if name == "bottleneck" {
        (
            "the others start again",
            "report.md, report.html, bottleneck.csv, runs.csv, reward-vs-k.png, speed-vs-k.png, curves.png",
        )
    } else if settings.visual_budget().is_some() {
        (
            "the others hold checkpoints (the visual arms keep none: a resume runs them again)",
            "report.md, report.html, curves.png",
        )
    } else {
        (
            "the others hold checkpoints",
            "report.md, report.html, curves.png",
        )
    };
    let table = match ended {
        Ended::Done(table) => table?,
        Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} finished, {unfinished}; resume with: glance experiment {name} --resume {}",
                out.display()
            );
            return Ok(ExitCode::from(INTERRUPTED));
        }
    };
    print!("{table}");
    println!(
        "\nwrote {} ({files}) in {:.1} s",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// The learners experiment's visual arms, when it has them (`--visual`), run
/// after the symbolic ones with their own progress bar. They keep no run
/// folders: a resumed experiment computes them again.
fn learners_visual(
    mut learners: glance::experiment::Learners,
    budget: Option<glance::visual_report::Budget>,
    quiet: bool,
) -> Result<glance::experiment::Ended<glance::experiment::Learners>> {
    use glance::experiment::Ended;
    let Some(budget) = budget else {
        return Ok(Ended::Done(learners));
    };
    if !quiet {
        eprintln!(
            "visual arms: training higher vision, then {} seeds × {} episodes per arm…",
            budget.seeds, budget.episodes
        );
    }
    let pb = progress_bar(experiment::visual_episodes(budget), quiet, "visual arms");
    let ended = experiment::visual_arms(
        &learners.options,
        budget,
        glance::visual::VisualParams::default(),
        &STOP,
        &|| pb.inc(1),
    );
    pb.finish_and_clear();
    Ok(match ended? {
        Ended::Done(v) => {
            learners.visual = Some(v);
            Ended::Done(learners)
        }
        // The symbolic runs are all finished; none of the visual ones is kept.
        Ended::Interrupted { total, .. } => Ended::Interrupted {
            finished: learners.options.seeds * experiment::LEARNERS_ARMS,
            total: learners.options.seeds * experiment::LEARNERS_ARMS + total,
        },
    })
}

fn parse_shard(text: &str) -> Result<glance::sweep::Shard, String> {
    text.parse()
}

fn cmd_sweep(args: SweepArgs) -> Result<ExitCode> {
    use glance::sweep::{self, Sweep};
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    let mut shard = args.shard;
    let (plan, out) = if let (false, Some(out)) = (args.merge.is_empty(), &args.out) {
        let (_, plan) = sweep::merge(&args.merge, out, args.force)?;
        (plan, out.clone())
    } else {
        let (path, out) = match (&args.resume, &args.file) {
            (Some(dir), _) => {
                shard = sweep::read_shard(dir)?;
                (dir.join("sweep.toml"), dir.clone())
            }
            (None, Some(file)) => {
                let stem = file
                    .file_stem()
                    .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
                let stem = match shard {
                    Some(s) => format!("{stem}-shard-{}-of-{}", s.index, s.count),
                    None => stem,
                };
                (
                    file.clone(),
                    args.out
                        .clone()
                        .unwrap_or_else(|| PathBuf::from("glance-sweeps").join(stem)),
                )
            }
            (None, None) => bail!("give a sweep file, --resume DIR, or --merge DIR… --out DIR"),
        };
        let text = glance::io::read_text(&path)
            .with_context(|| format!("{}: cannot read the sweep file", path.display()))?;
        let plan = Sweep::parse(&path.display().to_string(), &text)?;
        if args.resume.is_none() {
            output::prepare_dir(&out, args.force, &["sweep.toml", "summary.csv"])?;
            output::write_file(&out, "sweep.toml", text.as_bytes())?;
            if let Some(s) = shard {
                output::write_file(&out, sweep::SHARD_FILE, format!("{s}\n").as_bytes())?;
            }
        }
        (plan, out)
    };
    // Merged shards are read back, as a resumed sweep's finished runs are.
    let resume = args.resume.is_some() || !args.merge.is_empty();
    let episodes = |arms: &[glance::reproduce::Arm]| -> u64 {
        arms.iter().map(|a| a.config.episodes as u64).sum()
    };
    if let Some(s) = shard {
        let pb = progress_bar(episodes(&plan.shard_arms(s)), args.quiet, "sweeping");
        let ended = sweep::run_shard(&plan, s, args.jobs, &out, resume, &STOP, &|n| pb.inc(n));
        pb.finish_and_clear();
        return match ended? {
            glance::experiment::Ended::Done(runs) => {
                println!(
                    "shard {s}: {runs} runs finished in {}; when every shard is done, merge them: glance sweep --merge SHARD-FOLDER… --out DIR",
                    out.display()
                );
                Ok(ExitCode::SUCCESS)
            }
            glance::experiment::Ended::Interrupted { finished, total } => {
                eprintln!(
                    "interrupted: {finished} of {total} runs of shard {s} finished, the others hold checkpoints; resume with: glance sweep --resume {}",
                    out.display()
                );
                Ok(ExitCode::from(INTERRUPTED))
            }
        };
    }
    let total = episodes(&plan.shard_arms(sweep::Shard { index: 1, count: 1 }));
    let pb = progress_bar(total, args.quiet, "sweeping");
    let ended = sweep::run(plan, args.jobs, &out, resume, &STOP, &|n| pb.inc(n));
    pb.finish_and_clear();
    match ended? {
        glance::experiment::Ended::Done(swept) => {
            swept.write(&out)?;
            print!("{}", swept.terminal());
            println!(
                "\nwrote {} (sweep.csv, summary.csv, report.html)",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        glance::experiment::Ended::Interrupted { finished, total } => {
            eprintln!(
                "interrupted: {finished} of {total} runs finished, the others hold checkpoints; resume with: glance sweep --resume {}",
                out.display()
            );
            Ok(ExitCode::from(INTERRUPTED))
        }
    }
}

fn cmd_aliasing(dir: &Path, episodes: usize) -> Result<()> {
    let config = Config::from_file(&dir.join("config.toml")).with_context(|| {
        format!(
            "{}: not a run folder written by `glance train`",
            dir.display()
        )
    })?;
    let q = output::read_qtable(&dir.join("qtable.json"))?;
    let setup = Setup::new(config)?;
    let rows = glance::aliasing::aliasing(&setup, &q, episodes);
    print!("{}", glance::aliasing::table(&rows));
    output::write_file(dir, "aliasing.csv", glance::aliasing::csv(&rows).as_bytes())?;
    println!(
        "\n{} aliased states in {episodes} greedy episodes; wrote {}",
        rows.len(),
        dir.join("aliasing.csv").display()
    );
    Ok(())
}

fn cmd_report(dir: &Path, run: Option<&Path>) -> Result<()> {
    let path = glance::html::write(dir, run)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn cmd_replay(dir: &Path, out: &Path, run: Option<&Path>, delay: u16) -> Result<()> {
    if out
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("gif"))
    {
        bail!("--out {}: give a file name ending in .gif", out.display());
    }
    if delay < 10 {
        bail!("--delay {delay}: GIF frames last at least 10 ms");
    }
    let frames = glance::html::replay_frames(dir, run)?;
    glance::replay::write_gif(out, &frames.world, &frames.frames, delay)?;
    println!(
        "wrote {} ({} frames of {}, map {})",
        out.display(),
        frames.frames.len(),
        frames.name,
        frames.map
    );
    Ok(())
}

fn cmd_rules(dir: &Path) -> Result<()> {
    let path = dir.join("qtable.json");
    if !path.exists() {
        bail!(
            "{}: no qtable.json here; give a run folder written by `glance train`",
            dir.display()
        );
    }
    let q = output::read_qtable(&path)?;
    let config = Config::from_file(&dir.join("config.toml")).ok();
    if let Some(c) = &config {
        println!(
            "map {}, {} critic, seed {}\n",
            c.map,
            c.critic.name(),
            c.seed
        );
    }
    print!("{}", readout::format_rule_table(&q));
    let matches = readout::check_table2(&q);
    println!(
        "\nTable 2 rows matched: {} of 4 (motor {}, attention {})",
        matches.iter().filter(|m| m.full()).count(),
        matches.iter().filter(|m| m.motor).count(),
        matches.iter().filter(|m| m.attention).count()
    );
    if config
        .as_ref()
        .is_some_and(|c| c.critic == CriticKind::Traffic)
    {
        println!(
            "(the traffic critic never names Table 2: these rows are what the agent found from consequences alone)"
        );
    }
    Ok(())
}

fn cmd_map_show(name: &str, png: Option<&Path>) -> Result<()> {
    let map = load_map(name)?;
    println!("{}", mapview::summary(&map));
    println!("{}", map.description);
    print!(
        "{}",
        mapview::render_text(&map, std::io::stdout().is_terminal())
    );
    println!(
        "legend: # building  . road  S start  arrows: traffic lights, pointing the way of the traffic they govern"
    );
    if let Some(path) = png {
        mapview::write_png(&map, path)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn cmd_map_check(file: &str) -> Result<()> {
    let map = load_map(file)?;
    println!("{file}: ok. {}", mapview::summary(&map));
    Ok(())
}

fn cmd_maps() -> Result<()> {
    for name in glance_world::builtin_names() {
        let map = load_map(name).with_context(|| format!("built-in map {name}"))?;
        println!(
            "{name}  {:>2}×{:<2}  {}",
            map.width(),
            map.height(),
            map.description
        );
    }
    Ok(())
}

fn visual_train(
    setup: &Setup,
    world: &str,
    out: &Path,
    quiet: bool,
    pb: &ProgressBar,
) -> Result<glance::run::RunResult> {
    use glance::visual::{AttentionMode, Classifiers, VisualParams};
    let vp = VisualParams {
        mode: if world == "visual" {
            AttentionMode::TopDown
        } else {
            AttentionMode::BottomUp
        },
        ..VisualParams::default()
    };
    if !quiet {
        eprintln!(
            "training higher vision on {} rendered images…",
            vp.train_images
        );
    }
    let classifiers = std::sync::Arc::new(Classifiers::train(&vp, setup.config.seed)?);
    let clean = classifiers.accuracy(
        &vp,
        &glance_vision::render::RenderParams::clean(vp.render.tile),
        300,
        setup.config.seed ^ 0xacc,
    )?;
    let noisy = classifiers.accuracy(&vp, &vp.render, 300, setup.config.seed ^ 0xacd)?;
    let run = glance::visual::train(setup, &vp, &classifiers, &|| pb.inc(1))?;
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the folder", out.display()))?;
    output::write_file(
        out,
        "vision.md",
        glance::visual_report::run_note(world, &vp, &clean, &noisy, &run).as_bytes(),
    )?;
    if !quiet {
        println!(
            "{world}: sign accuracy {:.1}% noise-free, {:.1}% with noise; occupancy digits {:.1}% / {:.1}%; AOI on the light in {} of {} looks with a light in view",
            100.0 * clean.sign,
            100.0 * noisy.sign,
            100.0 * clean.digits,
            100.0 * noisy.digits,
            run.stats.aoi_on_light,
            run.stats.looks_with_light
        );
    }
    Ok(run.run)
}

fn cmd_saliency(args: SaliencyArgs) -> Result<()> {
    use glance_vision::saliency::{Bias, Normalization, Params, analyse};
    let img = glance::vision_cli::load_image(&args.image)?;
    let params = Params {
        normalization: if args.normalization == "iterative" {
            Normalization::Iterative { iterations: 5 }
        } else {
            Normalization::MaxLocal
        },
        ..Params::default()
    };
    let a = analyse(&img, &params).map_err(|e| anyhow::anyhow!("{}: {e}", args.image.display()))?;
    if let Some(note) = a.scales.note() {
        eprintln!("note: {}: {note}", args.image.display());
    }
    let s = a.saliency(&Bias::default());
    let fix = s.fixations(args.fixations);
    if let Some(p) = &args.out {
        glance::vision_cli::write_map_png(&s.upsampled(), p)?;
    }
    if let Some(p) = &args.overlay {
        glance::vision_cli::write_image_png(&glance::vision_cli::overlay(&img, &s, &fix), p)?;
    }
    if args.json {
        let v = serde_json::json!({
            "image": args.image.display().to_string(),
            "width": img.width,
            "height": img.height,
            "saliency_level": a.scales.saliency_level,
            "map_width": s.map.width,
            "map_height": s.map.height,
            "note": a.scales.note(),
            "fixations": fix.iter().enumerate().map(|(k, f)| serde_json::json!({
                "n": k + 1, "x": f.x, "y": f.y, "value": f.value,
                "contributions": {"intensity": f.contributions[0], "colour": f.contributions[1], "orientation": f.contributions[2]},
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {}×{}, saliency map {}×{} (level {})",
            args.image.display(),
            img.width,
            img.height,
            s.map.width,
            s.map.height,
            a.scales.saliency_level
        );
        for (k, f) in fix.iter().enumerate() {
            println!(
                "fixation {}: ({:.0}, {:.0})  saliency {:.4}  intensity {:.0}%  colour {:.0}%  orientation {:.0}%",
                k + 1,
                f.x,
                f.y,
                f.value,
                100.0 * f.contributions[0],
                100.0 * f.contributions[1],
                100.0 * f.contributions[2]
            );
        }
        if fix.is_empty() {
            println!("no salient point: the image is flat");
        }
    }
    Ok(())
}

fn cmd_gist(args: GistArgs) -> Result<()> {
    use glance_vision::gist::{GRID, gist, map_names};
    use glance_vision::saliency::{Params, analyse};
    let img = glance::vision_cli::load_image(&args.image)?;
    let a = analyse(&img, &Params::default())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.image.display()))?;
    if let Some(note) = a.scales.note() {
        eprintln!("note: {}: {note}", args.image.display());
    }
    let g = gist(&a);
    let names = map_names(&a);
    if args.json {
        let v = serde_json::json!({
            "image": args.image.display().to_string(),
            "grid": GRID,
            "maps": names,
            "values": g,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if args.csv {
        println!("map,row,col,value");
        for (i, v) in g.iter().enumerate() {
            let (m, cell) = (i / (GRID * GRID), i % (GRID * GRID));
            println!("\"{}\",{},{},{v}", names[m], cell / GRID, cell % GRID);
        }
    } else {
        println!(
            "{}: GIST, {} numbers (34 maps × 4 × 4 grid means)",
            args.image.display(),
            g.len()
        );
        for (m, name) in names.iter().enumerate() {
            let cells: Vec<String> = g[m * 16..(m + 1) * 16]
                .iter()
                .map(|v| format!("{v:.3}"))
                .collect();
            println!("{name:<28} {}", cells.join(" "));
        }
    }
    Ok(())
}

fn cmd_search(args: SearchArgs) -> Result<()> {
    if args.trials == 0 {
        bail!("--trials 0: give at least one display per set size");
    }
    let r = glance::vision_cli::search_arrays(args.trials, args.seed)?;
    print!("{}", r.markdown());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        r.write(dir)?;
        println!(
            "wrote {} (search.csv, search.md, search-slopes.png)",
            dir.display()
        );
    }
    Ok(())
}
