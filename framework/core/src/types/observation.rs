//! The observation window a policy acts on.

use std::collections::VecDeque;
use std::sync::Arc;

use super::{CameraFrame, DescriptorFrame, RobotState};

/// What the policy sees of one control tick.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsFrame {
    /// Keypoint descriptors of the frame (absent for policies that do not use keypoints).
    pub descriptors: Option<DescriptorFrame>,
    /// The robot's state vector as its plugin defines it (`RobotState::vector`).
    pub robot_state: Vec<f32>,
    /// Time of the tick in seconds since the start of the episode.
    pub stamp: f64,
    /// The tick's camera capture, for policies that read images or depth (Diffusion Policy,
    /// DP3); `None` where the host has no camera or does not pass frames (the C ABI does not).
    /// Shared, so that a window of frames costs no copies of the images.
    pub camera: Option<Arc<CameraFrame>>,
}

/// The last `T_o` observation frames, oldest first.
///
/// At the start of an episode the window is filled by repeating the first frame, as Diffusion
/// Policy pads at episode edges.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsWindow {
    horizon: usize,
    frames: VecDeque<ObsFrame>,
    /// The full state behind the newest frame's vector.
    latest_state: Option<RobotState>,
}

impl ObsWindow {
    /// An empty window of `horizon` (T_o ≥ 1) frames.
    pub fn new(horizon: usize) -> Self {
        let horizon = horizon.max(1);
        Self {
            horizon,
            frames: VecDeque::with_capacity(horizon),
            latest_state: None,
        }
    }

    /// Adds the newest frame; the first frame of an episode fills the whole window.
    pub fn push(&mut self, frame: ObsFrame) {
        if self.frames.is_empty() {
            self.frames.extend(std::iter::repeat_n(frame, self.horizon));
            return;
        }
        if self.frames.len() == self.horizon {
            self.frames.pop_front();
        }
        self.frames.push_back(frame);
    }

    /// Forgets every frame (episode reset).
    pub fn clear(&mut self) {
        self.frames.clear();
        self.latest_state = None;
    }

    /// Records the full robot state the newest frame's `robot_state` vector was made from.
    pub fn set_latest_state(&mut self, state: RobotState) {
        self.latest_state = Some(state);
    }

    /// The full robot state (joint positions, f64 TCP pose, gripper) of the newest tick, as the
    /// robot plugin reported it. Policies that plan in task space (scripted experts,
    /// teleoperation) read it; learned policies use the frames' `robot_state` vectors.
    pub fn latest_state(&self) -> Option<&RobotState> {
        self.latest_state.as_ref()
    }
    /// The observation horizon T_o.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// Whether no frame was pushed since the last reset.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
    /// The frames, oldest first.
    pub fn frames(&self) -> impl ExactSizeIterator<Item = &ObsFrame> {
        self.frames.iter()
    }
    /// The newest frame.
    pub fn latest(&self) -> Option<&ObsFrame> {
        self.frames.back()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64) -> ObsFrame {
        ObsFrame {
            descriptors: None,
            robot_state: vec![t as f32],
            stamp: t,
            camera: None,
        }
    }

    #[test]
    fn first_frame_pads_then_window_slides() {
        let mut w = ObsWindow::new(3);
        w.push(frame(0.0));
        assert_eq!(w.frames().map(|f| f.stamp).collect::<Vec<_>>(), [0.0; 3]);
        w.push(frame(1.0));
        w.push(frame(2.0));
        w.push(frame(3.0));
        assert_eq!(
            w.frames().map(|f| f.stamp).collect::<Vec<_>>(),
            [1.0, 2.0, 3.0]
        );
    }
}
