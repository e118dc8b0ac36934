//! Typed protocol messages and their encode/decode. Layouts: `docs/can-protocol.md`.
//!
//! All multi-byte fields are little-endian. Every message is E2E protected: a 4-bit
//! alive counter and a CRC-8 (see [`crate::crc`]) in the last byte.

mod codes;
mod cyclic;
mod drive;
mod liveness;
mod wire;

pub use codes::{ControlBits, DriveState, FaultCode, FaultFlags, HostState, Side};
pub use cyclic::{RollerStatus, VelocityCommand};
pub use drive::{DriveConfig, DriveControl};
pub use liveness::{DriveHeartbeat, FaultReport, HostHeartbeat};

use crate::alive::AliveCounter;
use crate::error::{DecodeError, EncodeError};
use crate::frame::CanFrame;
use crate::ids;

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
