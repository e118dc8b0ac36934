//! Fixed-bucket latency histograms: recorded by the loop thread with relaxed atomic
//! adds (no lock, no allocation), read by any other thread at any time.
//!
//! Buckets are log-linear (HDR-style): values below 16 ns exactly, above that 16
//! sub-buckets per power of two, i.e. a relative resolution of 1/16 (6.25 %), up to
//! 2^36 ns (68 s); larger values land in the last bucket. The exact maximum, count and
//! sum are kept beside the buckets.

use core::sync::atomic::{AtomicU64, Ordering};

const SUB_BITS: u32 = 4;
const SUB: usize = 1 << SUB_BITS;
const MAX_SHIFT: usize = 32;
/// Number of buckets.
pub const BUCKETS: usize = SUB + (MAX_SHIFT + 1) * SUB;

/// Bucket index of a value in ns.
pub const fn bucket_of(v: u64) -> usize {
    if v < SUB as u64 {
        return v as usize;
    }
    let msb = 63 - v.leading_zeros();
    let shift = (msb - SUB_BITS) as usize;
    if shift > MAX_SHIFT {
        return BUCKETS - 1;
    }
    let sub = ((v >> shift) as usize) & (SUB - 1);
    SUB + shift * SUB + sub
}

/// Smallest value (ns) that falls into bucket `i`.
pub const fn bucket_lower(i: usize) -> u64 {
    if i < SUB {
        return i as u64;
    }
    let shift = (i - SUB) / SUB;
    let sub = ((i - SUB) % SUB) as u64;
    (SUB as u64 + sub) << shift
}

/// Largest value (ns) that falls into bucket `i`.
pub const fn bucket_upper(i: usize) -> u64 {
    if i + 1 >= BUCKETS {
        u64::MAX
    } else {
        bucket_lower(i + 1) - 1
    }
}

/// A concurrent histogram of durations in ns. One writer (the loop), many readers.
pub struct Histogram {
    buckets: [AtomicU64; BUCKETS],
    count: AtomicU64,
    sum: AtomicU64,
    max: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl core::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = self.snapshot();
        f.debug_struct("Histogram")
            .field("count", &s.count)
            .field("max", &s.max)
            .finish()
    }
}

impl Histogram {
    /// An empty histogram.
    pub const fn new() -> Self {
        #[allow(clippy::declare_interior_mutable_const)]
        const Z: AtomicU64 = AtomicU64::new(0);
        Histogram {
            buckets: [Z; BUCKETS],
            count: AtomicU64::new(0),
            sum: AtomicU64::new(0),
            max: AtomicU64::new(0),
        }
    }

    /// Records one value (ns). Wait-free.
    pub fn record(&self, v: u64) {
        self.buckets[bucket_of(v)].fetch_add(1, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
        self.sum.fetch_add(v, Ordering::Relaxed);
        self.max.fetch_max(v, Ordering::Relaxed);
    }

    /// Clears everything (e.g. after warm-up). Racy against a concurrent `record` by
    /// at most the values recorded meanwhile.
    pub fn reset(&self) {
        for b in &self.buckets {
            b.store(0, Ordering::Relaxed);
        }
        self.count.store(0, Ordering::Relaxed);
        self.sum.store(0, Ordering::Relaxed);
        self.max.store(0, Ordering::Relaxed);
    }

    /// A consistent-enough copy for reporting (allocates: not for the loop thread).
    pub fn snapshot(&self) -> HistogramSnapshot {
        let buckets: Vec<u64> = self
            .buckets
            .iter()
            .map(|b| b.load(Ordering::Relaxed))
            .collect();
        HistogramSnapshot {
            count: buckets.iter().sum(),
            sum: self.sum.load(Ordering::Relaxed),
            max: self.max.load(Ordering::Relaxed),
            buckets,
        }
    }
}

/// A copy of a [`Histogram`] with percentile queries.
#[derive(Debug, Clone, PartialEq)]
pub struct HistogramSnapshot {
    /// Number of values.
    pub count: u64,
    /// Sum of all values, ns.
    pub sum: u64,
    /// Exact maximum, ns.
    pub max: u64,
    /// Counts per bucket.
    pub buckets: Vec<u64>,
}

impl HistogramSnapshot {
    /// The value at quantile `q` (0..=1), ns: the upper edge of the bucket holding the
    /// q-th value, capped at the exact maximum (so it never under-reports).
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let q = q.clamp(0.0, 1.0);
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (i, &c) in self.buckets.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return bucket_upper(i).min(self.max);
            }
        }
        self.max
    }

    /// Mean, ns (0 when empty).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum as f64 / self.count as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_contiguous_and_monotonic() {
        for i in 0..BUCKETS - 1 {
            assert_eq!(bucket_upper(i) + 1, bucket_lower(i + 1), "bucket {i}");
            assert_eq!(bucket_of(bucket_lower(i)), i);
            assert_eq!(bucket_of(bucket_upper(i)), i);
        }
        assert_eq!(bucket_of(u64::MAX), BUCKETS - 1);
    }

    #[test]
    fn relative_error_is_bounded() {
        for v in [17u64, 100, 999, 12_345, 500_000, 20_000_000, 60_000_000_000] {
            let i = bucket_of(v);
            let width = bucket_upper(i) - bucket_lower(i) + 1;
            assert!(
                width as f64 / bucket_lower(i) as f64 <= 1.0 / 16.0 + 1e-12,
                "{v}"
            );
        }
    }

    #[test]
    fn quantiles_of_a_known_distribution() {
        let h = Histogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000); // 1 µs .. 1 ms
        }
        let s = h.snapshot();
        assert_eq!(s.count, 1000);
        assert_eq!(s.max, 1_000_000);
        let p50 = s.quantile(0.5) as f64;
        assert!((p50 - 500_000.0).abs() / 500_000.0 < 0.07, "{p50}");
        let p99 = s.quantile(0.99) as f64;
        assert!((p99 - 990_000.0).abs() / 990_000.0 < 0.07, "{p99}");
        assert_eq!(s.quantile(1.0), 1_000_000);
        assert!((s.mean() - 500_500.0).abs() < 1e-6);
        h.reset();
        assert_eq!(h.snapshot().count, 0);
        assert_eq!(h.snapshot().quantile(0.5), 0);
    }
}
