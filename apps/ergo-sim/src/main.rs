//! `ergo-sim`: the mock roller ergometer as a standalone process on a SocketCAN
//! interface, paced in real time. What a lab uses to try the daemon without the rig:
//!
//! ```text
//! ergo-sim --iface vcan0 --scenario fig3-path [--rate 2000] [--fd] [--fault SPEC]... [--duration S]
//! ergo-sim --profile cia402 --iface can0 [--iface-left can1] [--node-right 1] [--node-left 2] [--sensor-node 16]
//! ```
//!
//! `--profile project` (the default) speaks the project's roller protocol
//! (docs/can-protocol.md §1–6); `--profile cia402` runs simulated CANopen CiA 402 drives
//! and a CiA 404-style moment sensor (docs/can-protocol.md, "CANopen CiA 402 profile";
//! EDS files in config/) that a CANopen master configures by SDO and runs with SYNC.
//!
//! Prints a status line (bus load, counters, drive states) to stderr every
//! `--status-every` seconds and a `final` line with every counter on exit (SIGINT,
//! SIGTERM or end of `--duration`). Bad arguments: one line on stderr, exit status 2.

mod cia402;

use clap::Parser;
use ergo_can_codec::Side;
use ergo_drivers::{SocketCanConfig, SocketCanTransport};
use ergo_sim_hw::realtime::{self, PacingOptions, PacingStats};
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Which drive protocol the simulated rig speaks.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Profile {
    /// The project's own roller protocol.
    Project,
    /// CANopen CiA 402 drives + CiA 404-style moment sensor.
    Cia402,
}

#[derive(Parser, Debug)]
#[command(
    name = "ergo-sim",
    version,
    about = "Mock roller ergometer on a SocketCAN interface"
)]
struct Args {
    /// Drive protocol of the simulated rig.
    #[arg(long, value_enum, default_value_t = Profile::Project)]
    profile: Profile,
    /// CAN interface, e.g. vcan0 (with --profile cia402 and --iface-left: the right side's bus).
    #[arg(long)]
    iface: String,
    /// CiA 402 only: one bus per side; the left drive and sensor on this interface.
    #[arg(long)]
    iface_left: Option<String>,
    /// CiA 402 only: node ID of the right drive.
    #[arg(long, default_value_t = 1)]
    node_right: u8,
    /// CiA 402 only: node ID of the left drive.
    #[arg(long, default_value_t = 2)]
    node_left: u8,
    /// CiA 402 only: node ID of the two-channel moment sensor (with --iface-left: the
    /// right sensor; the left one is this + 1).
    #[arg(long, default_value_t = 16)]
    sensor_node: u8,
    /// User scenario: fig3-path, sync-push, unilateral-push, coast-down, idle,
    /// replay:FILE (session CSV) or smartwheel:FILE (SmartWheel export).
    #[arg(long, default_value = "sync-push")]
    scenario: String,
    /// Replay one recorded wheel onto both wheels.
    #[arg(long)]
    mirror: bool,
    /// Roller status frames per second per side (the host loop rate).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    rate: f64,
    /// Internal physics / drive-loop rate, Hz.
    #[arg(long, default_value_t = 10_000)]
    physics_rate: u32,
    /// Send CAN FD frames (1 Mbit/s nominal, 5 Mbit/s data in the air-time model).
    #[arg(long)]
    fd: bool,
    /// Fault to inject, e.g. "at=2.0s drop-status=100ms" (repeatable, or ';'-separated).
    /// With --profile cia402: "at=6s emcy=left:2310" (the drive faults with that EMCY
    /// code) or "at=4s mute-heartbeat=right" (the drive stops its heartbeat).
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Stop after this many seconds of simulated time (at most a day).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Drive command watchdog at power-up, ms, 1 to 1000 (the host may reconfigure it).
    #[arg(long, default_value_t = 50)]
    watchdog_ms: u16,
    /// The shortest command watchdog the simulated drives accept when the host
    /// configures one, ms, 0 to 1000 (0: any). For emulated machines whose loop stalls
    /// longer than a real rig's watchdog (the HIL VM). With --profile cia402: the floor
    /// under the master's heartbeat consumer time (0x1016) the drives apply.
    #[arg(long, default_value_t = 0)]
    min_watchdog_ms: u16,
    /// How far the simulator may fall behind the wall clock and then catch up by
    /// running periods back to back, ms, 0 to 1000; beyond, it skips the lost time
    /// instead. In an emulated VM a catch-up burst runs many simulated periods in an
    /// instant, so a CiA 402 drive's position jumps between two SYNCs further than any
    /// real wheel turns: there give a few ms (the HIL does).
    #[arg(long, default_value_t = 100)]
    max_lag_ms: u64,
    /// The scripted user keeps the hands off the rims for this long after the drives
    /// are enabled, s, 0 to 600 (the host calibrates the moment zero meanwhile).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    user_delay_s: f64,
    /// Quick-stop / fault ramp, rad/s² (wheel), 0.01 to 655.35 (the protocol's range).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    quick_stop_decel: f64,
    /// Seconds between status lines on stderr (0 = none), at most 3600.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    status_every: f64,
    /// Host heartbeat supervision: no valid host heartbeat for this long while enabled
    /// latches a HEARTBEAT_LOST fault, ms (0 = not supervised), at most 10000.
    #[arg(long, default_value_t = 0)]
    host_heartbeat_timeout_ms: u32,
    /// The drives' communication cycle: how often they read received frames, µs
    /// (0 = every physics substep), at most 10000.
    #[arg(long, default_value_t = 250)]
    rx_poll_us: u32,
    /// Simulated seconds per wall-clock second (1 = real time; e.g. 0.1 in an emulated
    /// VM that is ten times slower, so the host keeps up in simulated time).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    time_scale: f64,
    /// Moment-sensor noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl Args {
    /// How the simulator keeps pace with the wall clock (both profiles).
    fn pacing(&self) -> PacingOptions {
        let mut opts = PacingOptions::for_rate(self.rate);
        opts.duration_s = self.duration;
        opts.report_every_s = self.status_every;
        opts.time_scale = self.time_scale;
        opts.max_lag_ns = self.max_lag_ms * 1_000_000;
        opts
    }
}

