//! `ergod --config FILE`: builds everything before the first cycle, starts the loop
//! thread, and runs the supervisor on the calling thread until SIGTERM/SIGINT, then
//! brings the rollers to rest (SafeStop ramp) and returns.
//!
//! The file's checks live in `validate`, the loop thread's start-up in `loop_thread`
//! and the control service's side of the supervisor in `control`.

mod control;
mod loop_thread;
mod validate;

pub use loop_thread::{LoopExtras, CANDUMP_QUEUE, SHUTDOWN_CYCLES};
pub use validate::{check, world};

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ergo_config::{ConfigError, ConfigSource, HardwareConfig};
use ergo_model::World;
use ergo_rt_loop::{command_queue, LoopCommand, LoopState};

use crate::protocol_upload::Upload;
use crate::supervisor::{self, Reporter, WatchdogGate, LOOP_STALL_LIMIT, TICK};
use control::Control;
use ergo_ipc::{ControlPolicy, ControlServer, RuntimeDir, RuntimeKind};
use loop_thread::spawn_loop;

/// Why the daemon stopped or could not start. [`DaemonError::exit_code`] maps it to
/// the process status.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration is wrong (exit 2).
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// Start-up failed: hardware, real-time setup, iceoryx2 (exit 1).
    #[error("{0}")]
    Setup(String),
    /// Something failed while running (exit 1).
    #[error("{0}")]
    Runtime(String),
}

impl DaemonError {
    /// Process exit status.
    pub fn exit_code(&self) -> i32 {
        match self {
            DaemonError::Config(_) => 2,
            _ => 1,
        }
    }
}

fn notify(states: &[sd_notify::NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::debug!("sd_notify failed: {e}");
    }
}

fn log_refusal(service: &str, r: &ergo_rt_loop::InputRefusal, count: u64) {
    tracing::warn!(
        service,
        refused_since_last_report = count,
        "runtime input refused, not applied: {r}"
    );
}

