//! Every kind of map error is refused with `FILE:LINE:COL: what is wrong; what to do` (SPEC §2).

use glance_world::Map;

/// A map file whose grid starts on line 4.
fn file(grid: &str) -> String {
    format!("name = \"t\"\ndescription = \"test map\"\ngrid = \"\"\"\n{grid}\"\"\"\n")
}

fn first_error(src: &str) -> String {
    match Map::parse("t.toml", src) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e.0[0].to_string(),
    }
}

fn assert_error(src: &str, expected_prefix: &str) {
    let e = first_error(src);
    assert!(
        e.starts_with(expected_prefix),
        "expected {expected_prefix:?}\n     got {e:?}"
    );
    assert!(e.contains("; "), "no advice in {e:?}");
}

const RING: &str = "######\n#....#\n#.##.#\n#.##.#\n#....#\n######\n";

#[test]
fn a_valid_ring_is_accepted() {
    let map = Map::parse("t.toml", &file(RING)).unwrap();
    assert_eq!((map.width(), map.height(), map.roads().len()), (6, 6, 12));
}

#[test]
fn unknown_character() {
    let grid = RING.replacen("#.##.#", "#.x#.#", 1);
    assert_error(
        &file(&grid),
        "t.toml:6:3: unknown character 'x' in the grid; use `#` building",
    );
}

#[test]
fn ragged_rows() {
    let grid = "######\n#....#\n#.##.#\n#.##.##\n#....#\n######\n";
    assert_error(
        &file(grid),
        "t.toml:7:7: row 4 has 7 cells but the first row has 6; make every row",
    );
}

#[test]
fn no_road() {
    assert_error(
        &file("####\n####\n"),
        "t.toml:4:1: the map has no road; draw roads",
    );
}

#[test]
fn two_by_two_block_of_road() {
    let grid = "######\n#....#\n#..#.#\n#....#\n######\n";
    assert_error(
        &file(grid),
        "t.toml:5:2: a 2 × 2 block of road starts here; roads are one cell wide",
    );
}

#[test]
fn dead_end() {
    let grid = "######\n#....#\n#.##.#\n#.##.#\n#....#\n###.##\n######\n";
    assert_error(
        &file(grid),
        "t.toml:9:4: dead end: this road cell has 1 road neighbour(s); there is no U-turn",
    );
}

#[test]
fn road_network_in_two_pieces() {
    let grid = "###########\n#....#....#\n#.##.#.##.#\n#....#....#\n###########\n";
    assert_error(
        &file(grid),
        "t.toml:5:7: the road network is in more than one piece: this road is not connected to the road at row 2, column 2; join",
    );
}

#[test]
fn light_that_governs_no_approach() {
    let grid = RING.replacen('#', "T", 1);
    assert_error(
        &file(&grid),
        "t.toml:4:1: this traffic light governs no approach; a light goes on the far-right corner",
    );
}

#[test]
fn light_that_governs_more_than_one_approach() {
    let grid = "#######\n#.....#\n#.T.#.#\n#.....#\n#.#.#.#\n#.....#\n#######\n";
    assert_error(
        &file(grid),
        "t.toml:6:3: this traffic light governs more than one approach (heading N into row 4, column 2, heading W into row 4, column 4); move the intersections apart",
    );
}

#[test]
fn trap_of_two_turns_one_cell_apart() {
    let grid = "######\n##...#\n##.#.#\n#..#.#\n#.##.#\n#....#\n######\n";
    assert_error(
        &file(grid),
        "t.toml:6:3: trap: an agent here heading S can neither go forward nor turn; two turns one cell apart",
    );
}

#[test]
fn unknown_key() {
    let src = file(RING).replacen("grid", "colour = \"red\"\ngrid", 1);
    assert_error(
        &src,
        "t.toml:3:1: unknown key `colour`; the keys of a map file are name, description",
    );
}

#[test]
fn missing_key() {
    let src = file(RING).replacen("description = \"test map\"\n", "", 1);
    assert_error(
        &src,
        "t.toml:1:1: missing key `description`; a map file needs name, description and grid",
    );
}

#[test]
fn light_flip_p_out_of_range() {
    let src = file(RING).replacen("grid", "light_flip_p = 1.5\ngrid", 1);
    assert_error(
        &src,
        "t.toml:3:1: light_flip_p = 1.5 is outside [0, 1]; give a probability",
    );
}

