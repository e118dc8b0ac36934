//! ergo-can-codec (work in progress).
