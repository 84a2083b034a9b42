//! `--set KEY=VALUE`, on every command that reads a task spec.

use skil_core::spec::SpecOverride;

/// Spec keys overridden on the command line.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SpecOverrides {
    /// Override a spec key, e.g. `--set policy.train.epochs=100` or `--set
    /// keypoints.proposer=random` (repeatable; the last of one key wins). Checked as the file
    /// is, and an error names the override. Datasets and checkpoints record the spec with its
    /// overrides, so `skil run` redoes what a changed key affects.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    pub set: Vec<SpecOverride>,
}

fn parse_override(text: &str) -> Result<SpecOverride, String> {
    SpecOverride::parse(text).map_err(|e| e.message)
}
