//! Where the launcher finds the processes it starts.
//!
//! Installed on the vehicle (by `systemd/install.sh`), the service binaries
//! sit next to `uam` and are used as they are. Run from a source tree with
//! `cargo run --release --bin uam -- sitl`, cargo builds only `uam`, so the
//! launcher asks the same cargo to build the binaries it is about to start,
//! in the profile `uam` itself was built with, and takes their paths from
//! cargo's own build messages. The set built is the set started (one list,
//! [`crate::launcher::SERVICES`] plus the simulator), so a new service
//! is built as soon as the launcher starts it, and an edited service is
//! never run stale: cargo's up-to-date check makes the build a no-op when
//! nothing changed.
//!
//! The build selects the whole workspace and then the binaries
//! (`--workspace --bin NAME...`), as `cargo run --bin uam` does: cargo
//! resolves dependency features over the selected packages, so both builds
//! see the same features and the second one reuses every dependency the
//! first compiled. (`-p NAME` would resolve features over those packages
//! alone and compile most dependencies a second time.)

use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// How the binaries are found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// Next to the running `uam` (an install, or a workspace built before).
    Beside(PathBuf),
    /// Built by cargo first: `cargo` is the cargo that runs `uam`,
    /// `manifest_dir` the `uam` package's folder, `profile` its profile.
    Cargo {
        /// The cargo executable (`$CARGO`).
        cargo: PathBuf,
        /// The folder cargo runs in (`$CARGO_MANIFEST_DIR`).
        manifest_dir: PathBuf,
        /// The cargo profile (`dev`, `release` or a custom one).
        profile: String,
    },
}

/// Decides where the binaries come from: cargo when this process was
/// started by `cargo run` of the `uam` binary (cargo sets `CARGO`,
/// `CARGO_MANIFEST_DIR` and `CARGO_PKG_NAME` for the program it runs) and
/// `UAM_NO_BUILD` is unset; otherwise the folder of the running `uam`.
pub fn source() -> Result<Source> {
    source_with(|k| std::env::var_os(k))
}

/// The package of the `uam` binary: what `CARGO_PKG_NAME` says when cargo
/// runs it (this library is built into it, under another package name).
pub const UAM_PACKAGE: &str = "uam";

/// [`source`], with the environment read through `env`.
pub fn source_with(env: impl Fn(&str) -> Option<std::ffi::OsString>) -> Result<Source> {
    let exe = std::env::current_exe().context("locating the uam binary")?;
    let dir = exe
        .parent()
        .map(Path::to_path_buf)
        .context("the uam binary has no folder")?;
    let var = |k: &str| env(k).filter(|v| !v.is_empty());
    let run_by_cargo = var("CARGO_PKG_NAME").is_some_and(|n| n == UAM_PACKAGE);
    match (var("CARGO"), var("CARGO_MANIFEST_DIR")) {
        (Some(cargo), Some(manifest)) if run_by_cargo && var("UAM_NO_BUILD").is_none() => {
            Ok(Source::Cargo {
                cargo: cargo.into(),
                manifest_dir: manifest.into(),
                profile: profile_of(&dir),
            })
        }
        _ => Ok(Source::Beside(dir)),
    }
}

/// The cargo profile whose output folder is `dir` (`target/debug` is the
/// `dev` profile; every other profile's folder is named after it).
pub fn profile_of(dir: &Path) -> String {
    match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => "dev".into(),
        Some(name) => name.into(),
    }
}

/// The paths of the binaries `names`, building them first when `source`
/// says so.
pub fn resolve(source: &Source, names: &[&str], quiet: bool) -> Result<Vec<PathBuf>> {
    match source {
        Source::Beside(dir) => names.iter().map(|n| beside(dir, n)).collect(),
        Source::Cargo {
            cargo,
            manifest_dir,
            profile,
        } => {
            if !quiet {
                crate::say!(
                    "uam: building {} (cargo, profile {profile}) ...",
                    names.join(", ")
                );
            }
            let built = build(cargo, manifest_dir, profile, names)?;
            names
                .iter()
                .map(|n| {
                    built.get(*n).cloned().with_context(|| {
                        format!("cargo built no binary named {n} (is it a workspace member?)")
                    })
                })
                .collect()
        }
    }
}

fn beside(dir: &Path, name: &str) -> Result<PathBuf> {
    let p = dir.join(name);
    if p.is_file() {
        Ok(p)
    } else {
        bail!(
            "{name} not found next to uam (in {}): install the stack's binaries together \
             (systemd/install.sh), or run uam through cargo (`cargo run --release --bin uam -- ...`), \
             which builds them",
            dir.display()
        )
    }
}

