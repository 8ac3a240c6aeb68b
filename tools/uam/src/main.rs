//! `uam`: the operator's command line of the UAM flight stack.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = uam::Cli::parse();
    match uam::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uam: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
