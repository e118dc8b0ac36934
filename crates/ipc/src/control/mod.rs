//! The control service: `ergo ctl` → the daemon's supervisor, over a unix stream
//! socket in the runtime directory (`/run/ergod/ergod-control.sock`), authorised per
//! request with the kernel's peer credentials.
//!
//! Why a socket and not iceoryx2 request-response: iceoryx2 0.10 has no access
//! control of its own (its files are owner-only), so whatever may read the telemetry
//! (the service user) could also have sent Start. On a unix socket the kernel tells
//! the daemon who connected (`SO_PEERCRED`, `SO_PEERGROUPS`), which the peer cannot
//! forge, so commands are authorised separately from telemetry ([`ControlPolicy`]):
//! Status to anyone who can reach the socket, everything else to root, members of
//! [`CONTROL_GROUP`] (system service) or the user running a private daemon.
//!
//! The daemon side ([`ControlServer`]) never blocks: non-blocking accept, reads and
//! writes, polled by the supervisor every tick; a client that does not read its
//! answers is dropped. The tool side ([`ControlClient`]) waits with a timeout.
//!
//! The daemon's end is in `server`, the tool's end in `client`.

mod client;
mod peer;
mod server;
mod wire;

use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;
use std::time::Duration;

use ergo_telemetry::{CommandKind, ControlRequest, ControlResponse};

use crate::IpcError;

pub use client::{ControlClient, ControlError};
pub use peer::{group_id, group_name, user_name, ControlPolicy, PeerCredentials, CONTROL_GROUP};
pub use server::{ControlServer, Refusal, Refusals};
pub use wire::{Verdict, REPLY_LEN, REQUEST_LEN};

/// Control connections the daemon keeps open at once (more are answered Busy).
pub const CONTROL_MAX_CLIENTS: usize = 8;
/// Requests read from one connection per poll (the rest wait for the next tick).
const MAX_REQUESTS_PER_POLL: usize = 4;
/// A connection that sent nothing for this long is closed, so that idle clients
/// cannot hold all [`CONTROL_MAX_CLIENTS`] slots (`ergo ctl` sends at once).
pub const CONTROL_IDLE_LIMIT: Duration = Duration::from_secs(10);
/// Refusals listed for the log per second; more are only counted (a client
/// hammering the socket must not flood the journal).
const REFUSALS_LISTED_PER_S: u32 = 4;

fn none_as_max(v: Option<u32>) -> u32 {
    v.unwrap_or(u32::MAX)
}

/// One `send(2)` of a whole frame, non-blocking, without SIGPIPE.
fn send_frame(stream: &UnixStream, bytes: &[u8]) -> std::io::Result<()> {
    // SAFETY: `bytes` is a valid buffer of `len` bytes for the duration of the call.
    let n = unsafe {
        libc::send(
            stream.as_raw_fd(),
            bytes.as_ptr().cast(),
            bytes.len(),
            libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT,
        )
    };
    if n < 0 {
        return Err(std::io::Error::last_os_error());
    }
    if n as usize != bytes.len() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::WriteZero,
            "short write of a control reply",
        ));
    }
    Ok(())
}

/// A request the server received from an authorised peer (or a Status request) and
/// has not answered yet. Answer it with [`ControlActiveRequest::send_copy`].
#[derive(Debug)]
pub struct ControlActiveRequest {
    stream: UnixStream,
    payload: ControlRequest,
    peer: PeerCredentials,
    policy: ControlPolicy,
}

impl ControlActiveRequest {
    /// The request.
    pub fn payload(&self) -> &ControlRequest {
        &self.payload
    }

    /// Who sent it.
    pub fn peer(&self) -> &PeerCredentials {
        &self.peer
    }

    /// Sends the answer (non-blocking; a client that went away or does not read is
    /// an error the daemon may ignore).
    pub fn send_copy(&self, response: ControlResponse) -> Result<(), IpcError> {
        let reply = wire::Reply {
            verdict: Verdict::Answered,
            peer_uid: self.peer.uid,
            control_gid: none_as_max(self.policy.control_gid),
            owner_uid: none_as_max(self.policy.owner_uid),
            response,
        };
        send_frame(&self.stream, &wire::encode_reply(&reply)).map_err(|e| IpcError {
            what: "send control response".into(),
            detail: e.to_string(),
        })
    }
}

/// The `ergo ctl` word of a command kind.
pub fn command_name(k: CommandKind) -> &'static str {
    match k {
        CommandKind::Start => "start",
        CommandKind::Stop => "stop",
        CommandKind::ResetFault => "reset",
        CommandKind::Status => "status",
        CommandKind::SetDynamics => "set-dynamics",
        CommandKind::ProtocolStage => "start --protocol",
    }
}
