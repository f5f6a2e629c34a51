//! The `glance` command: a table of contents. Each subcommand lives in its own
//! module under [`cmd`]; the flags shared by several are in [`args`]; progress
//! bars and the Ctrl-C flag in [`progress`]. Library errors reach here typed,
//! and become an exit code: 0 done, 2 refused (the message says why and what
//! to do), 130 stopped by a signal (resumable).

mod args;
mod cmd;
mod progress;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "glance",
    version,
    about = "Learn where to look and what to do: the paper's attention-and-action agent in a driving grid world."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's experiment (map c, both critics, many seeds) and write its report.
    #[command(
        mut_arg("out", |a| a.help("Output folder [default: glance-reproduce]")),
        mut_arg("seeds", |a| a.help("Seeds per critic"))
    )]
    Reproduce(cmd::reproduce::Args),
    /// Train one agent and write its run folder.
    Train(cmd::train::Args),
    /// Run the cross product of configuration values × seeds from a sweep file.
    Sweep(cmd::sweep::Args),
    /// Experiments beyond the paper: every learner, knowledge transfer, the bottleneck, road users.
    #[command(subcommand)]
    Experiment(cmd::experiment::Which),
    /// Print the greedy rule table of a trained run, Table 2 rows marked; or, with --derive MAP, rules for every lit junction of a map.
    Rules(cmd::rules::Args),
    /// Solve a map exactly: full information, the best memoryless policy found, Table 2's attention (docs/solver.md).
    Solve(cmd::solve::Args),
    /// Perceptual aliasing of a trained run: states that stand for several world situations.
    Aliasing(cmd::aliasing::Args),
    /// Write DIR/report.html: one self-contained page for a run, experiment or sweep folder.
    Report(cmd::report::ReportArgs),
    /// Write a greedy episode of a trained run as an animated GIF (the report's replay).
    Replay(cmd::report::ReplayArgs),
    /// Show or check a map.
    #[command(subcommand)]
    Map(cmd::map::MapCommand),
    /// List the built-in maps.
    Maps,
    /// Print the default configuration: every key with its default value.
    Config(cmd::docs::ConfigArgs),
    /// Itti–Koch–Niebur saliency of any PNG or JPEG: map, overlay, fixations.
    Saliency(cmd::vision::SaliencyArgs),
    /// The 544-number GIST vector of any PNG or JPEG.
    Gist(cmd::vision::GistArgs),
    /// Pop-out and conjunction search: fixations to the target against the number of distractors.
    SearchArray(cmd::vision::SearchArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish or powershell).
    Completions(cmd::docs::CompletionsArgs),
    /// Print a generated reference page (the man page or the CLI reference in Markdown).
    #[command(hide = true)]
    Docs(cmd::docs::DocsArgs),
}

/// A command that prints its result and has no other exit code than success.
fn done(r: anyhow::Result<()>) -> anyhow::Result<ExitCode> {
    r.map(|()| ExitCode::SUCCESS)
}

/// A closed pipe ends the command quietly (`glance maps | head -1`), as it
/// ends any Unix tool, instead of a panic in the first print after it.
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default action of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = Cli::parse();
    progress::install_interrupt_handler();
    let result = match cli.command {
        Command::Reproduce(args) => cmd::reproduce::run(args),
        Command::Train(args) => cmd::train::run(args),
        Command::Sweep(args) => cmd::sweep::run(args),
        Command::Experiment(which) => cmd::experiment::run(which),
        Command::Rules(args) => done(cmd::rules::run(args)),
        Command::Solve(args) => done(cmd::solve::run(args)),
        Command::Aliasing(args) => done(cmd::aliasing::run(args)),
        Command::Report(args) => done(cmd::report::report(args)),
        Command::Replay(args) => done(cmd::report::replay(args)),
        Command::Map(command) => done(cmd::map::run(command)),
        Command::Maps => done(cmd::map::list()),
        Command::Config(args) => done(cmd::docs::config(args)),
        Command::Saliency(args) => done(cmd::vision::saliency(args)),
        Command::Gist(args) => done(cmd::vision::gist(args)),
        Command::SearchArray(args) => done(cmd::vision::search(args)),
        Command::Completions(args) => done(cmd::docs::completions(args)),
        Command::Docs(args) => done(cmd::docs::docs(args)),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
