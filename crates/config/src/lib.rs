//! ergo-config (work in progress).
