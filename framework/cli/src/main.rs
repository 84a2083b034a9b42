//! `skil`: the command-line front end of the SKIL framework.

mod builtin;
mod commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Semantic Keypoint Imitation Learning: validate task specs, inspect plugins and robots.
#[derive(Parser, Debug)]
#[command(name = "skil", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Check task specs: syntax, types, unknown keys, semantic rules and plugin names.
    ///
    /// Prints every error with its file, line, column and key path. Exit status 0 when every spec
    /// is valid, 1 otherwise.
    Validate(commands::validate::Args),
    /// List every plugin: kind, name, origin (built in or library path), description, parameters.
    Plugins(commands::plugins::Args),
    /// Inspect a robot: its joints, limits, frames and dimensions; `--fk` link poses; `--ik` a
    /// joint solution for a TCP pose (or why there is none).
    Robot(commands::robot::Args),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SKIL_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = builtin::registry()
        .map_err(anyhow::Error::from)
        .and_then(|registry| match cli.command {
            Command::Validate(args) => commands::validate::run(&args, &registry),
            Command::Plugins(args) => commands::plugins::run(&args, &registry),
            Command::Robot(args) => commands::robot::run(&args, &registry),
        });
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
