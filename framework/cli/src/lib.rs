//! `skil`: the command-line front end of the SKIL framework. Each subcommand parses its
//! arguments (clap), calls its stage in `skil_pipeline` (or inspects specs, plugins, robots,
//! weights), and prints the result; [`Terminal`] draws the stages' progress bars and prints
//! their reports.
//!
//! [`main_with`] is the whole command with extra plugins: a crate with its own policy (or
//! other plugins) builds its own `skil` binary as `skil_cli::main_with(my_crate::register)`.

#![warn(missing_docs)]

mod builtin;
mod commands;
mod printer;
mod progress;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use skil_core::plugin::Registry;
use skil_pipeline::{Pipeline, TrainableRegistry};

pub use builtin::{registry, trainables};
pub use printer::Terminal;

/// Semantic Keypoint Imitation Learning: collect demonstrations in the simulator, build the
/// reference keypoints, train and evaluate the policy, benchmark a control tick, and inspect
/// specs, plugins, robots, weights and keypoints.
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
    /// Run a task's scripted expert in the simulator and write the demonstrations as a dataset
    /// (only successful episodes unless `--keep-failures`).
    Collect(commands::collect::Args),
    /// Write the simulator camera's first frame of a task (RGB, depth, segmentation PNGs) and,
    /// with `--episode`, a GIF of an expert episode.
    Render(commands::render::Args),
    /// Train the spec's policy (`[policy] plugin`: `skil`, or the `dp` image baseline) on a
    /// dataset (for SKIL, descriptors are computed and cached first), with checkpoints, the
    /// best-validation EMA weights, `--resume` and a loss curve.
    Train(commands::train::Args),
    /// Run a trained policy in the simulator and write a report: success per split with a 95 %
    /// interval, steps, guard interventions, per-stage latency.
    Eval(commands::eval::Args),
    /// The main job: collect demonstrations, build the reference, describe, train and evaluate,
    /// skipping each stage whose output is current.
    Run(commands::run::Args),
    /// Latency of one control tick (per system set and stage) with a trained policy in the
    /// simulator, and of policy inference alone (batch 1 and the test-time ensemble).
    Bench(commands::bench::Args),
    /// Backbone weights: `fetch NAME` downloads and converts them into the cache
    /// (`$SKIL_HOME`, default `~/.cache/skil`), `list` shows what is cached.
    Weights(commands::weights::Args),
    /// Build the one-time reference keypoints of a task: `reference.safetensors` and a picture
    /// `reference.png`, from an image, a dataset frame or a fresh simulator render.
    Reference(commands::reference::Args),
    /// Match the reference keypoints on every frame of a dataset episode and draw them with
    /// their trails (GIF and PNG strip), or with `--accuracy` measure every matched keypoint of
    /// a simulated dataset against its ground-truth track.
    Keypoints(commands::keypoints::Args),
    /// Compute the descriptors of every frame of a dataset once and cache them beside it.
    Describe(commands::describe::Args),
    /// Run a grid over spec keys (`--set keypoints.count=10,20,30`): collect, reference, train
    /// and evaluate each point, sharing datasets and caches; one table and one plot.
    Sweep(commands::sweep::Args),
    /// Compare policies (`--policies skil,dp,dp3`) on one task: train what is missing on one
    /// shared dataset, evaluate each on the same seeds per split and situation; one table and
    /// one chart.
    Compare(commands::compare::Args),
    /// Replay a dataset's demonstrations through a trained policy, open loop: the predicted
    /// against the demonstrated action at every frame.
    Replay(commands::replay::Args),
    /// Serve a trained policy over gRPC (`PolicyService` of `proto/skil/v1`) to a robot stack in
    /// another language, e.g. Python's `skil_bridge.PolicyClient`.
    Serve(commands::serve::Args),
}

/// Runs `skil` with the built-in plugins and those `extend` adds (to the plugin registry and
/// the trainable policies), on the process's command line; the exit status is the command's.
pub fn main_with(
    extend: impl FnOnce(&Registry, &mut TrainableRegistry) -> anyhow::Result<()>,
) -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SKIL_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = pipeline(extend).and_then(|pipeline| {
        let registry = pipeline.registry();
        match cli.command {
            Command::Validate(args) => commands::validate::run(&args, registry),
            Command::Plugins(args) => commands::plugins::run(&args, registry),
            Command::Robot(args) => commands::robot::run(&args, registry),
            Command::Collect(args) => commands::collect::run(&args, &pipeline),
            Command::Render(args) => commands::render::run(&args, registry),
            Command::Train(args) => commands::train::run(&args, &pipeline),
            Command::Eval(args) => commands::eval::run(&args, &pipeline),
            Command::Run(args) => commands::run::run(&args, &pipeline),
            Command::Bench(args) => commands::bench::run(&args, &pipeline),
            Command::Weights(args) => commands::weights::run(&args, registry),
            Command::Reference(args) => commands::reference::run(&args, &pipeline),
            Command::Keypoints(args) => commands::keypoints::run(&args, &pipeline),
            Command::Describe(args) => commands::describe::run(&args, &pipeline),
            Command::Sweep(args) => commands::sweep::run(&args, &pipeline),
            Command::Compare(args) => commands::compare::run(&args, &pipeline),
            Command::Replay(args) => commands::replay::run(&args, &pipeline),
            Command::Serve(args) => commands::serve::run(&args, pipeline),
        }
    });
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The pipeline of the built-in plugins plus `extend`'s, printing to the terminal.
fn pipeline(
    extend: impl FnOnce(&Registry, &mut TrainableRegistry) -> anyhow::Result<()>,
) -> anyhow::Result<Pipeline> {
    let registry = builtin::registry()?;
    let mut trainables = builtin::trainables()?;
    extend(&registry, &mut trainables)?;
    Ok(Pipeline::new(registry, trainables).with_reporter(Box::new(Terminal::default())))
}
