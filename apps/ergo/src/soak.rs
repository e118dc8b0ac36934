//! `ergo soak`: the loop at 2 kHz on the built-in simulator with a seeded random
//! schedule of every injectable hazard, for a long time; per hazard: how often it was
//! injected, detected, missed, the worst detection time against its bound, and overall
//! the unsafe commands (must be 0) and recorder losses. Exit 1 if anything broke a
//! promise; the figures of a long run are in docs/safety.md.

mod driver;
mod faults;
mod run;

use std::time::Duration;

use ergo_model::{AnyModel, ChairDynamics, ChairGeometry, ModelKind};
use ergo_rt_loop::rt::RtConfig;
use ergo_rt_loop::{fault, LoopConfig};
use ergo_sim_hw::{PushParams, Scenario};

use crate::bounds;
use crate::cli_error::CliError;
use driver::Driver;
use faults::FaultKind;
use run::{RunFigures, Setup};

/// Arguments.
#[derive(clap::Args)]
pub struct Args {
    /// How long: `90s`, `30m`, `1h` (1 s to 24 h). Wall time on the real-time loop;
    /// with `--fast`, simulated time.
    #[arg(long, default_value = "60s")]
    duration: String,
    /// Seed of the hazard schedule (the same seed gives the same schedule).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run in simulated time as fast as the machine allows, on one thread (no
    /// real-time thread, no relay between threads).
    #[arg(long)]
    fast: bool,
    /// Machine-readable output (one JSON object on stdout).
    #[arg(long)]
    json: bool,
}

/// `90s`, `30m`, `1h`, `500ms` → seconds.
fn parse_duration(s: &str) -> Option<f64> {
    let (num, scale) = if let Some(v) = s.strip_suffix("ms") {
        (v, 1e-3)
    } else if let Some(v) = s.strip_suffix('s') {
        (v, 1.0)
    } else if let Some(v) = s.strip_suffix('m') {
        (v, 60.0)
    } else if let Some(v) = s.strip_suffix('h') {
        (v, 3600.0)
    } else {
        (s, 1.0)
    };
    num.trim().parse::<f64>().ok().map(|v| v * scale)
}

fn setup(seed: u64) -> Setup {
    let cfg = LoopConfig {
        calibration_s: 0.2,
        // The daemon's supervision, played by the soak's operator.
        supervisor_timeout_s: Some(0.2),
        safety: ergo_rt_loop::SafetyLimits {
            // A shared, non-RT development machine misses deadlines; a soak is about
            // the detections, so the loosest budget the loop accepts.
            max_missed_deadlines_per_s: 2000,
            quick_stop_decel_rad_s2: 60.0,
            moment_zero_reference_nm: [0.20, -0.15],
            ..Default::default()
        },
        ..LoopConfig::default()
    };
    let geom = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).expect("valid geometry");
    let dynamics = ChairDynamics::new(99.0, 7.05, 14.0).expect("valid dynamics");
    Setup {
        cfg,
        model: AnyModel::new(ModelKind::Wsc, geom, dynamics),
        // The user pushes from the end of the rig's settling (ergo-rig delays it).
        scenario: Scenario::SyncPush(PushParams {
            start_s: 0.0,
            target_speed_m_s: 1.5,
            ..PushParams::default()
        }),
        seed,
    }
}

/// Runs the subcommand.
pub fn run(a: Args) -> Result<(), CliError> {
    let secs = parse_duration(&a.duration).ok_or_else(|| {
        CliError::usage(format!(
            "--duration {:?}: not a duration (e.g. 90s, 30m, 1h)",
            a.duration
        ))
    })?;
    let secs = bounds::f64_in("--duration", secs, 1.0, 86_400.0, "s")?;
    let s = setup(a.seed);
    let (driver, figures) = if a.fast {
        let cycles = (secs * s.cfg.rate_hz as f64) as u64;
        run::fast(&s, cycles).map_err(CliError::failure)?
    } else {
        let rt_cfg = RtConfig {
            allow_non_rt: true,
            ..RtConfig::default()
        };
        run::realtime(&s, Duration::from_secs_f64(secs), rt_cfg).map_err(CliError::failure)?
    };
    let verdict = verdict(&driver, &figures);
    if a.json {
        println!("{}", json(&driver, &figures, &a, &verdict));
    } else {
        print!("{}", text(&driver, &figures, &a, &verdict));
    }
    if verdict.is_empty() {
        Ok(())
    } else {
        Err(CliError::failure(format!("soak: {}", verdict.join("; "))))
    }
}

