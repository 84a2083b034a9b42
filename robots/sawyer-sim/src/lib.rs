//! # skil-robot-sawyer-sim
//!
//! The Rethink Sawyer with a two-finger gripper as MetaWorld uses it, as a SKIL robot plugin
//! (`[robot] plugin = "sawyer-sim"`): the URDF (written from sawyer_description's published
//! figures, primitive collision geometry) and an action space with MetaWorld's action semantics: a 4-d
//! action in [-1, 1] whose first three values move the TCP target by `× 0.01 m` (clipped to the
//! task workspace) with the gripper pointing down, and whose last value drives the fingers.
//!
//! MetaWorld moves a mocap body welded to the hand; here the target is reached through IK on the
//! arm, so the same actions drive an arm whose joints the guard can check.

mod plugin;

#[cfg(test)]
mod tests;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use skil_kinematics::{FingerLayout, GripperLayout, KinematicsError, ModelLayout, RobotModel};

pub use plugin::{Sawyer, SawyerConfig};

/// The URDF text (`urdf/sawyer.urdf`).
pub const URDF: &str = include_str!("../urdf/sawyer.urdf");

/// Where the URDF lives in the source tree, for error messages.
pub const URDF_PATH: &str = "robots/sawyer-sim/urdf/sawyer.urdf";

/// The registered plugin name.
pub const NAME: &str = "sawyer-sim";

/// Opening of the gripper with both fingers at 0 (MetaWorld's open state), metres.
pub const MAX_WIDTH: f64 = 0.08;

/// Metres of TCP motion per unit action (MetaWorld's `action_scale = 1/100`).
pub const ACTION_SCALE: f64 = 0.01;

/// MetaWorld's hand workspace in the benchmark (= base) frame, metres.
pub const WORKSPACE_MIN: [f64; 3] = [-0.2, 0.5, 0.06];
/// Upper corner of [`WORKSPACE_MIN`]'s box.
pub const WORKSPACE_MAX: [f64; 3] = [0.2, 0.7, 0.6];

/// Arm configuration with the TCP at MetaWorld's hand start (0, 0.6, 0.2), pointing down
/// (solved once by IK from Rethink's neutral pose; checked by the tests).
pub const HOME: [f64; 7] = [
    -0.004_134_518,
    -0.941_291_483,
    -0.395_267_677,
    1.689_250_641,
    0.297_862_819,
    0.882_702_005,
    1.223_371_003,
];

/// The fixed TCP orientation of MetaWorld's hand: z (the approach) straight down, fingers
/// opening along the base x axis.
pub fn hand_rotation() -> UnitQuaternion<f64> {
    let m = Matrix3::new(0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// TCP `right_gripper_tcp`; MetaWorld's fingers: `r_close` in [0, 0.04] and `l_close` in
/// [-0.03, 0], both 0 when open, closing towards each other.
pub fn layout() -> ModelLayout {
    ModelLayout {
        tcp_link: Some("right_gripper_tcp".into()),
        gripper: Some(GripperLayout {
            fingers: vec![
                FingerLayout {
                    joint: "r_close".into(),
                    offset: MAX_WIDTH / 2.0,
                    per_width: -0.5,
                },
                FingerLayout {
                    joint: "l_close".into(),
                    offset: -MAX_WIDTH / 2.0,
                    per_width: 0.5,
                },
            ],
            max_width: MAX_WIDTH,
        }),
    }
}

/// The Sawyer's kinematic and collision model.
pub fn model() -> Result<RobotModel, KinematicsError> {
    RobotModel::from_urdf_str(URDF, URDF_PATH, &layout())
}

/// Registers the `sawyer-sim` robot factory.
pub fn register(registry: &skil_core::plugin::Registry) -> skil_core::plugin::PluginResult<()> {
    plugin::register(registry)
}
