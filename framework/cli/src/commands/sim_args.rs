//! Arguments and helpers shared by the simulator commands.

use std::path::Path;

use skil_core::plugin::{Registry, Split};
use skil_core::spec::TaskSpec;

/// `--split train|test`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplitArg {
    /// The task's training instances.
    Train,
    /// The unseen test instances.
    Test,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
        }
    }
}

/// Loads and validates a spec, turning its errors into one message (every error on a line).
pub fn load_spec(path: &Path, registry: &Registry) -> anyhow::Result<TaskSpec> {
    TaskSpec::validate(path, registry).map_err(|errors| {
        let lines: Vec<String> = errors.0.iter().map(|e| format!("  {e}")).collect();
        anyhow::anyhow!("{} is invalid:\n{}", path.display(), lines.join("\n"))
    })
}
