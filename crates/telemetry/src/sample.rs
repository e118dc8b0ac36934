//! The telemetry sample: [`TelemetrySample`], one per control cycle, its field
//! layout (mirrored by the Python and C subscribers) and its bit-exact equality.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

use crate::{LoopState, VERSION};

/// Size of `fault_counters`.
pub const FAULT_COUNTER_SLOTS: usize = 32;

/// One control cycle, as published on [`TELEMETRY_SERVICE`](crate::TELEMETRY_SERVICE). Index 0 = RIGHT, 1 = LEFT.
///
/// Layout (bytes, no padding, 8-byte aligned, 712 bytes total; checked at compile time):
/// `version u32 @0, state u32 @4, cycle @8, time_ns @16, fault_flags @24,
/// moment_nm @32, moment_offset_nm @48, wheel_angle_rad @64, wheel_speed_rad_s @80,
/// model_wheel_speed_rad_s @96, model_wheel_angle_rad @112, caster_angle_rad @128,
/// pose_x_m @144, pose_y_m @152, pose_phi_rad @160, command_rad_s @168,
/// wake_latency_ns @184, compute_ns @192, missed_deadlines @200, rx_frames @208,
/// rx_decode_errors @216, rx_counter_errors @224, rx_invalid @232, status_missing @240,
/// tx_frames @248, tx_errors @256, bus_events @264, fault_count @272,
/// last_command_seq @280, drive_state [u32;2] @288, last_command_result u32 @296,
/// first_fault u32 @300, rate_hz u32 @304, model_kind u32 @308,
/// fault_counters [u32;32] @312, rx_stale @440, rx_foreign @448,
/// rx_overflow_dropped @456, calibration_status u32 @464, reserved u32 @468,
/// relay_dropped @472, stage_index u32 @480, stage_mode u32 @484, stage_target @488,
/// stage_elapsed_s @496, push_count [u32;2] @504, push_flags u32 @512, reserved2 u32 @516,
/// push_time_s @520, recovery_time_s @536, contact_angle_deg @552, peak_moment_nm @568,
/// mean_power_w @584, work_j @600, cadence_per_min @616, asymmetry_pct @624,
/// grade_pct @632, cross_slope_pct @640, rolling_resistance_n @648,
/// external_moment_nm @664, total_mass_kg @680, path_distance_m @688,
/// world_source u32 @696, obstacle u32 @700, inputs_refused @704`.
///
/// Layout version 2 (from 1): 32 fault counters instead of 16, then the fields from
/// `rx_stale` on. Version 3 (from 2): the exercise-protocol and push-metric block
/// (`stage_index` … `asymmetry_pct`) and the world block (`grade_pct` …
/// `inputs_refused`) appended.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("ErgodTelemetry"))]
#[repr(C)]
pub struct TelemetrySample {
    /// [`VERSION`].
    pub version: u32,
    /// [`LoopState`] code.
    pub state: u32,
    /// Cycle counter since the loop started (first cycle = 0).
    pub cycle: u64,
    /// The loop clock at the cycle's start, ns (CLOCK_MONOTONIC in ergod; simulated
    /// time in tests).
    pub time_ns: u64,
    /// Latched faults, [`fault`](crate::fault) bits (cleared by a reset).
    pub fault_flags: u64,
    /// Measured moments minus the zero-moment offsets (what the model gets), N·m.
    pub moment_nm: [f64; 2],
    /// Zero-moment calibration offsets, N·m.
    pub moment_offset_nm: [f64; 2],
    /// Measured wheel angles (encoder, since the loop started), rad.
    pub wheel_angle_rad: [f64; 2],
    /// Measured wheel speeds (encoder difference over the frame interval), rad/s.
    pub wheel_speed_rad_s: [f64; 2],
    /// Model wheel speeds, rad/s.
    pub model_wheel_speed_rad_s: [f64; 2],
    /// Model wheel angles, rad.
    pub model_wheel_angle_rad: [f64; 2],
    /// Model caster angles, rad.
    pub caster_angle_rad: [f64; 2],
    /// Model pose x, m.
    pub pose_x_m: f64,
    /// Model pose y (to the left), m.
    pub pose_y_m: f64,
    /// Model yaw (counter-clockwise positive), rad.
    pub pose_phi_rad: f64,
    /// Roller velocity commands sent this cycle, rad/s (wheel-equivalent).
    pub command_rad_s: [f64; 2],
    /// How late the loop woke for this cycle, ns (0 in simulated time).
    pub wake_latency_ns: u64,
    /// Compute time of the previous cycle, ns (0 in simulated time).
    pub compute_ns: u64,
    /// Missed deadlines (skipped periods) since start.
    pub missed_deadlines: u64,
    /// Frames received since start.
    pub rx_frames: u64,
    /// Frames rejected by the decoder (CRC, length, range, unknown ID) since start.
    pub rx_decode_errors: u64,
    /// Status frames rejected by the alive-counter check since start.
    pub rx_counter_errors: u64,
    /// Status frames rejected by plausibility checks (encoder step) since start.
    pub rx_invalid: u64,
    /// Sum over both rollers of cycles that ended without a valid status frame.
    pub status_missing: u64,
    /// Frames sent since start.
    pub tx_frames: u64,
    /// Failed sends since start.
    pub tx_errors: u64,
    /// Bus error events (error frames, state changes) since start.
    pub bus_events: u64,
    /// Fault detections since start (all kinds).
    pub fault_count: u64,
    /// Sequence number of the last command the loop processed (0: none yet).
    pub last_command_seq: u64,
    /// Drive state codes reported in the status frames (ergo-can-codec `DriveState`),
    /// `u32::MAX` until the first frame.
    pub drive_state: [u32; 2],
    /// [`CommandResult`](crate::CommandResult) code of the last processed command.
    pub last_command_result: u32,
    /// Bit index + 1 of the first fault latched since the last reset (0: none).
    pub first_fault: u32,
    /// Loop rate, Hz.
    pub rate_hz: u32,
    /// Model kind: 0 = IRE, 1 = WSC.
    pub model_kind: u32,
    /// Detections per fault since start, by [`fault`](crate::fault) bit index.
    pub fault_counters: [u32; FAULT_COUNTER_SLOTS],
    /// Frames rejected because they waited in the receive queue longer than the status
    /// timeout, since start.
    pub rx_stale: u64,
    /// Host-only frames from another sender (another master), since start.
    pub rx_foreign: u64,
    /// Frames the receive queue dropped (overflow), since start.
    pub rx_overflow_dropped: u64,
    /// Zero-moment calibration: 0 idle/accepted, 1 measuring, 2 not quiet (retrying),
    /// 3 offset outside the rig's reference band — hands on the rims? (retrying).
    pub calibration_status: u32,
    /// Always 0 (keeps the layout free of padding).
    pub reserved: u32,
    /// Samples before this one that never reached the telemetry thread since start
    /// (the daemon's relay ring was full: the telemetry thread fell behind). Written
    /// by the relay as it copies the sample in; the loop leaves it 0.
    pub relay_dropped: u64,
    /// Exercise protocol: index of the running stage (0-based; `u32::MAX`: no protocol).
    pub stage_index: u32,
    /// Exercise protocol: [`StageMode`](crate::StageMode) code of the running stage (0 = free).
    pub stage_mode: u32,
    /// Exercise protocol: the running stage's target in its mode's unit (isokinetic:
    /// speed ceiling m/s; power: W; free and resistance: the rolling resistance N, a
    /// ramp's current value; isometric: 0 m/s). 0 without a protocol.
    pub stage_target: f64,
    /// Exercise protocol: time since the running stage started, s (loop time).
    pub stage_elapsed_s: f64,
    /// Complete pushes since the last Start, per side (the push detector of
    /// `ergo_metrics`, docs/protocols.md; counted in Ready, Running and SafeStop).
    pub push_count: [u32; 2],
    /// Bit 0/1: right/left hand in contact (a push under way) now; bit 2/3: a push of
    /// the right/left ended in this cycle (a push event; it is reported
    /// `min_recovery_s` after its release, by the detector's definition).
    pub push_flags: u32,
    /// Always 0 (keeps the layout free of padding).
    pub reserved2: u32,
    /// Duration of the last complete push, s, per side (NaN until there is one; so
    /// are the other last-push fields).
    pub push_time_s: [f64; 2],
    /// The last complete recovery (a release to the next push's start), s, per side
    /// (NaN until there is one).
    pub recovery_time_s: [f64; 2],
    /// Contact angle of the last complete push, degrees, per side.
    pub contact_angle_deg: [f64; 2],
    /// Peak moment of the last complete push, N·m, per side.
    pub peak_moment_nm: [f64; 2],
    /// Mean power over the last complete push, W, per side.
    pub mean_power_w: [f64; 2],
    /// Work of the complete pushes since the last Start (their sum), J, per side.
    pub work_j: [f64; 2],
    /// Cadence since the last Start, pushes/min: the mean of the wheels' cadences
    /// (docs/protocols.md); NaN below two complete pushes.
    pub cadence_per_min: f64,
    /// Left/right asymmetry of the mean peak moments since the last Start, %
    /// (positive: right stronger), as defined in docs/protocols.md; NaN when undefined.
    pub asymmetry_pct: f64,
    /// World: grade in effect, % (uphill positive in the chair's heading).
    pub grade_pct: f64,
    /// World: cross-slope in effect, % (positive: the ground falls to the chair's right).
    pub cross_slope_pct: f64,
    /// World: rolling resistance in effect, N, forward / backward.
    pub rolling_resistance_n: [f64; 2],
    /// External additive moment applied to the model, N·m, per wheel.
    pub external_moment_nm: [f64; 2],
    /// Mass of chair and user in effect, kg.
    pub total_mass_kg: f64,
    /// Distance travelled along the path (course position), m: the rear axle's x
    /// along the course, where the course starts (0 at every Start).
    pub path_distance_m: f64,
    /// Where the world comes from: 0 the configured world (`[world]` or `--world`) is
    /// level ground or one constant plane, 1 it is a course along the path, 2 the
    /// runtime world input (`ergod/world`) is live, 3 that input went silent and timed
    /// out back to the configured world.
    pub world_source: u32,
    /// 1 while an obstacle blocks the chair, else 0.
    pub obstacle: u32,
    /// Runtime world/moment inputs refused by validation since ergod started.
    pub inputs_refused: u64,
}

