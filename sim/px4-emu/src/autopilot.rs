//! The emulated autopilot served on a UDP MAVLink port from its own thread.
//!
//! The owner (the simulator) writes the plant state and reads the command
//! through an [`AutopilotHandle`]; time comes from a [`Clock`], so the 1 s
//! offboard loss and the stream rates follow a sim clock.
//!
//! A second link to a ground station can be opened
//! ([`EmulatedAutopilot::spawn_with_gcs`], e.g. `udpout:127.0.0.1:14550`
//! for QGroundControl): everything the autopilot sends goes out on both
//! links, and what the ground station sends is handled as PX4 handles a
//! second MAVLink instance, its replies going back to it.
//!
//! Signing as PX4 does it: open the autopilot's link with
//! [`px4_signing`] (the key PX4 would read from its SD card) and it signs
//! every frame it sends and drops unsigned or wrongly signed frames, except
//! the messages PX4 always accepts unsigned ([`PX4_UNSIGNED_ALLOWLIST`]); a
//! SETUP_SIGNING that the emulator accepts ([`crate::SigningChange`])
//! changes or clears the key of the link it came on. The ground-station
//! link is opened as given (unsigned on the simulator's loopback port).
//!
//! Two faults of the link and of PX4 itself can be injected through the
//! handle: a cut link ([`AutopilotHandle::set_link_cut`]: no datagram is
//! taken in or sent out, while the autopilot keeps running, so its
//! offboard-loss failsafe triggers as PX4's would) and a failsafe
//! ([`AutopilotHandle::failsafe`]: Hold on its own).
//!
//! ```no_run
//! use std::sync::Arc;
//! use uam_mavlink_link::LinkConfig;
//! use uam_px4_emu::{EmulatedAutopilot, EmulatorConfig, PlantState, WallClock};
//! // PX4 SITL style: push to the companion's port 14540.
//! let ap = EmulatedAutopilot::spawn(
//!     &LinkConfig::new("udpout:127.0.0.1:14540", 1, 1),
//!     EmulatorConfig::default(),
//!     Arc::new(WallClock::new()),
//! )?;
//! let handle = ap.handle();
//! handle.set_plant(PlantState::default());
//! let cmd = handle.command(); // velocity to follow, ENU
//! # Ok::<(), uam_px4_emu::Error>(())
//! ```

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use uam_mavlink_link::MavHeader;
use uam_mavlink_link::mavlink::dialects::common::{MavMessage, MavResult};

use uam_mavlink_link::messages::VelocitySetpoint;
use uam_mavlink_link::{LinkConfig, LinkStats, MavLink, SigningSettings};

use crate::clock::Clock;
use crate::emulator::{
    AutopilotCommand, EmulatorConfig, EmulatorStats, PilotAction, PlantState, Px4Emulator,
    SigningChange,
};

/// Messages PX4 accepts unsigned on every link while signing is active
/// (`mavlink_sign_control.cpp`, `unsigned_messages`): HEARTBEAT and
/// RADIO_STATUS. ADSB_VEHICLE and COLLISION pass unsigned only on a link
/// configured for a traffic receiver, which the emulator has not.
pub const PX4_UNSIGNED_ALLOWLIST: [u32; 2] = [0, 109];

/// PX4's signing with `key`: every frame sent signed (link id 0, PX4's first
/// MAVLink instance), only frames signed with `key` accepted, besides
/// [`PX4_UNSIGNED_ALLOWLIST`].
pub fn px4_signing(key: [u8; 32]) -> SigningSettings {
    let mut s = SigningSettings::with_key(key, 0);
    s.accept_unsigned_ids = PX4_UNSIGNED_ALLOWLIST.to_vec();
    s
}

/// Applies a SETUP_SIGNING's change to the link it came on.
fn apply_signing(link: &MavLink, change: Option<SigningChange>) {
    match change {
        Some(SigningChange::Key(key)) => link.set_signing(Some(&px4_signing(key))),
        Some(SigningChange::Disabled) => link.set_signing(None),
        None => {}
    }
}
use crate::error::{Error, Result};

/// How long the server thread waits for a datagram before it ticks anyway (wall time).
const POLL: Duration = Duration::from_millis(1);

