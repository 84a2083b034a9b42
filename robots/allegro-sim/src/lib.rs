//! # skil-robot-allegro-sim
//!
//! A UFactory xArm6 with a 16-DoF Allegro right hand on its flange, as DexArt uses it, as a SKIL
//! robot plugin (`[robot] plugin = "allegro-sim"`): the URDF (written from the published figures,
//! primitive collision geometry) and an action space with DexArt's 22-d action in [-1, 1]: six palm
//! velocities (linear, then angular, base frame) mapped to arm joint velocities through the
//! Jacobian, and sixteen hand joint targets scaled to the joint limits.

mod plugin;

#[cfg(test)]
mod tests;

use skil_kinematics::{KinematicsError, ModelLayout, RobotModel};

pub use plugin::{Allegro, AllegroConfig};

/// The URDF text (`urdf/xarm6_allegro.urdf`).
pub const URDF: &str = include_str!("../urdf/xarm6_allegro.urdf");

/// Where the URDF lives in the source tree, for error messages.
pub const URDF_PATH: &str = "robots/allegro-sim/urdf/xarm6_allegro.urdf";

/// The registered plugin name.
pub const NAME: &str = "allegro-sim";

/// Arm configuration with the palm at (0.4, 0, 0.45) m, fingers pointing down (solved once by
/// IK; checked by the tests).
pub const HOME: [f64; 6] = [0.0, -0.272_263_710, -1.187_558_361, 0.0, 1.459_822_070, 0.0];

/// TCP `palm` (the centre of the palm); no parallel gripper: the 16 hand joints are the hand.
pub fn layout() -> ModelLayout {
    ModelLayout {
        tcp_link: Some("palm".into()),
        gripper: None,
    }
}

/// The xArm6 + Allegro kinematic and collision model.
pub fn model() -> Result<RobotModel, KinematicsError> {
    RobotModel::from_urdf_str(URDF, URDF_PATH, &layout())
}

/// Registers the `allegro-sim` robot factory.
pub fn register(registry: &skil_core::plugin::Registry) -> skil_core::plugin::PluginResult<()> {
    plugin::register(registry)
}
