//! Closed-loop tests in simulated time: a minimal admittance controller runs the WSC
//! model on the measured moments and commands its wheel speeds to the simulator over
//! the in-process transport, in lockstep.

use ergo_can_codec::{DriveState, Side};
use ergo_drivers::{pair, InProcEndpoint};
use ergo_model::{ChairDynamics, ChairGeometry, ChairModel, WscModel};
use ergo_sim_hw::host::TestHost;
use ergo_sim_hw::path::Path;
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};

const RATE_HZ: f64 = 1000.0;

fn geometry() -> ChairGeometry {
    ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap()
}

fn dynamics() -> ChairDynamics {
    ChairDynamics::new(85.0, 5.0, 25.0).unwrap()
}

struct Rig {
    sim: Ergometer<InProcEndpoint>,
    host: TestHost<InProcEndpoint>,
    period_s: f64,
}

fn rig(scenario: Scenario, faults: &str) -> Rig {
    let (host_end, sim_end) = pair(512);
    let period_s = 1.0 / RATE_HZ;
    let cfg = ErgometerConfig {
        status_rate_hz: RATE_HZ,
        // Sample the status 0.5 ms into the period so both frames are on the host's
        // side (after their air time) when its next cycle starts.
        status_phase_ns: 500_000,
        geometry: geometry(),
        ..ErgometerConfig::default()
    };
    let sim = Ergometer::new(cfg, scenario, &FaultScript::parse(faults).unwrap(), sim_end).unwrap();
    let host = TestHost::new(host_end, WscModel::new(geometry(), dynamics()));
    Rig {
        sim,
        host,
        period_s,
    }
}

impl Rig {
    /// Boot, zero-moment calibration at rest, enable (the host holds the model at
    /// rest until enabled).
    fn start(&mut self) {
        let mut sum = [0.0; 2];
        let mut n = 0.0;
        for k in 0..200 {
            self.host.poll();
            if k >= 100 {
                sum[0] += self.host.moment_nm(Side::Right);
                sum[1] += self.host.moment_nm(Side::Left);
                n += 1.0;
            }
            self.host.send_command(0.0, 0.0);
            if k == 20 {
                self.host.send_control(true, false, false);
            }
            self.sim.step(self.period_s);
        }
        self.host.capture_offsets([sum[0] / n, sum[1] / n]);
        assert_eq!(self.host.state(Side::Right), Some(DriveState::Enabled));
        assert_eq!(self.host.state(Side::Left), Some(DriveState::Enabled));
    }

    /// One lockstep cycle: host reads, computes, commands; the simulator advances.
    fn cycle(&mut self) {
        self.host.poll();
        self.host.control_cycle(self.period_s);
        self.sim.step(self.period_s);
    }
}

/// Tracking figures of a closed-loop run: RMS of (roller − model) over RMS of the model
/// wheel speed, both wheels, once the user started pushing. `true_speed` uses the
/// simulator's true roller speed every cycle; `encoder` the speed the host gets from
/// the encoder counts in the status frames (10-cycle windows), as the HIL test does.
struct Tracking {
    true_speed: f64,
    encoder: f64,
    max_model_rad_s: f64,
    mean_model_m_s: f64,
}

fn tracking_of(scenario: Scenario, secs: f64) -> Tracking {
    let mut r = rig(scenario, "");
    r.start();
    let (mut se, mut sm, mut max_speed) = (0.0, 0.0, 0.0f64);
    let (mut ee, mut em) = (0.0, 0.0);
    let mut hist: Vec<([i64; 2], [f64; 2])> = Vec::new();
    let (mut vsum, mut vn) = (0.0, 0.0);
    const W: usize = 10;
    let cpr = ergo_can_codec::units::DEFAULT_COUNTS_PER_WHEEL_REV as f64;
    let n = (secs * RATE_HZ) as usize;
    for k in 0..n {
        r.host.poll();
        hist.push((
            [
                r.host.feedback(Side::Right).position_counts,
                r.host.feedback(Side::Left).position_counts,
            ],
            r.host.model.wheel_speeds(),
        ));
        r.host.control_cycle(r.period_s);
        r.sim.step(r.period_s);
        if k > 500 {
            let roller = r.sim.speeds();
            let model = r.host.model.wheel_speeds();
            for i in 0..2 {
                se += (roller[i] - model[i]).powi(2);
                sm += model[i].powi(2);
                max_speed = max_speed.max(model[i].abs());
            }
            vsum += 0.5 * (model[0] + model[1]) * 0.30;
            vn += 1.0;
            let m = hist.len();
            // Status k reports the roller at the end of period k-1: compare with the
            // model speeds commanded for the W periods it spans.
            for i in 0..2 {
                let enc = (hist[m - 1].0[i] - hist[m - 1 - W].0[i]) as f64 * core::f64::consts::TAU
                    / cpr
                    / (W as f64 * r.period_s);
                let model: f64 =
                    hist[m - 1 - W..m - 1].iter().map(|h| h.1[i]).sum::<f64>() / W as f64;
                ee += (enc - model).powi(2);
                em += model.powi(2);
            }
        }
    }
    Tracking {
        true_speed: (se / sm).sqrt(),
        encoder: (ee / em).sqrt(),
        max_model_rad_s: max_speed,
        mean_model_m_s: vsum / vn,
    }
}

