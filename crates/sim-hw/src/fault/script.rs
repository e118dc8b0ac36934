//! What a fault script holds: the injectable faults, the frames they hit, their
//! timing, and the script itself.

use ergo_can_codec::{ids, Side};

/// Which frames a frame fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameTarget {
    /// Roller status of one side or both.
    Status(Option<Side>),
    /// Drive heartbeats.
    Heartbeat,
    /// Fault reports.
    FaultReport,
    /// Everything the simulator sends.
    AllTx,
    /// Velocity commands.
    Command,
    /// Drive control.
    Control,
    /// Drive config.
    Config,
    /// Host heartbeat.
    HostHeartbeat,
    /// Everything the simulator receives.
    AllRx,
    /// Both directions, every frame.
    All,
}

/// Direction of a frame relative to the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Sent by the simulator (drive → host).
    Tx,
    /// Received by the simulator (host → drive).
    Rx,
}

impl FrameTarget {
    pub(super) fn matches(self, dir: Direction, id: u32) -> bool {
        let id16 = id as u16;
        match self {
            FrameTarget::All => true,
            FrameTarget::AllTx => dir == Direction::Tx,
            FrameTarget::AllRx => dir == Direction::Rx,
            FrameTarget::Status(None) => {
                id16 == ids::ROLLER_STATUS_RIGHT || id16 == ids::ROLLER_STATUS_LEFT
            }
            FrameTarget::Status(Some(s)) => id16 == s.status_id(),
            FrameTarget::Heartbeat => {
                id16 == ids::DRIVE_HEARTBEAT_RIGHT || id16 == ids::DRIVE_HEARTBEAT_LEFT
            }
            FrameTarget::FaultReport => {
                id16 == ids::FAULT_REPORT_RIGHT || id16 == ids::FAULT_REPORT_LEFT
            }
            FrameTarget::Command => id16 == ids::VELOCITY_COMMAND,
            FrameTarget::Control => id16 == ids::DRIVE_CONTROL,
            FrameTarget::Config => id16 == ids::DRIVE_CONFIG,
            FrameTarget::HostHeartbeat => id16 == ids::HOST_HEARTBEAT,
        }
    }
}

/// What a frame fault does to each matching frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameAction {
    /// The frame is lost.
    Drop,
    /// The frame arrives late by this many ns.
    Delay(u64),
    /// The frame is sent twice (second copy identical: a repeated alive counter).
    Duplicate,
    /// Consecutive matching frames are swapped.
    Reorder,
    /// One payload bit flipped (the CRC no longer matches).
    Corrupt,
    /// A field set to an invalid value and the CRC resealed, so only range checks catch it.
    OutOfRange,
    /// The previous frame of the same ID is sent instead (stale alive counter).
    Replay,
}

/// Any injectable fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultAction {
    /// A frame fault.
    Frame(FrameAction, FrameTarget),
    /// Encoder count frozen.
    StuckEncoder(Option<Side>),
    /// Moment sensor pinned at +range.
    MomentSaturate(Option<Side>),
    /// Moment sensor offset jumps by this many N·m.
    MomentJump(Option<Side>, f64),
    /// Drive latches an over-current fault.
    DriveFault(Option<Side>),
    /// The whole simulator hangs (no frames in or out, motor torque held).
    Freeze,
    /// Moment sensor frozen at its last value (bit-identical readings).
    StuckMoment(Option<Side>),
    /// The drive keeps reporting Enabled and its true speed but ignores new commands.
    IgnoreCommands(Option<Side>),
    /// The scripted user holds that rim with this moment, N·m.
    HandsOn(Option<Side>, f64),
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultItem {
    /// Start, simulated ns.
    pub at_ns: u64,
    /// Duration, ns; `None` = until the end (drive faults are latched anyway).
    pub duration_ns: Option<u64>,
    /// What happens.
    pub action: FaultAction,
}

impl FaultItem {
    /// Whether the fault is active at `now_ns`.
    pub fn active(&self, now_ns: u64) -> bool {
        now_ns >= self.at_ns && self.duration_ns.is_none_or(|d| now_ns < self.at_ns + d)
    }
    /// Whether `side` is affected (for side-specific physical faults).
    pub fn hits(side_filter: Option<Side>, side: Side) -> bool {
        side_filter.is_none_or(|s| s == side)
    }
}

/// A list of scheduled faults.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultScript {
    /// The faults, in the order given.
    pub items: Vec<FaultItem>,
}

impl FaultScript {
    /// An empty script.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a fault (Rust API for tests).
    pub fn push(&mut self, at_s: f64, duration_s: Option<f64>, action: FaultAction) -> &mut Self {
        self.items.push(FaultItem {
            at_ns: (at_s * 1e9).round() as u64,
            duration_ns: duration_s.map(|d| (d * 1e9).round() as u64),
            action,
        });
        self
    }

    /// The frame faults only (for [`FaultyTransport`](super::FaultyTransport)).
    pub fn frame_faults(&self) -> Vec<FaultItem> {
        self.items
            .iter()
            .copied()
            .filter(|i| matches!(i.action, FaultAction::Frame(..)))
            .collect()
    }
}
