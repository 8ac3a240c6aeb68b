//! `uam sitl`: the paper's grasp experiment in SITL ([`uam_sitl::launcher`]).

use crate::exit;
use uam_sitl::launcher::{self, SitlArgs, Verdict};

/// Runs `uam sitl`; the exit status says whether the run met `--expect`.
pub fn run(a: SitlArgs) -> anyhow::Result<u8> {
    Ok(match launcher::sitl(a)? {
        Verdict::Met => exit::OK,
        Verdict::NotMet(_) => exit::NOT_MET,
    })
}
