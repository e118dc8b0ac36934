//! The simulator's configuration ([`ErgometerConfig`], checked by its `validate`)
//! and what it reports: [`SimCounters`] and the per-side [`SideView`].

use crate::drive::DriveSettings;
use crate::roller::{RollerParamError, RollerParams};
use ergo_can_codec::busload::BusTiming;
use ergo_can_codec::{units, DriveState, FaultFlags, Side};
use ergo_model::ChairGeometry;

/// Everything that configures the simulator (apart from the user and the faults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErgometerConfig {
    /// `[right, left]` roller parameters.
    pub rollers: [RollerParams; 2],
    /// Drive settings at power-up (the host may change some with a config frame).
    pub drive: DriveSettings,
    /// Roller status frames per second per side (the host's loop rate).
    pub status_rate_hz: f64,
    /// Offset of the status instants within the status period, ns (0 = on the period
    /// boundaries).
    pub status_phase_ns: u64,
    /// Internal physics and drive-loop rate, Hz (must divide 10⁹ ns exactly).
    pub physics_rate_hz: u32,
    /// Drive heartbeats per second.
    pub heartbeat_hz: f64,
    /// Send CAN FD frames (same layouts).
    pub fd: bool,
    /// Bus bit rates for the air-time model.
    pub bus_timing: BusTiming,
    /// Window of the reported bus load, ns.
    pub bus_window_ns: u64,
    /// Frames that may wait for the bus before new ones are dropped (like a kernel
    /// txqueuelen).
    pub tx_queue_frames: usize,
    /// Alive-counter tolerance of received streams (see
    /// [`ergo_can_codec::AliveChecker::new`]).
    pub alive_max_delta: u8,
    /// Chair geometry the user's felt kinematics use.
    pub geometry: ChairGeometry,
    /// How often the drives look at the receive queue, ns (a drive's communication
    /// cycle; 0 = every physics substep). Larger values cost fewer syscalls on SocketCAN.
    pub rx_poll_interval_ns: u64,
}

impl Default for ErgometerConfig {
    fn default() -> Self {
        let right = RollerParams {
            seed: 0x5EED_0001,
            moment_offset_nm: 0.20,
            ..RollerParams::default()
        };
        let left = RollerParams {
            seed: 0x5EED_0002,
            moment_offset_nm: -0.15,
            ..RollerParams::default()
        };
        ErgometerConfig {
            rollers: [right, left],
            drive: DriveSettings::default(),
            status_rate_hz: 1000.0,
            status_phase_ns: 0,
            physics_rate_hz: 10_000,
            heartbeat_hz: ergo_can_codec::busload::DEFAULT_HEARTBEAT_HZ,
            fd: false,
            bus_timing: BusTiming::CLASSIC_1M,
            bus_window_ns: 1_000_000_000,
            tx_queue_frames: 32,
            alive_max_delta: 3,
            geometry: ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05)
                .expect("default geometry is valid"),
            rx_poll_interval_ns: 0,
        }
    }
}

/// Why an [`ErgometerConfig`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ErgometerConfigError {
    /// A roller parameter.
    #[error("{side:?} roller: {source}")]
    Roller {
        /// Side.
        side: Side,
        /// What.
        source: RollerParamError,
    },
    /// Physics rate not usable.
    #[error("physics_rate_hz = {0}: must be between 1000 and 100000 and divide 1e9 exactly (e.g. 10000, 16000, 20000)")]
    PhysicsRate(u32),
    /// Status rate not usable.
    #[error("status rate {0} Hz: must be > 0 and at most the physics rate; the period must be a whole number of microseconds")]
    StatusRate(f64),
    /// Heartbeat rate not usable.
    #[error("heartbeat rate {0} Hz: must be between 0.1 and 1000")]
    HeartbeatRate(f64),
    /// Drive setting not usable.
    #[error("drive setting `{0}` out of range")]
    Drive(&'static str),
}