/// Runs the daemon until a termination signal, in the world of `world_file` (or the
/// config's `[world]`). `Ok` = orderly stop (exit 0). With
/// `protocol` (a checked file, [`crate::protocol::load_protocol`]) the loop runs it at the first Start
/// (at once with `hardware.autostart`); later Starts are free propulsion. With
/// `candump`, every CAN frame sent and received is written there (candump `-l`).
pub fn run(
    src: &ConfigSource,
    world_file: Option<&std::path::Path>,
    protocol: Option<&std::path::Path>,
    candump: Option<&std::path::Path>,
) -> Result<(), DaemonError> {
    let cfg = check(src)?;
    let world_cfg = world(src, &cfg, world_file)?;
    let mut protocol = match protocol {
        Some(p) => {
            let (pr, table) = crate::protocol::load_protocol(p, &cfg)?;
            tracing::info!(
                protocol = %p.display(),
                name = pr.name.as_deref().unwrap_or(""),
                stages = pr.schedule.len(),
                duration_s = pr.schedule.total_duration_s(),
                "protocol loaded; it runs at the first start"
            );
            Some(table)
        }
        None => None,
    };
    ergo_ipc::quiet_iceoryx2_logs();
    tracing::info!(
        config = %src.path.display(),
        rate_hz = cfg.control.rate_hz,
        bus_load_pct = format!("{:.1}", cfg.bus_load * 100.0),
        "ergod starting"
    );
    for d in &cfg.defaults_used {
        tracing::info!("default used: {d}");
    }
    match &world_cfg {
        Some(w) => tracing::info!("world {}", w.describe(&cfg.model.geometry)),
        None => tracing::info!("world: level ground, the user's own rolling resistance"),
    }

    let term = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&term))
            .map_err(|e| DaemonError::Setup(format!("cannot install the signal handler: {e}")))?;
    }

    // The runtime directory (iceoryx2's root, the control socket), then the
    // supervisor side of iceoryx2: its node cleans up what a crashed ergod left.
    let runtime = RuntimeDir::for_daemon().map_err(|e| DaemonError::Setup(e.to_string()))?;
    let (node, cleaned) =
        ergo_ipc::create_node(&runtime, "ergod").map_err(|e| DaemonError::Setup(e.to_string()))?;
    if cleaned > 0 {
        tracing::warn!(
            nodes = cleaned,
            "removed stale iceoryx2 resources of dead nodes"
        );
    }
    let policy = ControlPolicy::for_runtime(&runtime);
    if runtime.kind() == RuntimeKind::System && policy.control_gid.is_none() {
        tracing::warn!(
            "group {} does not exist: only root may command ergod (groupadd --system {})",
            ergo_ipc::CONTROL_GROUP,
            ergo_ipc::CONTROL_GROUP
        );
    }
    let server = ControlServer::bind(&runtime, &cfg.telemetry.control_service, policy)
        .map_err(|e| DaemonError::Setup(e.to_string()))?;
    tracing::info!(
        dir = %runtime.path().display(),
        control = %server.path().display(),
        "runtime directory; commands accepted from {}",
        server.policy().describe()
    );

    // Kept for the daemon's lifetime: idle CPUs stay out of deep C-states.
    let _cpu_latency = match ergo_rt_loop::rt::CpuLatencyGuard::hold_zero() {
        Ok(g) => {
            tracing::info!("holding {} at 0 µs", ergo_rt_loop::rt::CPU_DMA_LATENCY);
            Some(g)
        }
        Err(e) => {
            tracing::warn!("{e}");
            None
        }
    };
    let (sender, commands) = command_queue(16);
    let extras = Arc::new(LoopExtras::default());
    let world = world_cfg.map(|w| w.world).unwrap_or(World::LEVEL);
    let (handle, started, relay_thread) = spawn_loop(
        &cfg,
        world,
        &runtime,
        commands,
        Arc::clone(&extras),
        candump,
    )?;
    // The runtime inputs: received and validated on their own thread, handed to the
    // loop through the seqlock of `RuntimeInputs`.
    let inputs_stop = Arc::new(AtomicBool::new(false));
    let input_stats = Arc::new(ergo_ipc::InputStats::default());
    let inputs_thread = ergo_ipc::spawn_inputs_thread(
        runtime.clone(),
        [cfg.inputs.world.clone(), cfg.inputs.moment.clone()],
        Arc::clone(&started.inputs),
        Arc::clone(&inputs_stop),
        Duration::from_millis(1),
        Arc::clone(&input_stats),
        log_refusal,
    )
    .map_err(|e| DaemonError::Setup(e.to_string()))?;
    tracing::info!(
        world = %cfg.inputs.world,
        moment = %cfg.inputs.moment,
        max_external_moment_nm = cfg.control.inputs.max_external_moment_nm,
        timeout_ms = cfg.control.inputs.timeout_s * 1000.0,
        "runtime inputs"
    );
    for w in &started.warnings {
        tracing::warn!("{w}");
    }
    let shared = started.shared;
    tracing::info!(
        telemetry = %cfg.telemetry.service,
        control = %cfg.telemetry.control_service,
        "loop thread running; waiting for the rollers"
    );

    let mut control = Control {
        server: Some(server),
        sender,
        next_seq: 0,
        waiting: VecDeque::new(),
        in_flight: None,
        upload: Upload::new(
            ergo_config::protocol::rig_limits(&cfg),
            ergo_config::protocol::user_model(&cfg.model),
        ),
    };
    let watchdog = sd_notify::watchdog_enabled();
    let mut gate = WatchdogGate::new(watchdog.map(|w| w / 2).unwrap_or(Duration::MAX));
    let mut reporter = Reporter::default();
    let t0 = Instant::now();
    let mut ready_sent = false;
    let autostart = matches!(
        cfg.hardware,
        HardwareConfig::Sim {
            autostart: true,
            ..
        }
    );
    let mut autostart_done = false;
    let mut stop_deadline: Option<Instant> = None;
    let mut at_rest_since: Option<u64> = None;
    let mut result = Ok(());

    let mut loop_watch = supervisor::LoopWatch::new(LOOP_STALL_LIMIT);
    loop {
        std::thread::sleep(TICK);
        // The loop safe-stops when these beats stop (supervisor_timeout_ms).
        shared.beat_supervisor();
        let now_ns = t0.elapsed().as_nanos() as u64;
        let st = shared.status();
        // And the supervisor watches the loop, with or without systemd's watchdog.
        if loop_watch.stalled(now_ns, st.cycle) {
            tracing::error!(
                cycle = st.cycle,
                "the loop thread stopped cycling for {} ms: exiting (the drives' watchdog \
                 stops the rollers)",
                LOOP_STALL_LIMIT.as_millis()
            );
            result = Err(DaemonError::Runtime(
                "the loop thread stopped cycling".into(),
            ));
            break;
        }
        let pub_failures = extras.publisher.failures.load(Ordering::Relaxed);
        if reporter.report(now_ns, &st, pub_failures) {
            notify(&[sd_notify::NotifyState::Status(&supervisor::status_line(
                &st,
            ))]);
        }
        reporter.report_relay_drops(
            now_ns,
            extras.publisher.relay_dropped.load(Ordering::Relaxed),
        );
        if !ready_sent && supervisor::rollers_answered(st.state) {
            ready_sent = true;
            tracing::info!(cycle = st.cycle, "rollers answered and calibrated: READY");
            notify(&[sd_notify::NotifyState::Ready]);
            if let Some(table) = protocol.take() {
                // Armed in the loop before any Start (the queue keeps the order).
                match control.internal(LoopCommand::LoadProtocol(table)) {
                    Ok(_) => tracing::info!("protocol handed to the loop"),
                    Err(r) => tracing::error!("protocol refused: {}", r.name()),
                }
            }
        }
        if autostart && !autostart_done && st.state == LoopState::Ready && stop_deadline.is_none() {
            autostart_done = true;
            match control.internal(LoopCommand::Start) {
                Ok(_) => tracing::info!("autostart: Ready -> Running"),
                Err(r) => tracing::warn!("autostart refused: {}", r.name()),
            }
        }
        if watchdog.is_some() && gate.poll(now_ns, st.cycle, st.state) {
            notify(&[sd_notify::NotifyState::Watchdog]);
        }
        control.poll(&shared, stop_deadline.is_some());

        if handle.is_finished() {
            result = Err(DaemonError::Runtime(
                "the loop thread ended unexpectedly".into(),
            ));
            break;
        }

        if term.load(Ordering::Relaxed) {
            match stop_deadline {
                None => {
                    term.store(false, Ordering::Relaxed);
                    // From the next cycle the loop executes nothing but Stop: a Start
                    // queued before the signal must not run after it.
                    shared.begin_shutdown();
                    tracing::info!(state = st.state.name(), "termination requested: safe stop");
                    notify(&[
                        sd_notify::NotifyState::Stopping,
                        sd_notify::NotifyState::Status("stopping: ramp to zero"),
                    ]);
                    if matches!(st.state, LoopState::Running | LoopState::SafeStop) {
                        if let Err(r) = control.internal(LoopCommand::Stop) {
                            tracing::error!("stop command refused: {}", r.name());
                        }
                    }
                    let sf = &cfg.control.safety;
                    let ramp_s = sf.max_wheel_speed_rad_s / sf.safe_stop_decel_rad_s2;
                    stop_deadline =
                        Some(Instant::now() + Duration::from_secs_f64(ramp_s * 1.5 + 2.0));
                }
                Some(_) => {
                    tracing::warn!(
                        "second termination request: leaving without waiting for the ramp"
                    );
                    result = Err(DaemonError::Runtime(
                        "stopped before the rollers were at rest".into(),
                    ));
                    break;
                }
            }
        }
        if let Some(deadline) = stop_deadline {
            let moving = matches!(st.state, LoopState::Running | LoopState::SafeStop);
            if moving {
                at_rest_since = None;
                // A Stop that raced with a Start (autostart, a client) is repeated.
                if st.state == LoopState::Running && control.in_flight.is_none() {
                    let _ = control.internal(LoopCommand::Stop);
                }
            } else {
                let since = *at_rest_since.get_or_insert(st.cycle);
                // A few cycles at rest so zero commands went out before we leave.
                if st.cycle >= since + 20 {
                    tracing::info!(state = st.state.name(), cycle = st.cycle, "rollers at rest");
                    break;
                }
            }
            if Instant::now() > deadline {
                result = Err(DaemonError::Runtime(format!(
                    "the safe-stop ramp did not finish in time (state {})",
                    st.state.name()
                )));
                break;
            }
        }
    }

    shared.request_exit();
    let _ = handle.join();
    inputs_stop.store(true, Ordering::Release);
    let _ = inputs_thread.join();
    // The loop thread dropped its end of the relay: the telemetry thread drains and ends.
    if let Some(h) = relay_thread {
        let _ = h.join();
    }
    // The loop thread dropped its capture end: the writer drains and ends.
    if let Some(w) = extras.candump_thread.lock().expect("not poisoned").take() {
        match w.join() {
            Ok((written, dropped)) => tracing::info!(written, dropped, "candump capture closed"),
            Err(e) => tracing::error!("candump capture: {e}"),
        }
    }
    let st = shared.status();
    let wake = shared.wake_latency.snapshot();
    let compute = shared.compute_time.snapshot();
    tracing::info!(
        cycles = st.cycle,
        missed_deadlines = st.missed_deadlines,
        faults = %supervisor::fault_names(st.fault_flags),
        wake_p99_us = wake.quantile(0.99) as f64 / 1000.0,
        wake_max_us = wake.max as f64 / 1000.0,
        compute_p99_us = compute.quantile(0.99) as f64 / 1000.0,
        telemetry_sent = extras.publisher.sent.load(Ordering::Relaxed),
        telemetry_failures = extras.publisher.failures.load(Ordering::Relaxed),
        telemetry_relay_dropped = extras.publisher.relay_dropped.load(Ordering::Relaxed),
        inputs_accepted = input_stats.accepted.load(Ordering::Relaxed),
        inputs_refused = started.inputs.refused(),
        loop_allocations_after_first_cycle =
            extras.allocations_after_first_cycle.load(Ordering::Relaxed),
        "ergod stopped"
    );
    drop(control);
    drop(node);
    result
}
