//! # skil-core
//!
//! The API of the SKIL framework (Semantic Keypoint Imitation Learning) that every plugin
//! compiles against: the task spec, the plugin traits and their registry (static and C-ABI
//! plugins), and the data types that cross plugin boundaries.
//!
//! The rest of the framework builds on it, one crate per concern: `skil-kinematics` (URDF
//! models, FK, IK), `skil-safety` (the command guard), `skil-hal` (the one HAL), `skil-dataset`
//! (the episode format), `skil-runtime` (the bevy_ecs control loop) and `skil-keypoints`
//! (matching and descriptors). This crate depends on none of them, nor on burn, rapier or
//! bevy: a plugin author compiles only the API they implement.

pub mod plugin;
pub mod rng;
pub mod spec;
pub mod types;
