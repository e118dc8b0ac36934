//! The loop in lockstep with the `ergo-sim-hw` mock ergometer (in-process transport,
//! simulated time), assembled by the one rig builder (`ergo_rig::project_simulator`,
//! as ergod and `ergo bench loop` do).

use ergo_can_codec::busload::BusTiming;
use ergo_drivers::InProcEndpoint;
use ergo_rt_loop::{
    command_queue, CommandMonitor, CommandSender, ControlLoop, LoopCommand, LoopConfig, LoopState,
    ProjectIo, RingSink,
};
use ergo_sim_hw::{Ergometer, FaultScript, PushParams, Scenario};

/// Synchronous pushes from the start of the scripted user's time: the rig builder
/// keeps the user's hands off until the loop has configured and calibrated
/// (`ergo_rig::USER_SETTLE_S` + the calibration window: 1.5 s by default).
pub fn late_sync_push() -> Scenario {
    Scenario::SyncPush(PushParams {
        start_s: 0.0,
        ..PushParams::default()
    })
}

pub struct SimHarness {
    pub ctl: ControlLoop<ProjectIo<InProcEndpoint>, RingSink>,
    pub sim: Ergometer<InProcEndpoint>,
    pub tx: CommandSender,
    pub k: u64,
    /// Every cycle's command is checked against the loop's limits.
    pub monitor: CommandMonitor,
    seq: u64,
}

impl SimHarness {
    pub fn new(cfg: LoopConfig, scenario: Scenario, faults: &str, ring: usize) -> Self {
        let script = FaultScript::parse(faults).expect("fault script");
        let (host, sim) = ergo_rig::project_simulator(
            &cfg,
            super::geometry(),
            false,
            BusTiming::CLASSIC_1M,
            scenario,
            &script,
        )
        .expect("sim config");
        let (tx, rx) = command_queue(8);
        let monitor = CommandMonitor::new(&cfg);
        let ctl = ControlLoop::over_can(cfg, super::model(), host, RingSink::new(ring), rx)
            .expect("loop config");
        SimHarness {
            ctl,
            sim,
            tx,
            k: 0,
            monitor,
            seq: 0,
        }
    }

    pub fn step(&mut self) {
        let p = self.ctl.period_ns();
        self.ctl.cycle(self.k * p);
        assert!(
            self.monitor.check(self.ctl.last_sample()),
            "unsafe command: {:?}",
            self.monitor.first_unsafe()
        );
        self.sim.step_ns(p);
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
        self.run_until(4000, |h| h.state() == LoopState::Ready)
            .unwrap_or_else(|| panic!("never Ready: {:?} {:?}", self.ctl, self.sim));
        self.command(LoopCommand::Start);
        self.step();
        assert_eq!(self.state(), LoopState::Running);
    }
}
