//! `glance solve`: the exact solution of a map's true model (docs/solver.md):
//! the full-information optimum, the best memoryless policy found, and
//! Table 2's attention with the best motors; with `--policy RUN_DIR`, a
//! trained run's greedy policy evaluated the same way.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args as ClapArgs;
use glance_core::config::{Config, PolicyKind};
use glance_core::critic::table2;
use glance_core::qtable_file::read_qtable;
use glance_core::setup::Setup;
use glance_core::solve::td::{Learner, TdEnd, TdMixed, TdQ, TdRun};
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
    /// Also compute, exactly, the fixed point of Q-learning over the
    /// seven-digit state (docs/solver.md): under the best memoryless policy
    /// made ε-greedy, and iterated (Q → ε-greedy behaviour → visitation → Q)
    /// from it and from uniform exploration; JSON key td_fixed_point.
    #[arg(long)]
    td_fixed_point: bool,
    /// The exploration ε of the behaviour for --td-fixed-point, in (0, 1]
    /// (a comma-separated list gives one result per ε) [default: the
    /// configuration's epsilon_end, the ε of training's last episodes].
    #[arg(
        long,
        value_name = "E",
        value_delimiter = ',',
        requires = "td_fixed_point"
    )]
    td_epsilon: Vec<f64>,
    /// Whose fixed point --td-fixed-point computes: q (Q-learning), sarsa
    /// (SARSA(0): bootstraps on the behaviour's own next action) or mc
    /// (on-policy Monte Carlo, λ = 1: the behaviour's exact return on the
    /// full chain); a comma-separated list gives each. JSON keys
    /// td_fixed_point, sarsa_fixed_point, mc_fixed_point.
    #[arg(
        long,
        value_name = "L",
        value_delimiter = ',',
        value_parser = ["q", "sarsa", "mc"],
        default_value = "q",
        requires = "td_fixed_point"
    )]
    td_learner: Vec<String>,
}

