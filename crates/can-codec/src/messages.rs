//! Typed protocol messages and their encode/decode. Layouts: `docs/can-protocol.md`.
//!
//! All multi-byte fields are little-endian. Every message is E2E protected: a 4-bit
//! alive counter and a CRC-8 (see [`crate::crc`]) in the last byte.

use crate::alive::AliveCounter;
use crate::crc;
use crate::error::{DecodeError, EncodeError, Field};
use crate::frame::CanFrame;
use crate::ids::{self, len};
use crate::units;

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

/// Per-drive command bits of [`DriveControl`]. Public raw byte so fault injection can
/// build invalid values; [`DriveControl::encode`] rejects reserved bits.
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

/// Fault flag bits of a [`FaultReport`] (16-bit field). Public raw value; reserved bits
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

fn check_frame(frame: &CanFrame, id: u16, want_len: u8) -> Result<(), DecodeError> {
    if frame.extended {
        return Err(DecodeError::ExtendedId);
    }
    if frame.id != id as u32 {
        return Err(DecodeError::WrongId {
            expected: id,
            got: frame.id,
        });
    }
    check_len_crc(frame, id, want_len)
}

fn check_len_crc(frame: &CanFrame, id: u16, want_len: u8) -> Result<(), DecodeError> {
    if frame.len != want_len {
        return Err(DecodeError::WrongLength {
            id,
            expected: want_len,
            got: frame.len,
        });
    }
    let n = want_len as usize;
    let computed = crc::frame_crc(id, &frame.data[..n - 1]);
    let received = frame.data[n - 1];
    if computed != received {
        return Err(DecodeError::Crc {
            id,
            computed,
            received,
        });
    }
    Ok(())
}

fn side_of(frame: &CanFrame, base: u16) -> Result<Side, DecodeError> {
    if frame.extended {
        return Err(DecodeError::ExtendedId);
    }
    let side = frame
        .id
        .checked_sub(base as u32)
        .and_then(|n| u16::try_from(n).ok())
        .and_then(Side::from_node);
    side.ok_or(DecodeError::WrongId {
        expected: base + 1,
        got: frame.id,
    })
}

fn oor(id: u16, field: Field) -> DecodeError {
    DecodeError::OutOfRange { id, field }
}

fn frame_with(id: u16, payload_len: u8, body: &[u8]) -> CanFrame {
    let mut f = CanFrame {
        id: id as u32,
        len: payload_len,
        ..CanFrame::default()
    };
    f.data[..body.len()].copy_from_slice(body);
    crc::seal(&mut f);
    f
}

fn i24_to_bytes(v: i32) -> [u8; 3] {
    let b = v.to_le_bytes();
    [b[0], b[1], b[2]]
}

fn i24_from_bytes(b: &[u8]) -> i32 {
    // Sign-extend bit 23 by shifting it into bit 31 and back.
    (((b[0] as u32) | (b[1] as u32) << 8 | (b[2] as u32) << 16) << 8) as i32 >> 8
}

