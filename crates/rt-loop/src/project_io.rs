//! [`RollerIo`] over the project's own roller protocol (`docs/can-protocol.md`): two
//! roller status frames per cycle in, one shared velocity command per cycle out, drive
//! control and host heartbeat at the heartbeat rate, the drive configuration while the
//! drives are being configured. Every received frame goes through the codec's
//! [`IntakeGate`]; status frames then through the encoder plausibility check.

use ergo_can_codec::{
    units, AliveCounter, ControlBits, DriveConfig, DriveControl, DriveState, Endpoint, FaultCode,
    HostHeartbeat, HostState, IntakeGate, Message, Rejection, RollerStatus, Side, VelocityCommand,
};
use ergo_drivers::CanTransport;

use crate::capture::{Capture, Direction};
use crate::config::{LoopConfig, LoopConfigError};
use crate::io::{
    DriveRequest, DriveStatus, Feedback, HostPhase, IoCommand, IoCounters, RollerFeedback,
    RollerIo, WriteReport,
};
use crate::rx_queue::{periods_spanned, OverflowWatch, QueueRead};
/// Plausibility margin on the encoder step: a step may be this factor above the
/// maximum wheel speed times the elapsed time (plus [`ENCODER_SLACK_COUNTS`]).
pub const ENCODER_MARGIN: f64 = 1.5;
/// Quantisation slack of the encoder plausibility check, counts.
pub const ENCODER_SLACK_COUNTS: f64 = 2.0;
/// Alive-counter tolerance of the received streams: up to two lost frames in a row.
pub const ALIVE_MAX_DELTA: u8 = 3;

/// Encoder and drive-state tracking of one roller's status stream.
#[derive(Debug, Clone, Copy)]
struct Track {
    /// The next accepted frame only re-references the encoder (after a gap).
    reref: bool,
    last_count: i32,
    total_counts: i64,
    /// A fault reset was sent: Fault reports from before it are ignored until the
    /// drive reports any other state.
    reset_grace: bool,
    /// Loop cycle of the last accepted status.
    last_accept_cycle: u64,
    /// Its receive time, ns (the transport's clock; `None` without one).
    last_accept_rx_ns: Option<u64>,
}

impl Track {
    const NEW: Track = Track {
        reref: true,
        last_count: 0,
        total_counts: 0,
        reset_grace: false,
        last_accept_cycle: 0,
        last_accept_rx_ns: None,
    };
}

/// Transmit-side state.
#[derive(Debug, Clone, Copy)]
struct Tx {
    vel_alive: AliveCounter,
    ctrl_alive: AliveCounter,
    hb_alive: AliveCounter,
    cfg_alive: AliveCounter,
    consecutive_failures: u32,
    /// Cycles until the next heartbeat / drive-control refresh.
    hb_countdown: u32,
    last_bits: Option<[ControlBits; 2]>,
}

/// The project protocol behind [`RollerIo`].
#[derive(Debug)]
pub struct ProjectIo<T: CanTransport> {
    transport: T,
    gate: IntakeGate,
    tracks: [Track; 2],
    /// What the last read reported, kept for the values that hold between frames.
    last: [RollerFeedback; 2],
    rad_per_count: f64,
    dt_s: f64,
    period_ns: u64,
    max_counts_per_frame: f64,
    stale_cycles: u64,
    max_queue_age_ns: u64,
    hb_cycles: u32,
    drive_config: DriveConfig,
    tx: Tx,
    counters: IoCounters,
    /// Receive-queue drops, the start backlog excused.
    overflow: OverflowWatch,
    /// Receive time of the frame being handled, ns (`None` without a clock).
    rx_ns: Option<u64>,
    capture: Option<Capture>,
}

fn status_of(s: DriveState) -> DriveStatus {
    match s {
        DriveState::Init => DriveStatus::Init,
        DriveState::Disabled => DriveStatus::Disabled,
        DriveState::Enabled => DriveStatus::Enabled,
        DriveState::QuickStop => DriveStatus::QuickStop,
        DriveState::Fault => DriveStatus::Fault,
    }
}

