//! The symbolic state on a map with other road users (issue #15): the six
//! occupancy digits, **which cells were attended**, and one content digit per
//! attended cell.
//!
//! On a paper map the only thing worth attending is a light, so the paper's
//! state keeps the sign digit alone. With cars and pedestrians a car at `F` and
//! a car at `L` mean different things, so the state says where each content
//! digit was read. The content digit is the paper's `9` (nothing), `2` (red),
//! `3` (green), and `4` (a car) or `5` (a pedestrian).
//!
//! Printed form (the form of rules files and `policy.csv`): the six occupancy
//! digits, then `9` when nothing was attended, else `D@LOC` per attended cell
//! in field-of-view order, joined by commas: `1010002@FR`, `0001014@F`,
//! `1010002@FR,9@F`. The oracle, which attends all six cells, prints its six
//! digits in field-of-view order after the occupancy (`101000992999`).
//!
//! Packing: a light sits on a building and a road user on a road, and the
//! occupancy digits say which each cell is, so per attended cell three values
//! suffice: 0 nothing, 1 red or car, 2 green or pedestrian. The state index is
//! `occupancy + 64 × (offset(set) + Σᵢ valueᵢ 3ⁱ)`, over the attention sets of
//! [`SetActions`] (each set of j cells has 3ʲ content patterns), so that every
//! index is a state that can be printed.

use glance_world::{Content, Location, SignValue, World, WorldState};

use crate::action::{Look, MAX_K, SetActions, Sight};
use crate::perception::Perception;
use crate::state;

/// The content digit of nothing readable.
pub const DIGIT_NOTHING: u8 = b'9';
/// The content digit of a red light.
pub const DIGIT_RED: u8 = b'2';
/// The content digit of a green light.
pub const DIGIT_GREEN: u8 = b'3';
/// The content digit of a car (in either lane of the cell).
pub const DIGIT_CAR: u8 = b'4';
/// The content digit of a pedestrian on a crossing.
pub const DIGIT_PEDESTRIAN: u8 = b'5';

/// No attention set has this look.
const NOT_A_CHOICE: u16 = u16::MAX;

/// The packed value (0, 1, 2) of what is on a cell.
#[inline(always)]
fn value(content: Content) -> usize {
    match content {
        Content::Nothing => 0,
        Content::Sign(SignValue::Red) | Content::Car => 1,
        Content::Sign(SignValue::Green) | Content::Pedestrian => 2,
    }
}

/// The content digit of a packed value on a cell that is a building (`true`) or a road.
fn digit(value: usize, building: bool) -> char {
    (match (value, building) {
        (1, true) => DIGIT_RED,
        (2, true) => DIGIT_GREEN,
        (1, false) => DIGIT_CAR,
        (2, false) => DIGIT_PEDESTRIAN,
        _ => DIGIT_NOTHING,
    }) as char
}

/// The packed value of a content digit on a building (`true`) or a road cell;
/// `None` when it cannot be there (a car on a building, a light on a road).
fn parse_digit(d: u8, building: bool) -> Option<usize> {
    match (d, building) {
        (DIGIT_NOTHING, _) => Some(0),
        (DIGIT_RED, true) | (DIGIT_CAR, false) => Some(1),
        (DIGIT_GREEN, true) | (DIGIT_PEDESTRIAN, false) => Some(2),
        _ => None,
    }
}

/// The content digit of what is on a cell (`9`, `2`, `3`, `4`, `5`).
pub fn content_digit(content: Content) -> u8 {
    match content {
        Content::Nothing => DIGIT_NOTHING,
        Content::Sign(SignValue::Red) => DIGIT_RED,
        Content::Sign(SignValue::Green) => DIGIT_GREEN,
        Content::Car => DIGIT_CAR,
        Content::Pedestrian => DIGIT_PEDESTRIAN,
    }
}

/// The content a digit stands for, wherever it is read (for tables and tests).
pub fn content_of_digit(d: u8) -> Option<Content> {
    match d {
        DIGIT_NOTHING => Some(Content::Nothing),
        DIGIT_RED => Some(Content::Sign(SignValue::Red)),
        DIGIT_GREEN => Some(Content::Sign(SignValue::Green)),
        DIGIT_CAR => Some(Content::Car),
        DIGIT_PEDESTRIAN => Some(Content::Pedestrian),
        _ => None,
    }
}

/// Whether field-of-view location `loc` is a building (its occupancy bit is set).
#[inline]
fn building(occupancy: usize, loc: Location) -> bool {
    occupancy >> (5 - loc as usize) & 1 == 1
}

