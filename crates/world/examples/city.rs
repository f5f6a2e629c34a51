//! Print a generated city map (the property tests' generator,
//! `glance_world::city`) as a map file:
//!
//! ```text
//! cargo run -p glance-world --example city -- ROW_GAPS COL_GAPS CUT LIGHTS > city.toml
//! cargo run -p glance-world --example city -- 4,4 4,4,4 max max > city.toml
//! ```
//!
//! ROW_GAPS and COL_GAPS are comma-separated gaps between road lines; CUT and
//! LIGHTS are 64-bit numbers (decimal, `0x…` hex, or `max` for every bit):
//! `max` lights every approach that can carry a light.

use std::process::ExitCode;

use glance_world::city::{CitySpec, city_with_source};

fn gaps(s: &str, what: &str) -> Result<Vec<usize>, String> {
    s.split(',')
        .map(|g| {
            g.trim()
                .parse::<usize>()
                .ok()
                .filter(|g| (2..=64).contains(g))
                .ok_or_else(|| {
                    format!("{what} {s:?}: give comma-separated gaps from 2 to 64, e.g. 4,4")
                })
        })
        .collect()
}

fn bits(s: &str, what: &str) -> Result<u64, String> {
    let v = if s == "max" {
        Some(u64::MAX)
    } else if let Some(hex) = s.strip_prefix("0x") {
        u64::from_str_radix(hex, 16).ok()
    } else {
        s.parse().ok()
    };
    v.ok_or_else(|| format!("{what} {s:?}: give a 64-bit number (decimal, 0x… hex) or max"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let run = || -> Result<String, String> {
        let [rows, cols, cut, lights] = args.as_slice() else {
            return Err("usage: city ROW_GAPS COL_GAPS CUT LIGHTS (e.g. 4,4 4,4,4 max max)".into());
        };
        let spec = CitySpec {
            row_gaps: gaps(rows, "ROW_GAPS")?,
            col_gaps: gaps(cols, "COL_GAPS")?,
            cut: bits(cut, "CUT")?,
            lights: bits(lights, "LIGHTS")?,
        };
        city_with_source(&spec)
            .map(|(src, _)| src)
            .ok_or_else(|| format!("{spec:?}: the map checks refuse this city's roads; change CUT"))
    };
    match run() {
        Ok(src) => {
            print!("{src}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
