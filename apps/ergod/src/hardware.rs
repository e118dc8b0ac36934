//! What the loop talks to, built by the one rig builder ([`ergo_rig::Rig::build`]):
//! SocketCAN, or the built-in simulator of the configured profile on in-process links.
//!
//! The built-in simulator runs on the loop thread in lock-step: after every cycle the
//! runner's hook calls [`CycleSink::after_cycle`], which advances the simulated
//! ergometer by one loop period (outside the measured compute time). The
//! simulator thus sees each velocity command one period after the loop sent it and
//! answers with status frames the loop reads at its next cycle, like a real bus, and
//! simulated time follows loop cycles rather than the wall clock: a late wake-up on a
//! loaded machine never makes the simulated rollers look stale.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use ergo_rt_loop::TelemetrySink;
use ergo_telemetry::{LoopState, TelemetrySample};

use ergo_ipc::TelemetryRelay;

pub use ergo_rig::{AnyIo, Link, Rig, RigError as HardwareError, SimRig, INPROC_CAPACITY};

/// The built-in simulator, stepped one loop period per cycle.
pub struct SimStep {
    sim: SimRig,
    period_ns: u64,
}

impl SimStep {
    /// `sim`, stepped by `period_ns` after every cycle.
    pub fn new(sim: SimRig, period_ns: u64) -> Self {
        SimStep { sim, period_ns }
    }
}

/// The loop's telemetry sink: the relay to the telemetry thread (if telemetry is
/// enabled) and, with the built-in simulator, the lock-step simulator. Lives on the
/// loop thread; allocation-free.
pub struct CycleSink {
    publisher: Option<TelemetryRelay>,
    sim: Option<SimStep>,
    running_seen: Arc<AtomicBool>,
    allocs: Arc<AtomicU64>,
    alloc_base: Option<u64>,
}

impl CycleSink {
    /// A sink; `running_seen` is set the first time a sample says Running;
    /// `allocs` receives the loop thread's allocation count since its first cycle.
    pub fn new(
        publisher: Option<TelemetryRelay>,
        sim: Option<SimStep>,
        running_seen: Arc<AtomicBool>,
        allocs: Arc<AtomicU64>,
    ) -> Self {
        CycleSink {
            publisher,
            sim,
            running_seen,
            allocs,
            alloc_base: None,
        }
    }

    /// Called by the runner after every cycle: steps the built-in simulator by one
    /// period and records the loop thread's allocations since its first cycle.
    pub fn after_cycle(&mut self) {
        if let Some(s) = &mut self.sim {
            s.sim.step_ns(s.period_ns);
        }
        let now = ergo_rt_loop::alloc_count::thread_allocations();
        match self.alloc_base {
            None => self.alloc_base = Some(now),
            Some(b) => self.allocs.store(now - b, Ordering::Relaxed),
        }
    }

    /// Lets `ns` pass after the loop ended: steps the built-in simulator, or sleeps.
    pub fn wait_ns(&mut self, ns: u64) {
        match &mut self.sim {
            Some(s) => s.sim.step_ns(ns),
            None => std::thread::sleep(std::time::Duration::from_nanos(ns)),
        }
    }

    /// The simulator, if any.
    pub fn sim(&self) -> Option<&SimRig> {
        self.sim.as_ref().map(|s| &s.sim)
    }
}

impl TelemetrySink for CycleSink {
    fn publish(&mut self, sample: &TelemetrySample) {
        if let Some(p) = &mut self.publisher {
            p.publish(sample);
        }
        if sample.state == LoopState::Running.code() && !self.running_seen.load(Ordering::Relaxed) {
            self.running_seen.store(true, Ordering::Relaxed);
        }
    }
}
