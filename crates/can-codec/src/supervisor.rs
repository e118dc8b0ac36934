//! Receive-side E2E supervision: decode + per-ID alive-counter check + counters, in one
//! allocation-free call for the real-time loop and the simulator.

use crate::alive::{AliveChecker, AliveError, AliveOk};
use crate::error::DecodeError;
use crate::frame::CanFrame;
use crate::ids;
use crate::messages::Message;

/// Why a received frame was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// Decoding failed (ID, length, CRC, range).
    Decode(DecodeError),
    /// Valid frame, but its alive counter is repeated / reordered / jumped.
    Alive {
        /// Frame ID.
        id: u16,
        /// Counter verdict.
        error: AliveError,
    },
}

impl core::fmt::Display for Rejection {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Rejection::Decode(e) => e.fmt(f),
            Rejection::Alive { id, error } => write!(f, "id 0x{id:03X}: {error}"),
        }
    }
}

/// Counts of accepted and rejected frames, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxCounters {
    /// Frames accepted (decoded and in sequence).
    pub accepted: u64,
    /// Frames lost according to the alive counters (gaps within tolerance).
    pub lost: u64,
    /// Unknown IDs (not part of the protocol).
    pub unknown_id: u64,
    /// Extended IDs.
    pub extended_id: u64,
    /// Wrong payload length.
    pub wrong_length: u64,
    /// CRC mismatch.
    pub crc: u64,
    /// Out-of-range field or reserved bit set.
    pub out_of_range: u64,
    /// Repeated alive counter (duplicate / replay).
    pub repeated: u64,
    /// Alive counter behind the last accepted one (reordered / stale replay).
    pub reordered: u64,
    /// Alive counter jumped beyond tolerance.
    pub jumped: u64,
}

impl RxCounters {
    /// All rejected frames (every reason).
    pub const fn rejected(&self) -> u64 {
        self.unknown_id
            + self.extended_id
            + self.wrong_length
            + self.crc
            + self.out_of_range
            + self.repeated
            + self.reordered
            + self.jumped
    }

    /// Rejected frames of protocol IDs (excludes unknown/extended IDs, which may be
    /// other traffic on a shared bus).
    pub const fn rejected_protocol(&self) -> u64 {
        self.wrong_length
            + self.crc
            + self.out_of_range
            + self.repeated
            + self.reordered
            + self.jumped
    }
}

/// Decoder plus one [`AliveChecker`] per protocol ID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxSupervisor {
    checkers: [AliveChecker; ids::ALL.len()],
    counters: RxCounters,
}

impl RxSupervisor {
    /// All checkers with the same `max_delta` (see [`AliveChecker::new`]).
    pub const fn new(max_delta: u8) -> Self {
        RxSupervisor {
            checkers: [AliveChecker::new(max_delta); ids::ALL.len()],
            counters: RxCounters {
                accepted: 0,
                lost: 0,
                unknown_id: 0,
                extended_id: 0,
                wrong_length: 0,
                crc: 0,
                out_of_range: 0,
                repeated: 0,
                reordered: 0,
                jumped: 0,
            },
        }
    }

    /// Decodes `frame`, checks its alive counter against the previous frame of the same
    /// ID and counts the outcome. Only `Ok` messages may be used.
    pub fn accept(&mut self, frame: &CanFrame) -> Result<Message, Rejection> {
        let msg = match Message::decode(frame) {
            Ok(m) => m,
            Err(e) => {
                let c = &mut self.counters;
                match e {
                    DecodeError::UnknownId { .. } | DecodeError::WrongId { .. } => {
                        c.unknown_id += 1
                    }
                    DecodeError::ExtendedId => c.extended_id += 1,
                    DecodeError::WrongLength { .. } => c.wrong_length += 1,
                    DecodeError::Crc { .. } => c.crc += 1,
                    DecodeError::OutOfRange { .. } => c.out_of_range += 1,
                }
                return Err(Rejection::Decode(e));
            }
        };
        let id = msg.id();
        let Some(idx) = ids::index_of(id) else {
            // Unreachable for decoded messages; counted rather than trusted.
            self.counters.unknown_id += 1;
            return Err(Rejection::Decode(DecodeError::UnknownId { id: id as u32 }));
        };
        match self.checkers[idx].check(msg.alive()) {
            Ok(ok) => {
                self.counters.accepted += 1;
                if let AliveOk::InSequence { lost } = ok {
                    self.counters.lost += lost as u64;
                }
                Ok(msg)
            }
            Err(error) => {
                let c = &mut self.counters;
                match error {
                    AliveError::Repeated => c.repeated += 1,
                    AliveError::Reordered { .. } => c.reordered += 1,
                    AliveError::Jumped { .. } => c.jumped += 1,
                }
                Err(Rejection::Alive { id, error })
            }
        }
    }

    /// Ends a control cycle: ages every checker (see [`AliveChecker::tick`]).
    pub fn tick(&mut self) {
        for c in &mut self.checkers {
            c.tick();
        }
    }

    /// The checker of a protocol ID.
    pub fn checker(&self, id: u16) -> Option<&AliveChecker> {
        ids::index_of(id).map(|i| &self.checkers[i])
    }

    /// Cycles since the last accepted frame of `id` (`u32::MAX` if never or unknown).
    pub fn age_cycles(&self, id: u16) -> u32 {
        self.checker(id).map_or(u32::MAX, |c| c.age_cycles())
    }

    /// Counters so far.
    pub const fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Forgets all counter histories (e.g. after a drive reset); keeps the counts.
    pub fn resync(&mut self) {
        for c in &mut self.checkers {
            c.reset();
        }
    }
}

impl Default for RxSupervisor {
    fn default() -> Self {
        RxSupervisor::new(3)
    }
}

/// Transmit side: one alive counter per protocol ID.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxAlive {
    next: [crate::AliveCounter; ids::ALL.len()],
}

impl TxAlive {
    /// All counters at 0.
    pub const fn new() -> Self {
        TxAlive {
            next: [crate::AliveCounter::ZERO; ids::ALL.len()],
        }
    }

    /// The counter to put in the next frame on `id`, advancing it. Unknown IDs get 0.
    pub fn next(&mut self, id: u16) -> crate::AliveCounter {
        match ids::index_of(id) {
            Some(i) => self.next[i].advance(),
            None => crate::AliveCounter::ZERO,
        }
    }
}
