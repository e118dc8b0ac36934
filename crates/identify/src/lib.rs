//! ergo-identify (work in progress).