/// Roller status, drive → host, once per cycle per side (0x181 right, 0x182 left).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RollerStatus {
    /// Which roller (selects the ID).
    pub side: Side,
    /// Wheel-equivalent position, wrapping 32-bit counter (counts per wheel rev is a
    /// configuration item; forward rotation counts up).
    pub encoder_count: i32,
    /// Measured wheel moment, 0.01 N·m per LSB; positive = propulsive (forward).
    pub moment_raw: i16,
    /// Drive state.
    pub state: DriveState,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl RollerStatus {
    /// Measured moment, N·m.
    pub fn moment_nm(&self) -> f64 {
        units::moment_from_raw(self.moment_raw)
    }
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        self.side.status_id()
    }
    /// Every value of this message is representable; always `Ok`.
    pub fn validate(&self) -> Result<(), EncodeError> {
        Ok(())
    }
    /// Encodes (never fails; `Result` for uniformity with the other messages).
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        let mut b = [0u8; 7];
        b[..4].copy_from_slice(&self.encoder_count.to_le_bytes());
        b[4..6].copy_from_slice(&self.moment_raw.to_le_bytes());
        b[6] = (self.state as u8 & 0x0F) | (self.alive.get() << 4);
        frame_with(self.id(), len::ROLLER_STATUS, &b)
    }
    /// Decodes a frame on 0x181 or 0x182.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        let side = side_of(frame, ids::ROLLER_STATUS_BASE)?;
        let id = side.status_id();
        check_len_crc(frame, id, len::ROLLER_STATUS)?;
        let d = &frame.data;
        let state = DriveState::from_raw(d[6] & 0x0F).ok_or(oor(id, Field::DriveState))?;
        Ok(RollerStatus {
            side,
            encoder_count: i32::from_le_bytes([d[0], d[1], d[2], d[3]]),
            moment_raw: i16::from_le_bytes([d[4], d[5]]),
            state,
            alive: AliveCounter::from_nibble(d[6] >> 4),
        })
    }
}

/// Shared velocity command for both rollers, host → drives, once per cycle (0x100).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VelocityCommand {
    /// Right wheel velocity, 1e-4 rad/s per LSB, |raw| <= 1_000_000.
    pub right_raw: i32,
    /// Left wheel velocity, 1e-4 rad/s per LSB, |raw| <= 1_000_000.
    pub left_raw: i32,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl VelocityCommand {
    /// CAN ID.
    pub const ID: u16 = ids::VELOCITY_COMMAND;

    /// From wheel velocities in rad/s (rejects NaN/inf and |v| > 100 rad/s).
    pub fn from_rad_s(
        right_rad_s: f64,
        left_rad_s: f64,
        alive: AliveCounter,
    ) -> Result<Self, EncodeError> {
        let r = units::velocity_to_raw(right_rad_s)
            .map_err(|_| EncodeError::OutOfRange(Field::VelocityRight))?;
        let l = units::velocity_to_raw(left_rad_s)
            .map_err(|_| EncodeError::OutOfRange(Field::VelocityLeft))?;
        Ok(VelocityCommand {
            right_raw: r,
            left_raw: l,
            alive,
        })
    }
    /// Right wheel velocity, rad/s.
    pub fn right_rad_s(&self) -> f64 {
        units::velocity_from_raw(self.right_raw)
    }
    /// Left wheel velocity, rad/s.
    pub fn left_rad_s(&self) -> f64 {
        units::velocity_from_raw(self.left_raw)
    }
    /// Velocity of `side`, rad/s.
    pub fn rad_s(&self, side: Side) -> f64 {
        match side {
            Side::Right => self.right_rad_s(),
            Side::Left => self.left_rad_s(),
        }
    }
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        Self::ID
    }
    /// Range check.
    pub fn validate(&self) -> Result<(), EncodeError> {
        if self.right_raw.unsigned_abs() > units::VELOCITY_RAW_MAX as u32 {
            return Err(EncodeError::OutOfRange(Field::VelocityRight));
        }
        if self.left_raw.unsigned_abs() > units::VELOCITY_RAW_MAX as u32 {
            return Err(EncodeError::OutOfRange(Field::VelocityLeft));
        }
        Ok(())
    }
    /// Encodes after range checks.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        self.validate()?;
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks (raw values truncated to 24 bits).
    pub fn encode_unchecked(&self) -> CanFrame {
        let mut b = [0u8; 7];
        b[..3].copy_from_slice(&i24_to_bytes(self.right_raw));
        b[3..6].copy_from_slice(&i24_to_bytes(self.left_raw));
        b[6] = self.alive.get();
        frame_with(Self::ID, len::VELOCITY_COMMAND, &b)
    }
    /// Decodes a frame on 0x100.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        check_frame(frame, Self::ID, len::VELOCITY_COMMAND)?;
        let d = &frame.data;
        if d[6] & 0xF0 != 0 {
            return Err(oor(Self::ID, Field::Reserved));
        }
        let c = VelocityCommand {
            right_raw: i24_from_bytes(&d[0..3]),
            left_raw: i24_from_bytes(&d[3..6]),
            alive: AliveCounter::from_nibble(d[6]),
        };
        c.validate()
            .map_err(|EncodeError::OutOfRange(f)| oor(Self::ID, f))?;
        Ok(c)
    }
}

