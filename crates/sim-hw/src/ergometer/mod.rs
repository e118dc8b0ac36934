//! The mock roller ergometer: two rollers and their drives behind one CAN endpoint.
//!
//! The simulator's configuration and snapshots are in `config`, the physical fault
//! injection in `faults`, the frames the drives send and take in `frames`.

mod config;
mod faults;
mod frames;

pub use config::{ErgometerConfig, ErgometerConfigError, SideView, SimCounters};

use crate::bus::{BusModel, BusStats};
use crate::drive::Drive;
use crate::fault::{FaultAction, FaultItem, FaultScript, FaultyTransport, InjectionCounters};
use crate::roller::Roller;
use crate::scenario::{Scenario, User};
use ergo_can_codec::{AliveCounter, CanFrame, DriveState, Endpoint, FaultReport, IntakeGate, Side};
use ergo_drivers::{CanTransport, Received, TransportCounters};
use std::collections::VecDeque;

/// Frames taken from the transport per substep at most (bounded work).
const MAX_RX_PER_SUBSTEP: usize = 64;

/// The mock roller ergometer, talking only through `T`.
///
/// Step it in simulated time with [`Ergometer::step`] (lockstep with a controller, or
/// paced by [`crate::realtime::run`]). Every substep: take received frames, run the user,
/// the drive firmware and the physics, and at the configured instants send the status
/// frames, heartbeats and fault reports. No allocation after construction. The
/// user's scenario clock starts when both drives are first enabled (the session starts).
pub struct Ergometer<T: CanTransport> {
    cfg: ErgometerConfig,
    link: FaultyTransport<T>,
    rollers: [Roller; 2],
    drives: [Drive; 2],
    user: User,
    faults: Vec<(FaultItem, bool)>,
    now_ns: u64,
    carry_ns: u64,
    sub_ns: u64,
    status_period_ns: u64,
    next_status_ns: u64,
    hb_period_ns: u64,
    next_hb_ns: u64,
    tx_alive_status: [AliveCounter; 2],
    tx_alive_hb: [AliveCounter; 2],
    tx_alive_fault: [AliveCounter; 2],
    /// The drives' receive side: the codec's intake gate (its counters are the
    /// rejection counters of [`SimCounters`]).
    gate: IntakeGate,
    bus: BusModel,
    tx_pending: VecDeque<(u64, CanFrame)>,
    counters: SimCounters,
    frozen: bool,
    moment_extra_nm: [f64; 2],
    moment_saturate: [bool; 2],
    /// Sensor frozen at this reading.
    moment_stuck_at: [Option<f64>; 2],
    /// A stuck-moment fault is active (freezes at the next reading).
    stuck_pending: [bool; 2],
    ignore_commands: [bool; 2],
    hands_on_nm: [f64; 2],
    user_t0_ns: Option<u64>,
    next_rx_poll_ns: u64,
}

