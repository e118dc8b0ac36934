//! SDO expedited transfer (CiA 301 §7.2.4): requests on 0x600 + node, responses on
//! 0x580 + node, 8 bytes each: byte 0 command specifier, bytes 1–2 index (LE), byte 3
//! subindex, bytes 4–7 data or abort code.
//!
//! **Only expedited transfers** (values of 1–4 bytes). Every object ergod configures or
//! reads on a drive or a sensor is at most 32 bits wide (modes, option codes, COB-IDs,
//! mapping entries, heartbeat times, decelerations, limits, factor-group numerators
//! and denominators); the only longer objects are strings (device name 0x1008, versions
//! 0x1009/0x100A) that the EDS already carries. So segmented and block transfers are
//! recognised and refused: a server answers them with abort 0x05040001 (command
//! specifier not valid), a client reports [`SdoClientError::Unsupported`].
//!
//! Bytes a command marks as "not used" (data bytes beyond `n`, bytes 4–7 of an upload
//! request or download response) are ignored on decode and sent as zero.
//!
//! Abort codes are in `abort`, the server side in `server`, the client in `client`.

use crate::cob::NodeId;
use crate::error::{check_id, DecodeError};
use ergo_can_codec::CanFrame;

mod abort;
mod client;
mod server;

pub use abort::SdoAbortCode;
pub use client::{SdoClient, SdoClientError, SdoOutcome};
pub use server::{serve, ObjectAccess};

/// SDO frame length (always 8).
pub const LEN: u8 = 8;

/// The data of an expedited transfer: 1–4 bytes, little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoData {
    len: u8,
    bytes: [u8; 4],
}

impl SdoData {
    /// From 1–4 bytes; `None` for an empty or longer slice.
    pub fn new(bytes: &[u8]) -> Option<SdoData> {
        if bytes.is_empty() || bytes.len() > 4 {
            return None;
        }
        let mut b = [0; 4];
        b[..bytes.len()].copy_from_slice(bytes);
        Some(SdoData {
            len: bytes.len() as u8,
            bytes: b,
        })
    }
    /// An UNSIGNED8.
    pub const fn from_u8(v: u8) -> SdoData {
        SdoData {
            len: 1,
            bytes: [v, 0, 0, 0],
        }
    }
    /// An UNSIGNED16.
    pub const fn from_u16(v: u16) -> SdoData {
        let b = v.to_le_bytes();
        SdoData {
            len: 2,
            bytes: [b[0], b[1], 0, 0],
        }
    }
    /// An UNSIGNED32.
    pub const fn from_u32(v: u32) -> SdoData {
        SdoData {
            len: 4,
            bytes: v.to_le_bytes(),
        }
    }
    /// An INTEGER8.
    pub const fn from_i8(v: i8) -> SdoData {
        Self::from_u8(v as u8)
    }
    /// An INTEGER16.
    pub const fn from_i16(v: i16) -> SdoData {
        Self::from_u16(v as u16)
    }
    /// An INTEGER32.
    pub const fn from_i32(v: i32) -> SdoData {
        Self::from_u32(v as u32)
    }
    /// Number of bytes, 1..=4.
    pub const fn len(&self) -> u8 {
        self.len
    }
    /// Never true (an expedited transfer carries at least one byte).
    pub const fn is_empty(&self) -> bool {
        false
    }
    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len as usize]
    }
    /// The value zero-extended to 32 bits.
    pub const fn to_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }
    /// The value sign-extended from its length to 32 bits.
    pub const fn to_i32(&self) -> i32 {
        let shift = 32 - 8 * self.len as u32;
        ((self.to_u32() << shift) as i32) >> shift
    }
}

/// A request from an SDO client to a server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Expedited download (write) of 1–4 bytes.
    Download {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value.
        data: SdoData,
    },
    /// Upload (read) request.
    Upload {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// The client aborts the transfer (no answer).
    Abort {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Why.
        code: SdoAbortCode,
    },
}

/// An answer from an SDO server.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Download confirmed.
    Downloaded {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// Expedited upload with the value.
    Uploaded {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value.
        data: SdoData,
    },
    /// The server refuses.
    Abort {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Why.
        code: SdoAbortCode,
    },
}

/// Why an SDO frame is not a usable expedited request/response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoFrameError {
    /// Wrong ID, extended ID or length.
    Frame(DecodeError),
    /// A segmented / block transfer, an unknown command specifier or a reserved bit:
    /// a server answers with [`SdoAbortCode::COMMAND_SPECIFIER`].
    Unsupported {
        /// Object index of the frame (bytes 1–2).
        index: u16,
        /// Subindex (byte 3).
        sub: u8,
        /// Byte 0.
        command: u8,
    },
}

impl From<DecodeError> for SdoFrameError {
    fn from(e: DecodeError) -> Self {
        SdoFrameError::Frame(e)
    }
}

fn frame(id: u16, command: u8, index: u16, sub: u8, data: [u8; 4]) -> CanFrame {
    let mut f = CanFrame {
        id: id as u32,
        len: LEN,
        ..CanFrame::default()
    };
    f.data[0] = command;
    f.data[1..3].copy_from_slice(&index.to_le_bytes());
    f.data[3] = sub;
    f.data[4..8].copy_from_slice(&data);
    f
}

