//! Map files (SPEC §2): parsing a TOML map, the grid, and every check that keeps
//! an agent able to drive on it. Errors read `FILE:LINE:COL: what is wrong; what to do`.

use std::fmt;

use toml::de::{DeTable, DeValue};

use crate::geom::{Heading, Motor};

/// A grid position as (row, column); rows grow southward.
pub type Pos = (i32, i32);

/// The largest map accepted, in cells (512 × 512), so that a typo cannot ask
/// for gigabytes: a compiled world takes about 160 bytes a cell.
pub const MAX_CELLS: usize = 1 << 18;

/// The most traffic lights a map may hold: the world's per-pose tables index
/// lights with 16 bits (one value meaning "no light"), which keeps them small
/// enough for the first-level cache. A 512 × 512 grid could hold about 113,000.
pub const MAX_LIGHTS: usize = u16::MAX as usize;

/// At most this many problems of one map file are listed, the first in file
/// order; a last line counts the rest (a broken 500-row grid would otherwise
/// print a million lines).
pub const MAX_ERRORS: usize = 50;

/// The keys a map file may have, for the advice on an unknown key.
const KEYS: &str =
    "name, description and grid, and optionally light_flip_p, cars, car_red_run_p and pedestrian_p";

/// What one grid cell holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tile {
    /// Occupied: a building or off-road (`#`), code `1`.
    Building,
    /// Open road (`.`, `S` or a crossing `=`), code `0`.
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

/// Every problem found in one map file, in file order: at most [`MAX_ERRORS`],
/// then one line that counts those not shown.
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
    /// Other cars driving on the map (the `cars` key; 0 when absent).
    pub cars: u32,
    /// Probability that a car meeting a red light runs it (`car_red_run_p`; 0 when absent).
    pub car_red_run_p: f64,
    /// Probability per step that a pedestrian steps onto a free crossing cell
    /// (`pedestrian_p`; 0 when absent).
    pub pedestrian_p: f64,
    width: usize,
    height: usize,
    tiles: Vec<Tile>,
    starts: Vec<Pos>,
    crossings: Vec<Pos>,
}

/// Turns a byte offset of `src` into a 1-based (line, column in characters).
/// It reads `src` up to `offset`: call it a few times per file, not per row.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    #[cfg(test)]
    tests::SCANNED.with(|n| n.set(n.get() + offset));
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// Where grid row `i`, column `j` sits in the file.
struct Locator {
    /// (line, column) of the first character of the grid's first raw row, when
    /// the raw text of the grid is the parsed value (no escapes): raw row `i`
    /// then starts on line `line + i`, column 1 for every row but the first.
    /// Otherwise every position is the key's.
    first: Option<(usize, usize)>,
    key: (usize, usize),
}

impl Locator {
    fn at(&self, row: usize, col: usize) -> (usize, usize) {
        match self.first {
            Some((line, first_col)) if row == 0 => (line, first_col + col),
            Some((line, _)) => (line + row, 1 + col),
            None => self.key,
        }
    }
}

/// Collects a file's problems, keeping the first [`MAX_ERRORS`] in file order
/// and counting the rest, so that a huge broken grid costs neither memory nor
/// a million lines of output.
struct Problems<'a> {
    file: &'a str,
    /// Max-heap on (line, column, arrival): the largest kept one is evicted first.
    kept: std::collections::BinaryHeap<(usize, usize, usize, String, String)>,
    omitted: usize,
    first_omitted: (usize, usize),
    arrivals: usize,
}

impl<'a> Problems<'a> {
    fn new(file: &'a str) -> Self {
        Problems {
            file,
            kept: std::collections::BinaryHeap::new(),
            omitted: 0,
            first_omitted: (usize::MAX, usize::MAX),
            arrivals: 0,
        }
    }

    /// Record a problem at (line, column); `text` gives (what is wrong, what to
    /// do) and is called only when the problem is kept.
    fn add(&mut self, at: (usize, usize), text: impl FnOnce() -> (String, String)) {
        self.arrivals += 1;
        let key = (at.0, at.1, self.arrivals);
        if self.kept.len() == MAX_ERRORS {
            let Some(top) = self.kept.peek() else { return };
            if key > (top.0, top.1, top.2) {
                self.omit(at);
                return;
            }
            if let Some(out) = self.kept.pop() {
                self.omit((out.0, out.1));
            }
        }
        let (what, fix) = text();
        self.kept.push((key.0, key.1, key.2, what, fix));
    }

