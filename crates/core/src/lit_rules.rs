//! Rules for every lit junction of a map (issue 12, item 7;
//! `docs/maps-and-rules.md`, "Derived rules"): what `glance rules --derive MAP`
//! writes.
//!
//! Table 2 names the approach to a cross only. This module reads a map's
//! geometry and lists every **situation** an agent can be in on it: a pose it
//! can reach and what it read there (nothing, or one light's colour at one
//! location). For each situation it works out the augmented actions that the
//! situation **allows**, generalising Table 2 from the cross to every junction
//! with a light:
//!
//! - a move whose lights the agent knows are green (or that enters no light)
//!   is safe; when some legal move is safe, the situation allows the safe moves
//!   ("one cell before, green: go", and everywhere away from lights);
//! - when no legal move is safe (the agent is one cell before a lit junction and
//!   read red, or read nothing), it allows only stopping (`N`) while looking at a
//!   light that tells the colour ("stop at red, keep looking", "not looked: stop
//!   and look"); if no visible light tells it, every legal move (waiting would
//!   not help);
//! - a move allows only the looks that the pose it lands on needs, when that
//!   pose is one where the agent would have to stop and look ("two cells
//!   before: look at the light"); any attention otherwise.
//!
//! A situation's **role** says where it is: one cell before a lit junction
//! (some legal move enters a light's approach), in a lit junction (its pose is
//! the governed entry itself), two cells before one (a move lands where it
//! would have to look), or elsewhere. A state code is **lit** when one of its
//! situations is not elsewhere. A lit code gets a rule when one action is
//! allowed in *every* situation of the map with that code; otherwise it is
//! **aliased** and left unruled, with where its situations are. Table 2's rows
//! are always kept as they are; a Table 2 code that this map contradicts is
//! listed too.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use glance_world::{
    Action, Attention, Heading, Location, Map, Motor, Pos, PoseId, SignValue, Tile, World,
    WorldState, step,
};

use crate::critic::{Rule, table2};
use crate::state::{self, SignDigit};

/// A set of augmented actions: bit [`Action::index`] is set when allowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Actions(pub u32);

/// Every attention, as 7 bits in the paper's order `FL FF FR L F R N`.
const ANY_LOOK: u8 = 0x7f;

impl Actions {
    /// No action.
    pub const NONE: Actions = Actions(0);
    /// All 28 actions.
    pub const ALL: Actions = Actions((1 << Action::COUNT) - 1);

    /// `motor` with each attention whose bit is set in `looks`.
    fn motor_with(motor: Motor, looks: u8) -> Actions {
        Actions(u32::from(looks & ANY_LOOK) << (motor as usize * Attention::COUNT))
    }

    /// Whether `a` is in the set.
    pub fn contains(self, a: Action) -> bool {
        self.0 >> a.index() & 1 == 1
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The actions in both sets.
    pub fn and(self, other: Actions) -> Actions {
        Actions(self.0 & other.0)
    }

    /// The attentions allowed with `motor`, as 7 bits.
    fn looks(self, motor: Motor) -> u8 {
        (self.0 >> (motor as usize * Attention::COUNT)) as u8 & ANY_LOOK
    }

    /// The action a rule names out of the set: the first motor of `F TR TL N`
    /// that the set allows, with no attention if allowed (it costs nothing),
    /// else the first look of `FR FF FL R F L`.
    pub fn preferred(self) -> Option<Action> {
        const LOOKS: [Attention; 7] = [
            Attention::NULL,
            Attention(Some(Location::FR)),
            Attention(Some(Location::FF)),
            Attention(Some(Location::FL)),
            Attention(Some(Location::R)),
            Attention(Some(Location::F)),
            Attention(Some(Location::L)),
        ];
        Motor::ALL.iter().find_map(|&motor| {
            LOOKS
                .iter()
                .map(|&attention| Action { motor, attention })
                .find(|a| self.contains(*a))
        })
    }

    /// The set as a person reads it: `N+FR`, `F+any or TL+any`, `nothing`.
    pub fn describe(self) -> String {
        let parts: Vec<String> = Motor::ALL
            .iter()
            .filter_map(|&m| {
                let looks = self.looks(m);
                if looks == 0 {
                    None
                } else if looks == ANY_LOOK {
                    Some(format!("{m}+any"))
                } else {
                    let names: Vec<&str> = (0..Attention::COUNT)
                        .filter(|i| looks >> i & 1 == 1)
                        .filter_map(Attention::from_index)
                        .map(|a| a.name())
                        .collect();
                    Some(format!("{m}+{}", names.join("|")))
                }
            })
            .collect();
        if parts.is_empty() {
            "nothing".to_string()
        } else {
            parts.join(" or ")
        }
    }
}

/// Where a situation is, with respect to the map's lights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// Some legal move enters a junction through an approach with a light.
    OneBefore,
    /// The pose is itself a lit approach's entry: inside the junction.
    InJunction,
    /// A legal move lands one cell before a lit junction without a safe move there.
    TwoBefore,
    /// None of these: no light matters here.
    Elsewhere,
}

