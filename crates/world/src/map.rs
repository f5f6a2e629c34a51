//! Map files (SPEC §2): parsing a TOML map, the grid, and every check that keeps
//! an agent able to drive on it. Errors read `FILE:LINE:COL: what is wrong; what to do`.

use std::fmt;

use serde::Deserialize;

use crate::geom::{Heading, Motor};

/// A grid position as (row, column); rows grow southward.
pub type Pos = (i32, i32);

/// The largest map accepted, in cells (512 × 512), so that a typo cannot ask
/// for gigabytes: a compiled world takes about 160 bytes a cell.
pub const MAX_CELLS: usize = 1 << 18;

/// What one grid cell holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tile {
    /// Occupied: a building or off-road (`#`), code `1`.
    Building,
    /// Open road (`.` or `S`), code `0`.
    Road,
    /// A building carrying a traffic light (`T`), code `1`.
    Light,
}

impl Tile {
    /// Road cells are open (code 0); everything else is occupied (code 1).
    pub fn is_road(self) -> bool {
        self == Tile::Road
    }
}

/// One problem found in a map, with where it is and what to do.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapError {
    /// The file (or built-in name) the map came from.
    pub file: String,
    /// 1-based line in the file.
    pub line: usize,
    /// 1-based column in the file (in characters).
    pub col: usize,
    /// What is wrong.
    pub what: String,
    /// What to do about it.
    pub fix: String,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}; {}",
            self.file, self.line, self.col, self.what, self.fix
        )
    }
}

/// Every problem found in one map file, in file order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapErrors(pub Vec<MapError>);

impl fmt::Display for MapErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for MapErrors {}

/// A validated driving map.
#[derive(Clone, Debug, PartialEq)]
pub struct Map {
    /// Short name (the `name` key).
    pub name: String,
    /// One line a person reads (the `description` key).
    pub description: String,
    /// The map's own light flip probability, if it sets one.
    pub light_flip_p: Option<f64>,
    width: usize,
    height: usize,
    tiles: Vec<Tile>,
    starts: Vec<Pos>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    name: String,
    description: String,
    light_flip_p: Option<f64>,
    grid: toml::Spanned<String>,
}

/// Turns a byte offset of `src` into a 1-based (line, column in characters).
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// Where grid row `i`, column `j` sits in the file.
struct Locator {
    /// (line, column) of the first character of each row, when the raw text of
    /// the grid is the parsed value (no escapes); otherwise every position is the key's.
    rows: Option<Vec<(usize, usize)>>,
    key: (usize, usize),
}

impl Locator {
    fn at(&self, row: usize, col: usize) -> (usize, usize) {
        match &self.rows {
            Some(rows) if row < rows.len() => (rows[row].0, rows[row].1 + col),
            _ => self.key,
        }
    }
}

