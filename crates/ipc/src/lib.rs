//! `ergo-ipc`: the inter-process plumbing shared by the daemon (`ergod`) and its tools
//! (`ergo record/top/ctl`), so that the tools depend on this library and not on the
//! daemon.
//!
//! * [`runtime`]: where everything lives (`/run/ergod` for the system service, a
//!   private per-user directory otherwise): one rule, [`RuntimeDir::locate`].
//! * [`telemetry`]: iceoryx2 publish-subscribe of one `TelemetrySample` per cycle,
//!   through a lock-free relay ring off the loop thread.
//! * [`inputs`]: the runtime world and moment inputs (`ergod/world`, `ergod/moment`),
//!   received on ergod's `ergod-inputs` thread and validated by the loop's gate.
//! * [`control`]: `ergo ctl` → the supervisor over a unix socket, authorised per
//!   request with the kernel's peer credentials (`SO_PEERCRED`).
//!
//! Every iceoryx2 node is created with [`RuntimeDir::iceoryx2_config`] (root path and
//! prefix set in code, no configuration file read), iceoryx2's own signal handling
//! disabled (the daemon handles SIGTERM/SIGINT itself), and first removes what dead
//! nodes left behind.

pub mod control;
pub mod inputs;
pub mod protocol_upload;
pub mod runtime;
pub mod telemetry;

use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::*;

pub use control::{
    ControlActiveRequest, ControlClient, ControlError, ControlPolicy, ControlServer,
    PeerCredentials, Refusal, Refusals, CONTROL_GROUP, CONTROL_IDLE_LIMIT, CONTROL_MAX_CLIENTS,
};
pub use inputs::{spawn_inputs_thread, InputPublisher, InputStats};
pub use runtime::{RuntimeDir, RuntimeDirError, RuntimeKind, RuntimeRoots};
pub use telemetry::{
    clear_stream_end, mark_stream_end, relay, spawn_relay_thread, PublisherState, PublisherStats,
    TelemetryPublisher, TelemetryRelay, TelemetryService, TelemetrySubscription, RELAY_CAPACITY,
    TELEMETRY_MAX_BUFFER, TELEMETRY_MAX_SUBSCRIBERS,
};

/// The node type every ergod port lives on.
pub type IpcNode = Node<ipc::Service>;

/// Any set-up failure of the inter-process plumbing, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {detail}")]
pub struct IpcError {
    /// What failed.
    pub what: String,
    /// The underlying error.
    pub detail: String,
}

impl From<RuntimeDirError> for IpcError {
    fn from(e: RuntimeDirError) -> Self {
        IpcError {
            what: "runtime directory".into(),
            detail: e.to_string(),
        }
    }
}

pub(crate) fn ipc_err(what: impl Into<String>) -> impl FnOnce(&dyn core::fmt::Debug) -> IpcError {
    let what = what.into();
    move |e| IpcError {
        what: format!("iceoryx2: {what}"),
        detail: format!("{e:?}"),
    }
}

/// Starts the thread `name` and returns once its set-up has run there (iceoryx2 ports
/// stay on the thread that made them): `set_up`'s error comes back here, else the
/// thread goes on with the work `set_up` returned and its handle is returned.
pub(crate) fn spawn_after_set_up<U, R>(
    name: &str,
    set_up: U,
) -> Result<std::thread::JoinHandle<()>, IpcError>
where
    U: FnOnce() -> Result<R, IpcError> + Send + 'static,
    R: FnOnce(),
{
    let (tx, ready) = std::sync::mpsc::sync_channel::<Result<(), IpcError>>(1);
    let handle = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || match set_up() {
            Ok(run) => {
                let _ = tx.send(Ok(()));
                drop(tx);
                run();
            }
            Err(e) => {
                let _ = tx.send(Err(e));
            }
        })
        .map_err(|e| IpcError {
            what: format!("start the {name} thread"),
            detail: e.to_string(),
        })?;
    match ready.recv() {
        Ok(Ok(())) => Ok(handle),
        Ok(Err(e)) => {
            let _ = handle.join();
            Err(e)
        }
        Err(_) => Err(IpcError {
            what: format!("{name} thread"),
            detail: "ended during set-up".into(),
        }),
    }
}

/// Keeps iceoryx2's own console logger quiet except for real problems (its
/// `IOX2_LOG_LEVEL` environment variable still overrides).
pub fn quiet_iceoryx2_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}

/// Creates a node named `name` under `dir` (iceoryx2 signal handling off) and
/// removes stale resources of dead nodes (a crashed ergod leaves shared memory
/// behind). Returns the node and how many dead nodes were cleaned up.
pub fn create_node(dir: &RuntimeDir, name: &str) -> Result<(IpcNode, u64), IpcError> {
    quiet_iceoryx2_logs();
    let config = dir.iceoryx2_config()?;
    let node_name: NodeName = name
        .try_into()
        .map_err(|e| ipc_err(format!("node name {name:?}"))(&e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| {
            ipc_err(format!(
                "create node {name:?} under {}",
                dir.iceoryx2_root().display()
            ))(&e)
        })?;
    let cleaned = node.try_cleanup_dead_nodes();
    Ok((node, cleaned.cleanups))
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into()
        .map_err(|e| ipc_err(format!("service name {name:?}"))(&e))
}
