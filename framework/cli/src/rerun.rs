//! The rerun recording of one command (`--rerun`, `--rerun-connect`): a pipeline observer that
//! logs every runtime's ticks and the training curves, and the frame logger of `skil keypoints`.
//! Built with the `rerun` feature; without it, asking for a recording is an error that says how
//! to build one.

#[cfg(feature = "rerun")]
use std::sync::Arc;

use skil_core::types::{CameraFrame, Pixel};
use skil_pipeline::Pipeline;

use crate::commands::rerun_args::RerunArgs;

/// The recording of the command that runs, when one was asked for.
pub struct Session {
    #[cfg(feature = "rerun")]
    recording: skil_rerun::Recording,
    /// Where it goes, for the closing message.
    target: String,
}

impl Session {
    /// Opens the recording `args` ask for (`None` when they ask for none) of `command` on
    /// `task`, named `command task` in the viewer (e.g. `eval button_press`).
    #[cfg(feature = "rerun")]
    pub fn open(args: &RerunArgs, command: &str, task: &str) -> anyhow::Result<Option<Self>> {
        use skil_rerun::{Layout, Recording, RerunTarget};
        if !args.wanted() {
            return Ok(None);
        }
        let target = match (&args.rerun, &args.rerun_connect) {
            (Some(path), _) => RerunTarget::File(path.clone()),
            (None, address) => RerunTarget::Connect(address.clone().unwrap_or_default()),
        };
        let layout = match command {
            "train" => Layout::Training,
            "run" => Layout::EpisodesAndTraining,
            "keypoints" => Layout::Frames,
            _ => Layout::Episodes,
        };
        let recording = Recording::open(&format!("{command} {task}"), &target, layout)?;
        let target = match target {
            RerunTarget::File(path) => path.display().to_string(),
            RerunTarget::Connect(address) => format!("the viewer at {address}"),
        };
        Ok(Some(Self { recording, target }))
    }

    /// Refuses a recording: this build has no rerun SDK.
    #[cfg(not(feature = "rerun"))]
    pub fn open(args: &RerunArgs, _command: &str, _task: &str) -> anyhow::Result<Option<Self>> {
        if args.wanted() {
            anyhow::bail!(
                "--rerun and --rerun-connect need a skil built with the `rerun` feature: \
                 cargo install --path framework/cli --features rerun"
            );
        }
        Ok(None)
    }

    /// `pipeline`, also recording its runtimes' ticks and its training steps.
    pub fn observe(&self, pipeline: Pipeline) -> Pipeline {
        #[cfg(feature = "rerun")]
        {
            pipeline.with_observer(Arc::new(Observer(self.recording.clone())))
        }
        #[cfg(not(feature = "rerun"))]
        pipeline
    }

    /// A logger of one dataset episode's frames with their matched keypoints.
    pub fn frames(&self) -> Frames {
        Frames {
            #[cfg(feature = "rerun")]
            log: self.recording.frames(),
        }
    }

    /// Writes out what is still buffered; returns where the recording went.
    pub fn finish(&self) -> anyhow::Result<&str> {
        #[cfg(feature = "rerun")]
        self.recording.finish()?;
        Ok(&self.target)
    }
}

/// Logs frames of a dataset episode ([`Session::frames`]).
pub struct Frames {
    #[cfg(feature = "rerun")]
    log: skil_rerun::FrameLog,
}

impl Frames {
    /// Frame `tick` of `episode` with its keypoints' pixels (3-D positions from the frame's
    /// depth, logged when every keypoint has one).
    pub fn log(&mut self, episode: usize, tick: usize, frame: &CameraFrame, pixels: &[Pixel]) {
        #[cfg(feature = "rerun")]
        {
            let positions: Option<Vec<[f32; 3]>> = pixels
                .iter()
                .map(|&p| {
                    frame
                        .point_in_base(p)
                        .map(|q| [q.x as f32, q.y as f32, q.z as f32])
                })
                .collect();
            self.log.log(
                episode,
                tick,
                frame,
                pixels,
                positions.as_deref().unwrap_or_default(),
            );
        }
        #[cfg(not(feature = "rerun"))]
        let _ = (episode, tick, frame, pixels);
    }
}

/// The pipeline observer over a recording.
#[cfg(feature = "rerun")]
struct Observer(skil_rerun::Recording);

#[cfg(feature = "rerun")]
impl skil_pipeline::RunObserver for Observer {
    fn attach(&self, runtime: &mut skil_runtime::Runtime) -> anyhow::Result<()> {
        self.0.attach(runtime);
        Ok(())
    }
    fn train_step(&self, progress: &skil_pipeline::TrainProgress) {
        self.0.train_step(progress);
    }
}
