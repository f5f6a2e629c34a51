//! Perceptual aliasing: the agent states that stand for more than one world
//! situation (a light red or green when the agent did not look at it), how
//! often each occurs under the greedy policy, and which attention would have
//! told them apart.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use glance_core::perception::road::content_digit;
use glance_core::replay::greedy_episodes;
use glance_core::setup::Setup;
use glance_core::state::SignDigit;
use glance_learn::QTable;
use glance_world::{Location, World, WorldState};

use crate::Result;

/// The sign digits of all six locations as the world is: what an agent without
/// the bottleneck would see (FL FF FR L F R; 9 where no sign faces it). On a
/// map with road users, the content digits: 2 red, 3 green, 4 a car, 5 a
/// pedestrian, 9 nothing.
pub fn situation(world: &World, ws: &WorldState) -> String {
    if world.has_road_users() {
        return Location::ALL
            .iter()
            .map(|&loc| content_digit(world.content(ws, loc)) as char)
            .collect();
    }
    Location::ALL
        .iter()
        .map(|&loc| SignDigit::of(world.sign(ws, loc)).digit())
        .collect()
}

/// One aliased state.
#[derive(Clone, Debug, PartialEq)]
pub struct Aliased {
    pub state: usize,
    /// Steps spent in it.
    pub occurrences: u64,
    /// The world situations behind it (six sign digits), with how often each occurred.
    pub situations: Vec<(String, u64)>,
    /// The locations whose sign differs between those situations: attending
    /// one of them would have told the situations apart.
    pub tells_apart: Vec<Location>,
}

/// Run `episodes` greedy episodes of `q` on the evaluation stream and collect
/// every state that more than one situation maps to, most frequent first.
pub fn aliasing(setup: &Setup, q: &QTable, episodes: usize) -> Result<Vec<Aliased>> {
    use glance_core::limits::{MAX_ALIASING_EPISODES, MAX_RECORDED_STEPS, count};
    count("--episodes", episodes, MAX_ALIASING_EPISODES)?;
    let steps = episodes.saturating_mul(setup.config.episode_steps);
    if steps > MAX_RECORDED_STEPS {
        crate::bail!(
            "--episodes {episodes}: {episodes} episodes of {} steps are {steps} steps, more than the {MAX_RECORDED_STEPS} an aliasing table observes (see docs/limits.md); ask for fewer episodes",
            setup.config.episode_steps
        );
    }
    let world = &setup.world;
    let mut seen: BTreeMap<usize, BTreeMap<String, u64>> = BTreeMap::new();
    for ep in greedy_episodes(setup, q, episodes)? {
        for r in &ep.steps {
            *seen
                .entry(r.state)
                .or_default()
                .entry(situation(world, &r.before))
                .or_default() += 1;
        }
    }
    let mut out: Vec<Aliased> = seen
        .into_iter()
        .filter(|(_, sits)| sits.len() > 1)
        .map(|(state, sits)| {
            let situations: Vec<(String, u64)> = sits.into_iter().collect();
            let tells_apart = Location::ALL
                .iter()
                .enumerate()
                .filter(|(i, _)| {
                    let first = situations[0].0.as_bytes()[*i];
                    situations.iter().any(|(s, _)| s.as_bytes()[*i] != first)
                })
                .map(|(_, l)| *l)
                .collect();
            Aliased {
                state,
                occurrences: situations.iter().map(|(_, n)| n).sum(),
                situations,
                tells_apart,
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.occurrences
            .cmp(&a.occurrences)
            .then(a.state.cmp(&b.state))
    });
    Ok(out)
}

/// Location names separated by spaces, or `none`.
pub fn names(locs: &[Location]) -> String {
    if locs.is_empty() {
        "none".into()
    } else {
        locs.iter().map(|l| l.name()).collect::<Vec<_>>().join(" ")
    }
}

/// `aliasing.csv`: one row per (aliased state, situation).
pub fn csv(setup: &Setup, rows: &[Aliased]) -> String {
    let mut out = String::from("state,state_steps,situation,situation_steps,tells_apart\n");
    for r in rows {
        for (s, n) in &r.situations {
            let _ = writeln!(
                out,
                "{},{},{s},{n},{}",
                setup.format_state(r.state),
                r.occurrences,
                names(&r.tells_apart)
            );
        }
    }
    out
}
