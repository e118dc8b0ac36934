//! `ergo-rt-loop`: ergod's real-time control loop and safety state machine.
//!
//! * [`ControlLoop`]: the pure cycle logic, generic over the rollers' I/O
//!   ([`RollerIo`]; [`ProjectIo`] speaks the project protocol over any
//!   [`ergo_drivers::CanTransport`]) and a [`TelemetrySink`]. [`ControlLoop::cycle`]
//!   takes the time as an argument: deterministic, no clock, no allocation, no lock, no
//!   logging. One cycle: commands → read → assess ([`Safety`], the one place that
//!   decides faults) → step ([`DriveSequencer`] or [`Haptics`]) → write → telemetry.
//! * Safety state machine ([`LoopState`]): Init → WaitingForRollers (configure the
//!   drives' watchdog, enable, zero-moment calibration at rest) → Ready → Running →
//!   SafeStop → Fault (latched; [`LoopCommand::ResetFault`] leaves it). Faults and
//!   reactions: `docs/safety.md`.
//! * [`rt`]: the real-time runner (mlockall → SCHED_FIFO → pinning → stack pre-fault,
//!   `clock_nanosleep` absolute deadlines, overrun skipping), typed setup errors.
//! * [`LoopShared`]: atomics + fixed-bucket [`Histogram`]s other threads read.
//! * [`RuntimeInputs`]: the world and external-moment inputs, validated off the loop
//!   and handed over through a seqlock; applied each cycle with the configured
//!   [`ergo_model::World`] (`docs/world.md`).
//! * [`command_queue`]: lock-free SPSC command queue into the loop.
//! * [`alloc_count`]: a counting global allocator for the zero-allocation proofs.
#![warn(missing_docs)]

pub mod alloc_count;
pub mod capture;
mod cia402_config;
mod cia402_io;
mod cia402_shutdown;
mod cia402_startup;
mod command;
mod config;
mod config_check;
mod control;
mod haptics;
pub mod histogram;
mod inputs;
mod io;
mod live_metrics;
mod monitor;
mod project_io;
mod protocol_run;
pub mod rt;
mod rx_queue;
mod safety;
mod sequencer;
mod shared;
mod sink;
mod world_stage;

pub use capture::{candump_line, capture_queue, Capture, CaptureDrain, CaptureRecord, Direction};
pub use cia402_config::{
    BusLayout, Cia402Config, Cia402ConfigError, Cia402Error, DriveLimits, MomentSensors,
    StatuswordTransport, ABORT_CONNECTION_OPTION, DRIVE_SPEED_LIMIT_FACTOR, HOST_HEARTBEAT_DIVISOR,
    NODE_HEARTBEAT_FACTOR, QUICK_STOP_OPTION,
};
pub use cia402_io::Cia402Io;
pub use cia402_startup::{StartupError, StartupReport, STARTUP_POLL_NS};
pub use command::{command_queue, CommandMsg, CommandReceiver, CommandSender, LoopCommand};
pub use config::{
    InputLimits, LoopConfig, LoopConfigError, SafetyLimits, MAX_ACCEL_RAD_S2, MAX_CALIBRATION_S,
    MAX_DRIVE_WATCHDOG_MS, MAX_EXTERNAL_MOMENT_NM, MAX_HEARTBEAT_HZ, MAX_INPUT_TIMEOUT_S,
    MAX_SAFE_STOP_S, MAX_STATUS_TIMEOUT_S, MIN_COUNTS_PER_WHEEL_REV,
};
pub use control::{ControlLoop, CycleTiming, MAX_COMMANDS_PER_CYCLE};
pub use haptics::{dynamics_acceptable, Haptics, ModelStep, MIN_MODEL_ROLLING_RESISTANCE_N};
pub use histogram::{Histogram, HistogramSnapshot};
pub use inputs::{
    validate_moment, validate_world, InputRefusal, RuntimeInputs, Slot, WorldState,
    MAX_INPUT_MASS_KG,
};
pub use io::{
    BusFeedback, DriveRequest, DriveStatus, Feedback, HostPhase, IoCommand, IoCounters,
    RollerFeedback, RollerIo, WriteReport,
};
pub use live_metrics::{
    LiveMetrics, PUSH_FLAG_ENDED_LEFT, PUSH_FLAG_ENDED_RIGHT, PUSH_FLAG_IN_PUSH_LEFT,
    PUSH_FLAG_IN_PUSH_RIGHT,
};
pub use monitor::{CommandMonitor, UnsafeCommand};
pub use project_io::{
    check_project_protocol, ProjectIo, ALIVE_MAX_DELTA, ENCODER_MARGIN, ENCODER_SLACK_COUNTS,
};
pub use protocol_run::{
    protocol_limits, user_model_of, ProtocolRunner, ProtocolSpecs, StageCountError, StageDemand,
    StageStep,
};
pub use rt::{Clock, LoopThread, MonotonicClock, RtConfig, RtSetupError, RtWarning, RunLimit};
pub use rx_queue::MAX_RX_PER_CYCLE;
pub use safety::{
    reaction_of, CalibrationJudgement, CalibrationRefusal, LoopView, Reaction, Safety, Verdict,
};
pub use sequencer::{
    CalibrationStatus, CalibrationWindow, DriveSequencer, SequencerStep, WaitPhase,
};
pub use shared::{LoopShared, LoopStatus};
pub use sink::{NullSink, RingSink, TelemetrySink};

pub use ergo_telemetry::{fault, CommandResult, LoopState, TelemetrySample};
