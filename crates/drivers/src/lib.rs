//! ergo-drivers (work in progress).
