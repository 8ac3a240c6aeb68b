//! `uam`: the operator's command line of the UAM flight stack.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = uam::Cli::parse();
    match uam::run(cli) {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            eprintln!("uam: {e:#}");
            std::process::ExitCode::from(uam::exit::FAILED)
        }
    }
}
