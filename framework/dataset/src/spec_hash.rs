//! The hashes that tie a dataset or a checkpoint to the spec it was made with. They are
//! computed over the spec's *content* — the merged tables of its `extends` chain with the
//! `--set` overrides applied ([`TaskSpec::content`]) — not over the files' bytes: a comment, a
//! reformatting or moving a key between a spec and its base changes nothing, an override or an
//! edited value does. Each artefact records the hash of what it depends on:
//!
//! - [`dataset_hash`]: a dataset depends on everything but `[features]`, `[keypoints]`,
//!   `[policy]` and `[tracker]` (perception, tracking and learning read the data, they do not
//!   make it);
//! - [`spec_hash`]: a trained checkpoint depends on everything but `[policy.eval]`, which only
//!   says how to evaluate it, the devices (`policy.params.device`, `features.params.device`),
//!   which say where the networks run, not what they compute, and `[tracker]`, which only makes
//!   the track files that `skil track` writes beside a dataset.

use serde_json::Value as Json;
use sha2::{Digest, Sha256};
use skil_core::spec::TaskSpec;

use super::DatasetError;
use super::writer::hex;

/// The sections a dataset does not depend on.
pub const NOT_IN_DATASET: &[&str] = &["features", "keypoints", "policy", "tracker"];

/// The keys a trained checkpoint does not depend on.
pub const NOT_IN_CHECKPOINT: &[&str] = &[
    "policy.eval",
    "policy.params.device",
    "features.params.device",
    "tracker",
];

/// Hex sha256 of the spec's content without the dotted keys of `exclude`. The content is
/// written as JSON with sorted keys (TOML's own tables are sorted), so the hash depends only on
/// the values.
pub fn content_hash(spec: &TaskSpec, exclude: &[&str]) -> Result<String, DatasetError> {
    let mut table = spec.content().clone();
    for key in exclude {
        remove_dotted(&mut table, key);
    }
    let json: Json = serde_json::to_value(&table).map_err(|e| {
        DatasetError::format(spec.path(), format!("the spec's content as JSON: {e}"))
    })?;
    Ok(hex(&Sha256::digest(json.to_string().as_bytes())))
}

/// The hash a trained checkpoint records: the content without `[policy.eval]`, the devices and
/// `[tracker]`.
pub fn spec_hash(spec: &TaskSpec) -> Result<String, DatasetError> {
    content_hash(spec, NOT_IN_CHECKPOINT)
}

/// The hash a dataset records: the content without `[features]`, `[keypoints]`, `[policy]` and
/// `[tracker]`.
pub fn dataset_hash(spec: &TaskSpec) -> Result<String, DatasetError> {
    content_hash(spec, NOT_IN_DATASET)
}

fn remove_dotted(table: &mut toml::Table, key: &str) {
    match key.split_once('.') {
        None => {
            table.remove(key);
        }
        Some((head, rest)) => {
            if let Some(toml::Value::Table(inner)) = table.get_mut(head)
                && inner.contains_key(rest.split('.').next().unwrap_or(rest))
            {
                remove_dotted(inner, rest);
                // A table that held only the removed key is as if it were never written
                // (`[policy.params] device = …` alone hashes like no `[policy.params]`).
                if inner.is_empty() {
                    table.remove(head);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use skil_core::spec::SpecOverride;

    use super::*;

    const SPEC: &str = "[task]\nname = \"t\"\n[robot]\nplugin = \"franka\"\n[scene]\nbackground = [0.9, 0.9, 0.9]\n[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 2\n[policy.eval]\nepisodes_per_instance = 5\n";

    fn load(text: &str, overrides: &[&str]) -> TaskSpec {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("t.toml");
        std::fs::write(&path, text).expect("write");
        let overrides: Vec<SpecOverride> = overrides
            .iter()
            .map(|o| SpecOverride::parse(o).expect("override"))
            .collect();
        TaskSpec::load_with(Path::new(&path), &overrides).expect("spec")
    }

    fn hashes(spec: &TaskSpec) -> (String, String) {
        (
            dataset_hash(spec).expect("hash"),
            spec_hash(spec).expect("hash"),
        )
    }

    #[test]
    fn comments_and_formatting_change_no_hash() {
        let reformatted = format!(
            "# a note\n{}",
            SPEC.replace("[0.9, 0.9, 0.9]", "[ 0.9,0.9 , 0.9 ]  # grey")
        );
        assert_eq!(hashes(&load(SPEC, &[])), hashes(&load(&reformatted, &[])));
    }

    #[test]
    fn each_artefact_changes_with_what_it_depends_on() {
        let (data, ckpt) = hashes(&load(SPEC, &[]));
        // An evaluation setting changes neither.
        assert_eq!(
            hashes(&load(SPEC, &["policy.eval.episodes_per_instance=1"])),
            (data.clone(), ckpt.clone())
        );
        // Nor does the device the networks run on, or the point tracker.
        assert_eq!(
            hashes(&load(SPEC, &["policy.params.device=wgpu"])),
            (data.clone(), ckpt.clone())
        );
        let with_tracker = format!("{SPEC}[tracker]\nplugin = \"lucas-kanade\"\n");
        assert_eq!(
            hashes(&load(&with_tracker, &[])),
            (data.clone(), ckpt.clone())
        );
        // A policy setting changes the checkpoint's, not the dataset's.
        let (d, c) = hashes(&load(SPEC, &["policy.obs_horizon=3"]));
        assert_eq!(d, data);
        assert_ne!(c, ckpt);
        // A scene setting, by override or in the file, changes both, and the two agree.
        let by_override = hashes(&load(SPEC, &["scene.background=[0.5, 0.5, 0.5]"]));
        assert!(by_override.0 != data && by_override.1 != ckpt);
        let in_file = hashes(&load(
            &SPEC.replace("[0.9, 0.9, 0.9]", "[0.5, 0.5, 0.5]"),
            &[],
        ));
        assert_eq!(by_override, in_file);
    }
}
