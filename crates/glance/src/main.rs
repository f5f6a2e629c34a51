//! The `glance` command line: a table of contents of what the tool does.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use glance::config::{Config, CriticKind};
use glance::run::{Setup, load_map, train};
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
    /// Print the greedy rule table of a trained run, Table 2 rows marked.
    Rules {
        /// A run folder (holding qtable.json).
        dir: PathBuf,
    },
    /// Show or check a map.
    #[command(subcommand)]
    Map(MapCommand),
    /// List the built-in maps.
    Maps,
    /// Print the default configuration: every key with its default value.
    Config,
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
    /// Output folder [default: glance-runs/MAP-CRITIC-seedSEED].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the results already in the output folder.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct ReproduceArgs {
    #[command(flatten)]
    common: ConfigArgs,
    /// Output folder.
    #[arg(long, default_value = "glance-reproduce")]
    out: PathBuf,
    /// Seeds per critic.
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
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reproduce(args) => cmd_reproduce(args),
        Command::Train(args) => cmd_train(args),
        Command::Rules { dir } => cmd_rules(&dir),
        Command::Map(MapCommand::Show { map, png }) => cmd_map_show(&map, png.as_deref()),
        Command::Map(MapCommand::Check { file }) => cmd_map_check(&file),
        Command::Maps => cmd_maps(),
        Command::Config => {
            print!("{}", Config::default().to_toml());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Defaults < configuration file < flags.
fn build_config(args: &ConfigArgs, extra: &[(&str, Option<String>)]) -> Result<Config> {
    let mut config = match &args.config {
        Some(path) => Config::from_file(path)?,
        None => Config::default(),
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

fn cmd_train(args: TrainArgs) -> Result<()> {
    let critic = args.critic.clone();
    let mut config = build_config(
        &args.common,
        &[("map", args.map.clone()), ("critic", critic)],
    )?;
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    let setup = Setup::new(config)?;
    let cfg = &setup.config;
    let out = args.out.clone().unwrap_or_else(|| {
        let map = Path::new(&cfg.map)
            .file_stem()
            .map_or(cfg.map.clone(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("glance-runs").join(format!("{map}-{}-seed{}", cfg.critic.name(), cfg.seed))
    });
    output::prepare_dir(&out, args.force, "metrics.csv")?;
    let pb = progress_bar(cfg.episodes as u64, args.quiet, "training");
    let result = train(&setup, &|| pb.inc(1));
    pb.finish_and_clear();
    output::write_run(&out, &result)?;
    let matches = readout::check_table2(&result.q);
    let found = matches.iter().filter(|m| m.full()).count();
    let motor = matches.iter().filter(|m| m.motor).count();
    let attention = matches.iter().filter(|m| m.attention).count();
    if !args.quiet {
        println!(
            "map {}, {} critic, seed {}: {} episodes; final 50-episode average reward {:.3}",
            cfg.map,
            cfg.critic.name(),
            cfg.seed,
            cfg.episodes,
            glance::plot::moving_average(
                &result
                    .episodes
                    .iter()
                    .map(|m| m.avg_reward())
                    .collect::<Vec<_>>(),
                output::MA_WINDOW
            )
            .last()
            .copied()
            .unwrap_or(0.0)
        );
        println!(
            "Table 2 rows matched: {found} of 4 (motor {motor}, attention {attention}); evaluation: {} red lights, {} off-road moves in {} episodes",
            result.eval.red_lights, result.eval.off_road, result.eval.episodes
        );
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn cmd_reproduce(args: ReproduceArgs) -> Result<()> {
    if args.seeds == 0 {
        bail!("--seeds 0: the experiment needs at least one seed");
    }
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least one worker thread");
    }
    let mut base = build_config(&args.common, &[])?;
    base.seed = args.seed;
    output::prepare_dir(&args.out, args.force, "report.md")?;
    let started = std::time::Instant::now();
    let total = (base.episodes * args.seeds * 2) as u64;
    let pb = progress_bar(total, args.quiet, "reproducing");
    let options = reproduce::Options {
        base,
        seeds: args.seeds,
        jobs: args.jobs,
        out: args.out.clone(),
    };
    let repro = reproduce::run(options, &|| pb.inc(1))?;
    pb.finish_and_clear();
    repro.write()?;
    print!("{}", report::terminal(&repro));
    println!(
        "\nwrote {} (report.md, index.html, curves.png) in {:.1} s",
        args.out.display(),
        started.elapsed().as_secs_f64()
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