impl<T: CanTransport> ProjectIo<T> {
    /// The protocol over `transport`, with the timing and the drive configuration
    /// (command watchdog, quick-stop deceleration, velocity limit) of `cfg`.
    pub fn new(transport: T, cfg: &LoopConfig) -> Result<Self, LoopConfigError> {
        cfg.validate()?;
        Self::check_config(cfg)?;
        let s = &cfg.safety;
        let drive_config = DriveConfig::from_si(
            s.drive_watchdog_ms,
            s.quick_stop_decel_rad_s2,
            // The drive's own limit sits a little above ours so our emergency stop
            // acts first; capped at what the protocol can express.
            (s.max_wheel_speed_rad_s * 1.2).min(units::VELOCITY_MAX_RAD_S),
            AliveCounter::ZERO,
        )
        .map_err(|_| LoopConfigError::OutOfRange {
            name: "quick_stop_decel_rad_s2",
            value: s.quick_stop_decel_rad_s2,
            why: "drive configuration not encodable (deceleration or speed limit)",
        })?;
        let rad_per_count = core::f64::consts::TAU / cfg.counts_per_wheel_rev as f64;
        Ok(ProjectIo {
            transport,
            gate: IntakeGate::new(Endpoint::Host, ALIVE_MAX_DELTA),
            tracks: [Track::NEW; 2],
            last: [RollerFeedback::NONE; 2],
            rad_per_count,
            dt_s: cfg.dt_s(),
            period_ns: cfg.period_ns(),
            max_counts_per_frame: s.max_wheel_speed_rad_s * ENCODER_MARGIN * cfg.dt_s()
                / rad_per_count
                + ENCODER_SLACK_COUNTS,
            stale_cycles: cfg.status_timeout_cycles() as u64,
            max_queue_age_ns: (s.status_timeout_s * 1e9) as u64,
            hb_cycles: cfg.heartbeat_cycles(),
            drive_config,
            tx: Tx {
                vel_alive: AliveCounter::ZERO,
                ctrl_alive: AliveCounter::ZERO,
                hb_alive: AliveCounter::ZERO,
                cfg_alive: AliveCounter::ZERO,
                consecutive_failures: 0,
                hb_countdown: 0,
                last_bits: None,
            },
            counters: IoCounters::default(),
            overflow: OverflowWatch::new(cfg.status_timeout_cycles() as u64),
            rx_ns: None,
            capture: None,
        })
    }

    /// What the protocol's frames can express ([`check_project_protocol`]).
    pub fn check_config(cfg: &LoopConfig) -> Result<(), LoopConfigError> {
        check_project_protocol(cfg)
    }

