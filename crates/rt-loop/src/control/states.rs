//! The state machine's steps: waiting, running, safe stop, fault, and the I/O command
//! each state writes.

use ergo_model::ChairModel;
use ergo_telemetry::{fault, LoopState, FAULT_COUNTER_SLOTS};

use super::ControlLoop;
use crate::io::{DriveRequest, HostPhase, IoCommand, RollerIo};
use crate::protocol_run::StageStep;
use crate::safety::{Reaction, Verdict};
use crate::sequencer::{SequencerStep, WaitPhase};
use crate::sink::TelemetrySink;

impl<IO: RollerIo, S: TelemetrySink> ControlLoop<IO, S> {
    pub(super) fn enter_waiting(&mut self, after_fault_reset: bool) {
        self.state = LoopState::WaitingForRollers;
        self.sequencer.restart();
        self.pending.config = true;
        self.io.restart_streams(after_fault_reset);
        self.cmd_rad_s = [0.0; 2];
        self.haptics.hold();
    }

    /// Latches what `v` found and starts the reaction.
    pub(super) fn apply(&mut self, v: Verdict) {
        let Some(first) = v.first else {
            return;
        };
        let newly = v.faults & !self.faults.latched;
        for b in 0..64u32 {
            if newly & (1 << b) != 0 {
                self.faults.counters[b as usize % FAULT_COUNTER_SLOTS] =
                    self.faults.counters[b as usize % FAULT_COUNTER_SLOTS].saturating_add(1);
                self.faults.total += 1;
            }
        }
        if self.faults.first == 0 && newly != 0 {
            let first_new = if newly & (1 << first) != 0 {
                first
            } else {
                newly.trailing_zeros()
            };
            self.faults.first = first_new + 1;
        }
        self.faults.latched |= v.faults;
        match (v.reaction(), self.state) {
            (_, LoopState::Fault) | (None, _) => {}
            (Some(Reaction::Emergency), _) => self.enter_fault(),
            (Some(Reaction::Ramp), LoopState::Running | LoopState::SafeStop) => {
                self.state = LoopState::SafeStop;
                self.haptics.hold();
            }
            (Some(Reaction::Ramp), _) => self.enter_fault(),
        }
    }

    pub(super) fn enter_fault(&mut self) {
        self.state = LoopState::Fault;
        self.cmd_rad_s = [0.0; 2];
        self.haptics.hold();
    }

    pub(super) fn step_state(&mut self) {
        if self.state != LoopState::Running {
            // Stopped, faulted or finished: a protocol never resumes.
            self.protocol.end();
        }
        match self.state {
            LoopState::Init => self.enter_waiting(false),
            LoopState::WaitingForRollers => {
                self.cmd_rad_s = [0.0; 2];
                self.haptics.hold();
                self.step_waiting();
            }
            LoopState::Ready | LoopState::Fault => {
                self.cmd_rad_s = [0.0; 2];
                self.haptics.hold();
            }
            LoopState::Running => self.step_running(),
            LoopState::SafeStop => self.step_safe_stop(),
        }
    }

    pub(super) fn step_waiting(&mut self) {
        match self.sequencer.step(&self.feedback) {
            SequencerStep::Wait => {}
            SequencerStep::SendConfig => self.pending.config = true,
            SequencerStep::Judge { window, complete } => {
                let j = self.safety.judge_calibration(
                    &window,
                    self.sequencer.calibrating_for(),
                    complete,
                );
                match self.sequencer.judged(&window, j) {
                    Some(offsets) => {
                        self.offsets_nm = offsets;
                        self.haptics.hold();
                        self.state = LoopState::Ready;
                    }
                    None if j == crate::safety::CalibrationJudgement::Fault => {
                        self.apply(Verdict {
                            faults: fault::CALIBRATION,
                            first: Some(fault::CALIBRATION.trailing_zeros()),
                        });
                    }
                    None => {}
                }
            }
        }
    }

    /// The user's moments: raw minus the calibrated zero, N·m.
    pub(super) fn user_moments_nm(&self) -> [f64; 2] {
        [
            self.feedback.rollers[0].moment_nm - self.offsets_nm[0],
            self.feedback.rollers[1].moment_nm - self.offsets_nm[1],
        ]
    }

    pub(super) fn step_running(&mut self) {
        let (user, ext) = (self.user_moments_nm(), self.world.moment_nm());
        // Without an external moment the user's moments go in untouched (bit-identical).
        let moments = if ext == [0.0; 2] {
            user
        } else {
            [user[0] + ext[0], user[1] + ext[1]]
        };
        let out = match self
            .protocol
            .step(self.now_ns, self.haptics.model().wheel_speeds())
        {
            StageStep::NoProtocol => self.haptics.step(moments),
            StageStep::Stage(_, demand) => self.haptics.step_stage(moments, &demand),
            StageStep::Finished => {
                // The end of the last stage is a normal stop: the ramp, then Ready.
                self.protocol.end();
                self.state = LoopState::SafeStop;
                self.step_safe_stop();
                return;
            }
        };
        let verdict = self.safety.assess_model(out.finite, out.wheel_speeds_rad_s);
        self.apply(verdict);
        match self.state {
            LoopState::Running => self
                .haptics
                .follow(&mut self.cmd_rad_s, out.wheel_speeds_rad_s),
            // A non-finite model ramps from the last good command, this very cycle.
            LoopState::SafeStop => self.step_safe_stop(),
            _ => {}
        }
    }

    pub(super) fn step_safe_stop(&mut self) {
        self.haptics.hold();
        if self.haptics.ramp_down(&mut self.cmd_rad_s) {
            if self.faults.latched != 0 {
                self.enter_fault();
            } else {
                self.state = LoopState::Ready;
            }
        }
    }

    pub(super) fn io_command(&self) -> IoCommand {
        let configuring = self.state == LoopState::WaitingForRollers
            && self.sequencer.phase() == WaitPhase::Configure;
        IoCommand {
            velocity_rad_s: (self.state != LoopState::Init).then_some(self.cmd_rad_s),
            drive: match self.state {
                LoopState::Init => DriveRequest::Disabled,
                LoopState::WaitingForRollers if configuring => DriveRequest::Disabled,
                LoopState::Fault => DriveRequest::QuickStop,
                _ => DriveRequest::Enabled,
            },
            fault_reset: self.pending.fault_reset,
            send_config: self.pending.config,
            configuring,
            host: match self.state {
                LoopState::Init | LoopState::WaitingForRollers => HostPhase::Starting,
                LoopState::Ready | LoopState::Running => HostPhase::Running,
                LoopState::SafeStop => HostPhase::Stopping,
                LoopState::Fault => HostPhase::Fault,
            },
        }
    }
}
