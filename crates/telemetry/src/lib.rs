//! ergo-telemetry (work in progress).
