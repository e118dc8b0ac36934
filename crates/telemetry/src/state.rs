//! The state codes of the payloads: the loop's [`LoopState`] (the `state` field)
//! and the exercise [`StageMode`] (the `stage_mode` field of [`TelemetrySample`](crate::TelemetrySample)).

/// States of the loop's safety state machine (the `state` field of the payloads).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum LoopState {
    /// Configuring the drives (watchdog, quick-stop deceleration, velocity limit).
    Init = 0,
    /// Drives configured; waiting for both rollers' status, then the zero-moment
    /// calibration at rest.
    WaitingForRollers = 1,
    /// Rollers held at zero, model at rest, moment offsets captured; accepts Start and
    /// new dynamics.
    Ready = 2,
    /// The model drives the rollers.
    Running = 3,
    /// Ramping the command to zero at the configured deceleration (operator stop, or a
    /// fault on the way to [`LoopState::Fault`]).
    SafeStop = 4,
    /// A fault is latched; rollers at zero; leaving needs an explicit reset.
    Fault = 5,
}

impl LoopState {
    /// All states in code order.
    pub const ALL: [LoopState; 6] = [
        LoopState::Init,
        LoopState::WaitingForRollers,
        LoopState::Ready,
        LoopState::Running,
        LoopState::SafeStop,
        LoopState::Fault,
    ];
    /// The wire code.
    pub const fn code(self) -> u32 {
        self as u32
    }
    /// State from a wire code.
    pub const fn from_code(code: u32) -> Option<LoopState> {
        if (code as usize) < Self::ALL.len() {
            Some(Self::ALL[code as usize])
        } else {
            None
        }
    }
    /// Short name for humans (`ergo top`, logs).
    pub const fn name(self) -> &'static str {
        match self {
            LoopState::Init => "init",
            LoopState::WaitingForRollers => "waiting-for-rollers",
            LoopState::Ready => "ready",
            LoopState::Running => "running",
            LoopState::SafeStop => "safe-stop",
            LoopState::Fault => "fault",
        }
    }
}

/// Exercise modes (the `stage_mode` field of [`TelemetrySample`](crate::TelemetrySample)); docs/protocols.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum StageMode {
    /// The user's model (free propulsion).
    Free = 0,
    /// The model with its linear speed clamped at a ceiling.
    Isokinetic = 1,
    /// Rollers held at zero, moments measured.
    Isometric = 2,
    /// Rolling resistance P / max(v, v_min).
    Power = 3,
    /// Rolling resistance set or ramped.
    Resistance = 4,
}

impl StageMode {
    /// All modes in code order.
    pub const ALL: [StageMode; 5] = [
        StageMode::Free,
        StageMode::Isokinetic,
        StageMode::Isometric,
        StageMode::Power,
        StageMode::Resistance,
    ];
    /// The wire code.
    pub const fn code(self) -> u32 {
        self as u32
    }
    /// Mode from a wire code.
    pub const fn from_code(code: u32) -> Option<StageMode> {
        if (code as usize) < Self::ALL.len() {
            Some(Self::ALL[code as usize])
        } else {
            None
        }
    }
    /// The name protocol files use.
    pub const fn name(self) -> &'static str {
        match self {
            StageMode::Free => "free",
            StageMode::Isokinetic => "isokinetic",
            StageMode::Isometric => "isometric",
            StageMode::Power => "power",
            StageMode::Resistance => "resistance",
        }
    }
}
