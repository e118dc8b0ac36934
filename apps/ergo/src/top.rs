//! `ergo top` (being written).

use crate::cli_error::CliError;

/// Arguments.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_a: Args) -> Result<(), CliError> {
    Err(CliError::failure("not available yet in this build"))
}
