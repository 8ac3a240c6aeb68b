//! Opening the Zenoh session of the `[zenoh]` table, and what it knows of
//! the link and of time.

use std::time::Duration;

use uam_config::Zenoh;
use zenoh::{Session, Wait};

use crate::settings::config_overrides;

/// What can go wrong with Zenoh.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// `zenoh.config_file` could not be read.
    #[error("zenoh.config_file {path}: {error}")]
    ConfigFile {
        /// The file.
        path: String,
        /// Why.
        error: String,
    },
    /// A key of the Zenoh configuration could not be set.
    #[error("zenoh configuration {key} = {value}: {error}")]
    Config {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// Why.
        error: String,
    },
    /// Opening the session, or declaring on it, failed.
    #[error("zenoh {what}: {error}")]
    Session {
        /// What was being done.
        what: String,
        /// Why.
        error: String,
    },
}

impl ZenohError {
    /// A session error while doing `what`.
    pub fn session(what: impl Into<String>, error: impl std::fmt::Display) -> Self {
        ZenohError::Session {
            what: what.into(),
            error: error.to_string(),
        }
    }
}

/// The Zenoh configuration of `z`: `zenoh.config_file` (or Zenoh's
/// defaults), then [`config_overrides`] over it.
pub fn config(z: &Zenoh) -> Result<zenoh::Config, ZenohError> {
    let mut c = if z.config_file.is_empty() {
        zenoh::Config::default()
    } else {
        zenoh::Config::from_file(&z.config_file).map_err(|e| ZenohError::ConfigFile {
            path: z.config_file.clone(),
            error: e.to_string(),
        })?
    };
    set(&mut c, config_overrides(z))?;
    Ok(c)
}

/// Sets each key of `settings` (a path and a JSON5 value) in `c`.
fn set(
    c: &mut zenoh::Config,
    settings: impl IntoIterator<Item = (&'static str, String)>,
) -> Result<(), ZenohError> {
    for (key, value) in settings {
        c.insert_json5(key, &value)
            .map_err(|e| ZenohError::Config {
                key,
                value: value.clone(),
                error: e.to_string(),
            })?;
    }
    Ok(())
}

/// Opens the session of `z`.
pub fn open(z: &Zenoh) -> Result<Session, ZenohError> {
    zenoh::open(config(z)?)
        .wait()
        .map_err(|e| ZenohError::session("open", e))
}

/// Now on the session's hybrid logical clock, ns since the Unix epoch.
pub fn now_ns(session: &Session) -> u64 {
    session.new_timestamp().get_time().to_duration().as_nanos() as u64
}

/// The time of a Zenoh timestamp, ns since the Unix epoch.
pub fn stamp_ns(ts: &zenoh::time::Timestamp) -> u64 {
    ts.get_time().to_duration().as_nanos() as u64
}

/// Other sessions (peers and routers) connected to `session` now.
pub fn links(session: &Session) -> u64 {
    let info = session.info();
    let peers = info.peers_zid().wait().count();
    let routers = info.routers_zid().wait().count();
    (peers + routers) as u64
}

/// Waits up to `timeout` until `session` is connected to another session;
/// true once it is.
pub fn wait_linked(session: &Session, timeout: Duration) -> bool {
    let end = std::time::Instant::now() + timeout;
    loop {
        if links(session) > 0 {
            return true;
        }
        if std::time::Instant::now() >= end {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Opens a Zenoh router listening on `listen` (`tcp/0.0.0.0:7447`), with
/// HLC timestamps on: the ground side that vehicles' bridges connect to,
/// and through which every client or peer of the router sees every
/// vehicle. Multicast scouting is off: vehicles find it by its address.
pub fn open_router(listen: &[String]) -> Result<Session, ZenohError> {
    let mut c = zenoh::Config::default();
    let items: Vec<String> = listen.iter().map(|e| format!("{e:?}")).collect();
    let settings = [
        ("mode", "\"router\"".to_string()),
        ("timestamping/enabled", "true".to_string()),
        ("listen/endpoints", format!("[{}]", items.join(", "))),
        ("scouting/multicast/enabled", "false".to_string()),
    ];
    set(&mut c, settings)?;
    zenoh::open(c)
        .wait()
        .map_err(|e| ZenohError::session("open the router", e))
}
