//! The `swarmsteer` command-line tool: a thin shell over `swarmsteer-core` and
//! `swarmsteer-io`.

pub mod bench;
