//! [`RollerIo`] over CANopen with the CiA 402 drive profile (`docs/can-protocol.md`,
//! "CANopen CiA 402 profile"). Start-up (NMT, SDO configuration, read-back) runs
//! before the loop ([`Cia402Io::start_up`], `cia402_startup.rs`); this file is the
//! cyclic part: per cycle one RPDO per drive (controlword, target velocity), then SYNC
//! on every bus, ergod's heartbeat at a quarter of the drives' consumer time; in, the
//! drives' TPDOs (velocity actual + position actual on SYNC, statusword on change or on
//! SYNC), the moment sensors' TPDOs, EMCY and heartbeats.
//!
//! It observes and reports through [`Feedback`]; [`crate::Safety`] decides: an EMCY
//! (code ≠ 0), a lost heartbeat or a node leaving NMT operational is reported as a
//! drive fault of the side it serves (`fault_reported`); a statusword outside
//! operation enabled shows in `states_seen` (a drive fault while the loop relies on
//! the drive); a missing TPDO ages the side (status stale); NMT, SYNC, RPDOs of our
//! drives, SDO requests to our nodes or heartbeats with ergod's node ID that ergod did
//! not send are a foreign master. Speed is the drive's velocity actual (the
//! following-error check uses it); the angle is position actual, checked for steps no
//! wheel can make.

use ergo_can_codec::CanFrame;
use ergo_canopen::cia402::{controlword_towards, Controlword, Goal, State};
use ergo_canopen::{
    classify, Cob, Emcy, Heartbeat, HeartbeatConsumer, NmtState, NodeId, PdoNumber, SyncProducer,
};
use ergo_drivers::CanTransport;

use crate::capture::{Capture, Direction};
use crate::cia402_config::{Cia402Config, Cia402Error, MomentSensors, NODE_HEARTBEAT_FACTOR};
use crate::config::LoopConfig;
use crate::io::{
    DriveRequest, DriveStatus, Feedback, IoCommand, IoCounters, RollerFeedback, RollerIo,
    WriteReport,
};
use crate::project_io::{ENCODER_MARGIN, ENCODER_SLACK_COUNTS};
use crate::rx_queue::{periods_spanned, OverflowWatch, QueueRead};

/// One drive's stream.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DriveTrack {
    pub(crate) state: Option<State>,
    last_tpdo_cycle: Option<u64>,
    /// Receive time of that TPDO, ns (the transport's clock; `None` without one).
    last_tpdo_rx_ns: Option<u64>,
    /// A position was received since start-up (the angle continues across restarts).
    have_position: bool,
    last_position: i32,
    total_increments: i64,
    /// The next TPDO only re-references the position (after a gap or a restart).
    reref: bool,
    /// Fault reports from before a fault reset are ignored until the drive reports
    /// any other state.
    reset_grace: bool,
    pub(crate) controlword: Controlword,
    /// Last EMCY error code received (0 = none / reset).
    pub(crate) last_emcy: u16,
}

impl DriveTrack {
    const NEW: DriveTrack = DriveTrack {
        state: None,
        last_tpdo_cycle: None,
        last_tpdo_rx_ns: None,
        have_position: false,
        last_position: 0,
        total_increments: 0,
        reref: true,
        reset_grace: false,
        controlword: Controlword::DISABLE_VOLTAGE,
        last_emcy: 0,
    };
}

/// Node slots of the heartbeat monitors: drives 0/1, sensors 2/3.
const SLOTS: usize = 4;

