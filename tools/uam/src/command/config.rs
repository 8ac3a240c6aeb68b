//! `uam config check`: validate airframe and scenario files.

use anyhow::Result;
use std::path::PathBuf;
use uam_config::{Airframe, Scenario};

/// Configuration commands.
#[derive(clap::Subcommand, Debug)]
pub enum ConfigCommand {
    /// Load and validate an airframe (and a scenario against it); print a summary.
    Check {
        /// Airframe file (default: the shipped paper airframe).
        #[arg(long, value_name = "FILE")]
        airframe: Option<PathBuf>,
        /// Scenario file (default: the shipped grasp scenario).
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// Override an airframe key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// Runs a configuration command.
pub fn run(c: ConfigCommand) -> Result<()> {
    match c {
        ConfigCommand::Check {
            airframe,
            scenario,
            set,
        } => {
            let a = match &airframe {
                Some(p) => Airframe::load(p, &set)?,
                None => Airframe::paper_with(&set)?,
            };
            let s = match &scenario {
                Some(p) => Scenario::load(p, &[], Some(&a))?,
                None => Scenario::paper(Some(&a))?,
            };
            println!(
                "ok: airframe `{}` ({} joints, bus {:?} on {}, planner {}), scenario `{}` ({} s)",
                a.name,
                a.joint_count(),
                a.arm.bus.kind,
                a.arm.bus.device,
                a.planner.mode.name(),
                s.name,
                s.sim.duration_s
            );
            Ok(())
        }
    }
}
