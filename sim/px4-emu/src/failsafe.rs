//! PX4's failsafe actions and their fall-through, as the emulator applies
//! them (`src/modules/commander/failsafe/failsafe.cpp`,
//! `fromOffboardLossActParam`, and `framework.cpp`, where an action whose
//! mode cannot run falls through: Position → Altitude → Stabilized → Hold →
//! Return → Land → Descend → Terminate).

/// The offboard-loss action, PX4's `COM_OBL_RC_ACT` (values as the parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OffboardLossAction {
    /// 0: Position mode (PX4's default).
    #[default]
    Position,
    /// 1: Altitude mode.
    Altitude,
    /// 2: Stabilized.
    Stabilized,
    /// 3: Return mode.
    Return,
    /// 4: Land mode.
    Land,
    /// 5: Hold mode.
    Hold,
    /// 6: Terminate.
    Terminate,
    /// 7: Disarm.
    Disarm,
}

impl OffboardLossAction {
    /// The action of a `COM_OBL_RC_ACT` value (PX4 takes an unknown one as 0).
    pub fn from_param(v: i32) -> Self {
        match v {
            1 => Self::Altitude,
            2 => Self::Stabilized,
            3 => Self::Return,
            4 => Self::Land,
            5 => Self::Hold,
            6 => Self::Terminate,
            7 => Self::Disarm,
            _ => Self::Position,
        }
    }

    /// The `COM_OBL_RC_ACT` value.
    pub fn param(self) -> i32 {
        self as i32
    }

    /// Where this action starts in PX4's fall-through chain.
    pub(crate) fn step(self) -> Step {
        match self {
            Self::Position => Step::PosCtrl,
            Self::Altitude => Step::AltCtrl,
            Self::Stabilized => Step::Stab,
            Self::Return => Step::Rtl,
            Self::Land => Step::Land,
            Self::Hold => Step::Hold,
            Self::Terminate => Step::Terminate,
            Self::Disarm => Step::Disarm,
        }
    }
}

/// A step of the failsafe chain, in PX4's order of fall-through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Step {
    PosCtrl,
    AltCtrl,
    Stab,
    Hold,
    Rtl,
    Land,
    Descend,
    Terminate,
    Disarm,
}

impl Step {
    pub(crate) fn next(self) -> Option<Self> {
        Some(match self {
            Self::PosCtrl => Self::AltCtrl,
            Self::AltCtrl => Self::Stab,
            Self::Stab => Self::Hold,
            Self::Hold => Self::Rtl,
            Self::Rtl => Self::Land,
            Self::Land => Self::Descend,
            Self::Descend => Self::Terminate,
            Self::Terminate | Self::Disarm => return None,
        })
    }
}
