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
    /// Run the networks on this device: `cpu` (default), `cuda[:N]` or `wgpu[:N]` (a build
    /// with the `cuda` / `wgpu` feature). Sets `policy.params.device` and
    /// `features.params.device` for the spec's policy and backbone; checkpoints do not depend
    /// on it, so a policy trained on a GPU evaluates on the CPU.
    #[arg(long, value_name = "DEVICE", value_parser = parse_device)]
    pub device: Option<skil_nn::DeviceName>,
}

/// A device name this build can open (a GPU backend left out of the build is refused here,
/// before any work).
fn parse_device(text: &str) -> Result<skil_nn::DeviceName, String> {
    let name: skil_nn::DeviceName = text
        .parse()
        .map_err(|e: skil_nn::DeviceError| e.to_string())?;
    name.device().map_err(|e| e.to_string())?;
    Ok(name)
}

fn parse_override(text: &str) -> Result<SpecOverride, String> {
    SpecOverride::parse(text).map_err(|e| e.message)
}
