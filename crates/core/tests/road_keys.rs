//! The road-user keys of a configuration (`cars`, `car_red_run_p`,
//! `pedestrian_p`) put road users on any map, in place of the map's own, and
//! are refused by name where the map cannot hold them.

use glance_core::config::{Config, CriticKind};
use glance_core::setup::{Setup, map_of};

fn config(map: &str) -> Config {
    Config {
        map: map.into(),
        critic: CriticKind::Traffic,
        ..Config::default()
    }
}

#[test]
fn unset_keys_leave_the_map_as_it_is() {
    for name in ["a", "c", "e"] {
        let own = glance_core::setup::load_map(name).unwrap();
        let map = map_of(&config(name)).unwrap();
        assert_eq!(
            (map.cars, map.car_red_run_p, map.pedestrian_p),
            (own.cars, own.car_red_run_p, own.pedestrian_p),
            "map {name}"
        );
    }
}

#[test]
fn cars_on_a_paper_map_make_it_a_road_user_world() {
    let c = Config {
        cars: Some(4),
        car_red_run_p: Some(0.25),
        ..config("c")
    };
    let setup = Setup::new(c).unwrap();
    assert!(setup.world.has_road_users());
    assert_eq!(setup.world.map().cars, 4);
    assert_eq!(setup.world.map().car_red_run_p, 0.25);
    // Without them map c is the paper's world.
    assert!(!Setup::new(config("c")).unwrap().world.has_road_users());
}

#[test]
fn map_e_without_its_road_users_is_a_paper_world() {
    let e = Config {
        cars: Some(0),
        pedestrian_p: Some(0.0),
        ..config("e")
    };
    assert!(!Setup::new(e).unwrap().world.has_road_users());
}

#[test]
fn keys_the_map_cannot_hold_are_refused_by_name() {
    let too_many = Config {
        cars: Some(100_000),
        ..config("c")
    };
    let e = map_of(&too_many).unwrap_err().to_string();
    assert!(e.starts_with("cars = 100000: map c has "), "{e}");
    let no_crossing = Config {
        pedestrian_p: Some(0.2),
        ..config("c")
    };
    let e = map_of(&no_crossing).unwrap_err().to_string();
    assert!(
        e.starts_with("pedestrian_p = 0.2: map c has no crossing cell"),
        "{e}"
    );
    // A probability outside [0, 1] is the configuration's own error.
    let bad = Config {
        car_red_run_p: Some(1.5),
        ..config("e")
    };
    let e = Setup::new(bad).err().unwrap().to_string();
    assert!(e.contains("car_red_run_p = 1.5 is outside [0, 1]"), "{e}");
}