impl Map {
    /// Parse and check a map file's text; `file` names it in error messages.
    pub fn parse(file: &str, src: &str) -> Result<Map, MapErrors> {
        let err = |(line, col): (usize, usize), what: String, fix: &str| {
            MapErrors(vec![MapError {
                file: file.to_string(),
                line,
                col,
                what,
                fix: fix.to_string(),
            }])
        };
        let parsed: MapFile = match toml::from_str(src) {
            Ok(p) => p,
            Err(e) => {
                let pos = e.span().map_or((1, 1), |s| line_col(src, s.start));
                let msg = e.message().trim().to_string();
                let (what, fix) = explain_toml_error(&msg);
                return Err(err(pos, what, &fix));
            }
        };
        let span = parsed.grid.span();
        let key = line_col(src, span.start);
        let grid = parsed.grid.into_inner();
        let locator = locate_rows(src, span, &grid, key);

        let mut errors = Vec::new();
        let mk = |(line, col): (usize, usize), what: String, fix: &str| MapError {
            file: file.to_string(),
            line,
            col,
            what,
            fix: fix.to_string(),
        };

        if let Some(p) = parsed.light_flip_p
            && !(0.0..=1.0).contains(&p)
        {
            let off = src.find("light_flip_p").unwrap_or(0);
            errors.push(mk(
                line_col(src, off),
                format!("light_flip_p = {p} is outside [0, 1]"),
                "give a probability between 0 and 1",
            ));
        }

        // Rows, with surrounding blanks trimmed; leading and trailing empty lines dropped.
        let lines: Vec<&str> = grid.split('\n').collect();
        let first = lines.iter().position(|l| !l.trim().is_empty());
        let last = lines.iter().rposition(|l| !l.trim().is_empty());
        let (Some(first), Some(last)) = (first, last) else {
            errors.push(mk(
                key,
                "the grid is empty".into(),
                "draw the map with `#`, `.`, `T` and `S`",
            ));
            return Err(MapErrors(errors));
        };
        let mut rows: Vec<(usize, usize, Vec<char>)> = Vec::new(); // (raw row, lead, chars)
        for (i, raw) in lines.iter().enumerate().take(last + 1).skip(first) {
            let raw = raw.trim_end_matches('\r');
            let lead = raw.chars().take_while(|c| *c == ' ' || *c == '\t').count();
            rows.push((i, lead, raw.trim().chars().collect()));
        }
        let width = rows[0].2.len();
        let height = rows.len();
        if width.saturating_mul(height) > MAX_CELLS {
            errors.push(mk(
                locator.at(first, 0),
                format!("the grid is {width} × {height} cells, more than the {MAX_CELLS} allowed"),
                "draw a smaller map",
            ));
            return Err(MapErrors(errors));
        }
        let mut tiles = Vec::with_capacity(width * height);
        let mut starts = Vec::new();
        for (r, (raw_row, lead, chars)) in rows.iter().enumerate() {
            if chars.len() != width {
                errors.push(mk(
                    locator.at(*raw_row, lead + chars.len().min(width)),
                    format!(
                        "row {} has {} cells but the first row has {width}",
                        r + 1,
                        chars.len()
                    ),
                    "make every row of the grid the same length",
                ));
            }
            for (c, ch) in chars.iter().enumerate() {
                let tile = match ch {
                    '#' => Tile::Building,
                    '.' => Tile::Road,
                    'T' => Tile::Light,
                    'S' => {
                        starts.push((r as i32, c as i32));
                        Tile::Road
                    }
                    _ => {
                        errors.push(mk(
                            locator.at(*raw_row, lead + c),
                            format!("unknown character {ch:?} in the grid"),
                            "use `#` building, `.` road, `T` building with a traffic light, `S` start",
                        ));
                        Tile::Building
                    }
                };
                if c < width {
                    tiles.push(tile);
                }
            }
            tiles.resize((r + 1) * width, Tile::Building);
        }
        if !errors.is_empty() {
            return Err(MapErrors(errors));
        }
        let map = Map {
            name: parsed.name,
            description: parsed.description,
            light_flip_p: parsed.light_flip_p,
            width,
            height,
            tiles,
            starts,
        };
        let at = |(r, c): Pos| {
            let (raw_row, lead, _) = &rows[r as usize];
            locator.at(*raw_row, lead + c as usize)
        };
        for (pos, what, fix) in map.problems() {
            errors.push(mk(at(pos), what, fix));
        }
        if errors.is_empty() {
            Ok(map)
        } else {
            errors.sort_by_key(|e| (e.line, e.col));
            Err(MapErrors(errors))
        }
    }

    /// Grid width in cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Grid height in cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The tile at `pos`; outside the grid everything is a building carrying nothing.
    pub fn tile(&self, (r, c): Pos) -> Tile {
        if r < 0 || c < 0 || r as usize >= self.height || c as usize >= self.width {
            Tile::Building
        } else {
            self.tiles[r as usize * self.width + c as usize]
        }
    }

    /// True for an open road cell.
    pub fn is_road(&self, pos: Pos) -> bool {
        self.tile(pos).is_road()
    }

    /// The cells marked `S` (episodes start on them when there are any).
    pub fn starts(&self) -> &[Pos] {
        &self.starts
    }