/// The state of a map with road users, for one [`Sight`] (see the module doc).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RoadView {
    sight: Sight,
    /// The attention sets, in the order of [`SetActions`].
    choices: Vec<Look>,
    /// Look bits → index into `choices`.
    choice_of: [u16; 64],
    /// Per choice: its first content index; one more entry, the total.
    offset: Vec<usize>,
}

impl RoadView {
    /// The state of an agent with `sight` on a map with road users.
    pub fn new(sight: Sight) -> RoadView {
        let actions = SetActions::new(sight);
        let choices: Vec<Look> = (0..actions.n_choices())
            .map(|c| actions.choice(c))
            .collect();
        let mut choice_of = [NOT_A_CHOICE; 64];
        let mut offset = Vec::with_capacity(choices.len() + 1);
        let mut total = 0usize;
        for (i, look) in choices.iter().enumerate() {
            choice_of[look.0 as usize & 63] = i as u16;
            offset.push(total);
            total += 3usize.pow(look.count());
        }
        offset.push(total);
        RoadView {
            sight,
            choices,
            choice_of,
            offset,
        }
    }

    /// The sight this state belongs to.
    pub fn sight(&self) -> Sight {
        self.sight
    }

    /// The attention set a state was perceived with, and its six occupancy bits.
    pub fn decode(&self, s: usize) -> Option<(u8, Look, Vec<Content>)> {
        let occ = s % 64;
        let rest = s / 64;
        let ci = self.offset.partition_point(|&o| o <= rest).checked_sub(1)?;
        let look = *self.choices.get(ci)?;
        let mut c = rest - self.offset[ci];
        let mut contents = Vec::with_capacity(look.count() as usize);
        for loc in look.locations() {
            let v = c % 3;
            c /= 3;
            let d = digit(v, building(occ, loc)) as u8;
            contents.push(content_of_digit(d)?);
        }
        Some((occ as u8, look, contents))
    }

    fn oracle(&self) -> bool {
        self.sight == Sight::Oracle
    }

    /// The state of occupancy `occupancy` (six bits, `FL` most significant)
    /// with `contents` read on the cells of `look`, in field-of-view order (a
    /// perception that reads them from pixels; [`Perception::perceive`] reads
    /// them from the world). A look outside this sight's sets reads as nothing
    /// attended; a content that cannot be on its cell (a car on a building, a
    /// light on a road) and missing contents read as nothing.
    pub fn encode(&self, occupancy: u8, look: Look, contents: &[Content]) -> usize {
        let occ = occupancy as usize & 63;
        let (ci, look) = match self.choice_of[look.0 as usize & 63] {
            NOT_A_CHOICE => (self.choice_of[0] as usize, Look::NONE),
            ci => (ci as usize, look),
        };
        let mut c = 0usize;
        let mut place = 1usize;
        for (i, loc) in look.locations().enumerate() {
            let content = contents.get(i).copied().unwrap_or(Content::Nothing);
            let fits = match content {
                Content::Sign(_) => building(occ, loc),
                Content::Car | Content::Pedestrian => !building(occ, loc),
                Content::Nothing => true,
            };
            c += place * if fits { value(content) } else { 0 };
            place *= 3;
        }
        occ + 64 * (self.offset.get(ci).copied().unwrap_or(0) + c)
    }
}

impl Perception for RoadView {
    /// 64 occupancy patterns × Σ over attention sets of 3 ^ (cells in the set).
    fn n_states(&self) -> usize {
        64 * self.offset.last().copied().unwrap_or(1)
    }

    #[inline]
    fn perceive(&mut self, world: &World, ws: &WorldState, look: Look) -> usize {
        let occ = world.occupancy(ws.pose) as usize;
        let ci = self.choice_of[look.0 as usize & 63];
        // A look outside the sets (never decoded by the action space) reads as nothing attended.
        let (ci, look) = match ci {
            NOT_A_CHOICE => (self.choice_of[0] as usize, Look::NONE),
            ci => (ci as usize, look),
        };
        let mut c = 0usize;
        let mut place = 1usize;
        for loc in look.locations() {
            c += place * world.content_value(ws, loc) as usize;
            place *= 3;
        }
        occ + 64 * (self.offset.get(ci).copied().unwrap_or(0) + c)
    }

    fn format(&self, s: usize) -> String {
        let Some((occ, look, contents)) = self.decode(s) else {
            return format!("#{s}");
        };
        let mut out = state::occupancy_digits(occ);
        let digits = look.locations().zip(&contents).map(|(loc, content)| {
            let v = value(*content);
            (loc, digit(v, building(occ as usize, loc)))
        });
        if self.oracle() {
            out.extend(digits.map(|(_, d)| d));
        } else if look.is_empty() {
            out.push(DIGIT_NOTHING as char);
        } else {
            let cells: Vec<String> = digits
                .map(|(loc, d)| format!("{d}@{}", loc.name()))
                .collect();
            out.push_str(&cells.join(","));
        }
        out
    }