#[test]
fn bad_toml_syntax() {
    assert_error("name = \"t\nx", "t.toml:2:2: not a valid map file");
}

#[test]
fn every_problem_is_reported_not_only_the_first() {
    let grid = "######\n#....#\n#.#x.#\n#.##.#\n#....#\n###y##\n";
    let errors = Map::parse("t.toml", &file(grid)).unwrap_err().0;
    assert_eq!(errors.len(), 2);
    assert_eq!((errors[0].line, errors[0].col), (6, 4));
    assert_eq!((errors[1].line, errors[1].col), (9, 4));
}

#[test]
fn a_map_larger_than_the_bound_is_refused() {
    let row = format!("{}\n", "#".repeat(600));
    let grid = row.repeat(500);
    assert_error(
        &file(&grid),
        "t.toml:4:1: the grid is 600 × 500 cells, more than the 262144 allowed; draw a smaller map",
    );
}

// Issue #11: positions come from the TOML parser's spans, not a text search.
#[test]
fn issue_11_an_out_of_range_key_is_located_at_the_key_not_where_its_name_first_appears() {
    let src = file(RING).replacen(
        "description = \"test map\"",
        "description = \"flips with light_flip_p, cars and pedestrian_p\"",
        1,
    );
    for (key, value) in [
        ("light_flip_p", "1.5"),
        ("car_red_run_p", "-0.25"),
        ("pedestrian_p", "2"),
    ] {
        let src = src.replacen("grid", &format!("{key} = {value}\ngrid"), 1);
        assert_error(
            &src,
            &format!(
                "t.toml:3:1: {key} = {} is outside [0, 1]; give a probability",
                value.parse::<f64>().unwrap()
            ),
        );
    }
}

#[test]
fn a_key_of_the_wrong_type_is_located_and_named() {
    let src = file(RING).replacen("grid", "cars = \"many\"\ngrid", 1);
    assert_error(
        &src,
        "t.toml:3:1: `cars` must be a whole number, not string; write it like `cars = 8`",
    );
    let src = file(RING).replacen("grid", "cars = -3\ngrid", 1);
    assert_error(
        &src,
        "t.toml:3:1: cars = -3 is not a number of cars; give a whole number",
    );
    let src = file(RING).replacen("name = \"t\"", "name = 7", 1);
    assert_error(&src, "t.toml:1:1: `name` must be a string, not integer");
}

#[test]
fn more_cars_than_free_lanes_is_refused_at_the_cars_key() {
    // The ring has 12 road cells and no junction: 24 lanes, one the agent's.
    let ok = file(RING).replacen("grid", "cars = 23\ngrid", 1);
    assert_eq!(Map::parse("t.toml", &ok).unwrap().cars, 23);
    let src = file(RING).replacen("grid", "cars = 24\ngrid", 1);
    assert_error(
        &src,
        "t.toml:3:1: cars = 24 is more than the 23 free lane(s) of this grid; give fewer cars",
    );
}

/// A ring around a cross: junction at row 4, column 4 (0-based), arms of two cells.
const CROSS: &str = "\
#########
#.......#
#.##.##.#
#.##.##.#
#.......#
#.##.##.#
#.##.##.#
#.......#
#########
";

#[test]
fn a_crossing_must_be_next_to_a_junction() {
    // Next to the junction at (4, 4): accepted, and listed.
    let grid = CROSS.replacen(
        "#.......#\n#.##.##.#\n#.##.##.#\n#.......#",
        "#.......#\n#.##.##.#\n#.##=##.#\n#.......#",
        1,
    );
    let map = Map::parse("t.toml", &file(&grid)).unwrap();
    assert_eq!(map.crossings(), &[(3, 4)]);
    assert!(map.is_crossing((3, 4)) && !map.is_crossing((4, 4)));
    // On a straight road below a corner: refused where the `=` stands.
    let grid = CROSS.replacen("#.##.##.#", "#=##.##.#", 1);
    assert_error(
        &file(&grid),
        "t.toml:6:2: this crossing `=` is not next to a junction; pedestrians cross an arm",
    );
    // On the junction itself.
    let grid = CROSS.replacen(
        "#.......#\n#.##.##.#\n#.##.##.#\n#.......#",
        "#.......#\n#.##.##.#\n#.##.##.#\n#...=...#",
        1,
    );
    assert_error(
        &file(&grid),
        "t.toml:8:5: this crossing `=` is a junction; pedestrians cross",
    );
}

