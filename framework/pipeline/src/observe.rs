//! [`RunObserver`]: something that watches the stages run — a viewer's recording, a logger —
//! without being a stage's output. The pipeline hands it every runtime a stage builds and every
//! training step; it never changes what a stage computes.

use skil_runtime::Runtime;
use skil_trainable::TrainProgress;

/// Watches the runs of a [`crate::Pipeline`] ([`crate::Pipeline::with_observer`]).
pub trait RunObserver: Send + Sync {
    /// A stage built `runtime` to run episodes (`collect`, `eval` of a checkpoint or of the
    /// scripted expert): add resources and systems to it here (e.g. in
    /// [`skil_runtime::SkilSet::Evaluate`] after [`skil_runtime::TickBookkeeping`]). Called
    /// once per runtime, before its first episode.
    fn attach(&self, _runtime: &mut Runtime) -> anyhow::Result<()> {
        Ok(())
    }
    /// A training step ended.
    fn train_step(&self, _progress: &TrainProgress) {}
}
