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

/// RMS of (roller − model) over RMS of the model wheel speed, both wheels, sampled
/// every cycle once the user started pushing.
fn tracking(scenario: &str, secs: f64) -> (f64, f64) {
    let mut r = rig(Scenario::parse(scenario, false).unwrap(), "");
    r.start();
    let (mut se, mut sm, mut max_speed) = (0.0, 0.0, 0.0f64);
    let n = (secs * RATE_HZ) as usize;
    for k in 0..n {
        r.cycle();
        if k > 500 {
            let roller = r.sim.speeds();
            let model = r.host.model.wheel_speeds();
            for i in 0..2 {
                se += (roller[i] - model[i]).powi(2);
                sm += model[i].powi(2);
                max_speed = max_speed.max(model[i].abs());
            }
        }
    }
    ((se / sm).sqrt(), max_speed)
}

#[test]
fn roller_speed_tracks_the_model_within_2_percent_rms() {
    let (rel, vmax) = tracking("sync-push", 20.0);
    eprintln!(
        "closed-loop tracking, sync-push 20 s at 1 kHz: roller vs WSC model wheel speed RMS error = {:.3} % (max model speed {vmax:.2} rad/s)",
        rel * 100.0
    );
    assert!(vmax > 2.0, "the user got the chair moving ({vmax} rad/s)");
    assert!(rel < 0.02, "tracking error {:.3} %", rel * 100.0);
    let (rel_u, _) = tracking("unilateral-push", 12.0);
    eprintln!(
        "closed-loop tracking, unilateral-push 12 s: {:.3} %",
        rel_u * 100.0
    );
    assert!(
        rel_u < 0.02,
        "unilateral tracking error {:.3} %",
        rel_u * 100.0
    );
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
