//! `uam`: the operator's command line of the UAM flight stack.
//!
//! | command | what it does |
//! |---|---|
//! | `uam sitl` | the paper's grasp experiment in SITL: simulator + the four services (and `uam-mocap` with `--mocap vrpn` or `natnet`), report, recording, plots |
//! | `uam faults` | the fault campaign in SITL: one run per fault, a table of detection, hold, recovery and goals |
//! | `uam launch` | the vehicle's whole set (recorder, mocap client, estimator, planner, arm driver, MAVLink bridge) under their units' policy, without systemd |
//! | `uam top` | live rates, hop latencies and service health |
//! | `uam echo TOPIC` | decode and print messages as they arrive |
//! | `uam view` | a live, read-only Foxglove WebSocket server on the stack (`ws://127.0.0.1:8765`) |
//! | `uam record` | record the stack into streaming MCAP files (as the `uam-recorder` unit); `--recover FILE` rewrites a killed recorder's file |
//! | `uam report RUN_DIR` | regenerate report and plots from a recording |
//! | `uam trace` | Chrome trace events (Perfetto) of the hops |
//! | `uam hqp solve FILE` | solve one HQP given as JSON |
//! | `uam model` | the UAM model at a configuration |
//! | `uam config check` | validate airframe and scenario files |
//! | `uam mavlink setup-signing` | give the autopilot the MAVLink 2 signing key (`SETUP_SIGNING`) and check that it signs with it |
//! | `uam bench latency` / `scaling` | one-hop latency and HQP scaling benchmarks (tables, CSV) |
//!
//! Each command is a module of [`command`]; the work is done by the crates
//! `uam-sitl`, `uam-report`, `uam-record`, `uam-bench` and `uam-view`. The
//! features `sitl` (`sitl`, `launch`, `report`), `bench` and `view` are on
//! by default; the vehicle's install builds without them
//! (`--no-default-features`), so it carries no simulation, plotting,
//! benchmark or WebSocket code.

use clap::{Parser, Subcommand};

pub mod command;
pub mod live;

use command::{config, echo, hqp, model, override_latch, record, top, trace};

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
    Hqp(hqp::HqpCommand),
    /// Print the UAM model (EE pose, Jacobians, task values) at a configuration.
    Model(model::ModelArgs),
    #[cfg(feature = "sitl")]
    /// Regenerate the report, plots and trace events of a run folder from its recording.
    Report(command::report::ReportArgs),
    #[cfg(feature = "sitl")]
    /// The paper's grasp experiment in SITL: simulator and services as processes, report, recording, plots.
    #[command(
        after_help = "Exit status: 0 the run completed and met --expect; 3 it completed \
without meeting --expect; 1 it could not run or did not complete (a binary missing or failing to \
build, a process of the stack died, interrupted); 2 the command line is wrong.\n\n\
Run from a source tree with `cargo run --bin uam -- sitl`, it first builds the simulator and the \
services with the same cargo and profile (UAM_NO_BUILD=1 skips that and uses the binaries next \
to uam)."
    )]
    Sitl(uam_sitl::launcher::SitlArgs),
    #[cfg(feature = "sitl")]
    /// The vehicle's whole set of services (recorder, mocap client, estimator, planner, arm driver, MAVLink bridge) under their units' restart policy, without systemd or the simulator.
    Launch(uam_sitl::launcher::LaunchArgs),
    #[cfg(feature = "sitl")]
    /// The fault campaign in SITL: one run per fault (kills, restarts, stops, dropouts, servo faults, a cut link, a pilot override), a table with detection, hold, recovery and the goals.
    #[command(
        after_help = "Exit status: 0 every goal of every row was met; 3 a goal was not met; 1 the campaign could not run."
    )]
    Faults(uam_sitl::campaign::FaultsArgs),
    /// Configuration tools.
    #[command(subcommand)]
    Config(config::ConfigCommand),
    /// Decode and print messages of a topic as they arrive.
    Echo(echo::EchoArgs),
    /// Record the stack into streaming MCAP files (the uam-recorder unit's code); --recover rewrites a killed recorder's file.
    Record(record::RecordArgs),
    /// Live rates, hop latencies and service health.
    Top(top::TopArgs),
    #[cfg(feature = "view")]
    /// A live, read-only Foxglove WebSocket server on the running stack (ws://127.0.0.1:8765 by default).
    View(command::view::ViewArgs),
    /// Chrome trace events (Perfetto) of the hops.
    #[command(subcommand)]
    Trace(trace::TraceCommand),
    #[cfg(feature = "bench")]
    /// Latency and scaling benchmarks (tables and CSV).
    #[command(subcommand)]
    Bench(uam_bench::BenchCommand),
    /// The MAVLink bridge's override latch (bench keys only): status, clear.
    #[command(subcommand)]
    Override(override_latch::OverrideCommand),
    /// MAVLink tools: give the autopilot the signing key (setup-signing).
    #[command(subcommand)]
    Mavlink(command::mavlink::MavlinkCommand),
}

/// The exit statuses of `uam`.
pub mod exit {
    /// The command did what it was asked; for `uam sitl`, the run completed
    /// and met its `--expect`.
    pub const OK: u8 = 0;
    /// The command failed: bad input, a missing or unbuildable binary, a
    /// process of the stack that died, an interrupted run.
    pub const FAILED: u8 = 1;
    /// The command line itself is wrong (clap's usage errors).
    pub const USAGE: u8 = 2;
    /// `uam sitl` only: the run completed but did not meet its `--expect`.
    pub const NOT_MET: u8 = 3;
}

/// Runs a command and returns its exit status ([`exit`]); an `Err` is
/// [`exit::FAILED`].
pub fn run(cli: Cli) -> anyhow::Result<u8> {
    let ok = |r: anyhow::Result<()>| r.map(|()| exit::OK);
    match cli.command {
        Command::Hqp(c) => ok(hqp::run(c)),
        Command::Model(a) => ok(model::run(a)),
        Command::Config(c) => ok(config::run(c)),
        Command::Echo(a) => ok(echo::run(a)),
        Command::Record(a) => ok(record::run(a)),
        Command::Top(a) => ok(top::run(a)),
        #[cfg(feature = "view")]
        Command::View(a) => ok(command::view::run(a)),
        Command::Trace(c) => ok(trace::run(c)),
        Command::Override(c) => ok(override_latch::run(c)),
        Command::Mavlink(c) => ok(command::mavlink::run(c)),
        #[cfg(feature = "sitl")]
        Command::Report(a) => ok(command::report::run(a)),
        #[cfg(feature = "sitl")]
        Command::Sitl(a) => command::sitl::run(a),
        #[cfg(feature = "sitl")]
        Command::Launch(a) => ok(command::launch::run(a)),
        #[cfg(feature = "sitl")]
        Command::Faults(a) => command::faults::run(a),
        #[cfg(feature = "bench")]
        Command::Bench(c) => ok(command::bench::run(c)),
    }
}
