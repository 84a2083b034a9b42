//! The robot's streams: each URDF link's collision solids (once, static) and its pose in the base
//! frame every tick, from the measured joint positions through the URDF's forward kinematics.

use rerun::{Boxes3D, Capsules3D, Color, Cylinders3D, Ellipsoids3D, FillMode, RecordingStream};
use skil_core::types::RobotState;
use skil_kinematics::{Primitive, RobotModel};

use crate::camera::{log, log_static, transform};
use crate::error::RerunError;
use crate::paths;

/// The colour of the robot's solids (sRGB).
const LINK_RGB: [u8; 3] = [170, 176, 186];

fn link_colour() -> Color {
    let [r, g, b] = LINK_RGB;
    Color::from_rgb(r, g, b)
}

/// Logs every link's collision solids, each under its link at its URDF origin (static).
pub(crate) fn log_geometry(rec: &RecordingStream, model: &RobotModel) {
    for link in model.links() {
        let entity = paths::link(&link.name);
        for (k, shape) in link.collisions.iter().enumerate() {
            let path = format!("{entity}/shape_{k}");
            log_static(rec, &path, &transform(&shape.origin));
            match shape.primitive {
                Primitive::Box { size } => {
                    let half = size.map(|s| (s / 2.0) as f32);
                    log_static(
                        rec,
                        &path,
                        &Boxes3D::from_half_sizes([half])
                            .with_colors([link_colour()])
                            .with_fill_mode(FillMode::Solid),
                    );
                }
                Primitive::Sphere { radius } => log_static(
                    rec,
                    &path,
                    &Ellipsoids3D::from_radii([radius as f32])
                        .with_colors([link_colour()])
                        .with_fill_mode(FillMode::Solid),
                ),
                Primitive::Cylinder { radius, length } => log_static(
                    rec,
                    &path,
                    &Cylinders3D::from_lengths_and_radii([length as f32], [radius as f32])
                        .with_colors([link_colour()])
                        .with_fill_mode(FillMode::Solid),
                ),
                // rerun's capsule runs from its origin along +z; ours is centred.
                Primitive::Capsule { radius, length } => log_static(
                    rec,
                    &path,
                    &Capsules3D::from_lengths_and_radii([length as f32], [radius as f32])
                        .with_translations([[0.0, 0.0, -(length / 2.0) as f32]])
                        .with_colors([link_colour()]),
                ),
            }
        }
    }
}

/// Logs every link's pose for `state` (arm, gripper opening and hand joints).
pub(crate) fn log_pose(
    rec: &RecordingStream,
    model: &RobotModel,
    state: &RobotState,
) -> Result<(), RerunError> {
    let q = model.full_configuration(
        &state.joint_positions,
        state.gripper_width,
        &state.hand_joints,
    )?;
    for (link, pose) in model.links().iter().zip(model.link_poses(&q)?) {
        log(rec, &paths::link(&link.name), &transform(&pose));
    }
    Ok(())
}