impl Role {
    /// The role in words.
    pub fn name(self) -> &'static str {
        match self {
            Role::OneBefore => "one cell before a lit junction",
            Role::InJunction => "in a lit junction",
            Role::TwoBefore => "two cells before a lit junction",
            Role::Elsewhere => "with no lit junction ahead",
        }
    }
}

/// One situation of a map: a reachable pose and what the agent read there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Situation {
    /// The cell (row, column), 0-based.
    pub cell: Pos,
    /// The heading.
    pub heading: Heading,
    /// The location attended and the colour read there, or nothing read.
    pub seen: Option<(Location, SignValue)>,
    /// Where the situation is.
    pub role: Role,
    /// The actions this situation allows.
    pub allows: Actions,
    /// Its seven-digit state code (index).
    pub state: usize,
}

impl Situation {
    /// Where it is and what was read, for people: `row 4, column 2, heading S,
    /// red at FR` (1-based rows and columns, as the map messages count).
    pub fn place(&self) -> String {
        let seen = match self.seen {
            None => "nothing read".to_string(),
            Some((loc, SignValue::Red)) => format!("red at {}", loc.name()),
            Some((loc, SignValue::Green)) => format!("green at {}", loc.name()),
        };
        format!(
            "row {}, column {}, heading {}, {seen}",
            self.cell.0 + 1,
            self.cell.1 + 1,
            self.heading
        )
    }
}

/// A rule derived for a lit code, with the situations it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct Derived {
    /// The rule (label `dN`; reward 3 for a look or a stop at red, 2 for
    /// driving on, 1 for a stop where nothing was read).
    pub rule: Rule,
    /// The actions every situation of the code allows.
    pub allowed: Actions,
    /// The code's situations on this map.
    pub situations: Vec<Situation>,
}

/// A lit code whose situations call for different actions: left unruled.
#[derive(Clone, Debug, PartialEq)]
pub struct Aliased {
    /// The state code (index).
    pub state: usize,
    /// The situations grouped by what they allow, in order of first occurrence.
    pub groups: Vec<(Actions, Vec<Situation>)>,
}

/// A Table 2 row whose code this map produces at a lit junction but whose
/// action some situation of the map does not allow. The row is kept.
#[derive(Clone, Debug, PartialEq)]
pub struct Contradicted {
    /// Table 2's rule.
    pub rule: Rule,
    /// The situations of its code that do not allow its action.
    pub against: Vec<Situation>,
}

/// Everything derived for one map.
#[derive(Clone, Debug, PartialEq)]
pub struct Derivation {
    /// Table 2's rows, kept first and unchanged.
    pub table2: Vec<Rule>,
    /// One rule per lit code (other than Table 2's) that every situation agrees on.
    pub derived: Vec<Derived>,
    /// The lit codes left unruled.
    pub aliased: Vec<Aliased>,
    /// Table 2 rows the map contradicts at a lit junction (kept all the same).
    pub contradicted: Vec<Contradicted>,
    /// Reachable situations on the map.
    pub situations: usize,
}

/// A map the derivation cannot handle.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct DeriveError(pub String);

