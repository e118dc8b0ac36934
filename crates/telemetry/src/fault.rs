//! Fault bits of `fault_flags` (u64 bitmask) and indices of `fault_counters`.
//!
//! Bit `n` of the mask is fault index `n`; `fault_counters[n]` counts how often that
//! fault was detected since start. Detection rules, times and reactions: `docs/safety.md`.

/// No valid status frame from a roller within the status timeout (default 20 ms).
pub const STATUS_STALE: u64 = 1 << 0;
/// Too many undecodable frames (CRC, length, range) within the error window.
pub const DECODE_ERRORS: u64 = 1 << 1;
/// Too many alive-counter errors (repeated, reordered, jumped) within the window.
pub const COUNTER_ERRORS: u64 = 1 << 2;
/// The CAN controller went bus-off.
pub const BUS_OFF: u64 = 1 << 3;
/// The CAN controller is error-passive.
pub const ERROR_PASSIVE: u64 = 1 << 4;
/// A drive reported a fault (status state, fault report).
pub const DRIVE_FAULT: u64 = 1 << 5;
/// Measured or model wheel speed above the maximum wheel speed.
pub const OVERSPEED: u64 = 1 << 6;
/// The model state became non-finite.
pub const MODEL_NON_FINITE: u64 = 1 << 7;
/// Too many missed deadlines within the deadline window.
pub const DEADLINE_MISSES: u64 = 1 << 8;
/// A measured moment at or beyond the sensor's saturation limit.
pub const MOMENT_SATURATION: u64 = 1 << 9;
/// Implausible status: encoder step larger than max speed · elapsed time.
pub const ENCODER_IMPLAUSIBLE: u64 = 1 << 10;
/// Sending to the bus kept failing (TX queue full / socket error) past the limit.
pub const TX_FAILURE: u64 = 1 << 11;
/// Zero-moment calibration refused for good: an offset beyond the allowed maximum
/// (sensor fault, or a hand pushing hard on a rim), or no quiet zero within the
/// rig's reference band before the calibration timeout.
pub const CALIBRATION: u64 = 1 << 12;
/// A roller does not do what it is told: |measured − commanded| speed beyond the
/// following window for too long, or turning while commanded to stand still
/// (frozen encoder, drive ignoring commands, a wheel spun by hand).
pub const FOLLOWING_ERROR: u64 = 1 << 13;
/// A moment sensor's raw value stopped changing while Running (frozen sensor: the
/// user could no longer brake).
pub const MOMENT_STUCK: u64 = 1 << 14;
/// A host-only frame (velocity command, drive control or configuration, host
/// heartbeat) that this daemon did not send: another master on the bus.
pub const FOREIGN_MASTER: u64 = 1 << 15;
/// The daemon's supervisor thread stopped beating.
pub const SUPERVISOR_LOST: u64 = 1 << 16;
/// The receive queue overflowed: frames were lost before the loop could read them.
pub const RX_OVERFLOW: u64 = 1 << 17;

/// Number of defined fault bits (`fault_counters` has room for 32).
pub const COUNT: usize = 18;
/// Mask of all defined bits.
pub const DEFINED: u64 = (1 << COUNT) - 1;

/// Short names, by bit index.
pub const NAMES: [&str; COUNT] = [
    "status-stale",
    "decode-errors",
    "counter-errors",
    "bus-off",
    "error-passive",
    "drive-fault",
    "overspeed",
    "model-non-finite",
    "deadline-misses",
    "moment-saturation",
    "encoder-implausible",
    "tx-failure",
    "calibration",
    "following-error",
    "moment-stuck",
    "foreign-master",
    "supervisor-lost",
    "rx-overflow",
];

/// Name of the fault at bit index `bit` ("unknown" above [`COUNT`]).
pub const fn name(bit: u32) -> &'static str {
    if (bit as usize) < COUNT {
        NAMES[bit as usize]
    } else {
        "unknown"
    }
}

/// The names of the set bits of `mask`, lowest bit first: the one place that
/// turns a fault mask into words (logs, `ergo ctl`, `ergo top`, status lines).
pub fn names(mask: u64) -> impl Iterator<Item = &'static str> {
    (0..64u32)
        .filter(move |b| mask & (1u64 << b) != 0)
        .map(name)
}

/// [`names`] joined by commas, `none` for an empty mask.
pub fn list(mask: u64) -> String {
    if mask == 0 {
        return "none".into();
    }
    names(mask).collect::<Vec<_>>().join(",")
}
