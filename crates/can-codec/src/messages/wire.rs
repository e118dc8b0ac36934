//! Frame checks and field packing shared by every message's encode/decode.

use super::Side;
use crate::crc;
use crate::error::{DecodeError, Field};
use crate::frame::CanFrame;

pub(super) fn check_frame(frame: &CanFrame, id: u16, want_len: u8) -> Result<(), DecodeError> {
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

pub(super) fn check_len_crc(frame: &CanFrame, id: u16, want_len: u8) -> Result<(), DecodeError> {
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

pub(super) fn side_of(frame: &CanFrame, base: u16) -> Result<Side, DecodeError> {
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

pub(super) fn oor(id: u16, field: Field) -> DecodeError {
    DecodeError::OutOfRange { id, field }
}

pub(super) fn frame_with(id: u16, payload_len: u8, body: &[u8]) -> CanFrame {
    let mut f = CanFrame {
        id: id as u32,
        len: payload_len,
        ..CanFrame::default()
    };
    f.data[..body.len()].copy_from_slice(body);
    crc::seal(&mut f);
    f
}

pub(super) fn i24_to_bytes(v: i32) -> [u8; 3] {
    let b = v.to_le_bytes();
    [b[0], b[1], b[2]]
}

pub(super) fn i24_from_bytes(b: &[u8]) -> i32 {
    // Sign-extend bit 23 by shifting it into bit 31 and back.
    (((b[0] as u32) | (b[1] as u32) << 8 | (b[2] as u32) << 16) << 8) as i32 >> 8
}
