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
//! | `uam bench latency` / `scaling` | one-hop latency and HQP scaling benchmarks (tables, CSV) |

use clap::{Parser, Subcommand};

pub mod bench;
pub mod config_cmd;
pub mod echo;
pub mod hqp_cmd;
pub mod model;
pub mod procinfo;
pub mod report_cmd;
pub mod sitl;
pub mod stats;
pub mod tap;
pub mod top;
pub mod trace_cmd;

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
    /// Regenerate the report, plots and trace events of a run folder from its recording.
    Report(report_cmd::ReportArgs),
    /// The paper's grasp experiment in SITL: simulator and services as processes, report, recording, plots.
    Sitl(sitl::launcher::SitlArgs),
    /// The four onboard services alone, without the simulator, for bench use.
    Launch(sitl::launcher::LaunchArgs),
    /// Configuration tools.
    #[command(subcommand)]
    Config(config_cmd::ConfigCommand),
    /// Decode and print messages of a topic as they arrive.
    Echo(echo::EchoArgs),
    /// Live rates, hop latencies and service health.
    Top(top::TopArgs),
    /// Chrome trace events (Perfetto) of the hops.
    #[command(subcommand)]
    Trace(trace_cmd::TraceCommand),
    /// Latency and scaling benchmarks (tables and CSV).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// Runs a command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Hqp(c) => hqp_cmd::run(c),
        Command::Model(a) => model::run(a),
        Command::Report(a) => report_cmd::run(a),
        Command::Config(c) => config_cmd::run(c),
        Command::Echo(a) => echo::run(a),
        Command::Top(a) => top::run(a),
        Command::Trace(c) => trace_cmd::run(c),
        Command::Bench(c) => bench::run(c),
        Command::Sitl(a) => sitl::launcher::sitl(a),
        Command::Launch(a) => sitl::launcher::launch(a),
    }
}
