//! Bus timing that vcan does not have: every frame seen or sent occupies the bus for its
//! worst-case air time (the codec's [`ergo_can_codec::busload`] formulas); frames the
//! simulator sends wait for a free bus, so an over-budget schedule shows up as growing
//! latency, a full transmit queue and a load above 100 %.

use ergo_can_codec::busload::{frame_time_worst_case_s, BusTiming, FrameFormat};
use ergo_can_codec::CanFrame;

/// Bus load and air-time statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BusStats {
    /// Load over the last complete window (fraction, 1.0 = 100 %).
    pub load_last_window: f64,
    /// Load averaged since start.
    pub load_mean: f64,
    /// Largest wait of a simulator frame for a free bus, s.
    pub max_tx_wait_s: f64,
    /// Frames accounted (both directions).
    pub frames: u64,
}

/// Air-time model of one CAN bus.
#[derive(Debug, Clone, Copy)]
pub struct BusModel {
    timing: BusTiming,
    window_ns: u64,
    busy_until_ns: u64,
    window_start_ns: u64,
    window_busy_ns: f64,
    total_busy_ns: f64,
    stats: BusStats,
}

impl BusModel {
    /// A bus with `timing`, reporting load over windows of `window_ns`.
    pub fn new(timing: BusTiming, window_ns: u64) -> Self {
        BusModel {
            timing,
            window_ns: window_ns.max(1),
            busy_until_ns: 0,
            window_start_ns: 0,
            window_busy_ns: 0.0,
            total_busy_ns: 0.0,
            stats: BusStats::default(),
        }
    }

    /// Worst-case air time of `frame`, ns.
    pub fn air_time_ns(&self, frame: &CanFrame) -> u64 {
        let fmt = if frame.fd {
            FrameFormat::Fd { brs: frame.brs }
        } else {
            FrameFormat::Classic
        };
        let bits_s = frame_time_worst_case_s(frame.len, fmt, &self.timing);
        // Extended IDs: 20 more bits plus up to 5 stuff bits (field notes §3.2).
        let ext = if frame.extended {
            25.0 / self.timing.nominal_bps
        } else {
            0.0
        };
        ((bits_s + ext) * 1e9).round() as u64
    }

    fn account(&mut self, start_ns: u64, air_ns: u64) {
        self.roll_window(start_ns);
        self.window_busy_ns += air_ns as f64;
        self.total_busy_ns += air_ns as f64;
        self.stats.frames += 1;
    }

    fn roll_window(&mut self, now_ns: u64) {
        while now_ns >= self.window_start_ns + self.window_ns {
            self.stats.load_last_window = self.window_busy_ns / self.window_ns as f64;
            self.window_start_ns += self.window_ns;
            self.window_busy_ns = 0.0;
        }
        if now_ns > 0 {
            self.stats.load_mean = self.total_busy_ns / now_ns as f64;
        }
    }

    /// A frame from another node was received at `now_ns` (it already used the bus).
    pub fn observe_rx(&mut self, frame: &CanFrame, now_ns: u64) {
        let air = self.air_time_ns(frame);
        let start = now_ns
            .saturating_sub(air)
            .max(self.busy_until_ns.min(now_ns));
        self.busy_until_ns = self.busy_until_ns.max(start + air);
        self.account(now_ns, air);
    }

    /// The simulator wants to send `frame` at `now_ns`: returns when its transmission
    /// completes (after waiting for a free bus).
    pub fn schedule_tx(&mut self, frame: &CanFrame, now_ns: u64) -> u64 {
        let air = self.air_time_ns(frame);
        let start = self.busy_until_ns.max(now_ns);
        let wait = (start - now_ns) as f64 * 1e-9;
        if wait > self.stats.max_tx_wait_s {
            self.stats.max_tx_wait_s = wait;
        }
        self.busy_until_ns = start + air;
        self.account(start, air);
        self.busy_until_ns
    }

    /// Updates the load figures at `now_ns`.
    pub fn tick(&mut self, now_ns: u64) {
        self.roll_window(now_ns);
    }

    /// Current statistics.
    pub fn stats(&self) -> BusStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ergo_can_codec::busload::{bus_load, ergometer_schedule, DEFAULT_HEARTBEAT_HZ};

    fn f8() -> CanFrame {
        CanFrame::new(0x181, &[0; 8]).unwrap()
    }

    #[test]
    fn classic_8_byte_frame_is_135_bits() {
        let b = BusModel::new(BusTiming::CLASSIC_1M, 1_000_000_000);
        assert_eq!(b.air_time_ns(&f8()), 135_000);
        let fd = BusModel::new(BusTiming::FD_1M_5M, 1_000_000_000);
        let t = fd.air_time_ns(&f8().into_fd());
        assert!((45_000..60_000).contains(&t), "{t}");
    }

    #[test]
    fn three_frames_per_cycle_at_2khz_is_81_percent() {
        let mut b = BusModel::new(BusTiming::CLASSIC_1M, 100_000_000);
        let period = 500_000;
        for k in 0..2000u64 {
            let t = k * period;
            b.observe_rx(&CanFrame::new(0x100, &[0; 8]).unwrap(), t + 135_000);
            b.schedule_tx(&f8(), t + 135_000);
            b.schedule_tx(&f8(), t + 135_000);
        }
        b.tick(2000 * period);
        let s = b.stats();
        assert!((s.load_last_window - 0.81).abs() < 0.001, "{s:?}");
        assert!((s.load_mean - 0.81).abs() < 0.001);
        // The second status waits for the first: one air time.
        assert!((s.max_tx_wait_s - 135e-6).abs() < 1e-9);
        // Agrees with the codec's schedule arithmetic (which adds heartbeats).
        let sched = bus_load(
            &ergometer_schedule(FrameFormat::Classic, DEFAULT_HEARTBEAT_HZ),
            2000.0,
            &BusTiming::CLASSIC_1M,
        );
        assert!(sched > 0.81 && sched < 0.84, "{sched}");
    }

    #[test]
    fn overload_shows_as_growing_wait() {
        let mut b = BusModel::new(BusTiming::CLASSIC_1M, 100_000_000);
        // 4 frames per 500 µs = 108 %: the backlog grows every cycle.
        for k in 0..1000u64 {
            for _ in 0..4 {
                b.schedule_tx(&f8(), k * 500_000);
            }
        }
        assert!(b.stats().max_tx_wait_s > 0.03, "{:?}", b.stats());
    }
}
