//! Augmented actions (eq. 4): a motor action m and an attention b.
//!
//! Attention is a [`Look`]: the set of field-of-view cells whose detail is
//! processed in the next percept (SPEC §3 timing). The paper's agent attends
//! at most one cell ([`PaperActions`], 4 × 7 = 28 actions); the bottleneck
//! experiment lets it attend any set of at most k cells, or gives it every
//! sign for free (the oracle) ([`SetActions`]). Every action index of every
//! action space is decoded here and nowhere else.

use glance_world::{Action, Attention, Location, Motor};

/// The most cells an agent can attend: its whole field of view.
pub const MAX_K: usize = 6;

/// A set of field-of-view locations, bit `i` for [`Location::ALL`]`[i]`
/// (`FL` bit 0 … `R` bit 5). The empty set is the paper's Null attention.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Look(pub u8);

impl Look {
    /// Nothing attended.
    pub const NONE: Look = Look(0);
    /// Every cell of the field of view.
    pub const ALL: Look = Look(0b11_1111);

    /// The set holding one location.
    pub const fn of(loc: Location) -> Look {
        Look(1 << loc as u8)
    }

    /// The paper's attention as a set (at most one cell).
    pub const fn attention(a: Attention) -> Look {
        match a.0 {
            Some(loc) => Look::of(loc),
            None => Look::NONE,
        }
    }

    /// How many cells are attended.
    #[inline]
    pub fn count(self) -> u32 {
        self.0.count_ones()
    }

    /// Nothing is attended.
    #[inline]
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether `loc` is attended.
    #[inline]
    pub fn contains(self, loc: Location) -> bool {
        self.0 >> loc as u8 & 1 == 1
    }

    /// The first attended location in field-of-view order.
    #[inline]
    pub fn first(self) -> Option<Location> {
        Location::from_index(self.0.trailing_zeros() as usize)
    }

    /// The attended locations, in field-of-view order: the set bits from the
    /// lowest (one step per attended cell, not one test per location).
    #[inline]
    pub fn locations(self) -> impl Iterator<Item = Location> {
        let mut bits = self.0 & 0b11_1111;
        std::iter::from_fn(move || {
            let i = bits.trailing_zeros() as usize;
            bits &= bits.wrapping_sub(1);
            Location::ALL.get(i).copied()
        })
    }

    /// `FR+F`, or `N` for the empty set: the paper's names for one cell.
    pub fn name(self) -> String {
        if self.is_empty() {
            return Attention::NULL.name().into();
        }
        self.locations()
            .map(Location::name)
            .collect::<Vec<_>>()
            .join("+")
    }

    /// A set from location names (`N` alone for the empty set); `None` on an
    /// unknown or repeated name.
    pub fn parse<'a>(names: impl IntoIterator<Item = &'a str>) -> Option<Look> {
        let names: Vec<&str> = names.into_iter().collect();
        if names == ["N"] {
            return Some(Look::NONE);
        }
        let mut set = 0u8;
        for n in names {
            let bit = 1u8 << Attention::parse(n)?.0? as u8;
            if set & bit != 0 {
                return None;
            }
            set |= bit;
        }
        (set != 0).then_some(Look(set))
    }
}

/// A space of augmented actions: how an action index decodes into a motor
/// action and a look, and how people name them.
pub trait ActionSpace: Clone + Send + Sync {
    /// Number of actions.
    fn n_actions(&self) -> usize;
    /// The motor action and the look of action `a` (`a < n_actions()`).
    fn decode(&self, a: usize) -> (Motor, Look);
    /// Whether the agent chooses (and pays for) its attention: false for the
    /// oracle, which sees every sign at no cost.
    fn chooses(&self) -> bool;
    /// The look perceived at the start of an episode, before any action.
    fn first_look(&self) -> Look;
    /// An action as a person reads it: `F+FR` (motor, then the attended cells).
    fn name(&self, a: usize) -> String;
    /// Parse [`ActionSpace::name`]; `None` for a name this space does not hold.
    fn parse(&self, name: &str) -> Option<usize>;
    /// Count the look of action `a` in per-location counts (`FL FF FR L F R`,
    /// then `N` for nothing attended), as the episode metrics keep them.
    #[inline]
    fn count_look(&self, a: usize, counts: &mut [u32; Attention::COUNT]) {
        let mut bits = self.decode(a).1.0;
        if bits == 0 {
            counts[Attention::NULL.index()] += 1;
        }
        while bits != 0 {
            if let Some(c) = counts.get_mut(bits.trailing_zeros() as usize) {
                *c += 1;
            }
            bits &= bits - 1;
        }
    }
}

