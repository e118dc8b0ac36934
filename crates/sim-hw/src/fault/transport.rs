//! [`FaultyTransport`]: the decorator applying frame faults in simulated time, its
//! per-direction queues and its counters.

use super::mangle::make_out_of_range;
use super::script::{Direction, FaultAction, FaultItem, FaultScript, FrameAction};
use ergo_can_codec::CanFrame;
use ergo_drivers::{CanTransport, FrameOrigin, Received, RecvError, SendError, TransportCounters};
use std::collections::VecDeque;
use std::time::Duration;

/// What the decorator did, per action.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InjectionCounters {
    /// Frames dropped.
    pub dropped: u64,
    /// Frames delayed.
    pub delayed: u64,
    /// Extra copies sent.
    pub duplicated: u64,
    /// Frames held back and swapped.
    pub reordered: u64,
    /// Frames with a flipped bit.
    pub corrupted: u64,
    /// Frames with an out-of-range field (CRC valid).
    pub out_of_range: u64,
    /// Frames replaced by the previous one of their ID.
    pub replayed: u64,
    /// Frames lost because the decorator's own queue was full.
    pub queue_overflow: u64,
}

const QUEUE_CAP: usize = 256;
const LAST_SLOTS: usize = 16;

#[derive(Debug)]
struct Lane {
    /// (release time, sequence, frame), sorted by release time then sequence.
    queue: VecDeque<(u64, u64, Received)>,
    held: Option<Received>,
    last: [(u32, Option<CanFrame>); LAST_SLOTS],
    seq: u64,
}

impl Lane {
    fn new() -> Self {
        Lane {
            queue: VecDeque::with_capacity(QUEUE_CAP),
            held: None,
            last: [(u32::MAX, None); LAST_SLOTS],
            seq: 0,
        }
    }

    fn push(&mut self, release_ns: u64, item: Received, c: &mut InjectionCounters) {
        if self.queue.len() >= QUEUE_CAP {
            c.queue_overflow += 1;
            return;
        }
        self.seq += 1;
        let pos = self
            .queue
            .iter()
            .rposition(|e| e.0 <= release_ns)
            .map_or(0, |p| p + 1);
        self.queue.insert(pos, (release_ns, self.seq, item));
    }

    fn pop_ready(&mut self, now_ns: u64) -> Option<Received> {
        if self.queue.front().is_some_and(|e| e.0 <= now_ns) {
            self.queue.pop_front().map(|e| e.2)
        } else {
            None
        }
    }

    fn remember(&mut self, f: &CanFrame) -> Option<CanFrame> {
        if let Some(e) = self.last.iter_mut().find(|e| e.0 == f.id) {
            return e.1.replace(*f);
        }
        // New ID: take the next slot round-robin (the protocol has 10 IDs).
        let slot = (self.seq as usize) % LAST_SLOTS;
        let slot = self
            .last
            .iter()
            .position(|e| e.0 == u32::MAX)
            .unwrap_or(slot);
        self.last[slot] = (f.id, Some(*f));
        None
    }
}

/// A [`CanTransport`] decorator applying the frame faults of a [`FaultScript`] in
/// simulated time. The owner sets the time ([`FaultyTransport::set_time_ns`]) and calls
/// [`FaultyTransport::pump`] regularly so delayed frames go out.
#[derive(Debug)]
pub struct FaultyTransport<T> {
    inner: T,
    faults: Vec<FaultItem>,
    now_ns: u64,
    tx: Lane,
    rx: Lane,
    counters: InjectionCounters,
    corrupt_bit: u8,
}

impl<T: CanTransport> FaultyTransport<T> {
    /// Wraps `inner` with the frame faults of `script` (other faults are ignored here).
    pub fn new(inner: T, script: &FaultScript) -> Self {
        FaultyTransport {
            inner,
            faults: script.frame_faults(),
            now_ns: 0,
            tx: Lane::new(),
            rx: Lane::new(),
            counters: InjectionCounters::default(),
            corrupt_bit: 0,
        }
    }

    /// The wrapped transport.
    pub fn inner(&self) -> &T {
        &self.inner
    }
    /// The wrapped transport, mutably.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }
    /// Unwraps.
    pub fn into_inner(self) -> T {
        self.inner
    }
    /// What was injected so far.
    pub fn injection_counters(&self) -> InjectionCounters {
        self.counters
    }
    /// Adds frame faults at run time.
    pub fn add_faults(&mut self, script: &FaultScript) {
        self.faults.extend(script.frame_faults());
    }

    /// Sets the simulated time used for the fault windows and delays.
    pub fn set_time_ns(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
    }

