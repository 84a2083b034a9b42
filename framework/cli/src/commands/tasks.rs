//! `skil tasks [DIR|SPEC…]`: the task specs under the folders given (default `tasks/`), each
//! with its name, robot, environment, policy, object splits and description — what a new user
//! looks for before picking a spec to run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use skil_core::spec::TaskSpec;
use skil_sim::spec::SimSpec;

/// Arguments of `skil tasks`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folders to search for `*.toml` specs (recursively), or spec files.
    #[arg(value_name = "DIR|SPEC", default_value = "tasks")]
    paths: Vec<PathBuf>,
}

/// Every `*.toml` file at or under `path`, sorted.
fn spec_files(path: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files = Vec::new();
    let mut folders = vec![path.to_path_buf()];
    while let Some(folder) = folders.pop() {
        let entries = std::fs::read_dir(&folder)
            .with_context(|| format!("reading the folder {}", folder.display()))?;
        for entry in entries {
            let p = entry
                .with_context(|| format!("reading the folder {}", folder.display()))?
                .path();
            if p.is_dir() {
                folders.push(p);
            } else if p.extension().is_some_and(|e| e == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// The simulator's objects and their instance splits, e.g. `cup: 2 train / 10 unseen`.
fn splits(spec: &TaskSpec) -> Option<String> {
    let scene = SimSpec::from_task(spec).ok()?.scene?;
    let objects: Vec<String> = scene
        .objects
        .iter()
        .filter(|o| !o.train_instances.is_empty() || !o.test_instances.is_empty())
        .map(|o| {
            let train = o.train_instances.len().max(1);
            if o.test_instances.is_empty() {
                format!("{}: {train} instance(s), new poses at test", o.name)
            } else {
                format!(
                    "{}: {train} train / {} unseen",
                    o.name,
                    o.test_instances.len()
                )
            }
        })
        .collect();
    (!objects.is_empty()).then(|| objects.join(", "))
}

/// The lines printed for one spec.
fn describe(spec: &TaskSpec) -> Vec<String> {
    let mut facts = vec![
        spec.task.name.clone(),
        format!("robot {}", spec.robot.plugin),
        format!("env {}", spec.task.environment.as_deref().unwrap_or("sim")),
    ];
    match &spec.policy {
        Some(p) => facts.push(format!("policy {}", p.plugin)),
        None => facts.push("no policy (a base spec to extend)".into()),
    }
    facts.push(format!(
        "{} ticks at {} Hz",
        spec.task.max_steps, spec.task.control_hz
    ));
    let mut lines = vec![facts.join(" · ")];
    if let Some(s) = splits(spec) {
        lines.push(format!("objects: {s}"));
    }
    if !spec.task.description.is_empty() {
        lines.push(spec.task.description.clone());
    }
    lines
}

/// Lists the specs; a file that does not load is listed with its first error, and the command
/// then exits with status 1.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut files = Vec::new();
    for p in &args.paths {
        files.extend(spec_files(p)?);
    }
    if files.is_empty() {
        anyhow::bail!(
            "no task specs (*.toml) under {}",
            args.paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut broken = 0usize;
    let mut out = String::new();
    for file in &files {
        outln!(out, "{}", file.display());
        match TaskSpec::load(file) {
            Ok(spec) => {
                for line in describe(&spec) {
                    outln!(out, "    {line}");
                }
            }
            Err(errors) => {
                broken += 1;
                let first = errors
                    .0
                    .first()
                    .map(ToString::to_string)
                    .unwrap_or_default();
                outln!(
                    out,
                    "    does not load ({} error(s); `skil validate` lists them): {first}",
                    errors.0.len()
                );
            }
        }
    }
    outln!(out, "{} spec(s)", files.len());
    crate::printer::write_stdout(&out)?;
    Ok(if broken > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
