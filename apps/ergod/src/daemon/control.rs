//! The supervisor's side of the control service: client requests and the protocol
//! upload, forwarded to the loop one at a time and answered with its result.

use std::collections::VecDeque;
use std::time::Instant;

use ergo_rt_loop::Clock;
use ergo_rt_loop::{CommandSender, LoopCommand, LoopShared, MonotonicClock};
use ergo_telemetry::CommandResult;

use crate::protocol_upload::{Upload, UploadStep};
use crate::supervisor::{self, Decision, COMMAND_EXPIRY, COMMAND_TIMEOUT};
use ergo_ipc::ControlServer;

type ActiveRequest = ergo_ipc::ControlActiveRequest;

pub(super) struct InFlight {
    request: ActiveRequest,
    client_seq: u64,
    loop_seq: u64,
    deadline: Instant,
    /// New dynamics it carries (the upload checks later stages for them once applied).
    dynamics: Option<ergo_model::ChairDynamics>,
}

/// Serves the control service: at most one command in flight to the loop, so the
/// loop's `last_command_seq/result` always belongs to it.
pub(super) struct Control {
    pub(super) server: Option<ControlServer>,
    pub(super) sender: CommandSender,
    pub(super) next_seq: u64,
    pub(super) waiting: VecDeque<(ActiveRequest, u64, LoopCommand)>,
    pub(super) in_flight: Option<InFlight>,
    pub(super) upload: Upload,
}

impl Control {
    fn answer(req: &ActiveRequest, seq: u64, result: CommandResult, shared: &LoopShared) {
        let _ = req.send_copy(supervisor::response(seq, result, &shared.status()));
    }

    /// Queues a command of the daemon itself (autostart, shutdown, a client's). It
    /// expires in the loop before this side stops waiting for it, so a command the
    /// client was told timed out can never run later.
    pub(super) fn internal(&mut self, cmd: LoopCommand) -> Result<u64, CommandResult> {
        self.next_seq += 1;
        let deadline = MonotonicClock.now_ns() + COMMAND_EXPIRY.as_nanos() as u64;
        self.sender
            .send_until(self.next_seq, cmd, deadline)
            .map(|_| self.next_seq)
    }

    pub(super) fn poll(&mut self, shared: &LoopShared, shutting_down: bool) {
        if let Some(server) = &mut self.server {
            for _ in 0..16 {
                let req = match server.receive() {
                    Ok(Some(r)) => r,
                    _ => break,
                };
                let payload = *req.payload();
                match supervisor::decide(&payload, shutting_down) {
                    Decision::Answer(result) => Self::answer(&req, payload.seq, result, shared),
                    Decision::Stage(w) => match self.upload.accept(&w) {
                        UploadStep::More => {
                            Self::answer(&req, payload.seq, CommandResult::Ok, shared)
                        }
                        UploadStep::Refused(e) => {
                            tracing::warn!(
                                seq = payload.seq,
                                uid = req.peer().uid,
                                "protocol upload refused: {e}"
                            );
                            Self::answer(
                                &req,
                                payload.seq,
                                CommandResult::InvalidParameters,
                                shared,
                            )
                        }
                        UploadStep::Complete(specs) if self.waiting.len() < 8 => {
                            tracing::info!(
                                stages = specs.as_slice().len(),
                                seq = payload.seq,
                                uid = req.peer().uid,
                                "protocol uploaded: loading"
                            );
                            self.waiting.push_back((
                                req,
                                payload.seq,
                                LoopCommand::LoadProtocol(*specs),
                            ));
                        }
                        UploadStep::Complete(_) => {
                            Self::answer(&req, payload.seq, CommandResult::QueueFull, shared)
                        }
                    },
                    Decision::Forward(cmd) => {
                        if self.waiting.len() >= 8 {
                            Self::answer(&req, payload.seq, CommandResult::QueueFull, shared);
                        } else {
                            tracing::info!(command = ?cmd, seq = payload.seq, uid = req.peer().uid, "control request");
                            self.waiting.push_back((req, payload.seq, cmd));
                        }
                    }
                }
            }
            let refused = server.take_refusals();
            for r in &refused.listed {
                tracing::warn!(
                    uid = r.peer.uid,
                    pid = r.peer.pid,
                    kind = r.kind,
                    seq = r.seq,
                    "control request refused: {:?} (commands: {})",
                    r.verdict,
                    server.policy().describe()
                );
            }
            if refused.suppressed > 0 {
                tracing::warn!(count = refused.suppressed, "more control requests refused");
            }
        }
        if let Some(f) = &self.in_flight {
            let st = shared.status();
            if st.last_command_seq == f.loop_seq {
                let result = st.last_command_result;
                if let (CommandResult::Ok, Some(d)) = (result, f.dynamics) {
                    self.upload.set_user(ergo_rt_loop::user_model_of(&d));
                }
                tracing::info!(
                    seq = f.client_seq,
                    result = result.name(),
                    "control request done"
                );
                Self::answer(&f.request, f.client_seq, result, shared);
                self.in_flight = None;
            } else if Instant::now() > f.deadline {
                Self::answer(&f.request, f.client_seq, CommandResult::Timeout, shared);
                self.in_flight = None;
            }
        }
        if self.in_flight.is_none() {
            if let Some((request, client_seq, cmd)) = self.waiting.pop_front() {
                let dynamics = match cmd {
                    LoopCommand::SetDynamics(d) => Some(d),
                    _ => None,
                };
                match self.internal(cmd) {
                    Ok(loop_seq) => {
                        self.in_flight = Some(InFlight {
                            request,
                            client_seq,
                            loop_seq,
                            deadline: Instant::now() + COMMAND_TIMEOUT,
                            dynamics,
                        })
                    }
                    Err(r) => Self::answer(&request, client_seq, r, shared),
                }
            }
        }
    }
}