/// The other colour.
fn other(c: SignValue) -> SignValue {
    match c {
        SignValue::Red => SignValue::Green,
        SignValue::Green => SignValue::Red,
    }
}

/// One legal move of a pose: the motor, where it lands, the lights it enters.
struct Move {
    motor: Motor,
    to: PoseId,
    lights: Vec<Pos>,
}

/// The map's geometry, as the derivation asks it.
struct Geometry<'a> {
    map: &'a Map,
    world: &'a World,
    /// A state to place the agent in and set lights on.
    scratch: WorldState,
}

impl Geometry<'_> {
    /// The light governing entry into `cell` with heading `h`, if any.
    fn light_of(&self, cell: Pos, h: Heading) -> Option<Pos> {
        let light = step(step(cell, h.forward(), 1), h.right(), 1);
        (self.map.tile(light) == Tile::Light
            && self.map.governed_by(light).first() == Some(&(cell, h)))
        .then_some(light)
    }

    /// The legal moves of `pose`.
    fn moves(&self, pose: PoseId) -> Vec<Move> {
        let (pos, h) = self.world.pose(pose);
        [Motor::F, Motor::TR, Motor::TL]
            .into_iter()
            .filter_map(|motor| {
                let landing = self.map.landing(pos, h, motor)?;
                let to = self.world.pose_id(landing.pose.0, landing.pose.1)?;
                let lights = landing
                    .entered
                    .iter()
                    .filter_map(|&(cell, hd)| self.light_of(cell, hd))
                    .collect();
                Some(Move { motor, to, lights })
            })
            .collect()
    }

    /// The lights `pose` sees facing it: (location, light cell).
    fn visible(&mut self, pose: PoseId) -> Vec<(Location, Pos)> {
        self.world.place(&mut self.scratch, pose);
        Location::ALL
            .iter()
            .filter(|&&loc| self.world.sign(&self.scratch, loc).is_some())
            .map(|&loc| (loc, self.world.cell_at(pose, loc)))
            .collect()
    }

    /// The colour of `light` when `seen` shows `colour`: known when the two
    /// belong to one intersection's phase, `None` when they are independent.
    fn colour_given(&mut self, seen: Pos, colour: SignValue, light: Pos) -> Option<SignValue> {
        let w = self.world;
        w.set_light(&mut self.scratch, seen, colour);
        let v = w.light_value_at(&self.scratch, light)?;
        w.set_light(&mut self.scratch, seen, other(colour));
        let flipped = w.light_value_at(&self.scratch, light)?;
        (v != flipped).then_some(v)
    }
}

