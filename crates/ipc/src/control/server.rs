//! The daemon's end: a non-blocking listener polled by the supervisor every tick,
//! peer credentials checked per request, refusals listed for the log at a bounded rate.

use std::collections::VecDeque;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ergo_telemetry::{CommandKind, ControlRequest, ControlResponse, VERSION};

use crate::runtime::{RuntimeDir, RuntimeKind};
use crate::IpcError;

use super::{
    none_as_max, send_frame, wire, ControlActiveRequest, ControlPolicy, PeerCredentials, Verdict,
    CONTROL_IDLE_LIMIT, CONTROL_MAX_CLIENTS, MAX_REQUESTS_PER_POLL, REFUSALS_LISTED_PER_S,
    REQUEST_LEN,
};

/// A request the server refused (for the daemon's log).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// Who sent it.
    pub peer: PeerCredentials,
    /// Why.
    pub verdict: Verdict,
    /// The request's kind code (0 for a connection refused as Busy).
    pub kind: u32,
    /// The request's sequence number.
    pub seq: u64,
}

struct Connection {
    stream: UnixStream,
    peer: PeerCredentials,
    may_command: bool,
    buf: [u8; REQUEST_LEN],
    filled: usize,
    last_heard: Instant,
}

/// The daemon's end of the control service.
pub struct ControlServer {
    listener: UnixListener,
    path: PathBuf,
    policy: ControlPolicy,
    conns: Vec<Connection>,
    pending: VecDeque<ControlActiveRequest>,
    refusals: Vec<Refusal>,
    refusals_suppressed: u64,
    refusal_window: Option<(Instant, u32)>,
    idle_limit: Duration,
}

/// What the server refused since the last [`ControlServer::take_refusals`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Refusals {
    /// The first few of each second, in order.
    pub listed: Vec<Refusal>,
    /// How many more were refused and not listed.
    pub suppressed: u64,
}

fn setup_err(what: String) -> impl FnOnce(std::io::Error) -> IpcError {
    move |e| IpcError {
        what,
        detail: e.to_string(),
    }
}

