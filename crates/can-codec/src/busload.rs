//! Worst-case bus time of frames and of a per-cycle schedule.
//!
//! Classic CAN, 11-bit ID, `s` data bytes (Davis/Tindell schedulability analysis; 47 bits
//! of overhead including the 3-bit interframe space, worst-case stuffing):
//! `bits(s) = 8s + 47 + floor((34 + 8s - 1) / 4)` → 135 bits for 8 bytes.
//!
//! CAN FD (approximate, ±10 %, ISO 11898-1 layout): a nominal-rate part of 34 bits
//! (SOF, ID, RRS, IDE, FDF, res, BRS = 17 bits + ≤4 stuff bits + CRC delimiter, ACK,
//! ACK delimiter, EOF 7, IFS 3) and a data-rate part (with BRS) of
//! `5 + 8n + 4 + crc + ceil((4 + crc)/4) + floor((5 + 8n - 1)/4)` bits, where `crc` is
//! 17 for n <= 16 and 21 above (ESI+DLC, data, stuff count, CRC, fixed stuff bits,
//! worst-case dynamic stuffing). `n` is the payload padded up to a valid FD length.

/// Worst-case load above which a schedule is refused (the daemon's rule).
pub const MAX_BUS_LOAD: f64 = 0.85;

/// How a frame is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFormat {
    /// Classic CAN (≤ 8 bytes).
    Classic,
    /// CAN FD; `brs` = data phase at the data bit rate.
    Fd {
        /// Bit-rate switch.
        brs: bool,
    },
}

/// Bus bit rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusTiming {
    /// Nominal (arbitration) bit rate, bit/s.
    pub nominal_bps: f64,
    /// CAN FD data-phase bit rate, bit/s (ignored for classic frames).
    pub data_bps: f64,
}

impl BusTiming {
    /// Classic CAN at 1 Mbit/s.
    pub const CLASSIC_1M: BusTiming = BusTiming {
        nominal_bps: 1e6,
        data_bps: 1e6,
    };
    /// CAN FD, 1 Mbit/s nominal, 5 Mbit/s data.
    pub const FD_1M_5M: BusTiming = BusTiming {
        nominal_bps: 1e6,
        data_bps: 5e6,
    };
}

/// Worst-case length in bits of a classic frame with an 11-bit ID and `len` (≤ 8,
/// clamped) data bytes.
pub const fn classic_frame_bits_worst_case(len: u8) -> u32 {
    let s = if len > 8 { 8 } else { len as u32 };
    8 * s + 47 + (34 + 8 * s - 1) / 4
}

/// Payload length rounded up to the next length a CAN FD DLC can express (max 64).
pub const fn fd_padded_len(len: u8) -> u8 {
    match len {
        0..=8 => len,
        9..=12 => 12,
        13..=16 => 16,
        17..=20 => 20,
        21..=24 => 24,
        25..=32 => 32,
        33..=48 => 48,
        _ => 64,
    }
}

/// Worst-case bit counts of an FD frame: `(nominal_rate_bits, data_rate_bits)`.
pub const fn fd_frame_bits_worst_case(len: u8) -> (u32, u32) {
    let n = fd_padded_len(len) as u32;
    let crc = if n <= 16 { 17 } else { 21 };
    let data = 5 + 8 * n + 4 + crc + (4 + crc).div_ceil(4) + (5 + 8 * n - 1) / 4;
    (34, data)
}

/// Worst-case time on the bus of one frame, seconds.
pub fn frame_time_worst_case_s(len: u8, format: FrameFormat, timing: &BusTiming) -> f64 {
    match format {
        FrameFormat::Classic => classic_frame_bits_worst_case(len) as f64 / timing.nominal_bps,
        FrameFormat::Fd { brs } => {
            let (nom, data) = fd_frame_bits_worst_case(len);
            let data_rate = if brs {
                timing.data_bps
            } else {
                timing.nominal_bps
            };
            nom as f64 / timing.nominal_bps + data as f64 / data_rate
        }
    }
}

/// How often a scheduled frame is sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    /// `n` frames every control cycle.
    PerCycle(u16),
    /// A fixed rate independent of the cycle (heartbeats), frames per second.
    Hz(f64),
}

/// One line of a bus schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduleEntry {
    /// Human-readable name (for messages).
    pub name: &'static str,
    /// Payload length, bytes.
    pub len: u8,
    /// Framing.
    pub format: FrameFormat,
    /// How often.
    pub rate: Rate,
}

/// Worst-case bus load (fraction, 1.0 = 100 %) of `schedule` at `cycle_hz` control
/// cycles per second.
pub fn bus_load(schedule: &[ScheduleEntry], cycle_hz: f64, timing: &BusTiming) -> f64 {
    schedule
        .iter()
        .map(|e| {
            let per_s = match e.rate {
                Rate::PerCycle(n) => n as f64 * cycle_hz,
                Rate::Hz(hz) => hz,
            };
            per_s * frame_time_worst_case_s(e.len, e.format, timing)
        })
        .sum()
}

/// A schedule's worst-case load exceeds [`MAX_BUS_LOAD`] (or the inputs are invalid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoadError {
    /// Computed worst-case load (fraction); NaN for invalid inputs.
    pub load: f64,
    /// The limit that was applied.
    pub limit: f64,
}

impl core::fmt::Display for BusLoadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "worst-case CAN bus load {:.1} % exceeds the {:.0} % limit",
            self.load * 100.0,
            self.limit * 100.0
        )
    }
}

/// Computes the load and refuses it above `limit` (use [`MAX_BUS_LOAD`]). Non-finite or
/// non-positive rates are refused too.
pub fn check_bus_load(
    schedule: &[ScheduleEntry],
    cycle_hz: f64,
    timing: &BusTiming,
    limit: f64,
) -> Result<f64, BusLoadError> {
    let valid = cycle_hz.is_finite()
        && cycle_hz > 0.0
        && timing.nominal_bps.is_finite()
        && timing.nominal_bps > 0.0
        && timing.data_bps.is_finite()
        && timing.data_bps > 0.0;
    let load = if valid {
        bus_load(schedule, cycle_hz, timing)
    } else {
        f64::NAN
    };
    if load.is_nan() || load > limit {
        return Err(BusLoadError { load, limit });
    }
    Ok(load)
}

/// Default heartbeat rate of host and drives, Hz.
pub const DEFAULT_HEARTBEAT_HZ: f64 = 10.0;

/// The protocol's own schedule: per cycle one velocity command and two roller statuses,
/// plus three heartbeats and one drive-control frame at `heartbeat_hz`. Fault reports and
/// configuration are event-driven and not part of the steady-state load.
pub fn ergometer_schedule(format: FrameFormat, heartbeat_hz: f64) -> [ScheduleEntry; 6] {
    use crate::ids::len;
    let e = |name, len, rate| ScheduleEntry {
        name,
        len,
        format,
        rate,
    };
    [
        e("velocity command", len::VELOCITY_COMMAND, Rate::PerCycle(1)),
        e("roller status right", len::ROLLER_STATUS, Rate::PerCycle(1)),
        e("roller status left", len::ROLLER_STATUS, Rate::PerCycle(1)),
        e("drive control", len::DRIVE_CONTROL, Rate::Hz(heartbeat_hz)),
        e(
            "host heartbeat",
            len::HOST_HEARTBEAT,
            Rate::Hz(heartbeat_hz),
        ),
        e(
            "drive heartbeats",
            len::DRIVE_HEARTBEAT,
            Rate::Hz(2.0 * heartbeat_hz),
        ),
    ]
}
