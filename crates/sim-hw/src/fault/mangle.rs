//! Frame mangling: a frame rewritten to carry an invalid field under a valid CRC.

use ergo_can_codec::{crc, ids, CanFrame};

/// Makes a frame carry an invalid value with a correct CRC, per message type.
pub fn make_out_of_range(frame: &mut CanFrame) {
    let id = frame.id as u16;
    let n = frame.len as usize;
    match id {
        ids::ROLLER_STATUS_RIGHT | ids::ROLLER_STATUS_LEFT if n == 8 => {
            frame.data[6] = (frame.data[6] & 0xF0) | 0x0F; // state code 15: reserved
        }
        ids::DRIVE_HEARTBEAT_RIGHT | ids::DRIVE_HEARTBEAT_LEFT if n >= 1 => frame.data[0] = 0x0F,
        ids::FAULT_REPORT_RIGHT | ids::FAULT_REPORT_LEFT if n == 8 => frame.data[3] |= 0x80,
        ids::VELOCITY_COMMAND if n == 8 => {
            // +200 rad/s: raw 2_000_000 (the limit is 1_000_000).
            let b = 2_000_000i32.to_le_bytes();
            frame.data[..3].copy_from_slice(&b[..3]);
        }
        ids::DRIVE_CONTROL if n >= 1 => frame.data[0] |= 0x80,
        ids::DRIVE_CONFIG if n == 8 => {
            frame.data[0] = 0;
            frame.data[1] = 0; // watchdog 0 ms: invalid
        }
        ids::HOST_HEARTBEAT if n >= 1 => frame.data[0] = 0x0F,
        _ => {
            if n > 1 {
                frame.data[0] ^= 0xFF;
            }
        }
    }
    crc::seal(frame);
}
