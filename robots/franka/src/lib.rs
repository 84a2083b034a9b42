//! # skil-robot-franka
//!
//! The Franka Emika Panda with the Franka Hand as a SKIL robot plugin (`[robot] plugin =
//! "franka"`): the URDF (written from the published kinematic figures, primitive collision
//! geometry), its [`ModelLayout`] (TCP between the fingertips, a symmetric two-finger gripper), its
//! defaults, and the paper's real-robot action space: an absolute TCP pose plus gripper width, or
//! a delta mode.
//!
//! Lifecycle, state and commands are skil-core's one HAL (`skil_hal::Hal`), built from
//! this plugin's description; physics and a real driver plug in behind its
//! [`skil_core::plugin::JointBackend`].

mod plugin;

#[cfg(test)]
mod tests;

use skil_kinematics::{FingerLayout, GripperLayout, KinematicsError, ModelLayout, RobotModel};

pub use plugin::{ActionMode, Franka, FrankaConfig};

/// The URDF text (`urdf/panda.urdf`).
pub const URDF: &str = include_str!("../urdf/panda.urdf");

/// Where the URDF lives in the source tree, for error messages.
pub const URDF_PATH: &str = "robots/franka/urdf/panda.urdf";

/// The registered plugin name.
pub const NAME: &str = "franka";

/// Largest opening of the Franka Hand, metres (two fingers of 0–0.04 m each).
pub const MAX_WIDTH: f64 = 0.08;

/// Franka's "ready" configuration (radians): TCP about 0.31 m in front of the base at 0.49 m
/// height, pointing down.
pub const HOME: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// TCP `panda_hand_tcp`; the fingers open symmetrically, half the width each.
pub fn layout() -> ModelLayout {
    let finger = |joint: &str| FingerLayout {
        joint: joint.into(),
        offset: 0.0,
        per_width: 0.5,
    };
    ModelLayout {
        tcp_link: Some("panda_hand_tcp".into()),
        gripper: Some(GripperLayout {
            fingers: vec![finger("panda_finger_joint1"), finger("panda_finger_joint2")],
            max_width: MAX_WIDTH,
        }),
    }
}

/// The Panda's kinematic and collision model.
pub fn model() -> Result<RobotModel, KinematicsError> {
    RobotModel::from_urdf_str(URDF, URDF_PATH, &layout())
}

/// Registers the `franka` robot factory.
pub fn register(registry: &skil_core::plugin::Registry) -> skil_core::plugin::PluginResult<()> {
    plugin::register(registry)
}