// Issue #13: every independent problem in one pass.
#[test]
fn issue_13_an_unknown_character_does_not_hide_a_two_by_two_block() {
    let grid = "##X###\n#....#\n#.#..#\n#.##.#\n#....#\n######\n";
    let errors = Map::parse("t.toml", &file(grid)).unwrap_err().0;
    let text: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
    assert_eq!(errors.len(), 2, "{text:#?}");
    assert!(
        text[0].starts_with("t.toml:4:3: unknown character 'X'"),
        "{text:#?}"
    );
    assert!(
        text[1].starts_with("t.toml:5:4: a 2 × 2 block of road"),
        "{text:#?}"
    );
}

#[test]
fn issue_13_key_problems_and_grid_problems_are_reported_together() {
    let grid = "######\n#....#\n#.#..#\n#.##.#\n#....#\n######\n";
    let src = file(grid)
        .replacen("grid", "colour = \"red\"\nlight_flip_p = 3\ngrid", 1)
        .replacen("description = \"test map\"\n", "", 1);
    let errors = Map::parse("t.toml", &src).unwrap_err().0;
    let text: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
    assert_eq!(text.len(), 4, "{text:#?}");
    assert!(text[0].starts_with("t.toml:1:1: missing key `description`"));
    assert!(text[1].starts_with("t.toml:2:1: unknown key `colour`"));
    assert!(text[2].starts_with("t.toml:3:1: light_flip_p = 3 is outside"));
    assert!(text[3].starts_with("t.toml:6:4: a 2 × 2 block of road"));
}

#[test]
fn issue_13_a_ragged_row_does_not_hide_the_structural_checks() {
    // Row 3 is one cell short (padded with a building for the later checks),
    // and the ring has a dead end on its last road row.
    let grid = "######\n#....#\n#.##.\n#.##.#\n#....#\n###.##\n######\n";
    let errors = Map::parse("t.toml", &file(grid)).unwrap_err().0;
    let text: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
    assert!(
        text[0].starts_with("t.toml:6:6: row 3 has 5 cells but the first row has 6"),
        "{text:#?}"
    );
    assert!(
        text.iter().any(|t| t.starts_with("t.toml:9:4: dead end")),
        "{text:#?}"
    );
}

#[test]
fn issue_13_errors_are_capped_with_a_line_that_counts_the_rest() {
    // 200 rows each with two unknown characters: 400 problems.
    let mut grid = String::from("######\n#....#\n");
    for _ in 0..200 {
        grid.push_str("#.??.#\n");
    }
    grid.push_str("#....#\n######\n");
    let errors = Map::parse("t.toml", &file(&grid)).unwrap_err().0;
    assert_eq!(errors.len(), glance_world::MAX_ERRORS + 1);
    // The kept ones are the first fifty in file order...
    assert_eq!((errors[0].line, errors[0].col), (6, 3));
    assert_eq!((errors[1].line, errors[1].col), (6, 4));
    assert_eq!((errors[49].line, errors[49].col), (30, 4));
    // ...and the last line counts the rest from where they start.
    let last = errors[50].to_string();
    assert_eq!(
        last,
        "t.toml:31:3: 350 more problem(s) from here on are not shown (only the first 50 are); fix the ones above and check the map again"
    );
}

#[test]
fn issue_13_a_long_map_is_checked_quickly_and_located_exactly() {
    // 5 × 52,000: a ring down the whole length, with one unknown character
    // near the end. The quadratic locator took ~14 s on this; linear work takes
    // milliseconds (the bound is a generous smoke check, not a benchmark).
    let mut grid = String::from("#####\n#...#\n");
    for _ in 0..51_996 {
        grid.push_str("#.#.#\n");
    }
    grid.push_str("#...#\n#####\n");
    let bad = grid.replacen("#.#.#\n#...#", "#.?.#\n#...#", 1);
    let start = std::time::Instant::now();
    let map = Map::parse("t.toml", &file(&grid)).unwrap();
    let errors = Map::parse("t.toml", &file(&bad)).unwrap_err().0;
    let took = start.elapsed();
    assert_eq!((map.width(), map.height()), (5, 52_000));
    assert_eq!(errors.len(), 1, "{}", errors[0]);
    assert_eq!((errors[0].line, errors[0].col), (3 + 51_998, 3));
    assert!(
        took.as_secs_f64() < 5.0,
        "two parses of a 5 × 52,000 map took {took:?}"
    );
}
