//! `glance config`, `glance completions` and the hidden `glance docs`: what is
//! generated from the code itself, so that the checked-in references
//! (`docs/cli-reference.md`, `docs/config-reference.md`, `docs/glance.1`) and
//! the shell completions cannot drift from it (a test compares them).

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};
use clap::{Args, CommandFactory, ValueEnum};
use clap_complete::Shell;
use glance_core::config::Config;

#[derive(Args)]
pub struct ConfigArgs {
    /// Print the configuration reference in Markdown (every key, its default and meaning) instead.
    #[arg(long)]
    markdown: bool,
}

#[derive(Args)]
pub struct CompletionsArgs {
    /// The shell.
    shell: Shell,
}

#[derive(Args)]
pub struct DocsArgs {
    /// Which page.
    page: Page,
}

#[derive(Clone, Copy, ValueEnum)]
enum Page {
    /// The man page (roff), docs/glance.1.
    Man,
    /// The command-line reference in Markdown, docs/cli-reference.md.
    CliReference,
    /// The configuration reference in Markdown, docs/config-reference.md.
    ConfigReference,
}

pub fn config(args: ConfigArgs) -> Result<()> {
    if args.markdown {
        print!("{}", config_reference()?);
    } else {
        print!("{}", Config::default().to_toml());
    }
    Ok(())
}

pub fn completions(args: CompletionsArgs) -> Result<()> {
    let mut cmd = crate::Cli::command();
    clap_complete::generate(args.shell, &mut cmd, "glance", &mut std::io::stdout());
    Ok(())
}

pub fn docs(args: DocsArgs) -> Result<()> {
    match args.page {
        Page::Man => {
            let mut out = Vec::new();
            clap_mangen::Man::new(crate::Cli::command())
                .render(&mut out)
                .context("cannot render the man page")?;
            std::io::Write::write_all(&mut std::io::stdout(), &out)?;
        }
        Page::CliReference => print!("{}", cli_reference()),
        Page::ConfigReference => print!("{}", config_reference()?),
    }
    Ok(())
}

/// Every visible command, depth first, with its full name.
fn commands(cmd: &clap::Command, prefix: &str, out: &mut Vec<(String, clap::Command)>) {
    let name = if prefix.is_empty() {
        cmd.get_name().to_string()
    } else {
        format!("{prefix} {}", cmd.get_name())
    };
    out.push((name.clone(), cmd.clone()));
    for sub in cmd.get_subcommands() {
        if !sub.is_hide_set() && sub.get_name() != "help" {
            commands(sub, &name, out);
        }
    }
}

/// The anchor a code host gives a heading of plain words.
fn anchor(heading: &str) -> String {
    heading.to_lowercase().replace(' ', "-")
}

/// `docs/cli-reference.md`: each command's `--help`, as the binary prints it.
pub fn cli_reference() -> String {
    // A fixed width, so that the page does not depend on the terminal it was
    // made in (clap wraps help at the terminal's width, 100 without one): 0
    // means no wrapping at all.
    let mut root = crate::Cli::command().term_width(0);
    root.build();
    let mut all = Vec::new();
    commands(&root, "", &mut all);
    let mut md = String::from(
        "# Command-line reference\n\n\
         Generated from the command's own definitions by `glance docs cli-reference`\n\
         (a test fails when this page differs from what the code prints; do not edit it\n\
         by hand). Each section is what `--help` prints. A guide to the commands is\n\
         [cli.md](cli.md).\n\n## Contents\n\n",
    );
    for (name, _) in &all {
        let _ = writeln!(md, "- [{name}](#{})", anchor(name));
    }
    for (name, cmd) in &all {
        let help = cmd.clone().render_long_help().to_string();
        let help: Vec<&str> = help.lines().map(str::trim_end).collect();
        let _ = write!(
            md,
            "\n## {name}\n\n```text\n{}\n```\n",
            help.join("\n").trim_end()
        );
    }
    md
}

/// One key of the configuration: its name, its documentation, its default.
struct Key {
    name: String,
    doc: String,
    default: Option<String>,
}

/// The keys of [`Config`], read from its source: the field documentation is
/// the one description of each key, so this page cannot say anything else.
fn keys() -> Result<Vec<Key>> {
    const SOURCE: &str = include_str!("../../../core/src/config.rs");
    let start = SOURCE
        .find("pub struct Config {")
        .context("the configuration type was not found in its source")?;
    let body = &SOURCE[start..];
    let end = body
        .find("\n}")
        .context("the configuration type has no end in its source")?;
    let defaults: toml::Table =
        toml::from_str(&Config::default().to_toml()).context("the defaults do not parse")?;
    let mut keys = Vec::new();
    let mut doc: Vec<&str> = Vec::new();
    for line in body[..end].lines().skip(1) {
        let line = line.trim();
        if let Some(d) = line.strip_prefix("///") {
            doc.push(d.trim());
        } else if let Some(field) = line.strip_prefix("pub ") {
            let name = field.split(':').next().unwrap_or("").trim().to_string();
            if doc.is_empty() {
                bail!("configuration key `{name}` has no documentation in its source");
            }
            // A flag left out of the file when off is off by default.
            let flag = field
                .split(':')
                .nth(1)
                .map(|t| t.trim_end_matches(',').trim())
                == Some("bool");
            let default = defaults
                .get(&name)
                .map(toml::Value::to_string)
                .or_else(|| flag.then(|| "false".into()));
            keys.push(Key {
                name,
                doc: doc.join(" "),
                default,
            });
            doc.clear();
        }
    }
    for name in defaults.keys() {
        if !keys.iter().any(|k| &k.name == name) {
            bail!("configuration key `{name}` was not found in the configuration type's source");
        }
    }
    Ok(keys)
}

/// `docs/config-reference.md`: every key of the configuration.
pub fn config_reference() -> Result<String> {
    let mut md = String::from(
        "# Configuration reference\n\n\
         Generated from the configuration type by `glance config --markdown` (a test\n\
         fails when this page differs from what the code prints; do not edit it by\n\
         hand). `glance config` prints the same defaults as a file to edit. How to\n\
         set keys, and their precedence, is in [configuration.md](configuration.md).\n\n\
         | key | default | meaning |\n|---|---|---|\n",
    );
    for k in keys()? {
        let default = k.default.unwrap_or_else(|| "unset".into());
        let _ = writeln!(
            md,
            "| `{}` | `{}` | {} |",
            k.name,
            default.replace('|', "\\|"),
            k.doc.replace('|', "\\|")
        );
    }
    Ok(md)
}
