//! Telemetry: publish-subscribe of [`TelemetrySample`], one per cycle, safe overflow
//! on (a slow subscriber loses its oldest samples, the loop never waits), published
//! with `loan_uninit` + `send` ([`TelemetryPublisher`]) by the `ergod-telemetry`
//! thread, which the loop feeds through a lock-free ring ([`TelemetryRelay`]):
//! iceoryx2 0.10 allocates on every loan, and the loop thread must not.
//!
//! Ports of `ipc::Service` are single-threaded (`!Send`), so each thread creates its
//! own node and ports: the telemetry thread its publisher. The loop thread has no
//! iceoryx2 port at all.

use core::sync::atomic::{AtomicU64, Ordering};
use core::time::Duration;
use std::sync::Arc;

use ergo_rt_loop::TelemetrySink;
use ergo_telemetry::TelemetrySample;
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;

use crate::{create_node, ipc_err, service_name, IpcError, IpcNode, RuntimeDir};

/// Telemetry samples a subscriber can buffer at most: 2 s at 2 kHz, so `ergo record`
/// can be descheduled for a long time without losing a sample.
pub const TELEMETRY_MAX_BUFFER: usize = 4096;
/// Subscribers the telemetry service admits.
pub const TELEMETRY_MAX_SUBSCRIBERS: usize = 8;

/// Telemetry publisher port.
pub type TelemetryPort = Publisher<ipc::Service, TelemetrySample, ()>;
/// Telemetry subscriber port.
pub type TelemetrySubscriber = Subscriber<ipc::Service, TelemetrySample, ()>;

/// The telemetry service.
pub type TelemetryService = PortFactory<ipc::Service, TelemetrySample, ()>;

/// Creates (or re-opens, after a crash) the telemetry service with the daemon's
/// settings and a publisher on it. Safe overflow on, no history.
pub fn telemetry_publisher(
    node: &IpcNode,
    service: &str,
) -> Result<(TelemetryService, TelemetryPort), IpcError> {
    let svc = node
        .service_builder(&service_name(service)?)
        .publish_subscribe::<TelemetrySample>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(TELEMETRY_MAX_BUFFER)
        .subscriber_max_borrowed_samples(4)
        .history_size(0)
        .max_subscribers(TELEMETRY_MAX_SUBSCRIBERS)
        .max_publishers(1)
        .open_or_create()
        .map_err(|e| ipc_err(format!("telemetry service {service:?}"))(&e))?;
    let port = svc
        .publisher_builder()
        .max_loaned_samples(1)
        .create()
        .map_err(|e| ipc_err("telemetry publisher")(&e))?;
    Ok((svc, port))
}

/// Whether the daemon's telemetry publisher is still there (tools' view).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PublisherState {
    /// A publisher is connected and its node alive.
    Alive,
    /// The stream ended in order: the telemetry thread published everything the
    /// loop gave it, the last sample being this cycle, and closed.
    Ended {
        /// Cycle of the last sample published.
        last_cycle: Option<u64>,
    },
    /// The publisher's node is dead: the daemon was killed or crashed.
    Dead,
    /// No publisher and no end of stream recorded: the daemon went away without
    /// ending its stream (killed or crashed, and its dead node already cleaned up).
    Vanished,
}

/// Records that the stream of `service` ended after `last_cycle` (replaced
/// atomically). The telemetry thread does this once it published the loop's last
/// sample, before closing its publisher; any other publisher of a service must do
/// the same for tools to see an orderly end.
pub fn mark_stream_end(dir: &RuntimeDir, service: &str, last_cycle: Option<u64>) {
    let path = dir.stream_end_file(service);
    let tmp = path.with_extension("ended.tmp");
    let text = match last_cycle {
        Some(c) => format!("{c}\n"),
        None => "none\n".to_string(),
    };
    if std::fs::write(&tmp, text).is_ok() {
        let _ = std::fs::rename(&tmp, &path);
    }
}

/// Removes the end mark of a previous stream of `service` (a new stream starts).
pub fn clear_stream_end(dir: &RuntimeDir, service: &str) {
    let _ = std::fs::remove_file(dir.stream_end_file(service));
}

