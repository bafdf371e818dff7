//! The `tetray` command line: `tetray render`, `tetray info`, `tetray tf`, `tetray view` and `tetray fetch`.
//!
//! This crate only parses arguments, reads files through `tetray-io`, calls the engine and prints; it holds
//! no rendering logic of its own. Every failure is a message on stderr and exit code 1 (2 for bad usage),
//! and no output file is left behind by a failed run.

#[cfg(feature = "mpi")]
mod distributed;
mod fetch;
mod info;
mod interrupt;
mod progress;
mod render;
mod stats;
mod steps;
mod tf;
mod tf_args;
mod view;
mod view_args;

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
    /// Explore a mesh interactively in the browser: progressive, exact rendering served on localhost.
    View(Box<view::ViewArgs>),
    /// Download example datasets (the paper's NASA grids and others) into the cache, or list them.
    Fetch(fetch::FetchArgs),
}

/// glibc raises its mmap threshold each time a large block is freed, after which large blocks come from the
/// heap and stay resident once freed. A fixed threshold keeps every large array (images, entry lists,
/// Prep I's face records) in a mapping of its own, returned to the system when dropped: LOX post at
/// 1024², peak RSS 60.6 -> 52.8 MB.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn release_large_blocks() {
    // SAFETY: mallopt only sets an allocator parameter, and runs before any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn release_large_blocks() {}

/// `tetray info | head` closes the pipe early: end quietly as other Unix tools do, on SIGPIPE, rather than
/// panic on the failed print (Rust ignores SIGPIPE by default). Only for the commands that just print: the
/// viewer's server must outlive a closed socket.
#[cfg(unix)]
fn end_quietly_on_closed_pipe() {
    // SAFETY: restores the default action of one signal, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn end_quietly_on_closed_pipe() {}

fn main() -> ExitCode {
    release_large_blocks();
    let cli = Cli::parse();
    // `example:NAME` meshes become the dataset's files (fetched when missing) before the command runs.
    let result = match cli.command {
        Command::Render(mut args) => {
            let scalar = args.view.state.is_none().then_some(&mut args.view.scalar);
            fetch::resolve_mesh(&mut args.mesh, &mut args.q, scalar, args.quiet).and_then(|()| render::run(&args))
        }
        Command::Info(mut args) => {
            end_quietly_on_closed_pipe();
            fetch::resolve_mesh(&mut args.mesh, &mut args.q, None, false).and_then(|()| info::run(&args))
        }
        Command::Tf(args) => tf::run(&args),
        Command::View(mut args) => {
            let scalar = args.view.state.is_none().then_some(&mut args.view.scalar);
            fetch::resolve_mesh(&mut args.mesh, &mut args.q, scalar, false).and_then(|()| view::run(&args))
        }
        Command::Fetch(args) => fetch::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<interrupt::Interrupted>() => {
            eprintln!("tetray: interrupted");
            ExitCode::from(interrupt::EXIT_STATUS)
        }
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