/// `(command, index, sub, data)` of a checked 8-byte SDO frame on `id`.
fn fields(f: &CanFrame, id: u16) -> Result<(u8, u16, u8, [u8; 4]), DecodeError> {
    let id = check_id(f, id)?;
    if f.len != LEN {
        return Err(DecodeError::WrongLength { id, got: f.len });
    }
    let p = f.payload();
    Ok((
        p[0],
        u16::from_le_bytes([p[1], p[2]]),
        p[3],
        [p[4], p[5], p[6], p[7]],
    ))
}

/// Expedited data from `command` (bits: n = 3–2, e = 1, s = 0) and the data bytes;
/// `None` for a segmented (e = 0) initiate. s = 0 ("size not indicated") means 4 bytes.
fn expedited(command: u8, data: [u8; 4]) -> Option<SdoData> {
    if command & 0x02 == 0 {
        return None;
    }
    let len = if command & 0x01 != 0 {
        4 - ((command >> 2) & 0x03)
    } else {
        4
    };
    SdoData::new(&data[..len as usize])
}

fn expedited_command(base: u8, data: &SdoData) -> u8 {
    base | ((4 - data.len) << 2) | 0x03
}

fn abort_data(code: SdoAbortCode) -> [u8; 4] {
    code.0.to_le_bytes()
}

impl SdoRequest {
    /// The request frame to the server `server` (0x600 + node).
    pub fn encode(&self, server: NodeId) -> CanFrame {
        let id = server.sdo_request_id();
        match *self {
            SdoRequest::Download { index, sub, data } => {
                frame(id, expedited_command(0x20, &data), index, sub, data.bytes)
            }
            SdoRequest::Upload { index, sub } => frame(id, 0x40, index, sub, [0; 4]),
            SdoRequest::Abort { index, sub, code } => frame(id, 0x80, index, sub, abort_data(code)),
        }
    }

    /// Decodes a request to `server`.
    pub fn decode(f: &CanFrame, server: NodeId) -> Result<SdoRequest, SdoFrameError> {
        let (command, index, sub, data) = fields(f, server.sdo_request_id())?;
        let unsupported = SdoFrameError::Unsupported {
            index,
            sub,
            command,
        };
        match command >> 5 {
            // Initiate download: 001x nnes, x reserved.
            1 if command & 0x10 == 0 => expedited(command, data)
                .map(|data| SdoRequest::Download { index, sub, data })
                .ok_or(unsupported),
            // Initiate upload: 0100 0000.
            2 if command == 0x40 => Ok(SdoRequest::Upload { index, sub }),
            4 if command == 0x80 => Ok(SdoRequest::Abort {
                index,
                sub,
                code: SdoAbortCode(u32::from_le_bytes(data)),
            }),
            _ => Err(unsupported),
        }
    }

    /// Object index and subindex of the request.
    pub const fn address(&self) -> (u16, u8) {
        match *self {
            SdoRequest::Download { index, sub, .. }
            | SdoRequest::Upload { index, sub }
            | SdoRequest::Abort { index, sub, .. } => (index, sub),
        }
    }
}

impl SdoResponse {
    /// The response frame of server `server` (0x580 + node).
    pub fn encode(&self, server: NodeId) -> CanFrame {
        let id = server.sdo_response_id();
        match *self {
            SdoResponse::Downloaded { index, sub } => frame(id, 0x60, index, sub, [0; 4]),
            SdoResponse::Uploaded { index, sub, data } => {
                frame(id, expedited_command(0x40, &data), index, sub, data.bytes)
            }
            SdoResponse::Abort { index, sub, code } => {
                frame(id, 0x80, index, sub, abort_data(code))
            }
        }
    }

    /// Decodes a response of `server`.
    pub fn decode(f: &CanFrame, server: NodeId) -> Result<SdoResponse, SdoFrameError> {
        let (command, index, sub, data) = fields(f, server.sdo_response_id())?;
        let unsupported = SdoFrameError::Unsupported {
            index,
            sub,
            command,
        };
        match command >> 5 {
            3 if command == 0x60 => Ok(SdoResponse::Downloaded { index, sub }),
            // Initiate upload response: 010x nnes.
            2 if command & 0x10 == 0 => expedited(command, data)
                .map(|data| SdoResponse::Uploaded { index, sub, data })
                .ok_or(unsupported),
            4 if command == 0x80 => Ok(SdoResponse::Abort {
                index,
                sub,
                code: SdoAbortCode(u32::from_le_bytes(data)),
            }),
            _ => Err(unsupported),
        }
    }

    /// Object index and subindex of the response.
    pub const fn address(&self) -> (u16, u8) {
        match *self {
            SdoResponse::Downloaded { index, sub }
            | SdoResponse::Uploaded { index, sub, .. }
            | SdoResponse::Abort { index, sub, .. } => (index, sub),
        }
    }
}
