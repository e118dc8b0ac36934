//! Operator commands: taken from the queue a few per cycle and applied by state.

use ergo_telemetry::{CommandResult, LoopState};

use super::{ControlLoop, MAX_COMMANDS_PER_CYCLE};
use crate::command::{CommandMsg, LoopCommand};
use crate::haptics::dynamics_acceptable;
use crate::io::RollerIo;
use crate::sink::TelemetrySink;

impl<IO: RollerIo, S: TelemetrySink> ControlLoop<IO, S> {
    pub(super) fn take_commands(&mut self) {
        let shutting_down = self.shared.shutdown_requested();
        // On shutdown the whole queue is purged at once; otherwise a few per cycle.
        let max = if shutting_down {
            usize::MAX
        } else {
            MAX_COMMANDS_PER_CYCLE
        };
        for _ in 0..max {
            let Ok(CommandMsg {
                seq,
                cmd,
                deadline_ns,
            }) = self.commands.pop()
            else {
                break;
            };
            let result = if self.now_ns > deadline_ns {
                // Whoever queued it has stopped waiting for the answer.
                CommandResult::Expired
            } else if shutting_down && cmd != LoopCommand::Stop {
                CommandResult::Cancelled
            } else {
                self.apply_command(cmd)
            };
            self.last_command_seq = seq;
            self.last_command_result = result;
        }
    }

    pub(super) fn apply_command(&mut self, cmd: LoopCommand) -> CommandResult {
        match cmd {
            LoopCommand::Start => {
                if self.state == LoopState::Ready {
                    self.haptics.hold();
                    self.cmd_rad_s = [0.0; 2];
                    self.state = LoopState::Running;
                    self.protocol.begin(self.now_ns);
                    self.metrics.reset();
                    CommandResult::Ok
                } else {
                    CommandResult::WrongState
                }
            }
            LoopCommand::Stop => {
                if self.state == LoopState::Running {
                    self.state = LoopState::SafeStop;
                }
                // Stopping something that is not moving is not an error.
                CommandResult::Ok
            }
            LoopCommand::ResetFault => {
                if self.state == LoopState::Fault {
                    self.faults.latched = 0;
                    self.faults.first = 0;
                    self.safety.reset();
                    self.pending.fault_reset = true;
                    self.enter_waiting(true);
                    CommandResult::Ok
                } else {
                    CommandResult::WrongState
                }
            }
            LoopCommand::SetDynamics(d) => {
                if self.state != LoopState::Ready {
                    CommandResult::WrongState
                } else if !dynamics_acceptable(&d) {
                    CommandResult::InvalidParameters
                } else {
                    self.haptics.set_dynamics(d);
                    // An armed protocol was resolved for the old dynamics.
                    self.protocol.disarm();
                    self.world.set_user(d);
                    CommandResult::Ok
                }
            }
            LoopCommand::LoadProtocol(specs) if self.state == LoopState::Ready => self
                .protocol
                .load_for(&specs, &self.cfg, self.haptics.user_dynamics()),
            LoopCommand::LoadProtocol(_) => CommandResult::WrongState,
        }
    }
}