    fn omit(&mut self, at: (usize, usize)) {
        self.omitted += 1;
        self.first_omitted = self.first_omitted.min(at);
    }

    fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    fn into_errors(self) -> MapErrors {
        let file = self.file;
        let mut out: Vec<MapError> = self
            .kept
            .into_sorted_vec()
            .into_iter()
            .map(|(line, col, _, what, fix)| MapError {
                file: file.to_string(),
                line,
                col,
                what,
                fix,
            })
            .collect();
        if self.omitted > 0 {
            out.push(MapError {
                file: file.to_string(),
                line: self.first_omitted.0,
                col: self.first_omitted.1,
                what: format!(
                    "{} more problem(s) from here on are not shown (only the first {MAX_ERRORS} are)",
                    self.omitted
                ),
                fix: "fix the ones above and check the map again".to_string(),
            });
        }
        MapErrors(out)
    }
}

/// The values of a map file's keys, each with the position of its key.
#[derive(Default)]
struct Keys {
    name: Option<String>,
    description: Option<String>,
    light_flip_p: Option<f64>,
    cars: Option<(u32, (usize, usize))>,
    car_red_run_p: Option<f64>,
    pedestrian_p: Option<f64>,
    grid: Option<(String, std::ops::Range<usize>)>,
}

impl Keys {
    /// Read every key of the document, reporting each problem and going on.
    fn read(src: &str, table: &DeTable<'_>, problems: &mut Problems<'_>) -> Keys {
        let mut keys = Keys::default();
        for (key, value) in table.iter() {
            let at = line_col(src, key.span().start);
            let name = key.get_ref().as_ref();
            let wrong_type = |problems: &mut Problems<'_>, expected: &str, example: &str| {
                let found = value.get_ref().type_str();
                problems.add(at, || {
                    (
                        format!("`{name}` must be {expected}, not {found}"),
                        format!("write it like `{name} = {example}`"),
                    )
                })
            };
            match name {
                "name" | "description" => match value.get_ref().as_str() {
                    Some(text) if name == "name" => keys.name = Some(text.to_string()),
                    Some(text) => keys.description = Some(text.to_string()),
                    None => wrong_type(problems, "a string", "\"my map\""),
                },
                "grid" => match value.get_ref().as_str() {
                    Some(text) => keys.grid = Some((text.to_string(), value.span())),
                    None => wrong_type(problems, "a multi-line string", "\"\"\"…\"\"\""),
                },
                "light_flip_p" | "car_red_run_p" | "pedestrian_p" => {
                    let Some(p) = number(value.get_ref()) else {
                        wrong_type(problems, "a number", "0.1");
                        continue;
                    };
                    if !(0.0..=1.0).contains(&p) {
                        problems.add(at, || {
                            (
                                format!("{name} = {p} is outside [0, 1]"),
                                "give a probability between 0 and 1".to_string(),
                            )
                        });
                        continue;
                    }
                    match name {
                        "light_flip_p" => keys.light_flip_p = Some(p),
                        "car_red_run_p" => keys.car_red_run_p = Some(p),
                        _ => keys.pedestrian_p = Some(p),
                    }
                }
                "cars" => match value.get_ref() {
                    DeValue::Integer(i) => {
                        match i64::from_str_radix(i.as_str(), i.radix()).map(u32::try_from) {
                            Ok(Ok(n)) => keys.cars = Some((n, at)),
                            _ => problems.add(at, || {
                                (
                                    format!("cars = {i} is not a number of cars"),
                                    "give a whole number, 0 or more".to_string(),
                                )
                            }),
                        }
                    }
                    _ => wrong_type(problems, "a whole number", "8"),
                },
                _ => problems.add(at, || {
                    (
                        format!("unknown key `{name}`"),
                        format!("the keys of a map file are {KEYS}"),
                    )
                }),
            }
        }
        for (missing, absent) in [
            ("name", keys.name.is_none()),
            ("description", keys.description.is_none()),
            ("grid", keys.grid.is_none()),
        ] {
            // A key of the wrong type was reported where it stands.
            let present = table.iter().any(|(k, _)| k.get_ref().as_ref() == missing);
            if absent && !present {
                problems.add((1, 1), || {
                    (
                        format!("missing key `{missing}`"),
                        "a map file needs name, description and grid".to_string(),
                    )
                });
            }
        }
        keys
    }
}