impl TelemetrySample {
    /// All zero, except `version` and `drive_state` (unknown).
    pub const EMPTY: TelemetrySample = TelemetrySample {
        version: VERSION,
        state: 0,
        cycle: 0,
        time_ns: 0,
        fault_flags: 0,
        moment_nm: [0.0; 2],
        moment_offset_nm: [0.0; 2],
        wheel_angle_rad: [0.0; 2],
        wheel_speed_rad_s: [0.0; 2],
        model_wheel_speed_rad_s: [0.0; 2],
        model_wheel_angle_rad: [0.0; 2],
        caster_angle_rad: [0.0; 2],
        pose_x_m: 0.0,
        pose_y_m: 0.0,
        pose_phi_rad: 0.0,
        command_rad_s: [0.0; 2],
        wake_latency_ns: 0,
        compute_ns: 0,
        missed_deadlines: 0,
        rx_frames: 0,
        rx_decode_errors: 0,
        rx_counter_errors: 0,
        rx_invalid: 0,
        status_missing: 0,
        tx_frames: 0,
        tx_errors: 0,
        bus_events: 0,
        fault_count: 0,
        last_command_seq: 0,
        drive_state: [u32::MAX; 2],
        last_command_result: 0,
        first_fault: 0,
        rate_hz: 0,
        model_kind: 0,
        fault_counters: [0; FAULT_COUNTER_SLOTS],
        rx_stale: 0,
        rx_foreign: 0,
        rx_overflow_dropped: 0,
        calibration_status: 0,
        reserved: 0,
        relay_dropped: 0,
        stage_index: u32::MAX,
        stage_mode: 0,
        stage_target: 0.0,
        stage_elapsed_s: 0.0,
        push_count: [0; 2],
        push_flags: 0,
        reserved2: 0,
        push_time_s: [0.0; 2],
        recovery_time_s: [0.0; 2],
        contact_angle_deg: [0.0; 2],
        peak_moment_nm: [0.0; 2],
        mean_power_w: [0.0; 2],
        work_j: [0.0; 2],
        cadence_per_min: 0.0,
        asymmetry_pct: 0.0,
        grade_pct: 0.0,
        cross_slope_pct: 0.0,
        rolling_resistance_n: [0.0; 2],
        external_moment_nm: [0.0; 2],
        total_mass_kg: 0.0,
        path_distance_m: 0.0,
        world_source: 0,
        obstacle: 0,
        inputs_refused: 0,
    };

