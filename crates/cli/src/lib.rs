//! The `swarmsteer` command-line tool: a thin shell over `swarmsteer-core` (the
//! computation) and `swarmsteer-io` (maps, arrays, pictures). Each subcommand lives in
//! [`commands`]; [`run`] dispatches a parsed command line.

pub mod bench;
pub mod cli;
pub mod commands;
pub mod output;
pub mod scenario;

/// Run a parsed command line.
///
/// # Errors
/// Whatever the subcommand reports; `main` prints the cause chain and exits with 1.
pub fn run(cli: cli::Cli) -> anyhow::Result<()> {
    match cli.command {
        cli::Command::Field(a) => commands::field::run(&a),
        cli::Command::Run(a) => commands::run::run(&a),
        cli::Command::Replay(a) => commands::run::replay(&a),
        cli::Command::Control(a) => commands::control::run(&a),
        cli::Command::Coils(a) => commands::coils::run(&a),
        cli::Command::Demo(a) => commands::demo::run(&a),
        cli::Command::Bench(a) => commands::bench::run(&a),
        cli::Command::Maps(a) => commands::maps::run(&a),
    }
}
