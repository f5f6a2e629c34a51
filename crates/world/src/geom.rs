//! Headings, motor actions and the six field-of-view locations (SPEC §3).

use std::fmt;

/// One of the four compass headings. Rows grow southward, columns eastward.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Heading {
    N = 0,
    E = 1,
    S = 2,
    W = 3,
}

impl Heading {
    /// All headings, in index order.
    pub const ALL: [Heading; 4] = [Heading::N, Heading::E, Heading::S, Heading::W];

    /// Heading from its index (0..4, N E S W); wraps modulo 4.
    pub fn from_index(i: usize) -> Heading {
        Heading::ALL[i % 4]
    }

    /// The forward unit vector `f` as (d_row, d_col).
    pub fn forward(self) -> (i32, i32) {
        match self {
            Heading::N => (-1, 0),
            Heading::E => (0, 1),
            Heading::S => (1, 0),
            Heading::W => (0, -1),
        }
    }

    /// The right unit vector `r`: `f` turned 90° clockwise.
    pub fn right(self) -> (i32, i32) {
        self.turned_right().forward()
    }

    /// This heading turned 90° clockwise.
    pub fn turned_right(self) -> Heading {
        Heading::from_index(self as usize + 1)
    }

    /// This heading turned 90° counter-clockwise.
    pub fn turned_left(self) -> Heading {
        Heading::from_index(self as usize + 3)
    }

    /// 0 for the N–S axis, 1 for the E–W axis: which light phase lets this heading go.
    pub fn axis(self) -> u8 {
        self as u8 & 1
    }

    /// The letter of the heading.
    pub fn name(self) -> &'static str {
        ["N", "E", "S", "W"][self as usize]
    }
}

impl fmt::Display for Heading {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A motor action (eq. 8), in the paper's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Motor {
    /// Go forward one cell.
    F = 0,
    /// Turn right: pass the cell ahead, land on the cell to its right, heading turned right.
    TR = 1,
    /// Turn left: the mirror of `TR`.
    TL = 2,
    /// Null: stay.
    N = 3,
}

impl Motor {
    /// All motor actions in the paper's order.
    pub const ALL: [Motor; 4] = [Motor::F, Motor::TR, Motor::TL, Motor::N];

    /// Motor action from its index (0..4).
    pub fn from_index(i: usize) -> Option<Motor> {
        Motor::ALL.get(i).copied()
    }

    /// The paper's name: `F`, `TR`, `TL`, `N`.
    pub fn name(self) -> &'static str {
        ["F", "TR", "TL", "N"][self as usize]
    }

    /// Parse the paper's name.
    pub fn parse(s: &str) -> Option<Motor> {
        Motor::ALL.into_iter().find(|m| m.name() == s)
    }
}

impl fmt::Display for Motor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One of the six field-of-view cells (eq. 6), in the paper's state order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Location {
    FL = 0,
    FF = 1,
    FR = 2,
    L = 3,
    F = 4,
    R = 5,
}

impl Location {
    /// The six locations in state order: `FL FF FR L F R`.
    pub const ALL: [Location; 6] = [
        Location::FL,
        Location::FF,
        Location::FR,
        Location::L,
        Location::F,
        Location::R,
    ];

    /// Location from its index (0..6).
    pub fn from_index(i: usize) -> Option<Location> {
        Location::ALL.get(i).copied()
    }

    /// (cells ahead, cells to the right) of this location from the agent's pose.
    pub fn offset(self) -> (i32, i32) {
        match self {
            Location::FL => (2, -1),
            Location::FF => (2, 0),
            Location::FR => (2, 1),
            Location::L => (1, -1),
            Location::F => (1, 0),
            Location::R => (1, 1),
        }
    }

    /// The paper's name.
    pub fn name(self) -> &'static str {
        ["FL", "FF", "FR", "L", "F", "R"][self as usize]
    }
}

/// A perceptual action (eq. 7): one location, or Null. Index 6 is Null.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Attention(pub Option<Location>);

impl Attention {
    /// Number of attention choices: six locations and Null.
    pub const COUNT: usize = 7;
    /// Attend nothing.
    pub const NULL: Attention = Attention(None);

    /// Attention from its index (0..7; 6 is Null).
    pub fn from_index(i: usize) -> Option<Attention> {
        match i {
            0..=5 => Some(Attention(Location::from_index(i))),
            6 => Some(Attention::NULL),
            _ => None,
        }
    }

    /// Index in the paper's order `FL FF FR L F R N`.
    pub fn index(self) -> usize {
        self.0.map_or(6, |l| l as usize)
    }

    /// The paper's name (`N` for Null).
    pub fn name(self) -> &'static str {
        self.0.map_or("N", Location::name)
    }

    /// Parse the paper's name.
    pub fn parse(s: &str) -> Option<Attention> {
        (0..Attention::COUNT)
            .filter_map(Attention::from_index)
            .find(|a| a.name() == s)
    }
}

impl fmt::Display for Attention {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An augmented action a = (m, b) (eq. 4), indexed `motor × 7 + attention`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Action {
    pub motor: Motor,
    pub attention: Attention,
}

impl Action {
    /// |M × B| = 4 × 7.
    pub const COUNT: usize = 28;

    /// The action with index `i` (0..28).
    pub fn from_index(i: usize) -> Option<Action> {
        Some(Action {
            motor: Motor::from_index(i / Attention::COUNT)?,
            attention: Attention::from_index(i % Attention::COUNT)?,
        })
    }

    /// `motor × 7 + attention`.
    pub fn index(self) -> usize {
        self.motor as usize * Attention::COUNT + self.attention.index()
    }

    /// Parse a name like `F+FR`.
    pub fn parse(s: &str) -> Option<Action> {
        let (m, b) = s.split_once('+')?;
        Some(Action {
            motor: Motor::parse(m)?,
            attention: Attention::parse(b)?,
        })
    }

    /// Iterate over all 28 actions in index order.
    pub fn all() -> impl Iterator<Item = Action> {
        (0..Action::COUNT).filter_map(Action::from_index)
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}+{}", self.motor, self.attention)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_index_round_trips_in_paper_order() {
        for i in 0..Action::COUNT {
            let a = Action::from_index(i).unwrap();
            assert_eq!(a.index(), i);
            assert_eq!(Action::parse(&a.to_string()), Some(a));
        }
        assert_eq!(Action::from_index(2).unwrap().to_string(), "F+FR");
        assert_eq!(Action::from_index(6).unwrap().to_string(), "F+N");
        assert_eq!(Action::from_index(23).unwrap().to_string(), "N+FR");
        assert_eq!(Action::from_index(28), None);
    }

    #[test]
    fn right_is_forward_turned_clockwise() {
        assert_eq!(Heading::N.right(), (0, 1));
        assert_eq!(Heading::E.right(), (1, 0));
        assert_eq!(Heading::S.right(), (0, -1));
        assert_eq!(Heading::W.right(), (-1, 0));
        assert_eq!(Heading::N.turned_left(), Heading::W);
    }
}