/// A number as a person reads it in a message: `1e300`, not three hundred digits.
fn show(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

pub(crate) fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("ergo-sim: error: {msg}");
    ExitCode::from(2)
}

fn state_name(s: ergo_can_codec::DriveState) -> &'static str {
    use ergo_can_codec::DriveState::*;
    match s {
        Init => "init",
        Disabled => "disabled",
        Enabled => "enabled",
        QuickStop => "quick-stop",
        Fault => "fault",
    }
}

fn status_line<T: ergo_drivers::CanTransport>(
    e: &Ergometer<T>,
    p: &PacingStats,
    tag: &str,
) -> String {
    let c = e.counters();
    let b = e.bus_stats();
    let inj = e.injection_counters();
    let r = e.side(Side::Right);
    let l = e.side(Side::Left);
    let opt = |v: Option<f64>| v.map_or("none".to_string(), |x| format!("{x:.6}"));
    format!(
        "ergo-sim: {tag} t={:.3} bus_load={:.1}% bus_load_mean={:.1}% max_tx_wait_us={:.0} \
         rx={} accepted={} commands={} rejected={} crc={} length={} range={} repeated={} \
         reordered={} jumped={} ignored={} config_applied={} config_refused={} \
         tx_status={} tx_heartbeats={} tx_fault_reports={} tx_bus_overrun={} tx_errors={} \
         inj_dropped={} inj_corrupted={} inj_out_of_range={} inj_replayed={} inj_duplicated={} \
         inj_reordered={} inj_delayed={} \
         state_right={} state_left={} speed_right={:.4} speed_left={:.4} \
         wd_trip_right={} wd_trip_left={} last_cmd_right={} last_cmd_left={} \
         periods={} late={} resyncs={}",
        e.time_s(),
        b.load_last_window * 100.0,
        b.load_mean * 100.0,
        b.max_tx_wait_s * 1e6,
        c.rx_frames,
        c.rx_accepted,
        c.rx_commands,
        c.rx_rejected(),
        c.rx_rejected_crc,
        c.rx_rejected_length,
        c.rx_rejected_range,
        c.rx_rejected_repeated,
        c.rx_rejected_reordered,
        c.rx_rejected_jumped,
        c.rx_ignored,
        c.config_applied,
        c.config_refused,
        c.tx_status,
        c.tx_heartbeats,
        c.tx_fault_reports,
        c.tx_bus_overrun,
        c.tx_errors,
        inj.dropped,
        inj.corrupted,
        inj.out_of_range,
        inj.replayed,
        inj.duplicated,
        inj.reordered,
        inj.delayed,
        state_name(r.state),
        state_name(l.state),
        r.speed_rad_s,
        l.speed_rad_s,
        opt(r.watchdog_trip_s),
        opt(l.watchdog_trip_s),
        opt(r.last_valid_command_s),
        opt(l.last_valid_command_s),
        p.periods,
        p.late_periods,
        p.resyncs,
    )
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // One clear line, not clap's multi-line block.
            let text = e.to_string();
            let line = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:"))
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join(" ");
            let line = line.trim_start_matches("error: ");
            return fail(format!("{line} (see ergo-sim --help)"));
        }
    };
    if let Some(d) = args.duration {
        // A day: longer is a typo or a unit mistake.
        if !(d.is_finite() && d > 0.0 && d <= 86_400.0) {
            return fail(format!(
                "--duration {}: must be more than 0 and at most 86400 s",
                show(d)
            ));
        }
    }
    if !(args.time_scale.is_finite() && args.time_scale > 0.0 && args.time_scale <= 1000.0) {
        return fail(format!(
            "--time-scale {}: must be a number between 0 (exclusive) and 1000",
            show(args.time_scale)
        ));
    }
    if !(args.status_every.is_finite() && (0.0..=3600.0).contains(&args.status_every)) {
        return fail(format!(
            "--status-every {}: must be between 0 and 3600 s",
            show(args.status_every)
        ));
    }
    // The simulator's own check (at most the physics rate, a whole number of µs) follows.
    if !(args.rate.is_finite() && (1.0..=100_000.0).contains(&args.rate)) {
        return fail(format!(
            "--rate {}: the status rate must be between 1 and 100000 Hz",
            show(args.rate)
        ));
    }
    if !(1..=1000).contains(&args.watchdog_ms) {
        return fail(format!(
            "--watchdog-ms {}: must be between 1 and 1000 ms",
            args.watchdog_ms
        ));
    }
    if !(args.user_delay_s.is_finite() && (0.0..=600.0).contains(&args.user_delay_s)) {
        return fail(format!(
            "--user-delay-s {}: must be between 0 and 600 s",
            args.user_delay_s
        ));
    }
    if args.max_lag_ms > 1000 {
        return fail(format!(
            "--max-lag-ms {}: must be between 0 and 1000 ms",
            args.max_lag_ms
        ));
    }
    if args.min_watchdog_ms > 1000 {
        return fail(format!(
            "--min-watchdog-ms {}: must be between 0 and 1000 ms",
            args.min_watchdog_ms
        ));
    }
    if !(args.quick_stop_decel.is_finite() && (0.01..=655.35).contains(&args.quick_stop_decel)) {
        return fail(format!(
            "--quick-stop-decel {}: must be between 0.01 and 655.35 rad/s²",
            show(args.quick_stop_decel)
        ));
    }
    if args.host_heartbeat_timeout_ms > 10_000 {
        return fail(format!(
            "--host-heartbeat-timeout-ms {}: must be between 0 and 10000 ms",
            args.host_heartbeat_timeout_ms
        ));
    }
    if args.rx_poll_us > 10_000 {
        return fail(format!(
            "--rx-poll-us {}: must be between 0 and 10000 µs",
            args.rx_poll_us
        ));
    }
    let mut scenario = match Scenario::parse(&args.scenario, args.mirror) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    scenario.delay(args.user_delay_s);
    if args.profile == Profile::Cia402 || args.iface_left.is_some() {
        if args.profile != Profile::Cia402 {
            return fail("--iface-left needs --profile cia402");
        }
        let stop = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            if let Err(e) = signal_hook::flag::register(sig, Arc::clone(&stop)) {
                return fail(format!("cannot install signal handler: {e}"));
            }
        }
        return cia402::run(&args, scenario, &stop);
    }
    let mut faults = FaultScript::new();
    for f in &args.faults {
        if let Err(e) = faults.parse_into(f) {
            return fail(e);
        }
    }
    let mut cfg = ErgometerConfig {
        status_rate_hz: args.rate,
        physics_rate_hz: args.physics_rate,
        fd: args.fd,
        bus_timing: if args.fd {
            ergo_can_codec::busload::BusTiming::FD_1M_5M
        } else {
            ergo_can_codec::busload::BusTiming::CLASSIC_1M
        },
        ..ErgometerConfig::default()
    };
    cfg.drive.watchdog_ms = args.watchdog_ms;
    cfg.drive.min_watchdog_ms = args.min_watchdog_ms;
    cfg.rx_poll_interval_ns = args.rx_poll_us as u64 * 1000;
    cfg.drive.host_heartbeat_timeout_ms =
        (args.host_heartbeat_timeout_ms > 0).then_some(args.host_heartbeat_timeout_ms);
    cfg.drive.quick_stop_decel_rad_s2 = args.quick_stop_decel;
    cfg.rollers[0].seed = args.seed.wrapping_mul(2);
    cfg.rollers[1].seed = args.seed.wrapping_mul(2).wrapping_add(1);
    if let Err(e) = cfg.validate() {
        return fail(e);
    }
    let transport = match SocketCanTransport::open(
        &SocketCanConfig::new(args.iface.clone()).with_fd(args.fd),
    ) {
        Ok(t) => t,
        Err(e) => return fail(e),
    };
    let mut erg = match Ergometer::new(cfg, scenario, &faults, transport) {
        Ok(e) => e,
        Err(e) => return fail(e),
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, Arc::clone(&stop)) {
            return fail(format!("cannot install signal handler: {e}"));
        }
    }
    eprintln!(
        "ergo-sim: running on {} scenario={} rate={} Hz physics={} Hz fd={} faults={} time_scale={}",
        args.iface,
        args.scenario,
        args.rate,
        args.physics_rate,
        args.fd,
        faults.items.len(),
        args.time_scale
    );
    let opts = args.pacing();
    let stats = realtime::run(&mut erg, &opts, &stop, |e, p| {
        eprintln!("{}", status_line(e, p, "status"))
    });
    eprintln!("{}", status_line(&erg, &stats, "final"));
    ExitCode::SUCCESS
}
