//! Robot kinematics from URDF: [`RobotModel`] (links, joints, limits, collision solids per link,
//! named frames), forward kinematics of every link, the TCP Jacobian and inverse kinematics with
//! restarts, built on urdf-rs and k.
//!
//! ```
//! use skil_kinematics::{IkOptions, ModelLayout, RobotModel};
//!
//! let urdf = r#"<robot name="two">
//!   <link name="base"/><link name="l1"/><link name="tip"/>
//!   <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
//!     <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1"/></joint>
//!   <joint name="j2" type="prismatic"><parent link="l1"/><child link="tip"/>
//!     <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.5" velocity="1"/></joint>
//! </robot>"#;
//! let model = RobotModel::from_urdf_str(urdf, "<string>", &ModelLayout::default())?;
//! assert_eq!(model.tcp_link(), "tip");
//! let tcp = model.tcp_pose(&[std::f64::consts::FRAC_PI_2, 0.25])?;
//! assert!((tcp.translation.vector - nalgebra::Vector3::new(0.0, 0.75, 0.0)).norm() < 1e-12);
//! # Ok::<(), skil_kinematics::KinematicsError>(())
//! ```
//!
//! Math types: the public API is nalgebra 0.35; [`convert_k`] and [`convert_glam`] are the only
//! places that touch k's nalgebra 0.30 and parry3d's glam.

mod chain;
pub mod convert_glam;
pub mod convert_k;
mod error;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures;
mod ik;
mod model;
mod report;
mod shapes;
mod urdf;
mod xml_check;

#[cfg(test)]
pub(crate) mod tests;

pub use error::KinematicsError;
pub use ik::{IkError, IkMode, IkOptions, IkSolution};
pub use model::{FingerLayout, Gripper, GripperLayout, ModelLayout, RobotModel};
pub use report::{IkReport, describe, fk_report, ik_report, pose_from_xyz_wxyz};
pub use shapes::{CollisionShape, Primitive, pose_from_xyz_rpy};
pub use urdf::{JointInfo, JointKind, JointLimits, LinkInfo, UrdfTree};
pub use xml_check::{MAX_URDF_BYTES, MAX_URDF_JOINTS, MAX_URDF_LINKS};
