//! The `tetray` command line: `tetray render` and `tetray info`.
//!
//! This crate only parses arguments, reads files through `tetray-io`, calls the engine and prints; it holds
//! no rendering logic of its own. Every failure is a message on stderr and exit code 1 (2 for bad usage),
//! and no output file is left behind by a failed run.

mod info;
mod render;
mod stats;
mod tf;
mod tf_args;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "tetray", version, about = "Exact, watertight ray casting of tetrahedral meshes")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a mesh (or the built-in default dataset) to a PNG and optionally a float image.
    Render(Box<render::RenderArgs>),
    /// Describe a mesh: counts, bounds, fields, boundary and cell quality.
    Info(info::InfoArgs),
    /// Transfer functions: make one from a histogram (auto), convert between formats, list colour maps.
    Tf(tf::TfArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render::run(&args),
        Command::Info(args) => info::run(&args),
        Command::Tf(args) => tf::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tetray: error: {e}");
            let mut source = e.source();
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}

/// Errors the commands report: a message plus an optional cause.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

/// Builds a plain error message.
pub fn fail(message: impl Into<String>) -> CliError {
    message.into().into()
}
