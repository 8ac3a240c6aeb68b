//! Airframe and scenario configuration of the UAM flight stack: the TOML
//! schema and its validation.
//!
//! An airframe file (`airframes/*.toml`) describes one vehicle: the arm's DH
//! table and mount, link masses and CoGs, joint limits and velocity bounds,
//! task gains and planner mode, the servo bus, the MAVLink link, rates and
//! staleness timeouts. A scenario file (`scenarios/*.toml`) describes one SITL
//! experiment in two tables: `[mission]` ([`Mission`]), all the flight
//! planner reads, and `[sim]` ([`scenario::Sim`]), the world only the
//! simulator plays; [`Mission::load`] reads the one table alone. Both files
//! are validated at load: unknown keys and non-finite
//! numbers are rejected, and every error names the file, the key and the
//! broken rule:
//!
//! The airframe's settings in the types of the libraries that use them
//! (the codec and math crates know nothing of this schema): [`model`] for
//! `uam-kinematics` ([`FromAirframe`] for its `UamModel`), [`bus`] for
//! `uam-servo-bus`.
//!
//! ```
//! let err = uam_config::Airframe::paper_with(&["arm.joints[2].limit_rad=[1.0, 0.5]".into()])
//!     .unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "airframes/paper-uam.toml: arm.joints[2].limit_rad: lower 1 > upper 0.5"
//! );
//! ```

pub mod airframe;
pub mod bus;
mod error;
mod load;
pub mod mission;
pub mod model;
pub mod override_latch;
pub mod scenario;
mod validate;

pub use airframe::{
    Airframe, AkParams, Arm, Body, Bus, BusKind, Estimator, Gripper, Joint, Mavlink, Mocap,
    MocapKind, MocapUpAxis, Planner, PlannerMode, Rates, Recorder, RecorderCompression,
    RuntimeWait, SolverBackend, Timeouts, VrpnMode, Zenoh, ZenohMode,
};
pub use error::ConfigError;
pub use mission::Mission;
pub use model::FromAirframe;
pub use scenario::Scenario;

use std::path::Path;

/// The shipped airframe of the paper's UAM (Tables I and II).
pub const PAPER_AIRFRAME_TOML: &str = include_str!("../airframes/paper-uam.toml");
/// Label of the shipped airframe in errors and logs.
pub const PAPER_AIRFRAME_NAME: &str = "airframes/paper-uam.toml";
/// The shipped scenario of the paper's experiment.
pub const PAPER_SCENARIO_TOML: &str = include_str!("../scenarios/grasp-moving-target.toml");
/// Label of the shipped scenario in errors and logs.
pub const PAPER_SCENARIO_NAME: &str = "scenarios/grasp-moving-target.toml";

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|cause| ConfigError::Io {
        file: path.display().to_string(),
        cause,
    })
}

/// Reads the file at `path` and hands its text and its label for errors
/// to `parse`.
fn read_with<T>(
    path: &Path,
    parse: impl FnOnce(&str, &str) -> Result<T, ConfigError>,
) -> Result<T, ConfigError> {
    parse(&read(path)?, &path.display().to_string())
}

/// Scenario TOML as a table, overrides applied, refused when it still has
/// the tables of the layout before `[mission]` and `[sim]`.
fn scenario_table(
    text: &str,
    file: &str,
    overrides: &[String],
) -> Result<toml::Table, ConfigError> {
    let table = load::table(text, file, overrides)?;
    load::check_moved(&table, file, load::MOVED_SCENARIO_TABLES)?;
    Ok(table)
}

impl Airframe {
    /// Parses and validates airframe TOML; `file` labels errors.
    pub fn from_toml(text: &str, file: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut a: Airframe = load::parse(text, file, overrides)?;
        for (i, j) in a.arm.joints.iter_mut().enumerate() {
            if j.servo_id.is_none() {
                j.servo_id = Some(u8::try_from(i + 1).unwrap_or(u8::MAX));
            }
        }
        validate::airframe(&a, file)?;
        Ok(a)
    }