    /// The state, if the code is known.
    pub fn loop_state(&self) -> Option<LoopState> {
        LoopState::from_code(self.state)
    }

    /// Bit-exact equality (f64 compared by bits, so NaN == NaN): what the determinism
    /// tests use.
    pub fn bit_eq(&self, other: &TelemetrySample) -> bool {
        fn b2(a: [f64; 2], b: [f64; 2]) -> bool {
            a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()
        }
        self.version == other.version
            && self.state == other.state
            && self.cycle == other.cycle
            && self.time_ns == other.time_ns
            && self.fault_flags == other.fault_flags
            && b2(self.moment_nm, other.moment_nm)
            && b2(self.moment_offset_nm, other.moment_offset_nm)
            && b2(self.wheel_angle_rad, other.wheel_angle_rad)
            && b2(self.wheel_speed_rad_s, other.wheel_speed_rad_s)
            && b2(self.model_wheel_speed_rad_s, other.model_wheel_speed_rad_s)
            && b2(self.model_wheel_angle_rad, other.model_wheel_angle_rad)
            && b2(self.caster_angle_rad, other.caster_angle_rad)
            && self.pose_x_m.to_bits() == other.pose_x_m.to_bits()
            && self.pose_y_m.to_bits() == other.pose_y_m.to_bits()
            && self.pose_phi_rad.to_bits() == other.pose_phi_rad.to_bits()
            && b2(self.command_rad_s, other.command_rad_s)
            && self.wake_latency_ns == other.wake_latency_ns
            && self.compute_ns == other.compute_ns
            && self.missed_deadlines == other.missed_deadlines
            && self.rx_frames == other.rx_frames
            && self.rx_decode_errors == other.rx_decode_errors
            && self.rx_counter_errors == other.rx_counter_errors
            && self.rx_invalid == other.rx_invalid
            && self.status_missing == other.status_missing
            && self.tx_frames == other.tx_frames
            && self.tx_errors == other.tx_errors
            && self.bus_events == other.bus_events
            && self.fault_count == other.fault_count
            && self.last_command_seq == other.last_command_seq
            && self.drive_state == other.drive_state
            && self.last_command_result == other.last_command_result
            && self.first_fault == other.first_fault
            && self.rate_hz == other.rate_hz
            && self.model_kind == other.model_kind
            && self.fault_counters == other.fault_counters
            && self.rx_stale == other.rx_stale
            && self.rx_foreign == other.rx_foreign
            && self.rx_overflow_dropped == other.rx_overflow_dropped
            && self.calibration_status == other.calibration_status
            && self.reserved == other.reserved
            && self.relay_dropped == other.relay_dropped
            && self.stage_index == other.stage_index
            && self.stage_mode == other.stage_mode
            && self.stage_target.to_bits() == other.stage_target.to_bits()
            && self.stage_elapsed_s.to_bits() == other.stage_elapsed_s.to_bits()
            && self.push_count == other.push_count
            && self.push_flags == other.push_flags
            && self.reserved2 == other.reserved2
            && b2(self.push_time_s, other.push_time_s)
            && b2(self.recovery_time_s, other.recovery_time_s)
            && b2(self.contact_angle_deg, other.contact_angle_deg)
            && b2(self.peak_moment_nm, other.peak_moment_nm)
            && b2(self.mean_power_w, other.mean_power_w)
            && b2(self.work_j, other.work_j)
            && self.cadence_per_min.to_bits() == other.cadence_per_min.to_bits()
            && self.asymmetry_pct.to_bits() == other.asymmetry_pct.to_bits()
            && self.grade_pct.to_bits() == other.grade_pct.to_bits()
            && self.cross_slope_pct.to_bits() == other.cross_slope_pct.to_bits()
            && b2(self.rolling_resistance_n, other.rolling_resistance_n)
            && b2(self.external_moment_nm, other.external_moment_nm)
            && self.total_mass_kg.to_bits() == other.total_mass_kg.to_bits()
            && self.path_distance_m.to_bits() == other.path_distance_m.to_bits()
            && self.world_source == other.world_source
            && self.obstacle == other.obstacle
            && self.inputs_refused == other.inputs_refused
    }
}

impl Default for TelemetrySample {
    fn default() -> Self {
        Self::EMPTY
    }
}
