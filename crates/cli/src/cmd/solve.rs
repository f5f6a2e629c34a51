//! `glance solve`: the exact solution of a map's true model (docs/solver.md):
//! the full-information optimum, the best memoryless policy found, and
//! Table 2's attention with the best motors; with `--policy RUN_DIR`, a
//! trained run's greedy policy evaluated the same way.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args as ClapArgs;
use glance_core::config::Config;
use glance_core::critic::table2;
use glance_core::qtable_file::read_qtable;
use glance_core::setup::Setup;
use glance_core::solve::{Attentions, Found, Model, Solution, Value, greedy_policy, solve};
use glance_core::state;
use glance_report::render::{Document, Markdown, Renderer, Table};
use glance_world::Action;
use serde_json::{Map, Value as Json, json};

use crate::args::{ConfigArgs, build_config};

#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    common: ConfigArgs,
    /// A built-in map name (a–d) or a map file.
    #[arg(long)]
    map: Option<String>,
    /// The critic.
    #[arg(long, value_parser = ["rules", "traffic"])]
    critic: Option<String>,
    /// Evaluate the greedy policy of the trained run in RUN_DIR (its
    /// qtable.json, under its config.toml) exactly, beside the solver's values.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["config", "set", "episodes", "steps", "light_flip_p", "map", "critic"])]
    policy: Option<PathBuf>,
    /// Print JSON (keys full_information, memoryless, table2, and with
    /// --policy also run) instead of tables.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let (config, run_policy) = match &args.policy {
        Some(dir) => {
            let path = dir.join("config.toml");
            if !path.exists() {
                bail!(
                    "{}: no config.toml here; give a run folder written by `glance train`",
                    dir.display()
                );
            }
            let config = Config::from_file(&path)?;
            let q = read_qtable(&dir.join("qtable.json"))?;
            let policy = greedy_policy(&q).with_context(|| {
                format!(
                    "{}: the Q-table is not over the paper's states and actions",
                    dir.display()
                )
            })?;
            (config, Some(policy))
        }
        None => (
            build_config(
                &args.common,
                &[("map", args.map.clone()), ("critic", args.critic.clone())],
            )?,
            None,
        ),
    };
    let setup = Setup::new(config)?;
    let started = Instant::now();
    let model = Model::of_setup(&setup)?;
    let sol = solve(&model);
    // The run's policy is also one more start for the local search: a learner
    // may have found a basin the solver's starts miss.
    let run = run_policy.map(|p| {
        let value = model.evaluate(&p);
        let polished = model.improve(&p, Attentions::Free);
        (p, value, polished)
    });
    let seconds = started.elapsed().as_secs_f64();
    let c = &setup.config;
    if args.json {
        let mut doc = Map::new();
        doc.insert("map".into(), json!(c.map));
        doc.insert("critic".into(), json!(c.critic.name()));
        doc.insert("light_flip_p".into(), json!(c.light_flip_p));
        doc.insert("gamma".into(), json!(c.gamma));
        doc.insert("episode_steps".into(), json!(c.episode_steps));
        doc.insert("chain_states".into(), json!(sol.chain_states));
        doc.insert("full_information".into(), value_json(&sol.full_information));
        doc.insert("memoryless".into(), found_json(&sol.memoryless));
        doc.insert("table2".into(), found_json(&sol.table2));
        doc.insert(
            "starts".into(),
            Json::Object(
                sol.starts
                    .iter()
                    .map(|(n, v)| (n.clone(), value_json(v)))
                    .collect(),
            ),
        );
        if let Some((p, v, polished)) = &run {
            let mut o = value_json(v);
            if let Some(obj) = o.as_object_mut() {
                obj.insert("policy".into(), policy_json(p, &model));
                obj.insert(
                    "fraction_of_memoryless".into(),
                    json!(v.discounted / sol.memoryless.value.discounted),
                );
                obj.insert("improved".into(), found_json(polished));
            }
            doc.insert("run".into(), o);
        }
        doc.insert("seconds".into(), json!(seconds));
        println!("{}", serde_json::to_string_pretty(&Json::Object(doc))?);
        return Ok(());
    }
    println!(
        "map {}, {} critic, light_flip_p {}, γ = {}, {}-step episodes: {} chain states (poses × light phases × sign digits)\n",
        c.map,
        c.critic.name(),
        c.light_flip_p.unwrap_or_default(),
        c.gamma,
        c.episode_steps,
        sol.chain_states
    );
    print!(
        "{}",
        Markdown.render(&summary(&sol, run.as_ref().map(|r| &r.1)))
    );
    if let Some((p, v, polished)) = &run {
        println!(
            "\nThe run's greedy policy reaches {:.1}% of the best memoryless value found (discounted {:.4} of {:.4}).",
            100.0 * v.discounted / sol.memoryless.value.discounted,
            v.discounted,
            sol.memoryless.value.discounted
        );
        println!(
            "Local search from the run's policy ends at {:.4}{}.",
            polished.value.discounted,
            if polished.value.discounted > sol.memoryless.value.discounted + 1e-9 {
                ": better than every start of the solver (its memoryless value is a lower bound)"
            } else {
                ""
            }
        );
        let visits = model.evaluate_visits(p);
        let mut t = Table::new(["State", "Run's action", "Best memoryless found", "Same"]);
        for s in (0..state::N_STATES).filter(|&s| visits[s] > 0.0) {
            let name = |a: u8| Action::from_index(a as usize).map_or("?".into(), |a| a.to_string());
            t.row([
                state::format(s),
                name(p[s]),
                name(sol.memoryless.policy[s]),
                if p[s] == sol.memoryless.policy[s] {
                    "yes"
                } else {
                    "no"
                }
                .into(),
            ]);
        }
        let mut doc = Document::new();
        doc.heading(2, "The run's greedy policy, in the states it meets")
            .table(t);
        print!("\n{}", Markdown.render(&doc));
    }
    let mut doc = Document::new();
    doc.heading(2, "Best memoryless policy found, in the states it meets")
        .table(rules_table(&sol.memoryless, &sol.table2))
        .heading(2, "Table 2's attention with the best motors found")
        .table(rules_table(&sol.table2, &sol.memoryless));
    print!("\n{}", Markdown.render(&doc));
    println!(
        "\nThe memoryless search is a local search (docs/solver.md): its value is a lower bound on the best memoryless policy{}. Solved in {seconds:.2} s.",
        if sol.memoryless.exhaustive {
            "; no change of one state's action improves it (all checked exactly)"
        } else {
            "; only the proposed changes were checked exactly (map too large for all)"
        }
    );
    Ok(())
}

