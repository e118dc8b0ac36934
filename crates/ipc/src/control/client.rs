//! The tool's end: connect, check who serves the socket, send one request and wait
//! for its answer with a timeout.

use std::io::Read;
use std::os::unix::fs::MetadataExt;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ergo_telemetry::{ControlRequest, ControlResponse};

use crate::runtime::{RuntimeDir, RuntimeDirError, RuntimeKind};

use super::{
    command_name, group_name, user_name, wire, PeerCredentials, Verdict, CONTROL_GROUP,
    CONTROL_MAX_CLIENTS, REPLY_LEN,
};

/// Why a control call failed (tool side). Every message says what to do.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The runtime directory cannot be used.
    #[error("{0}")]
    RuntimeDir(#[from] RuntimeDirError),
    /// Nothing listens on the socket.
    #[error("no ergod serves control at {path} ({detail}; is ergod running, as this user or as the system service?)")]
    NoDaemon {
        /// The socket.
        path: PathBuf,
        /// The OS error.
        detail: String,
    },
    /// The file system does not let this user reach the socket.
    #[error("permission denied reaching {path} as {who}: {hint}")]
    NoAccess {
        /// The socket.
        path: PathBuf,
        /// `uid N (name)`.
        who: String,
        /// What would give access.
        hint: String,
    },
    /// The daemon refused the command for this user.
    #[error("ergod refused `{what}` from {who}: commands need {need}; `ergo ctl status` needs none of these (see \"Telemetry and control\" in docs/architecture.md)")]
    NotAuthorised {
        /// The command.
        what: String,
        /// `uid N (name)`.
        who: String,
        /// Who may.
        need: String,
    },
    /// Too many control clients at once.
    #[error("ergod has {CONTROL_MAX_CLIENTS} control clients connected already; try again")]
    Busy,
    /// The socket is served by someone other than the runtime directory's owner.
    #[error("{path} is served by uid {server_uid}, not by the owner of its directory (uid {owner_uid}): refusing to talk to it")]
    WrongServer {
        /// The socket.
        path: PathBuf,
        /// Who serves it.
        server_uid: u32,
        /// Who should.
        owner_uid: u32,
    },
    /// Anything else on the socket.
    #[error("control socket {path}: {what}: {detail}")]
    Io {
        /// The socket.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The OS error or protocol problem.
        detail: String,
    },
}

fn who(uid: u32) -> String {
    format!("uid {uid} ({})", user_name(uid))
}

/// The tool's end of the control service.
pub struct ControlClient {
    stream: UnixStream,
    path: PathBuf,
    kind: RuntimeKind,
}

impl ControlClient {
    /// Connects to control service `service` of the daemon using `dir`, and checks
    /// that the socket is served by the directory's owner (or root).
    pub fn connect(dir: &RuntimeDir, service: &str) -> Result<ControlClient, ControlError> {
        let path = dir.control_socket(service)?;
        let stream = match UnixStream::connect(&path) {
            Ok(s) => s,
            Err(e) => {
                use std::io::ErrorKind::*;
                return Err(match e.kind() {
                    NotFound | ConnectionRefused => ControlError::NoDaemon {
                        path,
                        detail: e.to_string(),
                    },
                    PermissionDenied => ControlError::NoAccess {
                        // SAFETY: geteuid has no preconditions.
                        who: who(unsafe { libc::geteuid() }),
                        hint: match dir.kind() {
                            RuntimeKind::System => format!(
                                "{} is open to the service user and group ergod only \
                                 (an administrator: usermod -aG ergod {})",
                                dir.path().display(),
                                user_name(dir.euid())
                            ),
                            RuntimeKind::PerUser => format!(
                                "{} is private to the user running that ergod",
                                dir.path().display()
                            ),
                        },
                        path,
                    },
                    _ => ControlError::Io {
                        path,
                        what: "connect",
                        detail: e.to_string(),
                    },
                });
            }
        };
        let io = |path: &Path, what: &'static str| {
            let path = path.to_path_buf();
            move |e: std::io::Error| ControlError::Io {
                path,
                what,
                detail: e.to_string(),
            }
        };
        let server = PeerCredentials::of(&stream).map_err(io(&path, "peer credentials"))?;
        let owner_uid = std::fs::metadata(dir.path())
            .map_err(io(&path, "stat its directory"))?
            .uid();
        if server.uid != owner_uid && server.uid != 0 {
            return Err(ControlError::WrongServer {
                path,
                server_uid: server.uid,
                owner_uid,
            });
        }
        Ok(ControlClient {
            stream,
            path,
            kind: dir.kind(),
        })
    }

    /// Sends `req` and waits up to `timeout` for the answer: `Ok(None)` if none came.
    pub fn call(
        &mut self,
        req: ControlRequest,
        timeout: Duration,
    ) -> Result<Option<ControlResponse>, ControlError> {
        let path = self.path.clone();
        let io = |what: &'static str| {
            let path = path.clone();
            move |e: std::io::Error| ControlError::Io {
                path,
                what,
                detail: e.to_string(),
            }
        };
        let deadline = Instant::now() + timeout;
        self.stream
            .set_write_timeout(Some(timeout.max(Duration::from_millis(1))))
            .map_err(io("set a timeout"))?;
        use std::io::Write;
        self.stream
            .write_all(&wire::encode_request(&req))
            .map_err(io("send the request"))?;
        let mut buf = [0u8; REPLY_LEN];
        let mut filled = 0;
        while filled < REPLY_LEN {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.stream
                .set_read_timeout(Some(left))
                .map_err(io("set a timeout"))?;
            match self.stream.read(&mut buf[filled..]) {
                Ok(0) => {
                    return Err(ControlError::Io {
                        path,
                        what: "read the answer",
                        detail: "ergod closed the connection".into(),
                    })
                }
                Ok(n) => filled += n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io("read the answer")(e)),
            }
        }
        let reply = wire::decode_reply(&buf).ok_or_else(|| ControlError::Io {
            path: path.clone(),
            what: "read the answer",
            detail: "not an ergod control reply".into(),
        })?;
        match reply.verdict {
            Verdict::Answered => Ok(Some(reply.response)),
            Verdict::Busy => Err(ControlError::Busy),
            Verdict::NotAuthorised => Err(ControlError::NotAuthorised {
                what: req.command_kind().map_or_else(
                    || format!("command {}", req.kind),
                    |k| command_name(k).into(),
                ),
                who: who(reply.peer_uid),
                need: self.need(&reply),
            }),
        }
    }

    /// Who may command, from the daemon's reply.
    fn need(&self, reply: &wire::Reply) -> String {
        let mut who_may = vec!["root".to_string()];
        if reply.owner_uid != u32::MAX && reply.owner_uid != 0 {
            who_may.push(format!(
                "the user running this private ergod, {}",
                who(reply.owner_uid)
            ));
        }
        if reply.control_gid != u32::MAX {
            who_may.push(format!(
                "membership in group {} (gid {}; an administrator: usermod -aG {} {})",
                group_name(reply.control_gid),
                reply.control_gid,
                group_name(reply.control_gid),
                user_name(reply.peer_uid)
            ));
        } else if self.kind == RuntimeKind::System {
            who_may.push(format!(
                "membership in group {CONTROL_GROUP}, which does not exist on this machine \
                 (an administrator: groupadd --system {CONTROL_GROUP})"
            ));
        }
        match who_may.len() {
            1 => who_may.remove(0),
            _ => {
                let last = who_may.pop().unwrap_or_default();
                format!("{} or {last}", who_may.join(", "))
            }
        }
    }
}