impl ControlServer {
    /// Creates the socket of control service `service` in `dir` (a stale socket of
    /// a dead daemon is replaced; a live one is an error), mode 0660 for the system
    /// service (group ergod may reach it) or 0600 per user.
    pub fn bind(
        dir: &RuntimeDir,
        service: &str,
        policy: ControlPolicy,
    ) -> Result<ControlServer, IpcError> {
        let path = dir.control_socket(service).map_err(IpcError::from)?;
        if let Ok(m) = std::fs::symlink_metadata(&path) {
            if !m.file_type().is_socket() {
                return Err(IpcError {
                    what: format!("control socket {}", path.display()),
                    detail: "exists and is not a socket; remove it".into(),
                });
            }
            if UnixStream::connect(&path).is_ok() {
                return Err(IpcError {
                    what: format!("control socket {}", path.display()),
                    detail: "another ergod serves this control service; stop it or use \
                             another [telemetry] control_service"
                        .into(),
                });
            }
            std::fs::remove_file(&path)
                .map_err(setup_err(format!("remove stale {}", path.display())))?;
        }
        let listener =
            UnixListener::bind(&path).map_err(setup_err(format!("bind {}", path.display())))?;
        let mode = match dir.kind() {
            RuntimeKind::System => 0o660,
            RuntimeKind::PerUser => 0o600,
        };
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode))
            .map_err(setup_err(format!("chmod {}", path.display())))?;
        listener
            .set_nonblocking(true)
            .map_err(setup_err(format!("{}: non-blocking", path.display())))?;
        Ok(ControlServer {
            listener,
            path,
            policy,
            conns: Vec::new(),
            pending: VecDeque::new(),
            refusals: Vec::new(),
            refusals_suppressed: 0,
            refusal_window: None,
            idle_limit: CONTROL_IDLE_LIMIT,
        })
    }

    /// Closes connections silent for longer than `limit` instead of
    /// [`CONTROL_IDLE_LIMIT`].
    pub fn with_idle_limit(mut self, limit: Duration) -> Self {
        self.idle_limit = limit;
        self
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Who may command.
    pub fn policy(&self) -> &ControlPolicy {
        &self.policy
    }

    fn refuse(
        &mut self,
        stream: &UnixStream,
        peer: &PeerCredentials,
        verdict: Verdict,
        req: Option<&ControlRequest>,
    ) {
        let response = ControlResponse {
            version: VERSION,
            result: 0,
            seq: req.map_or(0, |r| r.seq),
            cycle: 0,
            fault_flags: 0,
            state: 0,
            first_fault: 0,
        };
        let reply = wire::Reply {
            verdict,
            peer_uid: peer.uid,
            control_gid: none_as_max(self.policy.control_gid),
            owner_uid: none_as_max(self.policy.owner_uid),
            response,
        };
        let _ = send_frame(stream, &wire::encode_reply(&reply));
        let now = Instant::now();
        let (start, n) = match self.refusal_window {
            Some((t, n)) if now.duration_since(t) < Duration::from_secs(1) => (t, n),
            _ => (now, 0),
        };
        if n >= REFUSALS_LISTED_PER_S {
            self.refusals_suppressed += 1;
        } else {
            self.refusals.push(Refusal {
                peer: peer.clone(),
                verdict,
                kind: req.map_or(0, |r| r.kind),
                seq: req.map_or(0, |r| r.seq),
            });
        }
        self.refusal_window = Some((start, n + 1));
    }

    fn accept_new(&mut self) {
        for _ in 0..CONTROL_MAX_CLIENTS {
            let stream = match self.listener.accept() {
                Ok((s, _)) => s,
                Err(_) => return,
            };
            let Ok(peer) = PeerCredentials::of(&stream) else {
                continue;
            };
            if stream.set_nonblocking(true).is_err() {
                continue;
            }
            if self.conns.len() >= CONTROL_MAX_CLIENTS {
                self.refuse(&stream, &peer, Verdict::Busy, None);
                continue;
            }
            let may_command = self.policy.may_command(&peer);
            self.conns.push(Connection {
                stream,
                peer,
                may_command,
                buf: [0; REQUEST_LEN],
                filled: 0,
                last_heard: Instant::now(),
            });
        }
    }

    /// Reads what connection `i` sent; false once it is closed or broken.
    fn read_conn(&mut self, i: usize) -> bool {
        for _ in 0..MAX_REQUESTS_PER_POLL {
            let c = &mut self.conns[i];
            match c.stream.read(&mut c.buf[c.filled..]) {
                Ok(0) => return false,
                Ok(n) => {
                    c.filled += n;
                    c.last_heard = Instant::now();
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    return c.last_heard.elapsed() <= self.idle_limit;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => return false,
            }
            if c.filled < REQUEST_LEN {
                continue;
            }
            c.filled = 0;
            let req = wire::decode_request(&c.buf);
            let needs_right = req.kind != CommandKind::Status.code();
            if needs_right && !c.may_command {
                let Ok(stream) = c.stream.try_clone() else {
                    return false;
                };
                let peer = c.peer.clone();
                self.refuse(&stream, &peer, Verdict::NotAuthorised, Some(&req));
                continue;
            }
            let Ok(stream) = c.stream.try_clone() else {
                return false;
            };
            self.pending.push_back(ControlActiveRequest {
                stream,
                payload: req,
                peer: c.peer.clone(),
                policy: self.policy.clone(),
            });
        }
        true
    }

    /// Accepts connections, reads requests, answers the unauthorised ones itself,
    /// and returns the next request to serve, if any. Never blocks.
    pub fn receive(&mut self) -> Result<Option<ControlActiveRequest>, IpcError> {
        if let Some(r) = self.pending.pop_front() {
            return Ok(Some(r));
        }
        self.accept_new();
        let mut i = 0;
        while i < self.conns.len() {
            if self.read_conn(i) {
                i += 1;
            } else {
                self.conns.swap_remove(i);
            }
        }
        Ok(self.pending.pop_front())
    }

    /// The requests refused since the last call (for the log): the first few of
    /// each second listed, the rest counted.
    pub fn take_refusals(&mut self) -> Refusals {
        Refusals {
            listed: std::mem::take(&mut self.refusals),
            suppressed: std::mem::take(&mut self.refusals_suppressed),
        }
    }
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
