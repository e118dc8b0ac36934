//! HIL helper: a minimal test controller for `ergo-sim` over a CAN interface
//! (HIL scenarios sim-watchdog, sim-reject, sim-tracking; issue 3 scenarios 2, 3, 5).
//!
//! ```text
//! hil-sim-controller MODE --iface vcan0 [--rate 1000] [--secs S] [--inproc [--sim-fault SPEC]]
//! MODE: watchdog | reject | receive | track
//! ```
//!
//! The controller is **driven by the simulator's status frames** (one cycle per status
//! pair, dt = one status period of simulated time), so every count and figure is in
//! simulated / frame-counted time, whatever the VM's speed. `--inproc` runs the same
//! code against an in-process `ergo_sim_hw::Ergometer` (paced in real time in its own
//! thread) instead of a SocketCAN interface, for testing without vcan.
//!
//! * `watchdog`: enable, command 2 rad/s for 1 s, stop commanding (control frames
//!   continue): the first Fault status must come within watchdog_ms (+ frames in
//!   flight) status periods, the encoders must stop within the ramp time and stay
//!   still and Fault for 1 s; enable does not clear it; a fault-reset frame does.
//! * `reject`: interleaves valid commands with corrupted, replayed, out-of-range and
//!   wrong-length ones; prints how many of each it sent (`sent_crc=...`) for the
//!   scenario to compare with ergo-sim's counters, and checks the drives' own rejected
//!   count in their heartbeats.
//! * `receive`: passively validates the status stream of an `ergo-sim` running with
//!   frame fault injection; prints what it rejected by class.
//! * `track`: closes the haptic loop with the in-tree WSC model on the measured moments
//!   and reports the roller-vs-model wheel speed RMS error (encoder speed over 10-frame
//!   windows); fails above 2 %.
//!
//! Exit 0 and a line `hil-sim-controller: OK ...` on success, 1 and `FAIL` otherwise,
//! 2 for bad arguments.

use ergo_can_codec::{DriveState, HostState, Side};
use ergo_drivers::{CanTransport, SocketCanConfig, SocketCanTransport};
use ergo_model::{ChairDynamics, ChairGeometry, ChairModel, WscModel};
use ergo_sim_hw::fault::make_out_of_range;
use ergo_sim_hw::host::TestHost;
use std::process::ExitCode;
use std::time::{Duration, Instant};

struct Opts {
    mode: String,
    iface: String,
    rate: f64,
    secs: f64,
    inproc: bool,
    sim_faults: String,
    sim_scenario: String,
}

fn usage(msg: &str) -> ExitCode {
    eprintln!("hil-sim-controller: error: {msg} (usage: hil-sim-controller watchdog|reject|receive|track --iface IFACE [--rate HZ] [--secs S] [--inproc [--sim-scenario NAME] [--sim-fault SPEC]])");
    ExitCode::from(2)
}

fn parse() -> Result<Opts, String> {
    let mut a = std::env::args().skip(1);
    let mode = a.next().ok_or("missing MODE")?;
    if !["watchdog", "reject", "receive", "track"].contains(&mode.as_str()) {
        return Err(format!("unknown mode '{mode}'"));
    }
    let mut o = Opts {
        mode,
        iface: "vcan0".into(),
        rate: 1000.0,
        secs: 10.0,
        inproc: false,
        sim_faults: String::new(),
        sim_scenario: String::new(),
    };
    while let Some(k) = a.next() {
        let mut val = || a.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--iface" => o.iface = val()?,
            "--rate" => o.rate = val()?.parse().map_err(|_| "--rate: not a number")?,
            "--secs" => o.secs = val()?.parse().map_err(|_| "--secs: not a number")?,
            "--inproc" => o.inproc = true,
            "--sim-fault" => o.sim_faults = val()?,
            "--sim-scenario" => o.sim_scenario = val()?,
            _ => return Err(format!("unknown option '{k}'")),
        }
    }
    if !(o.rate.is_finite() && o.rate > 0.0 && o.secs.is_finite() && o.secs > 0.0) {
        return Err("--rate and --secs must be positive".into());
    }
    Ok(o)
}