    /// Every road cell, in reading order.
    pub fn roads(&self) -> Vec<Pos> {
        self.cells().filter(|p| self.is_road(*p)).collect()
    }

    /// Every traffic light, in reading order.
    pub fn lights(&self) -> Vec<Pos> {
        self.cells()
            .filter(|p| self.tile(*p) == Tile::Light)
            .collect()
    }

    /// All cells in reading order.
    pub fn cells(&self) -> impl Iterator<Item = Pos> + '_ {
        (0..self.height as i32).flat_map(move |r| (0..self.width as i32).map(move |c| (r, c)))
    }

    /// Number of road neighbours among N, E, S, W.
    pub fn road_neighbours(&self, pos: Pos) -> usize {
        Heading::ALL
            .iter()
            .filter(|h| self.is_road(step(pos, h.forward(), 1)))
            .count()
    }

    /// A road cell with three (three-way) or four (cross) road neighbours.
    pub fn is_intersection(&self, pos: Pos) -> bool {
        self.is_road(pos) && self.road_neighbours(pos) >= 3
    }

    /// The (intersection, heading) approaches a light at `light` would govern:
    /// entry into X with heading h is governed by the light at X + f + r, and the
    /// approach exists when X − f is road.
    pub fn governed_by(&self, light: Pos) -> Vec<(Pos, Heading)> {
        let mut out = Vec::new();
        for h in Heading::ALL {
            let (f, r) = (h.forward(), h.right());
            let x = (light.0 - f.0 - r.0, light.1 - f.1 - r.1);
            if self.is_intersection(x) && self.is_road(step(x, f, -1)) {
                out.push((x, h));
            }
        }
        out
    }

    /// Where motor action `m` from pose (`pos`, `h`) takes the agent, or `None`
    /// when the move is illegal (off-road). The landing comes with the cells the
    /// move enters and the heading it has in each (SPEC §3).
    pub fn landing(&self, pos: Pos, h: Heading, m: Motor) -> Option<Landing> {
        let f = h.forward();
        let ahead = step(pos, f, 1);
        let (land, heading) = match m {
            Motor::N => {
                return Some(Landing {
                    pose: (pos, h),
                    entered: vec![],
                });
            }
            Motor::F => (ahead, h),
            Motor::TR => (step(ahead, h.right(), 1), h.turned_right()),
            Motor::TL => (step(ahead, h.right(), -1), h.turned_left()),
        };
        let mut entered = vec![(ahead, h)];
        if land != ahead {
            entered.push((land, heading));
        }
        let legal = entered.iter().all(|(p, _)| self.is_road(*p))
            && self.is_road(step(land, heading.forward(), 1));
        legal.then_some(Landing {
            pose: (land, heading),
            entered,
        })
    }

    /// Every structural problem of a parsed grid: (cell, what is wrong, what to do).
    fn problems(&self) -> Vec<(Pos, String, &'static str)> {
        let mut out = Vec::new();
        let roads = self.roads();
        if roads.is_empty() {
            out.push((
                (0, 0),
                "the map has no road".to_string(),
                "draw roads with `.` (and `S` where episodes may start)",
            ));
            return out;
        }
        for &(r, c) in &roads {
            if self.is_road((r, c + 1)) && self.is_road((r + 1, c)) && self.is_road((r + 1, c + 1))
            {
                out.push((
                    (r, c),
                    "a 2 × 2 block of road starts here".to_string(),
                    "roads are one cell wide: make one of these four cells a building `#`",
                ));
            }
            let n = self.road_neighbours((r, c));
            if n < 2 {
                out.push((
                    (r, c),
                    format!("dead end: this road cell has {n} road neighbour(s)"),
                    "there is no U-turn: connect the road onward or remove it",
                ));
            }
        }
        // Connectivity: flood from the first road cell.
        let mut seen = vec![false; self.width * self.height];
        let idx = |(r, c): Pos| r as usize * self.width + c as usize;
        let mut stack = vec![roads[0]];
        seen[idx(roads[0])] = true;
        while let Some(p) = stack.pop() {
            for h in Heading::ALL {
                let q = step(p, h.forward(), 1);
                if self.is_road(q) && !seen[idx(q)] {
                    seen[idx(q)] = true;
                    stack.push(q);
                }
            }
        }
        if let Some(&lost) = roads.iter().find(|p| !seen[idx(**p)]) {
            out.push((
                lost,
                format!(
                    "the road network is in more than one piece: this road is not connected to the road at row {}, column {}",
                    roads[0].0 + 1,
                    roads[0].1 + 1
                ),
                "join the pieces with road or remove one",
            ));
        }
        for light in self.lights() {
            let governed = self.governed_by(light);
            match governed.len() {
                1 => {}
                0 => out.push((
                    light,
                    "this traffic light governs no approach".to_string(),
                    "a light goes on the far-right corner X + f + r of an intersection X approached with heading f: move it there or make it `#`",
                )),
                _ => {
                    let list: Vec<String> = governed
                        .iter()
                        .map(|((r, c), h)| format!("heading {h} into row {}, column {}", r + 1, c + 1))
                        .collect();
                    out.push((
                        light,
                        format!("this traffic light governs more than one approach ({})", list.join(", ")),
                        "move the intersections apart so that each corner light faces one approach",
                    ))
                }
            }
        }
        if out.is_empty() {
            for &p in &roads {
                for h in Heading::ALL {
                    if !self.is_road(step(p, h.forward(), 1)) {
                        continue;
                    }
                    let moves = [Motor::F, Motor::TR, Motor::TL];
                    if moves.iter().all(|m| self.landing(p, h, *m).is_none()) {
                        out.push((
                            p,
                            format!("trap: an agent here heading {h} can neither go forward nor turn"),
                            "two turns one cell apart make a trap: put at least one straight cell between them",
                        ));
                    }
                }
            }
        }
        out
    }
}