/// The CiA 402 profile behind [`RollerIo`].
pub struct Cia402Io<T: CanTransport> {
    pub(crate) buses: Vec<T>,
    pub(crate) cfg: Cia402Config,
    pub(crate) fd: bool,
    period_ns: u64,
    inc_per_rad: f64,
    pub(crate) nm_per_unit: f64,
    max_increments_per_cycle: f64,
    stale_cycles: u64,
    max_queue_age_ns: u64,
    host_hb_cycles: u32,
    pub(crate) drive_heartbeat_ms: u16,
    pub(crate) drive_consumer_ms: u16,
    pub(crate) limits: crate::cia402_config::DriveLimits,
    drives: [DriveTrack; 2],
    /// Cycle of the last moment TPDO per side.
    sensor_cycle: [Option<u64>; 2],
    monitors: [Option<HeartbeatConsumer>; SLOTS],
    /// A monitored node was lost or left operational (per slot; cleared by a restart).
    lost: [bool; SLOTS],
    last: [RollerFeedback; 2],
    sync: SyncProducer,
    hb_countdown: u32,
    consecutive_failures: u32,
    pub(crate) counters: IoCounters,
    /// Receive time of the frame being handled, ns (`None` without a clock).
    rx_ns: Option<u64>,
    /// Receive-queue drops per bus, the start backlog excused.
    overflow: [OverflowWatch; 2],
    pub(crate) capture: Option<Capture>,
    cycle: u64,
}

impl<T: CanTransport> core::fmt::Debug for Cia402Io<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Cia402Io")
            .field("cfg", &self.cfg)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

fn status_of(s: State) -> DriveStatus {
    match s {
        State::NotReadyToSwitchOn => DriveStatus::Init,
        State::SwitchOnDisabled | State::ReadyToSwitchOn | State::SwitchedOn => {
            DriveStatus::Disabled
        }
        State::OperationEnabled => DriveStatus::Enabled,
        State::QuickStopActive => DriveStatus::QuickStop,
        State::FaultReactionActive | State::Fault => DriveStatus::Fault,
    }
}

impl<T: CanTransport> Cia402Io<T> {
    /// The profile over `buses` (one, or `[right, left]` as `cfg.buses` says), with the
    /// loop's timing and limits; `fd`: send CAN FD frames. Checks both configurations;
    /// nothing is sent until [`Self::start_up`].
    pub fn new(
        buses: Vec<T>,
        cfg: Cia402Config,
        lc: &LoopConfig,
        fd: bool,
    ) -> Result<Self, Cia402Error> {
        lc.validate().map_err(Cia402Error::Loop)?;
        cfg.validate(lc).map_err(Cia402Error::Config)?;
        if buses.len() != cfg.buses.count() {
            return Err(Cia402Error::BusCount {
                expected: cfg.buses.count(),
                got: buses.len(),
            });
        }
        let inc_per_rad = cfg.scaling.increments_per_wheel_rad();
        let host_hb_ms = cfg.host_heartbeat_ms(lc) as u64;
        Ok(Cia402Io {
            buses,
            fd,
            period_ns: lc.period_ns(),
            inc_per_rad,
            nm_per_unit: 1.0 / cfg.moment_units_per_nm(),
            max_increments_per_cycle: lc.safety.max_wheel_speed_rad_s
                * ENCODER_MARGIN
                * lc.dt_s()
                * inc_per_rad
                + ENCODER_SLACK_COUNTS,
            stale_cycles: lc.status_timeout_cycles() as u64,
            max_queue_age_ns: (lc.safety.status_timeout_s * 1e9) as u64,
            host_hb_cycles: ((host_hb_ms * 1_000_000).div_ceil(lc.period_ns()) as u32).max(1),
            drive_heartbeat_ms: cfg.node_heartbeat_ms(lc),
            drive_consumer_ms: lc.safety.drive_watchdog_ms,
            limits: cfg.drive_limits(lc).map_err(Cia402Error::Config)?,
            cfg,
            drives: [DriveTrack::NEW; 2],
            sensor_cycle: [None; 2],
            monitors: [None; SLOTS],
            lost: [false; SLOTS],
            last: [RollerFeedback::NONE; 2],
            sync: SyncProducer::new(0),
            hb_countdown: 0,
            consecutive_failures: 0,
            counters: IoCounters::default(),
            rx_ns: None,
            overflow: [OverflowWatch::new(lc.status_timeout_cycles() as u64); 2],
            capture: None,
            cycle: 0,
        })
    }