/// Runs `cargo build` of the binaries `names` and returns the executables
/// it reports, by binary name. Cargo's progress and diagnostics go to our
/// stderr as they come.
/// Binaries that need a feature of their package to build.
const FEATURED: [(&str, &str); 1] = [("uam-zenoh-bridge", "uam-zenoh-bridge/zenoh")];

fn build(
    cargo: &Path,
    dir: &Path,
    profile: &str,
    names: &[&str],
) -> Result<BTreeMap<String, PathBuf>> {
    let mut cmd = Command::new(cargo);
    cmd.current_dir(dir)
        .args(["build", "--profile", profile, "--workspace"])
        .arg("--message-format=json-render-diagnostics");
    for n in names {
        cmd.args(["--bin", n]);
    }
    // Binaries behind a feature of their own package.
    for (bin, feature) in FEATURED {
        if names.contains(&bin) {
            cmd.args(["--features", feature]);
        }
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .with_context(|| format!("running {}", cargo.display()))?;
    let stdout = child.stdout.take().context("cargo's output")?;
    let mut built = BTreeMap::new();
    for line in BufReader::new(stdout).lines() {
        let line = line.context("reading cargo's output")?;
        if let Some((name, path)) = executable(&line) {
            built.insert(name, path);
        }
    }
    let status = child.wait().context("waiting for cargo")?;
    if !status.success() {
        bail!(
            "cargo build of {} failed ({status}); its errors are above",
            names.join(", ")
        );
    }
    Ok(built)
}

/// The binary name and path of one `compiler-artifact` message of cargo's
/// JSON output, if it reports an executable.
pub fn executable(line: &str) -> Option<(String, PathBuf)> {
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    if v["reason"] != "compiler-artifact" {
        return None;
    }
    let path = v["executable"].as_str()?;
    let name = v["target"]["name"].as_str()?;
    Some((name.to_string(), PathBuf::from(path)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of(
        pairs: &'static [(&'static str, &'static str)],
    ) -> impl Fn(&str) -> Option<std::ffi::OsString> {
        move |k| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.into())
    }

    #[test]
    fn cargo_run_of_the_uam_binary_builds_and_anything_else_uses_the_folder() {
        let cargo_run = &[
            ("CARGO", "/usr/bin/cargo"),
            ("CARGO_MANIFEST_DIR", "/src/tools/uam"),
            ("CARGO_PKG_NAME", "uam"),
        ];
        assert!(matches!(
            source_with(env_of(cargo_run)).unwrap(),
            Source::Cargo { .. }
        ));
        let other_package = &[
            ("CARGO", "/usr/bin/cargo"),
            ("CARGO_MANIFEST_DIR", "/src/tools/sitl"),
            ("CARGO_PKG_NAME", "uam-sitl"),
        ];
        assert!(matches!(
            source_with(env_of(other_package)).unwrap(),
            Source::Beside(_)
        ));
        let no_build = &[
            ("CARGO", "/usr/bin/cargo"),
            ("CARGO_MANIFEST_DIR", "/src/tools/uam"),
            ("CARGO_PKG_NAME", "uam"),
            ("UAM_NO_BUILD", "1"),
        ];
        assert!(matches!(
            source_with(env_of(no_build)).unwrap(),
            Source::Beside(_)
        ));
        assert!(matches!(
            source_with(env_of(&[])).unwrap(),
            Source::Beside(_)
        ));
    }

    #[test]
    fn the_profile_is_read_off_the_output_folder() {
        assert_eq!(profile_of(Path::new("/w/target/debug")), "dev");
        assert_eq!(profile_of(Path::new("/w/target/release")), "release");
        assert_eq!(profile_of(Path::new("/w/target/bench-fast")), "bench-fast");
    }

    #[test]
    fn an_executable_is_taken_from_a_compiler_artifact_message_only() {
        let bin = r#"{"reason":"compiler-artifact","target":{"name":"uam-planner","kind":["bin"]},"executable":"/w/target/release/uam-planner","fresh":true}"#;
        assert_eq!(
            executable(bin),
            Some((
                "uam-planner".into(),
                PathBuf::from("/w/target/release/uam-planner")
            ))
        );
        let lib = r#"{"reason":"compiler-artifact","target":{"name":"uam_planner","kind":["lib"]},"executable":null}"#;
        assert_eq!(executable(lib), None);
        assert_eq!(
            executable(r#"{"reason":"build-finished","success":true}"#),
            None
        );
        assert_eq!(executable("Compiling foo"), None);
    }

    #[test]
    fn a_missing_binary_beside_uam_is_an_error_naming_it_and_the_folder() {
        let dir = tempfile::tempdir().expect("temp dir");
        let e = resolve(&Source::Beside(dir.path().into()), &["uam-planner"], true)
            .expect_err("nothing is there");
        let text = format!("{e:#}");
        assert!(text.contains("uam-planner not found"), "{text}");
        assert!(text.contains(&dir.path().display().to_string()), "{text}");
    }
}
