//! The control loop: one cycle is the pipeline commands → read → assess → step →
//! write → publish, with values passed between the parts:
//!
//! * [`RollerIo`]: the rollers behind a protocol (read inputs, write commands);
//! * [`Safety`]: the one place that decides faults;
//! * [`DriveSequencer`]: configure → enable → calibrate;
//! * [`Haptics`]: the model and the command limits.
//!
//! This file holds the state machine that joins them (states, latched faults, operator
//! commands). Deterministic: every input comes from the I/O, the command queue and the
//! `now_ns` argument; no clock, no allocation, no lock, no logging. [`crate::rt`] runs
//! it on a real-time thread; tests call [`ControlLoop::cycle`] in simulated time.
//!
//! The accessors are in `accessors`, operator commands in `commands`, the state steps
//! in `states` and the telemetry sample in `publish`.

use std::sync::Arc;

use ergo_drivers::CanTransport;
use ergo_model::{AnyModel, ChairModel, ModelKind};
use ergo_telemetry::{CommandResult, LoopState, TelemetrySample, FAULT_COUNTER_SLOTS};

use crate::command::CommandReceiver;
use crate::config::{LoopConfig, LoopConfigError};
use crate::haptics::Haptics;
use crate::io::{Feedback, RollerIo};
use crate::live_metrics::LiveMetrics;
use crate::project_io::ProjectIo;
use crate::protocol_run::ProtocolRunner;
use crate::safety::{LoopView, Safety};
use crate::sequencer::DriveSequencer;
use crate::shared::LoopShared;
use crate::sink::TelemetrySink;
use crate::world_stage::WorldStage;

mod accessors;
mod commands;
mod publish;
mod states;

/// Most commands taken from the queue per cycle.
pub const MAX_COMMANDS_PER_CYCLE: usize = 4;

/// Timing of one cycle as measured by the runner (zeros in simulated time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleTiming {
    /// How late the thread woke for this cycle, ns.
    pub wake_latency_ns: u64,
    /// Compute time of the previous cycle, ns.
    pub prev_compute_ns: u64,
    /// Periods skipped since the previous cycle (missed deadlines).
    pub missed: u64,
}

/// Latched faults with their counters.
#[derive(Debug, Clone, Copy)]
struct Faults {
    latched: u64,
    first: u32,
    counters: [u32; FAULT_COUNTER_SLOTS],
    total: u64,
}

/// Requests for the next write that outlive the cycle that made them.
#[derive(Debug, Clone, Copy)]
struct Pending {
    fault_reset: bool,
    config: bool,
}

/// The control loop over a [`RollerIo`], publishing into a [`TelemetrySink`].
pub struct ControlLoop<IO: RollerIo, S: TelemetrySink> {
    cfg: LoopConfig,
    period_ns: u64,
    io: IO,
    safety: Safety,
    sequencer: DriveSequencer,
    haptics: Haptics,
    protocol: ProtocolRunner,
    metrics: LiveMetrics,
    world: WorldStage,
    sink: S,
    commands: CommandReceiver,
    shared: Arc<LoopShared>,

    state: LoopState,
    cycle: u64,
    now_ns: u64,
    feedback: Feedback,
    offsets_nm: [f64; 2],
    cmd_rad_s: [f64; 2],
    faults: Faults,
    pending: Pending,
    status_missing: u64,
    missed_deadlines: u64,
    timing: CycleTiming,
    last_command_seq: u64,
    last_command_result: CommandResult,
    sample: TelemetrySample,
}

impl<IO: RollerIo, S: TelemetrySink> core::fmt::Debug for ControlLoop<IO, S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ControlLoop")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .field("faults", &self.faults.latched)
            .finish()
    }
}

impl<T: CanTransport, S: TelemetrySink> ControlLoop<ProjectIo<T>, S> {
    /// A loop speaking the project protocol over `transport` (see [`Self::new`]).
    pub fn over_can(
        cfg: LoopConfig,
        model: AnyModel,
        transport: T,
        sink: S,
        commands: CommandReceiver,
    ) -> Result<Self, LoopConfigError> {
        let io = ProjectIo::new(transport, &cfg)?;
        Self::new(cfg, model, io, sink, commands)
    }
}