    /// Records every frame sent and received from now on into `capture`.
    pub fn set_capture(&mut self, capture: Capture) {
        self.capture = Some(capture);
    }
    /// The configuration.
    pub fn config(&self) -> &Cia402Config {
        &self.cfg
    }
    /// The transports.
    pub fn buses(&self) -> &[T] {
        &self.buses
    }
    /// The transports, mutably (tests inject through them).
    pub fn buses_mut(&mut self) -> &mut [T] {
        &mut self.buses
    }
    /// CiA 402 state of drive `i` (0 right, 1 left) from its last statusword.
    pub fn drive_state(&self, i: usize) -> Option<State> {
        self.drives[i].state
    }
    /// Last controlword sent to drive `i`.
    pub fn controlword(&self, i: usize) -> Controlword {
        self.drives[i].controlword
    }
    /// Last EMCY code of drive `i` (0 = none).
    pub fn last_emcy(&self, i: usize) -> u16 {
        self.drives[i].last_emcy
    }

    /// Arms ergod's heartbeat monitors of every node (after NMT start).
    pub(crate) fn arm_monitors(&mut self) {
        let t = (self.drive_heartbeat_ms as u32 * NODE_HEARTBEAT_FACTOR).min(u16::MAX as u32);
        // Every node sent an operational heartbeat during start-up: monitoring runs from
        // the loop's first cycle (time 0), so a node silent from then on is lost too.
        let entry = |n: NodeId| {
            let mut m = HeartbeatConsumer::new(ergo_canopen::ConsumerEntry::new(n, t as u16));
            m.on_heartbeat(n, 0);
            m
        };
        self.monitors[0] = Some(entry(self.cfg.drive_nodes[0]));
        self.monitors[1] = Some(entry(self.cfg.drive_nodes[1]));
        match self.cfg.sensors {
            MomentSensors::TwoChannel(n) => self.monitors[2] = Some(entry(n)),
            MomentSensors::PerSide([r, l]) => {
                self.monitors[2] = Some(entry(r));
                self.monitors[3] = Some(entry(l));
            }
        }
    }

    /// Sends `f` on bus `bus`, counting; `report` collects failures.
    pub(crate) fn send_on(&mut self, bus: usize, f: &CanFrame, report: &mut WriteReport) {
        let f = if self.fd { f.into_fd() } else { *f };
        match self.buses[bus].send(&f) {
            Ok(()) => {
                self.counters.tx_frames += 1;
                self.consecutive_failures = 0;
                if let Some(c) = &mut self.capture {
                    c.record(bus as u8, Direction::Tx, &f);
                }
            }
            Err(_) => {
                self.counters.tx_errors += 1;
                report.failed += 1;
                self.consecutive_failures = self.consecutive_failures.saturating_add(1);
            }
        }
        report.consecutive_failures = self.consecutive_failures;
    }

    /// Which slot (and so which side) a node ID on bus `bus` is.
    fn slot_of(&self, bus: usize, node: NodeId) -> Option<usize> {
        self.cfg.nodes_on(bus).iter().position(|n| *n == Some(node))
    }

    /// Sides served by slot `k`.
    fn sides_of(&self, k: usize) -> [bool; 2] {
        match (k, self.cfg.sensors) {
            (0, _) => [true, false],
            (1, _) => [false, true],
            (2, MomentSensors::TwoChannel(_)) => [true, true],
            (2, _) => [true, false],
            _ => [false, true],
        }
    }

    fn report_fault(&mut self, k: usize, fb: &mut Feedback) {
        let sides = self.sides_of(k);
        for ((serves, d), r) in sides.iter().zip(&self.drives).zip(&mut fb.rollers) {
            if *serves && !d.reset_grace {
                r.fault_reported = true;
            }
        }
    }

