//! How far the rollers are from their command in normal use: the margin the default
//! following-error window (0.5 rad/s for 50 ms) leaves. Prints the figures.
mod common;
use common::sim::SimHarness;
use ergo_rt_loop::{LoopConfig, LoopState};
use ergo_sim_hw::{PushParams, Scenario};

fn worst(scenario: Scenario, secs: f64) -> (f64, u64) {
    let mut h = SimHarness::new(LoopConfig::default(), scenario, "", 16);
    h.boot_and_start();
    let mut prev = h.ctl.last_sample().command_rad_s;
    let (mut w, mut run, mut longest) = (0.0f64, 0u64, 0u64);
    for _ in 0..(secs * 2000.0) as u64 {
        h.step();
        let s = *h.ctl.last_sample();
        assert_eq!(
            h.state(),
            LoopState::Running,
            "faults {:?} at {:?}",
            ergo_rt_loop::fault::names(h.ctl.fault_flags()).collect::<Vec<_>>(),
            (h.sim.speeds(), s.command_rad_s, s.wheel_speed_rad_s)
        );
        let e = (0..2)
            .map(|i| (s.wheel_speed_rad_s[i] - prev[i]).abs())
            .fold(0.0, f64::max);
        w = w.max(e);
        run = if e > 0.25 { run + 1 } else { 0 };
        longest = longest.max(run);
        prev = s.command_rad_s;
    }
    (w, longest)
}

#[test]
fn normal_use_stays_well_inside_the_following_window() {
    let hard = Scenario::SyncPush(PushParams {
        start_s: 0.0,
        peak_nm: 40.0,
        max_peak_nm: 40.0,
        target_speed_m_s: 2.5,
        ..PushParams::default()
    });
    for (name, sc) in [
        ("sync-push", Scenario::parse("sync-push", false).unwrap()),
        ("hard pushes (40 N·m) to 2.5 m/s", hard),
        ("fig3-path", Scenario::parse("fig3-path", false).unwrap()),
    ] {
        let (w, longest) = worst(sc, 20.0);
        println!("{name}: worst |measured - commanded| {w:.3} rad/s; longest run above 0.25 rad/s {longest} cycles");
        assert!(w < 0.25, "{name}: {w}");
    }
}