/// Status of the emulated autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotStatus {
    /// Command for the plant (mode, armed, velocity setpoint in ENU).
    pub command: AutopilotCommand,
    /// Counters of the state machine.
    pub stats: EmulatorStats,
    /// Counters of the link.
    pub link: LinkStats,
    /// Clock time of the last update, ns.
    pub now_ns: u64,
    /// The last pilot action applied and its result.
    pub last_pilot: Option<(PilotAction, MavResult)>,
    /// The last velocity setpoint received on the link (ENU) and the clock
    /// time it arrived, ns; whatever the mode.
    pub wire_setpoint: Option<(u64, VelocitySetpoint)>,
    /// When the current mode first went out on the link (HEARTBEAT or
    /// CURRENT_MODE), clock ns; `None` before (see
    /// [`Px4Emulator::mode_announced_ns`]).
    pub mode_announced_ns: Option<u64>,
    /// Whether the position estimate is valid (fresh external vision, or EV
    /// not required).
    pub position_valid: bool,
    /// True while the link is cut.
    pub link_cut: bool,
    /// Datagrams received and thrown away, and messages not sent, while the link was cut.
    pub dropped_while_cut: u64,
    /// Counters of the ground-station link, if there is one.
    pub gcs_link: Option<LinkStats>,
}

struct Shared {
    plant: PlantState,
    status: AutopilotStatus,
    pilot: Vec<PilotAction>,
    link_cut: bool,
    failsafes: u32,
}

/// Shared access to a running emulated autopilot; cheap to clone.
#[derive(Clone)]
pub struct AutopilotHandle {
    shared: Arc<Mutex<Shared>>,
}

impl AutopilotHandle {
    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Supplies the plant state that the telemetry streams report.
    pub fn set_plant(&self, plant: PlantState) {
        self.lock().plant = plant;
    }

    /// The current command for the plant.
    pub fn command(&self) -> AutopilotCommand {
        self.lock().status.command
    }

    /// The pilot moves an RC switch; applied by the server thread at its
    /// next turn (within a millisecond), result in [`AutopilotStatus::last_pilot`].
    pub fn pilot(&self, action: PilotAction) {
        self.lock().pilot.push(action);
    }

    /// Mode, armed flag, setpoint and counters.
    pub fn status(&self) -> AutopilotStatus {
        self.lock().status
    }

    /// Cuts the link (`true`) or restores it: while cut, datagrams that
    /// arrive are thrown away unread and nothing is sent (heartbeats,
    /// telemetry, ACKs); the autopilot itself keeps running.
    pub fn set_link_cut(&self, cut: bool) {
        self.lock().link_cut = cut;
    }

    /// Triggers a failsafe: the autopilot leaves its mode for Hold at its
    /// next turn (within a millisecond).
    pub fn failsafe(&self) {
        self.lock().failsafes += 1;
    }
}

/// A [`Px4Emulator`] served on a MAVLink link by a background thread.
/// Dropping it stops the thread.
pub struct EmulatedAutopilot {
    handle: AutopilotHandle,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    gcs: Option<Gcs>,
    local_addr: Option<SocketAddr>,
}

/// The ground-station link and its reader thread.
struct Gcs {
    link: Arc<MavLink>,
    inbox: Inbox,
    reader: Option<JoinHandle<()>>,
}

/// Messages the ground station sent, not yet handled.
type Inbox = Arc<Mutex<Vec<(MavHeader, MavMessage)>>>;

/// How long the ground-station reader waits for a datagram before it looks
/// at the stop flag (wall time).
const GCS_POLL: Duration = Duration::from_millis(50);

impl EmulatedAutopilot {
    /// Opens `link` (e.g. `udpin:127.0.0.1:0` to serve an ephemeral port, or
    /// `udpout:127.0.0.1:14540` to push to a companion) and starts serving.
    pub fn spawn(link: &LinkConfig, config: EmulatorConfig, clock: Arc<dyn Clock>) -> Result<Self> {
        Self::spawn_with_gcs(link, None, config, clock)
    }

