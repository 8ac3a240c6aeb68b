//! `uam launch`: the four onboard services alone, for bench use
//! ([`uam_sitl::launcher::launch`]).

use uam_sitl::launcher::{self, LaunchArgs};

/// Runs `uam launch` until interrupted or a service dies.
pub fn run(a: LaunchArgs) -> anyhow::Result<()> {
    launcher::launch(a)
}
