//! What the simulator's integration tests share: task paths and a registry with the robots.

use std::path::{Path, PathBuf};

use skil_core::plugin::Registry;

/// `tasks/<rel>` of the repository.
pub fn task_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(rel)
}

/// A registry with the three in-tree robots.
pub fn registry() -> Registry {
    let r = Registry::new();
    skil_robot_franka::register(&r).expect("franka registers");
    skil_robot_sawyer_sim::register(&r).expect("sawyer-sim registers");
    skil_robot_allegro_sim::register(&r).expect("allegro-sim registers");
    r
}
