//! `uam-recorder`: the flight recorder as a systemd unit. `uam record` runs
//! the same code from the command line.

use clap::Parser;
use uam_runtime::CommonArgs;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Flight recorder of the UAM flight stack: every topic to streaming MCAP files",
    after_help = "Where and what it records comes from the airframe's [recorder] table, e.g.\n  \
                  uam-recorder --set recorder.dir=/var/lib/uam/recordings --set 'recorder.topics=[\"state\",\"health/*\"]'"
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    uam_recorder::service::run(&cli.common, &uam_recorder::service::Overrides::default())?;
    Ok(())
}