impl<IO: RollerIo, S: TelemetrySink> ControlLoop<IO, S> {
    /// A loop in [`LoopState::Init`]. `model` is held at rest until Running.
    /// Allocates only here (the shared state); [`ControlLoop::cycle`] never does.
    pub fn new(
        cfg: LoopConfig,
        model: AnyModel,
        io: IO,
        sink: S,
        commands: CommandReceiver,
    ) -> Result<Self, LoopConfigError> {
        cfg.validate()?;
        let s = &cfg.safety;
        let haptics = Haptics::new(
            model,
            cfg.dt_s(),
            s.max_wheel_speed_rad_s,
            s.max_accel_rad_s2,
            s.safe_stop_decel_rad_s2,
        );
        let rear_wheel_radius_m = haptics.model().geometry().rear_wheel_radius();
        let metrics = LiveMetrics::new(cfg.dt_s());
        let mut sample = TelemetrySample::EMPTY;
        sample.rate_hz = cfg.rate_hz;
        sample.model_kind = match haptics.model().kind() {
            ModelKind::Ire => 0,
            ModelKind::Wsc => 1,
        };
        Ok(ControlLoop {
            period_ns: cfg.period_ns(),
            safety: Safety::new(&cfg),
            sequencer: DriveSequencer::new(cfg.calibration_cycles(), s.rest_speed_rad_s),
            world: WorldStage::new(&cfg, *haptics.model().dynamics()),
            haptics,
            protocol: ProtocolRunner::new(rear_wheel_radius_m),
            metrics,
            cfg,
            io,
            sink,
            commands,
            shared: Arc::new(LoopShared::new()),
            state: LoopState::Init,
            cycle: 0,
            now_ns: 0,
            feedback: Feedback::NONE,
            offsets_nm: [0.0; 2],
            cmd_rad_s: [0.0; 2],
            faults: Faults {
                latched: 0,
                first: 0,
                counters: [0; FAULT_COUNTER_SLOTS],
                total: 0,
            },
            pending: Pending {
                fault_reset: false,
                config: true,
            },
            status_missing: 0,
            missed_deadlines: 0,
            timing: CycleTiming::default(),
            last_command_seq: 0,
            last_command_result: CommandResult::None,
            sample,
        })
    }

    // ------------------------------------------------------------------ accessors

    /// Runs one control cycle at loop time `now_ns` (CLOCK_MONOTONIC in the daemon,
    /// simulated time in tests).
    pub fn cycle(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
        self.take_commands();
        // read
        self.io.read(self.cycle, &mut self.feedback);
        // assess
        let missed = self.timing.missed;
        if missed > 0 {
            self.missed_deadlines += missed;
            self.shared.add_missed(missed);
        }
        let view = LoopView {
            cycle: self.cycle,
            state: self.state,
            phase: self.sequencer.phase(),
            commanded_rad_s: self.cmd_rad_s,
            missed_periods: missed,
            supervisor_beats: self.shared.supervisor_beats(),
        };
        let verdict = self.safety.assess_inputs(&self.feedback, &view);
        self.apply(verdict);
        if self.state != LoopState::Init {
            let fresh = self.feedback.rollers.iter().filter(|r| r.fresh).count();
            self.status_missing += 2 - fresh as u64;
        }
        // step: the world first (terrain, mass, external moment for this cycle)
        self.world.update(self.cycle, &mut self.haptics);
        self.step_state();
        // write
        self.haptics.clamp_for_wire(&mut self.cmd_rad_s);
        let cmd = self.io_command();
        self.pending = Pending {
            fault_reset: false,
            config: false,
        };
        let report = self.io.write(&cmd);
        let verdict = self.safety.assess_write(&report);
        self.apply(verdict);
        self.publish();
        self.cycle += 1;
        self.timing = CycleTiming::default();
    }
}