    fn frame(&mut self, bus: usize, f: &CanFrame, age_ns: Option<u64>, fb: &mut Feedback) {
        let id = f.id as u16;
        let cob = classify(id);
        // Someone else commanding our nodes (we never hear our own frames).
        let ours = |n: NodeId| self.slot_of(bus, n).is_some();
        let foreign = match cob {
            Cob::Nmt | Cob::Sync => true,
            Cob::Rpdo(_, n) | Cob::SdoRequest(n) => ours(n),
            Cob::Heartbeat(n) => n == self.cfg.master_node,
            _ => false,
        };
        if foreign {
            self.counters.rx_foreign += 1;
            fb.bus.foreign_frames += 1;
            return;
        }
        let stale = age_ns.is_some_and(|a| a > self.max_queue_age_ns);
        match cob {
            Cob::Emcy(n) => {
                let Some(k) = self.slot_of(bus, n) else {
                    return;
                };
                match Emcy::decode(f) {
                    Ok(e) if !e.is_reset() => {
                        if k < 2 {
                            self.drives[k].last_emcy = e.code.0;
                        }
                        self.report_fault(k, fb);
                    }
                    Ok(_) => {}
                    Err(_) => self.decode_error(fb),
                }
            }
            Cob::Heartbeat(n) => {
                let Some(k) = self.slot_of(bus, n) else {
                    return;
                };
                match Heartbeat::decode(f) {
                    Ok(h) => {
                        if let Some(m) = &mut self.monitors[k] {
                            m.on_heartbeat(n, self.cycle * self.period_ns);
                            if h.state != NmtState::Operational {
                                // Rebooted (boot-up), stopped or pre-operational: no
                                // PDOs any more, whatever its statusword said.
                                self.lost[k] = true;
                            }
                        }
                    }
                    Err(_) => self.decode_error(fb),
                }
            }
            Cob::Tpdo(p, n) if !stale => self.tpdo(bus, p, n, f, fb),
            Cob::Tpdo(p, n) if self.slot_of(bus, n).is_some() && p.get() <= 2 => {
                self.counters.rx_stale += 1;
                fb.bus.stale_frames += 1;
            }
            // Late SDO answers, TIME, other devices' traffic: not ours to judge.
            _ => {}
        }
    }

    fn decode_error(&mut self, fb: &mut Feedback) {
        self.counters.rx_decode_errors += 1;
        fb.bus.decode_errors += 1;
    }

    fn tpdo(&mut self, bus: usize, p: PdoNumber, n: NodeId, f: &CanFrame, fb: &mut Feedback) {
        let Some(k) = self.slot_of(bus, n) else {
            return;
        };
        let d = f.payload();
        let cycle = self.cycle;
        match (k, p.get()) {
            (0 | 1, 1) => {
                let Some(s) = (d.len() == 2)
                    .then(|| u16::from_le_bytes([d[0], d[1]]))
                    .and_then(State::from_statusword)
                else {
                    return self.decode_error(fb);
                };
                self.statusword(k, s, fb);
            }
            (0 | 1, 2) => {
                if d.len() != 8 {
                    return self.decode_error(fb);
                }
                let v = i32::from_le_bytes([d[0], d[1], d[2], d[3]]);
                let pos = i32::from_le_bytes([d[4], d[5], d[6], d[7]]);
                self.motion(k, v, pos, cycle, fb);
            }
            (2 | 3, 1) => {
                let two = matches!(self.cfg.sensors, MomentSensors::TwoChannel(_));
                let want = if two { 8 } else { 4 };
                if d.len() != want {
                    return self.decode_error(fb);
                }
                let ch = |j: usize| {
                    i32::from_le_bytes([d[4 * j], d[4 * j + 1], d[4 * j + 2], d[4 * j + 3]])
                };
                if two {
                    self.moment(0, ch(0), fb);
                    self.moment(1, ch(1), fb);
                } else {
                    self.moment(k - 2, ch(0), fb);
                }
            }
            _ => {}
        }
    }

    fn statusword(&mut self, i: usize, s: State, fb: &mut Feedback) {
        let t = &mut self.drives[i];
        t.state = Some(s);
        let status = status_of(s);
        if status != DriveStatus::Fault {
            t.reset_grace = false;
        }
        let out = &mut fb.rollers[i];
        out.drive = Some(status);
        if !t.reset_grace {
            out.states_seen |= status.bit();
        }
    }

