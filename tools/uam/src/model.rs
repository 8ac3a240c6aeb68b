//! `uam model`: the UAM model at a configuration.

/// Arguments of `uam model`.
#[derive(clap::Args, Debug)]
pub struct ModelArgs {}

/// Prints the model.
pub fn run(_a: ModelArgs) -> anyhow::Result<()> {
    anyhow::bail!("uam model is not available in this build")
}