/// Derive the rules of `map` (see the module's documentation). Refuses a map
/// with road users: its states are not the paper's seven digits.
pub fn derive(map: &Map) -> Result<Derivation, DeriveError> {
    let world = World::new(map.clone(), 0.1);
    if world.has_road_users() {
        return Err(DeriveError(format!(
            "map {:?} has road users (cars or pedestrians): its states are not the paper's seven digits, and rules/road-users.toml is its rules file",
            map.name
        )));
    }
    let mut g = Geometry {
        map,
        world: &world,
        scratch: world.initial_state(),
    };
    let poses = reachable(&g);
    let moves: BTreeMap<PoseId, Vec<Move>> = poses.iter().map(|&p| (p, g.moves(p))).collect();
    let visible: BTreeMap<PoseId, Vec<(Location, Pos)>> =
        poses.iter().map(|&p| (p, g.visible(p))).collect();

    // What each situation allows, given the looks needed on arrival.
    let mut situations = Vec::new();
    let mut arrive: BTreeMap<PoseId, u8> = BTreeMap::new();
    for &p in &poses {
        let (looks, _) = allows(&mut g, &moves[&p], &visible[&p], None, &BTreeMap::new());
        if let Some(l) = looks {
            arrive.insert(p, l);
        }
    }
    for &p in &poses {
        let (cell, heading) = world.pose(p);
        let mut seens = vec![None];
        for &(loc, _) in &visible[&p] {
            seens.push(Some((loc, SignValue::Red)));
            seens.push(Some((loc, SignValue::Green)));
        }
        let role = if moves[&p].iter().any(|m| !m.lights.is_empty()) {
            Role::OneBefore
        } else if g.light_of(cell, heading).is_some() {
            Role::InJunction
        } else if moves[&p].iter().any(|m| arrive.contains_key(&m.to)) {
            Role::TwoBefore
        } else {
            Role::Elsewhere
        };
        for seen in seens {
            let (_, allowed) = allows(&mut g, &moves[&p], &visible[&p], seen, &arrive);
            let digit = SignDigit::of(seen.map(|(_, c)| c));
            situations.push(Situation {
                cell,
                heading,
                seen,
                role,
                allows: allowed,
                state: state::encode(world.occupancy(p), digit),
            });
        }
    }
    let total = situations.len();
    let mut by_code: BTreeMap<usize, Vec<Situation>> = BTreeMap::new();
    for s in situations {
        by_code.entry(s.state).or_default().push(s);
    }
    let table2 = table2();
    let mut derived = Vec::new();
    let mut aliased = Vec::new();
    let mut contradicted = Vec::new();
    for (code, sits) in by_code {
        if sits.iter().all(|s| s.role == Role::Elsewhere) {
            continue;
        }
        let allowed = sits.iter().fold(Actions::ALL, |a, s| a.and(s.allows));
        if let Some(rule) = table2.iter().find(|r| r.state == code) {
            let against: Vec<Situation> = sits
                .into_iter()
                .filter(|s| !s.allows.contains(rule.action))
                .collect();
            if !against.is_empty() {
                contradicted.push(Contradicted {
                    rule: rule.clone(),
                    against,
                });
            }
            continue;
        }
        match allowed.preferred() {
            Some(action) => {
                let label = format!("d{}", derived.len() + 1);
                derived.push(Derived {
                    rule: Rule {
                        label,
                        state: code,
                        action,
                        reward: reward(code, action),
                        comment: comment(&sits, action),
                    },
                    allowed,
                    situations: sits,
                });
            }
            None => {
                let mut groups: Vec<(Actions, Vec<Situation>)> = Vec::new();
                for s in sits {
                    match groups.iter_mut().find(|(a, _)| *a == s.allows) {
                        Some((_, v)) => v.push(s),
                        None => groups.push((s.allows, vec![s])),
                    }
                }
                aliased.push(Aliased {
                    state: code,
                    groups,
                });
            }
        }
    }
    Ok(Derivation {
        table2,
        derived,
        aliased,
        contradicted,
        situations: total,
    })
}

/// A derived rule's reward, Table 2's pattern: 3 for a look or a stop at a
/// light read red, 2 for driving on; and 1 for stopping where nothing was read
/// ("not looked: stop and look"). The agent can make that code itself, by
/// looking away while it waits (a wrong action, `wrong_rule_reward` −1), so the
/// cycle "look away, stop and look" must not pay: at 3 it paid for waiting at a
/// green light forever (on map a rule 3 went unmatched on 4 of 10 seeds, which
/// never entered the light); at 0 the rule paid no more than the default and
/// turning past an unseen light won on 2 of 10 seeds of map d (7 red lights);
/// at 1 the cycle earns nothing and both are gone (docs/findings.md, 2026-12-24).
fn reward(code: usize, action: Action) -> f64 {
    let read = SignDigit::from_packed(code >> 6) != SignDigit::None;
    match (action.motor, action.attention.0) {
        (Motor::N, _) if !read => 1.0,
        (Motor::N, _) | (_, Some(_)) => 3.0,
        _ => 2.0,
    }
}

/// Every pose an episode can reach: the start poses and what legal moves lead to.
fn reachable(g: &Geometry<'_>) -> Vec<PoseId> {
    let mut seen = std::collections::BTreeSet::new();
    let mut stack: Vec<PoseId> = g.world.start_poses().to_vec();
    while let Some(p) = stack.pop() {
        if seen.insert(p) {
            stack.extend(g.moves(p).into_iter().map(|m| m.to));
        }
    }
    seen.into_iter().collect()
}

