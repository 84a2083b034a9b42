//! The episode recorder: a system of the `Evaluate` set that appends each tick — the camera
//! frame and robot state the tick's `Sense` read, and the action `Decide` executed from them —
//! to an [`EpisodeData`], the in-memory form of a dataset episode (the action's label, when the
//! policy gave one, in place of the action). Demonstrations (`skil
//! collect`) and recorded policy rollouts are written from it, so both hold exactly what passed
//! through the runtime.

use bevy_ecs::prelude::*;

use super::SkilSet;
use super::state::*;
use skil_dataset::EpisodeData;

/// The sizes every recorded frame has, fixed when recording is switched on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordLayout {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Length of the robot state vector; 0 records no state.
    pub state_dim: usize,
    /// Length of an action; `None` records no actions. With `state_dim` 0 the recording is a
    /// video of another embodiment (a human hand doing the task), as SKIL-H learns from.
    pub action_dim: Option<usize>,
    /// Whether frames carry a segmentation image to record.
    pub segmentation: bool,
}

/// The recording of the current episode (none while recording is off).
#[derive(Resource, Debug, Default)]
pub struct EpisodeRecorder {
    layout: Option<RecordLayout>,
    data: Option<EpisodeData>,
}

impl EpisodeRecorder {
    /// Switches recording on (with the frames' sizes) or off, from the next episode on.
    pub fn set_layout(&mut self, layout: Option<RecordLayout>) {
        self.layout = layout;
    }

    /// Starts an empty recording for a new episode (when recording is on).
    pub fn begin(&mut self) {
        self.data = self.layout.map(|l| {
            EpisodeData::new(l.width, l.height, l.state_dim, l.action_dim, l.segmentation)
        });
    }

    /// The recording so far, leaving none.
    pub fn take(&mut self) -> Option<EpisodeData> {
        self.data.take()
    }
}

/// `Evaluate`: the tick's frame, state and action into the recording. Ticks without an action
/// (the episode was over, or the policy failed) are not recorded.
pub(super) fn record(
    mut recorder: ResMut<EpisodeRecorder>,
    robots: Query<(&SensedState, &DecidedAction, Option<&DecidedLabel>), With<RobotEntity>>,
    frames: Query<&LatestFrame, With<CameraEntity>>,
    mut faults: ResMut<Faults>,
) {
    let Some(data) = recorder.data.as_mut() else {
        return;
    };
    let Ok((state, DecidedAction(Some(executed)), label)) = robots.single() else {
        return;
    };
    // A labelled action (noise-injected demonstrations) is recorded as its label.
    let action = label.and_then(|l| l.0.as_ref()).unwrap_or(executed);
    let Some(frame) = frames.single().ok().and_then(|f| f.0.as_ref()) else {
        faults.0.push(Fault {
            set: SkilSet::Evaluate,
            message: "recorder: no camera frame this tick".into(),
        });
        return;
    };
    let state = if data.state_dim() > 0 {
        state.0.vector()
    } else {
        Vec::new()
    };
    let action = data.action_dim().map(|_| action.as_slice());
    if let Err(e) = data.push_frame(frame, &state, action) {
        faults.0.push(Fault {
            set: SkilSet::Evaluate,
            message: format!("recorder: {e}"),
        });
    }
}
