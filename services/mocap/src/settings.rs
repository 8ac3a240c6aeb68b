//! The airframe's `[mocap]` table in the protocol clients' terms, and log
//! texts that name the configuration key behind a connection error.

use std::net::Ipv4Addr;
use std::time::Duration;

use uam_config::{Airframe, MocapKind, MocapUpAxis, VrpnMode};
use uam_kinematics::frames::{MocapWorld, UpAxis};
use uam_mocap_proto::natnet::{NatNetClient, NatNetConfig};
use uam_mocap_proto::vrpn::{ConnectMode, VrpnClient, VrpnConfig};
use uam_mocap_proto::{ClientError, MocapClient};

/// Index of the vehicle's rigid body in [`Settings::names`] and in
/// `BodySample::body`.
pub const BODY: usize = 0;
/// Index of the target's rigid body.
pub const TARGET: usize = 1;

/// Limit on one connection attempt (socket connect plus the protocol's
/// handshake), so that a stop is never held up for long.
pub const CONNECT_TIMEOUT: Duration = Duration::from_millis(1500);

/// Why the airframe gives no mocap source.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingsError {
    /// `mocap.kind = "none"`: this airframe has no motion-capture system.
    #[error(
        "mocap.kind = \"none\": this airframe has no motion-capture system; set mocap.kind \
         (vrpn | natnet), mocap.host, mocap.body and mocap.target (e.g. --set mocap.kind=vrpn)"
    )]
    NoMocap,
}

/// The protocol client's configuration.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A VRPN tracker server.
    Vrpn(VrpnConfig),
    /// A NatNet (Motive) server.
    NatNet(NatNetConfig),
}

/// Everything the service takes from `[mocap]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The kind, for logs and health.
    pub kind: MocapKind,
    /// The server host as configured.
    pub host: String,
    /// The client's configuration.
    pub source: Source,
    /// Rigid-body names: [`BODY`], [`TARGET`].
    pub names: [String; 2],
    /// The mocap world in ENU.
    pub world: MocapWorld,
    /// Configured latency (`mocap.latency_ms`), ns.
    pub latency_ns: u64,
}

impl Settings {
    /// The settings of `airframe`'s `[mocap]` (validated at load).
    pub fn from_airframe(airframe: &Airframe) -> Result<Self, SettingsError> {
        let m = &airframe.mocap;
        let names = [m.body.clone(), m.target.clone()];
        let source = match m.kind {
            MocapKind::None => return Err(SettingsError::NoMocap),
            MocapKind::Vrpn => {
                let mut c = VrpnConfig::new(m.host.clone(), names.clone());
                c.port = m.port;
                c.mode = match m.vrpn_mode {
                    VrpnMode::Tcp => ConnectMode::Tcp,
                    VrpnMode::Udp => ConnectMode::UdpRequest,
                };
                c.connect_timeout = CONNECT_TIMEOUT;
                // A report missing for three frames at the configured rate
                // reads as untracked (VRPN servers send nothing for a lost body).
                let frame = Duration::from_secs_f64(1.0 / airframe.rates.mocap_hz);
                c.untracked_after = (frame * 3).max(Duration::from_millis(20));
                Source::Vrpn(c)
            }
            MocapKind::Natnet => Source::NatNet(NatNetConfig {
                server: m.host.clone(),
                command_port: m.command_port,
                data_port: m.data_port,
                multicast_group: m.multicast.clone(),
                local_interface: Ipv4Addr::UNSPECIFIED,
                bodies: names.to_vec(),
                connect_timeout: CONNECT_TIMEOUT,
                ..NatNetConfig::default()
            }),
        };
        Ok(Settings {
            kind: m.kind,
            host: m.host.clone(),
            source,
            names,
            world: MocapWorld {
                up: match m.up_axis {
                    MocapUpAxis::Z => UpAxis::Z,
                    MocapUpAxis::Y => UpAxis::Y,
                },
                offset_m: m.world_offset_m,
                yaw_rad: m.world_yaw_deg.to_radians(),
            },
            latency_ns: (m.latency_ms * 1e6).round() as u64,
        })
    }

    /// Where the client connects, with the keys that say so:
    /// `mocap.host = "h", mocap.port = 3883`.
    pub fn address_keys(&self) -> String {
        match &self.source {
            Source::Vrpn(c) => format!("mocap.host = {:?}, mocap.port = {}", c.host, c.port),
            Source::NatNet(c) if c.multicast_group.is_empty() => format!(
                "mocap.host = {:?}, mocap.command_port = {}",
                c.server, c.command_port
            ),
            Source::NatNet(c) => format!(
                "mocap.host = {:?}, mocap.command_port = {}, mocap.multicast = {:?}, \
                 mocap.data_port = {}",
                c.server, c.command_port, c.multicast_group, c.data_port
            ),
        }
    }

    /// Connects a client (blocking, at most about [`CONNECT_TIMEOUT`]).
    pub fn connect(&self) -> Result<Box<dyn MocapClient>, ClientError> {
        Ok(match &self.source {
            Source::Vrpn(c) => Box::new(VrpnClient::connect(c.clone())?),
            Source::NatNet(c) => Box::new(NatNetClient::connect(c.clone())?),
        })
    }

    /// A log line for a failed connection attempt that names the key and
    /// value to look at.
    pub fn explain_connect_error(&self, e: &ClientError) -> String {
        let kind = self.kind.name();
        match e {
            ClientError::UnknownBody { name, offered } => {
                let key = if *name == self.names[BODY] {
                    "mocap.body"
                } else {
                    "mocap.target"
                };
                format!(
                    "{key} = {name:?}: the server has no rigid body named {name:?} (it offers: {})",
                    if offered.is_empty() {
                        "none"
                    } else {
                        offered.as_str()
                    }
                )
            }
            ClientError::Io { .. } => format!(
                "{}: cannot reach the {kind} server: {e}",
                self.address_keys()
            ),
            ClientError::Silent { .. } => format!(
                "{}: the {kind} server does not answer: {e}",
                self.address_keys()
            ),
            ClientError::Protocol(_) => format!(
                "{}: the peer does not speak {kind}: {e}",
                self.address_keys()
            ),
        }
    }

    /// The gist of `e` for the health detail (48 bytes in all).
    pub fn short_reason(&self, e: &ClientError) -> String {
        let mut s = match e {
            ClientError::UnknownBody { name, .. } => format!("no body {name:?}"),
            ClientError::Io { source, .. } => source.to_string(),
            ClientError::Silent { .. } => "no answer".to_string(),
            ClientError::Protocol(_) => format!("not {}", self.kind.name()),
        };
        if s.len() > 24 {
            let mut end = 24;
            while !s.is_char_boundary(end) {
                end -= 1;
            }
            s.truncate(end);
        }
        s
    }

    /// A log line for a connection lost after it was made.
    pub fn explain_lost(&self, e: &ClientError) -> String {
        format!(
            "{} connection to {} lost: {e}",
            self.kind.name(),
            self.address_keys()
        )
    }
}