    fn motion(&mut self, i: usize, velocity: i32, position: i32, cycle: u64, fb: &mut Feedback) {
        let stale_cycles = self.stale_cycles;
        let t = &mut self.drives[i];
        let out = &mut fb.rollers[i];
        let delta = position.wrapping_sub(t.last_position);
        let since = t
            .last_tpdo_cycle
            .map_or(u64::MAX, |c| cycle.saturating_sub(c));
        // The drive samples its position at each SYNC, which the loop sends once per
        // cycle it runs: after skipped periods (missed deadlines) one cycle spans
        // several periods of rolling. The TPDOs' receive times say how many.
        let periods = periods_spanned(since, self.rx_ns, t.last_tpdo_rx_ns, self.period_ns);
        let rx_ns = self.rx_ns;
        if t.have_position && !t.reref && since <= stale_cycles {
            if (delta as f64).abs() > self.max_increments_per_cycle * periods.max(1) as f64 {
                self.counters.rx_invalid += 1;
                t.last_position = position;
                t.last_tpdo_cycle = Some(cycle);
                t.last_tpdo_rx_ns = rx_ns;
                t.reref = true;
                out.encoder_implausible = true;
                return;
            }
            t.total_increments += delta as i64;
        } else if t.have_position && delta.unsigned_abs() < (1u32 << 30) {
            // After a gap keep the angle continuous when the step is plausible.
            t.total_increments += delta as i64;
        }
        t.have_position = true;
        t.reref = false;
        t.last_position = position;
        t.last_tpdo_cycle = Some(cycle);
        t.last_tpdo_rx_ns = rx_ns;
        out.speed_rad_s = velocity as f64 / self.inc_per_rad;
        out.angle_rad = t.total_increments as f64 / self.inc_per_rad;
        out.peak_speed_abs_rad_s = out.peak_speed_abs_rad_s.max(out.speed_rad_s.abs());
        // The held statusword is this cycle's word on the drive's state (event-driven
        // statuswords only come on change).
        if let Some(s) = t.state {
            let st = status_of(s);
            if !(t.reset_grace && st == DriveStatus::Fault) {
                out.states_seen |= st.bit();
            }
            out.drive = Some(st);
        }
    }

    fn moment(&mut self, side: usize, raw: i32, fb: &mut Feedback) {
        let out = &mut fb.rollers[side];
        out.moment_nm = raw as f64 * self.nm_per_unit;
        out.peak_moment_abs_nm = out.peak_moment_abs_nm.max(out.moment_nm.abs());
        self.sensor_cycle[side] = Some(self.cycle);
    }

    fn age(&self, c: Option<u64>) -> u32 {
        c.map_or(u32::MAX, |c| {
            self.cycle.saturating_sub(c).min(u32::MAX as u64) as u32
        })
    }

    fn goal(&self, cmd: &IoCommand) -> Goal {
        if cmd.fault_reset {
            return Goal::FaultReset;
        }
        match cmd.drive {
            DriveRequest::Disabled => Goal::Disabled,
            DriveRequest::Enabled => Goal::OperationEnabled,
            DriveRequest::QuickStop => Goal::QuickStop,
        }
    }
}

