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
