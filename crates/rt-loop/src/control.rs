//! The pure cycle logic and the safety state machine. Deterministic: every input comes
//! from the transport, the command queue and the `now_ns` argument; no clock, no
//! allocation, no lock, no logging. [`crate::rt`] runs it on a real-time thread;
//! tests call [`ControlLoop::cycle`] in simulated time.

use std::sync::Arc;

use ergo_can_codec::{
    units, AliveChecker, AliveCounter, AliveError, AliveOk, ControlBits, DriveConfig, DriveControl,
    DriveState, FaultCode, HostHeartbeat, HostState, Message, RollerStatus, VelocityCommand,
};
use ergo_drivers::{BusErrorFlags, CanTransport, Received, RecvError};
use ergo_model::{
    AnyModel, ChairDynamics, ChairModel, ModelKind, MIN_STABLE_MASS_KG,
    MIN_STABLE_YAW_INERTIA_KG_M2,
};
use ergo_telemetry::{fault, CommandResult, LoopState, TelemetrySample, FAULT_COUNTER_SLOTS};

use crate::command::{CommandMsg, CommandReceiver, LoopCommand};
use crate::config::{LoopConfig, LoopConfigError};
use crate::shared::LoopShared;
use crate::sink::TelemetrySink;

/// Most received items processed per cycle (bounds the cycle's work; the rest wait
/// for the next cycle and then count as stale/lost if they keep piling up).
pub const MAX_RX_PER_CYCLE: usize = 64;
/// Most commands taken from the queue per cycle.
pub const MAX_COMMANDS_PER_CYCLE: usize = 4;
/// Plausibility margin on the encoder step: a step may be this factor above the
/// maximum wheel speed times the elapsed time (plus [`ENCODER_SLACK_COUNTS`]).
pub const ENCODER_MARGIN: f64 = 1.5;
/// Quantisation slack of the encoder plausibility check, counts.
pub const ENCODER_SLACK_COUNTS: f64 = 2.0;

/// Which stage of [`LoopState::WaitingForRollers`] the loop is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WaitPhase {
    /// Drives disabled; sending the drive configuration until both report Disabled.
    Configure,
    /// Enable requested; waiting for both drives to report Enabled.
    Enable,
    /// Both enabled and held at zero; averaging the moments at rest.
    Calibrate,
}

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

/// Reaction class of a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reaction {
    /// Ramp the command to zero at the safe-stop deceleration, then latch Fault.
    Ramp,
    /// Command zero and drive quick stop at once; latch Fault.
    Emergency,
}

/// The reaction of each fault bit (see `docs/safety.md`).
const fn reaction_of(bit: u64) -> Reaction {
    if bit == fault::OVERSPEED || bit == fault::DRIVE_FAULT || bit == fault::BUS_OFF {
        Reaction::Emergency
    } else {
        Reaction::Ramp
    }
}

/// Integer leaky bucket: more than `limit` events within one second at burst rate,
/// or a sustained rate above `limit`/s, trips it. Deterministic, no floats.
#[derive(Debug, Clone, Copy)]
struct RateLimit {
    level: u64,
    per_event: u64,
    leak: u64,
    trip: u64,
}

impl RateLimit {
    fn new(limit_per_s: u32, rate_hz: u32) -> Self {
        RateLimit {
            level: 0,
            per_event: rate_hz as u64,
            leak: limit_per_s as u64,
            trip: limit_per_s as u64 * rate_hz as u64,
        }
    }
    /// Adds `events`, leaks one cycle; true if the limit is exceeded.
    fn tick(&mut self, events: u64) -> bool {
        self.level = self
            .level
            .saturating_add(events.saturating_mul(self.per_event));
        let tripped = self.level > self.trip;
        self.level = self.level.saturating_sub(self.leak);
        tripped
    }
    fn reset(&mut self) {
        self.level = 0;
    }
}

/// Per-roller input supervision.
#[derive(Debug, Clone, Copy)]
struct Roller {
    alive: AliveChecker,
    /// A frame was accepted since the last reset.
    seen: bool,
    /// The next accepted frame only re-references the encoder (after a gap).
    reref: bool,
    last_count: i32,
    total_counts: i64,
    speed_rad_s: f64,
    moment_nm: f64,
    drive_state: Option<DriveState>,
    /// A frame was accepted this cycle.
    fresh: bool,
    /// A fault reset was sent: reports of Fault from before it are ignored until the
    /// drive reports any other state.
    reset_grace: bool,
    /// Loop cycle of the last accepted frame.
    last_accept_cycle: u64,
}