/// What a situation allows: its pose's legal `moves` and `visible` lights,
/// what it read (`seen`), and `arrive`, the looks each pose needs on arrival.
/// Also returns the looks this pose needs when nothing was read (`Some` when
/// it must stop and look).
fn allows(
    g: &mut Geometry<'_>,
    moves: &[Move],
    visible: &[(Location, Pos)],
    seen: Option<(Location, SignValue)>,
    arrive: &BTreeMap<PoseId, u8>,
) -> (Option<u8>, Actions) {
    let seen_light = seen.and_then(|(loc, c)| {
        visible
            .iter()
            .find(|(l, _)| *l == loc)
            .map(|&(_, cell)| (cell, c))
    });
    let mut safe = Vec::new();
    for m in moves {
        let all_green = m.lights.iter().all(|&li| {
            seen_light
                .is_some_and(|(cell, c)| g.colour_given(cell, c, li) == Some(SignValue::Green))
        });
        if all_green {
            safe.push(m);
        }
    }
    let go = |ms: &[&Move]| {
        ms.iter().fold(Actions::NONE, |a, m| {
            let looks = arrive.get(&m.to).copied().unwrap_or(ANY_LOOK);
            Actions(a.0 | Actions::motor_with(m.motor, looks).0)
        })
    };
    if !safe.is_empty() {
        return (None, go(&safe));
    }
    // Nothing is known safe: look at a light that tells the colour of one entered.
    let mut looks = 0u8;
    for &(loc, cell) in visible {
        let tells = moves
            .iter()
            .flat_map(|m| m.lights.iter())
            .any(|&li| g.colour_given(cell, SignValue::Green, li).is_some());
        if tells {
            looks |= 1 << Attention(Some(loc)).index();
        }
    }
    if looks != 0 {
        (Some(looks), Actions::motor_with(Motor::N, looks))
    } else {
        let all: Vec<&Move> = moves.iter().collect();
        (None, go(&all))
    }
}

/// A derived rule's comment: where its code is and what the action does.
fn comment(sits: &[Situation], action: Action) -> String {
    let mut roles: Vec<Role> = sits
        .iter()
        .map(|s| s.role)
        .filter(|r| *r != Role::Elsewhere)
        .collect();
    roles.sort();
    roles.dedup();
    let roles: Vec<&str> = roles.into_iter().map(Role::name).collect();
    let digit = match sits.first().and_then(|s| s.seen) {
        None => "nothing read",
        Some((_, SignValue::Red)) => "red",
        Some((_, SignValue::Green)) => "green",
    };
    let motor = match action.motor {
        Motor::N => "stop".to_string(),
        m => format!("go {m}"),
    };
    let look = match action.attention.0 {
        None => "no attention".to_string(),
        Some(loc) => format!("look at {}", loc.name()),
    };
    format!("{}, {digit}: {motor}, {look}", roles.join(" / "))
}

/// At most this many places are listed per code in a rules file's comments.
const PLACES_SHOWN: usize = 6;

/// `situations`' places, the first few and how many more.
fn places(situations: &[Situation]) -> String {
    let mut out: Vec<String> = situations
        .iter()
        .take(PLACES_SHOWN)
        .map(Situation::place)
        .collect();
    if situations.len() > PLACES_SHOWN {
        out.push(format!("and {} more", situations.len() - PLACES_SHOWN));
    }
    out.join("; ")
}