impl ErgometerConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), ErgometerConfigError> {
        for side in Side::BOTH {
            self.rollers[side.index()]
                .validate()
                .map_err(|source| ErgometerConfigError::Roller { side, source })?;
        }
        let p = self.physics_rate_hz;
        if !(1000..=100_000).contains(&p) || 1_000_000_000 % p != 0 {
            return Err(ErgometerConfigError::PhysicsRate(p));
        }
        let s = self.status_rate_hz;
        let period_us = 1e6 / s;
        if !(s.is_finite() && s > 0.0 && s <= p as f64)
            || (period_us - period_us.round()).abs() > 1e-9
        {
            return Err(ErgometerConfigError::StatusRate(s));
        }
        if !(self.heartbeat_hz.is_finite() && (0.1..=1000.0).contains(&self.heartbeat_hz)) {
            return Err(ErgometerConfigError::HeartbeatRate(self.heartbeat_hz));
        }
        let d = &self.drive;
        if !(units::WATCHDOG_MS_MIN..=units::WATCHDOG_MS_MAX).contains(&d.watchdog_ms) {
            return Err(ErgometerConfigError::Drive("watchdog_ms"));
        }
        if !(d.quick_stop_decel_rad_s2.is_finite() && d.quick_stop_decel_rad_s2 > 0.0) {
            return Err(ErgometerConfigError::Drive("quick_stop_decel_rad_s2"));
        }
        if !(d.velocity_limit_rad_s.is_finite() && d.velocity_limit_rad_s > 0.0) {
            return Err(ErgometerConfigError::Drive("velocity_limit_rad_s"));
        }
        Ok(())
    }
}

/// Counters of the simulator's CAN side (what the drives saw and did).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimCounters {
    /// Frames taken from the transport.
    pub rx_frames: u64,
    /// Protocol frames accepted (decoded, fresh counter).
    pub rx_accepted: u64,
    /// Valid velocity commands.
    pub rx_commands: u64,
    /// Rejected: CRC mismatch.
    pub rx_rejected_crc: u64,
    /// Rejected: wrong length.
    pub rx_rejected_length: u64,
    /// Rejected: out-of-range field or reserved bit.
    pub rx_rejected_range: u64,
    /// Rejected: alive counter repeated (replay / duplicate).
    pub rx_rejected_repeated: u64,
    /// Rejected: alive counter behind (reordered / old replay).
    pub rx_rejected_reordered: u64,
    /// Rejected: alive counter jumped (too many frames lost; stream resynchronised).
    pub rx_rejected_jumped: u64,
    /// Frames with IDs this node does not consume (other traffic, extended IDs).
    pub rx_ignored: u64,
    /// Bus error events received.
    pub rx_bus_errors: u64,
    /// Configuration frames applied / refused (refused: drive not disabled).
    pub config_applied: u64,
    /// See `config_applied`.
    pub config_refused: u64,
    /// Status frames queued for the bus.
    pub tx_status: u64,
    /// Heartbeats queued.
    pub tx_heartbeats: u64,
    /// Fault reports queued.
    pub tx_fault_reports: u64,
    /// Frames dropped because the bus queue was full (over-budget schedule).
    pub tx_bus_overrun: u64,
    /// Transport send errors (queue full, socket would block...).
    pub tx_errors: u64,
    /// Status instants skipped while frozen.
    pub frozen_status_skipped: u64,
}

impl SimCounters {
    /// All rejected frames.
    pub fn rx_rejected(&self) -> u64 {
        self.rx_rejected_crc
            + self.rx_rejected_length
            + self.rx_rejected_range
            + self.rx_rejected_repeated
            + self.rx_rejected_reordered
            + self.rx_rejected_jumped
    }
}

/// A snapshot of one side, for tests, telemetry and the CLI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideView {
    /// True roller (wheel) speed, rad/s.
    pub speed_rad_s: f64,
    /// True wheel angle, rad.
    pub angle_rad: f64,
    /// Encoder count as reported.
    pub encoder_count: i32,
    /// True user moment, N·m.
    pub user_moment_nm: f64,
    /// Motor torque, N·m.
    pub motor_torque_nm: f64,
    /// Drive state.
    pub state: DriveState,
    /// Velocity-loop setpoint, rad/s.
    pub setpoint_rad_s: f64,
    /// Last valid command, rad/s.
    pub command_rad_s: f64,
    /// Active fault flags.
    pub fault_flags: FaultFlags,
    /// Simulated time of the last watchdog trip, s.
    pub watchdog_trip_s: Option<f64>,
    /// Simulated time of the last valid command, s.
    pub last_valid_command_s: Option<f64>,
}