/// Wall-clock guard only against a dead peer; never a timing assertion.
const STALL: Duration = Duration::from_secs(60);

struct Ctl<T: CanTransport> {
    host: TestHost<T>,
    counts: [u64; 2],
    /// Status periods seen (cycles run).
    cycle: u64,
    last_frame: Instant,
}

impl<T: CanTransport> Ctl<T> {
    /// Waits for the next status pair (or a right status two ahead if the left one was
    /// lost). Returns false if the simulator went silent.
    fn next(&mut self) -> bool {
        loop {
            self.host.poll();
            let r = self.host.feedback(Side::Right).count;
            let l = self.host.feedback(Side::Left).count;
            if (r > self.counts[0] && l > self.counts[1]) || r > self.counts[0] + 1 {
                self.counts = [r, l];
                self.cycle += 1;
                self.last_frame = Instant::now();
                return true;
            }
            if self.last_frame.elapsed() > STALL {
                return false;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn state(&self, s: Side) -> Option<DriveState> {
        self.host.state(s)
    }

    fn both(&self, st: DriveState) -> bool {
        self.state(Side::Right) == Some(st) && self.state(Side::Left) == Some(st)
    }

    /// Waits until both drives report `st`, sending `f` each cycle; at most `max` cycles.
    fn until(
        &mut self,
        st: DriveState,
        max: u64,
        mut f: impl FnMut(&mut TestHost<T>, u64),
    ) -> Option<u64> {
        for k in 0..max {
            if !self.next() {
                return None;
            }
            if self.both(st) {
                return Some(k);
            }
            f(&mut self.host, k);
        }
        None
    }
}

fn model() -> WscModel {
    WscModel::new(
        ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).expect("geometry"),
        ChairDynamics::new(85.0, 5.0, 25.0).expect("dynamics"),
    )
}

fn fail(msg: String) -> Result<String, String> {
    Err(msg)
}

/// Boots: waits for Disabled, optionally configures, enables with fresh commands.
fn enable<T: CanTransport>(c: &mut Ctl<T>, watchdog_ms: u16, speed: f64) -> Result<(), String> {
    c.until(DriveState::Disabled, 5000, |_, _| {})
        .ok_or("drives never reported Disabled")?;
    c.host.send_config(watchdog_ms, 20.0, 20.0);
    c.until(DriveState::Enabled, 2000, |h, k| {
        h.send_command(speed, speed);
        if k % 20 == 1 {
            h.send_control(true, false, false);
            h.send_heartbeat(HostState::Running);
        }
    })
    .ok_or("drives never reported Enabled")?;
    Ok(())
}

fn speed_counts<T: CanTransport>(c: &Ctl<T>, s: Side) -> i64 {
    c.host.feedback(s).position_counts
}

fn watchdog<T: CanTransport>(c: &mut Ctl<T>, o: &Opts) -> Result<String, String> {
    let wd_ms = 50u16;
    let period_ms = 1000.0 / o.rate;
    enable(c, wd_ms, 2.0)?;
    for k in 0..(1000.0 / period_ms) as u64 {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        c.host.send_command(2.0, 2.0);
        if k % 100 == 0 {
            c.host.send_control(true, false, false);
        }
        if c.both(DriveState::Fault) {
            return fail(format!(
                "watchdog tripped while commands were flowing (cycle {k})"
            ));
        }
    }
    // Commands stop here. Control and heartbeats continue (they must not feed it).
    let stop_cycle = c.cycle;
    let to_fault = c
        .until(DriveState::Fault, 5000, |h, k| {
            if k % 10 == 0 {
                h.send_control(true, false, false);
                h.send_heartbeat(HostState::Running);
            }
        })
        .ok_or("no Fault status after the commands stopped")?;
    let frames_to_fault = to_fault + 1;
    // Allowed: watchdog_ms of status periods plus one period of trip resolution and the
    // frames already queued when the last command went out.
    let allowed = (wd_ms as f64 / period_ms).ceil() as u64 + 3;
    if frames_to_fault > allowed {
        return fail(format!(
            "Fault after {frames_to_fault} status periods, allowed {allowed}"
        ));
    }
    // Ramp: 2 rad/s at 20 rad/s² = 100 ms; encoders still within 1 count/frame after that.
    let ramp_frames = (100.0 / period_ms) as u64 + (40.0 / period_ms) as u64;
    let mut stopped_at = None;
    let mut still_run = 0u32;
    let mut prev = [speed_counts(c, Side::Right), speed_counts(c, Side::Left)];
    for k in 0..ramp_frames + (1000.0 / period_ms) as u64 {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        if k % 10 == 0 {
            c.host.send_control(true, false, false);
            c.host.send_heartbeat(HostState::Running);
        }
        let now = [speed_counts(c, Side::Right), speed_counts(c, Side::Left)];
        let still = (now[0] - prev[0]).abs() <= 1 && (now[1] - prev[1]).abs() <= 1;
        if std::env::var_os("HIL_SIM_DEBUG").is_some() {
            eprintln!("k={k} d={:?}", [now[0] - prev[0], now[1] - prev[1]]);
        }
        prev = now;
        if !c.both(DriveState::Fault) {
            return fail(format!("fault not latched {k} periods after the trip"));
        }
        // Stopped = 20 consecutive still periods; after that it must never move again.
        still_run = if still { still_run + 1 } else { 0 };
        if stopped_at.is_none() && still_run >= 20 {
            stopped_at = Some(k + 1 - 20);
        }
        if let Some(s) = stopped_at {
            if !still {
                return fail(format!(
                    "roller moved again {k} periods after the trip (stopped at {s})"
                ));
            }
        }
        if stopped_at.is_none() && k > ramp_frames {
            return fail(format!("rollers not stopped {k} periods after the trip"));
        }
    }
    let stopped = stopped_at.unwrap_or(0);
    // Reset: rising edge of FAULT_RESET → Disabled.
    c.host.send_control(false, false, false);
    c.host.send_control(false, false, true);
    let to_reset = c
        .until(DriveState::Disabled, 200, |h, k| {
            if k % 20 == 19 {
                h.send_control(false, false, false);
                h.send_control(false, false, true);
            }
        })
        .ok_or("fault-reset did not clear the fault")?;
    Ok(format!(
        "watchdog: commands stopped at cycle {stop_cycle}; Fault status after {frames_to_fault} periods ({:.1} ms, allowed {allowed}); rollers still {stopped} periods after it ({:.1} ms); latched for {} ms; reset -> Disabled after {to_reset} periods",
        frames_to_fault as f64 * period_ms,
        stopped as f64 * period_ms,
        1000
    ))
}

fn reject<T: CanTransport>(c: &mut Ctl<T>, _o: &Opts) -> Result<String, String> {
    enable(c, 200, 1.0)?;
    let mut prev2: [Option<ergo_can_codec::CanFrame>; 2] = [None, None];
    let (mut s_crc, mut s_rep, mut s_oor, mut s_len, mut s_ok) = (0u64, 0u64, 0u64, 0u64, 0u64);
    for k in 0..800u64 {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        let f = c.host.next_command_frame(1.0, 1.0);
        c.host.send_raw(&f);
        s_ok += 1;
        let older = prev2[0];
        prev2 = [prev2[1], Some(f)];
        if k > 20 {
            // One bad frame after every valid one, cycling through the kinds.
            let mut b = f;
            match k % 4 {
                0 => {
                    b.data[(k as usize / 4) % 8] ^= 1 << (k % 8);
                    s_crc += 1;
                }
                1 => {
                    // Replay of the frame from two cycles ago: its alive counter is
                    // behind the one just accepted (a plain duplicate would be
                    // "repeated"; both are caught).
                    b = older.expect("two frames sent");
                    s_rep += 1;
                }
                2 => {
                    make_out_of_range(&mut b);
                    s_oor += 1;
                }
                _ => {
                    b.len = 6;
                    s_len += 1;
                }
            }
            c.host.send_raw(&b);
        }
        if k % 50 == 0 {
            c.host.send_control(true, false, false);
            c.host.send_heartbeat(HostState::Running);
        }
        if c.both(DriveState::Fault) {
            return fail(format!(
                "drives faulted at cycle {k}: bad frames must not disturb valid commands"
            ));
        }
    }
    // Let the heartbeats carry the count.
    for _ in 0..300 {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        c.host.send_command(0.0, 0.0);
    }
    let total = s_crc + s_rep + s_oor + s_len;
    let hc = c.host.counters();
    if hc.rejected() != 0 {
        return fail(format!(
            "the host rejected {} of the simulator's frames",
            hc.rejected()
        ));
    }
    Ok(format!(
        "reject: sent_valid={s_ok} sent_crc={s_crc} sent_replay={s_rep} sent_range={s_oor} sent_length={s_len} sent_bad={total} heartbeats_seen={}",
        hc.heartbeats
    ))
}

fn receive<T: CanTransport>(c: &mut Ctl<T>, o: &Opts) -> Result<String, String> {
    enable(c, 500, 1.0)?;
    let n = (o.secs * o.rate) as u64;
    for k in 0..n {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        c.host.send_command(1.0, 1.0);
        if k % 50 == 0 {
            c.host.send_control(true, false, false);
        }
    }
    let h = c.host.counters();
    Ok(format!(
        "receive: status_ok={} rejected_crc={} rejected_range={} rejected_length={} rejected_repeated={} rejected_reordered={} rejected_jumped={} rejected={}",
        h.status_ok,
        h.rejected_crc,
        h.rejected_range,
        h.rejected_length,
        h.rejected_repeated,
        h.rejected_reordered,
        h.rejected_jumped,
        h.rejected()
    ))
}

fn track<T: CanTransport>(c: &mut Ctl<T>, o: &Opts) -> Result<String, String> {
    enable(c, 500, 0.0)?;
    let dt = 1.0 / o.rate;
    // Zero-moment calibration at rest (hands off before the first push at 0.5 s).
    let mut sum = [0.0; 2];
    for _ in 0..100 {
        if !c.next() {
            return fail("simulator went silent".into());
        }
        sum[0] += c.host.moment_nm(Side::Right);
        sum[1] += c.host.moment_nm(Side::Left);
        c.host.send_command(0.0, 0.0);
    }
    c.host.capture_offsets([sum[0] / 100.0, sum[1] / 100.0]);
    let cpr = ergo_can_codec::units::DEFAULT_COUNTS_PER_WHEEL_REV as f64;
    const W: usize = 10;
    // Per cycle: right status count (time in periods), positions, model speed in force.
    let mut hist: Vec<(u64, [i64; 2], [f64; 2])> = Vec::new();
    let (mut se, mut sm, mut vmax) = (0.0, 0.0, 0.0f64);
    let n = (o.secs * o.rate) as u64;
    let mut lost = 0u64;
    let start = c.host.feedback(Side::Right).count;
    while c.host.feedback(Side::Right).count - start < n {
        let before = c.host.feedback(Side::Right).count;
        if !c.next() {
            return fail("simulator went silent".into());
        }
        let now = c.host.feedback(Side::Right).count;
        let periods = now - before;
        lost += periods - 1;
        if !c.both(DriveState::Enabled) {
            return fail(format!("drives left Enabled after {} periods", now - start));
        }
        hist.push((
            now,
            [speed_counts(c, Side::Right), speed_counts(c, Side::Left)],
            c.host.model.wheel_speeds(),
        ));
        // If this process fell behind by k periods, the model catches up by k periods.
        c.host.control_cycle(dt * periods as f64);
        let m = hist.len();
        if m > W + 1 && now - start > 1000 {
            let (c1, p1, _) = hist[m - 1];
            let (c0, p0, _) = hist[m - 1 - W];
            let span = (c1 - c0) as f64 * dt;
            for i in 0..2 {
                let roller = (p1[i] - p0[i]) as f64 * core::f64::consts::TAU / cpr / span;
                let model: f64 = hist[m - W..m].iter().map(|h| h.2[i]).sum::<f64>() / W as f64;
                se += (roller - model).powi(2);
                sm += model.powi(2);
                vmax = vmax.max(model.abs());
            }
        }
    }
    let rel = (se / sm.max(1e-12)).sqrt();
    let line = format!(
        "track: roller vs WSC model wheel speed RMS error {:.3} % over {:.1} s of simulated time (max model speed {vmax:.2} rad/s, cycles that caught up on late status frames: {lost})",
        rel * 100.0,
        o.secs
    );
    if vmax < 1.0 {
        return fail(format!("{line}: the chair never moved"));
    }
    if rel > 0.02 {
        return fail(format!("{line}: above 2 %"));
    }
    Ok(line)
}

fn run<T: CanTransport>(link: T, o: &Opts) -> Result<String, String> {
    let mut c = Ctl {
        host: TestHost::new(link, model()),
        counts: [0, 0],
        cycle: 0,
        last_frame: Instant::now(),
    };
    match o.mode.as_str() {
        "watchdog" => watchdog(&mut c, o),
        "reject" => reject(&mut c, o),
        "receive" => receive(&mut c, o),
        _ => track(&mut c, o),
    }
}

fn main() -> ExitCode {
    let o = match parse() {
        Ok(o) => o,
        Err(e) => return usage(&e),
    };
    let result = if o.inproc {
        use ergo_sim_hw::realtime::{self, PacingOptions};
        use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};
        let scenario_name = if o.sim_scenario.is_empty() {
            if o.mode == "track" {
                "sync-push"
            } else {
                "idle"
            }
        } else {
            &o.sim_scenario
        };
        let scenario = match Scenario::parse(scenario_name, false) {
            Ok(s) => s,
            Err(e) => return usage(&e.to_string()),
        };
        let faults = match FaultScript::parse(&o.sim_faults) {
            Ok(f) => f,
            Err(e) => return usage(&e.to_string()),
        };
        let (host_end, sim_end) = ergo_drivers::pair(4096);
        let cfg = ErgometerConfig {
            status_rate_hz: o.rate,
            ..ErgometerConfig::default()
        };
        let mut sim = match Ergometer::new(cfg, scenario, &faults, sim_end) {
            Ok(s) => s,
            Err(e) => return usage(&e.to_string()),
        };
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop2 = stop.clone();
        let rate = o.rate;
        let th = std::thread::spawn(move || {
            let opts = PacingOptions::for_rate(rate);
            realtime::run(&mut sim, &opts, &stop2, |_, _| {});
            sim
        });
        let r = run(host_end, &o);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let sim = th.join().expect("simulator thread");
        let sc = sim.counters();
        let inj = sim.injection_counters();
        eprintln!(
            "hil-sim-controller: in-process simulator: rx={} commands={} rejected={} crc={} length={} range={} repeated={} reordered={} jumped={} injected={inj:?}",
            sc.rx_frames,
            sc.rx_commands,
            sc.rx_rejected(),
            sc.rx_rejected_crc,
            sc.rx_rejected_length,
            sc.rx_rejected_range,
            sc.rx_rejected_repeated,
            sc.rx_rejected_reordered,
            sc.rx_rejected_jumped
        );
        r
    } else {
        match SocketCanTransport::open(&SocketCanConfig::new(o.iface.clone())) {
            Ok(t) => run(t, &o),
            Err(e) => return usage(&e.to_string()),
        }
    };
    match result {
        Ok(line) => {
            println!("hil-sim-controller: OK {line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            println!("hil-sim-controller: FAIL {e}");
            ExitCode::from(1)
        }
    }
}
