//! Operator commands on the control service: [`ControlRequest`] (with its
//! [`CommandKind`] and the [`StageWire`] of a protocol upload) and the daemon's
//! [`ControlResponse`] (with its [`CommandResult`]).

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

use crate::VERSION;

/// Operator command kinds (the `kind` field of [`ControlRequest`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum CommandKind {
    /// Ready → Running.
    Start = 1,
    /// Running → SafeStop → Ready.
    Stop = 2,
    /// Fault → WaitingForRollers (drive fault-reset edge, recalibration).
    ResetFault = 3,
    /// Read state, faults and cycle counter; changes nothing.
    Status = 4,
    /// New `[dynamics]` (mass, yaw inertia, rolling resistance); only in Ready.
    SetDynamics = 5,
    /// One stage of an exercise protocol upload ([`StageWire`]); only in Ready. The
    /// daemon checks each stage as it arrives and hands the table to the loop with
    /// the last one.
    ProtocolStage = 6,
}

impl CommandKind {
    /// The wire code.
    pub const fn code(self) -> u32 {
        self as u32
    }
    /// Kind from a wire code.
    pub const fn from_code(code: u32) -> Option<CommandKind> {
        match code {
            1 => Some(CommandKind::Start),
            2 => Some(CommandKind::Stop),
            3 => Some(CommandKind::ResetFault),
            4 => Some(CommandKind::Status),
            5 => Some(CommandKind::SetDynamics),
            6 => Some(CommandKind::ProtocolStage),
            _ => None,
        }
    }
}

/// One stage of a protocol upload, carried by a [`ControlRequest`] of kind
/// [`CommandKind::ProtocolStage`] in its fixed 40 bytes: the header in the upper three
/// bytes of `kind` (`6 | index << 8 | count << 16 | shape << 24`), the numbers in the
/// three f64 fields (`duration_s` in `mass_kg`, `a` in `yaw_inertia_kg_m2`, `b` in
/// `rolling_resistance_n`). What `shape`, `a` and `b` mean per mode:
/// `ergo_ipc::protocol_upload` (the one codec); every value is validated by the daemon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageWire {
    /// 0-based stage number.
    pub index: u8,
    /// Stages in the protocol.
    pub count: u8,
    /// Mode code and flags.
    pub shape: u8,
    /// Duration (s).
    pub duration_s: f64,
    /// First number of the mode.
    pub a: f64,
    /// Second number of the mode.
    pub b: f64,
}

/// Outcome of a command (`result` of [`ControlResponse`], `last_command_result` of
/// [`TelemetrySample`](crate::TelemetrySample)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum CommandResult {
    /// Nothing processed yet.
    None = 0,
    /// Applied.
    Ok = 1,
    /// Not allowed in the current state (e.g. SetDynamics outside Ready, Start while
    /// not Ready, ResetFault without a latched fault).
    WrongState = 2,
    /// Parameters refused (non-finite, ≤ 0, or below the haptic stability limits
    /// mass ≥ 18 kg, yaw inertia ≥ 1 kg·m²).
    InvalidParameters = 3,
    /// The loop's command queue was full; nothing happened.
    QueueFull = 4,
    /// Unknown command kind.
    UnknownCommand = 5,
    /// The request's `version` is not [`VERSION`].
    VersionMismatch = 6,
    /// The loop did not confirm the command in time (daemon side).
    Timeout = 7,
    /// The loop found the command past its deadline and did not execute it.
    Expired = 8,
    /// The daemon is shutting down: only Stop is still executed.
    Cancelled = 9,
}

impl CommandResult {
    /// The wire code.
    pub const fn code(self) -> u32 {
        self as u32
    }
    /// Result from a wire code.
    pub const fn from_code(code: u32) -> Option<CommandResult> {
        match code {
            0 => Some(CommandResult::None),
            1 => Some(CommandResult::Ok),
            2 => Some(CommandResult::WrongState),
            3 => Some(CommandResult::InvalidParameters),
            4 => Some(CommandResult::QueueFull),
            5 => Some(CommandResult::UnknownCommand),
            6 => Some(CommandResult::VersionMismatch),
            7 => Some(CommandResult::Timeout),
            8 => Some(CommandResult::Expired),
            9 => Some(CommandResult::Cancelled),
            _ => None,
        }
    }
    /// Short name for humans.
    pub const fn name(self) -> &'static str {
        match self {
            CommandResult::None => "none",
            CommandResult::Ok => "ok",
            CommandResult::WrongState => "refused in this state",
            CommandResult::InvalidParameters => "invalid parameters",
            CommandResult::QueueFull => "command queue full",
            CommandResult::UnknownCommand => "unknown command",
            CommandResult::VersionMismatch => "version mismatch",
            CommandResult::Timeout => "no confirmation from the loop",
            CommandResult::Expired => "expired before the loop took it (not executed)",
            CommandResult::Cancelled => "cancelled: the daemon is shutting down",
        }
    }
}

