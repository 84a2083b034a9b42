//! The simulator's own part of a task spec. The framework's spec ([`TaskSpec`]) defines the
//! sections every environment shares and keeps the others as written; the simulator reads
//! `[scene]`, `[expert]` and `[success]` from it ([`SimSpec::from_task`]), checks them, and
//! reports any other section it does not know, each error located at its file, line, column
//! and key as the framework's own errors are.

mod check;
mod sections;
#[cfg(test)]
mod tests;

pub use sections::*;

use skil_core::plugin::Split;
use skil_core::spec::{SpecError, SpecErrors, TaskSpec};

use crate::env::PLUGIN_NAME;

/// The simulator's sections of one task spec, parsed and checked.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimSpec {
    /// `[scene]`: the simulated world.
    pub scene: Option<SceneSection>,
    /// `[expert]`: the scripted demonstrator.
    pub expert: Option<ExpertSection>,
    /// `[success]`: the task's success condition.
    pub success: Option<SuccessSection>,
}

impl SimSpec {
    /// The sections the simulator reads.
    pub const SECTIONS: &'static [&'static str] = &["scene", "expert", "success"];

    /// Parses and checks the simulator's sections of `spec`; every problem is returned, each
    /// located in the spec's files.
    pub fn from_task(spec: &TaskSpec) -> Result<Self, SpecErrors> {
        let mut errors = spec.unclaimed_sections(PLUGIN_NAME, Self::SECTIONS);
        let sim = SimSpec {
            scene: take(spec.section("scene"), &mut errors),
            expert: take(spec.section("expert"), &mut errors),
            success: take(spec.section("success"), &mut errors),
        };
        if errors.is_empty() {
            errors = check::check(spec, &sim);
        }
        if errors.is_empty() {
            Ok(sim)
        } else {
            Err(SpecErrors(errors))
        }
    }
}

impl SimSpec {
    /// The number of object instances `split` cycles through: the longest instance list of the
    /// scene's objects (1 when none has several).
    pub fn split_instance_count(&self, split: Split) -> usize {
        self.scene
            .iter()
            .flat_map(|s| &s.objects)
            .map(|o| o.instances(split).len())
            .max()
            .unwrap_or(1)
            .max(1)
    }

    /// `name instance` of every object with several instances in `split`, in episode setups
    /// with `instance: Some(index)` (empty when no object has a choice).
    pub fn instance_names(&self, split: Split, index: usize) -> String {
        self.scene
            .iter()
            .flat_map(|s| &s.objects)
            .filter_map(|o| {
                let list = o.instances(split);
                (list.len() > 1).then(|| format!("{} {}", o.name, instance_at(list, index)))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The section, or `None` with its error kept.
fn take<T>(parsed: Result<Option<T>, SpecError>, errors: &mut Vec<SpecError>) -> Option<T> {
    parsed.unwrap_or_else(|e| {
        errors.push(e);
        None
    })
}
