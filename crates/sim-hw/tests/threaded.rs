//! The daemon's way of embedding the simulator in its own thread: real-time pacing
//! over the in-process transport, stopped by a flag. Asserts counts only (frames per
//! simulated second), never wall-clock timing.

use ergo_drivers::{pair, CanTransport, Received};
use ergo_sim_hw::realtime::{self, PacingOptions};
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[test]
fn runs_in_its_own_thread_for_a_simulated_duration_and_stops_on_the_flag() {
    let (mut host, sim_end) = pair(4096);
    let mut sim = Ergometer::new(
        ErgometerConfig::default(),
        Scenario::parse("sync-push", false).unwrap(),
        &FaultScript::new(),
        sim_end,
    )
    .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let th = std::thread::spawn(move || {
        let mut opts = PacingOptions::for_rate(1000.0);
        opts.duration_s = Some(0.2);
        let st = realtime::run(&mut sim, &opts, &s2, |_, _| {});
        (sim, st)
    });
    let (sim, st) = th.join().unwrap();
    assert_eq!(st.periods, 200);
    assert!((sim.time_s() - 0.2).abs() < 1e-9);
    let mut status = 0;
    while let Ok(Some(Received::Frame { frame, .. })) = host.try_recv() {
        if frame.id == 0x181 || frame.id == 0x182 {
            status += 1;
        }
    }
    // 200 periods × 2 sides, minus the last pair still on the (modelled) bus.
    assert!((396..=400).contains(&status), "{status}");

    // Stop flag: a run without a duration ends when the flag is set.
    let (_h, s) = pair(16);
    let mut sim = Ergometer::new(
        ErgometerConfig::default(),
        Scenario::Idle,
        &FaultScript::new(),
        s,
    )
    .unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let f2 = flag.clone();
    let th = std::thread::spawn(move || {
        realtime::run(&mut sim, &PacingOptions::for_rate(1000.0), &f2, |_, _| {})
    });
    std::thread::sleep(std::time::Duration::from_millis(20));
    flag.store(true, Ordering::Relaxed);
    let st = th.join().unwrap();
    assert!(st.periods > 0);
    let _ = stop;
}