/// An operator command (`ergo ctl`) on [`CONTROL_SERVICE`](crate::CONTROL_SERVICE).
///
/// Layout: `version u32 @0, kind u32 @4, seq u64 @8, mass_kg @16,
/// yaw_inertia_kg_m2 @24, rolling_resistance_n @32`; 40 bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("ErgodControlRequest"))]
#[repr(C)]
pub struct ControlRequest {
    /// [`VERSION`].
    pub version: u32,
    /// [`CommandKind`] code.
    pub kind: u32,
    /// Caller-chosen sequence number, echoed in the response (non-zero).
    pub seq: u64,
    /// SetDynamics: m, kg (ignored otherwise).
    pub mass_kg: f64,
    /// SetDynamics: I0y, kg·m².
    pub yaw_inertia_kg_m2: f64,
    /// SetDynamics: Froll, N.
    pub rolling_resistance_n: f64,
}

impl ControlRequest {
    /// A request without parameters.
    pub const fn new(kind: CommandKind, seq: u64) -> Self {
        ControlRequest {
            version: VERSION,
            kind: kind.code(),
            seq,
            mass_kg: 0.0,
            yaw_inertia_kg_m2: 0.0,
            rolling_resistance_n: 0.0,
        }
    }
    /// A ProtocolStage request.
    pub const fn protocol_stage(seq: u64, w: StageWire) -> Self {
        ControlRequest {
            version: VERSION,
            kind: CommandKind::ProtocolStage.code()
                | (w.index as u32) << 8
                | (w.count as u32) << 16
                | (w.shape as u32) << 24,
            seq,
            mass_kg: w.duration_s,
            yaw_inertia_kg_m2: w.a,
            rolling_resistance_n: w.b,
        }
    }

    /// The command kind: the low byte of `kind`; the upper bytes must be zero except
    /// for [`CommandKind::ProtocolStage`] (its header). `None`: unknown.
    pub const fn command_kind(&self) -> Option<CommandKind> {
        match CommandKind::from_code(self.kind & 0xFF) {
            Some(CommandKind::ProtocolStage) => Some(CommandKind::ProtocolStage),
            Some(k) if self.kind >> 8 == 0 => Some(k),
            _ => None,
        }
    }

    /// The stage of a ProtocolStage request (`None` for any other kind).
    pub const fn stage_wire(&self) -> Option<StageWire> {
        match self.command_kind() {
            Some(CommandKind::ProtocolStage) => Some(StageWire {
                index: (self.kind >> 8) as u8,
                count: (self.kind >> 16) as u8,
                shape: (self.kind >> 24) as u8,
                duration_s: self.mass_kg,
                a: self.yaw_inertia_kg_m2,
                b: self.rolling_resistance_n,
            }),
            _ => None,
        }
    }

    /// A SetDynamics request.
    pub const fn set_dynamics(
        seq: u64,
        mass_kg: f64,
        yaw_inertia_kg_m2: f64,
        rolling_resistance_n: f64,
    ) -> Self {
        ControlRequest {
            version: VERSION,
            kind: CommandKind::SetDynamics.code(),
            seq,
            mass_kg,
            yaw_inertia_kg_m2,
            rolling_resistance_n,
        }
    }
}

/// The daemon's answer to a [`ControlRequest`].
///
/// Layout: `version u32 @0, result u32 @4, seq u64 @8, cycle u64 @16,
/// fault_flags u64 @24, state u32 @32, first_fault u32 @36`; 40 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("ErgodControlResponse"))]
#[repr(C)]
pub struct ControlResponse {
    /// [`VERSION`].
    pub version: u32,
    /// [`CommandResult`] code.
    pub result: u32,
    /// The request's `seq`.
    pub seq: u64,
    /// Loop cycle counter when answered.
    pub cycle: u64,
    /// Latched [`fault`](crate::fault) bits.
    pub fault_flags: u64,
    /// [`LoopState`](crate::LoopState) code.
    pub state: u32,
    /// Bit index + 1 of the first latched fault (0: none).
    pub first_fault: u32,
}
