//! `swarmsteer`: parse the command line, run, print errors with their causes.
//!
//! Exit status: 0 on success, 1 when the input or a computation fails, 2 for a
//! malformed command line (from clap).

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = swarmsteer::cli::Cli::parse();
    match swarmsteer::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            let top = e.to_string();
            eprintln!("error: {top}");
            // Causes whose text the message already carries are not repeated.
            for cause in e
                .chain()
                .skip(1)
                .map(|c| c.to_string())
                .filter(|c| !top.contains(c.as_str()))
            {
                eprintln!("  caused by: {cause}");
            }
            std::process::ExitCode::from(1)
        }
    }
}
