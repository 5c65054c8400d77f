//! One module per subcommand.

pub mod bench;
pub mod coils;
pub mod control;
pub mod demo;
pub mod field;
pub mod maps;
pub mod run;
pub mod serve;
pub mod trials;
