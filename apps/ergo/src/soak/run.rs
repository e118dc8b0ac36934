//! Running the soak: the real loop and the built-in simulator in lock-step, either on
//! the real-time loop thread at the wall clock (default: the daemon's threads, relay
//! ring and supervisor beat) or as fast as the machine allows in simulated time.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ergo_can_codec::busload::BusTiming;
use ergo_can_codec::{AliveCounter, CanFrame, DriveHeartbeat, DriveState, Side, VelocityCommand};
use ergo_drivers::{BusErrorFlags, CanTransport, InProcEndpoint};
use ergo_model::{AnyModel, ChairModel};
use ergo_rt_loop::rt::{self, RtConfig, RunLimit};
use ergo_rt_loop::{
    command_queue, CommandSender, ControlLoop, LoopConfig, LoopShared, ProjectIo, TelemetrySample,
    TelemetrySink,
};
use ergo_sim_hw::{Ergometer, FaultScript, Scenario};

use super::driver::{Action, Driver};
use super::faults::FaultKind;

/// The loop's sink: a preallocated ring to the soak's operator (drops counted).
pub struct Relay {
    tx: rtrb::Producer<TelemetrySample>,
    dropped: Arc<AtomicU64>,
}

impl TelemetrySink for Relay {
    fn publish(&mut self, s: &TelemetrySample) {
        if self.tx.push(*s).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

type Loop = ControlLoop<ProjectIo<InProcEndpoint>, Relay>;

/// What a run produced besides the driver's tallies.
#[derive(Debug, Default)]
pub struct RunFigures {
    /// Loop cycles run.
    pub cycles: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Samples the relay ring dropped.
    pub relay_dropped: u64,
    /// Missed deadlines (real-time runs).
    pub missed_deadlines: u64,
    /// Real-time set-up warnings.
    pub warnings: Vec<String>,
}

/// Applies one injection to the simulator (on the thread that owns it).
fn inject(sim: &mut Ergometer<InProcEndpoint>, kind: FaultKind) {
    if let Some(item) = kind.script() {
        let at = sim.time_ns() as f64 * 1e-9;
        if let Ok(script) = FaultScript::parse(&format!("at={at}s {item}")) {
            sim.add_faults(&script);
        }
        return;
    }
    let link = sim.link_mut().inner_mut();
    match kind {
        FaultKind::ForeignMaster => {
            let f = VelocityCommand::from_rad_s(2.0, 2.0, AliveCounter::ZERO)
                .and_then(|c| c.encode())
                .unwrap_or_else(|_| CanFrame::new(0x100, &[0; 8]).expect("valid frame"));
            let _ = link.send(&f);
        }
        FaultKind::Flood => {
            let mut alive = AliveCounter::ZERO;
            for _ in 0..300 {
                let hb = DriveHeartbeat {
                    side: Side::Right,
                    state: DriveState::Enabled,
                    rx_rejected: 0,
                    alive: alive.advance(),
                };
                let _ = link.send(&hb.encode_unchecked());
            }
        }
        FaultKind::BusOff => {
            let _ = link.inject_bus_error_flags(BusErrorFlags::BUS_OFF);
        }
        FaultKind::ErrorPassive => {
            let _ = link.inject_bus_error_flags(BusErrorFlags::ERROR_PASSIVE);
        }
        _ => {}
    }
}

/// The pieces of one soak: loop, simulator and the operator's ends.
pub struct Setup {
    /// The loop's configuration.
    pub cfg: LoopConfig,
    /// The chair model.
    pub model: AnyModel,
    /// The scripted user.
    pub scenario: Scenario,
    /// Seed of the fault schedule.
    pub seed: u64,
}

/// The loop, the simulator, the command sender, the relay's receiving end and its
/// drop counter.
type Parts = (
    Loop,
    Ergometer<InProcEndpoint>,
    CommandSender,
    rtrb::Consumer<TelemetrySample>,
    Arc<AtomicU64>,
);

fn build(s: &Setup) -> Result<Parts, String> {
    let (host, sim) = ergo_rig::project_simulator(
        &s.cfg,
        *s.model.geometry(),
        false,
        BusTiming::CLASSIC_1M,
        s.scenario.clone(),
        &FaultScript::new(),
    )
    .map_err(|e| format!("built-in simulator: {e}"))?;
    let (cmd_tx, cmd_rx) = command_queue(16);
    let (tx, rx) = rtrb::RingBuffer::new(1 << 16);
    let dropped = Arc::new(AtomicU64::new(0));
    let relay = Relay {
        tx,
        dropped: Arc::clone(&dropped),
    };
    let ctl = ControlLoop::over_can(s.cfg.clone(), s.model, host, relay, cmd_rx)
        .map_err(|e| format!("loop configuration: {e}"))?;
    Ok((ctl, sim, cmd_tx, rx, dropped))
}

fn act(
    a: Option<Action>,
    seq: &mut u64,
    tx: &mut CommandSender,
    inject_to: &mut dyn FnMut(FaultKind),
) {
    match a {
        Some(Action::Command(c)) => {
            *seq += 1;
            let _ = tx.send(*seq, c);
        }
        Some(Action::Inject(k)) => inject_to(k),
        None => {}
    }
}

/// Simulated time as fast as the machine allows, one thread: `cycles` loop cycles.
pub fn fast(s: &Setup, cycles: u64) -> Result<(Driver, RunFigures), String> {
    let t0 = Instant::now();
    let (mut ctl, mut sim, mut cmd_tx, mut rx, dropped) = build(s)?;
    let shared = Arc::clone(ctl.shared());
    let mut driver = Driver::new(s.seed, &s.cfg);
    let period = ctl.period_ns();
    let beat_every = (5_000_000 / period).max(1);
    let mut seq = 0;
    for k in 0..cycles {
        let now = k * period;
        if k % beat_every == 0 && now >= driver.supervisor_paused_until_ns {
            shared.beat_supervisor();
        }
        ctl.cycle(now);
        sim.step_ns(period);
        while let Ok(sample) = rx.pop() {
            let a = driver.on_sample(&sample);
            let injected = matches!(a, Some(Action::Inject(_)));
            act(a, &mut seq, &mut cmd_tx, &mut |kind| inject(&mut sim, kind));
            if injected {
                driver.applied(sample.cycle + 1);
            }
        }
    }
    Ok((
        driver,
        RunFigures {
            cycles,
            wall_s: t0.elapsed().as_secs_f64(),
            relay_dropped: dropped.load(Ordering::Relaxed),
            ..RunFigures::default()
        },
    ))
}

/// On the real-time loop thread at the wall clock for `duration`, the operator on this
/// thread (as ergod's supervisor: it beats the loop every 5 ms).
pub fn realtime(
    s: &Setup,
    duration: Duration,
    rt_cfg: RtConfig,
) -> Result<(Driver, RunFigures), String> {
    let t0 = Instant::now();
    let (ctl, mut sim, mut cmd_tx, mut rx, dropped) = build(s)?;
    let shared: Arc<LoopShared> = Arc::clone(ctl.shared());
    let period = ctl.period_ns();
    let (mut inj_tx, mut inj_rx) = rtrb::RingBuffer::<FaultKind>::new(16);
    // The cycle before which the simulator took the last injection.
    let applied = Arc::new(AtomicU64::new(u64::MAX));
    let applied_hook = Arc::clone(&applied);
    let hook = move |ctl: &mut Loop| {
        // The soak's injections (this hook, not the loop, may allocate for them).
        while let Ok(kind) = inj_rx.pop() {
            inject(&mut sim, kind);
            applied_hook.store(ctl.cycle_count(), Ordering::Release);
        }
        sim.step_ns(period);
    };
    let thread = rt::spawn_with(ctl, rt_cfg, RunLimit::default(), hook)
        .map_err(|e| format!("loop thread: {e}"))?;
    let warnings = thread.warnings.iter().map(|w| w.to_string()).collect();
    let mut driver = Driver::new(s.seed, &s.cfg);
    let mut seq = 0;
    let stop = AtomicBool::new(false);
    let mut last_beat = Instant::now();
    let mut last_time_ns = 0u64;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(1));
        let paused = last_time_ns < driver.supervisor_paused_until_ns;
        if !paused && last_beat.elapsed() >= Duration::from_millis(5) {
            shared.beat_supervisor();
            last_beat = Instant::now();
        }
        while let Ok(sample) = rx.pop() {
            last_time_ns = sample.time_ns;
            let c = applied.swap(u64::MAX, Ordering::Acquire);
            if c != u64::MAX {
                driver.applied(c);
            }
            let a = driver.on_sample(&sample);
            act(a, &mut seq, &mut cmd_tx, &mut |kind| {
                let _ = inj_tx.push(kind);
            });
        }
        if t0.elapsed() >= duration {
            stop.store(true, Ordering::Relaxed);
        }
    }
    shared.request_exit();
    let ctl = thread
        .join()
        .map_err(|_| "the loop thread panicked".to_string())?;
    let st = ctl.shared().status();
    Ok((
        driver,
        RunFigures {
            cycles: st.cycle,
            wall_s: t0.elapsed().as_secs_f64(),
            relay_dropped: dropped.load(Ordering::Relaxed),
            missed_deadlines: st.missed_deadlines,
            warnings,
        },
    ))
}