/// The most rounds of Q → behaviour → visitation → Q before giving up.
const TD_ROUNDS: usize = 100;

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
    let epsilons = td_epsilons(&args, &config)?;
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
    let learners = td_learners(&args);
    let td: Vec<TdReport> = learners
        .iter()
        .flat_map(|&l| epsilons.iter().map(move |&eps| (l, eps)))
        .map(|(learner, eps)| {
            let from_memoryless = model.td_fixed_point_with(
                learner,
                &Model::greedy_of(&sol.memoryless.policy),
                eps,
                TD_ROUNDS,
            );
            let from_uniform =
                model.td_fixed_point_with(learner, &Model::uniform(), eps, TD_ROUNDS);
            let rest_memoryless = model.td_mixed(&from_memoryless);
            // The same cycle from both starts rests at the same point.
            let same = |a: &TdRun, b: &TdRun| {
                a.cycle.len() == b.cycle.len()
                    && a.cycle
                        .iter()
                        .all(|m| b.cycle.iter().any(|n| n.ties == m.ties))
            };
            let rest_uniform = if same(&from_memoryless, &from_uniform) {
                rest_memoryless.clone()
            } else {
                model.td_mixed(&from_uniform)
            };
            TdReport {
                learner,
                epsilon: eps,
                under: model.td_under_with(
                    learner,
                    &Model::greedy_of(&sol.memoryless.policy),
                    eps,
                    None,
                ),
                from_memoryless,
                from_uniform,
                rest_memoryless,
                rest_uniform,
            }
        })
        .collect();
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
        for &learner in &learners {
            doc.insert(
                td_key(learner).into(),
                Json::Array(
                    td.iter()
                        .filter(|t| t.learner == learner)
                        .map(|t| t.json(&sol))
                        .collect(),
                ),
            );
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
    for t in &td {
        print!("\n{}", Markdown.render(&t.document(&sol)));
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

/// The ε values of `--td-fixed-point`, checked: the flag's, or the
/// configuration's `epsilon_end` (none without the flag).
fn td_epsilons(args: &Args, config: &Config) -> Result<Vec<f64>> {
    if !args.td_fixed_point {
        return Ok(Vec::new());
    }
    let eps = if args.td_epsilon.is_empty() {
        if config.policy != PolicyKind::EpsilonGreedy {
            bail!(
                "--td-fixed-point models ε-greedy exploration, and this configuration explores by softmax (policy = \"softmax\"): give --td-epsilon"
            );
        }
        vec![config.epsilon_end]
    } else {
        args.td_epsilon.clone()
    };
    for &e in &eps {
        if !(e > 0.0 && e <= 1.0) {
            bail!(
                "--td-epsilon {e}: ε must be in (0, 1] (the fixed point weighs every action by how often the behaviour tries it, so every action must be tried)"
            );
        }
    }
    Ok(eps)
}

/// The learners of `--td-learner`, each once, in the flag's order (none
/// without `--td-fixed-point`).
fn td_learners(args: &Args) -> Vec<Learner> {
    if !args.td_fixed_point {
        return Vec::new();
    }
    let mut out: Vec<Learner> = Vec::new();
    // The value parser admits only the learners' names.
    for l in args.td_learner.iter().filter_map(|n| Learner::parse(n)) {
        if !out.contains(&l) {
            out.push(l);
        }
    }
    out
}

/// The JSON key of a learner's fixed points.
fn td_key(learner: Learner) -> &'static str {
    match learner {
        Learner::Q => "td_fixed_point",
        Learner::Sarsa => "sarsa_fixed_point",
        Learner::MonteCarlo => "mc_fixed_point",
    }
}

/// One learner's fixed points of one ε.
struct TdReport {
    learner: Learner,
    epsilon: f64,
    /// Behaviour fixed at the best memoryless policy, made ε-greedy.
    under: TdQ,
    /// Iterated from that behaviour.
    from_memoryless: TdRun,
    /// Iterated from uniform exploration.
    from_uniform: TdRun,
    /// Where each run's chattering between two actions of one state rests.
    rest_memoryless: Option<TdMixed>,
    rest_uniform: Option<TdMixed>,
}

fn action_name(a: usize) -> String {
    Action::from_index(a).map_or("?".into(), |a| a.to_string())
}

/// Table 2's states, by code.
fn table2_codes() -> Vec<usize> {
    let mut codes: Vec<usize> = table2().iter().map(|r| r.state).collect();
    codes.sort_unstable();
    codes.dedup();
    codes
}

/// The codes the best memoryless policy meets where `q`'s greedy action differs from it.
fn differing(q: &TdQ, sol: &Solution) -> Vec<usize> {
    (0..state::N_STATES)
        .filter(|&s| sol.memoryless.visits[s] > 0.0 && q.greedy[s] != sol.memoryless.policy[s])
        .collect()
}

fn td_q_json(q: &TdQ, sol: &Solution) -> Json {
    let mut o = value_json(&q.value);
    if let Some(obj) = o.as_object_mut() {
        obj.insert(
            "fraction_of_memoryless".into(),
            json!(q.value.discounted / sol.memoryless.value.discounted),
        );
        let mut rows = Map::new();
        for s in table2_codes() {
            let (runner, margin) = q.runner_up(s);
            let g = q.greedy[s] as usize;
            let mem = sol.memoryless.policy[s] as usize;
            rows.insert(
                state::format(s),
                json!({
                    "memoryless": action_name(mem),
                    "greedy": action_name(g),
                    "q_greedy": q.get(s, g),
                    "runner_up": action_name(runner),
                    "margin": margin,
                    "q_memoryless_action": q.get(s, mem),
                    "memoryless_action_behind_by": q.get(s, g) - q.get(s, mem),
                    "updates_per_episode": q.weight[s],
                }),
            );
            if let (Some(sp), Some(Json::Object(row))) =
                (&q.spread, rows.get_mut(&state::format(s)))
            {
                let i = |a: usize| s * Action::COUNT + a;
                row.insert("return_sd".into(), json!(sp.sd[i(g)]));
                row.insert("tries_per_episode".into(), json!(sp.tries[i(g)]));
                row.insert("runner_up_return_sd".into(), json!(sp.sd[i(runner)]));
                row.insert(
                    "runner_up_tries_per_episode".into(),
                    json!(sp.tries[i(runner)]),
                );
                row.insert("episodes_to_decide".into(), json!(q.episodes_to_decide(s)));
            }
        }
        obj.insert("table2_states".into(), Json::Object(rows));
        obj.insert(
            "differs_from_memoryless".into(),
            Json::Object(
                differing(q, sol)
                    .into_iter()
                    .map(|s| {
                        (
                            state::format(s),
                            json!({
                                "greedy": action_name(q.greedy[s] as usize),
                                "memoryless": action_name(sol.memoryless.policy[s] as usize),
                            }),
                        )
                    })
                    .collect(),
            ),
        );
        obj.insert(
            "policy".into(),
            Json::Object(
                (0..state::N_STATES)
                    .filter(|&s| q.visits[s] > 0.0)
                    .map(|s| (state::format(s), json!(action_name(q.greedy[s] as usize))))
                    .collect(),
            ),
        );
        obj.insert(
            "state_values".into(),
            Json::Object(
                (0..state::N_STATES)
                    .filter(|&s| q.weight[s] > 0.0)
                    .map(|s| (state::format(s), json!(q.get(s, q.greedy[s] as usize))))
                    .collect(),
            ),
        );
        obj.insert("sweeps".into(), json!(q.sweeps));
    }
    o
}

fn end_name(end: TdEnd) -> (&'static str, usize) {
    match end {
        TdEnd::Converged => ("converged", 1),
        TdEnd::Chatters(p) => ("chatters", p),
        TdEnd::Unsettled => ("unsettled", 0),
    }
}

fn td_run_json(run: &TdRun, rest: Option<&TdMixed>, sol: &Solution) -> Json {
    let (end, period) = end_name(run.end);
    json!({
        "end": end,
        "period": period,
        "rounds": run.rounds,
        "members": run.cycle.iter().map(|q| td_q_json(q, sol)).collect::<Vec<_>>(),
        "rest": rest.map(|m| json!({
            "state": state::format(m.code),
            "actions": [action_name(m.a1), action_name(m.a2)],
            "probability_of_first": m.lambda,
            "q": [m.q.get(m.code, m.a1), m.q.get(m.code, m.a2)],
            "fixed_point": td_q_json(&m.q, sol),
        })),
    })
}

impl TdReport {
    fn json(&self, sol: &Solution) -> Json {
        json!({
            "epsilon": self.epsilon,
            "under_memoryless": td_q_json(&self.under, sol),
            "from_memoryless": td_run_json(&self.from_memoryless, self.rest_memoryless.as_ref(), sol),
            "from_uniform": td_run_json(&self.from_uniform, self.rest_uniform.as_ref(), sol),
        })
    }

    fn document(&self, sol: &Solution) -> Document {
        let mut doc = Document::new();
        doc.heading(
            2,
            format!(
                "{} fixed point over the seven-digit state, ε = {} (exact)",
                match self.learner {
                    Learner::MonteCarlo => "Monte-Carlo control's (λ = 1)".to_string(),
                    l => format!("{}'s", l.title()),
                },
                self.epsilon
            ),
        );
        let mem = sol.memoryless.value.discounted;
        let describe = |q: &TdQ| {
            let diff = differing(q, sol);
            format!(
                "Its greedy policy: discounted {:.4} ({:.2}% of the best memoryless value found), {:.4} per step, {:.4} red lights per episode; it differs from the best memoryless policy in {} of the {} states that policy meets{}.",
                q.value.discounted,
                100.0 * q.value.discounted / mem,
                q.value.reward_per_step,
                q.value.red_lights,
                diff.len(),
                sol.memoryless.visits.iter().filter(|&&v| v > 0.0).count(),
                if diff.is_empty() {
                    String::new()
                } else {
                    format!(
                        " ({})",
                        diff.iter()
                            .map(|&s| format!(
                                "{} {} for {}",
                                state::format(s),
                                action_name(q.greedy[s] as usize),
                                action_name(sol.memoryless.policy[s] as usize)
                            ))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                }
            )
        };
        doc.paragraph(format!(
            "Behaviour fixed at the best memoryless policy found, made ε-greedy: the values {} converges to under it.",
            self.learner.title()
        ))
        .table(self.table(&self.under, sol))
        .paragraph(describe(&self.under));
        for (name, run, rest) in [
            (
                "the best memoryless policy found",
                &self.from_memoryless,
                &self.rest_memoryless,
            ),
            (
                "uniform exploration",
                &self.from_uniform,
                &self.rest_uniform,
            ),
        ] {
            let how = match run.end {
                TdEnd::Converged => format!(
                    "converges: after {} rounds the behaviour its Q makes is the one that made it",
                    run.rounds
                ),
                TdEnd::Chatters(p) => format!(
                    "chatters: after {} rounds the greedy policies cycle with period {p}, none reproducing itself",
                    run.rounds
                ),
                TdEnd::Unsettled => format!(
                    "does not settle within {} rounds (the table shows the last)",
                    run.rounds
                ),
            };
            doc.paragraph(format!(
                "Iterated (Q → ε-greedy behaviour → visitation → Q) from {name}: it {how}."
            ));
            let members = run.cycle.len();
            for (i, q) in run.cycle.iter().enumerate() {
                if members > 1 {
                    doc.paragraph(format!("Member {} of {members} of the cycle:", i + 1));
                }
                doc.table(self.table(q, sol)).paragraph(describe(q));
            }
            if let Some(m) = rest {
                doc.paragraph(format!(
                    "The chattering rests where the behaviour in {} gives its greedy mass to {} with probability {:.4} and to {} otherwise: there Q({}) = {:.4} and Q({}) = {:.4} tie, so the greedy choice there is no choice (margin 0), and the other states keep the cycle's greedy actions:",
                    state::format(m.code),
                    action_name(m.a1),
                    m.lambda,
                    action_name(m.a2),
                    action_name(m.a1),
                    m.q.get(m.code, m.a1),
                    action_name(m.a2),
                    m.q.get(m.code, m.a2),
                ))
                .table(self.table(&m.q, sol));
            }
        }
        doc
    }

    /// Table 2's states under a fixed point.
    fn table(&self, q: &TdQ, sol: &Solution) -> Table {
        let mut head = vec![
            "State",
            "Best memoryless",
            "Greedy",
            "Margin over runner-up",
            "Q(greedy) − Q(best memoryless action)",
            "Updates / episode",
        ];
        if q.spread.is_some() {
            head.extend([
                "Return sd: greedy / runner-up",
                "Runner-up tries / episode",
                "Episodes to decide (independent returns)",
            ]);
        }
        let mut t = Table::new(head);
        for s in table2_codes() {
            let (runner, margin) = q.runner_up(s);
            let g = q.greedy[s] as usize;
            let mem = sol.memoryless.policy[s] as usize;
            let mut row = vec![
                state::format(s),
                action_name(mem),
                action_name(g),
                format!("{margin:.4} ({})", action_name(runner)),
                format!("{:.4}", q.get(s, g) - q.get(s, mem)),
                format!("{:.3}", q.weight[s]),
            ];
            if let Some(sp) = &q.spread {
                let i = |a: usize| s * Action::COUNT + a;
                row.extend([
                    format!("{:.3} / {:.3}", sp.sd[i(g)], sp.sd[i(runner)]),
                    format!("{:.4}", sp.tries[i(runner)]),
                    q.episodes_to_decide(s)
                        .map_or("never (a tie)".into(), |e| format!("{e:.0}")),
                ]);
            }
            t.row(row);
        }
        t
    }
}
