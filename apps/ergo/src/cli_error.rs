//! The one error type of every `ergo` subcommand: one line, and an exit status.

use std::fmt;

/// A failed subcommand. `Usage` errors (bad input, bad config: the user can fix them)
/// exit with status 2; `Failure` (something broke at run time) with 1.
#[derive(Debug)]
pub enum CliError {
    /// The user's input or configuration is wrong.
    Usage(String),
    /// The command could not complete for another reason.
    Failure(String),
}

impl CliError {
    /// Process exit status for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Failure(_) => 1,
        }
    }
    /// A usage error from anything displayable.
    pub fn usage(m: impl fmt::Display) -> Self {
        CliError::Usage(m.to_string())
    }
    /// A run-time failure from anything displayable.
    pub fn failure(m: impl fmt::Display) -> Self {
        CliError::Failure(m.to_string())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Usage(m) | CliError::Failure(m) => f.write_str(m),
        }
    }
}

impl From<ergo_config::ConfigError> for CliError {
    fn from(e: ergo_config::ConfigError) -> Self {
        CliError::Usage(e.to_string())
    }
}

/// Bad recordings or options are the user's to fix (2); a fit that fails is not (1).
impl From<ergo_identify::IdentifyError> for CliError {
    fn from(e: ergo_identify::IdentifyError) -> Self {
        if e.is_input_error() {
            CliError::usage(e)
        } else {
            CliError::failure(e)
        }
    }
}
