//! One module per subcommand: its arguments and what it does.

pub mod aliasing;
pub mod experiment;
pub mod map;
pub mod report;
pub mod reproduce;
pub mod rules;
pub mod solve;
pub mod sweep;
pub mod train;
pub mod vision;