impl Roller {
    fn new() -> Self {
        Roller {
            alive: AliveChecker::default(),
            seen: false,
            reref: true,
            last_count: 0,
            total_counts: 0,
            speed_rad_s: 0.0,
            moment_nm: 0.0,
            drive_state: None,
            fresh: false,
            reset_grace: false,
            last_accept_cycle: 0,
        }
    }
    /// Forget the stream (after a reset), keep the accumulated angle.
    fn restart(&mut self) {
        let total = self.total_counts;
        *self = Roller::new();
        self.total_counts = total;
    }
}

/// Plain counters (telemetry).
#[derive(Debug, Clone, Copy, Default)]
struct Counters {
    rx_frames: u64,
    rx_decode_errors: u64,
    rx_counter_errors: u64,
    rx_invalid: u64,
    status_missing: u64,
    tx_frames: u64,
    tx_errors: u64,
    bus_events: u64,
    missed_deadlines: u64,
}

/// Latched faults with their counters.
#[derive(Debug, Clone, Copy)]
struct Faults {
    latched: u64,
    first: u32,
    counters: [u32; FAULT_COUNTER_SLOTS],
    total: u64,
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
    /// Send a FAULT_RESET edge in the next drive-control frame.
    fault_reset_pending: bool,
    /// Send the drive configuration this cycle.
    config_pending: bool,
}

/// The control loop: cycle logic plus safety state machine, generic over the CAN
/// transport and the telemetry sink.
pub struct ControlLoop<T: CanTransport, S: TelemetrySink> {
    cfg: LoopConfig,
    period_ns: u64,
    dt_s: f64,
    stale_cycles: u32,
    calib_cycles: u32,
    hb_cycles: u32,
    max_counts_per_frame: f64,
    rad_per_count: f64,
    drive_config: DriveConfig,

    model: AnyModel,
    transport: T,
    sink: S,
    commands: CommandReceiver,
    shared: Arc<LoopShared>,

    state: LoopState,
    phase: WaitPhase,
    cycle: u64,
    now_ns: u64,
    rollers: [Roller; 2],
    offsets_nm: [f64; 2],
    calib_sum: [f64; 2],
    calib_n: u32,
    cmd_rad_s: [f64; 2],
    faults: Faults,
    emergency: bool,
    decode_rate: RateLimit,
    counter_rate: RateLimit,
    deadline_rate: RateLimit,
    tx: Tx,
    counters: Counters,
    pending_decode_errors: u64,
    pending_counter_errors: u64,
    timing: CycleTiming,
    last_command_seq: u64,
    last_command_result: CommandResult,
    sample: TelemetrySample,
}

impl<T: CanTransport, S: TelemetrySink> core::fmt::Debug for ControlLoop<T, S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ControlLoop")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .field("faults", &self.faults.latched)
            .finish()
    }
}

