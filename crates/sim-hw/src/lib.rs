//! ergo-sim-hw (work in progress).
