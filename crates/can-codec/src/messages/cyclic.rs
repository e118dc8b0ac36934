//! The cyclic messages: [`RollerStatus`] (drive → host) and [`VelocityCommand`]
//! (host → drives).

use super::wire::{
    check_frame, check_len_crc, frame_with, i24_from_bytes, i24_to_bytes, oor, side_of,
};
use super::{DriveState, Side};
use crate::alive::AliveCounter;
use crate::error::{DecodeError, EncodeError, Field};
use crate::frame::CanFrame;
use crate::ids::{self, len};
use crate::units;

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
