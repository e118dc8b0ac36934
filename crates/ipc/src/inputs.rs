//! Runtime inputs over iceoryx2: the world (`ergod/world`, [`WorldInput`]) and the
//! external moment (`ergod/moment`, [`MomentInput`]) services, publish-subscribe with
//! safe overflow (a slow ergod drops the oldest, a sender never waits) and no history
//! (a value from before ergod started is not a live input).
//!
//! ergod receives them on its `ergod-inputs` thread ([`spawn_inputs_thread`]), which
//! validates every message with the loop's gate ([`RuntimeInputs`]) and logs what it
//! refused; the loop thread has no iceoryx2 port.

use core::fmt::Debug;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::Arc;

use ergo_rt_loop::{InputRefusal, RuntimeInputs};
use ergo_telemetry::{MomentInput, WorldInput};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::{create_node, ipc_err, service_name, IpcError, IpcNode, RuntimeDir};

/// Messages a subscriber buffers per input: more than a poll period's worth from any
/// sane sender (the receiver keeps only the newest anyway).
pub const INPUT_BUFFER: usize = 64;
/// Senders an input service admits (a VR bridge, a biofeedback program, a test).
pub const INPUT_MAX_PUBLISHERS: usize = 4;
/// Messages taken per input per poll: bounds the receiving thread's work.
pub const INPUT_MAX_PER_POLL: usize = INPUT_BUFFER;

type Service<T> = PortFactory<ipc::Service, T, ()>;

fn input_service<T: Debug + ZeroCopySend + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<Service<T>, IpcError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(INPUT_BUFFER)
        .history_size(0)
        .max_subscribers(2)
        .max_publishers(INPUT_MAX_PUBLISHERS)
        .open_or_create()
        .map_err(|e| ipc_err(format!("input service {name:?}"))(&e))
}

/// A sender of one runtime input (`ergo bridge`, tests, a lab's own program in Rust).
pub struct InputPublisher<T: Debug + ZeroCopySend + 'static> {
    // Field order: port before the service before the node.
    port: Publisher<ipc::Service, T, ()>,
    _service: Service<T>,
    _node: IpcNode,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> InputPublisher<T> {
    /// Creates node `node_name` and a publisher on the input service `service`.
    pub fn open(dir: &RuntimeDir, node_name: &str, service: &str) -> Result<Self, IpcError> {
        let (node, _) = create_node(dir, node_name)?;
        let svc = input_service::<T>(&node, service)?;
        let port = svc
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err(format!("publisher on {service:?}"))(&e))?;
        Ok(InputPublisher {
            port,
            _service: svc,
            _node: node,
        })
    }

    /// Sends one message.
    pub fn send(&self, msg: &T) -> Result<(), IpcError> {
        self.port
            .send_copy(*msg)
            .map(|_| ())
            .map_err(|e| ipc_err("send input")(&e))
    }
}

/// What the inputs thread did, for the daemon's log.
#[derive(Debug, Default)]
pub struct InputStats {
    /// Messages accepted (both inputs).
    pub accepted: core::sync::atomic::AtomicU64,
}

/// Receives both inputs on its own thread `ergod-inputs`, polling every `poll`, until
/// `stop` is set. Each message goes through `inputs` (validated, handed to the loop,
/// or refused and counted); refusals are logged through `log` at most once a second
/// per kind of input, with how many were refused since.
pub fn spawn_inputs_thread(
    dir: RuntimeDir,
    services: [String; 2],
    inputs: Arc<RuntimeInputs>,
    stop: Arc<AtomicBool>,
    poll: Duration,
    stats: Arc<InputStats>,
    log: fn(&str, &InputRefusal, u64),
) -> Result<std::thread::JoinHandle<()>, IpcError> {
    crate::spawn_after_set_up("ergod-inputs", move || {
        let (node, _) = create_node(&dir, "ergod-inputs")?;
        let world = input_service::<WorldInput>(&node, &services[0])?;
        let moment = input_service::<MomentInput>(&node, &services[1])?;
        let subscriber = |e| ipc_err("input subscriber")(&e);
        let ws: Subscriber<ipc::Service, WorldInput, ()> = world
            .subscriber_builder()
            .buffer_size(INPUT_BUFFER)
            .create()
            .map_err(subscriber)?;
        let ms: Subscriber<ipc::Service, MomentInput, ()> = moment
            .subscriber_builder()
            .buffer_size(INPUT_BUFFER)
            .create()
            .map_err(subscriber)?;
        Ok(move || {
            // The services stay with the thread as long as their subscribers.
            let _services = (&world, &moment);
            let mut limiter = [RefusalLog::default(), RefusalLog::default()];
            while !stop.load(Ordering::Acquire) {
                for _ in 0..INPUT_MAX_PER_POLL {
                    let Ok(Some(s)) = ws.receive() else { break };
                    match inputs.offer_world(&s) {
                        Ok(_) => {
                            stats.accepted.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(r) => limiter[0].note(&services[0], &r, log),
                    };
                }
                for _ in 0..INPUT_MAX_PER_POLL {
                    let Ok(Some(s)) = ms.receive() else { break };
                    match inputs.offer_moment(&s) {
                        Ok(_) => {
                            stats.accepted.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(r) => limiter[1].note(&services[1], &r, log),
                    };
                }
                let _ = node.wait(poll);
            }
        })
    })
}

/// Logs the first refusal at once, then at most one line a second with the count.
#[derive(Default)]
struct RefusalLog {
    last: Option<std::time::Instant>,
    since: u64,
}

impl RefusalLog {
    fn note(&mut self, service: &str, r: &InputRefusal, log: fn(&str, &InputRefusal, u64)) {
        self.since += 1;
        let due = self
            .last
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        if due {
            log(service, r, self.since);
            self.last = Some(std::time::Instant::now());
            self.since = 0;
        }
    }
}
