//! # skil-sim
//!
//! The SKIL simulator: rapier3d physics held in a bevy_ecs world, a ray-cast RGB-D camera,
//! procedural object categories and the scene a task spec describes.

pub mod camera;
pub mod collect;
pub mod colour;
pub mod contact;
pub mod embodiment;
pub mod env;
pub mod error;
pub mod expert;
pub mod expert_policy;
pub mod objects;
pub mod physics;
pub mod robot;
pub mod run;
pub mod scene;
pub mod segment;
pub mod shape;
pub mod shared;
pub mod spec;
pub mod step;
pub mod style;
pub mod success;
pub mod view;

pub use camera::{DepthNoise, Lighting, RayCamera, RenderItem, RenderScene};
pub use collect::{
    CollectError, CollectOptions, CollectSummary, ExpertEpisode, collect, record_layout,
    run_expert_episode, run_expert_episode_with,
};
pub use embodiment::{Embodiment, HUMAN_HAND_PLUGIN, human_spec};
pub use env::{PLUGIN_NAME, SimEnvironment, add_sim_systems, register};
pub use error::{SimError, SimResult};
pub use expert::{Expert, ExpertStatus, ExpertStep};
pub use expert_policy::{ExpertPolicy, ExpertProgress};
pub use robot::{RobotAttachment, SimJointBackend, SimRobot};
pub use run::SimRun;
pub use scene::{BuiltScene, SceneConfig};
pub use segment::{Segment, SegmentKind, SegmentTable};
pub use shared::SimHandle;
pub use spec::SimSpec;
pub use style::MotionStyle;
pub use success::SuccessCheck;
pub use view::SceneView;
