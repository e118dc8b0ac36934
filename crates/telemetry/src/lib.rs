//! `ergo-telemetry`: the payload types ergod exchanges over iceoryx2.
//!
//! * [`TelemetrySample`]: one per control cycle on [`TELEMETRY_SERVICE`].
//! * [`ControlRequest`] / [`ControlResponse`]: operator commands on [`CONTROL_SERVICE`].
//! * [`WorldInput`] / [`MomentInput`]: runtime inputs on [`WORLD_SERVICE`] /
//!   [`MOMENT_SERVICE`] ([`inputs`]).
//! * Codes: [`LoopState`], [`fault`] bits, [`CommandKind`], [`CommandResult`].
//!
//! Every payload is `#[repr(C)]`, plain data (u64/f64/u32 and arrays of them), without
//! padding (checked at compile time below), so a Python `ctypes.Structure` or a C struct
//! with the same field order mirrors it exactly. Bump [`VERSION`] on any layout change;
//! every payload carries it in its first field.
//!
//! With the `iceoryx2` feature (off by default; enable it where the types cross iceoryx2) the types derive iceoryx2's `ZeroCopySend` with
//! the type names [`TELEMETRY_TYPE_NAME`], [`CONTROL_REQUEST_TYPE_NAME`] and
//! [`CONTROL_RESPONSE_TYPE_NAME`] (what a Python subscriber must declare).
#![warn(missing_docs)]
#![forbid(unsafe_code)]

mod control;
pub mod fault;
pub mod inputs;
mod sample;
mod state;

pub use control::{CommandKind, CommandResult, ControlRequest, ControlResponse, StageWire};
pub use inputs::{MomentInput, WorldInput, MOMENT_SERVICE, WORLD_SERVICE};
pub use sample::{TelemetrySample, FAULT_COUNTER_SLOTS};
pub use state::{LoopState, StageMode};

/// Layout version of every payload in this crate (first field of each).
pub const VERSION: u32 = 3;

/// iceoryx2 service carrying one [`TelemetrySample`] per cycle.
pub const TELEMETRY_SERVICE: &str = "ergod/telemetry";
/// Control service carrying [`ControlRequest`] → [`ControlResponse`]: a unix socket in
/// the daemon's runtime directory named after it (`ergod-control.sock`; `ergo-ipc`).
pub const CONTROL_SERVICE: &str = "ergod/control";
/// iceoryx2 type name of [`TelemetrySample`].
pub const TELEMETRY_TYPE_NAME: &str = "ErgodTelemetry";
/// iceoryx2 type name of [`ControlRequest`].
pub const CONTROL_REQUEST_TYPE_NAME: &str = "ErgodControlRequest";
/// iceoryx2 type name of [`ControlResponse`].
pub const CONTROL_RESPONSE_TYPE_NAME: &str = "ErgodControlResponse";

// Compile-time layout checks: a change here breaks the Python/C mirrors, so it must
// come with a VERSION bump and updated docs.
const _: () = {
    use core::mem::{align_of, offset_of, size_of};
    assert!(size_of::<TelemetrySample>() == 712);
    assert!(align_of::<TelemetrySample>() == 8);
    assert!(offset_of!(TelemetrySample, cycle) == 8);
    assert!(offset_of!(TelemetrySample, moment_nm) == 32);
    assert!(offset_of!(TelemetrySample, pose_x_m) == 144);
    assert!(offset_of!(TelemetrySample, command_rad_s) == 168);
    assert!(offset_of!(TelemetrySample, wake_latency_ns) == 184);
    assert!(offset_of!(TelemetrySample, last_command_seq) == 280);
    assert!(offset_of!(TelemetrySample, drive_state) == 288);
    assert!(offset_of!(TelemetrySample, fault_counters) == 312);
    assert!(offset_of!(TelemetrySample, rx_stale) == 440);
    assert!(offset_of!(TelemetrySample, calibration_status) == 464);
    assert!(offset_of!(TelemetrySample, relay_dropped) == 472);
    assert!(offset_of!(TelemetrySample, stage_index) == 480);
    assert!(offset_of!(TelemetrySample, push_count) == 504);
    assert!(offset_of!(TelemetrySample, push_time_s) == 520);
    assert!(offset_of!(TelemetrySample, asymmetry_pct) == 624);
    assert!(offset_of!(TelemetrySample, grade_pct) == 632);
    assert!(offset_of!(TelemetrySample, external_moment_nm) == 664);
    assert!(offset_of!(TelemetrySample, world_source) == 696);
    assert!(offset_of!(TelemetrySample, inputs_refused) == 704);
    assert!(size_of::<ControlRequest>() == 40);
    assert!(offset_of!(ControlRequest, seq) == 8);
    assert!(offset_of!(ControlRequest, rolling_resistance_n) == 32);
    assert!(size_of::<ControlResponse>() == 40);
    assert!(offset_of!(ControlResponse, state) == 32);
    assert!(fault::COUNT <= FAULT_COUNTER_SLOTS);
};

#[cfg(test)]
mod tests;
