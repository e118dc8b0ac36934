//! `ergo`: the ergometer tools. One module per subcommand.

mod cli_error;
mod simulate;

use clap::{Parser, Subcommand};
use cli_error::CliError;

#[derive(Parser)]
#[command(name = "ergo", version, about = "Tools for the ergod wheelchair roller ergometer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Replay recorded propulsive moments through the IRE or WSC model.
    Simulate(simulate::Args),
}

fn main() {
    let cli = Cli::parse();
    let result: Result<(), CliError> = match cli.command {
        Command::Simulate(a) => simulate::run(a),
    };
    if let Err(e) = result {
        eprintln!("ergo: {e}");
        std::process::exit(e.exit_code());
    }
}
