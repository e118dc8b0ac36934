//! `ergo bench`: measured speed of the model and of the whole loop.

use crate::cli_error::CliError;
use crate::{bench_loop, bench_model};

/// What to benchmark.
#[derive(clap::Subcommand)]
pub enum Bench {
    /// ns per model step for IRE and WSC (mean and p99 over ≥ 10⁶ steps).
    Model(bench_model::Args),
    /// The real loop on the built-in simulator: compute time, wake-up latency, allocations.
    Loop(bench_loop::Args),
}

/// Runs the chosen benchmark.
pub fn run(b: Bench) -> Result<(), CliError> {
    match b {
        Bench::Model(a) => bench_model::run(a),
        Bench::Loop(a) => bench_loop::run(a),
    }
}