impl<T: CanTransport> core::fmt::Debug for Ergometer<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ergometer")
            .field("time_s", &self.time_s())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl<T: CanTransport> Ergometer<T> {
    /// A simulator at power-up (drives in Init) on `transport`, with the user of
    /// `scenario` and the faults of `faults`.
    pub fn new(
        cfg: ErgometerConfig,
        scenario: Scenario,
        faults: &FaultScript,
        transport: T,
    ) -> Result<Self, ErgometerConfigError> {
        cfg.validate()?;
        let sub_ns = 1_000_000_000 / cfg.physics_rate_hz as u64;
        let status_period_ns = (1e9 / cfg.status_rate_hz).round() as u64;
        let hb_period_ns = (1e9 / cfg.heartbeat_hz).round() as u64;
        let physical = faults
            .items
            .iter()
            .filter(|i| !matches!(i.action, FaultAction::Frame(..)))
            .map(|i| (*i, false))
            .collect();
        Ok(Ergometer {
            link: FaultyTransport::new(transport, faults),
            rollers: [Roller::new(cfg.rollers[0]), Roller::new(cfg.rollers[1])],
            drives: [
                Drive::new(Side::Right, cfg.drive),
                Drive::new(Side::Left, cfg.drive),
            ],
            user: User::new(scenario, cfg.geometry),
            faults: physical,
            now_ns: 0,
            carry_ns: 0,
            sub_ns,
            status_period_ns,
            next_status_ns: cfg.status_phase_ns % status_period_ns + status_period_ns,
            hb_period_ns,
            next_hb_ns: hb_period_ns,
            tx_alive_status: [AliveCounter::ZERO; 2],
            tx_alive_hb: [AliveCounter::ZERO; 2],
            tx_alive_fault: [AliveCounter::ZERO; 2],
            gate: IntakeGate::new(Endpoint::Drive, cfg.alive_max_delta),
            bus: BusModel::new(cfg.bus_timing, cfg.bus_window_ns),
            tx_pending: VecDeque::with_capacity(cfg.tx_queue_frames.max(1)),
            counters: SimCounters::default(),
            frozen: false,
            moment_extra_nm: [0.0; 2],
            moment_saturate: [false; 2],
            moment_stuck_at: [None; 2],
            stuck_pending: [false; 2],
            ignore_commands: [false; 2],
            hands_on_nm: [0.0; 2],
            user_t0_ns: None,
            next_rx_poll_ns: 0,
            cfg,
        })
    }

    /// Configuration.
    pub fn config(&self) -> &ErgometerConfig {
        &self.cfg
    }
    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.now_ns as f64 * 1e-9
    }
    /// Simulated time, ns.
    pub fn time_ns(&self) -> u64 {
        self.now_ns
    }
    /// Physics substep, ns.
    pub fn substep_ns(&self) -> u64 {
        self.sub_ns
    }
    /// CAN-side counters.
    pub fn counters(&self) -> SimCounters {
        let g = self.gate.counters();
        SimCounters {
            rx_accepted: g.accepted,
            rx_rejected_crc: g.crc,
            rx_rejected_length: g.wrong_length,
            rx_rejected_range: g.out_of_range,
            rx_rejected_repeated: g.repeated,
            rx_rejected_reordered: g.reordered,
            rx_rejected_jumped: g.jumped,
            rx_ignored: g.unknown_id + g.extended_id + g.own_direction,
            ..self.counters
        }
    }
    /// Counters of the underlying transport.
    pub fn transport_counters(&self) -> TransportCounters {
        self.link.inner().counters()
    }
    /// What the fault-injection decorator did.
    pub fn injection_counters(&self) -> InjectionCounters {
        self.link.injection_counters()
    }
    /// Bus load and air-time figures.
    pub fn bus_stats(&self) -> BusStats {
        self.bus.stats()
    }
    /// The simulated user.
    pub fn user(&self) -> &User {
        &self.user
    }
    /// The transport (decorated).
    pub fn link(&self) -> &FaultyTransport<T> {
        &self.link
    }
    /// The transport (decorated), mutably: e.g. to add faults at run time.
    pub fn link_mut(&mut self) -> &mut FaultyTransport<T> {
        &mut self.link
    }
    /// Adds faults at run time (times are absolute simulated times).
    pub fn add_faults(&mut self, script: &FaultScript) {
        self.link.add_faults(script);
        for i in &script.items {
            if !matches!(i.action, FaultAction::Frame(..)) {
                self.faults.push((*i, false));
            }
        }
    }
    /// Simulated time at which the user's scenario started (both drives first
    /// enabled), s.
    pub fn scenario_start_s(&self) -> Option<f64> {
        self.user_t0_ns.map(|t| t as f64 * 1e-9)
    }
    /// Whether the simulator is currently frozen by an injected fault.
    pub fn frozen(&self) -> bool {
        self.frozen
    }

    /// A snapshot of `side`.
    pub fn side(&self, side: Side) -> SideView {
        let r = &self.rollers[side.index()];
        let d = &self.drives[side.index()];
        SideView {
            speed_rad_s: r.speed_rad_s(),
            angle_rad: r.angle_rad(),
            encoder_count: r.encoder_count(),
            user_moment_nm: r.user_moment_nm(),
            motor_torque_nm: r.motor_torque_nm(),
            state: d.state(),
            setpoint_rad_s: d.setpoint_rad_s(),
            command_rad_s: d.command_rad_s(),
            fault_flags: d.fault_flags(),
            watchdog_trip_s: d.watchdog_trip_ns().map(|t| t as f64 * 1e-9),
            last_valid_command_s: d.last_valid_command_ns().map(|t| t as f64 * 1e-9),
        }
    }

    /// Roller speeds `[right, left]`, rad/s.
    pub fn speeds(&self) -> [f64; 2] {
        [self.rollers[0].speed_rad_s(), self.rollers[1].speed_rad_s()]
    }

    /// The drive of `side` (settings, watchdog trips...).
    pub fn drive(&self, side: Side) -> &Drive {
        &self.drives[side.index()]
    }

    /// Advances simulated time by `dt_s` (rounded to ns; whole substeps are run, the
    /// remainder carries over to the next call).
    pub fn step(&mut self, dt_s: f64) {
        if dt_s.is_finite() && dt_s > 0.0 {
            self.step_ns((dt_s * 1e9).round() as u64);
        }
    }

    /// Advances simulated time by `dt_ns`.
    pub fn step_ns(&mut self, dt_ns: u64) {
        self.carry_ns += dt_ns;
        while self.carry_ns >= self.sub_ns {
            self.carry_ns -= self.sub_ns;
            self.substep();
        }
    }

    fn substep(&mut self) {
        self.apply_physical_faults();
        self.link.set_time_ns(self.now_ns);
        if !self.frozen && self.now_ns >= self.next_rx_poll_ns {
            self.next_rx_poll_ns = self.now_ns + self.cfg.rx_poll_interval_ns;
            for _ in 0..MAX_RX_PER_SUBSTEP {
                match self.link.try_recv() {
                    Ok(Some(Received::Frame { frame, .. })) => self.handle_frame(&frame),
                    Ok(Some(Received::BusError(_))) => self.counters.rx_bus_errors += 1,
                    Ok(None) | Err(_) => break,
                }
            }
        }
        let dt = self.sub_ns as f64 * 1e-9;
        // The user waits until both drives are first enabled (the session starts):
        // scenario time 0 is that instant.
        if self.user_t0_ns.is_none() && self.drives.iter().all(|d| d.state() == DriveState::Enabled)
        {
            self.user_t0_ns = Some(self.now_ns);
        }
        let mut m = match self.user_t0_ns {
            Some(t0) => {
                let t_s = (self.now_ns - t0) as f64 * 1e-9;
                self.user.moments(t_s, self.speeds(), dt)
            }
            None => [0.0, 0.0],
        };
        // A hand resting on a rim: a real moment, felt by the roller and the sensor.
        for (mi, h) in m.iter_mut().zip(self.hands_on_nm) {
            *mi += h;
        }
        let end_ns = self.now_ns + self.sub_ns;
        for ((r, d), &moment) in self
            .rollers
            .iter_mut()
            .zip(self.drives.iter_mut())
            .zip(m.iter())
        {
            let mode = d.tick(end_ns, dt, r.speed_rad_s(), self.frozen);
            r.step(dt, moment, mode);
        }
        self.now_ns = end_ns;
        self.link.set_time_ns(self.now_ns);
        if self.now_ns >= self.next_status_ns {
            while self.next_status_ns <= self.now_ns {
                self.next_status_ns += self.status_period_ns;
            }
            if self.frozen {
                self.counters.frozen_status_skipped += 1;
            } else {
                for side in Side::BOTH {
                    self.send_status(side);
                }
            }
        }
        if !self.frozen {
            if self.now_ns >= self.next_hb_ns {
                while self.next_hb_ns <= self.now_ns {
                    self.next_hb_ns += self.hb_period_ns;
                }
                for side in Side::BOTH {
                    self.send_heartbeat(side);
                }
            }
            for side in Side::BOTH {
                if let Some(ev) = self.drives[side.index()].take_fault_event() {
                    let i = side.index();
                    let f = FaultReport {
                        side,
                        code: ev.code,
                        flags: ev.flags,
                        state: ev.state,
                        rx_rejected: self.rejected_u8(),
                        alive: self.tx_alive_fault[i].advance(),
                    }
                    .encode_unchecked();
                    self.counters.tx_fault_reports += 1;
                    self.queue_tx(f);
                }
            }
            self.flush_tx();
        }
        self.bus.tick(self.now_ns);
    }
}
