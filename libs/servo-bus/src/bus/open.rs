//! Opening a bus from a description, for drivers that pick the bus kind
//! from configuration.

use super::{AkBus, AkBusConfig, DynamixelBus, DynamixelBusConfig, ServoBus};
use crate::error::Result;
use crate::slcan::Bitrate;
use crate::transport::{SerialConfig, SlcanTransport, SocketCanTransport};

/// Which bus to open, and how.
#[derive(Debug, Clone, PartialEq)]
pub enum BusSpec {
    /// Dynamixel Protocol 2.0 on a serial port.
    Dynamixel {
        /// The serial port.
        serial: SerialConfig,
        /// Joints, ticks, retries.
        config: DynamixelBusConfig,
    },
    /// AK motors through an SLCAN adapter on a serial port.
    AkSlcan {
        /// The adapter's serial port.
        serial: SerialConfig,
        /// CAN bitrate set with `Sn`.
        bitrate: Bitrate,
        /// Joints, ranges, gains, retries.
        config: AkBusConfig,
    },
    /// AK motors on a SocketCAN interface (bitrate set up by the system).
    AkSocketCan {
        /// Interface name, e.g. `can0`.
        iface: String,
        /// Joints, ranges, gains, retries.
        config: AkBusConfig,
    },
}

/// Opens the described bus (not yet started: call [`ServoBus::start`]).
pub fn open_bus(spec: &BusSpec) -> Result<Box<dyn ServoBus>> {
    Ok(match spec {
        BusSpec::Dynamixel { serial, config } => {
            Box::new(DynamixelBus::open(serial, config.clone())?)
        }
        BusSpec::AkSlcan {
            serial,
            bitrate,
            config,
        } => Box::new(AkBus::new(
            SlcanTransport::open(serial, *bitrate)?,
            config.clone(),
        )?),
        BusSpec::AkSocketCan { iface, config } => Box::new(AkBus::new(
            SocketCanTransport::open(iface)?,
            config.clone(),
        )?),
    })
}