impl<T: CanTransport, S: TelemetrySink> ControlLoop<T, S> {
    /// A loop in [`LoopState::Init`]. `model` is held at rest until Running.
    /// Allocates only here (the shared state); [`ControlLoop::cycle`] never does.
    pub fn new(
        cfg: LoopConfig,
        model: AnyModel,
        transport: T,
        sink: S,
        commands: CommandReceiver,
    ) -> Result<Self, LoopConfigError> {
        cfg.validate()?;
        let s = &cfg.safety;
        let drive_config = DriveConfig::from_si(
            s.drive_watchdog_ms,
            s.safe_stop_decel_rad_s2,
            // The drive's own limit sits a little above ours so our emergency stop
            // acts first; capped at what the protocol can express.
            (s.max_wheel_speed_rad_s * 1.2).min(units::VELOCITY_MAX_RAD_S),
            AliveCounter::ZERO,
        )
        .map_err(|_| LoopConfigError::OutOfRange {
            name: "safety",
            value: s.safe_stop_decel_rad_s2,
            why: "drive configuration not encodable (deceleration or speed limit)",
        })?;
        let rad_per_count = core::f64::consts::TAU / cfg.counts_per_wheel_rev as f64;
        let max_counts_per_frame = s.max_wheel_speed_rad_s * ENCODER_MARGIN * cfg.dt_s()
            / rad_per_count
            + ENCODER_SLACK_COUNTS;
        let mut model = model;
        model.reset();
        let mut sample = TelemetrySample::EMPTY;
        sample.rate_hz = cfg.rate_hz;
        sample.model_kind = model_kind_code(&model);
        Ok(ControlLoop {
            period_ns: cfg.period_ns(),
            dt_s: cfg.dt_s(),
            stale_cycles: cfg.status_timeout_cycles(),
            calib_cycles: cfg.calibration_cycles(),
            hb_cycles: cfg.heartbeat_cycles(),
            max_counts_per_frame,
            rad_per_count,
            drive_config,
            decode_rate: RateLimit::new(s.max_frame_errors_per_s, cfg.rate_hz),
            counter_rate: RateLimit::new(s.max_frame_errors_per_s, cfg.rate_hz),
            deadline_rate: RateLimit::new(s.max_missed_deadlines_per_s, cfg.rate_hz),
            cfg,
            model,
            transport,
            sink,
            commands,
            shared: Arc::new(LoopShared::new()),
            state: LoopState::Init,
            phase: WaitPhase::Configure,
            cycle: 0,
            now_ns: 0,
            rollers: [Roller::new(); 2],
            offsets_nm: [0.0; 2],
            calib_sum: [0.0; 2],
            calib_n: 0,
            cmd_rad_s: [0.0; 2],
            faults: Faults {
                latched: 0,
                first: 0,
                counters: [0; FAULT_COUNTER_SLOTS],
                total: 0,
            },
            emergency: false,
            tx: Tx {
                vel_alive: AliveCounter::ZERO,
                ctrl_alive: AliveCounter::ZERO,
                hb_alive: AliveCounter::ZERO,
                cfg_alive: AliveCounter::ZERO,
                consecutive_failures: 0,
                hb_countdown: 0,
                last_bits: None,
                fault_reset_pending: false,
                config_pending: true,
            },
            counters: Counters::default(),
            pending_decode_errors: 0,
            pending_counter_errors: 0,
            timing: CycleTiming::default(),
            last_command_seq: 0,
            last_command_result: CommandResult::None,
            sample,
        })
    }

    // ------------------------------------------------------------------ accessors

