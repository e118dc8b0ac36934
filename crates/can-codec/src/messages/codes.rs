//! The codes carried in messages: sides, drive and host states, control bits,
//! fault flags and fault codes.

use crate::ids;

/// Which roller / drive. Node number 1 = RIGHT, 2 = LEFT (project convention).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// Right roller, node 1.
    Right = 1,
    /// Left roller, node 2.
    Left = 2,
}

impl Side {
    /// Both sides, right first.
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];
    /// CAN node number (1 or 2).
    pub const fn node(self) -> u16 {
        self as u16
    }
    /// Zero-based array index: 0 = right, 1 = left.
    pub const fn index(self) -> usize {
        self as usize - 1
    }
    /// Side from a node number.
    pub const fn from_node(node: u16) -> Option<Side> {
        match node {
            1 => Some(Side::Right),
            2 => Some(Side::Left),
            _ => None,
        }
    }
    /// Roller status ID of this side.
    pub const fn status_id(self) -> u16 {
        ids::ROLLER_STATUS_BASE + self.node()
    }
    /// Fault report ID of this side.
    pub const fn fault_id(self) -> u16 {
        ids::FAULT_REPORT_BASE + self.node()
    }
    /// Drive heartbeat ID of this side.
    pub const fn heartbeat_id(self) -> u16 {
        ids::HEARTBEAT_BASE + self.node()
    }
}

/// Drive state (4-bit code; CiA 402 simplified).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriveState {
    /// Booting / not ready (0).
    Init = 0,
    /// Power stage off, ready to enable (1).
    Disabled = 1,
    /// Velocity loop active, following commands (2).
    Enabled = 2,
    /// Executing / holding a quick stop (3).
    QuickStop = 3,
    /// Latched fault; roller ramped to zero; needs a fault-reset (4).
    Fault = 4,
}

impl DriveState {
    /// Decodes a state code; `None` for reserved codes 5..=255.
    pub const fn from_raw(v: u8) -> Option<Self> {
        match v {
            0 => Some(DriveState::Init),
            1 => Some(DriveState::Disabled),
            2 => Some(DriveState::Enabled),
            3 => Some(DriveState::QuickStop),
            4 => Some(DriveState::Fault),
            _ => None,
        }
    }
}

/// Host (daemon) state carried by the host heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HostState {
    /// Starting up, not commanding (0).
    Starting = 0,
    /// Running the control loop (1).
    Running = 1,
    /// Orderly stop in progress (2).
    Stopping = 2,
    /// Host fault: drives should quick-stop (3).
    Fault = 3,
}

impl HostState {
    /// Decodes a host state code; `None` for reserved codes.
    pub const fn from_raw(v: u8) -> Option<Self> {
        match v {
            0 => Some(HostState::Starting),
            1 => Some(HostState::Running),
            2 => Some(HostState::Stopping),
            3 => Some(HostState::Fault),
            _ => None,
        }
    }
}

/// Per-drive command bits of [`DriveControl`](super::DriveControl). Public raw byte so fault injection can
/// build invalid values; [`DriveControl::encode`](super::DriveControl::encode) rejects reserved bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ControlBits(pub u8);

impl ControlBits {
    /// Request power stage on and velocity following (level).
    pub const ENABLE: u8 = 0x01;
    /// Quick stop (level; overrides ENABLE): ramp to zero with the configured deceleration.
    pub const QUICK_STOP: u8 = 0x02;
    /// Fault reset (acts on the rising edge between consecutive accepted frames).
    pub const FAULT_RESET: u8 = 0x04;
    /// Mask of the defined bits.
    pub const DEFINED: u8 = 0x07;
    /// No bit set: disable.
    pub const NONE: ControlBits = ControlBits(0);
    /// Enable only.
    pub const ENABLED: ControlBits = ControlBits(Self::ENABLE);

