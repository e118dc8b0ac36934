//! The loop thread's start-up: the rig, the CiA 402 start-up, the telemetry relay,
//! then the real-time thread itself, which reports its set-up before the first cycle
//! and disables CiA 402 drives when it ends.

use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use ergo_config::DaemonConfig;
use ergo_model::{AnyModel, World};
use ergo_rt_loop::rt::{run_loop_with, setup_current_thread};
use ergo_rt_loop::{ControlLoop, LoopShared, MonotonicClock, RtConfig, RtWarning, RunLimit};

use super::DaemonError;
use crate::hardware::{CycleSink, HardwareError, Rig, SimStep};
use ergo_ipc::{PublisherStats, RuntimeDir};

/// The loop thread, its set-up result and the telemetry thread.
type LoopThreads = (
    std::thread::JoinHandle<()>,
    Started,
    Option<std::thread::JoinHandle<()>>,
);

/// Handles that outlive the loop thread's set-up.
pub(super) struct Started {
    pub(super) shared: Arc<LoopShared>,
    pub(super) inputs: Arc<ergo_rt_loop::RuntimeInputs>,
    pub(super) warnings: Vec<RtWarning>,
}

/// Counters the loop thread exposes besides [`LoopShared`].
#[derive(Debug, Default)]
pub struct LoopExtras {
    /// Telemetry publisher counters.
    pub publisher: Arc<PublisherStats>,
    /// Allocations made by the loop thread after its first cycle.
    pub allocations_after_first_cycle: Arc<AtomicU64>,
    /// Set once a published sample said Running.
    pub running_seen: Arc<AtomicBool>,
    /// The `--candump` writer thread.
    pub candump_thread: std::sync::Mutex<Option<crate::candump::Writer>>,
}

fn block_termination_signals() {
    // The supervisor handles SIGTERM/SIGINT; keep them off the real-time thread.
    // SAFETY: sigset_t is plain data, initialised by sigemptyset before use.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
}

/// Cycles of disable-voltage controlwords ergod sends to CiA 402 drives at the end.
pub const SHUTDOWN_CYCLES: u32 = 20;

/// Records `--candump` may hold before the writer thread catches up (drops counted).
pub const CANDUMP_QUEUE: usize = 1 << 16;

pub(super) fn spawn_loop(
    cfg: &DaemonConfig,
    world: World,
    runtime: &RuntimeDir,
    commands: ergo_rt_loop::CommandReceiver,
    extras: Arc<LoopExtras>,
    candump: Option<&std::path::Path>,
) -> Result<LoopThreads, DaemonError> {
    let lcfg = cfg.control.clone();
    let model = AnyModel::new(cfg.model_kind, cfg.model.geometry, cfg.model.dynamics);
    let mut rig = Rig::build(cfg).map_err(|e: HardwareError| DaemonError::Setup(e.to_string()))?;
    if let Some(path) = candump {
        let (capture, drain) = ergo_rt_loop::capture_queue(CANDUMP_QUEUE);
        rig.io.set_capture(capture);
        extras.candump_thread.lock().expect("not poisoned").replace(
            crate::candump::spawn_writer(path, drain, rig.interfaces.clone())
                .map_err(|e| DaemonError::Setup(e.to_string()))?,
        );
    }
    // The profile's start-up before the first cycle (CiA 402: NMT, SDO configuration
    // checked object by object); the project protocol configures from the loop.
    match rig.start_up() {
        Ok(Some(rep)) => tracing::info!(
            elapsed_ms = format!("{:.1}", rep.elapsed_ns as f64 * 1e-6),
            sdo_transfers = rep.sdo_transfers,
            frames_sent = rep.frames_sent,
            frames_received = rep.frames_received,
            increments_per_wheel_rev = rep.increments_per_wheel_rev,
            "CiA 402 drives configured and operational"
        ),
        Ok(None) => {}
        Err(e) => return Err(DaemonError::Setup(e.to_string())),
    }
    let Rig { io, sim, .. } = rig;
    let sim = sim.map(|s| SimStep::new(s, cfg.control.period_ns()));
    let rt = RtConfig {
        priority: cfg.thread.priority,
        core: cfg.thread.core,
        lock_memory: true,
        allow_non_rt: cfg.thread.allow_non_rt,
        ..RtConfig::default()
    };
    // The telemetry thread owns the iceoryx2 publisher (iceoryx2 allocates per loan);
    // the loop only copies samples into its ring.
    let (relay, relay_thread) = if cfg.telemetry.enabled {
        let (relay, rx) = ergo_ipc::relay(Arc::clone(&extras.publisher));
        let h = ergo_ipc::spawn_relay_thread(
            runtime.clone(),
            cfg.telemetry.service.clone(),
            rx,
            Arc::clone(&extras.publisher),
            Duration::from_micros(500),
        )
        .map_err(|e| DaemonError::Setup(e.to_string()))?;
        (Some(relay), Some(h))
    } else {
        (None, None)
    };
    let (tx, rx) = mpsc::sync_channel::<Result<Started, String>>(1);
    let stack = rt.prefault_stack_bytes + 1024 * 1024;
    let handle = std::thread::Builder::new()
        .name("ergod-loop".into())
        .stack_size(stack)
        .spawn(move || {
            block_termination_signals();
            let sink = CycleSink::new(
                relay,
                sim,
                Arc::clone(&extras.running_seen),
                Arc::clone(&extras.allocations_after_first_cycle),
            );
            let mut ctl = match ControlLoop::new(lcfg, model, io, sink, commands) {
                Ok(c) => c,
                Err(e) => {
                    let _ = tx.send(Err(format!("the loop refuses its configuration: {e}")));
                    return;
                }
            };
            ctl.set_world(world);
            let shared = Arc::clone(ctl.shared());
            let inputs = Arc::clone(ctl.inputs());
            match setup_current_thread(&rt) {
                Ok(warnings) => {
                    let _ = tx.send(Ok(Started {
                        shared,
                        inputs,
                        warnings,
                    }));
                }
                Err(e) => {
                    let _ = tx.send(Err(e.to_string()));
                    return;
                }
            }
            drop(tx);
            run_loop_with(&mut ctl, &MonotonicClock, RunLimit::default(), |c| {
                c.sink_mut().after_cycle()
            });
            // CiA 402: disable the drives and leave them pre-operational (the
            // project protocol has no such step).
            let period = ctl.period_ns();
            let (io, mut sink, _) = ctl.into_parts();
            if let crate::hardware::AnyIo::Cia402(mut io) = io {
                io.shut_down(&mut |ns| sink.wait_ns(ns), SHUTDOWN_CYCLES, period);
            }
        })
        .map_err(|e| DaemonError::Setup(format!("cannot start the loop thread: {e}")))?;
    let started = match rx.recv() {
        Ok(Ok(started)) => Ok((handle, started)),
        Ok(Err(e)) => {
            let _ = handle.join();
            Err(DaemonError::Setup(e))
        }
        Err(_) => {
            let _ = handle.join();
            Err(DaemonError::Setup(
                "the loop thread ended during set-up".into(),
            ))
        }
    }?;
    Ok((started.0, started.1, relay_thread))
}