    /// The shared state (clone the `Arc` for the supervisor / control service).
    pub fn shared(&self) -> &Arc<LoopShared> {
        &self.shared
    }
    /// Current state.
    pub fn state(&self) -> LoopState {
        self.state
    }
    /// Sub-phase of WaitingForRollers (meaningful only in that state).
    pub fn wait_phase(&self) -> WaitPhase {
        self.phase
    }
    /// Latched fault bits.
    pub fn fault_flags(&self) -> u64 {
        self.faults.latched
    }
    /// Cycles completed.
    pub fn cycle_count(&self) -> u64 {
        self.cycle
    }
    /// The sample published by the last cycle.
    pub fn last_sample(&self) -> &TelemetrySample {
        &self.sample
    }
    /// The configuration.
    pub fn config(&self) -> &LoopConfig {
        &self.cfg
    }
    /// Loop period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
    /// The model.
    pub fn model(&self) -> &AnyModel {
        &self.model
    }
    /// The model, mutably: fault injection in tests only (a loop whose model is
    /// changed behind its back is not the loop that was validated).
    #[doc(hidden)]
    pub fn model_mut_for_tests(&mut self) -> &mut AnyModel {
        &mut self.model
    }
    /// The zero-moment offsets captured by the last calibration, N·m.
    pub fn moment_offsets_nm(&self) -> [f64; 2] {
        self.offsets_nm
    }
    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }
    /// The transport, mutably (tests inject through it).
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }
    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }
    /// The sink, mutably.
    pub fn sink_mut(&mut self) -> &mut S {
        &mut self.sink
    }
    /// Takes the loop apart.
    pub fn into_parts(self) -> (T, S, AnyModel) {
        (self.transport, self.sink, self.model)
    }

    /// Hands the runner's timing of this cycle to the loop (before [`Self::cycle`]).
    pub fn record_timing(&mut self, t: CycleTiming) {
        self.timing = t;
    }

    // ------------------------------------------------------------------ the cycle

    /// Runs one control cycle at loop time `now_ns` (CLOCK_MONOTONIC in the daemon,
    /// simulated time in tests): commands → receive and validate → state machine and
    /// model → limits → send → telemetry.
    pub fn cycle(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
        self.take_commands();
        self.receive();
        self.supervise_inputs();
        self.step_state();
        self.transmit();
        self.publish();
        self.cycle += 1;
        self.timing = CycleTiming::default();
    }

    fn take_commands(&mut self) {
        for _ in 0..MAX_COMMANDS_PER_CYCLE {
            let Ok(CommandMsg { seq, cmd }) = self.commands.pop() else {
                break;
            };
            let result = self.apply_command(cmd);
            self.last_command_seq = seq;
            self.last_command_result = result;
        }
    }

    fn apply_command(&mut self, cmd: LoopCommand) -> CommandResult {
        match cmd {
            LoopCommand::Start => {
                if self.state == LoopState::Ready {
                    self.model.reset();
                    self.cmd_rad_s = [0.0; 2];
                    self.state = LoopState::Running;
                    CommandResult::Ok
                } else {
                    CommandResult::WrongState
                }
            }
            LoopCommand::Stop => {
                if self.state == LoopState::Running {
                    self.state = LoopState::SafeStop;
                }
                // Stopping something that is not moving is not an error.
                CommandResult::Ok
            }
            LoopCommand::ResetFault => {
                if self.state == LoopState::Fault {
                    self.faults.latched = 0;
                    self.faults.first = 0;
                    self.emergency = false;
                    self.decode_rate.reset();
                    self.counter_rate.reset();
                    self.deadline_rate.reset();
                    self.tx.consecutive_failures = 0;
                    self.tx.fault_reset_pending = true;
                    self.enter_waiting();
                    for r in &mut self.rollers {
                        r.reset_grace = true;
                    }
                    CommandResult::Ok
                } else {
                    CommandResult::WrongState
                }
            }
            LoopCommand::SetDynamics(d) => {
                if self.state != LoopState::Ready {
                    CommandResult::WrongState
                } else if !dynamics_acceptable(&d) {
                    CommandResult::InvalidParameters
                } else {
                    self.model.set_dynamics(d);
                    self.model.reset();
                    CommandResult::Ok
                }
            }
        }
    }

    fn enter_waiting(&mut self) {
        self.state = LoopState::WaitingForRollers;
        self.phase = WaitPhase::Configure;
        self.tx.config_pending = true;
        for r in &mut self.rollers {
            r.restart();
        }
        self.cmd_rad_s = [0.0; 2];
        self.model.reset();
    }

    fn receive(&mut self) {
        for r in &mut self.rollers {
            r.fresh = false;
            r.alive.tick();
        }
        for _ in 0..MAX_RX_PER_CYCLE {
            match self.transport.try_recv() {
                Ok(Some(Received::Frame { frame, .. })) => {
                    self.counters.rx_frames += 1;
                    self.handle_frame(&frame);
                }
                Ok(Some(Received::BusError(ev))) => {
                    self.counters.bus_events += 1;
                    if ev.flags.contains(BusErrorFlags::BUS_OFF) {
                        self.raise(fault::BUS_OFF);
                    }
                    if ev.flags.contains(BusErrorFlags::ERROR_PASSIVE) {
                        self.raise(fault::ERROR_PASSIVE);
                    }
                }
                Ok(None) => break,
                Err(RecvError::Disconnected | RecvError::NetworkDown) => {
                    // Nothing more will come this cycle; staleness does the rest.
                    self.counters.bus_events += 1;
                    break;
                }
                Err(_) => {
                    self.counters.bus_events += 1;
                }
            }
        }
    }

    fn handle_frame(&mut self, frame: &ergo_can_codec::CanFrame) {
        let msg = match Message::decode(frame) {
            Ok(m) => m,
            Err(_) => {
                self.counters.rx_decode_errors += 1;
                self.pending_decode_errors += 1;
                return;
            }
        };
        match msg {
            Message::RollerStatus(st) => self.handle_status(&st),
            Message::FaultReport(fr) => {
                let grace = self.rollers[fr.side.index()].reset_grace;
                if !grace && (fr.code != FaultCode::NONE || fr.state == DriveState::Fault) {
                    self.raise(fault::DRIVE_FAULT);
                }
            }
            Message::DriveHeartbeat(hb) => {
                let grace = self.rollers[hb.side.index()].reset_grace;
                if !grace && hb.state == DriveState::Fault {
                    self.raise(fault::DRIVE_FAULT);
                }
            }
            // Host → drive traffic on our bus from someone else: never acted on.
            Message::VelocityCommand(_)
            | Message::DriveControl(_)
            | Message::DriveConfig(_)
            | Message::HostHeartbeat(_) => {
                self.counters.rx_invalid += 1;
            }
        }
    }

    fn handle_status(&mut self, st: &RollerStatus) {
        let i = st.side.index();
        let lost = match self.rollers[i].alive.check(st.alive) {
            Ok(AliveOk::First) => None,
            Ok(AliveOk::InSequence { lost }) => Some(lost),
            Err(e) => {
                self.counters.rx_counter_errors += 1;
                self.pending_counter_errors += 1;
                if matches!(e, AliveError::Jumped { .. }) {
                    // The checker re-synchronised on this frame; its encoder count is
                    // a valid reference for the next one.
                    self.rollers[i].reref = true;
                }
                return;
            }
        };
        let stale_cycles = self.stale_cycles as u64;
        let cycle = self.cycle;
        let r = &mut self.rollers[i];
        let delta = units::count_delta(st.encoder_count, r.last_count);
        let since = cycle.saturating_sub(r.last_accept_cycle);
        match lost {
            // In sequence after a short gap: speed from the counter distance (the
            // drive's time base), plausibility against the longer of that and the
            // loop's own elapsed time (a drive that went quiet without counting).
            Some(lost) if r.seen && !r.reref && since <= stale_cycles => {
                let frames = lost as f64 + 1.0;
                let elapsed = frames.max(since as f64);
                if (delta as f64).abs() > self.max_counts_per_frame * elapsed {
                    self.counters.rx_invalid += 1;
                    r.last_count = st.encoder_count;
                    r.last_accept_cycle = cycle;
                    r.reref = true;
                    self.raise(fault::ENCODER_IMPLAUSIBLE);
                    return;
                }
                r.total_counts += delta as i64;
                r.speed_rad_s = delta as f64 * self.rad_per_count / (frames * self.dt_s);
            }
            _ => {
                // First frame or after a gap: keep the angle continuous when the gap
                // is plausible, but take no speed from it.
                if r.seen && delta.unsigned_abs() < (1u32 << 30) {
                    r.total_counts += delta as i64;
                }
                r.reref = false;
            }
        }
        r.last_accept_cycle = cycle;
        r.last_count = st.encoder_count;
        r.seen = true;
        r.fresh = true;
        r.moment_nm = st.moment_nm();
        r.drive_state = Some(st.state);
        if st.state != DriveState::Fault {
            r.reset_grace = false;
        }
        let speed = r.speed_rad_s;
        let grace = r.reset_grace;
        // A drive in Fault, or one that stopped following (disabled, quick-stopping,
        // rebooted) while the loop relies on it: the drive cannot be trusted.
        let relied_on = matches!(
            self.state,
            LoopState::Ready | LoopState::Running | LoopState::SafeStop
        );
        if !grace
            && (st.state == DriveState::Fault || (relied_on && st.state != DriveState::Enabled))
        {
            self.raise(fault::DRIVE_FAULT);
        }
        if st.moment_nm().abs() >= self.cfg.safety.moment_saturation_nm {
            self.raise(fault::MOMENT_SATURATION);
        }
        if speed.abs() > self.cfg.safety.max_wheel_speed_rad_s {
            self.raise(fault::OVERSPEED);
        }
    }

    /// Rates and freshness, once per cycle after receiving.
    fn supervise_inputs(&mut self) {
        let decode = core::mem::take(&mut self.pending_decode_errors);
        if self.decode_rate.tick(decode) {
            self.raise(fault::DECODE_ERRORS);
        }
        let counter = core::mem::take(&mut self.pending_counter_errors);
        if self.counter_rate.tick(counter) {
            self.raise(fault::COUNTER_ERRORS);
        }
        let missed = self.timing.missed;
        if missed > 0 {
            self.counters.missed_deadlines += missed;
            self.shared.add_missed(missed);
        }
        if self.deadline_rate.tick(missed) {
            self.raise(fault::DEADLINE_MISSES);
        }
        let watching = match self.state {
            LoopState::Ready | LoopState::Running | LoopState::SafeStop => true,
            LoopState::WaitingForRollers => self.phase != WaitPhase::Configure,
            LoopState::Init | LoopState::Fault => false,
        };
        for i in 0..2 {
            if !self.rollers[i].fresh && self.state != LoopState::Init {
                self.counters.status_missing += 1;
            }
            if watching && self.rollers[i].alive.age_cycles() >= self.stale_cycles {
                self.raise(fault::STATUS_STALE);
            }
        }
    }

    /// Latches `bit` and starts its reaction.
    fn raise(&mut self, bit: u64) {
        let idx = bit.trailing_zeros();
        if self.faults.latched & bit == 0 {
            self.faults.latched |= bit;
            self.faults.counters[idx as usize] =
                self.faults.counters[idx as usize].saturating_add(1);
            self.faults.total += 1;
            if self.faults.first == 0 {
                self.faults.first = idx + 1;
            }
        }
        match (reaction_of(bit), self.state) {
            (_, LoopState::Fault) => {
                if reaction_of(bit) == Reaction::Emergency {
                    self.emergency = true;
                }
            }
            (Reaction::Emergency, _) => {
                self.emergency = true;
                self.enter_fault();
            }
            (Reaction::Ramp, LoopState::Running | LoopState::SafeStop) => {
                self.state = LoopState::SafeStop;
                self.model.reset();
            }
            (Reaction::Ramp, _) => self.enter_fault(),
        }
    }

    fn enter_fault(&mut self) {
        self.state = LoopState::Fault;
        self.cmd_rad_s = [0.0; 2];
        self.model.reset();
    }

    fn both_fresh(&self) -> bool {
        self.rollers[0].fresh && self.rollers[1].fresh
    }

    fn both_in(&self, s: DriveState) -> bool {
        self.rollers.iter().all(|r| r.drive_state == Some(s))
    }

    fn step_state(&mut self) {
        match self.state {
            LoopState::Init => {
                self.enter_waiting();
            }
            LoopState::WaitingForRollers => {
                self.cmd_rad_s = [0.0; 2];
                self.model.reset();
                self.step_waiting();
            }
            LoopState::Ready => {
                self.cmd_rad_s = [0.0; 2];
                self.model.reset();
            }
            LoopState::Running => self.step_running(),
            LoopState::SafeStop => self.step_safe_stop(),
            LoopState::Fault => {
                self.cmd_rad_s = [0.0; 2];
                self.model.reset();
            }
        }
    }

    fn step_waiting(&mut self) {
        match self.phase {
            WaitPhase::Configure => {
                let answered = self
                    .rollers
                    .iter()
                    .all(|r| r.seen && r.alive.age_cycles() == 0);
                if answered && self.both_in(DriveState::Disabled) {
                    // Send the configuration once more now that both listen, then enable.
                    self.tx.config_pending = true;
                    self.phase = WaitPhase::Enable;
                }
            }
            WaitPhase::Enable => {
                if self.both_fresh() && self.both_in(DriveState::Enabled) {
                    self.phase = WaitPhase::Calibrate;
                    self.calib_sum = [0.0; 2];
                    self.calib_n = 0;
                }
            }
            WaitPhase::Calibrate => {
                if !self.both_fresh() {
                    return;
                }
                let rest = self.cfg.safety.rest_speed_rad_s;
                let at_rest = self.rollers.iter().all(|r| r.speed_rad_s.abs() < rest);
                if !at_rest {
                    self.calib_sum = [0.0; 2];
                    self.calib_n = 0;
                    return;
                }
                for i in 0..2 {
                    self.calib_sum[i] += self.rollers[i].moment_nm;
                }
                self.calib_n += 1;
                if self.calib_n >= self.calib_cycles {
                    let n = self.calib_n as f64;
                    let off = [self.calib_sum[0] / n, self.calib_sum[1] / n];
                    let max = self.cfg.safety.max_moment_offset_nm;
                    if off.iter().any(|o| !o.is_finite() || o.abs() > max) {
                        self.raise(fault::CALIBRATION);
                        return;
                    }
                    self.offsets_nm = off;
                    self.model.reset();
                    self.state = LoopState::Ready;
                }
            }
        }
    }

    fn measured_torques(&self) -> [f64; 2] {
        [
            self.rollers[0].moment_nm - self.offsets_nm[0],
            self.rollers[1].moment_nm - self.offsets_nm[1],
        ]
    }

    fn step_running(&mut self) {
        let [tr, tl] = self.measured_torques();
        self.model.step(tr, tl, self.dt_s);
        if !self.model.state().is_finite() {
            self.raise(fault::MODEL_NON_FINITE);
            self.step_safe_stop();
            return;
        }
        let target = self.model.wheel_speeds();
        let max = self.cfg.safety.max_wheel_speed_rad_s;
        if target.iter().any(|v| v.abs() > max) {
            self.raise(fault::OVERSPEED);
            return;
        }
        let dv = self.cfg.safety.max_accel_rad_s2 * self.dt_s;
        for (c, t) in self.cmd_rad_s.iter_mut().zip(target) {
            *c += (t - *c).clamp(-dv, dv);
        }
    }

    fn step_safe_stop(&mut self) {
        self.model.reset();
        let dv = self.cfg.safety.safe_stop_decel_rad_s2 * self.dt_s;
        for c in &mut self.cmd_rad_s {
            *c = if c.abs() <= dv || !c.is_finite() {
                0.0
            } else {
                *c - dv * c.signum()
            };
        }
        if self.cmd_rad_s == [0.0; 2] {
            if self.faults.latched != 0 {
                self.enter_fault();
            } else {
                self.state = LoopState::Ready;
            }
        }
    }

    // ------------------------------------------------------------------ transmit

    fn send(&mut self, frame: &ergo_can_codec::CanFrame) {
        match self.transport.send(frame) {
            Ok(()) => {
                self.counters.tx_frames += 1;
                self.tx.consecutive_failures = 0;
            }
            Err(_) => {
                self.counters.tx_errors += 1;
                self.tx.consecutive_failures = self.tx.consecutive_failures.saturating_add(1);
                if self.tx.consecutive_failures >= self.cfg.safety.max_consecutive_tx_failures {
                    self.raise(fault::TX_FAILURE);
                }
            }
        }
    }

    fn control_bits(&self) -> ControlBits {
        match self.state {
            LoopState::Init => ControlBits::NONE,
            LoopState::WaitingForRollers if self.phase == WaitPhase::Configure => ControlBits::NONE,
            LoopState::Fault => ControlBits::new(true, true, false),
            _ => ControlBits::ENABLED,
        }
    }

    fn host_state(&self) -> HostState {
        match self.state {
            LoopState::Init | LoopState::WaitingForRollers => HostState::Starting,
            LoopState::Ready | LoopState::Running => HostState::Running,
            LoopState::SafeStop => HostState::Stopping,
            LoopState::Fault => HostState::Fault,
        }
    }

    fn transmit(&mut self) {
        // Never NaN, never beyond the limit: the last line of defence before the wire.
        let max = self.cfg.safety.max_wheel_speed_rad_s;
        for c in &mut self.cmd_rad_s {
            if !c.is_finite() {
                *c = 0.0;
            }
            *c = c.clamp(-max, max);
        }
        let heartbeat_due = self.tx.hb_countdown == 0;
        self.tx.hb_countdown = if heartbeat_due {
            self.hb_cycles - 1
        } else {
            self.tx.hb_countdown - 1
        };

        if self.tx.config_pending
            || (heartbeat_due
                && self.state == LoopState::WaitingForRollers
                && self.phase == WaitPhase::Configure)
        {
            self.tx.config_pending = false;
            let mut c = self.drive_config;
            c.alive = self.tx.cfg_alive.advance();
            let f = c.encode_unchecked();
            self.send(&f);
        }

        let bits = self.control_bits();
        let reset = self.tx.fault_reset_pending;
        let changed = self.tx.last_bits != Some([bits, bits]);
        if reset || changed || heartbeat_due {
            let b = if reset {
                ControlBits(bits.0 | ControlBits::FAULT_RESET)
            } else {
                bits
            };
            let dc = DriveControl {
                right: b,
                left: b,
                alive: self.tx.ctrl_alive.advance(),
            };
            self.tx.fault_reset_pending = false;
            // After a reset frame force one more frame without the bit (the edge).
            self.tx.last_bits = if reset { None } else { Some([bits, bits]) };
            let f = dc.encode_unchecked();
            self.send(&f);
        }

        if self.state != LoopState::Init {
            let alive = self.tx.vel_alive.advance();
            let vc = VelocityCommand::from_rad_s(self.cmd_rad_s[0], self.cmd_rad_s[1], alive)
                .unwrap_or(VelocityCommand {
                    right_raw: 0,
                    left_raw: 0,
                    alive,
                });
            let f = vc.encode_unchecked();
            self.send(&f);
        }

        if heartbeat_due {
            let hb = HostHeartbeat {
                state: self.host_state(),
                alive: self.tx.hb_alive.advance(),
            };
            let f = hb.encode_unchecked();
            self.send(&f);
        }
    }

    // ------------------------------------------------------------------ telemetry

    fn publish(&mut self) {
        let torques = self.measured_torques();
        let ms = *self.model.state();
        let s = &mut self.sample;
        s.state = self.state.code();
        s.cycle = self.cycle;
        s.time_ns = self.now_ns;
        s.fault_flags = self.faults.latched;
        s.moment_nm = torques;
        s.moment_offset_nm = self.offsets_nm;
        for i in 0..2 {
            let r = &self.rollers[i];
            s.wheel_angle_rad[i] = r.total_counts as f64 * self.rad_per_count;
            s.wheel_speed_rad_s[i] = r.speed_rad_s;
            s.drive_state[i] = r.drive_state.map_or(u32::MAX, |d| d as u32);
        }
        s.model_wheel_speed_rad_s = ms.wheel_speed;
        s.model_wheel_angle_rad = ms.wheel_angle;
        s.caster_angle_rad = ms.caster_angle;
        s.pose_x_m = ms.pose.x_m;
        s.pose_y_m = ms.pose.y_m;
        s.pose_phi_rad = ms.pose.phi_rad;
        s.command_rad_s = self.cmd_rad_s;
        s.wake_latency_ns = self.timing.wake_latency_ns;
        s.compute_ns = self.timing.prev_compute_ns;
        let c = &self.counters;
        s.missed_deadlines = c.missed_deadlines;
        s.rx_frames = c.rx_frames;
        s.rx_decode_errors = c.rx_decode_errors;
        s.rx_counter_errors = c.rx_counter_errors;
        s.rx_invalid = c.rx_invalid;
        s.status_missing = c.status_missing;
        s.tx_frames = c.tx_frames;
        s.tx_errors = c.tx_errors;
        s.bus_events = c.bus_events;
        s.fault_count = self.faults.total;
        s.last_command_seq = self.last_command_seq;
        s.last_command_result = self.last_command_result.code();
        s.first_fault = self.faults.first;
        s.fault_counters = self.faults.counters;
        self.sink.publish(&self.sample);
        self.shared.publish(
            self.cycle + 1,
            self.state,
            self.faults.latched,
            self.faults.first,
            self.last_command_seq,
            self.last_command_result,
        );
    }
}

fn model_kind_code(m: &AnyModel) -> u32 {
    match m.kind() {
        ModelKind::Ire => 0,
        ModelKind::Wsc => 1,
    }
}

/// Whether the daemon may switch to `d`: finite, positive and within the haptic
/// stability limits (mass ≥ 18 kg, yaw inertia ≥ 1 kg·m²).
pub fn dynamics_acceptable(d: &ChairDynamics) -> bool {
    d.mass().is_finite()
        && d.yaw_inertia().is_finite()
        && d.rolling_resistance().is_finite()
        && d.mass() >= MIN_STABLE_MASS_KG
        && d.yaw_inertia() >= MIN_STABLE_YAW_INERTIA_KG_M2
        && d.rolling_resistance() > 0.0
}
