//! ergo-rt-loop (work in progress).