impl<T: CanTransport> RollerIo for Cia402Io<T> {
    fn read(&mut self, cycle: u64, fb: &mut Feedback) {
        *fb = Feedback::NONE;
        self.cycle = cycle;
        for (out, last) in fb.rollers.iter_mut().zip(&self.last) {
            out.seen = last.seen;
            out.speed_rad_s = last.speed_rad_s;
            out.angle_rad = last.angle_rad;
            out.moment_nm = last.moment_nm;
            out.drive = last.drive;
        }
        for bus in 0..self.buses.len() {
            let mut q = QueueRead::start(&self.buses[bus]);
            while let Some(rx) = q.next(&mut self.buses[bus], &mut fb.bus, &mut self.counters) {
                if let Some(c) = &mut self.capture {
                    c.record(bus as u8, Direction::Rx, &rx.frame);
                }
                self.rx_ns = rx.rx_ns;
                self.frame(bus, &rx.frame, rx.age_ns, fb);
            }
            fb.bus.overflow_dropped += q.finish(&self.buses[bus], &mut self.overflow[bus]);
        }
        self.counters.rx_overflow_dropped = self.overflow.iter().map(OverflowWatch::dropped).sum();
        let now_ns = cycle * self.period_ns;
        for k in 0..SLOTS {
            if let Some(m) = &mut self.monitors[k] {
                if m.check(now_ns) {
                    self.lost[k] = true;
                }
            }
            if self.lost[k] {
                self.report_fault(k, fb);
            }
        }
        for i in 0..2 {
            let drive_age = self.age(self.drives[i].last_tpdo_cycle);
            let sensor_age = self.age(self.sensor_cycle[i]);
            let out = &mut fb.rollers[i];
            out.age_cycles = drive_age.max(sensor_age);
            out.fresh = out.age_cycles == 0;
            out.seen = self.drives[i].state.is_some()
                && self.drives[i].last_tpdo_cycle.is_some()
                && self.sensor_cycle[i].is_some();
        }
        self.last = fb.rollers;
    }

    fn write(&mut self, cmd: &IoCommand) -> WriteReport {
        let mut report = WriteReport {
            failed: 0,
            consecutive_failures: self.consecutive_failures,
        };
        let goal = self.goal(cmd);
        for i in 0..2 {
            let t = &self.drives[i];
            let cw = match t.state {
                Some(s) => controlword_towards(goal, s, t.controlword),
                // Nothing heard yet: keep the power stage off.
                None => Controlword::DISABLE_VOLTAGE,
            };
            let target = cmd
                .velocity_rad_s
                .and_then(|v| self.cfg.scaling.velocity_from_wheel_rad_s(v[i]).ok())
                .unwrap_or(0);
            self.drives[i].controlword = cw;
            let mut p = [0u8; 6];
            p[..2].copy_from_slice(&cw.0.to_le_bytes());
            p[2..].copy_from_slice(&target.to_le_bytes());
            let id = self.cfg.drive_nodes[i].rpdo_id(PdoNumber::P1) as u32;
            if let Ok(f) = CanFrame::new(id, &p) {
                self.send_on(self.cfg.bus_of(i), &f, &mut report);
            }
        }
        let sync = self.sync.next_sync();
        if let Some(f) = sync.encode(0x80) {
            for b in 0..self.buses.len() {
                self.send_on(b, &f, &mut report);
            }
        }
        if self.hb_countdown == 0 {
            self.hb_countdown = self.host_hb_cycles - 1;
            let hb = Heartbeat {
                node: self.cfg.master_node,
                state: NmtState::Operational,
            }
            .encode();
            for b in 0..self.buses.len() {
                self.send_on(b, &hb, &mut report);
            }
        } else {
            self.hb_countdown -= 1;
        }
        report
    }

    fn restart_streams(&mut self, fault_reset: bool) {
        for t in &mut self.drives {
            t.reref = true;
            t.last_tpdo_cycle = None;
            t.reset_grace = fault_reset;
        }
        self.sensor_cycle = [None; 2];
        for l in &mut self.last {
            let angle = l.angle_rad;
            *l = RollerFeedback::NONE;
            l.angle_rad = angle;
        }
        if fault_reset {
            // A node that came back re-arms its monitor with its next heartbeat; one
            // that stays silent stays lost (its monitor stays timed out).
            for k in 0..SLOTS {
                let alive = self.monitors[k]
                    .is_some_and(|m| m.state() != ergo_canopen::ConsumerState::TimedOut);
                if alive {
                    self.lost[k] = false;
                }
            }
            self.consecutive_failures = 0;
        }
    }

    fn counters(&self) -> IoCounters {
        self.counters
    }
}
