//! The command line every service binary shares.

use crate::clock::ClockMode;
use std::path::PathBuf;
use uam_config::{Airframe, ConfigError};

/// Options common to every service: `--airframe`, `--ipc-prefix`, `--clock`, `--set`.
/// Flatten it into a service's own `clap::Parser`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct CommonArgs {
    /// Airframe file (default: the shipped paper airframe).
    #[arg(long, value_name = "FILE", env = "UAM_AIRFRAME")]
    pub airframe: Option<PathBuf>,
    /// IPC prefix that keeps this stack's topics apart from other stacks'.
    #[arg(long, value_name = "P", env = "UAM_IPC_PREFIX", default_value = "")]
    pub ipc_prefix: String,
    /// Clock for stamps and timers: monotonic, or the simulator's sim/clock.
    #[arg(long, value_enum, env = "UAM_CLOCK", default_value_t = ClockMode::Monotonic)]
    pub clock: ClockMode,
    /// Override an airframe key, validated like the file (repeatable),
    /// e.g. `--set planner.mode=hard-limits`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl CommonArgs {
    /// Loads the airframe (the file, or the shipped one) with the overrides.
    pub fn load_airframe(&self) -> Result<Airframe, ConfigError> {
        match &self.airframe {
            Some(p) => Airframe::load(p, &self.set),
            None => Airframe::paper_with(&self.set),
        }
    }
}

/// The whole command line of a service that has no options of its own.
#[derive(clap::Parser, Debug)]
pub struct ServiceCli {
    /// The common options.
    #[command(flatten)]
    pub common: CommonArgs,
}
