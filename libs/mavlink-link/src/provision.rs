//! Giving an autopilot its MAVLink 2 signing key with `SETUP_SIGNING`, as
//! the PX4 user guide ("MAVLink Message Signing") describes: the message
//! (id 256) carries the 32-byte key and an initial timestamp; PX4 takes it
//! when it is broadcast or addressed to it and the vehicle is disarmed;
//! once a key is active, only a `SETUP_SIGNING` signed with that key
//! changes it. [`setup_signing`] then checks the result: the autopilot's
//! next heartbeats must be signed with the new key.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mavlink::dialects::common::{MavMessage, SETUP_SIGNING_DATA};

use crate::LinkError;
use crate::link::{LinkConfig, MavLink, SigningSettings};
use crate::messages::{Target, onboard_heartbeat};

/// Seconds from the Unix epoch to 2015-01-01 00:00 UTC, the epoch of MAVLink
/// signing timestamps.
const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;

/// Now as a MAVLink signing timestamp: units of 10 µs since 2015-01-01 00:00 UTC.
pub fn signing_timestamp_now() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    us.saturating_sub(SIGNING_EPOCH_UNIX_S * 1_000_000) / 10
}

/// The `SETUP_SIGNING` that gives `target` the key `key`, stamped now.
pub fn setup_signing_message(target: Target, key: [u8; 32]) -> MavMessage {
    MavMessage::SETUP_SIGNING(SETUP_SIGNING_DATA {
        initial_timestamp: signing_timestamp_now(),
        target_system: target.system,
        target_component: target.component,
        secret_key: key,
    })
}

/// Sends `key` to the autopilot `target` at `url` (a ground station's ids,
/// 255/190), signing the message with `current` when the autopilot already
/// has a key, and waits up to `timeout` for a heartbeat of `target` signed
/// with the new key. Before that it waits for any heartbeat of `target`
/// (sending its own every 200 ms, so that a `udpin` autopilot learns where
/// to answer).
pub fn setup_signing(
    url: &str,
    target: Target,
    key: [u8; 32],
    current: Option<[u8; 32]>,
    timeout: Duration,
) -> Result<(), LinkError> {
    let mut cfg = LinkConfig::new(url, 255, 190);
    cfg.peer_ids = Some((target.system, target.component));
    cfg.signing = current.map(|k| SigningSettings::with_key(k, 0));
    let link = MavLink::open(&cfg)?;
    let from_target = |h: &crate::MavHeader| {
        h.system_id == u32::from(target.system) && h.component_id == target.component
    };
    let wait_heartbeat = |link: &MavLink, what: &str| -> Result<(), LinkError> {
        let deadline = Instant::now() + timeout;
        let mut next_beat = Instant::now();
        while Instant::now() < deadline {
            if Instant::now() >= next_beat {
                link.send(&onboard_heartbeat())?;
                next_beat += Duration::from_millis(200);
            }
            if let Some((h, MavMessage::HEARTBEAT(_))) =
                link.recv_timeout(Duration::from_millis(20))?
                && from_target(&h)
            {
                return Ok(());
            }
        }
        Err(LinkError::NoAnswer(format!(
            "no {what}heartbeat of system {} component {} on {url} within {:.1} s",
            target.system,
            target.component,
            timeout.as_secs_f64()
        )))
    };
    wait_heartbeat(&link, "").map_err(|e| {
        // A `udpin` autopilot with a key replies only to frames signed with it.
        LinkError::NoAnswer(format!(
            "{e} (an autopilot with a key active answers only frames signed with it: \
             give it as the current key)"
        ))
    })?;
    link.send(&setup_signing_message(target, key))?;
    // The check runs on a link opened anew with the new key, which accepts
    // only frames signed with it: a serial link keeps the signing it was
    // opened with, so the old one could not check it.
    drop(link);
    cfg.signing = Some(SigningSettings::with_key(key, 0));
    let link = MavLink::open(&cfg)?;
    wait_heartbeat(&link, "signed ").map_err(|e| {
        LinkError::NoAnswer(format!(
            "{e}: the autopilot did not take the key (armed? a key already active: \
             give it as the current key)"
        ))
    })
}
