//! The viewer layout a recording suggests: a default blueprint, which the viewer shows until the
//! user arranges views of their own (and restores with "reset blueprint").

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

use crate::paths;

/// What a recording holds, and so which views it opens with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Runtime episodes (`collect`, `eval`): the camera with its keypoints, the base frame in
    /// 3-D, the actions, the guard's verdicts and the episode log.
    Episodes,
    /// Training curves (`train`).
    Training,
    /// Both, in two tabs (`run`).
    EpisodesAndTraining,
    /// Dataset frames with their keypoints (`keypoints`): the camera and the base frame.
    Frames,
}

impl Layout {
    /// The blueprint of this layout, side panels collapsed so the views have the room, on the
    /// timeline that orders the whole recording.
    pub(crate) fn blueprint(self) -> Blueprint {
        let timeline = match self {
            Layout::Episodes | Layout::EpisodesAndTraining => paths::STEP,
            Layout::Training => paths::TRAIN_STEP,
            Layout::Frames => paths::TICK,
        };
        let root: ContainerLike = match self {
            Layout::Episodes => episodes().into(),
            Layout::Training => training().into(),
            Layout::EpisodesAndTraining => Tabs::new([episodes().into(), training().into()]).into(),
            Layout::Frames => Horizontal::new([camera(), base_frame()]).into(),
        };
        Blueprint::new(root)
            .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
            .with_time_panel(TimePanel::new().with_timeline(timeline))
    }
}

/// The camera image with the 2-D keypoints and trails drawn over it (depth and segmentation
/// stay in the recording, out of this view, where they would cover the image).
fn camera() -> ContainerLike {
    Spatial2DView::new("camera")
        .with_origin(paths::IMAGE)
        .with_contents([paths::RGB, paths::KEYPOINTS_2D, paths::TRAILS_2D].map(|p| format!("/{p}")))
        .into()
}

/// The base frame: robot links, camera frustum, 3-D keypoints and their paths.
fn base_frame() -> ContainerLike {
    Spatial3DView::new("base frame")
        .with_origin(paths::WORLD)
        .into()
}

/// The episodes' views.
fn episodes() -> Horizontal {
    let left = Vertical::new([
        camera(),
        TextLogView::new("episodes and guard")
            .with_contents([
                format!("/{}", paths::EPISODE),
                format!("/{}", paths::GUARD_LOG),
            ])
            .into(),
    ])
    .with_row_shares([3.0, 1.0]);
    let right = Vertical::new([
        base_frame(),
        TimeSeriesView::new("actions: commanded and executed")
            .with_origin(format!("/{}", paths::ACTION))
            .into(),
        TimeSeriesView::new("guard: 0 accepted, 1 clamped, 2 rejected")
            .with_origin(format!("/{}", paths::GUARD_VERDICT))
            .into(),
    ])
    .with_row_shares([3.0, 2.0, 1.0]);
    Horizontal::new([left.into(), right.into()]).with_name("episodes")
}

/// The training curves.
fn training() -> Vertical {
    Vertical::new([
        TimeSeriesView::new("loss")
            .with_contents([
                format!("/{}", paths::TRAIN_LOSS),
                format!("/{}", paths::TRAIN_VAL_LOSS),
            ])
            .into(),
        TimeSeriesView::new("learning rate")
            .with_origin(format!("/{}", paths::TRAIN_LR))
            .into(),
    ])
    .with_name("training")
}
