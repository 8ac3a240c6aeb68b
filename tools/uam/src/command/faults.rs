//! `uam faults`: the fault campaign in SITL ([`uam_sitl::campaign`]).

use crate::exit;
use uam_sitl::campaign::{self, FaultsArgs};

/// Runs the campaign; the exit status says whether every goal was met.
pub fn run(a: FaultsArgs) -> anyhow::Result<u8> {
    Ok(if campaign::run(a)? {
        exit::OK
    } else {
        exit::NOT_MET
    })
}