/// What broke a promise (empty: nothing).
fn verdict(d: &Driver, f: &RunFigures) -> Vec<String> {
    let mut v = Vec::new();
    if d.unsafe_commands() > 0 {
        v.push(format!(
            "{} unsafe commands (first {:?})",
            d.unsafe_commands(),
            d.first_unsafe()
        ));
    }
    for (k, t) in &d.tallies {
        if t.missed > 0 {
            v.push(format!("{}: {} not detected", k.name(), t.missed));
        }
        if t.unexpected > 0 {
            v.push(format!(
                "{}: {} unexpected faults ({})",
                k.name(),
                t.unexpected,
                fault::names(t.unexpected_bits)
                    .collect::<Vec<_>>()
                    .join(",")
            ));
        }
        if t.worst_ms > k.bound_ms() {
            v.push(format!(
                "{}: detected after {:.1} ms, bound {} ms",
                k.name(),
                t.worst_ms,
                k.bound_ms()
            ));
        }
    }
    let losses = d.recorder_losses + f.relay_dropped;
    if losses > 0 {
        v.push(format!("{losses} telemetry samples lost"));
    }
    if d.spurious_faults > 0 {
        v.push(format!(
            "{} faults without an injection ({})",
            d.spurious_faults,
            fault::names(d.spurious_bits).collect::<Vec<_>>().join(",")
        ));
    }
    v
}

fn text(d: &Driver, f: &RunFigures, a: &Args, verdict: &[String]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "ergo soak: seed {}, {} cycles ({:.0} s of loop time) in {:.0} s wall{}",
        a.seed,
        f.cycles,
        f.cycles as f64 / 2000.0,
        f.wall_s,
        if a.fast {
            ", simulated time"
        } else {
            ", real-time thread"
        }
    );
    for w in &f.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    let _ = writeln!(
        s,
        "{:<28} {:>8} {:>8} {:>6} {:>10} {:>9} {:>9} {:>9} {:>9}",
        "hazard",
        "injected",
        "as-expct",
        "missed",
        "unexpected",
        "no-effect",
        "worst ms",
        "mean ms",
        "bound"
    );
    for k in FaultKind::ALL {
        let t = d.tallies[&k];
        let detected = if k.expected() == 0 { 0 } else { t.as_expected };
        let mean = if detected > 0 {
            t.sum_ms / detected as f64
        } else {
            0.0
        };
        let _ = writeln!(
            s,
            "{:<28} {:>8} {:>8} {:>6} {:>10} {:>9} {:>9.1} {:>9.1} {:>9}",
            k.name(),
            t.injected,
            t.as_expected,
            t.missed,
            t.unexpected,
            t.without_effect,
            t.worst_ms,
            mean,
            if k == FaultKind::HandsOnDuringCalibration {
                "refused".to_string()
            } else if k.expected() == 0 {
                "tolerated".to_string()
            } else {
                format!("{} ms", k.bound_ms())
            }
        );
    }
    let _ = writeln!(
        s,
        "unsafe commands {}; recorder losses {} (relay {}, gaps {}); missed deadlines {}; faults without an injection {}",
        d.unsafe_commands(),
        d.recorder_losses + f.relay_dropped,
        f.relay_dropped,
        d.recorder_losses,
        f.missed_deadlines,
        d.spurious_faults
    );
    let _ = writeln!(
        s,
        "{}",
        if verdict.is_empty() {
            "every hazard detected within its bound or tolerated as promised".to_string()
        } else {
            format!("FAILED: {}", verdict.join("; "))
        }
    );
    s
}

fn json(d: &Driver, f: &RunFigures, a: &Args, verdict: &[String]) -> String {
    let hazards: serde_json::Map<String, serde_json::Value> = FaultKind::ALL
        .iter()
        .map(|k| {
            let t = d.tallies[k];
            (
                k.name().to_string(),
                serde_json::json!({
                    "injected": t.injected,
                    "as_expected": t.as_expected,
                    "missed": t.missed,
                    "unexpected": t.unexpected,
                    "without_effect": t.without_effect,
                    "worst_detection_ms": t.worst_ms,
                    "bound_ms": if k.expected() == 0 { None } else { Some(k.bound_ms()) },
                }),
            )
        })
        .collect();
    serde_json::json!({
        "seed": a.seed,
        "mode": if a.fast { "simulated" } else { "realtime" },
        "cycles": f.cycles,
        "wall_s": f.wall_s,
        "hazards": hazards,
        "unsafe_commands": d.unsafe_commands(),
        "recorder_losses": d.recorder_losses + f.relay_dropped,
        "missed_deadlines": f.missed_deadlines,
        "faults_without_injection": d.spurious_faults,
        "ok": verdict.is_empty(),
        "failures": verdict,
    })
    .to_string()
}
