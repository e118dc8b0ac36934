//! Writing `candump -l` log files from frames seen by ergod or a simulator, so a session
//! can be decoded later with `config/ergometer.dbc` (cantools, SavvyCAN, Wireshark).

use core::time::Duration;
use ergo_can_codec::{candump, CanFrame};
use std::io::{self, Write};

/// Writes frames as `candump -l` lines to any `io::Write` (a file, a `Vec<u8>`).
/// Not for the real-time thread (formats text, does I/O): feed it from a logger.
pub struct CandumpWriter<W: Write> {
    out: W,
    iface: String,
    line: String,
}

impl<W: Write> CandumpWriter<W> {
    /// A writer labelling every line with `iface`.
    pub fn new(out: W, iface: impl Into<String>) -> Self {
        CandumpWriter {
            out,
            iface: iface.into(),
            line: String::with_capacity(160),
        }
    }

    /// Appends one frame with its timestamp (seconds since any epoch).
    pub fn write_frame(&mut self, timestamp: Duration, frame: &CanFrame) -> io::Result<()> {
        self.line.clear();
        candump::write_line(&mut self.line, timestamp, &self.iface, frame)
            .map_err(|_| io::Error::other("formatting a candump line failed"))?;
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Returns the underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}
