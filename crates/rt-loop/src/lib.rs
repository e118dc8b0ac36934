//! `ergo-rt-loop`: ergod's real-time control loop and safety state machine.
//!
//! * [`ControlLoop`]: the pure cycle logic, generic over the CAN transport
//!   ([`ergo_drivers::CanTransport`]) and a [`TelemetrySink`]. [`ControlLoop::cycle`]
//!   takes the time as an argument: deterministic, no clock, no allocation, no lock, no
//!   logging. One cycle: commands → drain and validate the receive queue → state
//!   machine + model → limits → send → telemetry.
//! * Safety state machine ([`LoopState`]): Init → WaitingForRollers (configure the
//!   drives' watchdog, enable, zero-moment calibration at rest) → Ready → Running →
//!   SafeStop → Fault (latched; [`LoopCommand::ResetFault`] leaves it). Faults and
//!   reactions: `docs/safety.md`.
//! * [`rt`]: the real-time runner (mlockall → SCHED_FIFO → pinning → stack pre-fault,
//!   `clock_nanosleep` absolute deadlines, overrun skipping), typed setup errors.
//! * [`LoopShared`]: atomics + fixed-bucket [`Histogram`]s other threads read.
//! * [`command_queue`]: lock-free SPSC command queue into the loop.
//! * [`alloc_count`]: a counting global allocator for the zero-allocation proofs.
#![warn(missing_docs)]

pub mod alloc_count;
mod command;
mod config;
mod control;
pub mod histogram;
pub mod rt;
mod shared;
mod sink;

pub use command::{command_queue, CommandMsg, CommandReceiver, CommandSender, LoopCommand};
pub use config::{LoopConfig, LoopConfigError, SafetyLimits};
pub use control::{
    dynamics_acceptable, ControlLoop, CycleTiming, WaitPhase, ENCODER_MARGIN, ENCODER_SLACK_COUNTS,
    MAX_COMMANDS_PER_CYCLE, MAX_RX_PER_CYCLE,
};
pub use histogram::{Histogram, HistogramSnapshot};
pub use rt::{Clock, LoopThread, MonotonicClock, RtConfig, RtSetupError, RtWarning, RunLimit};
pub use shared::{LoopShared, LoopStatus};
pub use sink::{NullSink, RingSink, TelemetrySink};

pub use ergo_telemetry::{fault, CommandResult, LoopState, TelemetrySample};
