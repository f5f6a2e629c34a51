//! The bottleneck's sights (SPEC §9) in the one loop: k-sets of cells and the
//! oracle, their states and actions, and their equalities with the paper's run.

use glance_core::action::{ActionSpace, Look, PaperActions, SetActions, Sight};
use glance_core::config::{AttentionChoice, Config, CriticKind};
use glance_core::env::{Env, Mode, run_episode};
use glance_core::metrics::{EpisodeMetrics, Evaluation};
use glance_core::perception::{Perception, Signs, Symbolic};
use glance_core::setup::{Preset, STREAM_AGENT, STREAM_EVAL, STREAM_WORLD, Setup, stream};
use glance_core::state;
use glance_core::trainer::{RunResult, train};
use glance_learn::{Learner, QTable};
use glance_world::{Action, Attention, Heading, Motor, SignValue, StepOutcome, World, builtin};

fn traffic(episodes: usize) -> Config {
    Config {
        critic: CriticKind::Traffic,
        episodes,
        eval_episodes: 20,
        ..Config::default()
    }
}

fn trained(config: Config) -> RunResult {
    train(&Setup::new(config).unwrap(), &|| {}).unwrap()
}

/// Distinct states the agent acted in while learning.
fn states_visited(q: &QTable) -> usize {
    (0..q.n_states()).filter(|&s| q.state_visits(s) > 0).count()
}

/// Learn and evaluate as the trainer does (same streams, same order), but
/// through the given perception and action space.
fn learn_with<P: Perception + Clone, A: ActionSpace>(
    setup: &Setup,
    perception: P,
    actions: A,
) -> (Vec<EpisodeMetrics>, Evaluation, QTable) {
    let cfg = &setup.config;
    let mut learner = setup
        .agent(perception.n_states(), actions.n_actions())
        .unwrap();
    let mut env = Env::new(
        &setup.world,
        perception.clone(),
        actions.clone(),
        &setup.critic,
        stream(cfg.seed, STREAM_WORLD),
    );
    let mut agent_rng = stream(cfg.seed, STREAM_AGENT);
    let mut episodes = Vec::new();
    for ep in 0..cfg.episodes {
        learner.begin_episode(ep, cfg.episodes);
        episodes.push(run_episode(
            &mut env,
            &mut learner,
            Mode::Learn,
            cfg.episode_steps,
            &mut agent_rng,
            &mut (),
        ));
    }
    let mut greedy = learner.clone();
    let mut env = Env::new(
        &setup.world,
        perception,
        actions,
        &setup.critic,
        stream(cfg.seed, STREAM_EVAL),
    );
    let mut unused = stream(cfg.seed, STREAM_EVAL + 1);
    let eval = Evaluation::of((0..cfg.eval_episodes).map(|_| {
        run_episode(
            &mut env,
            &mut greedy,
            Mode::Evaluate,
            cfg.episode_steps,
            &mut unused,
            &mut (),
        )
    }));
    (episodes, eval, learner.q().clone())
}

#[test]
fn k1_is_the_papers_state_action_space_and_gives_the_same_numbers() {
    let k1 = SetActions::new(Sight::cells(1).unwrap());
    let signs = Signs::new(Sight::Cells(1).digits());
    assert_eq!((signs.n_states(), k1.n_actions()), (192, 28));
    for s in 0..192 {
        assert_eq!(signs.format(s), state::format(s));
    }
    for a in Action::all() {
        assert_eq!(k1.name(a.index()), a.to_string());
        assert_eq!(k1.decode(a.index()), PaperActions.decode(a.index()));
    }
    for seed in [1, 2] {
        let config = Config {
            seed,
            ..traffic(300)
        };
        let setup = Setup::new(config.clone()).unwrap();
        let paper = train(&setup, &|| {}).unwrap();
        // The loop through the paper's perception and actions is the trainer's run…
        let (episodes, eval, q) = learn_with(&setup, Symbolic, PaperActions);
        assert_eq!(episodes, paper.episodes, "seed {seed}: the paper's loop");
        assert_eq!(eval, paper.eval, "seed {seed}: the paper's evaluation");
        assert!(q == paper.q, "seed {seed}: the paper's Q-table");
        // …and through one sign digit and sets of at most one cell, the same to the bit.
        let (episodes, eval, q) = learn_with(&setup, signs, k1.clone());
        assert_eq!(episodes, paper.episodes, "seed {seed}: learning");
        assert_eq!(eval, paper.eval, "seed {seed}: evaluation");
        assert!(q == paper.q, "seed {seed}: the Q-tables differ");
        // A configuration that asks for k = 1 runs the paper's preset.
        let asked = Config {
            attention_cells: 1,
            ..config
        };
        assert_eq!(Setup::new(asked).unwrap().preset(), Preset::Paper);
    }
}

