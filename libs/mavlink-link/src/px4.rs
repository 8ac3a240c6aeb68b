//! PX4's `custom_mode` encoding of flight modes.
//!
//! PX4 packs its mode into the 32-bit `custom_mode` of HEARTBEAT (and takes
//! it from `param2`/`param3` of `MAV_CMD_DO_SET_MODE`): bits 0–15 are
//! reserved (zero), bits 16–23 are the main mode, bits 24–31 the sub mode
//! (used by the AUTO main mode).

/// PX4 main mode numbers (`PX4_CUSTOM_MAIN_MODE_*`).
pub mod main_mode {
    /// Manual.
    pub const MANUAL: u8 = 1;
    /// Altitude control.
    pub const ALTCTL: u8 = 2;
    /// Position control.
    pub const POSCTL: u8 = 3;
    /// Autonomous modes; the sub mode says which.
    pub const AUTO: u8 = 4;
    /// Acro.
    pub const ACRO: u8 = 5;
    /// Offboard: setpoints come from a companion computer.
    pub const OFFBOARD: u8 = 6;
    /// Stabilized.
    pub const STABILIZED: u8 = 7;
}

/// PX4 sub mode numbers of the AUTO main mode (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
pub mod auto_sub_mode {
    /// Ready.
    pub const READY: u8 = 1;
    /// Takeoff.
    pub const TAKEOFF: u8 = 2;
    /// Loiter ("Hold").
    pub const LOITER: u8 = 3;
    /// Mission.
    pub const MISSION: u8 = 4;
    /// Return to launch.
    pub const RTL: u8 = 5;
    /// Land.
    pub const LAND: u8 = 6;
}

/// A PX4 flight mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Px4Mode {
    /// MANUAL.
    Manual,
    /// ALTCTL.
    Altitude,
    /// POSCTL.
    Position,
    /// AUTO.READY.
    AutoReady,
    /// AUTO.TAKEOFF.
    AutoTakeoff,
    /// AUTO.LOITER, shown as "Hold" by ground stations.
    AutoLoiter,
    /// AUTO.MISSION.
    AutoMission,
    /// AUTO.RTL.
    AutoRtl,
    /// AUTO.LAND.
    AutoLand,
    /// ACRO.
    Acro,
    /// OFFBOARD.
    Offboard,
    /// STABILIZED.
    Stabilized,
    /// Any other combination, kept as received.
    Other {
        /// Main mode number (bits 16–23).
        main: u8,
        /// Sub mode number (bits 24–31).
        sub: u8,
    },
}

impl Px4Mode {
    /// The main and sub mode numbers of this mode.
    pub fn main_sub(self) -> (u8, u8) {
        use auto_sub_mode as a;
        use main_mode as m;
        match self {
            Self::Manual => (m::MANUAL, 0),
            Self::Altitude => (m::ALTCTL, 0),
            Self::Position => (m::POSCTL, 0),
            Self::AutoReady => (m::AUTO, a::READY),
            Self::AutoTakeoff => (m::AUTO, a::TAKEOFF),
            Self::AutoLoiter => (m::AUTO, a::LOITER),
            Self::AutoMission => (m::AUTO, a::MISSION),
            Self::AutoRtl => (m::AUTO, a::RTL),
            Self::AutoLand => (m::AUTO, a::LAND),
            Self::Acro => (m::ACRO, 0),
            Self::Offboard => (m::OFFBOARD, 0),
            Self::Stabilized => (m::STABILIZED, 0),
            Self::Other { main, sub } => (main, sub),
        }
    }

    /// The mode of a main and a sub mode number; unknown pairs give [`Px4Mode::Other`].
    ///
    /// Modes other than AUTO ignore the sub mode, as PX4 does.
    pub fn from_main_sub(main: u8, sub: u8) -> Self {
        use auto_sub_mode as a;
        use main_mode as m;
        match (main, sub) {
            (m::MANUAL, _) => Self::Manual,
            (m::ALTCTL, _) => Self::Altitude,
            (m::POSCTL, _) => Self::Position,
            (m::AUTO, a::READY) => Self::AutoReady,
            (m::AUTO, a::TAKEOFF) => Self::AutoTakeoff,
            (m::AUTO, a::LOITER) => Self::AutoLoiter,
            (m::AUTO, a::MISSION) => Self::AutoMission,
            (m::AUTO, a::RTL) => Self::AutoRtl,
            (m::AUTO, a::LAND) => Self::AutoLand,
            (m::ACRO, _) => Self::Acro,
            (m::OFFBOARD, _) => Self::Offboard,
            (m::STABILIZED, _) => Self::Stabilized,
            (main, sub) => Self::Other { main, sub },
        }
    }

