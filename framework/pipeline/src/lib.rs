//! The stages of SKIL as a library: what `skil collect`, `reference`, `describe`, `train`,
//! `eval`, `bench` and `run` do, callable from Rust code and tests.
//!
//! Each stage is a function taking the [`Pipeline`] (the plugin registries and a [`Reporter`]
//! for progress and messages) and a typed options struct, and returning a typed report:
//!
//! | stage | options | report |
//! |---|---|---|
//! | [`collect()`] | [`CollectOptions`] | [`CollectReport`] |
//! | [`reference()`] | [`ReferenceOptions`] | [`ReferenceReport`] |
//! | [`describe()`] | [`DescribeOptions`] | [`DescribeReport`] |
//! | [`train()`] | [`TrainOptions`] | [`TrainReport`] |
//! | [`eval()`] | [`EvalOptions`] | [`EvalReport`] |
//! | [`bench()`] | [`BenchOptions`] | [`BenchReport`] |
//! | [`run()`] | [`RunOptions`] | [`RunReport`] |
//! | [`track()`] | [`TrackOptions`] | [`TrackReport`] |
//!
//! Errors are [`anyhow::Error`]s whose context chain names the file, spec key or plugin at
//! fault. Stages never replace earlier results silently: an existing output is an error unless
//! the options say `overwrite` (or `resume`, where a run can continue).
//!
//! Training is open to any policy plugin that implements [`TrainablePolicy`] and is registered
//! in the [`TrainableRegistry`]: the plugin declares the data it reads ([`DatasetNeeds`]), builds
//! its trainer from its `[policy]` section, writes checkpoints its own factory loads, and checks
//! a checkpoint against the spec it is run with.

#![warn(missing_docs)]

pub mod accuracy;
mod accuracy_plot;
pub mod bench;
pub mod checkpoint_compat;
pub mod collect;
pub mod compare;
mod compare_plot;
pub mod describe;
pub mod eval;
pub mod observe;
pub mod outputs;
pub mod overlay;
pub mod reference;
pub mod remote;
pub mod replay;
pub mod report;
pub mod run;
pub mod serve;
pub mod spec;
pub mod sweep;
mod sweep_plot;
pub mod track;
pub mod track_file;
pub mod train;
/// The trainable-policy interface (the `skil-trainable` crate, which a policy plugin depends on
/// without depending on the pipeline).
pub use skil_trainable as trainable;

use std::sync::Arc;

use skil_core::plugin::Registry;
use skil_core::spec::SpecOverride;

pub use accuracy::{AccuracyOptions, AccuracyReport, keypoint_accuracy};
pub use bench::{BenchOptions, BenchReport, InferenceLatency, bench};
pub use checkpoint_compat::CheckedCheckpoint;
pub use collect::{CollectOptions, CollectReport, collect};
pub use compare::{CompareCell, CompareOptions, CompareReport, CompareRow, compare};
pub use describe::{DescribeOptions, DescribeReport, describe};
pub use eval::{EvalOptions, EvalReport, eval};
pub use observe::RunObserver;
pub use reference::{ReferenceOptions, ReferenceReport, reference};
pub use replay::{ReplayOptions, ReplayReport, replay};
pub use report::{NoReport, ProgressEvent, Reporter, Stage, StageReport};
pub use run::{RunOptions, RunReport, run};
pub use skil_sim::Embodiment;
pub use spec::load_spec;
pub use sweep::{SweepAxis, SweepOptions, SweepPoint, SweepReport, sweep};
pub use track::{TrackAccuracy, TrackOptions, TrackReport, track};
pub use track_file::{EpisodeTracks, TrackLabels, read_tracks};
pub use train::{TrainOptions, TrainReport, train};
pub use trainable::{
    DatasetNeeds, InferenceVariant, PolicyTrainer, TrainProgress, TrainRun, TrainSummary,
    TrainableEpisode, TrainablePolicy, TrainableRegistry, TrainerSetup, TrainingData,
};

/// What every stage runs with: the plugin registry (robots, environments, backbones, proposers,
/// masks, policies), the trainable policies, and where progress and messages go.
pub struct Pipeline {
    registry: Registry,
    trainables: TrainableRegistry,
    reporter: Box<dyn Reporter>,
    overrides: Vec<SpecOverride>,
    device: Option<String>,
    observers: Vec<Arc<dyn RunObserver>>,
}

impl Pipeline {
    /// A pipeline over `registry` and `trainables` that reports nothing ([`NoReport`]).
    pub fn new(registry: Registry, trainables: TrainableRegistry) -> Self {
        Self {
            registry,
            trainables,
            reporter: Box::new(NoReport),
            overrides: Vec::new(),
            device: None,
            observers: Vec::new(),
        }
    }

    /// The same pipeline applying `overrides` (`--set KEY=VALUE`) to every spec a stage loads
    /// ([`load_spec`]), over the spec's files.
    pub fn with_overrides(mut self, overrides: Vec<SpecOverride>) -> Self {
        self.overrides = overrides;
        self
    }

    /// The spec overrides every stage applies.
    pub fn overrides(&self) -> &[SpecOverride] {
        &self.overrides
    }

    /// The same pipeline running the networks on `device` (`--device`: `cpu`, `cuda[:N]`,
    /// `wgpu[:N]`): [`load_spec`] sets the device key of the spec's policy and backbone.
    pub fn with_device(mut self, device: Option<impl ToString>) -> Self {
        self.device = device.map(|d| d.to_string());
        self
    }

    /// The device every stage runs the networks on, when one was chosen.
    pub fn device(&self) -> Option<&str> {
        self.device.as_deref()
    }

    /// The same pipeline reporting progress, messages and finished stages to `reporter`.
    pub fn with_reporter(mut self, reporter: Box<dyn Reporter>) -> Self {
        self.reporter = reporter;
        self
    }

    /// The same pipeline also showing its runs to `observer` (e.g. a rerun recording): every
    /// runtime a stage builds and every training step.
    pub fn with_observer(mut self, observer: Arc<dyn RunObserver>) -> Self {
        self.observers.push(observer);
        self
    }

    /// The observers of the runs.
    pub fn observers(&self) -> &[Arc<dyn RunObserver>] {
        &self.observers
    }

    /// Hands a runtime a stage built to every observer.
    pub(crate) fn attach_observers(
        &self,
        runtime: &mut skil_runtime::Runtime,
    ) -> anyhow::Result<()> {
        for o in &self.observers {
            o.attach(runtime)?;
        }
        Ok(())
    }

    /// The plugin registry.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// The trainable policies.
    pub fn trainables(&self) -> &TrainableRegistry {
        &self.trainables
    }

    /// Where progress and messages go.
    pub fn reporter(&self) -> &dyn Reporter {
        self.reporter.as_ref()
    }
}
