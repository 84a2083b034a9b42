//! # skil-core
//!
//! The core of the SKIL framework (Semantic Keypoint Imitation Learning): the task spec, the
//! plugin API and its registry, the data types that cross plugin boundaries, and the bevy_ecs
//! runtime that wires plugins into a fixed-rate control loop.
//!
//! This crate deliberately depends on neither burn nor rapier: a plugin author compiles only what
//! their plugin uses.

pub mod dataset;
pub mod hal;
pub mod keypoints;
pub mod kinematics;
pub mod plugin;
pub mod rng;
pub mod runtime;
pub mod safety;
pub mod spec;
pub mod types;
