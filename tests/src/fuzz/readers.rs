//! The readers under test, each behind a function that takes the input's bytes and drives the
//! public entry point a command uses, then everything a command does next with what it read.
//! Errors are correct answers (their messages are rendered, which exercises the locating code);
//! a panic is a bug.

use std::path::Path;

use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;
use skil_dataset::{Dataset, META_FILE};
use skil_kinematics::{ModelLayout, RobotModel, UrdfTree, describe};
use skil_policy_skil::SkilPolicy;
use skil_sim::SimRun;

/// Camera images larger than this are not simulated: rendering time grows with the pixel
/// count, and image size limits are the spec validation's to set, not this harness's.
pub const MAX_SIMULATED_PIXELS: u64 = 256 * 256;

/// A registry with every plugin `skil` links.
pub fn registry() -> Registry {
    let r = Registry::new();
    let registered = [
        skil_robot_franka::register(&r),
        skil_robot_sawyer_sim::register(&r),
        skil_robot_allegro_sim::register(&r),
        skil_proposers::register(&r),
        skil_masks::register(&r),
        skil_backbone_dinov2::register(&r),
        skil_sim::register(&r),
        skil_policy_skil::register(&r),
    ];
    for result in registered {
        result.expect("built-in plugins register");
    }
    r
}

/// A task spec as `validate` and `collect` read it: parse (with `extends` resolved from
/// `path`'s folder), plugin checks, the camera model, then the simulator with its robot built
/// from the spec's sections.
pub fn spec(text: &[u8], path: &Path, registry: &Registry) {
    let Ok(text) = std::str::from_utf8(text) else {
        return;
    };
    let spec = match TaskSpec::parse_str(text, path) {
        Ok(spec) => spec,
        Err(errors) => {
            let _ = errors.to_string();
            return;
        }
    };
    if let Err(errors) = spec.check_plugins(registry) {
        let _ = errors.to_string();
        return;
    }
    let _ = spec.camera_model();
    let pixels = spec
        .camera
        .as_ref()
        .map_or(0, |c| u64::from(c.width) * u64::from(c.height));
    if pixels <= MAX_SIMULATED_PIXELS {
        match SimRun::from_spec(&spec, registry) {
            Ok(task) => drop(task),
            Err(errors) => {
                let _ = errors.to_string();
            }
        }
    }
}

/// A URDF as a robot plugin loads it with `layout`, then `skil robot`'s description and the
/// link poses of the zero configuration.
pub fn urdf(text: &[u8], layout: &ModelLayout) {
    let Ok(text) = std::str::from_utf8(text) else {
        return;
    };
    if let Err(e) = UrdfTree::from_str(text, "<fuzz>") {
        let _ = e.to_string();
    }
    match RobotModel::from_urdf_str(text, "<fuzz>", layout) {
        Ok(model) => {
            let _ = describe(&model);
            let _ = model.link_poses(&model.zero_configuration());
            let _ = model.tcp_pose(&vec![0.0; model.arm_dof()]);
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// The dataset folder `dir` as `describe` and `train` read it: `meta.json`, then every episode
/// (at most 4) and its first camera frames.
pub fn dataset(dir: &Path) {
    let data = match Dataset::open(dir) {
        Ok(d) => d,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    let _ = data.meta().camera.model();
    for index in 0..data.len().min(4) {
        match data.load_episode(index) {
            Ok(episode) => {
                for t in 0..episode.frames().min(3) {
                    let _ = episode.state_at(t);
                    let _ = episode.action_at(t);
                    let _ = data.camera_frame(index, &episode, t, 0.1);
                }
            }
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
}

/// Writes a dataset folder: `meta` as `meta.json` and each (name, bytes) episode file.
pub fn write_dataset(dir: &Path, meta: &[u8], episodes: &[(String, Vec<u8>)]) {
    std::fs::write(dir.join(META_FILE), meta).expect("temp folder is writable");
    for (name, bytes) in episodes {
        // Names come from the seed dataset, never from fuzz input.
        std::fs::write(dir.join(name), bytes).expect("temp folder is writable");
    }
}

/// `meta` with each episode entry's `sha256` set to that of its file in `episodes`, so that a
/// mutated episode reaches the decoder behind the hash check. `None` when `meta` is not JSON
/// with an episode list.
pub fn with_episode_hashes(meta: &[u8], episodes: &[(String, Vec<u8>)]) -> Option<Vec<u8>> {
    use sha2::{Digest, Sha256};
    let mut json: serde_json::Value = serde_json::from_slice(meta).ok()?;
    for entry in json.get_mut("episodes")?.as_array_mut()? {
        let file = entry.get("file")?.as_str()?.to_string();
        if let Some((_, bytes)) = episodes.iter().find(|(name, _)| *name == file) {
            let sha: String = Sha256::digest(bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
            *entry.get_mut("sha256")? = serde_json::Value::String(sha);
        }
    }
    serde_json::to_vec_pretty(&json).ok()
}

/// The checkpoint file at `path` as `eval` and `bench` read it: metadata, configuration and
/// normaliser checks, then the EMA network built and its weights loaded.
pub fn checkpoint(path: &Path) {
    match SkilPolicy::load(path) {
        Ok(policy) => drop(policy),
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// A safetensors file split into its header JSON and its data.
pub fn split_safetensors(bytes: &[u8]) -> Option<(serde_json::Value, &[u8])> {
    let n = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?);
    let end = 8usize.checked_add(usize::try_from(n).ok()?)?;
    let header = serde_json::from_slice(bytes.get(8..end)?).ok()?;
    Some((header, &bytes[end..]))
}

/// A safetensors file of `header` (JSON text, length prefix recomputed) and `data`.
pub fn join_safetensors(header: &[u8], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + header.len() + data.len());
    out.extend((header.len() as u64).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(data);
    out
}
