//! `skil`: the command-line front end of the SKIL framework. Each subcommand parses its
//! arguments (clap), calls its stage in `skil_pipeline` (or inspects specs, plugins, robots,
//! weights), and prints the result; [`Terminal`] draws the stages' progress bars and prints
//! their reports.
//!
//! [`main_with`] is the whole command with extra plugins: a crate with its own policy (or
//! other plugins) builds its own `skil` binary as `skil_cli::main_with(my_crate::register)`.

#![warn(missing_docs)]

/// `writeln!` into a `String` (which cannot fail), for commands that print their output in one
/// piece with [`printer::write_stdout`].
macro_rules! outln {
    ($out:expr) => {
        $out.push('\n')
    };
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

mod builtin;
mod commands;
mod printer;
mod progress;
mod rerun;

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};
use skil_core::plugin::Registry;
use skil_core::spec::SpecOverride;
use skil_pipeline::{Pipeline, TrainableRegistry};

pub use builtin::{registry, trainables};
pub use printer::Terminal;

/// Semantic Keypoint Imitation Learning: collect demonstrations in the simulator, build the
/// reference keypoints, train and evaluate a policy, benchmark a control tick, and inspect
/// specs, plugins, robots, datasets, weights and keypoints.
#[derive(Parser, Debug)]
#[command(
    name = "skil",
    version,
    about,
    long_about = LONG_ABOUT,
    after_help = "Run `skil help COMMAND` (or `skil COMMAND --help`) for a command's options.",
    propagate_version = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// `skil --help`'s introduction: what the commands are for, in the order a task goes through
/// them.
const LONG_ABOUT: &str = "\
Semantic Keypoint Imitation Learning (SKIL): a vision foundation model finds semantic keypoints
on a task's objects, and a diffusion policy learns the task from their descriptors and 10-30
demonstrations. The same commands train and evaluate the `dp` and `dp3` baselines.

A task is a TOML spec (`skil tasks` lists the ones in `tasks/`). The main job runs it end to end:

    skil run tasks/metaworld/button_press.toml

or stage by stage:

    skil collect SPEC --episodes 10 --out data/  # scripted demonstrations
    skil reference SPEC --dataset data/         # the one-time reference keypoints
    skil train SPEC --dataset data/             # descriptors, then the policy
    skil eval SPEC --checkpoint data/policy/best.safetensors

Progress goes to stderr: bars on a terminal, a log line every 30 s otherwise
(SKIL_PROGRESS_INTERVAL=SECONDS changes the period). SKIL_LOG=info|debug turns on tracing.";

#[derive(Subcommand, Debug)]
enum Command {
    /// List the task specs under a folder (default `tasks/`): name, robot, policy, object
    /// splits and description.
    Tasks(commands::tasks::Args),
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
    /// Train the spec's policy (`[policy] plugin`: `skil`, or the `dp` / `dp3` baselines) on a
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
    /// Track the keypoints of each episode's first frame through the episode and lift them to
    /// 3-D (SKIL-H's trajectory labels); `--accuracy` compares a simulated dataset's tracks with
    /// the ground truth.
    Track(commands::track::Args),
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
    /// Inspect or convert a dataset: `info DIR` shows its task, camera, features, episodes,
    /// splits and disk use (`--stats` the ranges of the state and action); `export DIR --format
    /// lerobot OUT` and `import LEROBOT_DIR OUT` move it to and from LeRobot dataset v3.
    Dataset(commands::dataset::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to stdout, e.g.
    /// `skil completions bash > ~/.local/share/bash-completion/completions/skil`.
    Completions(commands::completions::Args),
    /// Serve a trained policy over gRPC (`PolicyService` of `proto/skil/v1`) to a robot stack in
    /// another language, e.g. Python's `skil_bridge.PolicyClient`.
    Serve(commands::serve::Args),
}

impl Command {
    /// The `--set` overrides of a command that reads a task spec (`skil sweep` sets keys its
    /// own way: each `--set` of it is an axis of the grid).
    fn overrides(&self) -> (Vec<SpecOverride>, Option<skil_nn::DeviceName>) {
        let set = match self {
            Command::Validate(a) => &a.overrides,
            Command::Collect(a) => &a.overrides,
            Command::Render(a) => &a.overrides,
            Command::Train(a) => &a.overrides,
            Command::Eval(a) => &a.overrides,
            Command::Run(a) => &a.overrides,
            Command::Bench(a) => &a.overrides,
            Command::Reference(a) => &a.overrides,
            Command::Keypoints(a) => &a.overrides,
            Command::Describe(a) => &a.overrides,
            Command::Track(a) => &a.overrides,
            Command::Compare(a) => &a.overrides,
            Command::Replay(a) => &a.overrides,
            Command::Serve(a) => &a.overrides,
            Command::Tasks(_)
            | Command::Plugins(_)
            | Command::Robot(_)
            | Command::Weights(_)
            | Command::Sweep(_)
            | Command::Dataset(_)
            | Command::Completions(_) => return (Vec::new(), None),
        };
        (set.set.clone(), set.device)
    }

