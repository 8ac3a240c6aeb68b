//! `uam hqp`: solve and time hierarchical QPs given as JSON.

/// HQP commands.
#[derive(clap::Subcommand, Debug)]
pub enum HqpCommand {}

/// Runs an HQP command.
pub fn run(c: HqpCommand) -> anyhow::Result<()> {
    match c {}
}
