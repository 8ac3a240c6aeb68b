//! `uam-zenoh-bridge`: selected topics of the stack to and from other
//! machines over Zenoh (the airframe's `[zenoh]` table).

use clap::Parser;
use uam_runtime::CommonArgs;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Zenoh bridge of the UAM flight stack: selected topics to ground stations and other vehicles",
    after_help = "What goes out and comes in is the airframe's [zenoh] table, e.g.\n  \
                  uam-zenoh-bridge --set zenoh.vehicle=uav1 --set 'zenoh.listen=[\"tcp/0.0.0.0:7447\"]'"
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    uam_runtime::init_logging();
    uam_zenoh_bridge::bridge::run(&cli.common)?;
    Ok(())
}