fn tracking(scenario: &str, secs: f64) -> Tracking {
    tracking_of(Scenario::parse(scenario, false).unwrap(), secs)
}

#[test]
fn roller_speed_tracks_the_model_within_2_percent_rms() {
    // (scenario, seconds, minimum peak model wheel speed that shows the user moved it)
    for (name, secs, min_peak) in [
        ("sync-push", 12.0, 3.0),
        ("unilateral-push", 12.0, 1.0),
        ("fig3-path", 20.0, 3.0),
        ("coast-down", 8.0, 2.0),
    ] {
        let t = tracking(name, secs);
        eprintln!(
            "closed-loop tracking, {name} {secs} s at 1 kHz: RMS error roller vs WSC model wheel speed = {:.3} % (true roller speed), {:.3} % (encoder, 10 ms windows); max model speed {:.2} rad/s, mean {:.2} m/s",
            t.true_speed * 100.0,
            t.encoder * 100.0,
            t.max_model_rad_s,
            t.mean_model_m_s
        );
        assert!(
            t.max_model_rad_s > min_peak,
            "{name}: the user got the chair moving"
        );
        assert!(
            t.true_speed < 0.02,
            "{name}: tracking error {:.3} %",
            t.true_speed * 100.0
        );
        assert!(
            t.encoder < 0.02,
            "{name}: encoder tracking error {:.3} %",
            t.encoder * 100.0
        );
    }
}

#[test]
fn real_smartwheel_recording_replayed_in_closed_loop() {
    let f = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/kineticstoolkit/pushrimkinetics_propulsion.csv");
    if !f.exists() {
        eprintln!(
            "SKIPPED: {} absent (shared SmartWheel data not available)",
            f.display()
        );
        return;
    }
    let sc = Scenario::parse(&format!("smartwheel:{}", f.display()), true).unwrap();
    let t = tracking_of(sc, 32.0);
    eprintln!(
        "closed-loop SmartWheel replay (both wheels, 32 s): RMS error {:.3} % (true), {:.3} % (encoder); mean model speed {:.2} m/s",
        t.true_speed * 100.0,
        t.encoder * 100.0,
        t.mean_model_m_s
    );
    assert!(t.true_speed < 0.02 && t.encoder < 0.02);
    // The recorded mean moment (≈ 1.9 N·m per wheel while pushing) is below this
    // chair's rolling resistance (25 N · 0.3 m / 2 per wheel), so the model rolls slower
    // than the subject did (≈ 1.1 m/s); it must still move push by push.
    assert!(t.max_model_rad_s > 1.0, "{}", t.max_model_rad_s);
}

#[test]
fn fig3_path_user_drives_the_model_around_the_course() {
    let mut r = rig(Scenario::parse("fig3-path", false).unwrap(), "");
    r.start();
    let course = Path::fig3();
    // Checkpoints in lap order: end of each straight / apex of each U-turn.
    let checkpoints = [
        (6.0, 0.0),
        (7.0, 1.0),
        (3.0, 2.0),
        (-1.0, 1.0),
        (3.0, 0.0),
        (7.0, -1.0),
        (3.0, -2.0),
        (-1.0, -1.0),
    ];
    let mut next_cp = 0;
    let mut max_off: f64 = 0.0;
    let mut max_user_vs_model: f64 = 0.0;
    let mut t = 0.0;
    let mut finished_at = None;
    while t < 90.0 {
        r.cycle();
        t += r.period_s;
        let p = r.host.model.pose();
        max_off = max_off.max(course.distance_to(p.x_m, p.y_m));
        let felt = r.sim.user().felt_pose();
        max_user_vs_model = max_user_vs_model.max((felt.x_m - p.x_m).hypot(felt.y_m - p.y_m));
        if next_cp < checkpoints.len() {
            let (cx, cy) = checkpoints[next_cp];
            if (p.x_m - cx).hypot(p.y_m - cy) < 0.5 {
                next_cp += 1;
            }
        }
        if finished_at.is_none() {
            if let Some((done, total)) = r.sim.user().path_progress() {
                if done >= total - 0.5 {
                    finished_at = Some(t);
                }
            }
        }
        if finished_at.is_some_and(|f| t > f + 3.0) {
            break;
        }
    }
    let p = r.host.model.pose();
    eprintln!(
        "fig3-path: {next_cp}/8 checkpoints, lap finished at {finished_at:?} s, max distance from the course {max_off:.3} m, \
         felt-vs-model pose {max_user_vs_model:.3} m, end pose ({:.2}, {:.2}, {:.2} rad)",
        p.x_m, p.y_m, p.phi_rad
    );
    assert_eq!(
        next_cp,
        checkpoints.len(),
        "went around every checkpoint in order"
    );
    assert!(finished_at.is_some(), "lap completed");
    assert!(
        max_off < 0.5,
        "stayed within 0.5 m of the course ({max_off:.3} m)"
    );
    // One full lap: net heading change 0 (two left and two right U-turns), back home.
    assert!(p.x_m.hypot(p.y_m) < 1.0, "ends near the start");
    assert!(
        max_user_vs_model < 0.2,
        "the user's felt pose agrees with the model"
    );
}
