//! ergo-model (work in progress).