/// Motor and look of each of the paper's 28 actions, `motor × 7 + attention`
/// in the orders (F, TR, TL, N) × (FL, FF, FR, L, F, R, N).
const PAPER: [(Motor, Look); Action::COUNT] = {
    let mut out = [(Motor::F, Look::NONE); Action::COUNT];
    let mut i = 0;
    while i < Action::COUNT {
        let motor = Motor::ALL[i / Attention::COUNT];
        let att = i % Attention::COUNT;
        out[i] = (
            motor,
            if att < 6 {
                Look(1 << att as u8)
            } else {
                Look::NONE
            },
        );
        i += 1;
    }
    out
};

/// The paper's augmented actions (SPEC §3): 4 motor actions × 7 attentions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PaperActions;

impl ActionSpace for PaperActions {
    #[inline]
    fn n_actions(&self) -> usize {
        Action::COUNT
    }

    #[inline(always)]
    fn decode(&self, a: usize) -> (Motor, Look) {
        PAPER[a]
    }

    fn chooses(&self) -> bool {
        true
    }

    fn first_look(&self) -> Look {
        Look::NONE
    }

    fn name(&self, a: usize) -> String {
        Action::from_index(a).map_or_else(|| format!("#{a}"), |x| x.to_string())
    }

    fn parse(&self, name: &str) -> Option<usize> {
        Action::parse(name).map(Action::index)
    }

    /// One cell or none: the attention's own index, `a mod 7`.
    #[inline(always)]
    fn count_look(&self, a: usize, counts: &mut [u32; Attention::COUNT]) {
        if let Some(c) = counts.get_mut(PAPER_SLOT[a] as usize) {
            *c += 1;
        }
    }
}

/// The attention index (`FL FF FR L F R N`) of each of the paper's actions.
const PAPER_SLOT: [u8; Action::COUNT] = {
    let mut out = [0u8; Action::COUNT];
    let mut i = 0;
    while i < Action::COUNT {
        out[i] = (i % Attention::COUNT) as u8;
        i += 1;
    }
    out
};

/// How much of its field of view an agent may process each step (SPEC §9).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sight {
    /// Any set of at most k locations, chosen with the motor action (k = 1 is the paper).
    Cells(usize),
    /// Every sign in view, every step, at no cost; attention is not chosen.
    Oracle,
}

impl Sight {
    /// At most `k` cells; k > 6 is refused.
    pub fn cells(k: usize) -> Result<Sight, SightError> {
        if k > MAX_K {
            return Err(SightError(format!(
                "k = {k}: an agent can attend at most the {MAX_K} cells of its field of view; give k from 0 to {MAX_K}"
            )));
        }
        Ok(Sight::Cells(k))
    }

    /// Its name in files and tables: `k=3`, `oracle`.
    pub fn name(self) -> String {
        match self {
            Sight::Cells(k) => format!("k={k}"),
            Sight::Oracle => "oracle".into(),
        }
    }

    /// Parse [`Sight::name`].
    pub fn parse(name: &str) -> Result<Sight, SightError> {
        if name == "oracle" {
            return Ok(Sight::Oracle);
        }
        let k = name
            .strip_prefix("k=")
            .and_then(|k| k.parse().ok())
            .ok_or_else(|| {
                SightError(format!(
                    "{name:?} is not a sight: write k=0 … k={MAX_K}, or oracle"
                ))
            })?;
        Sight::cells(k)
    }

    /// Sign digits in a state: k, or all six for the oracle.
    pub fn digits(self) -> usize {
        match self {
            Sight::Cells(k) => k,
            Sight::Oracle => MAX_K,
        }
    }
}

/// A sight that cannot be: the message says which k and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SightError(pub String);

/// The actions of an agent with a [`Sight`]: motor × attention set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SetActions {
    sight: Sight,
    /// The attention sets in action order: by size 1…k, each size in
    /// field-of-view order (`FL` first), then the empty set, so that k = 1 is
    /// the paper's `FL FF FR L F R N`.
    choices: Vec<Look>,
    /// Motor and look of every action index.
    decode: Vec<(Motor, Look)>,
}

