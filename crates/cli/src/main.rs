//! `formica`: run, validate and inspect swarm formation scenarios.
//!
//! Exit codes: 0 success, 1 a failure while running (e.g. a file could
//! not be written), 2 bad input (a scenario file or a command line that is
//! wrong).

mod output;
mod run;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "formica",
    version,
    about = "Swarm robots in formation: the paper's method, simulated"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write its trace (with no file: the paper's scenario, built in).
    Run(run::RunArgs),
    /// Check scenario files without running them.
    Validate {
        /// Scenario files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

/// An error that is the user's input, not the program: exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

fn validate(files: &[PathBuf]) -> anyhow::Result<()> {
    let mut bad = Vec::new();
    for f in files {
        match formica_scenario::load(f) {
            Ok(s) => {
                let robots: usize = s.config.squads.iter().map(|q| q.start.len()).sum();
                println!(
                    "{}: ok ({} squads, {robots} robots, {} obstacles)",
                    f.display(),
                    s.config.squads.len(),
                    s.config.obstacles.len()
                );
            }
            Err(e) => bad.push(e.to_string()),
        }
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(BadInput(bad.join("\n")).into())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run::run(&args),
        Command::Validate { files } => validate(&files),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(b) = e.downcast_ref::<BadInput>() {
                eprintln!("error: {b}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}
