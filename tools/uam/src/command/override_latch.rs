//! `uam override status|clear`: the operator's side of the MAVLink bridge's
//! override latch (bench keys `mavlink.request_offboard`/`request_arm` only).
//!
//! A mode change the companion did not ask for latches an override: from
//! then on the bridge sends no mode or arm command, across stream gaps and
//! restarts, until an operator clears it here. The running bridge notices a
//! clear within 100 ms. The latch file is found as the bridge finds it
//! ([`uam_config::override_latch`]): `$RUNTIME_DIRECTORY`, `/run/uam`, the
//! airframe's `mavlink.override_dir`, or `--dir`.

use anyhow::{Context, Result};
use std::path::PathBuf;
use uam_config::Airframe;
use uam_config::override_latch::OverrideLatch;

/// Override latch commands.
#[derive(clap::Subcommand, Debug)]
pub enum OverrideCommand {
    /// Say whether an override is latched, and why.
    Status(OverrideArgs),
    /// Clear a latched override: the companion may ask for OFFBOARD (and
    /// arm) again. Only do this with the vehicle and the pilot ready.
    Clear(OverrideArgs),
}

/// Where the latch file is.
#[derive(clap::Args, Debug)]
pub struct OverrideArgs {
    /// Folder of the latch file (default: as the bridge finds it).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Airframe whose `mavlink.override_dir` is the last fallback.
    #[arg(long, value_name = "FILE", env = "UAM_AIRFRAME")]
    pub airframe: Option<PathBuf>,
}

fn latch(args: &OverrideArgs) -> Result<OverrideLatch> {
    if let Some(d) = &args.dir {
        return Ok(OverrideLatch::in_dir(d));
    }
    let configured = match &args.airframe {
        Some(p) => Airframe::load(p, &[])?.mavlink.override_dir,
        None => None,
    };
    OverrideLatch::locate(configured.as_deref()).context(
        "no folder for the override latch: set --dir (or $RUNTIME_DIRECTORY, or the \
         airframe's mavlink.override_dir)",
    )
}

/// What `status` prints for a latch state.
pub fn describe(latch: &OverrideLatch, reason: Option<&str>) -> String {
    match reason {
        Some(r) => format!("override latched ({}): {r}", latch.path().display()),
        None => format!("no override latched ({})", latch.path().display()),
    }
}

/// Runs an override command.
pub fn run(c: OverrideCommand) -> Result<()> {
    match c {
        OverrideCommand::Status(a) => {
            let l = latch(&a)?;
            println!("{}", describe(&l, l.read().as_deref()));
        }
        OverrideCommand::Clear(a) => {
            let l = latch(&a)?;
            let reason = l.read();
            if l.clear()
                .with_context(|| format!("clearing {}", l.path().display()))?
            {
                println!(
                    "override cleared ({}); it was: {}",
                    l.path().display(),
                    reason.unwrap_or_default()
                );
            } else {
                println!("{}", describe(&l, None));
            }
        }
    }
    Ok(())
}
