//! Drive management, host → drives: [`DriveControl`] and [`DriveConfig`].

use super::wire::{check_frame, frame_with, oor};
use super::{ControlBits, Side};
use crate::alive::AliveCounter;
use crate::error::{DecodeError, EncodeError, Field};
use crate::frame::CanFrame;
use crate::ids::{self, len};
use crate::units;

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