    /// [`EmulatedAutopilot::spawn`] with a second link to a ground station
    /// (`gcs`, e.g. `udpout:127.0.0.1:14550`), which a link cut
    /// ([`AutopilotHandle::set_link_cut`]) does not touch.
    pub fn spawn_with_gcs(
        link: &LinkConfig,
        gcs: Option<&LinkConfig>,
        config: EmulatorConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<Self> {
        let link = MavLink::open(link)?;
        let gcs = gcs.map(MavLink::open).transpose()?.map(Arc::new);
        let local_addr = link.local_addr();
        let emulator = Px4Emulator::new(config);
        let shared = Arc::new(Mutex::new(Shared {
            plant: PlantState::default(),
            status: AutopilotStatus {
                command: emulator.command(),
                stats: emulator.stats(),
                link: link.stats(),
                now_ns: clock.now_ns(),
                last_pilot: None,
                wire_setpoint: None,
                mode_announced_ns: None,
                position_valid: emulator.position_valid(clock.now_ns()),
                link_cut: false,
                dropped_while_cut: 0,
                gcs_link: gcs.as_ref().map(|g| g.stats()),
            },
            pilot: Vec::new(),
            link_cut: false,
            failsafes: 0,
        }));
        let handle = AutopilotHandle { shared };
        let stop = Arc::new(AtomicBool::new(false));
        // The ground station's datagrams are read on a thread of their own,
        // so that the server's loop never waits on a second socket.
        let gcs = match gcs {
            None => None,
            Some(g) => {
                let inbox = Arc::new(Mutex::new(Vec::new()));
                let reader = {
                    let (g, inbox, stop) = (g.clone(), inbox.clone(), stop.clone());
                    std::thread::Builder::new()
                        .name("emulated-px4-gcs".into())
                        .spawn(move || {
                            while !stop.load(Ordering::Relaxed) {
                                if let Ok(Some(m)) = g.recv_timeout(GCS_POLL) {
                                    inbox.lock().unwrap_or_else(|p| p.into_inner()).push(m);
                                }
                            }
                        })
                        .map_err(Error::Spawn)?
                };
                Some(Gcs {
                    link: g,
                    inbox,
                    reader: Some(reader),
                })
            }
        };
        let thread = {
            let (handle, stop) = (handle.clone(), stop.clone());
            let gcs_link = gcs.as_ref().map(|g| (g.link.clone(), g.inbox.clone()));
            std::thread::Builder::new()
                .name("emulated-px4".into())
                .spawn(move || serve(link, gcs_link, emulator, clock, handle, stop))
                .map_err(Error::Spawn)?
        };
        Ok(Self {
            handle,
            stop,
            thread: Some(thread),
            gcs,
            local_addr,
        })
    }

    /// The bound UDP address (read the ephemeral port from it).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local_addr
    }

    /// A handle to the plant state and the command.
    pub fn handle(&self) -> AutopilotHandle {
        self.handle.clone()
    }

    /// Stops the server thread and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(t) = self.gcs.as_mut().and_then(|g| g.reader.take()) {
            let _ = t.join();
        }
    }

    /// The ground-station link's local address, if there is one.
    pub fn gcs_local_addr(&self) -> Option<SocketAddr> {
        self.gcs.as_ref()?.link.local_addr()
    }
}

impl Drop for EmulatedAutopilot {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn send_all(link: &MavLink, msgs: &[MavMessage]) {
    for m in msgs {
        // A failed send is counted by the link; the autopilot keeps running.
        let _ = link.send(m);
    }
}

fn serve(
    link: MavLink,
    gcs: Option<(Arc<MavLink>, Inbox)>,
    mut emulator: Px4Emulator,
    clock: Arc<dyn Clock>,
    handle: AutopilotHandle,
    stop: Arc<AtomicBool>,
) {
    let mut last_pilot = None;
    let mut dropped = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let received = link.recv_timeout(POLL);
        let cut = handle.lock().link_cut;
        if let Ok(Some((header, msg))) = received {
            if cut {
                dropped += 1;
            } else {
                let replies = emulator.handle(clock.now_ns(), &header, &msg);
                send_all(&link, &replies);
                apply_signing(&link, emulator.take_signing_change());
            }
        }
        if let Some((g, inbox)) = &gcs {
            let pending = std::mem::take(&mut *inbox.lock().unwrap_or_else(|p| p.into_inner()));
            for (header, msg) in pending {
                let replies = emulator.handle(clock.now_ns(), &header, &msg);
                send_all(g, &replies);
                apply_signing(g, emulator.take_signing_change());
            }
        }
        let now = clock.now_ns();
        let (actions, failsafes) = {
            let mut sh = handle.lock();
            (
                std::mem::take(&mut sh.pilot),
                std::mem::take(&mut sh.failsafes),
            )
        };
        for a in actions {
            last_pilot = Some((a, emulator.pilot(now, a)));
        }
        for _ in 0..failsafes {
            emulator.failsafe(now);
        }
        let plant = handle.lock().plant;
        let out = emulator.tick(now, &plant);
        if cut {
            dropped += out.len() as u64;
        } else {
            send_all(&link, &out);
        }
        if let Some((g, _)) = &gcs {
            send_all(g, &out);
        }
        let status = AutopilotStatus {
            command: emulator.command(),
            stats: emulator.stats(),
            link: link.stats(),
            now_ns: now,
            last_pilot,
            wire_setpoint: emulator.last_setpoint(),
            mode_announced_ns: emulator.mode_announced_ns(),
            position_valid: emulator.position_valid(now),
            link_cut: cut,
            dropped_while_cut: dropped,
            gcs_link: gcs.as_ref().map(|(g, _)| g.stats()),
        };
        handle.lock().status = status;
    }
}
