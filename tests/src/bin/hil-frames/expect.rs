//! What the peer may answer to a case: outcome codes, the expected verdicts and the
//! counters both sides predict.

use ergo_can_codec::{AliveCounter, AliveError, CanFrame, DecodeError, Message};

/// Outcome codes carried in verdict frames.
pub(crate) const OUT_ACCEPTED: u8 = 0;
pub(crate) const OUT_MISMATCH: u8 = 99;

pub(crate) fn decode_error_code(e: &DecodeError) -> u8 {
    match e {
        DecodeError::UnknownId { .. } => 10,
        DecodeError::WrongId { .. } => 11,
        DecodeError::ExtendedId => 12,
        DecodeError::WrongLength { .. } => 13,
        DecodeError::Crc { .. } => 14,
        DecodeError::OutOfRange { .. } => 15,
    }
}

pub(crate) fn alive_error_code(e: &AliveError) -> u8 {
    match e {
        AliveError::Repeated => 20,
        AliveError::Reordered { .. } => 21,
        AliveError::Jumped { .. } => 22,
    }
}

pub(crate) fn outcome_name(code: u8) -> &'static str {
    match code {
        OUT_ACCEPTED => "accepted",
        10 => "rejected: unknown id",
        11 => "rejected: wrong id",
        12 => "rejected: extended id",
        13 => "rejected: wrong length",
        14 => "rejected: CRC",
        15 => "rejected: out of range",
        20 => "rejected: alive counter repeated",
        21 => "rejected: alive counter reordered",
        22 => "rejected: alive counter jumped",
        OUT_MISMATCH => "decoded to a different message",
        _ => "unknown outcome",
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Expect {
    /// Decodes to this message, alive counter in sequence; echoed back re-encoded.
    Accept(Message),
    /// Rejected with this outcome code (codec error class or alive error class).
    Reject(u8),
    /// Not a protocol frame: echoed back verbatim.
    Raw,
}

#[derive(Clone, Debug)]
pub(crate) struct Case {
    pub(crate) name: String,
    pub(crate) frame: CanFrame,
    pub(crate) expect: Expect,
}

/// Counters the peer reports and this process predicts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Counts {
    pub(crate) accepted: u16,
    pub(crate) codec_rejected: u16,
    pub(crate) alive_rejected: u16,
    pub(crate) mismatches: u16,
}

impl Counts {
    pub(crate) fn expected(cases: &[Case]) -> Counts {
        let mut c = Counts::default();
        for case in cases {
            match case.expect {
                Expect::Accept(_) => c.accepted += 1,
                Expect::Reject(code) if code >= 20 => c.alive_rejected += 1,
                Expect::Reject(_) => c.codec_rejected += 1,
                Expect::Raw => {}
            }
        }
        c
    }

    pub(crate) fn to_bytes(self) -> [u8; 8] {
        let mut b = [0u8; 8];
        b[0..2].copy_from_slice(&self.accepted.to_le_bytes());
        b[2..4].copy_from_slice(&self.codec_rejected.to_le_bytes());
        b[4..6].copy_from_slice(&self.alive_rejected.to_le_bytes());
        b[6..8].copy_from_slice(&self.mismatches.to_le_bytes());
        b
    }

    pub(crate) fn from_bytes(b: &[u8]) -> Option<Counts> {
        if b.len() != 8 {
            return None;
        }
        let u = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        Some(Counts {
            accepted: u(0),
            codec_rejected: u(2),
            alive_rejected: u(4),
            mismatches: u(6),
        })
    }
}

/// Alive counters per protocol ID, so consecutive valid frames of one ID are in sequence.
#[derive(Default)]
pub(crate) struct Alive {
    pub(crate) next: Vec<(u16, AliveCounter)>,
}

impl Alive {
    pub(crate) fn take(&mut self, id: u16) -> AliveCounter {
        if let Some((_, c)) = self.next.iter_mut().find(|(i, _)| *i == id) {
            return c.advance();
        }
        self.next.push((id, AliveCounter::ZERO.next()));
        AliveCounter::ZERO
    }
}

pub(crate) fn alive(v: u8) -> AliveCounter {
    AliveCounter::from_nibble(v)
}