    /// Whether ENABLE is set.
    pub const fn enable(self) -> bool {
        self.0 & Self::ENABLE != 0
    }
    /// Whether QUICK_STOP is set.
    pub const fn quick_stop(self) -> bool {
        self.0 & Self::QUICK_STOP != 0
    }
    /// Whether FAULT_RESET is set.
    pub const fn fault_reset(self) -> bool {
        self.0 & Self::FAULT_RESET != 0
    }
    /// Builds from the three flags.
    pub const fn new(enable: bool, quick_stop: bool, fault_reset: bool) -> Self {
        ControlBits(
            ((enable as u8) * Self::ENABLE)
                | ((quick_stop as u8) * Self::QUICK_STOP)
                | ((fault_reset as u8) * Self::FAULT_RESET),
        )
    }
    /// True if no reserved bit is set.
    pub const fn is_valid(self) -> bool {
        self.0 & !Self::DEFINED == 0
    }
}

/// Fault flag bits of a [`FaultReport`](super::FaultReport) (16-bit field). Public raw value; reserved bits
/// are rejected by encode/decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FaultFlags(pub u16);

impl FaultFlags {
    /// No valid velocity command within `watchdog_ms`.
    pub const COMMAND_WATCHDOG: u16 = 1 << 0;
    /// Host heartbeat lost.
    pub const HOST_HEARTBEAT_LOST: u16 = 1 << 1;
    /// Over-current / current limit fault.
    pub const OVERCURRENT: u16 = 1 << 2;
    /// Supply over- or under-voltage.
    pub const SUPPLY_VOLTAGE: u16 = 1 << 3;
    /// Over-temperature.
    pub const OVERTEMPERATURE: u16 = 1 << 4;
    /// Encoder fault (stuck, implausible jump).
    pub const ENCODER: u16 = 1 << 5;
    /// Moment sensor fault (saturated, implausible jump).
    pub const MOMENT_SENSOR: u16 = 1 << 6;
    /// Velocity following error too large.
    pub const FOLLOWING_ERROR: u16 = 1 << 7;
    /// Too many rejected (CRC / counter / range) frames from the host.
    pub const COMM_ERRORS: u16 = 1 << 8;
    /// A quick stop was executed.
    pub const QUICK_STOP: u16 = 1 << 9;
    /// Internal drive error.
    pub const INTERNAL: u16 = 1 << 10;
    /// Mask of the defined bits (0..=10).
    pub const DEFINED: u16 = 0x07FF;

    /// Whether every bit in `mask` is set.
    pub const fn contains(self, mask: u16) -> bool {
        self.0 & mask == mask
    }
    /// True if no reserved bit is set.
    pub const fn is_valid(self) -> bool {
        self.0 & !Self::DEFINED == 0
    }
}

/// EMCY-like 16-bit fault code (CiA 301 error-code classes where one fits, 0xFFxx
/// manufacturer-specific). Any value decodes; the constants are the defined ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FaultCode(pub u16);

impl FaultCode {
    /// No fault / fault cleared.
    pub const NONE: FaultCode = FaultCode(0x0000);
    /// Generic error.
    pub const GENERIC: FaultCode = FaultCode(0x1000);
    /// Over-current.
    pub const OVERCURRENT: FaultCode = FaultCode(0x2310);
    /// Over-voltage.
    pub const OVERVOLTAGE: FaultCode = FaultCode(0x3210);
    /// Under-voltage.
    pub const UNDERVOLTAGE: FaultCode = FaultCode(0x3220);
    /// Over-temperature.
    pub const OVERTEMPERATURE: FaultCode = FaultCode(0x4210);
    /// Internal software error.
    pub const INTERNAL_SOFTWARE: FaultCode = FaultCode(0x6100);
    /// Encoder error.
    pub const ENCODER: FaultCode = FaultCode(0x7305);
    /// Moment sensor error.
    pub const MOMENT_SENSOR: FaultCode = FaultCode(0x7310);
    /// CAN communication: too many rejected frames.
    pub const COMMUNICATION: FaultCode = FaultCode(0x8100);
    /// Host heartbeat (life guard) lost.
    pub const HEARTBEAT_LOST: FaultCode = FaultCode(0x8130);
    /// Velocity following error.
    pub const FOLLOWING_ERROR: FaultCode = FaultCode(0x8611);
    /// Command watchdog expired (no valid velocity command within `watchdog_ms`).
    pub const COMMAND_WATCHDOG: FaultCode = FaultCode(0xFF01);
}