    fn parse(&self, code: &str) -> Option<usize> {
        let b = code.as_bytes();
        let occ = state::parse_occupancy(b.get(..6)?)? as usize;
        let rest = code.get(6..)?;
        let mut cells: Vec<(Location, u8)> = Vec::new();
        if self.oracle() {
            let r = rest.as_bytes();
            if r.len() != MAX_K {
                return None;
            }
            cells.extend(Location::ALL.into_iter().zip(r.iter().copied()));
        } else if rest != "9" {
            for cell in rest.split(',') {
                let (d, loc) = cell.split_once('@')?;
                let &[d] = d.as_bytes() else {
                    return None;
                };
                let loc = glance_world::Attention::parse(loc)?.0?;
                if cells.iter().any(|(l, _)| *l == loc) {
                    return None;
                }
                cells.push((loc, d));
            }
            cells.sort_by_key(|(l, _)| *l as usize);
        }
        let look = Look(cells.iter().fold(0u8, |s, (l, _)| s | 1 << *l as u8));
        let ci = self.choice_of[look.0 as usize & 63];
        if ci == NOT_A_CHOICE {
            return None;
        }
        let mut c = 0usize;
        let mut place = 1usize;
        for (loc, d) in cells {
            c += place * parse_digit(d, building(occ, loc))?;
            place *= 3;
        }
        Some(occ + 64 * (self.offset[ci as usize] + c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_prints_and_parses_back() {
        for sight in [
            Sight::Cells(0),
            Sight::Cells(1),
            Sight::Cells(2),
            Sight::Oracle,
        ] {
            let view = RoadView::new(sight);
            for s in 0..view.n_states() {
                let code = view.format(s);
                assert_eq!(view.parse(&code), Some(s), "{sight:?} {code}");
            }
        }
        assert_eq!(RoadView::new(Sight::Cells(1)).n_states(), 64 * 19);
        assert_eq!(RoadView::new(Sight::Cells(3)).n_states(), 64 * 694);
        assert_eq!(RoadView::new(Sight::Oracle).n_states(), 64 * 729);
    }

    #[test]
    fn printed_forms() {
        let one = RoadView::new(Sight::Cells(1));
        // FR is a building (bit 3 of FL FF FR L F R), F a road.
        let red_fr = one.parse("1010002@FR").unwrap();
        assert_eq!(one.format(red_fr), "1010002@FR");
        assert!(one.parse("0001014@F").is_some());
        assert!(one.parse("0001015@F").is_some());
        assert!(one.parse("0001019").is_some());
        // A car on a building, a light on a road, two cells at k = 1: no state.
        assert_eq!(one.parse("0011004@FR"), None);
        assert_eq!(one.parse("0001012@F"), None);
        assert_eq!(one.parse("0001014@F,9@L"), None);
        assert_eq!(one.parse("0001012"), None);
        let two = RoadView::new(Sight::Cells(2));
        let s = two.parse("0010004@F,2@FR").unwrap();
        assert_eq!(two.format(s), "0010002@FR,4@F");
    }

    #[test]
    fn encode_gives_the_state_that_prints_what_was_read() {
        let one = RoadView::new(Sight::Cells(1));
        let red = Content::Sign(SignValue::Red);
        let s = one.encode(0b101000, Look::of(Location::FR), &[red]);
        assert_eq!(one.format(s), "1010002@FR");
        let s = one.encode(0b000101, Look::of(Location::F), &[Content::Car]);
        assert_eq!(one.format(s), "0001014@F");
        let s = one.encode(0b000101, Look::of(Location::F), &[Content::Pedestrian]);
        assert_eq!(one.format(s), "0001015@F");
        // What cannot be there reads as nothing: a car on a building, a light on a road.
        let s = one.encode(0b101000, Look::of(Location::FR), &[Content::Car]);
        assert_eq!(one.format(s), "1010009@FR");
        let s = one.encode(0b000101, Look::of(Location::F), &[red]);
        assert_eq!(one.format(s), "0001019@F");
        // Nothing attended; two cells at k = 1 are no choice of this sight.
        assert_eq!(one.format(one.encode(0b000101, Look::NONE, &[])), "0001019");
        let two_cells = Look(Look::of(Location::F).0 | Look::of(Location::L).0);
        assert_eq!(
            one.format(one.encode(0b000101, two_cells, &[Content::Car, Content::Car])),
            "0001019"
        );
    }
}
