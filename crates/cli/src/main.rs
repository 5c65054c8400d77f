//! `swarmsteer`: parse the command line, run, print errors with their causes.
//!
//! Exit status: 0 on success (also when stdout is closed early), 1 when the input or
//! a computation fails, 2 for a malformed command line (from clap, or
//! [`UsageError`](swarmsteer::output::UsageError)).

use clap::Parser;
use swarmsteer::output::{UsageError, is_broken_pipe};

fn main() -> std::process::ExitCode {
    let cli = swarmsteer::cli::Cli::parse();
    match swarmsteer::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // Whoever reads our output has seen enough (`| head`): stop quietly.
        Err(e) if is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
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
            let usage = e.chain().any(|c| c.downcast_ref::<UsageError>().is_some());
            std::process::ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}