    /// The HEARTBEAT `custom_mode` word of this mode.
    pub fn to_custom_mode(self) -> u32 {
        let (main, sub) = self.main_sub();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// The mode of a HEARTBEAT `custom_mode` word (the reserved low bits are ignored).
    pub fn from_custom_mode(custom_mode: u32) -> Self {
        let main = ((custom_mode >> 16) & 0xFF) as u8;
        let sub = ((custom_mode >> 24) & 0xFF) as u8;
        Self::from_main_sub(main, sub)
    }

    /// Short name as PX4's ground stations show it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Manual => "MANUAL",
            Self::Altitude => "ALTCTL",
            Self::Position => "POSCTL",
            Self::AutoReady => "AUTO.READY",
            Self::AutoTakeoff => "AUTO.TAKEOFF",
            Self::AutoLoiter => "AUTO.LOITER",
            Self::AutoMission => "AUTO.MISSION",
            Self::AutoRtl => "AUTO.RTL",
            Self::AutoLand => "AUTO.LAND",
            Self::Acro => "ACRO",
            Self::Offboard => "OFFBOARD",
            Self::Stabilized => "STABILIZED",
            Self::Other { .. } => "OTHER",
        }
    }
}

impl std::fmt::Display for Px4Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Other { main, sub } => write!(f, "OTHER({main}.{sub})"),
            other => f.write_str(other.name()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Px4Mode; 12] = [
        Px4Mode::Manual,
        Px4Mode::Altitude,
        Px4Mode::Position,
        Px4Mode::AutoReady,
        Px4Mode::AutoTakeoff,
        Px4Mode::AutoLoiter,
        Px4Mode::AutoMission,
        Px4Mode::AutoRtl,
        Px4Mode::AutoLand,
        Px4Mode::Acro,
        Px4Mode::Offboard,
        Px4Mode::Stabilized,
    ];

    #[test]
    fn known_custom_mode_words() {
        // Values as PX4 SITL reports them in HEARTBEAT.custom_mode.
        assert_eq!(Px4Mode::Manual.to_custom_mode(), 0x0001_0000);
        assert_eq!(Px4Mode::Position.to_custom_mode(), 0x0003_0000);
        assert_eq!(Px4Mode::Offboard.to_custom_mode(), 0x0006_0000);
        assert_eq!(Px4Mode::AutoLoiter.to_custom_mode(), 0x0304_0000);
        assert_eq!(Px4Mode::AutoLand.to_custom_mode(), 0x0604_0000);
        assert_eq!(Px4Mode::Offboard.to_custom_mode(), 393_216);
        assert_eq!(Px4Mode::AutoLoiter.to_custom_mode(), 50_593_792);
    }

    #[test]
    fn round_trip_every_mode() {
        for mode in ALL {
            assert_eq!(Px4Mode::from_custom_mode(mode.to_custom_mode()), mode);
            let (main, sub) = mode.main_sub();
            assert_eq!(Px4Mode::from_main_sub(main, sub), mode);
        }
    }

    #[test]
    fn reserved_bits_are_ignored_and_unknown_kept() {
        assert_eq!(
            Px4Mode::from_custom_mode(0x0006_0000 | 0xBEEF),
            Px4Mode::Offboard
        );
        let odd = Px4Mode::from_custom_mode(0x0904_0000);
        assert_eq!(odd, Px4Mode::Other { main: 4, sub: 9 });
        assert_eq!(odd.to_custom_mode(), 0x0904_0000);
        assert_eq!(
            Px4Mode::from_custom_mode(0),
            Px4Mode::Other { main: 0, sub: 0 }
        );
    }
}
