//! Liveness and fault reporting: [`HostHeartbeat`], [`DriveHeartbeat`] and
//! [`FaultReport`].

use super::wire::{check_frame, check_len_crc, frame_with, oor, side_of};
use super::{DriveState, FaultCode, FaultFlags, HostState, Side};
use crate::alive::AliveCounter;
use crate::error::{DecodeError, EncodeError, Field};
use crate::frame::CanFrame;
use crate::ids::{self, len};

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
