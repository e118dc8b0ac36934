//! Scriptable fault injection.
//!
//! Frame faults live in [`FaultyTransport`], a decorator around any
//! [`CanTransport`](ergo_drivers::CanTransport) (the simulator wraps its own endpoint
//! in it; tests can wrap the host side too). Physical faults (stuck encoder, moment
//! sensor, drive fault, freeze) are applied by [`crate::Ergometer`] from the same
//! [`FaultScript`].
//!
//! # Script syntax
//!
//! One fault per item, items separated by `;` (or given as repeated `--fault` flags);
//! an item is whitespace-separated `key=value` tokens in any order:
//!
//! ```text
//! at=2.0s drop-status=100ms            drop both status streams for 100 ms
//! at=1s delay-status-left=200ms by=5ms delay left status frames by 5 ms
//! at=1s duplicate-tx=50ms              send every sim frame twice
//! at=1s reorder-cmd=50ms               swap consecutive velocity commands
//! at=1s corrupt-status=10ms            flip a payload bit (CRC then fails)
//! at=1s out-of-range-status=10ms       invalid field value, CRC resealed (valid CRC)
//! at=1s replay-status-right=10ms       re-send the previous frame instead (stale counter)
//! at=3s stuck-encoder-right=500ms      encoder count frozen
//! at=3s moment-saturate-left=200ms     moment sensor pinned at its range
//! at=3s moment-jump-right=15 for=1s    moment sensor offset jumps by +15 N·m
//! at=4s drive-fault-left               latched drive fault (over-current)
//! at=5s freeze=30ms                    simulator hangs: no frames in or out, torque held
//! at=3s stuck-moment-right=500ms       moment sensor frozen at its last value
//! at=3s ignore-commands-left=1s        drive reports Enabled and its true speed but
//!                                      ignores new commands (its watchdog is fed)
//! at=0s hands-on-right=15 for=2s       the user holds that rim with 15 N·m (a real
//!                                      moment: the roller and the sensor feel it)
//! ```
//!
//! Times: `s`, `ms` or `us` suffix (a bare number is seconds). Frame targets: `status`,
//! `status-right`, `status-left`, `heartbeat`, `fault-report`, `tx` (everything the
//! simulator sends), `cmd`, `control`, `config`, `host-heartbeat`, `rx` (everything it
//! receives), `all`. Sides: `-right`, `-left`, or none for both.

mod mangle;
mod parse;
mod script;
mod transport;

pub use mangle::make_out_of_range;
pub use parse::{parse_duration_ns, FaultParseError};
pub use script::{Direction, FaultAction, FaultItem, FaultScript, FrameAction, FrameTarget};
pub use transport::{FaultyTransport, InjectionCounters};

#[cfg(test)]
mod tests;