    /// Loads and validates an airframe file, with `--set` overrides.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        Self::from_toml(&read(path)?, &path.display().to_string(), overrides)
    }

    /// The shipped paper airframe.
    pub fn paper() -> Self {
        match Self::paper_with(&[]) {
            Ok(a) => a,
            Err(e) => panic!("the shipped airframe is invalid: {e}"),
        }
    }

    /// The shipped paper airframe with overrides.
    pub fn paper_with(overrides: &[String]) -> Result<Self, ConfigError> {
        Self::from_toml(PAPER_AIRFRAME_TOML, PAPER_AIRFRAME_NAME, overrides)
    }

    /// Number of arm joints.
    pub fn joint_count(&self) -> usize {
        self.arm.joints.len()
    }

    /// Lower and upper bounds of ξ_c = [Ṗ_b (3), ψ̇_b, q̇ (n)].
    pub fn xi_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![
            self.body.velocity_mps[0][0],
            self.body.velocity_mps[1][0],
            self.body.velocity_mps[2][0],
            self.body.yaw_rate_radps[0],
        ];
        let mut hi = vec![
            self.body.velocity_mps[0][1],
            self.body.velocity_mps[1][1],
            self.body.velocity_mps[2][1],
            self.body.yaw_rate_radps[1],
        ];
        for j in &self.arm.joints {
            lo.push(j.velocity_radps[0]);
            hi.push(j.velocity_radps[1]);
        }
        (lo, hi)
    }
}

impl Scenario {
    /// Parses and validates scenario TOML; `file` labels errors. With an
    /// airframe, the joint angles (initial and preferred) are checked
    /// against it.
    pub fn from_toml(
        text: &str,
        file: &str,
        overrides: &[String],
        airframe: Option<&Airframe>,
    ) -> Result<Self, ConfigError> {
        let s: Scenario = load::deserialize(scenario_table(text, file, overrides)?, file, "")?;
        validate::scenario(&s, file, airframe)?;
        Ok(s)
    }

    /// Loads and validates a scenario file.
    pub fn load(
        path: &Path,
        overrides: &[String],
        airframe: Option<&Airframe>,
    ) -> Result<Self, ConfigError> {
        read_with(path, |text, file| {
            Self::from_toml(text, file, overrides, airframe)
        })
    }

    /// The shipped scenario of the paper's experiment.
    pub fn paper(airframe: Option<&Airframe>) -> Result<Self, ConfigError> {
        Self::from_toml(PAPER_SCENARIO_TOML, PAPER_SCENARIO_NAME, &[], airframe)
    }
}

impl Mission {
    /// Parses and validates the `[mission]` table of scenario TOML, and
    /// nothing else of it; `file` labels errors, which name keys from the
    /// top of the file (`mission.phases.grasp_tolerance_m`), as do
    /// `overrides`. With an airframe, the preferred posture is checked
    /// against it.
    pub fn from_toml(
        text: &str,
        file: &str,
        overrides: &[String],
        airframe: Option<&Airframe>,
    ) -> Result<Self, ConfigError> {
        let table = load::section(scenario_table(text, file, overrides)?, "mission", file)?;
        let m: Mission = load::deserialize(table, file, "mission.")?;
        validate::mission(&m, file, airframe)?;
        Ok(m)
    }

    /// Loads and validates the mission of a scenario file.
    pub fn load(
        path: &Path,
        overrides: &[String],
        airframe: Option<&Airframe>,
    ) -> Result<Self, ConfigError> {
        read_with(path, |text, file| {
            Self::from_toml(text, file, overrides, airframe)
        })
    }

    /// The mission of the shipped scenario of the paper's experiment.
    pub fn paper(airframe: Option<&Airframe>) -> Result<Self, ConfigError> {
        Self::from_toml(PAPER_SCENARIO_TOML, PAPER_SCENARIO_NAME, &[], airframe)
    }
}