#[test]
fn states_and_actions_round_trip_for_every_k_and_the_oracle() {
    let choices = [1, 7, 22, 42, 57, 63, 64];
    let mut sights: Vec<Sight> = (0..=6).map(|k| Sight::cells(k).unwrap()).collect();
    sights.push(Sight::Oracle);
    let actions: Vec<SetActions> = sights.iter().map(|s| SetActions::new(*s)).collect();
    for (i, (sight, acts)) in sights.iter().zip(&actions).enumerate() {
        let digits = sight.digits();
        let signs = Signs::new(digits);
        assert_eq!(signs.n_states(), 64 * 3usize.pow(digits as u32));
        if i <= 6 {
            assert_eq!(acts.n_choices(), choices[i], "{}", sight.name());
        }
        assert_eq!(Sight::parse(&sight.name()).unwrap(), *sight);
        for st in 0..signs.n_states() {
            let code = signs.format(st);
            assert_eq!(code.len(), 6 + digits);
            assert_eq!(signs.parse(&code), Some(st), "{code}");
        }
        let mut names: Vec<String> = (0..acts.n_actions()).map(|a| acts.name(a)).collect();
        for (a, name) in names.iter().enumerate() {
            assert_eq!(acts.parse(name), Some(a), "{name}");
        }
        names.sort();
        names.dedup();
        assert_eq!(names.len(), acts.n_actions(), "names are distinct");
    }
    let k2 = &actions[2];
    let a = k2.parse("F+FR+F").unwrap();
    assert_eq!(k2.parse("F+F+FR"), Some(a), "any order");
    assert_eq!(k2.name(a), "F+FR+F", "printed in field-of-view order");
    assert_eq!(k2.decode(a).0, Motor::F);
    assert_eq!(k2.parse("F+FR+FR"), None, "a location twice");
    assert_eq!(k2.parse("F+FL+FR+F"), None, "three cells at k = 2");
    assert_eq!(actions[1].parse("N+FR+F"), None);
    assert_eq!(actions[0].name(3), "N+N");
    assert_eq!(actions[7].name(0), "F");
    assert_eq!(actions[7].parse("F+FR"), None, "the oracle does not choose");
    let s2 = Signs::new(2);
    assert_eq!(s2.parse("10100029"), s2.parse("10100029"));
    assert_eq!(s2.parse("1010002"), None, "k = 2 states have eight digits");
    assert_eq!(s2.parse("10100024"), None);
}

/// Map `a` without light flips: one cell before the cross heading north, the
/// light governing it is at `FR`.
#[test]
fn attended_signs_fill_the_digits_in_field_of_view_order() {
    let world = World::new(builtin("a").unwrap().unwrap(), 0.0);
    let mut ws = world.initial_state();
    world.place(&mut ws, world.pose_id((5, 4), Heading::N).unwrap());
    world.set_light(&mut ws, (3, 5), SignValue::Red);
    let k2 = SetActions::new(Sight::cells(2).unwrap());
    let set = |names: &str| {
        let a = k2.parse(&format!("N+{names}")).unwrap();
        k2.decode(a).1
    };
    let seen = |digits: usize, ws: &glance_world::WorldState, look: Look| {
        let mut signs = Signs::new(digits);
        let s = signs.perceive(&world, ws, look);
        signs.format(s)
    };
    assert_eq!(seen(2, &ws, set("FR")), "10100029");
    assert_eq!(
        seen(2, &ws, set("FL+FR")),
        "10100092",
        "FL has no sign: 9 first"
    );
    assert_eq!(seen(2, &ws, set("FR+F")), "10100029");
    assert_eq!(seen(2, &ws, set("N")), "10100099");
    let oracle = SetActions::new(Sight::Oracle);
    assert_eq!(
        seen(Sight::Oracle.digits(), &ws, oracle.first_look()),
        "101000992999"
    );
    world.set_light(&mut ws, (3, 5), SignValue::Green);
    assert_eq!(seen(2, &ws, set("FL+FR")), "10100093");
    // The attention reward is paid per attended cell; the oracle pays nothing.
    let ok = StepOutcome::default();
    let k3 = Setup::new(Config {
        attention_cells: 3,
        ..traffic(1)
    })
    .unwrap();
    let three = Look::parse(["FL", "FF", "FR"]).unwrap();
    let r = k3.critic.reward(0, Motor::N, three, ok);
    assert!((r - (-0.5 - 3.0 * 0.05)).abs() < 1e-12, "{r}");
    let oracle_setup = Setup::new(Config {
        attention: AttentionChoice::Oracle,
        ..traffic(1)
    })
    .unwrap();
    assert_eq!(oracle_setup.critic.reward(0, Motor::F, Look::ALL, ok), 1.0);
}

#[test]
fn attending_six_cells_visits_more_states_than_attending_one() {
    for seed in 1..=3 {
        let config = Config {
            seed,
            ..traffic(300)
        };
        let one = states_visited(
            &trained(Config {
                attention_cells: 1,
                ..config.clone()
            })
            .q,
        );
        let six = states_visited(
            &trained(Config {
                attention_cells: 6,
                ..config
            })
            .q,
        );
        // Stated margin: at least 1.5 times as many distinct states.
        assert!(
            2 * six >= 3 * one,
            "seed {seed}: k = 6 visited {six}, k = 1 {one}"
        );
    }
}

#[test]
fn k0_is_the_always_n_baseline() {
    let config = traffic(300);
    let blind = Config {
        attention: AttentionChoice::Fixed(Attention::NULL),
        ..config.clone()
    };
    let baseline = trained(blind);
    let k0 = trained(Config {
        attention_cells: 0,
        ..config
    });
    assert_eq!(k0.episodes, baseline.episodes);
    assert_eq!(k0.eval, baseline.eval);
}