/// A TOML integer or float as an `f64`.
fn number(value: &DeValue<'_>) -> Option<f64> {
    match value {
        DeValue::Float(f) => f.as_str().parse().ok(),
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|n| n as f64),
        _ => None,
    }
}

impl Map {
    /// Parse and check a map file's text; `file` names it in error messages.
    ///
    /// Every independent problem is reported in one pass: a key of the wrong
    /// type, an unknown character or a ragged row does not stop the checks of
    /// the rest (an unknown character counts as a building for them). The work
    /// is linear in the size of the file.
    pub fn parse(file: &str, src: &str) -> Result<Map, MapErrors> {
        let mut problems = Problems::new(file);
        let table = match DeTable::parse(src) {
            Ok(t) => t,
            Err(e) => {
                let pos = e.span().map_or((1, 1), |s| line_col(src, s.start));
                let msg = e.message().trim().replace('\n', " ");
                problems.add(pos, || {
                    (
                        format!("not a valid map file: {msg}"),
                        "fix the TOML syntax (see maps/*.toml for examples)".to_string(),
                    )
                });
                return Err(problems.into_errors());
            }
        };
        let keys = Keys::read(src, table.get_ref(), &mut problems);
        let mut map = Map {
            name: keys.name.unwrap_or_default(),
            description: keys.description.unwrap_or_default(),
            light_flip_p: keys.light_flip_p,
            cars: keys.cars.map_or(0, |(n, _)| n),
            car_red_run_p: keys.car_red_run_p.unwrap_or(0.0),
            pedestrian_p: keys.pedestrian_p.unwrap_or(0.0),
            width: 0,
            height: 0,
            tiles: Vec::new(),
            starts: Vec::new(),
            crossings: Vec::new(),
        };
        if let Some((grid, span)) = &keys.grid {
            map.read_grid(src, grid, span.clone(), &mut problems);
        }
        if let Some((cars, at)) = keys.cars
            && map.height > 0
        {
            let free = map.lane_count().saturating_sub(1);
            if cars as usize > free {
                problems.add(at, || {
                    (
                        format!("cars = {cars} is more than the {free} free lane(s) of this grid"),
                        "give fewer cars: each road cell off a junction has two lanes, one of them the agent's"
                            .to_string(),
                    )
                });
            }
        }
        if problems.is_empty() {
            Ok(map)
        } else {
            Err(problems.into_errors())
        }
    }

