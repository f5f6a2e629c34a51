//! Generated city maps: full road lines with some inner segments removed and
//! lights on some approaches. The property tests draw their maps from it, and
//! the derived-rule measurements (`docs/findings.md`, 2026-12-24) name their
//! cities by its parameters.

use crate::geom::Heading;
use crate::map::{Map, Tile, step};

/// The parameters of a generated city.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CitySpec {
    /// Gaps between neighbouring horizontal road lines (the first line is row 1).
    pub row_gaps: Vec<usize>,
    /// Gaps between neighbouring vertical road lines (the first line is column 1).
    pub col_gaps: Vec<usize>,
    /// Bits choosing which inner segments of the inner rows are removed: a
    /// segment goes when its two bits (cycling through the 64) are both 0.
    pub cut: u64,
    /// Bits choosing which approaches get a light on their far-right corner
    /// (cycling through the 64): `u64::MAX` lights every approach that can
    /// carry one.
    pub lights: u64,
}

/// The city of `spec`: the lines drawn, the segments cut, the lights placed on
/// the far-right corner X + f + r of the chosen approaches. `None` when the map
/// checks refuse the roads; when they refuse only the lights, the city without
/// lights.
pub fn city(spec: &CitySpec) -> Option<Map> {
    city_with_source(spec).map(|(_, map)| map)
}

/// [`city`] with the text of its map file (what `glance map check` reads).
pub fn city_with_source(spec: &CitySpec) -> Option<(String, Map)> {
    if spec.row_gaps.is_empty() || spec.col_gaps.is_empty() {
        return None;
    }
    let lines = |gaps: &[usize]| {
        let mut at = vec![1usize];
        for g in gaps {
            at.push(at[at.len() - 1] + g);
        }
        at
    };
    let (rows, cols) = (lines(&spec.row_gaps), lines(&spec.col_gaps));
    let (h, w) = (rows[rows.len() - 1] + 2, cols[cols.len() - 1] + 2);
    if h.saturating_mul(w) > crate::MAX_CELLS {
        return None;
    }
    let mut grid = vec![vec!['#'; w]; h];
    let (first_col, last_col) = (cols[0], cols[cols.len() - 1]);
    for &r in &rows {
        grid[r][first_col..=last_col].fill('.');
    }
    for &c in &cols {
        for row in &mut grid[rows[0]..=rows[rows.len() - 1]] {
            row[c] = '.';
        }
    }
    // Remove some segments between neighbouring line crossings.
    let mut bit = 0;
    for (i, &r) in rows.iter().enumerate() {
        for j in 0..cols.len() - 1 {
            bit += 2;
            if spec.cut >> (bit % 64) & 3 == 0 && i > 0 && i + 1 < rows.len() {
                grid[r][cols[j] + 1..cols[j + 1]].fill('#');
            }
        }
    }
    let plain_src = city_file(&grid);
    let plain = Map::parse("city.toml", &plain_src).ok()?;
    // Lights on the far-right corner of some approaches.
    let mut k = 0;
    for x in plain
        .roads()
        .into_iter()
        .filter(|p| plain.is_intersection(*p))
    {
        for hd in Heading::ALL {
            k += 1;
            let (f, r) = (hd.forward(), hd.right());
            let corner = step(step(x, f, 1), r, 1);
            if spec.lights >> (k % 64) & 1 == 1
                && plain.is_road(step(x, f, -1))
                && plain.tile(corner) == Tile::Building
            {
                grid[corner.0 as usize][corner.1 as usize] = 'T';
            }
        }
    }
    let src = city_file(&grid);
    match Map::parse("city.toml", &src) {
        Ok(map) => Some((src, map)),
        Err(_) => Some((plain_src, plain)),
    }
}

/// The map file of a grid.
fn city_file(grid: &[Vec<char>]) -> String {
    let text: String = grid
        .iter()
        .map(|r| r.iter().collect::<String>() + "\n")
        .collect();
    format!("name = \"city\"\ndescription = \"generated\"\ngrid = \"\"\"\n{text}\"\"\"\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_approach_lit_when_every_light_bit_is_set() {
        let spec = CitySpec {
            row_gaps: vec![4, 4],
            col_gaps: vec![4, 4],
            cut: u64::MAX,
            lights: u64::MAX,
        };
        let map = city(&spec).unwrap();
        // 3 × 3 line crossings: 4 corners (no light), 4 three-ways (3 lights
        // each) and 1 cross (4 lights).
        assert_eq!(map.lights().len(), 4 * 3 + 4);
        let none = city(&CitySpec { lights: 0, ..spec }).unwrap();
        assert!(none.lights().is_empty());
        assert_eq!(none.roads(), map.roads());
    }
}