/// Drive control, host → drives (0x050): per-drive enable / quick-stop / fault-reset.
/// Sent on change and at the heartbeat rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DriveControl {
    /// Command bits for the right drive.
    pub right: ControlBits,
    /// Command bits for the left drive.
    pub left: ControlBits,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl DriveControl {
    /// CAN ID.
    pub const ID: u16 = ids::DRIVE_CONTROL;
    /// Bits for `side`.
    pub const fn bits(&self, side: Side) -> ControlBits {
        match side {
            Side::Right => self.right,
            Side::Left => self.left,
        }
    }
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        Self::ID
    }
    /// Rejects reserved bits.
    pub fn validate(&self) -> Result<(), EncodeError> {
        if self.right.is_valid() && self.left.is_valid() {
            Ok(())
        } else {
            Err(EncodeError::OutOfRange(Field::ControlBits))
        }
    }
    /// Encodes after range checks.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        self.validate()?;
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        frame_with(
            Self::ID,
            len::DRIVE_CONTROL,
            &[self.right.0, self.left.0, self.alive.get()],
        )
    }
    /// Decodes a frame on 0x050.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        check_frame(frame, Self::ID, len::DRIVE_CONTROL)?;
        let d = &frame.data;
        if d[2] & 0xF0 != 0 {
            return Err(oor(Self::ID, Field::Reserved));
        }
        let c = DriveControl {
            right: ControlBits(d[0]),
            left: ControlBits(d[1]),
            alive: AliveCounter::from_nibble(d[2]),
        };
        c.validate()
            .map_err(|EncodeError::OutOfRange(f)| oor(Self::ID, f))?;
        Ok(c)
    }
}

