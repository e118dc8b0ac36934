//! Reading a receive queue once per cycle, and its drops (`SO_RXQ_OVFL`) to report as
//! faults with the start backlog excused: one rule for every [`crate::RollerIo`].
//!
//! ergod opens its sockets, then takes a while (seconds in a slow VM) before the loop
//! first reads them, while the drives already send: the queue overflows before cycle
//! 0. The kernel reports those drops only with the frames queued after them, which the
//! loop reads in its first cycles; they are the start's, not an overload of the loop.

use core::time::Duration;

use ergo_can_codec::CanFrame;
use ergo_drivers::{BusErrorFlags, CanTransport, FrameOrigin, Received, RecvError};

use crate::io::{BusFeedback, IoCounters};

/// Most received items processed per cycle (bounds the cycle's work; the rest wait
/// for the next cycle and then count as stale/lost if they keep piling up).
pub const MAX_RX_PER_CYCLE: usize = 64;

/// A frame taken off a receive queue.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Taken {
    pub frame: CanFrame,
    /// How long it waited in the queue, ns (when the transport stamps frames).
    pub age_ns: Option<u64>,
    /// Its receive time, ns on the transport's clock.
    pub rx_ns: Option<u64>,
}

/// One cycle's read of one receive queue: at most [`MAX_RX_PER_CYCLE`] items; bus-error
/// events go into the bus feedback, our own echoed frames are skipped (own-message
/// reception: not a second master), errors are counted.
#[derive(Debug)]
pub(crate) struct QueueRead {
    now: Option<Duration>,
    items: usize,
    emptied: bool,
}

impl QueueRead {
    /// Starts a read of `t`'s queue.
    pub(crate) fn start<T: CanTransport>(t: &T) -> Self {
        QueueRead {
            now: t.timestamp_now(),
            items: 0,
            emptied: false,
        }
    }

    /// The next frame of this cycle's read, or `None` when the queue is empty, the
    /// link is gone or the cycle's budget is spent.
    pub(crate) fn next<T: CanTransport>(
        &mut self,
        t: &mut T,
        bus: &mut BusFeedback,
        counters: &mut IoCounters,
    ) -> Option<Taken> {
        while self.items < MAX_RX_PER_CYCLE {
            self.items += 1;
            match t.try_recv() {
                Ok(Some(Received::Frame {
                    frame,
                    timestamp,
                    origin,
                })) => {
                    if origin == FrameOrigin::OwnEcho {
                        continue;
                    }
                    counters.rx_frames += 1;
                    let age_ns = match (self.now, timestamp) {
                        (Some(n), Some(t)) => Some(n.saturating_sub(t).as_nanos() as u64),
                        _ => None,
                    };
                    return Some(Taken {
                        frame,
                        age_ns,
                        rx_ns: timestamp.map(|t| t.as_nanos() as u64),
                    });
                }
                Ok(Some(Received::BusError(ev))) => {
                    counters.bus_events += 1;
                    bus.bus_off |= ev.flags.contains(BusErrorFlags::BUS_OFF);
                    bus.error_passive |= ev.flags.contains(BusErrorFlags::ERROR_PASSIVE);
                }
                Ok(None) => {
                    self.emptied = true;
                    break;
                }
                Err(RecvError::Disconnected | RecvError::NetworkDown) => {
                    // Nothing more will come this cycle; staleness does the rest.
                    counters.bus_events += 1;
                    break;
                }
                Err(_) => counters.bus_events += 1,
            }
        }
        self.items = MAX_RX_PER_CYCLE;
        None
    }

    /// Ends the read: the queue's drops that are a fault (see [`OverflowWatch`]).
    pub(crate) fn finish<T: CanTransport>(self, t: &T, watch: &mut OverflowWatch) -> u64 {
        watch.after_read(t.counters().rx_overflow_dropped, self.emptied)
    }
}