fn value_json(v: &Value) -> Json {
    json!({
        "discounted": v.discounted,
        "reward_per_step": v.reward_per_step,
        "red_lights_per_episode": v.red_lights,
        "off_road_per_episode": v.off_road,
    })
}

fn found_json(f: &Found) -> Json {
    let mut o = value_json(&f.value);
    if let Some(obj) = o.as_object_mut() {
        obj.insert(
            "policy".into(),
            Json::Object(
                f.rules()
                    .into_iter()
                    .map(|(code, a)| (code, json!(a.to_string())))
                    .collect(),
            ),
        );
        obj.insert("exhaustive".into(), json!(f.exhaustive));
    }
    o
}

fn policy_json(p: &[u8], model: &Model) -> Json {
    let visits = model.evaluate_visits(p);
    Json::Object(
        (0..state::N_STATES)
            .filter(|&s| visits[s] > 0.0)
            .filter_map(|s| {
                Action::from_index(p[s] as usize).map(|a| (state::format(s), json!(a.to_string())))
            })
            .collect(),
    )
}

fn summary(sol: &Solution, run: Option<&Value>) -> Document {
    let mut t = Table::new([
        "Policy",
        "Discounted return",
        "Reward per step",
        "Red lights / episode",
        "Off-road / episode",
    ]);
    let mut row = |name: &str, v: &Value| {
        t.row([
            name.to_string(),
            format!("{:.4}", v.discounted),
            format!("{:.4}", v.reward_per_step),
            format!("{:.4}", v.red_lights),
            format!("{:.4}", v.off_road),
        ]);
    };
    row("full information (upper bound)", &sol.full_information);
    row(
        "best memoryless found (lower bound on its optimum)",
        &sol.memoryless.value,
    );
    row("Table 2's attention, best motors found", &sol.table2.value);
    if let Some(v) = run {
        row("the run's greedy policy", v);
    }
    let mut doc = Document::new();
    doc.table(t);
    doc
}

/// A found policy in the states it meets, each marked where `other` differs.
fn rules_table(f: &Found, other: &Found) -> Table {
    let rules = table2();
    let mut t = Table::new([
        "State",
        "Action",
        "Expected visits / episode",
        "Table 2",
        "The other policy",
    ]);
    for (code, a) in f.rules() {
        let s = state::parse(&code).unwrap_or(0);
        let other_a = Action::from_index(other.policy[s] as usize);
        t.row([
            code,
            a.to_string(),
            format!("{:.3}", f.visits[s]),
            rules
                .iter()
                .find(|r| r.state == s)
                .map_or(String::new(), |r| format!("rule {}: {}", r.label, r.action)),
            match other_a {
                Some(o) if o != a && other.visits[s] > 0.0 => format!("{o}"),
                Some(_) if other.visits[s] > 0.0 => "same".into(),
                _ => String::new(),
            },
        ]);
    }
    t
}
