//! The `swarmsteer` command-line tool: a thin shell over `swarmsteer-core` (the
//! computation) and `swarmsteer-io` (scenarios, maps, arrays, pictures). Each
//! subcommand lives in [`commands`], parses nothing but its flags, calls the
//! libraries and prints; [`run`] dispatches a parsed command line.

/// `println!` that returns an error instead of panicking when stdout is closed
/// (see [`output::stdout_line`]); for functions returning `anyhow::Result`.
macro_rules! outln {
    () => {
        $crate::output::stdout_line(format_args!(""))?
    };
    ($($arg:tt)*) => {
        $crate::output::stdout_line(format_args!($($arg)*))?
    };
}

pub mod bench;
pub mod cli;
pub mod commands;
pub mod output;

/// Run a parsed command line.
///
/// # Errors
/// Whatever the subcommand reports; `main` prints the cause chain and exits with 1
/// (2 for an [`output::UsageError`]), or quietly with 0 when stdout was closed.
pub fn run(cli: cli::Cli) -> anyhow::Result<()> {
    output::set_memory_limit((cli.max_memory * 1e9) as u64);
    match cli.command {
        cli::Command::Field(a) => commands::field::run(&a),
        cli::Command::Run(a) => commands::run::run(&a),
        cli::Command::Replay(a) => commands::run::replay(&a),
        cli::Command::Control(a) => commands::control::run(&a),
        cli::Command::Coils(a) => commands::coils::run(&a),
        cli::Command::Demo(a) => commands::demo::run(&a),
        cli::Command::Bench(a) => commands::bench::run(&a),
        cli::Command::Maps(a) => commands::maps::run(&a),
        cli::Command::Serve(a) => commands::serve::run(&a),
    }
}
