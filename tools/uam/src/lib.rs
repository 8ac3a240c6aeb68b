//! `uam`: the operator's command line of the UAM flight stack.
//!
//! | command | what it does |
//! |---|---|
//! | `uam sitl` | the paper's grasp experiment in SITL: simulator + the four services, report, recording, plots |
//! | `uam launch` | the four onboard services alone, for bench use |
//! | `uam top` | live rates, hop latencies and service health |
//! | `uam echo TOPIC` | decode and print messages as they arrive |
//! | `uam report RUN_DIR` | regenerate report and plots from a recording |
//! | `uam trace` | Chrome trace events (Perfetto) of the hops |
//! | `uam hqp solve FILE` | solve one HQP given as JSON |
//! | `uam model` | the UAM model at a configuration |
//! | `uam config check` | validate airframe and scenario files |

use clap::{Parser, Subcommand};

pub mod config_cmd;
pub mod hqp_cmd;
pub mod model;
pub mod report_cmd;
pub mod sitl;

/// The command line.
#[derive(Parser, Debug)]
#[command(name = "uam", version, about = "The UAM flight stack's command line")]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Hierarchical QP tools.
    #[command(subcommand)]
    Hqp(hqp_cmd::HqpCommand),
    /// Print the UAM model (EE pose, Jacobians, task values) at a configuration.
    Model(model::ModelArgs),
    /// Regenerate the report and plots of a run folder from its recording.
    Report(report_cmd::ReportArgs),
    /// Configuration tools.
    #[command(subcommand)]
    Config(config_cmd::ConfigCommand),
}

/// Runs a command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Hqp(c) => hqp_cmd::run(c),
        Command::Model(a) => model::run(a),
        Command::Report(a) => report_cmd::run(a),
        Command::Config(c) => config_cmd::run(c),
    }
}
