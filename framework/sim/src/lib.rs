//! # skil-sim
//!
//! The SKIL simulator: rapier3d physics held in a bevy_ecs world, a ray-cast RGB-D camera,
//! procedural object categories and the scene a task spec describes.

pub mod camera;
pub mod colour;
pub mod env;
pub mod error;
pub mod objects;
pub mod physics;
pub mod robot;
pub mod scene;
pub mod segment;
pub mod shape;
pub mod view;

pub use camera::{DepthNoise, Lighting, RayCamera, RenderItem, RenderScene};
pub use env::{SimEnvironment, add_sim_systems};
pub use error::{SimError, SimResult};
pub use robot::{RobotAttachment, SimJointBackend, SimRobot};
pub use scene::{BuiltScene, SceneConfig};
pub use segment::{Segment, SegmentKind, SegmentTable};
pub use view::SceneView;
