//! `uam launch`: the vehicle's whole set of services (recorder, mocap
//! client, estimator, planner, arm driver, MAVLink bridge), each under its
//! unit's policy, without systemd ([`uam_sitl::launcher::launch`]).

use uam_sitl::launcher::{self, LaunchArgs};

/// Runs `uam launch` until interrupted or no service is left.
pub fn run(a: LaunchArgs) -> anyhow::Result<()> {
    launcher::launch(a)
}