/// Loop periods a stream's two frames span: the loop's `cycles` between them, or more
/// where their receive times say so (the loop skipped periods after missed deadlines,
/// or the sender's frames were lost in a burst). Receive times jitter by a fraction of
/// a period, so their span is rounded to the nearest period; the encoder checks' 1.5×
/// margin covers the half period this may miss. One rule for both roller I/Os.
pub(crate) fn periods_spanned(
    cycles: u64,
    rx_ns: Option<u64>,
    prev_rx_ns: Option<u64>,
    period_ns: u64,
) -> u64 {
    match (rx_ns, prev_rx_ns) {
        (Some(now), Some(prev)) if now > prev && period_ns > 0 => {
            cycles.max((now - prev + period_ns / 2) / period_ns)
        }
        _ => cycles,
    }
}

/// Where the loop is in reading what queued before it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Backlog {
    /// Reading the backlog: drops reported are the start's (for at most
    /// `max_backlog_reads` reads, so a queue that never empties still reports).
    Draining { reads: u64 },
    /// The queue was empty once; the next read's frames were queued after that and
    /// carry the start's final drop count.
    CaughtUp,
    /// Every drop reported from now on is a fault.
    Live,
}

/// One receive queue's drop count, as the loop reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct OverflowWatch {
    seen: u64,
    backlog: Backlog,
    max_backlog_reads: u64,
}

impl OverflowWatch {
    /// A queue whose start backlog is excused for at most `max_backlog_reads` reads.
    pub(crate) const fn new(max_backlog_reads: u64) -> Self {
        OverflowWatch {
            seen: 0,
            backlog: Backlog::Draining { reads: 0 },
            max_backlog_reads,
        }
    }

    /// After a read: `dropped` is the transport's drop count, `emptied` whether the
    /// read found the queue empty. Returns the drops that are a fault.
    pub(crate) fn after_read(&mut self, dropped: u64, emptied: bool) -> u64 {
        self.backlog = match self.backlog {
            Backlog::Live => Backlog::Live,
            b => {
                self.seen = dropped;
                match b {
                    Backlog::Draining { .. } if emptied => Backlog::CaughtUp,
                    Backlog::Draining { reads } if reads < self.max_backlog_reads => {
                        Backlog::Draining { reads: reads + 1 }
                    }
                    _ => Backlog::Live,
                }
            }
        };
        let new = dropped.saturating_sub(self.seen);
        self.seen = dropped;
        new
    }

    /// The drop count so far.
    pub(crate) const fn dropped(&self) -> u64 {
        self.seen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_told_until_the_queue_first_empties_and_one_read_after_are_excused() {
        let mut w = OverflowWatch::new(10);
        assert_eq!(w.after_read(40, false), 0);
        assert_eq!(w.after_read(44, true), 0);
        assert_eq!(w.after_read(44, false), 0);
        assert_eq!(w.after_read(45, true), 1);
        assert_eq!(w.dropped(), 45);
    }

    #[test]
    fn receive_times_add_the_periods_the_loop_skipped_rounded_to_the_nearest() {
        const P: u64 = 1_000_000;
        // No receive times: the loop's own count.
        assert_eq!(periods_spanned(1, None, Some(0), P), 1);
        // Jitter of a fraction of a period changes nothing.
        assert_eq!(
            periods_spanned(1, Some(10 * P + 400_000), Some(9 * P), P),
            1
        );
        assert_eq!(
            periods_spanned(1, Some(10 * P), Some(9 * P + 400_000), P),
            1
        );
        // Four skipped periods: five, whichever way the stamps jitter.
        assert_eq!(
            periods_spanned(1, Some(15 * P + 300_000), Some(10 * P), P),
            5
        );
        assert_eq!(
            periods_spanned(1, Some(15 * P - 300_000), Some(10 * P), P),
            5
        );
        // Never fewer than the loop counted; a clock that went back is ignored.
        assert_eq!(periods_spanned(3, Some(11 * P), Some(10 * P), P), 3);
        assert_eq!(periods_spanned(2, Some(9 * P), Some(10 * P), P), 2);
        assert_eq!(
            periods_spanned(u64::MAX, Some(11 * P), Some(10 * P), P),
            u64::MAX
        );
    }

    #[test]
    fn a_queue_that_never_empties_reports_after_the_bound() {
        let mut w = OverflowWatch::new(2);
        assert_eq!(w.after_read(10, false), 0);
        assert_eq!(w.after_read(20, false), 0);
        assert_eq!(w.after_read(30, false), 0);
        assert_eq!(w.after_read(31, false), 1);
    }
}
