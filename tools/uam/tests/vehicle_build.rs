//! The vehicle's `uam` (built with `--no-default-features`, as
//! docs/deployment.md says) carries no simulation, plotting or benchmark
//! code, while the default build (the README's `uam sitl`) has them.

use std::collections::BTreeSet;
use std::process::Command;

/// The packages `uam` links with `args`, from `cargo tree`.
fn linked(args: &[&str]) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--offline", "-p", "uam", "--edges", "normal"])
        .args(["--prefix", "none", "--format", "{p}"])
        .args(args)
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

const SIM_ONLY: [&str; 4] = ["uam-sitl", "uam-report", "uam-bench", "plotters"];

#[test]
fn the_vehicle_build_links_no_simulation_plotting_or_benchmarks() {
    let vehicle = linked(&["--no-default-features"]);
    for p in SIM_ONLY {
        assert!(!vehicle.contains(p), "the vehicle's uam links {p}");
    }
    for p in ["uam-runtime", "uam-record", "iceoryx2"] {
        assert!(vehicle.contains(p), "the vehicle's uam lacks {p}");
    }
    let default = linked(&[]);
    for p in SIM_ONLY {
        assert!(default.contains(p), "the default uam lacks {p}");
    }
}
