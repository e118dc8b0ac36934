//! `ergo simulate`: offline replay of recorded moments through a model.

use crate::cli_error::CliError;

/// Arguments of `ergo simulate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_a: Args) -> Result<(), CliError> {
    Err(CliError::failure("simulate is being written"))
}
