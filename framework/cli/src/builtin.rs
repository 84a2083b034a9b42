//! The plugins compiled into `skil`. Each in-tree plugin crate exposes `register(&Registry)`;
//! trainable policies also `register_trainable(&mut TrainableRegistry)`.

use skil_core::plugin::{PluginResult, Registry};
use skil_pipeline::TrainableRegistry;

/// A registry with every built-in plugin.
pub fn registry() -> PluginResult<Registry> {
    let registry = Registry::new();
    skil_robot_franka::register(&registry)?;
    skil_robot_human::register(&registry)?;
    skil_robot_sawyer_sim::register(&registry)?;
    skil_robot_allegro_sim::register(&registry)?;
    skil_proposers::register(&registry)?;
    skil_masks::register(&registry)?;
    skil_trackers::register(&registry)?;
    skil_backbone_dinov2::register(&registry)?;
    skil_sim::register(&registry)?;
    skil_bridge::register(&registry)?;
    skil_policy_skil::register(&registry)?;
    skil_policy_dp::register(&registry)?;
    skil_policy_skil_h::register(&registry)?;
    Ok(registry)
}

/// The built-in trainable policies (`skil`, `dp`).
pub fn trainables() -> anyhow::Result<TrainableRegistry> {
    let mut trainables = TrainableRegistry::new();
    skil_policy_skil::register_trainable(&mut trainables)?;
    skil_policy_dp::register_trainable(&mut trainables)?;
    skil_policy_skil_h::register_trainable(&mut trainables)?;
    Ok(trainables)
}
