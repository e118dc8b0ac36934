//! CRC-8/SAE-J1850 (the AUTOSAR `Crc_CalculateCRC8`): poly 0x1D, init 0xFF, no
//! reflection, final XOR 0xFF; check value over ASCII "123456789" = 0x4B.
//!
//! Frame protection (AUTOSAR E2E profile 1 style with the CAN ID as data ID): the CRC
//! covers the 11-bit identifier as two bytes, little-endian (`id & 0xFF`, `id >> 8`),
//! followed by every payload byte except the last; the last payload byte holds the CRC.
//! A frame replayed on a different ID therefore fails its CRC.

/// Generator polynomial (x^8 + x^4 + x^3 + x^2 + 1).
pub const POLY: u8 = 0x1D;
/// Start value.
pub const INIT: u8 = 0xFF;
/// Final XOR.
pub const XOR_OUT: u8 = 0xFF;

const fn make_table() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut b = 0;
        while b < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ POLY
            } else {
                c << 1
            };
            b += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static TABLE: [u8; 256] = make_table();

/// Continues a CRC computation (`state` starts at [`INIT`]; no final XOR applied).
pub fn update(mut state: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        state = TABLE[(state ^ b) as usize];
    }
    state
}

/// CRC-8/SAE-J1850 of `bytes`.
pub fn crc8(bytes: &[u8]) -> u8 {
    update(INIT, bytes) ^ XOR_OUT
}

/// The protection CRC of a frame on `id` with `body` = payload without its CRC byte.
pub fn frame_crc(id: u16, body: &[u8]) -> u8 {
    let s = update(INIT, &[(id & 0xFF) as u8, (id >> 8) as u8]);
    update(s, body) ^ XOR_OUT
}

/// Recomputes and stores the protection CRC in the last payload byte of `frame` (for
/// encoders and for fault injection that edits a frame and re-seals it). Frames with an
/// empty payload are left untouched.
pub fn seal(frame: &mut crate::CanFrame) {
    let n = (frame.len as usize).min(crate::FD_MAX_LEN);
    if n == 0 {
        return;
    }
    let id = (frame.id & 0x7FF) as u16;
    frame.data[n - 1] = frame_crc(id, &frame.data[..n - 1]);
}

/// Whether the last payload byte of `frame` is the correct protection CRC.
pub fn verify(frame: &crate::CanFrame) -> bool {
    let n = (frame.len as usize).min(crate::FD_MAX_LEN);
    n > 0 && frame.data[n - 1] == frame_crc((frame.id & 0x7FF) as u16, &frame.data[..n - 1])
}