/// Drive configuration, host → drives (0x060). Applied by a drive only while it is
/// Disabled (or Init); sent at startup before enabling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DriveConfig {
    /// Command watchdog timeout, ms (1..=1000; default 50).
    pub watchdog_ms: u16,
    /// Quick-stop deceleration, 0.01 rad/s² (wheel) per LSB, > 0.
    pub quick_stop_decel_raw: u16,
    /// Drive-side velocity limit, 0.01 rad/s (wheel) per LSB, 1..=10_000.
    pub velocity_limit_raw: u16,
    /// The right drive applies this configuration.
    pub apply_right: bool,
    /// The left drive applies this configuration.
    pub apply_left: bool,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl DriveConfig {
    /// CAN ID.
    pub const ID: u16 = ids::DRIVE_CONFIG;
    /// Builds from SI values, for both drives.
    pub fn from_si(
        watchdog_ms: u16,
        quick_stop_decel_rad_s2: f64,
        velocity_limit_rad_s: f64,
        alive: AliveCounter,
    ) -> Result<Self, EncodeError> {
        let c = DriveConfig {
            watchdog_ms,
            quick_stop_decel_raw: units::decel_to_raw(quick_stop_decel_rad_s2)?,
            velocity_limit_raw: units::velocity_limit_to_raw(velocity_limit_rad_s)?,
            apply_right: true,
            apply_left: true,
            alive,
        };
        c.validate()?;
        Ok(c)
    }
    /// Quick-stop deceleration, rad/s².
    pub fn quick_stop_decel_rad_s2(&self) -> f64 {
        units::decel_from_raw(self.quick_stop_decel_raw)
    }
    /// Velocity limit, rad/s.
    pub fn velocity_limit_rad_s(&self) -> f64 {
        units::velocity_limit_from_raw(self.velocity_limit_raw)
    }
    /// Whether the drive of `side` applies this configuration.
    pub const fn applies_to(&self, side: Side) -> bool {
        match side {
            Side::Right => self.apply_right,
            Side::Left => self.apply_left,
        }
    }
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        Self::ID
    }
    /// Range checks.
    pub fn validate(&self) -> Result<(), EncodeError> {
        if !(units::WATCHDOG_MS_MIN..=units::WATCHDOG_MS_MAX).contains(&self.watchdog_ms) {
            return Err(EncodeError::OutOfRange(Field::WatchdogMs));
        }
        if self.quick_stop_decel_raw == 0 {
            return Err(EncodeError::OutOfRange(Field::QuickStopDecel));
        }
        if self.velocity_limit_raw == 0 || self.velocity_limit_raw > units::VELOCITY_LIMIT_RAW_MAX {
            return Err(EncodeError::OutOfRange(Field::VelocityLimit));
        }
        if !self.apply_right && !self.apply_left {
            return Err(EncodeError::OutOfRange(Field::ConfigTarget));
        }
        Ok(())
    }
    /// Encodes after range checks.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        self.validate()?;
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        let mut b = [0u8; 7];
        b[0..2].copy_from_slice(&self.watchdog_ms.to_le_bytes());
        b[2..4].copy_from_slice(&self.quick_stop_decel_raw.to_le_bytes());
        b[4..6].copy_from_slice(&self.velocity_limit_raw.to_le_bytes());
        b[6] = self.alive.get() | (self.apply_right as u8) << 4 | (self.apply_left as u8) << 5;
        frame_with(Self::ID, len::DRIVE_CONFIG, &b)
    }
    /// Decodes a frame on 0x060.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        check_frame(frame, Self::ID, len::DRIVE_CONFIG)?;
        let d = &frame.data;
        if d[6] & 0xC0 != 0 {
            return Err(oor(Self::ID, Field::ConfigTarget));
        }
        let c = DriveConfig {
            watchdog_ms: u16::from_le_bytes([d[0], d[1]]),
            quick_stop_decel_raw: u16::from_le_bytes([d[2], d[3]]),
            velocity_limit_raw: u16::from_le_bytes([d[4], d[5]]),
            apply_right: d[6] & 0x10 != 0,
            apply_left: d[6] & 0x20 != 0,
            alive: AliveCounter::from_nibble(d[6]),
        };
        c.validate()
            .map_err(|EncodeError::OutOfRange(f)| oor(Self::ID, f))?;
        Ok(c)
    }
}

/// Host heartbeat, host → drives (0x700), at the heartbeat rate (default 10 Hz).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct HostHeartbeat {
    /// Host state.
    pub state: HostState,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl HostHeartbeat {
    /// CAN ID.
    pub const ID: u16 = ids::HOST_HEARTBEAT;
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        Self::ID
    }
    /// Always `Ok` (every value representable).
    pub fn validate(&self) -> Result<(), EncodeError> {
        Ok(())
    }
    /// Encodes.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        frame_with(
            Self::ID,
            len::HOST_HEARTBEAT,
            &[self.state as u8, self.alive.get()],
        )
    }
    /// Decodes a frame on 0x700.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        check_frame(frame, Self::ID, len::HOST_HEARTBEAT)?;
        let d = &frame.data;
        let state = HostState::from_raw(d[0]).ok_or(oor(Self::ID, Field::HostState))?;
        if d[1] & 0xF0 != 0 {
            return Err(oor(Self::ID, Field::Reserved));
        }
        Ok(HostHeartbeat {
            state,
            alive: AliveCounter::from_nibble(d[1]),
        })
    }
}

