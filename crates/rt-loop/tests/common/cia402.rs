//! The loop over [`Cia402Io`] in lockstep with the simulated CiA 402 rig
//! (`ergo_sim_hw::cia402::Cia402Rig`: two drives and a two-channel moment sensor on one
//! in-process bus, or one bus per side), in simulated time, assembled by the one rig
//! builder (`ergo_rig::cia402_simulator`, as ergod does).

use std::collections::VecDeque;

use ergo_can_codec::busload::BusTiming;
use ergo_drivers::{CanTransport, InProcEndpoint, Received, RecvError, SendError};
use ergo_rt_loop::{
    command_queue, Cia402Config, Cia402Io, CommandMonitor, CommandSender, ControlLoop, LoopCommand,
    LoopConfig, LoopState, RingSink, StartupError, StartupReport,
};
use ergo_sim_hw::cia402::Cia402Rig;
use ergo_sim_hw::{PushParams, Scenario};

pub type Rig = Cia402Rig<InProcEndpoint>;
pub type Io = Cia402Io<Tap>;

/// The loop's end of the bus with a back door: frames pushed into `inject` are
/// received before the bus's (another master on the bus, a forged statusword).
pub struct Tap {
    pub inner: InProcEndpoint,
    pub inject: VecDeque<ergo_can_codec::CanFrame>,
}

impl Tap {
    pub fn new(inner: InProcEndpoint) -> Self {
        Tap {
            inner,
            inject: VecDeque::with_capacity(16),
        }
    }
}

impl CanTransport for Tap {
    fn send(&mut self, f: &ergo_can_codec::CanFrame) -> Result<(), SendError> {
        self.inner.send(f)
    }
    fn try_recv(&mut self) -> Result<Option<Received>, RecvError> {
        if let Some(frame) = self.inject.pop_front() {
            return Ok(Some(Received::Frame {
                frame,
                timestamp: None,
                origin: ergo_drivers::FrameOrigin::Wire,
            }));
        }
        self.inner.try_recv()
    }
    fn counters(&self) -> ergo_drivers::TransportCounters {
        self.inner.counters()
    }
}

/// 1 kHz (one classic bus carries CiA 402 at 1 kHz, not at 2 kHz).
pub fn loop_config() -> LoopConfig {
    LoopConfig {
        rate_hz: 1000,
        ..LoopConfig::default()
    }
}

/// Synchronous pushes starting 2 s into the simulated time: 0.5 s after the rig
/// builder's settling delay (`ergo_rig::USER_SETTLE_S` + the 0.5 s calibration window).
pub fn late_sync_push() -> Scenario {
    Scenario::SyncPush(PushParams {
        start_s: 0.5,
        ..PushParams::default()
    })
}

/// A booted rig and the profile after its start-up.
pub fn started(
    lc: &LoopConfig,
    cfg: Cia402Config,
    scenario: Scenario,
) -> Result<(Rig, Io, StartupReport), StartupError> {
    started_on(lc, cfg, scenario, false)
}

/// As [`started`], with the rig's layout following `cfg` (one bus or one per side)
/// and CAN FD frames when `fd`.
pub fn started_on(
    lc: &LoopConfig,
    cfg: Cia402Config,
    scenario: Scenario,
    fd: bool,
) -> Result<(Rig, Io, StartupReport), StartupError> {
    let timing = if fd {
        BusTiming::FD_1M_5M
    } else {
        BusTiming::CLASSIC_1M
    };
    let (hosts, mut rig) =
        ergo_rig::cia402_simulator(&cfg, lc, super::geometry(), fd, timing, scenario)
            .expect("rig config");
    let hosts = hosts.into_iter().map(Tap::new).collect();
    let mut io = Cia402Io::new(hosts, cfg, lc, fd).expect("profile config");
    let rep = io.start_up(&mut |ns| rig.step_ns(ns))?;
    Ok((rig, io, rep))
}

pub struct Cia402Harness {
    pub ctl: ControlLoop<Io, RingSink>,
    pub rig: Rig,
    pub tx: CommandSender,
    pub k: u64,
    pub monitor: CommandMonitor,
    pub startup: StartupReport,
    /// When false the loop no longer cycles (ergod "died"); the rig keeps running.
    pub loop_alive: bool,
    seq: u64,
}

impl Cia402Harness {
    pub fn new(lc: LoopConfig, scenario: Scenario) -> Self {
        Self::with(lc, Cia402Config::default(), scenario, false)
    }

    pub fn with(lc: LoopConfig, cfg: Cia402Config, scenario: Scenario, fd: bool) -> Self {
        let (rig, io, startup) = started_on(&lc, cfg, scenario, fd).expect("start-up");
        let (tx, rx) = command_queue(8);
        let monitor = CommandMonitor::new(&lc);
        let ctl =
            ControlLoop::new(lc, super::model(), io, RingSink::new(64), rx).expect("loop config");
        Cia402Harness {
            ctl,
            rig,
            tx,
            k: 0,
            monitor,
            startup,
            loop_alive: true,
            seq: 0,
        }
    }

    pub fn step(&mut self) {
        let p = self.ctl.period_ns();
        if self.loop_alive {
            self.ctl.cycle(self.k * p);
            assert!(
                self.monitor.check(self.ctl.last_sample()),
                "unsafe command: {:?}",
                self.monitor.first_unsafe()
            );
        }
        self.rig.step_ns(p);
        self.k += 1;
    }

    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    pub fn run_until(&mut self, max: u64, pred: impl Fn(&Self) -> bool) -> Option<u64> {
        for n in 1..=max {
            self.step();
            if pred(self) {
                return Some(n);
            }
        }
        None
    }

    pub fn command(&mut self, c: LoopCommand) {
        self.seq += 1;
        self.tx.send(self.seq, c).unwrap();
    }

    pub fn state(&self) -> LoopState {
        self.ctl.state()
    }

    /// Boots to Ready and starts; asserts both.
    pub fn boot_and_start(&mut self) {
        self.run_until(5000, |h| h.state() == LoopState::Ready)
            .unwrap_or_else(|| {
                panic!(
                    "never Ready: {:?} {:?} {:?}",
                    self.ctl,
                    self.ctl.feedback(),
                    self.rig.side(ergo_can_codec::Side::Right)
                )
            });
        self.command(LoopCommand::Start);
        self.step();
        assert_eq!(self.state(), LoopState::Running);
    }
}
