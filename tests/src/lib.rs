//! Workspace-level integration and HIL tests.