/// Drive heartbeat, drive → host (0x701 right, 0x702 left), default 10 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DriveHeartbeat {
    /// Which drive.
    pub side: Side,
    /// Drive state.
    pub state: DriveState,
    /// Frames the drive rejected (CRC / counter / range / length), saturating at 255,
    /// since power-up or the last fault reset.
    pub rx_rejected: u8,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl DriveHeartbeat {
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        self.side.heartbeat_id()
    }
    /// Always `Ok` (every value representable).
    pub fn validate(&self) -> Result<(), EncodeError> {
        Ok(())
    }
    /// Encodes.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        frame_with(
            self.id(),
            len::DRIVE_HEARTBEAT,
            &[self.state as u8, self.rx_rejected, self.alive.get()],
        )
    }
    /// Decodes a frame on 0x701 or 0x702.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        let side = side_of(frame, ids::HEARTBEAT_BASE)?;
        let id = side.heartbeat_id();
        check_len_crc(frame, id, len::DRIVE_HEARTBEAT)?;
        let d = &frame.data;
        let state = DriveState::from_raw(d[0]).ok_or(oor(id, Field::DriveState))?;
        if d[2] & 0xF0 != 0 {
            return Err(oor(id, Field::Reserved));
        }
        Ok(DriveHeartbeat {
            side,
            state,
            rx_rejected: d[1],
            alive: AliveCounter::from_nibble(d[2]),
        })
    }
}

/// Fault report (EMCY-like), drive → host (0x081 right, 0x082 left): sent once when a
/// fault is latched, when it changes, and with code NONE when it is cleared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FaultReport {
    /// Which drive.
    pub side: Side,
    /// Fault code (most important active fault; NONE when cleared).
    pub code: FaultCode,
    /// All active fault flags.
    pub flags: FaultFlags,
    /// Drive state after the fault reaction.
    pub state: DriveState,
    /// Frames the drive rejected, saturating (as in [`DriveHeartbeat`]).
    pub rx_rejected: u8,
    /// Alive counter.
    pub alive: AliveCounter,
}

impl FaultReport {
    /// CAN ID of this frame.
    pub const fn id(&self) -> u16 {
        self.side.fault_id()
    }
    /// Rejects reserved flag bits.
    pub fn validate(&self) -> Result<(), EncodeError> {
        if self.flags.is_valid() {
            Ok(())
        } else {
            Err(EncodeError::OutOfRange(Field::FaultFlags))
        }
    }
    /// Encodes after range checks.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        self.validate()?;
        Ok(self.encode_unchecked())
    }
    /// Encodes without range checks.
    pub fn encode_unchecked(&self) -> CanFrame {
        let mut b = [0u8; 7];
        b[0..2].copy_from_slice(&self.code.0.to_le_bytes());
        b[2..4].copy_from_slice(&self.flags.0.to_le_bytes());
        b[4] = self.state as u8;
        b[5] = self.rx_rejected;
        b[6] = self.alive.get();
        frame_with(self.id(), len::FAULT_REPORT, &b)
    }
    /// Decodes a frame on 0x081 or 0x082.
    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        let side = side_of(frame, ids::FAULT_REPORT_BASE)?;
        let id = side.fault_id();
        check_len_crc(frame, id, len::FAULT_REPORT)?;
        let d = &frame.data;
        let state = DriveState::from_raw(d[4]).ok_or(oor(id, Field::DriveState))?;
        if d[6] & 0xF0 != 0 {
            return Err(oor(id, Field::Reserved));
        }
        let r = FaultReport {
            side,
            code: FaultCode(u16::from_le_bytes([d[0], d[1]])),
            flags: FaultFlags(u16::from_le_bytes([d[2], d[3]])),
            state,
            rx_rejected: d[5],
            alive: AliveCounter::from_nibble(d[6]),
        };
        r.validate()
            .map_err(|EncodeError::OutOfRange(f)| oor(id, f))?;
        Ok(r)
    }
}

/// Any protocol message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Message {
    /// 0x181 / 0x182.
    RollerStatus(RollerStatus),
    /// 0x100.
    VelocityCommand(VelocityCommand),
    /// 0x050.
    DriveControl(DriveControl),
    /// 0x060.
    DriveConfig(DriveConfig),
    /// 0x700.
    HostHeartbeat(HostHeartbeat),
    /// 0x701 / 0x702.
    DriveHeartbeat(DriveHeartbeat),
    /// 0x081 / 0x082.
    FaultReport(FaultReport),
}