    /// Records every frame sent and received from now on into `capture`.
    pub fn set_capture(&mut self, capture: Capture) {
        self.capture = Some(capture);
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }
    /// The transport, mutably (tests inject through it).
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }
    /// The intake gate (its counters break rejections down by reason).
    pub fn gate(&self) -> &IntakeGate {
        &self.gate
    }
    /// Takes it apart.
    pub fn into_transport(self) -> T {
        self.transport
    }

    fn frame(
        &mut self,
        cycle: u64,
        frame: &ergo_can_codec::CanFrame,
        age_ns: Option<u64>,
        fb: &mut Feedback,
    ) {
        let accepted = match self.gate.accept_aged(frame, age_ns, self.max_queue_age_ns) {
            Ok(a) => a,
            Err(Rejection::Decode(_)) => {
                self.counters.rx_decode_errors += 1;
                fb.bus.decode_errors += 1;
                return;
            }
            Err(Rejection::Alive { id, error }) => {
                self.counters.rx_counter_errors += 1;
                fb.bus.counter_errors += 1;
                if let Some(side) = status_side(id) {
                    if matches!(error, ergo_can_codec::AliveError::Jumped { .. }) {
                        // The checker re-synchronised on this frame; its encoder count
                        // is a valid reference for the next one.
                        self.tracks[side.index()].reref = true;
                    }
                }
                return;
            }
            Err(Rejection::OwnDirection { .. }) => {
                self.counters.rx_foreign += 1;
                fb.bus.foreign_frames += 1;
                return;
            }
            Err(Rejection::Stale { .. }) => {
                self.counters.rx_stale += 1;
                fb.bus.stale_frames += 1;
                return;
            }
        };
        match accepted.message {
            Message::RollerStatus(st) => self.status(cycle, &st, accepted.lost, fb),
            Message::FaultReport(fr) => {
                let i = fr.side.index();
                if !self.tracks[i].reset_grace
                    && (fr.code != FaultCode::NONE || fr.state == DriveState::Fault)
                {
                    fb.rollers[i].fault_reported = true;
                }
            }
            Message::DriveHeartbeat(hb) => {
                let i = hb.side.index();
                if !self.tracks[i].reset_grace && hb.state == DriveState::Fault {
                    fb.rollers[i].fault_reported = true;
                }
            }
            // Host → drive messages never pass a host gate.
            Message::VelocityCommand(_)
            | Message::DriveControl(_)
            | Message::DriveConfig(_)
            | Message::HostHeartbeat(_) => {}
        }
    }

    fn status(&mut self, cycle: u64, st: &RollerStatus, lost: Option<u8>, fb: &mut Feedback) {
        let i = st.side.index();
        let stale_cycles = self.stale_cycles;
        let r = &mut self.tracks[i];
        let out = &mut fb.rollers[i];
        let delta = units::count_delta(st.encoder_count, r.last_count);
        // Periods since the last accepted status: the loop's cycles, or more where the
        // receive times say so (the loop skipped periods, or the drive's frames were
        // lost in a burst longer than the 16-step counter: then it is a gap).
        let since = periods_spanned(
            cycle.saturating_sub(r.last_accept_cycle),
            self.rx_ns,
            r.last_accept_rx_ns,
            self.period_ns,
        );
        let rx_ns = self.rx_ns;
        // The counter distance is the drive's time base only if the loop's own count
        // agrees (one cycle of jitter): after a longer gap the 16-step counter may
        // have wrapped or been re-synchronised, and a speed over `lost + 1` frames
        // would be the motion of the whole gap.
        let consistent = |lost: u8| since <= lost as u64 + 2;
        match lost {
            // In sequence after a short gap: speed from the counter distance (the
            // drive's time base), plausibility against the longer of that and the
            // loop's own elapsed time (a drive that went quiet without counting).
            Some(lost) if out.seen && !r.reref && since <= stale_cycles && consistent(lost) => {
                let frames = lost as f64 + 1.0;
                let elapsed = frames.max(since as f64);
                if (delta as f64).abs() > self.max_counts_per_frame * elapsed {
                    self.counters.rx_invalid += 1;
                    r.last_count = st.encoder_count;
                    r.last_accept_cycle = cycle;
                    r.last_accept_rx_ns = rx_ns;
                    r.reref = true;
                    out.encoder_implausible = true;
                    return;
                }
                r.total_counts += delta as i64;
                out.speed_rad_s = delta as f64 * self.rad_per_count / (frames * self.dt_s);
            }
            _ => {
                // First frame or after a gap: keep the angle continuous when the gap
                // is plausible, but take no speed from it.
                if out.seen && delta.unsigned_abs() < (1u32 << 30) {
                    r.total_counts += delta as i64;
                }
                r.reref = false;
            }
        }
        r.last_accept_cycle = cycle;
        r.last_accept_rx_ns = rx_ns;
        r.last_count = st.encoder_count;
        let drive = status_of(st.state);
        if drive != DriveStatus::Fault {
            r.reset_grace = false;
        }
        out.seen = true;
        out.fresh = true;
        out.moment_nm = st.moment_nm();
        out.angle_rad = r.total_counts as f64 * self.rad_per_count;
        out.drive = Some(drive);
        if !r.reset_grace {
            out.states_seen |= drive.bit();
        }
        out.peak_moment_abs_nm = out.peak_moment_abs_nm.max(out.moment_nm.abs());
        out.peak_speed_abs_rad_s = out.peak_speed_abs_rad_s.max(out.speed_rad_s.abs());
    }

    fn send(&mut self, frame: &ergo_can_codec::CanFrame, report: &mut WriteReport) {
        match self.transport.send(frame) {
            Ok(()) => {
                self.counters.tx_frames += 1;
                self.tx.consecutive_failures = 0;
                if let Some(c) = &mut self.capture {
                    c.record(0, Direction::Tx, frame);
                }
            }
            Err(_) => {
                self.counters.tx_errors += 1;
                report.failed += 1;
                self.tx.consecutive_failures = self.tx.consecutive_failures.saturating_add(1);
            }
        }
        report.consecutive_failures = self.tx.consecutive_failures;
    }
}

/// What the project protocol's frames can express, on top of [`LoopConfig::validate`]:
/// speeds up to 100 rad/s, moments up to 327.67 N·m, the drive configuration's
/// deceleration field 0.01..=655.35 rad/s².
pub fn check_project_protocol(cfg: &LoopConfig) -> Result<(), LoopConfigError> {
    let s = &cfg.safety;
    if s.max_wheel_speed_rad_s > units::VELOCITY_MAX_RAD_S {
        return Err(LoopConfigError::OutOfRange {
            name: "max_wheel_speed_rad_s",
            value: s.max_wheel_speed_rad_s,
            why: "above the protocol's 100 rad/s velocity range",
        });
    }
    if s.moment_sensor_range_nm > units::MOMENT_MAX_NM {
        return Err(LoopConfigError::OutOfRange {
            name: "moment_sensor_range_nm",
            value: s.moment_sensor_range_nm,
            why: "above the protocol's 327.67 N·m moment range",
        });
    }
    if units::decel_to_raw(s.quick_stop_decel_rad_s2).is_err() {
        return Err(LoopConfigError::OutOfRange {
            name: "quick_stop_decel_rad_s2",
            value: s.quick_stop_decel_rad_s2,
            why: "outside the drives' 0.01..=655.35 rad/s² quick-stop range",
        });
    }
    Ok(())
}

