//! Where the loop puts its per-cycle [`TelemetrySample`]: a trait, so the daemon can
//! publish over iceoryx2 (loan/send, safe overflow) and tests can keep every sample.

use ergo_telemetry::TelemetrySample;

/// Receives one sample per cycle, on the loop thread: implementations must not block,
/// allocate or lock (iceoryx2 `loan_uninit` + `send` with safe overflow qualifies).
/// Failures are the sink's business (count them); the loop never waits for a sink.
pub trait TelemetrySink {
    /// Publishes `sample`.
    fn publish(&mut self, sample: &TelemetrySample);
}

impl<S: TelemetrySink + ?Sized> TelemetrySink for &mut S {
    fn publish(&mut self, sample: &TelemetrySample) {
        (**self).publish(sample)
    }
}

/// Discards every sample.
#[derive(Debug, Default, Clone, Copy)]
pub struct NullSink;

impl TelemetrySink for NullSink {
    fn publish(&mut self, _sample: &TelemetrySample) {}
}

/// Keeps the last `capacity` samples in a ring allocated once up front (tests,
/// benchmarks). `publish` never allocates.
#[derive(Debug, Clone)]
pub struct RingSink {
    buf: Vec<TelemetrySample>,
    next: usize,
    total: u64,
}

impl RingSink {
    /// A ring of `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Self {
        RingSink {
            buf: vec![TelemetrySample::EMPTY; capacity.max(1)],
            next: 0,
            total: 0,
        }
    }
    /// Samples published so far.
    pub fn total(&self) -> u64 {
        self.total
    }
    /// The most recent sample.
    pub fn last(&self) -> Option<&TelemetrySample> {
        if self.total == 0 {
            None
        } else {
            let i = (self.next + self.buf.len() - 1) % self.buf.len();
            Some(&self.buf[i])
        }
    }
    /// The retained samples, oldest first (allocates; not for the loop thread).
    pub fn samples(&self) -> Vec<TelemetrySample> {
        let n = (self.total.min(self.buf.len() as u64)) as usize;
        let start = (self.next + self.buf.len() - n) % self.buf.len();
        (0..n)
            .map(|k| self.buf[(start + k) % self.buf.len()])
            .collect()
    }
    /// Forgets every sample (keeps the storage).
    pub fn clear(&mut self) {
        self.next = 0;
        self.total = 0;
    }
}

impl TelemetrySink for RingSink {
    fn publish(&mut self, sample: &TelemetrySample) {
        self.buf[self.next] = *sample;
        self.next = (self.next + 1) % self.buf.len();
        self.total += 1;
    }
}