    /// Sends frames whose delay has expired, and releases a reorder-held frame once its
    /// window closed. Returns the number sent.
    pub fn pump(&mut self) -> usize {
        self.flush_held(Direction::Tx);
        let mut n = 0;
        while let Some(item) = self.tx.pop_ready(self.now_ns) {
            if let Received::Frame { frame, .. } = item {
                let _ = self.inner.send(&frame);
                n += 1;
            }
        }
        n
    }

    fn flush_held(&mut self, dir: Direction) {
        let lane = match dir {
            Direction::Tx => &mut self.tx,
            Direction::Rx => &mut self.rx,
        };
        if let Some(Received::Frame { frame, .. }) = lane.held {
            let still = self.faults.iter().any(|f| {
                f.active(self.now_ns)
                    && matches!(f.action, FaultAction::Frame(FrameAction::Reorder, t) if t.matches(dir, frame.id))
            });
            if !still {
                let item = lane.held.take().unwrap();
                lane.push(self.now_ns, item, &mut self.counters);
            }
        }
    }

    fn active_action(&self, dir: Direction, id: u32) -> Option<FrameAction> {
        self.faults.iter().find_map(|f| match f.action {
            FaultAction::Frame(a, t) if f.active(self.now_ns) && t.matches(dir, id) => Some(a),
            _ => None,
        })
    }

    /// Applies the active fault (if any) to one frame and queues the result.
    fn process(&mut self, dir: Direction, item: Received) {
        let now = self.now_ns;
        let Received::Frame {
            frame,
            timestamp,
            origin,
        } = item
        else {
            let lane = if dir == Direction::Tx {
                &mut self.tx
            } else {
                &mut self.rx
            };
            lane.push(now, item, &mut self.counters);
            return;
        };
        let action = self.active_action(dir, frame.id);
        let lane = if dir == Direction::Tx {
            &mut self.tx
        } else {
            &mut self.rx
        };
        let prev = lane.remember(&frame);
        let mk = |f: CanFrame| Received::Frame {
            frame: f,
            timestamp,
            origin,
        };
        let c = &mut self.counters;
        match action {
            None => lane.push(now, mk(frame), c),
            Some(FrameAction::Drop) => c.dropped += 1,
            Some(FrameAction::Delay(by)) => {
                c.delayed += 1;
                lane.push(now + by, mk(frame), c);
            }
            Some(FrameAction::Duplicate) => {
                c.duplicated += 1;
                lane.push(now, mk(frame), c);
                lane.push(now, mk(frame), c);
            }
            Some(FrameAction::Reorder) => match lane.held.take() {
                None => lane.held = Some(mk(frame)),
                Some(held) => {
                    c.reordered += 1;
                    lane.push(now, mk(frame), c);
                    lane.push(now, held, c);
                }
            },
            Some(FrameAction::Corrupt) => {
                c.corrupted += 1;
                let mut f = frame;
                let n = (f.len as usize).max(1);
                // Walk the flipped bit through the payload so every position is exercised.
                let bit = self.corrupt_bit as usize % (n * 8);
                self.corrupt_bit = self.corrupt_bit.wrapping_add(13);
                f.data[bit / 8] ^= 1 << (bit % 8);
                lane.push(now, mk(f), c);
            }
            Some(FrameAction::OutOfRange) => {
                c.out_of_range += 1;
                let mut f = frame;
                make_out_of_range(&mut f);
                lane.push(now, mk(f), c);
            }
            Some(FrameAction::Replay) => match prev {
                Some(old) => {
                    c.replayed += 1;
                    lane.push(now, mk(old), c);
                }
                None => lane.push(now, mk(frame), c),
            },
        }
    }
}

impl<T: CanTransport> CanTransport for FaultyTransport<T> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), SendError> {
        if let Err(e) = frame.validate() {
            return Err(SendError::InvalidFrame(e));
        }
        self.process(
            Direction::Tx,
            Received::Frame {
                frame: *frame,
                timestamp: Some(Duration::from_nanos(self.now_ns)),
                origin: FrameOrigin::Wire,
            },
        );
        self.pump();
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<Received>, RecvError> {
        // Pull everything the inner transport has, through the fault stage.
        loop {
            match self.inner.try_recv() {
                Ok(Some(item)) => self.process(Direction::Rx, item),
                Ok(None) => break,
                Err(e) => {
                    if self.rx.queue.is_empty() {
                        return Err(e);
                    }
                    break;
                }
            }
        }
        self.flush_held(Direction::Rx);
        Ok(self.rx.pop_ready(self.now_ns))
    }

    fn counters(&self) -> TransportCounters {
        self.inner.counters()
    }

    fn supports_fd(&self) -> bool {
        self.inner.supports_fd()
    }
}