impl SetActions {
    /// The action space of `sight`.
    pub fn new(sight: Sight) -> SetActions {
        let choices = match sight {
            Sight::Oracle => vec![Look::ALL],
            Sight::Cells(k) => {
                let mut choices: Vec<Look> = Vec::new();
                for size in 1..=k.min(MAX_K) as u32 {
                    let mut sets: Vec<Look> = (1..=Look::ALL.0)
                        .map(Look)
                        .filter(|s| s.count() == size)
                        .collect();
                    // Field-of-view order: compare the sets' locations, first location first.
                    sets.sort_by_key(|s| s.locations().collect::<Vec<_>>());
                    choices.extend(sets);
                }
                choices.push(Look::NONE);
                choices
            }
        };
        let decode = Motor::ALL
            .iter()
            .flat_map(|&m| choices.iter().map(move |&c| (m, c)))
            .collect();
        SetActions {
            sight,
            choices,
            decode,
        }
    }

    /// The sight these actions belong to.
    pub fn sight(&self) -> Sight {
        self.sight
    }

    /// Attention choices per motor action: C(6, ≤ k) (1, 7, 22, 42, 57, 63, 64), or 1 for the oracle.
    pub fn n_choices(&self) -> usize {
        self.choices.len()
    }

    /// The attention set of choice `c` (`c < n_choices()`; the empty set beyond).
    pub fn choice(&self, c: usize) -> Look {
        self.choices.get(c).copied().unwrap_or(Look::NONE)
    }
}

impl ActionSpace for SetActions {
    #[inline]
    fn n_actions(&self) -> usize {
        self.decode.len()
    }

    #[inline(always)]
    fn decode(&self, a: usize) -> (Motor, Look) {
        self.decode[a]
    }

    fn chooses(&self) -> bool {
        self.sight != Sight::Oracle
    }

    fn first_look(&self) -> Look {
        match self.sight {
            Sight::Cells(_) => Look::NONE,
            Sight::Oracle => Look::ALL,
        }
    }

    /// `F+FR+F` (motor, then the attended locations in field-of-view order),
    /// `N+N` for nothing attended (k = 1 gives the paper's names), or the motor
    /// alone for the oracle.
    fn name(&self, a: usize) -> String {
        let Some(&(motor, look)) = self.decode.get(a) else {
            return format!("#{a}");
        };
        if !self.chooses() {
            return motor.name().into();
        }
        format!("{motor}+{}", look.name())
    }

    /// Locations may come in any order.
    fn parse(&self, name: &str) -> Option<usize> {
        let mut parts = name.split('+');
        let motor = Motor::parse(parts.next()?)?;
        let look = if self.chooses() {
            Look::parse(parts)?
        } else if parts.next().is_none() {
            Look::ALL
        } else {
            return None;
        };
        let choice = self.choices.iter().position(|&c| c == look)?;
        Some(motor as usize * self.n_choices() + choice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_actions_decode_as_motor_times_seven_plus_attention() {
        for a in 0..Action::COUNT {
            let x = Action::from_index(a).unwrap();
            assert_eq!(
                PaperActions.decode(a),
                (x.motor, Look::attention(x.attention))
            );
            assert_eq!(PaperActions.parse(&PaperActions.name(a)), Some(a));
        }
    }

    #[test]
    fn one_cell_sets_are_the_papers_actions() {
        let one = SetActions::new(Sight::Cells(1));
        assert_eq!(one.n_actions(), Action::COUNT);
        for a in 0..Action::COUNT {
            assert_eq!(one.decode(a), PaperActions.decode(a));
            assert_eq!(one.name(a), PaperActions.name(a));
        }
    }

    #[test]
    fn set_sizes_and_names() {
        let counts: Vec<usize> = (0..=6)
            .map(|k| SetActions::new(Sight::Cells(k)).n_choices())
            .collect();
        assert_eq!(counts, [1, 7, 22, 42, 57, 63, 64]);
        let two = SetActions::new(Sight::Cells(2));
        let a = two.parse("F+F+FR").unwrap();
        assert_eq!(two.name(a), "F+FR+F");
        assert_eq!(two.parse("F+FR+FR"), None);
        let oracle = SetActions::new(Sight::Oracle);
        assert_eq!(oracle.n_actions(), 4);
        assert_eq!(oracle.name(oracle.parse("TL").unwrap()), "TL");
        assert!(Sight::cells(7).is_err());
        assert_eq!(Sight::parse("k=3").unwrap(), Sight::Cells(3));
    }
}
