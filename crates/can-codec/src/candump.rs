//! `candump -l` log format: `(1436509052.249713) vcan0 123#DEADBEEF`; CAN FD frames as
//! `123##1DEADBEEF` (one hex flags digit after `##`: 1 = BRS, 2 = ESI); extended IDs with
//! 8 hex digits. This is what `candump -l`, `canplayer`, `cantools` and SavvyCAN read.

use crate::frame::{CanFrame, FrameError, FD_MAX_LEN};
use core::fmt::Write;
use core::time::Duration;

/// Writes one log line (without trailing newline).
pub fn write_line<W: Write>(
    w: &mut W,
    timestamp: Duration,
    iface: &str,
    frame: &CanFrame,
) -> core::fmt::Result {
    write!(
        w,
        "({}.{:06}) {} ",
        timestamp.as_secs(),
        timestamp.subsec_micros(),
        iface
    )?;
    if frame.extended {
        write!(w, "{:08X}", frame.id)?;
    } else {
        write!(w, "{:03X}", frame.id)?;
    }
    if frame.fd {
        write!(w, "##{:X}", if frame.brs { 1 } else { 0 })?;
    } else {
        w.write_char('#')?;
    }
    for b in frame.payload() {
        write!(w, "{b:02X}")?;
    }
    Ok(())
}

/// Why a log line could not be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParseError {
    /// Missing or malformed `(seconds.micros)` timestamp.
    Timestamp,
    /// Missing interface name.
    Interface,
    /// Malformed `ID#DATA` field.
    Frame,
    /// Remote (RTR) frames are not supported.
    Remote,
    /// The frame is not valid (ID range, length).
    Invalid(FrameError),
}

/// One parsed log line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogLine<'a> {
    /// Timestamp as logged.
    pub timestamp: Duration,
    /// Interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: CanFrame,
}

fn hex_val(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

fn parse_u64(s: &str) -> Option<u64> {
    if s.is_empty() || s.len() > 19 || !s.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// Parses one log line (surrounding whitespace allowed).
pub fn parse_line(line: &str) -> Result<LogLine<'_>, ParseError> {
    let line = line.trim();
    let rest = line.strip_prefix('(').ok_or(ParseError::Timestamp)?;
    let close = rest.find(')').ok_or(ParseError::Timestamp)?;
    let (secs, micros) = rest[..close].split_once('.').ok_or(ParseError::Timestamp)?;
    let secs = parse_u64(secs).ok_or(ParseError::Timestamp)?;
    if micros.len() != 6 {
        return Err(ParseError::Timestamp);
    }
    let micros = parse_u64(micros).ok_or(ParseError::Timestamp)?;
    let timestamp = Duration::new(secs, (micros * 1000) as u32);

    let mut fields = rest[close + 1..].split_ascii_whitespace();
    let iface = fields.next().ok_or(ParseError::Interface)?;
    let body = fields.next().ok_or(ParseError::Frame)?;
    // Trailing fields (e.g. candump's " R"/" T" direction marks) are ignored.

    let (id_s, data_s) = body.split_once('#').ok_or(ParseError::Frame)?;
    if id_s.is_empty() || id_s.len() > 8 || !id_s.bytes().all(|c| hex_val(c).is_some()) {
        return Err(ParseError::Frame);
    }
    let id = u32::from_str_radix(id_s, 16).map_err(|_| ParseError::Frame)?;
    let extended = id_s.len() > 3;
    let (fd, brs, data_hex) = if let Some(fd_part) = data_s.strip_prefix('#') {
        let flags = fd_part
            .bytes()
            .next()
            .and_then(hex_val)
            .ok_or(ParseError::Frame)?;
        (true, flags & 1 != 0, &fd_part[1..])
    } else {
        if data_s.starts_with('R') || data_s.starts_with('r') {
            return Err(ParseError::Remote);
        }
        (false, false, data_s)
    };
    let hex = data_hex.as_bytes();
    if hex.len() % 2 != 0 || hex.len() / 2 > FD_MAX_LEN {
        return Err(ParseError::Frame);
    }
    let mut frame = CanFrame {
        id,
        extended,
        fd,
        brs,
        len: (hex.len() / 2) as u8,
        ..CanFrame::default()
    };
    for (i, pair) in hex.chunks_exact(2).enumerate() {
        let hi = hex_val(pair[0]).ok_or(ParseError::Frame)?;
        let lo = hex_val(pair[1]).ok_or(ParseError::Frame)?;
        frame.data[i] = hi << 4 | lo;
    }
    frame.validate().map_err(ParseError::Invalid)?;
    Ok(LogLine {
        timestamp,
        iface,
        frame,
    })
}