/// Where a legal motor action lands, and the cells it enters on the way.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Landing {
    /// The new pose.
    pub pose: (Pos, Heading),
    /// Every cell the move passes or lands on, with the heading it has there.
    pub entered: Vec<(Pos, Heading)>,
}

/// `pos + k · v`.
pub fn step(pos: Pos, v: (i32, i32), k: i32) -> Pos {
    (pos.0 + k * v.0, pos.1 + k * v.1)
}

fn explain_toml_error(msg: &str) -> (String, String) {
    let quoted = |m: &str| m.split('`').nth(1).unwrap_or("").to_string();
    if msg.starts_with("unknown field") {
        (
            format!("unknown key `{}`", quoted(msg)),
            "the keys of a map file are name, description, light_flip_p (optional) and grid".into(),
        )
    } else if msg.starts_with("missing field") {
        (
            format!("missing key `{}`", quoted(msg)),
            "a map file needs name, description and grid".into(),
        )
    } else {
        (
            format!("not a valid map file: {}", msg.replace('\n', " ")),
            "fix the TOML syntax (see maps/*.toml for examples)".into(),
        )
    }
}

fn locate_rows(
    src: &str,
    span: std::ops::Range<usize>,
    grid: &str,
    key: (usize, usize),
) -> Locator {
    let raw = src.get(span.clone()).unwrap_or("");
    let delim = if raw.starts_with("\"\"\"") || raw.starts_with("'''") {
        3
    } else {
        1
    };
    if raw.len() < 2 * delim {
        return Locator { rows: None, key };
    }
    let mut start = span.start + delim;
    let Some(mut content) = raw.get(delim..raw.len() - delim) else {
        return Locator { rows: None, key };
    };
    if delim == 3 {
        if let Some(rest) = content.strip_prefix("\r\n") {
            content = rest;
            start += 2;
        } else if let Some(rest) = content.strip_prefix('\n') {
            content = rest;
            start += 1;
        }
    }
    if content != grid {
        return Locator { rows: None, key };
    }
    let mut rows = Vec::new();
    let mut off = start;
    for line in content.split('\n') {
        rows.push(line_col(src, off));
        off += line.len() + 1;
    }
    Locator {
        rows: Some(rows),
        key,
    }
}
