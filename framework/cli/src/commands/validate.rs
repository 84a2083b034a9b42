//! `skil validate SPEC…`: every check the other commands make before they start, so that a spec
//! which validates is not refused later for a reason found here. A spec the simulator runs (one
//! with a `[scene]` or another environment section, or `task.environment = "sim"`) is also
//! parsed by the simulator (its `[scene]`, `[expert]` and `[success]`) and built as `render`
//! and `collect` build it: its objects and their parameters, the robot, the safety guard, every
//! frame, part and joint the expert and the success predicates name, and a first camera frame
//! that must see the scene. A spec on the remote environment has its `[task.params]` checked
//! without starting the server.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_core::plugin::Registry;
use skil_core::spec::{SpecErrors, SpecOverride, TaskSpec};
use skil_sim::SimRun;

/// Arguments of `skil validate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec files (TOML).
    #[arg(required = true, value_name = "SPEC")]
    specs: Vec<PathBuf>,
    /// Print nothing for valid specs.
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// The spec at `path` with the checks of every command that reads it.
fn check(
    path: &std::path::Path,
    overrides: &[SpecOverride],
    registry: &Registry,
) -> Result<TaskSpec, SpecErrors> {
    let spec = TaskSpec::validate_with(path, overrides, registry)?;
    if simulated(&spec) {
        SimRun::from_spec(&spec, registry)?;
    }
    if spec.task.environment.as_deref() == Some(skil_bridge::PLUGIN_NAME) {
        // Offline: the server is not started; what it declares is checked when a command
        // connects to it.
        let mut errors = spec.unclaimed_sections(skil_bridge::PLUGIN_NAME, &[]);
        if let Err(e) = skil_bridge::RemoteSettings::from_params(&spec.task.params, "task.params") {
            errors.push(spec.error_at("task.params", e.to_string()));
        }
        if !errors.is_empty() {
            return Err(SpecErrors(errors));
        }
    }
    Ok(spec)
}

/// Whether `render` and `collect` would build the simulator of `spec`: it names the simulator,
/// or names no environment and has environment sections (the simulator is the default one, and
/// it reports the sections it does not read, such as a misspelt `[polciy]`).
fn simulated(spec: &TaskSpec) -> bool {
    match spec.task.environment.as_deref() {
        Some(name) => name == skil_sim::PLUGIN_NAME,
        None => spec.section_names().next().is_some(),
    }
}

/// Validates every spec, printing each error; fails if any spec is invalid.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let mut invalid = 0usize;
    for path in &args.specs {
        match check(path, &args.overrides.set, registry) {
            Ok(spec) => {
                if !args.quiet {
                    println!("ok      {} ({})", path.display(), spec.task.name);
                }
            }
            Err(errors) => {
                invalid += 1;
                println!("invalid {}", path.display());
                for e in &errors.0 {
                    println!("  {e}");
                }
            }
        }
    }
    if invalid > 0 {
        println!(
            "{invalid} of {} spec{} invalid",
            args.specs.len(),
            if args.specs.len() == 1 {
                " is"
            } else {
                "s are"
            }
        );
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
