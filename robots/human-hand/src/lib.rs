//! # skil-robot-human
//!
//! A human hand as a SKIL embodiment (`[robot] plugin = "human-hand"`), for the human
//! demonstrations SKIL-H learns from: `skil collect SPEC --embodiment human` runs the task's
//! expert with this hand in place of the spec's robot and records videos without state or
//! actions.
//!
//! The hand floats: six virtual joints (translation, then yaw, pitch and roll) carry a palm,
//! curled fingers and a forearm of human proportions, and the thumb and index finger pinch
//! along the hand's y axis like a parallel gripper, so the simulator drives them as force-limited
//! fingers and a pinched object is held by contact alone. Its action space is the Franka's
//! absolute one, `[x, y, z, qx, qy, qz, qw, width]` (the pinch point's pose and opening), mapped
//! to the virtual joints in closed form.

mod plugin;

#[cfg(test)]
mod tests;

use skil_kinematics::{FingerLayout, GripperLayout, KinematicsError, ModelLayout, RobotModel};

pub use plugin::{HumanHand, HumanHandConfig};

/// The URDF text (`urdf/human_hand.urdf`).
pub const URDF: &str = include_str!("../urdf/human_hand.urdf");

/// Where the URDF lives in the source tree, for error messages.
pub const URDF_PATH: &str = "robots/human-hand/urdf/human_hand.urdf";

/// The registered plugin name.
pub const NAME: &str = "human-hand";

/// Widest pinch, metres (thumb and index finger 0–0.045 m each).
pub const MAX_WIDTH: f64 = 0.09;

/// Start pose of the pinch point: 0.30 m in front of the base, 0.45 m up, fingertips down,
/// as `[x, y, z, yaw, pitch, roll]` joint values.
pub const HOME: [f64; 6] = [0.30, 0.05, 0.45, 0.0, 0.0, 0.0];

/// TCP `hand` (the pinch point); thumb and index finger open half the width each.
pub fn layout() -> ModelLayout {
    let finger = |joint: &str| FingerLayout {
        joint: joint.into(),
        offset: 0.0,
        per_width: 0.5,
    };
    ModelLayout {
        tcp_link: Some("hand".into()),
        gripper: Some(GripperLayout {
            fingers: vec![finger("index_joint"), finger("thumb_joint")],
            max_width: MAX_WIDTH,
        }),
    }
}

/// The hand's kinematic and collision model.
pub fn model() -> Result<RobotModel, KinematicsError> {
    RobotModel::from_urdf_str(URDF, URDF_PATH, &layout())
}

/// Registers the `human-hand` factory.
pub fn register(registry: &skil_core::plugin::Registry) -> skil_core::plugin::PluginResult<()> {
    plugin::register(registry)
}