/// The recorded end of the stream of `service`, if any (`Some(None)`: ended before
/// any sample).
fn read_stream_end(dir: &RuntimeDir, service: &str) -> Option<Option<u64>> {
    let text = std::fs::read_to_string(dir.stream_end_file(service)).ok()?;
    let t = text.trim();
    if t == "none" {
        return Some(None);
    }
    t.parse().ok().map(Some)
}

/// A subscription to the daemon's telemetry (tool side): the node, the service and
/// the subscriber, so the tool can also tell whether the daemon is still there.
pub struct TelemetrySubscription {
    // Field order: ports before the service before the node.
    sub: TelemetrySubscriber,
    service: TelemetryService,
    node: IpcNode,
    dir: RuntimeDir,
    name: String,
}

impl TelemetrySubscription {
    /// Creates node `node_name` and opens the daemon's telemetry service (it must
    /// exist: the daemon creates it), subscribing with a buffer of `buffer` samples
    /// (clamped to 1..=[`TELEMETRY_MAX_BUFFER`]).
    pub fn open(
        dir: &RuntimeDir,
        node_name: &str,
        service: &str,
        buffer: usize,
    ) -> Result<TelemetrySubscription, IpcError> {
        let (node, _) = create_node(dir, node_name)?;
        let svc = node
            .service_builder(&service_name(service)?)
            .publish_subscribe::<TelemetrySample>()
            .open()
            .map_err(|e| {
                ipc_err(format!(
                    "open telemetry service {service:?} under {} (is ergod running?)",
                    dir.path().display()
                ))(&e)
            })?;
        let sub = svc
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, TELEMETRY_MAX_BUFFER))
            .create()
            .map_err(|e| ipc_err("telemetry subscriber")(&e))?;
        Ok(TelemetrySubscription {
            sub,
            service: svc,
            node,
            dir: dir.clone(),
            name: service.to_string(),
        })
    }

    /// The next buffered sample, oldest first.
    pub fn receive(&self) -> Result<Option<TelemetrySample>, IpcError> {
        self.sub
            .receive()
            .map(|s| s.map(|s| *s))
            .map_err(|e| ipc_err("receive telemetry")(&e))
    }

    /// Sleeps up to `d` (iceoryx2's node wait: returns early on a signal).
    pub fn wait(&self, d: Duration) {
        let _ = self.node.wait(d);
    }

    /// Whether the daemon's publisher is still connected and alive. A publisher
    /// that left without recording the end of its stream did not stop in order:
    /// any node creation (a restarted ergod, another tool) removes a dead node's
    /// ports, so "no publisher" alone does not say how it went.
    pub fn publisher_state(&self) -> PublisherState {
        let dynamic = self.service.dynamic_config();
        if dynamic.number_of_publishers() == 0 {
            return match read_stream_end(&self.dir, &self.name) {
                Some(last_cycle) => PublisherState::Ended { last_cycle },
                None => PublisherState::Vanished,
            };
        }
        let mut owners = Vec::new();
        dynamic.list_publishers(|p| {
            owners.push(p.node_id);
            CallbackProgression::Continue
        });
        let mut dead = false;
        let _ = Node::<ipc::Service>::list(self.node.config(), |n| {
            if let NodeState::Dead(v) = &n {
                dead |= owners.contains(v.id());
            }
            CallbackProgression::Continue
        });
        if dead {
            PublisherState::Dead
        } else {
            PublisherState::Alive
        }
    }
}

/// An iceoryx2 telemetry publisher. Implements the loop's [`TelemetrySink`], but
/// iceoryx2 0.10 allocates one small shared-state object per `loan_uninit` (its
/// `SampleMutUninit` holds an `ArcThreadSafetyPolicy::new(..)`; measured in
/// `tests/publish_alloc.rs`), so the daemon does not call it from the loop thread:
/// the loop hands samples to a [`TelemetryRelay`] and the `ergod-telemetry` thread
/// publishes them ([`spawn_relay_thread`]). Never blocks (safe overflow).
pub struct TelemetryPublisher {
    // Field order: the port before the service before the node.
    port: TelemetryPort,
    service: TelemetryService,
    _node: IpcNode,
    stats: Arc<PublisherStats>,
}