impl Message {
    /// Decodes and validates any protocol frame (classic or FD framing): extended IDs,
    /// unknown IDs, wrong lengths, CRC mismatches and out-of-range fields are errors.
    /// The alive counter is returned, not judged: feed it to an
    /// [`crate::AliveChecker`] for that ID.
    pub fn decode(frame: &CanFrame) -> Result<Message, DecodeError> {
        if frame.extended {
            return Err(DecodeError::ExtendedId);
        }
        let Ok(id) = u16::try_from(frame.id) else {
            return Err(DecodeError::UnknownId { id: frame.id });
        };
        match id {
            ids::ROLLER_STATUS_RIGHT | ids::ROLLER_STATUS_LEFT => {
                RollerStatus::decode(frame).map(Message::RollerStatus)
            }
            ids::VELOCITY_COMMAND => VelocityCommand::decode(frame).map(Message::VelocityCommand),
            ids::DRIVE_CONTROL => DriveControl::decode(frame).map(Message::DriveControl),
            ids::DRIVE_CONFIG => DriveConfig::decode(frame).map(Message::DriveConfig),
            ids::HOST_HEARTBEAT => HostHeartbeat::decode(frame).map(Message::HostHeartbeat),
            ids::DRIVE_HEARTBEAT_RIGHT | ids::DRIVE_HEARTBEAT_LEFT => {
                DriveHeartbeat::decode(frame).map(Message::DriveHeartbeat)
            }
            ids::FAULT_REPORT_RIGHT | ids::FAULT_REPORT_LEFT => {
                FaultReport::decode(frame).map(Message::FaultReport)
            }
            _ => Err(DecodeError::UnknownId { id: frame.id }),
        }
    }

    /// Encodes as a classic frame after range checks (use [`CanFrame::into_fd`] for the
    /// FD variant).
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        match self {
            Message::RollerStatus(m) => m.encode(),
            Message::VelocityCommand(m) => m.encode(),
            Message::DriveControl(m) => m.encode(),
            Message::DriveConfig(m) => m.encode(),
            Message::HostHeartbeat(m) => m.encode(),
            Message::DriveHeartbeat(m) => m.encode(),
            Message::FaultReport(m) => m.encode(),
        }
    }

    /// Encodes without range checks (fault injection / tests), CRC still valid.
    pub fn encode_unchecked(&self) -> CanFrame {
        match self {
            Message::RollerStatus(m) => m.encode_unchecked(),
            Message::VelocityCommand(m) => m.encode_unchecked(),
            Message::DriveControl(m) => m.encode_unchecked(),
            Message::DriveConfig(m) => m.encode_unchecked(),
            Message::HostHeartbeat(m) => m.encode_unchecked(),
            Message::DriveHeartbeat(m) => m.encode_unchecked(),
            Message::FaultReport(m) => m.encode_unchecked(),
        }
    }

    /// CAN ID of this message.
    pub const fn id(&self) -> u16 {
        match self {
            Message::RollerStatus(m) => m.id(),
            Message::VelocityCommand(m) => m.id(),
            Message::DriveControl(m) => m.id(),
            Message::DriveConfig(m) => m.id(),
            Message::HostHeartbeat(m) => m.id(),
            Message::DriveHeartbeat(m) => m.id(),
            Message::FaultReport(m) => m.id(),
        }
    }

    /// Alive counter of this message.
    pub const fn alive(&self) -> AliveCounter {
        match self {
            Message::RollerStatus(m) => m.alive,
            Message::VelocityCommand(m) => m.alive,
            Message::DriveControl(m) => m.alive,
            Message::DriveConfig(m) => m.alive,
            Message::HostHeartbeat(m) => m.alive,
            Message::DriveHeartbeat(m) => m.alive,
            Message::FaultReport(m) => m.alive,
        }
    }
}
