//! `ergod` in a world, on its built-in simulator: the README's
//! `ergod --config config/demo.toml --world config/worlds/ramp-and-cross-slope.toml`
//! runs the demo on the course; `--world` with a `[world]` section is refused; the
//! runtime world and moment inputs reach the loop over iceoryx2, are refused out of
//! limits and time out when their sender goes silent. The simulator runs in lock-step
//! with the loop (simulated time): assertions are on cycles and values, the timeouts
//! below only keep a broken daemon from hanging the run.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

use ergo_ipc as ipc;
use ergo_telemetry::inputs::world_flags;
use ergo_telemetry::{MomentInput, WorldInput};

mod common;

use common::*;

/// The runtime input services of one test's daemon.
struct Names {
    telemetry: String,
    world: String,
    moment: String,
}

/// The demo configuration with an `[inputs]` section naming its own services, and
/// `extra` keys in it.
fn world_config(tag: &str, extra: &str) -> (PathBuf, Names) {
    let base = services(tag).base;
    let (world, moment) = (format!("{base}/world"), format!("{base}/moment"));
    let (path, svc) = config(tag, |text| {
        format!(
            "{text}[inputs]\nworld_service = \"{world}\"\nmoment_service = \"{moment}\"\n{extra}"
        )
    });
    let names = Names {
        telemetry: svc.telemetry,
        world,
        moment,
    };
    (path, names)
}

/// `ergod --config CFG [--world FILE]`.
fn start(cfg: &Path, world: Option<&Path>) -> Daemon {
    let mut args = vec![OsStr::new("--config"), cfg.as_os_str()];
    if let Some(w) = world {
        args.push(OsStr::new("--world"));
        args.push(w.as_os_str());
    }
    Daemon::start(&args, cfg.with_extension("log"))
}

#[test]
fn the_demo_runs_on_the_ramp_and_cross_slope_course() {
    let (cfg, names) = world_config("course", "");
    let world = repo().join("config/worlds/ramp-and-cross-slope.toml");
    let mut d = start(&cfg, Some(&world));
    let mut t = Telemetry::open(&d, &names.telemetry);
    let s = t.sample_until(&d, "Running on the course", |s| {
        running(s) && s.world_source == 1
    });
    assert_eq!(s.grade_pct, 0.0, "the approach is level");
    // The scripted user pushes along the 3 m level approach onto the 8.33 % ramp.
    let on_ramp = t.sample_until(&d, "the ramp's grade", |s| {
        running(s) && s.path_distance_m > 3.5 && s.grade_pct > 8.0
    });
    assert!(on_ramp.grade_pct < 8.34, "{}", on_ramp.grade_pct);
    assert_eq!(on_ramp.fault_flags, 0);
    assert_eq!(on_ramp.world_source, 1);
    assert_eq!(on_ramp.total_mass_kg, 99.0);
    // The user's own Froll (14 N) on the ramp: F·n, n = 1/√(1 + γ²).
    let n = 1.0 / (1.0 + (on_ramp.grade_pct / 100.0).powi(2)).sqrt();
    assert!((on_ramp.rolling_resistance_n[0] - 14.0 * n).abs() < 1e-6);
    let rc = d.stop();
    let log = d.log();
    assert_eq!(rc, 0, "{log}");
    assert!(log.contains("ramp-and-cross-slope.toml"), "{log}");
    assert!(
        log.contains("loop_allocations_after_first_cycle=0"),
        "{log}"
    );
}

#[test]
fn a_world_file_and_a_world_section_together_are_refused_with_exit_2() {
    let (cfg, _) = world_config("both", "[world]\ngrade_pct = 2.0\n");
    let world = repo().join("config/worlds/ramp-and-cross-slope.toml");
    let out = Command::new(ERGOD)
        .arg("--config")
        .arg(&cfg)
        .arg("--world")
        .arg(&world)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let line = std::fs::read_to_string(&cfg)
        .unwrap()
        .lines()
        .position(|l| l == "[world]")
        .unwrap()
        + 1;
    assert!(
        err.contains(&format!("user.toml:{line}")) && err.contains("--world"),
        "{err}"
    );
}

#[test]
fn runtime_inputs_reach_the_loop_are_refused_out_of_limits_and_time_out() {
    let (cfg, names) = world_config("inputs", "max_external_moment_nm = 3.0\ntimeout_ms = 200\n");
    let mut d = start(&cfg, None);
    let mut t = Telemetry::open(&d, &names.telemetry);
    t.sample_until(&d, "Running", running);
    let dir = ipc::RuntimeDir::for_tools().unwrap();
    let world: ipc::InputPublisher<WorldInput> =
        ipc::InputPublisher::open(&dir, "wit-world", &names.world).unwrap();
    let moment: ipc::InputPublisher<MomentInput> =
        ipc::InputPublisher::open(&dir, "wit-moment", &names.moment).unwrap();
    let ramp = WorldInput {
        flags: world_flags::MASS | world_flags::SURFACE,
        grade_pct: 4.0,
        cross_slope_pct: -1.5,
        rolling_resistance_coefficient: [0.02, 0.025],
        mass_kg: 110.0,
        ..WorldInput::LEVEL
    };
    // Refused: a mass below the haptic stability limit, a moment beyond ±3 N·m.
    let light = WorldInput {
        mass_kg: 12.0,
        ..ramp
    };
    world.send(&light).unwrap();
    moment.send(&MomentInput::new([3.5, 0.0])).unwrap();
    let s = t.sample_until(&d, "two refusals", |s| s.inputs_refused == 2);
    assert_eq!(s.total_mass_kg, 99.0, "the refused mass was applied");
    assert_eq!(s.external_moment_nm, [0.0, 0.0]);
    assert_ne!(s.world_source, 2);
    // Accepted: sent every few ms, live in the loop.
    let mut n = 0;
    let live = t.sample_until(&d, "the live world input", |s| {
        n += 1;
        if n % 4 == 1 {
            world.send(&ramp).unwrap();
            moment.send(&MomentInput::new([1.5, -1.0])).unwrap();
        }
        s.world_source == 2 && s.external_moment_nm == [1.5, -1.0]
    });
    assert!((live.grade_pct - 4.0).abs() < 1e-9);
    assert!((live.cross_slope_pct + 1.5).abs() < 1e-9);
    assert_eq!(live.total_mass_kg, 110.0);
    assert_eq!(live.inputs_refused, 2);
    // Silent: after 200 ms of loop time the configured world (level) and zero moment.
    let silent = t.sample_until(&d, "the timeout", |s| s.world_source == 3);
    assert!(silent.cycle > live.cycle, "{} {}", silent.cycle, live.cycle);
    assert_eq!(silent.grade_pct, 0.0);
    assert_eq!(silent.total_mass_kg, 99.0);
    let s = t.sample_until(&d, "zero moment", |s| s.external_moment_nm == [0.0, 0.0]);
    assert_eq!(s.world_source, 3);
    let rc = d.stop();
    let log = d.log();
    assert_eq!(rc, 0, "{log}");
    assert!(log.contains("runtime input refused"), "{log}");
    assert!(log.contains("inputs_refused=2"), "{log}");
}
