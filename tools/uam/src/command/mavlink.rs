//! `uam mavlink setup-signing`: gives the autopilot the stack's MAVLink 2
//! signing key with `SETUP_SIGNING` (see docs/deployment.md, "MAVLink 2
//! signing"), then checks that its heartbeats come signed with it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::{Args, Subcommand};
use uam_mavlink_link::messages::Target;
use uam_mavlink_link::{load_signing_key, provision};

/// MAVLink tools.
#[derive(Subcommand, Debug)]
pub enum MavlinkCommand {
    /// Send the signing key to the autopilot (disarmed, over a trusted link such as USB) and check that it signs with it.
    SetupSigning(SetupSigningArgs),
}

/// Arguments of `uam mavlink setup-signing`.
#[derive(Args, Debug)]
pub struct SetupSigningArgs {
    /// The autopilot's link: `serial:/dev/ttyACM0:57600` (PX4's USB),
    /// `udpout:HOST:PORT` or `udpin:HOST:PORT`.
    #[arg(long)]
    pub url: String,
    /// The key to give it (mode 0600: 32 raw bytes or 64 hex digits), e.g.
    /// `/etc/uam/mavlink.key`, the airframe's `mavlink.signing_key_file`.
    #[arg(long, value_name = "FILE")]
    pub key: PathBuf,
    /// The key the autopilot has now, if it has one: a change of key must
    /// be signed with it.
    #[arg(long, value_name = "FILE")]
    pub current_key: Option<PathBuf>,
    /// The autopilot's system id.
    #[arg(long, default_value_t = 1)]
    pub target_system: u8,
    /// The autopilot's component id.
    #[arg(long, default_value_t = 1)]
    pub target_component: u8,
    /// How long to wait for each heartbeat, s.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
}

/// Runs a `uam mavlink` command.
pub fn run(c: MavlinkCommand) -> anyhow::Result<()> {
    match c {
        MavlinkCommand::SetupSigning(a) => {
            let key = load_signing_key(&a.key).context("--key")?;
            let current = a
                .current_key
                .as_deref()
                .map(load_signing_key)
                .transpose()
                .context("--current-key")?;
            let target = Target {
                system: a.target_system,
                component: a.target_component,
            };
            anyhow::ensure!(
                a.timeout_s.is_finite() && a.timeout_s > 0.0,
                "--timeout-s must be > 0"
            );
            provision::setup_signing(
                &a.url,
                target,
                key,
                current,
                Duration::from_secs_f64(a.timeout_s),
            )?;
            println!(
                "signing key {} set on system {} component {}: its heartbeats are signed with it",
                a.key.display(),
                target.system,
                target.component
            );
            Ok(())
        }
    }
}