/// Counters of the telemetry path, readable from any thread (relaxed atomics).
#[derive(Debug, Default)]
pub struct PublisherStats {
    /// Samples handed to iceoryx2.
    pub sent: AtomicU64,
    /// Loan or send failures.
    pub failures: AtomicU64,
    /// Samples the loop could not hand to the relay (its ring was full).
    pub relay_dropped: AtomicU64,
}

impl TelemetryPublisher {
    /// Creates node, service and publisher; call on the thread that will publish.
    pub fn new(
        dir: &RuntimeDir,
        node_name: &str,
        service: &str,
        stats: Arc<PublisherStats>,
    ) -> Result<Self, IpcError> {
        let (node, _) = create_node(dir, node_name)?;
        let (service, port) = telemetry_publisher(&node, service)?;
        Ok(TelemetryPublisher {
            port,
            service,
            _node: node,
            stats,
        })
    }

    /// Subscribers connected to the service now.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// The port itself (tests).
    #[doc(hidden)]
    pub fn port_for_tests(&self) -> &TelemetryPort {
        &self.port
    }

    /// Makes pending subscriber connections now.
    pub fn update_connections(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = self.port.update_connections();
    }
}

impl TelemetrySink for TelemetryPublisher {
    fn publish(&mut self, sample: &TelemetrySample) {
        let ok = match self.port.loan_uninit() {
            Ok(s) => s.write_payload(*sample).send().is_ok(),
            Err(_) => false,
        };
        let counter = if ok {
            &self.stats.sent
        } else {
            &self.stats.failures
        };
        counter.fetch_add(1, Ordering::Relaxed);
    }
}

/// Samples the relay ring holds: 2 s at 2 kHz.
pub const RELAY_CAPACITY: usize = 4096;

/// The loop thread's end of the telemetry path: a preallocated lock-free SPSC ring.
/// `publish` copies the sample in, with the count of samples dropped so far in its
/// `relay_dropped` field (no allocation, no lock, no syscall), or, when the relay
/// thread is behind, drops it and counts.
pub struct TelemetryRelay {
    tx: rtrb::Producer<TelemetrySample>,
    stats: Arc<PublisherStats>,
    /// The loop thread's own count (the atomic is for the supervisor).
    dropped: u64,
}

impl TelemetrySink for TelemetryRelay {
    fn publish(&mut self, sample: &TelemetrySample) {
        let mut s = *sample;
        s.relay_dropped = self.dropped;
        if self.tx.push(s).is_err() {
            self.dropped += 1;
            self.stats.relay_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A relay ring: the loop's sink and the consumer for [`spawn_relay_thread`].
pub fn relay(stats: Arc<PublisherStats>) -> (TelemetryRelay, rtrb::Consumer<TelemetrySample>) {
    let (tx, rx) = rtrb::RingBuffer::new(RELAY_CAPACITY);
    (
        TelemetryRelay {
            tx,
            stats,
            dropped: 0,
        },
        rx,
    )
}

/// Starts the `ergod-telemetry` thread (normal priority): creates the iceoryx2 node
/// and publisher, reports set-up errors through the returned result, then drains the
/// ring every `poll` and publishes every sample, until the loop's end of the ring is
/// dropped and the ring is empty; then closes the publisher and records the end of
/// the stream (the last cycle) in the runtime directory, which is how tools tell an
/// orderly stop from a daemon that was killed.
pub fn spawn_relay_thread(
    dir: RuntimeDir,
    service: String,
    mut rx: rtrb::Consumer<TelemetrySample>,
    stats: Arc<PublisherStats>,
    poll: Duration,
) -> Result<std::thread::JoinHandle<()>, IpcError> {
    clear_stream_end(&dir, &service);
    crate::spawn_after_set_up("ergod-telemetry", move || {
        let mut publisher = TelemetryPublisher::new(&dir, "ergod-telemetry", &service, stats)?;
        Ok(move || {
            let mut last_cycle = None;
            loop {
                let mut n = 0;
                while let Ok(s) = rx.pop() {
                    publisher.publish(&s);
                    last_cycle = Some(s.cycle);
                    n += 1;
                }
                if n == 0 && rx.is_abandoned() {
                    break;
                }
                std::thread::sleep(poll);
            }
            // Everything the loop handed over is out. The mark first, then the port:
            // a subscriber that sees no publisher finds the mark.
            mark_stream_end(&dir, &service, last_cycle);
            drop(publisher);
        })
    })
}