fn status_side(id: u16) -> Option<Side> {
    Side::BOTH.into_iter().find(|s| s.status_id() == id)
}

fn control_bits(req: DriveRequest) -> ControlBits {
    match req {
        DriveRequest::Disabled => ControlBits::NONE,
        DriveRequest::Enabled => ControlBits::ENABLED,
        DriveRequest::QuickStop => ControlBits::new(true, true, false),
    }
}

fn host_state(p: HostPhase) -> HostState {
    match p {
        HostPhase::Starting => HostState::Starting,
        HostPhase::Running => HostState::Running,
        HostPhase::Stopping => HostState::Stopping,
        HostPhase::Fault => HostState::Fault,
    }
}

impl<T: CanTransport> RollerIo for ProjectIo<T> {
    fn read(&mut self, cycle: u64, fb: &mut Feedback) {
        *fb = Feedback::NONE;
        for (out, last) in fb.rollers.iter_mut().zip(&self.last) {
            // Values hold between frames; this cycle's observations start empty.
            out.seen = last.seen;
            out.speed_rad_s = last.speed_rad_s;
            out.angle_rad = last.angle_rad;
            out.moment_nm = last.moment_nm;
            out.drive = last.drive;
        }
        self.gate.tick();
        let mut q = QueueRead::start(&self.transport);
        while let Some(rx) = q.next(&mut self.transport, &mut fb.bus, &mut self.counters) {
            if let Some(c) = &mut self.capture {
                c.record(0, Direction::Rx, &rx.frame);
            }
            self.rx_ns = rx.rx_ns;
            self.frame(cycle, &rx.frame, rx.age_ns, fb);
        }
        fb.bus.overflow_dropped = q.finish(&self.transport, &mut self.overflow);
        self.counters.rx_overflow_dropped = self.overflow.dropped();
        for side in Side::BOTH {
            fb.rollers[side.index()].age_cycles = self.gate.age_cycles(side.status_id());
        }
        self.last = fb.rollers;
    }

    fn write(&mut self, cmd: &IoCommand) -> WriteReport {
        let mut report = WriteReport {
            failed: 0,
            consecutive_failures: self.tx.consecutive_failures,
        };
        let heartbeat_due = self.tx.hb_countdown == 0;
        self.tx.hb_countdown = if heartbeat_due {
            self.hb_cycles - 1
        } else {
            self.tx.hb_countdown - 1
        };
        if cmd.send_config || (heartbeat_due && cmd.configuring) {
            let mut c = self.drive_config;
            c.alive = self.tx.cfg_alive.advance();
            let f = c.encode_unchecked();
            self.send(&f, &mut report);
        }
        let bits = control_bits(cmd.drive);
        let changed = self.tx.last_bits != Some([bits, bits]);
        if cmd.fault_reset || changed || heartbeat_due {
            let b = if cmd.fault_reset {
                ControlBits(bits.0 | ControlBits::FAULT_RESET)
            } else {
                bits
            };
            let dc = DriveControl {
                right: b,
                left: b,
                alive: self.tx.ctrl_alive.advance(),
            };
            // After a reset frame force one more frame without the bit (the edge).
            self.tx.last_bits = if cmd.fault_reset {
                None
            } else {
                Some([bits, bits])
            };
            let f = dc.encode_unchecked();
            self.send(&f, &mut report);
        }
        if let Some([right, left]) = cmd.velocity_rad_s {
            let alive = self.tx.vel_alive.advance();
            let vc = VelocityCommand::from_rad_s(right, left, alive).unwrap_or(VelocityCommand {
                right_raw: 0,
                left_raw: 0,
                alive,
            });
            let f = vc.encode_unchecked();
            self.send(&f, &mut report);
        }
        if heartbeat_due {
            let hb = HostHeartbeat {
                state: host_state(cmd.host),
                alive: self.tx.hb_alive.advance(),
            };
            let f = hb.encode_unchecked();
            self.send(&f, &mut report);
        }
        report
    }

    fn restart_streams(&mut self, fault_reset: bool) {
        for (side, t) in Side::BOTH.into_iter().zip(self.tracks.iter_mut()) {
            self.gate.resync(side.status_id());
            let total = t.total_counts;
            *t = Track::NEW;
            t.total_counts = total;
            t.reset_grace = fault_reset;
        }
        for l in &mut self.last {
            let angle = l.angle_rad;
            *l = RollerFeedback::NONE;
            l.angle_rad = angle;
        }
        if fault_reset {
            self.tx.consecutive_failures = 0;
        }
    }

    fn counters(&self) -> IoCounters {
        self.counters
    }
}