    /// Read the `grid` string into tiles and report every problem of it: its
    /// characters and rows, then the structural checks on what could be read.
    fn read_grid(
        &mut self,
        src: &str,
        grid: &str,
        span: std::ops::Range<usize>,
        problems: &mut Problems<'_>,
    ) {
        let key = line_col(src, span.start);
        let locator = locate_rows(src, span, grid, key);
        let blank = |c: char| c == ' ' || c == '\t';
        // Rows, with surrounding blanks trimmed; leading and trailing empty lines dropped.
        let lines: Vec<&str> = grid.split('\n').collect();
        let first = lines.iter().position(|l| !l.trim().is_empty());
        let last = lines.iter().rposition(|l| !l.trim().is_empty());
        let (Some(first), Some(last)) = (first, last) else {
            problems.add(key, || {
                (
                    "the grid is empty".into(),
                    "draw the map with `#`, `.`, `T`, `S` and `=`".into(),
                )
            });
            return;
        };
        let mut rows: Vec<(usize, usize, Vec<char>)> = Vec::new(); // (raw row, lead, chars)
        for (i, raw) in lines.iter().enumerate().take(last + 1).skip(first) {
            let raw = raw.trim_end_matches('\r');
            let lead = raw.chars().take_while(|c| blank(*c)).count();
            rows.push((i, lead, raw.trim_matches(blank).chars().collect()));
        }
        let width = rows[0].2.len();
        let height = rows.len();
        if width.saturating_mul(height) > MAX_CELLS {
            problems.add(locator.at(first, 0), || {
                (
                    format!(
                        "the grid is {width} × {height} cells, more than the {MAX_CELLS} allowed"
                    ),
                    "draw a smaller map".into(),
                )
            });
            return;
        }
        let mut tiles = Vec::with_capacity(width * height);
        for (r, (raw_row, lead, chars)) in rows.iter().enumerate() {
            if chars.len() != width {
                problems.add(locator.at(*raw_row, lead + chars.len().min(width)), || {
                    (
                        format!(
                            "row {} has {} cells but the first row has {width}",
                            r + 1,
                            chars.len()
                        ),
                        "make every row of the grid the same length".into(),
                    )
                });
            }
            for (c, ch) in chars.iter().enumerate() {
                let tile = match ch {
                    '#' => Tile::Building,
                    '.' => Tile::Road,
                    'T' => Tile::Light,
                    'S' | '=' => {
                        if c < width {
                            let list = if *ch == 'S' {
                                &mut self.starts
                            } else {
                                &mut self.crossings
                            };
                            list.push((r as i32, c as i32));
                        }
                        Tile::Road
                    }
                    _ => {
                        problems.add(locator.at(*raw_row, lead + c), || {
                            (
                                format!("unknown character {ch:?} in the grid"),
                                "use `#` building, `.` road, `T` building with a traffic light, `S` start, `=` pedestrian crossing (it counts as a building for the other checks)".into(),
                            )
                        });
                        Tile::Building
                    }
                };
                if c < width {
                    tiles.push(tile);
                }
            }
            tiles.resize((r + 1) * width, Tile::Building);
        }
        self.width = width;
        self.height = height;
        self.tiles = tiles;
        let at = |(r, c): Pos| {
            let (raw_row, lead, _) = &rows[r as usize];
            locator.at(*raw_row, lead + c as usize)
        };
        self.problems(&mut |pos, what, fix| {
            problems.add(at(pos), || (what(), fix.to_string()));
        });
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

    /// The crossing cells `=`, in reading order: road cells next to a junction
    /// where pedestrians step onto the road.
    pub fn crossings(&self) -> &[Pos] {
        &self.crossings
    }

    /// True for a crossing cell `=`.
    pub fn is_crossing(&self, pos: Pos) -> bool {
        self.crossings.binary_search(&pos).is_ok()
    }

    /// The lanes cars may start on: two per road cell off a junction, one for
    /// each direction of travel (a junction cell holds one road user at all and
    /// starts none).
    pub fn lane_count(&self) -> usize {
        self.cells()
            .filter(|p| self.is_road(*p) && !self.is_intersection(*p))
            .count()
            * 2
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

    /// Report every structural problem of a parsed grid to `report` as (cell,
    /// what is wrong, what to do); the text is only built when asked for.
    fn problems(&self, report: &mut Report<'_>) {
        let roads = self.roads();
        if roads.is_empty() {
            report(
                (0, 0),
                &|| "the map has no road".to_string(),
                "draw roads with `.` (and `S` where episodes may start)",
            );
            return;
        }
        // Dead ends and 2 × 2 blocks make traps of their own: the trap check
        // runs only without them, so that one mistake is reported once.
        let mut shape_errors = false;
        for &(r, c) in &roads {
            if self.is_road((r, c + 1)) && self.is_road((r + 1, c)) && self.is_road((r + 1, c + 1))
            {
                shape_errors = true;
                report(
                    (r, c),
                    &|| "a 2 × 2 block of road starts here".to_string(),
                    "roads are one cell wide: make one of these four cells a building `#`",
                );
            }
            let n = self.road_neighbours((r, c));
            if n < 2 {
                shape_errors = true;
                report(
                    (r, c),
                    &|| format!("dead end: this road cell has {n} road neighbour(s)"),
                    "there is no U-turn: connect the road onward or remove it",
                );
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
            report(
                lost,
                &|| {
                    format!(
                        "the road network is in more than one piece: this road is not connected to the road at row {}, column {}",
                        roads[0].0 + 1,
                        roads[0].1 + 1
                    )
                },
                "join the pieces with road or remove one",
            );
        }
        let lights = self.lights();
        if let Some(&first_over) = lights.get(MAX_LIGHTS) {
            let n = lights.len();
            report(
                first_over,
                &|| {
                    format!(
                        "the map has {n} traffic lights, more than the {MAX_LIGHTS} allowed; this is light {}",
                        MAX_LIGHTS + 1
                    )
                },
                "make some `T` cells `#`, or split the map",
            );
        }
        for light in lights {
            let governed = self.governed_by(light);
            match governed.len() {
                1 => {}
                0 => report(
                    light,
                    &|| "this traffic light governs no approach".to_string(),
                    "a light goes on the far-right corner X + f + r of an intersection X approached with heading f: move it there or make it `#`",
                ),
                _ => report(
                    light,
                    &|| {
                        let list: Vec<String> = governed
                            .iter()
                            .map(|((r, c), h)| {
                                format!("heading {h} into row {}, column {}", r + 1, c + 1)
                            })
                            .collect();
                        format!(
                            "this traffic light governs more than one approach ({})",
                            list.join(", ")
                        )
                    },
                    "move the intersections apart so that each corner light faces one approach",
                ),
            }
        }
        for &p in &self.crossings {
            if self.is_intersection(p) {
                report(
                    p,
                    &|| "this crossing `=` is a junction".to_string(),
                    "pedestrians cross an arm of a junction: put `=` on a road cell next to the junction, or make this cell `.`",
                );
            } else if !Heading::ALL
                .iter()
                .any(|h| self.is_intersection(step(p, h.forward(), 1)))
            {
                report(
                    p,
                    &|| "this crossing `=` is not next to a junction".to_string(),
                    "pedestrians cross an arm of a junction: put `=` on a road cell next to one, or make this cell `.`",
                );
            }
        }
        if !shape_errors {
            for &p in &roads {
                for h in Heading::ALL {
                    if !self.is_road(step(p, h.forward(), 1)) {
                        continue;
                    }
                    let moves = [Motor::F, Motor::TR, Motor::TL];
                    if moves.iter().all(|m| self.landing(p, h, *m).is_none()) {
                        report(
                            p,
                            &|| {
                                format!(
                                    "trap: an agent here heading {h} can neither go forward nor turn"
                                )
                            },
                            "two turns one cell apart make a trap: put at least one straight cell between them",
                        );
                    }
                }
            }
        }
    }
}

/// Receives one structural problem: (cell, what is wrong, built on demand, what to do).
type Report<'a> = dyn FnMut(Pos, &dyn Fn() -> String, &'static str) + 'a;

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
        return Locator { first: None, key };
    }
    let mut start = span.start + delim;
    let Some(mut content) = raw.get(delim..raw.len() - delim) else {
        return Locator { first: None, key };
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
        return Locator { first: None, key };
    }
    Locator {
        first: Some(line_col(src, start)),
        key,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    thread_local! {
        /// Bytes of a file read by [`line_col`] on this thread.
        pub(super) static SCANNED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    }

    /// A long ring with a bad character on every tenth row, and the bytes
    /// [`line_col`] read to check it.
    fn scanned(rows: usize) -> (usize, usize) {
        let mut grid = String::from("#####\n#...#\n");
        for i in 0..rows {
            grid.push_str(if i % 10 == 5 { "#.?.#\n" } else { "#.#.#\n" });
        }
        grid.push_str("#...#\n#####\n");
        let src = format!("name = \"t\"\ndescription = \"d\"\ngrid = \"\"\"\n{grid}\"\"\"\n");
        SCANNED.with(|n| n.set(0));
        let errors = Map::parse("t.toml", &src).unwrap_err();
        assert_eq!(
            errors.0.len(),
            MAX_ERRORS.min(rows / 10) + usize::from(rows / 10 > MAX_ERRORS)
        );
        (SCANNED.with(|n| n.get()), src.len())
    }

    #[test]
    fn issue_13_locating_rows_reads_the_file_a_bounded_number_of_times() {
        // The old locator called line_col from the start of the file for every
        // row: 40,000 rows read ~5 GB. Now the keys and the grid's start are
        // located once each, whatever the number of rows.
        for rows in [400, 4_000, 40_000] {
            let (read, len) = scanned(rows);
            assert!(
                read <= 4 * len,
                "{rows} rows: line_col read {read} bytes of a {len}-byte file"
            );
        }
    }
}
