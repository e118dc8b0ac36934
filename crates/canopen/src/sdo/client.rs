//! The client side: one expedited transfer at a time per server, with its timeout.

use super::{SdoAbortCode, SdoData, SdoFrameError, SdoRequest, SdoResponse};
use crate::cob::NodeId;
use ergo_can_codec::CanFrame;

/// Why a client transfer failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoClientError {
    /// A transfer is already in progress (one at a time per server).
    Busy,
    /// No answer within the client's timeout (an abort 0x05040000 was sent).
    Timeout {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// The server aborted.
    Aborted {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Server's code.
        code: SdoAbortCode,
    },
    /// An answer for another object or of the wrong kind (upload answer to a download).
    Mismatch {
        /// Index of the pending transfer.
        index: u16,
        /// Subindex of the pending transfer.
        sub: u8,
    },
    /// The server answered with a segmented / block transfer or an unknown command.
    Unsupported {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
}

impl core::fmt::Display for SdoClientError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            SdoClientError::Busy => f.write_str("SDO transfer already in progress"),
            SdoClientError::Timeout { index, sub } => {
                write!(f, "object 0x{index:04X}:{sub}: SDO timeout (no answer)")
            }
            SdoClientError::Aborted { index, sub, code } => {
                write!(f, "object 0x{index:04X}:{sub}: {code}")
            }
            SdoClientError::Mismatch { index, sub } => {
                write!(
                    f,
                    "object 0x{index:04X}:{sub}: answer does not match the request"
                )
            }
            SdoClientError::Unsupported { index, sub } => write!(
                f,
                "object 0x{index:04X}:{sub}: server uses segmented/block transfer (not supported)"
            ),
        }
    }
}

/// A finished client transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoOutcome {
    /// The write was confirmed.
    Downloaded {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// The read value.
    Uploaded {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Value.
        data: SdoData,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Pending {
    index: u16,
    sub: u8,
    upload: bool,
    deadline_ns: u64,
}

/// The client side of one server: one transfer at a time, with a timeout in the
/// caller's time base. Sans I/O: it returns frames to send and takes received ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SdoClient {
    server: NodeId,
    timeout_ns: u64,
    pending: Option<Pending>,
}

impl SdoClient {
    /// A client of `server` that gives up after `timeout_ns` without an answer.
    pub const fn new(server: NodeId, timeout_ns: u64) -> Self {
        SdoClient {
            server,
            timeout_ns,
            pending: None,
        }
    }
    /// The server.
    pub const fn server(&self) -> NodeId {
        self.server
    }
    /// Whether a transfer is in progress.
    pub const fn is_busy(&self) -> bool {
        self.pending.is_some()
    }

    fn start(
        &mut self,
        req: SdoRequest,
        upload: bool,
        now_ns: u64,
    ) -> Result<CanFrame, SdoClientError> {
        if self.pending.is_some() {
            return Err(SdoClientError::Busy);
        }
        let (index, sub) = req.address();
        self.pending = Some(Pending {
            index,
            sub,
            upload,
            deadline_ns: now_ns.saturating_add(self.timeout_ns),
        });
        Ok(req.encode(self.server))
    }

    /// Starts a write; returns the frame to send.
    pub fn download(
        &mut self,
        index: u16,
        sub: u8,
        data: SdoData,
        now_ns: u64,
    ) -> Result<CanFrame, SdoClientError> {
        self.start(SdoRequest::Download { index, sub, data }, false, now_ns)
    }

    /// Starts a read; returns the frame to send.
    pub fn upload(&mut self, index: u16, sub: u8, now_ns: u64) -> Result<CanFrame, SdoClientError> {
        self.start(SdoRequest::Upload { index, sub }, true, now_ns)
    }

    /// Offers a received frame. `None` if it is not this server's response or nothing
    /// is pending; otherwise the transfer ends with its outcome.
    pub fn on_frame(&mut self, f: &CanFrame) -> Option<Result<SdoOutcome, SdoClientError>> {
        let p = self.pending?;
        let r = match SdoResponse::decode(f, self.server) {
            Ok(r) => r,
            Err(SdoFrameError::Frame(_)) => return None,
            Err(SdoFrameError::Unsupported { .. }) => {
                self.pending = None;
                return Some(Err(SdoClientError::Unsupported {
                    index: p.index,
                    sub: p.sub,
                }));
            }
        };
        self.pending = None;
        let mismatch = Err(SdoClientError::Mismatch {
            index: p.index,
            sub: p.sub,
        });
        if r.address() != (p.index, p.sub) {
            return Some(mismatch);
        }
        Some(match r {
            SdoResponse::Abort { index, sub, code } => {
                Err(SdoClientError::Aborted { index, sub, code })
            }
            SdoResponse::Downloaded { index, sub } if !p.upload => {
                Ok(SdoOutcome::Downloaded { index, sub })
            }
            SdoResponse::Uploaded { index, sub, data } if p.upload => {
                Ok(SdoOutcome::Uploaded { index, sub, data })
            }
            _ => mismatch,
        })
    }

    /// Checks the timeout at `now_ns`: on expiry the transfer ends and the abort frame
    /// (0x05040000) to send to the server is returned with the error.
    pub fn poll_timeout(&mut self, now_ns: u64) -> Option<(SdoClientError, CanFrame)> {
        let p = self.pending?;
        if now_ns < p.deadline_ns {
            return None;
        }
        self.pending = None;
        let abort = SdoRequest::Abort {
            index: p.index,
            sub: p.sub,
            code: SdoAbortCode::TIMEOUT,
        }
        .encode(self.server);
        Some((
            SdoClientError::Timeout {
                index: p.index,
                sub: p.sub,
            },
            abort,
        ))
    }
}
