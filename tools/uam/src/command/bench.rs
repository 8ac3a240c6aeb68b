//! `uam bench`: the latency, scaling, chain and planner benchmarks ([`uam_bench`]).

use uam_bench::BenchCommand;

/// Runs a benchmark command.
pub fn run(c: BenchCommand) -> anyhow::Result<()> {
    uam_bench::run(c)
}