    /// The rerun recording the command asks for, with the command's name and the task's.
    fn rerun(&self) -> Option<(&commands::rerun_args::RerunArgs, &'static str, String)> {
        let (args, command, spec) = match self {
            Command::Collect(a) => (&a.rerun, "collect", &a.spec),
            Command::Eval(a) => (&a.rerun, "eval", &a.spec),
            Command::Train(a) => (&a.rerun, "train", &a.spec),
            Command::Keypoints(a) => (&a.rerun, "keypoints", &a.spec),
            Command::Run(a) => (&a.rerun, "run", &a.spec),
            _ => return None,
        };
        let task = spec.file_stem().map(|s| s.to_string_lossy().into_owned());
        Some((args, command, task.unwrap_or_default()))
    }
}

/// Runs `skil` with the built-in plugins and those `extend` adds (to the plugin registry and
/// the trainable policies), on the process's command line; the exit status is the command's.
pub fn main_with(
    extend: impl FnOnce(&Registry, &mut TrainableRegistry) -> anyhow::Result<()>,
) -> ExitCode {
    // Before any tensor exists: freed tensor buffers are then reused, not mapped again.
    skil_nn::allocator::keep_freed_tensor_buffers();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SKIL_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let (overrides, device) = cli.command.overrides();
    let result = pipeline(extend).and_then(|pipeline| {
        let pipeline = pipeline.with_overrides(overrides).with_device(device);
        let session = match cli.command.rerun() {
            Some((args, command, task)) => rerun::Session::open(args, command, &task)?,
            None => None,
        };
        let pipeline = match &session {
            Some(s) => s.observe(pipeline),
            None => pipeline,
        };
        let code = run_command(cli.command, pipeline, session.as_ref());
        if let Some(session) = &session {
            // Even a failed run's recording is worth keeping: it shows where it went wrong. The
            // run's own error comes first; the recording's is then only reported.
            match (session.finish(), &code) {
                (Ok(target), _) => eprintln!("rerun recording: {target}"),
                (Err(e), Ok(_)) => return Err(e),
                (Err(e), Err(_)) => eprintln!("warning: {e:#}"),
            }
        }
        code
    });
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Runs one parsed command.
fn run_command(
    command: Command,
    pipeline: Pipeline,
    session: Option<&rerun::Session>,
) -> anyhow::Result<ExitCode> {
    let registry = pipeline.registry();
    match command {
        Command::Validate(args) => commands::validate::run(&args, registry),
        Command::Plugins(args) => commands::plugins::run(&args, registry),
        Command::Robot(args) => commands::robot::run(&args, registry),
        Command::Collect(args) => commands::collect::run(&args, &pipeline),
        Command::Render(args) => commands::render::run(&args, &pipeline),
        Command::Train(args) => commands::train::run(&args, &pipeline),
        Command::Eval(args) => commands::eval::run(&args, &pipeline),
        Command::Run(args) => commands::run::run(&args, &pipeline),
        Command::Bench(args) => commands::bench::run(&args, &pipeline),
        Command::Weights(args) => commands::weights::run(&args, registry),
        Command::Reference(args) => commands::reference::run(&args, &pipeline),
        Command::Keypoints(args) => commands::keypoints::run(&args, &pipeline, session),
        Command::Describe(args) => commands::describe::run(&args, &pipeline),
        Command::Track(args) => commands::track::run(&args, &pipeline),
        Command::Sweep(args) => commands::sweep::run(&args, &pipeline),
        Command::Compare(args) => commands::compare::run(&args, &pipeline),
        Command::Replay(args) => commands::replay::run(&args, &pipeline),
        Command::Serve(args) => commands::serve::run(&args, pipeline),
        Command::Tasks(args) => commands::tasks::run(&args),
        Command::Dataset(args) => commands::dataset::run(&args),
        Command::Completions(args) => commands::completions::run(&args, Cli::command()),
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