/// A TOML basic string.
fn quoted(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// One `[[rule]]` table.
fn rule_table(out: &mut String, r: &Rule) {
    let _ = writeln!(out, "[[rule]]");
    let _ = writeln!(out, "label = {}", quoted(&r.label));
    let _ = writeln!(out, "state = \"{}\"", state::format(r.state));
    let _ = writeln!(out, "action = \"{}\"", r.action.motor);
    let _ = writeln!(out, "attention = \"{}\"", r.action.attention);
    let _ = writeln!(out, "reward = {}", r.reward);
    let _ = writeln!(out, "comment = {}", quoted(&r.comment));
    out.push('\n');
}

/// One line of a comment: no line breaks inside.
fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

impl Derivation {
    /// The aliased codes, as the paper prints them.
    pub fn aliased_codes(&self) -> Vec<String> {
        self.aliased
            .iter()
            .map(|a| state::format(a.state))
            .collect()
    }

    /// Every rule of the file: Table 2's, then the derived ones.
    pub fn rules(&self) -> Vec<Rule> {
        self.table2
            .iter()
            .cloned()
            .chain(self.derived.iter().map(|d| d.rule.clone()))
            .collect()
    }

    /// The aliased codes, one line each with where their situations are and
    /// what each group allows (for a person; also the rules file's comments).
    pub fn aliased_lines(&self) -> Vec<String> {
        self.aliased
            .iter()
            .map(|a| {
                let groups: Vec<String> = a
                    .groups
                    .iter()
                    .map(|(allowed, sits)| {
                        let mut roles: Vec<&str> = sits.iter().map(|s| s.role.name()).collect();
                        roles.dedup();
                        format!(
                            "{} → {} at {}",
                            roles.join(" / "),
                            allowed.describe(),
                            places(sits)
                        )
                    })
                    .collect();
                format!("{}: {}", state::format(a.state), groups.join(" | "))
            })
            .collect()
    }

    /// The Table 2 rows this map contradicts, one line each.
    pub fn contradicted_lines(&self) -> Vec<String> {
        self.contradicted
            .iter()
            .map(|c| {
                format!(
                    "{} ({} → {}) is not allowed at {}",
                    state::format(c.rule.state),
                    c.rule.label,
                    c.rule.action,
                    places(&c.against)
                )
            })
            .collect()
    }

    /// The rules file: Table 2's rows, the derived rules (each with where its
    /// code occurs), and the aliased codes as comments. `map` names the map as
    /// the command was given it.
    pub fn to_toml(&self, map: &str) -> String {
        let mut out = String::new();
        let map = one_line(map);
        let _ = writeln!(
            out,
            "# Rules for every lit junction of map {map}, derived by `glance rules --derive {map}`"
        );
        let _ = writeln!(
            out,
            "# (docs/maps-and-rules.md, \"Derived rules\"): Table 2's rows as in rules/table2.toml, then"
        );
        let _ = writeln!(
            out,
            "# one rule per state code that the map's lit junctions produce and that calls for the same"
        );
        let _ = writeln!(
            out,
            "# action wherever it occurs on this map ({} situations).",
            self.situations
        );
        let _ = writeln!(out, "#");
        if self.aliased.is_empty() {
            let _ = writeln!(out, "# Aliased lit codes (left unruled): none.");
        } else {
            let _ = writeln!(
                out,
                "# Aliased lit codes, left unruled (their situations call for different actions):"
            );
            for line in self.aliased_lines() {
                let _ = writeln!(out, "#   {}", one_line(&line));
            }
        }
        if !self.contradicted.is_empty() {
            let _ = writeln!(
                out,
                "# Table 2 rows this map contradicts at a lit junction (kept all the same):"
            );
            for line in self.contradicted_lines() {
                let _ = writeln!(out, "#   {}", one_line(&line));
            }
        }
        out.push('\n');
        for r in &self.table2 {
            rule_table(&mut out, r);
        }
        for d in &self.derived {
            let _ = writeln!(
                out,
                "# {} → allowed {}; at {}",
                state::format(d.rule.state),
                d.allowed.describe(),
                one_line(&places(&d.situations))
            );
            rule_table(&mut out, &d.rule);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critic::parse_rules;

    fn map(grid: &str) -> Map {
        Map::parse(
            "t.toml",
            &format!("name = \"t\"\ndescription = \"test\"\ngrid = \"\"\"\n{grid}\"\"\"\n"),
        )
        .unwrap()
    }

    /// Two three-ways of one shape (arms ahead and left, approached heading S
    /// at row 5, column 2 and heading N at row 5, column 8): the first
    /// approach has a light; the second has one only when `both`.
    fn two_three_ways(both: bool) -> Map {
        let corner = if both { 'T' } else { '#' };
        map(&format!(
            "#########\n#.......#\n#.#####.#\n#.#####.{corner}\n#.......#\nT.#####.#\n#.#####.#\n#.......#\n#########\n"
        ))
    }

    fn rule<'a>(d: &'a Derivation, code: &str) -> Option<&'a Rule> {
        d.derived
            .iter()
            .map(|d| &d.rule)
            .find(|r| r.state == state::parse(code).unwrap())
    }

    #[test]
    fn a_lit_and_an_unlit_three_way_of_one_shape_alias_one_code() {
        let d = derive(&two_three_ways(false)).unwrap();
        assert_eq!(
            d.aliased_codes(),
            vec!["1010019"],
            "{:#?}",
            d.aliased_lines()
        );
        let lines = d.aliased_lines();
        assert!(
            lines[0].contains("row 4, column 2, heading S")
                && lines[0].contains("row 6, column 8, heading N"),
            "{lines:?}"
        );
        assert!(lines[0].contains("N+FR"), "{lines:?}");
        assert!(rule(&d, "1010019").is_none());
        // The codes only the lit approach produces are ruled.
        assert_eq!(rule(&d, "1010012").unwrap().action.to_string(), "N+FR");
        assert_eq!(rule(&d, "1010013").unwrap().action.to_string(), "F+N");
        assert_eq!(rule(&d, "0011019").unwrap().action.to_string(), "F+FR");
        assert!(d.contradicted.is_empty(), "{:?}", d.contradicted_lines());
        // The file is a rules file, Table 2's rows first.
        let text = d.to_toml("t.toml");
        let rules = parse_rules("derived.toml", &text).unwrap();
        assert_eq!(rules[..4], table2()[..]);
        assert_eq!(rules.len(), 4 + d.derived.len());
        assert!(text.contains("#   1010019: "), "{text}");
    }

    #[test]
    fn lighting_the_other_approach_too_rules_the_code() {
        let d = derive(&two_three_ways(true)).unwrap();
        assert!(d.aliased.is_empty(), "{:?}", d.aliased_lines());
        let r = rule(&d, "1010019").unwrap();
        assert_eq!((r.action.to_string(), r.reward), ("N+FR".to_string(), 1.0));
        assert_eq!(rule(&d, "1010012").unwrap().reward, 3.0);
        assert_eq!(rule(&d, "1010013").unwrap().reward, 2.0);
        assert_eq!(rule(&d, "0011019").unwrap().reward, 3.0);
        assert!(
            d.to_toml("t")
                .contains("# Aliased lit codes (left unruled): none.")
        );
    }

    #[test]
    fn the_paper_maps_add_stop_and_look_before_a_cross() {
        for name in ["a", "b", "c", "d"] {
            let d = derive(&glance_world::builtin(name).unwrap().unwrap()).unwrap();
            assert!(d.aliased.is_empty(), "map {name}: {:?}", d.aliased_lines());
            assert!(
                d.contradicted.is_empty(),
                "map {name}: {:?}",
                d.contradicted_lines()
            );
            // One cell before a cross without having looked: the solver's N+FR.
            let r = rule(&d, "1010009").unwrap();
            assert_eq!(r.action.to_string(), "N+FR", "map {name}");
        }
    }

    #[test]
    fn a_map_with_road_users_is_refused() {
        let e = derive(&glance_world::builtin("e").unwrap().unwrap()).unwrap_err();
        assert!(e.0.contains("road users"), "{e}");
    }

    #[test]
    fn action_sets_prefer_going_forward_without_attention() {
        let any_f = Actions::motor_with(Motor::F, ANY_LOOK);
        assert_eq!(any_f.preferred().unwrap().to_string(), "F+N");
        let fr = 1 << Attention(Some(Location::FR)).index();
        let look = Actions::motor_with(Motor::N, fr);
        assert_eq!(look.preferred().unwrap().to_string(), "N+FR");
        assert_eq!(look.describe(), "N+FR");
        assert_eq!(
            Actions(any_f.0 | Actions::motor_with(Motor::TL, ANY_LOOK).0).describe(),
            "F+any or TL+any"
        );
        assert_eq!(any_f.and(look), Actions::NONE);
        assert_eq!(Actions::NONE.preferred(), None);
    }
}
