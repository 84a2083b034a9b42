//! The task spec: one TOML file per task, typed sections, `extends` for shared defaults, and
//! errors that name the file, key path, line and column.
//!
//! ```no_run
//! use skil_core::spec::TaskSpec;
//! let spec = TaskSpec::load("tasks/metaworld/button_press.toml".as_ref())?;
//! println!("{} runs at {} Hz", spec.task.name, spec.task.control_hz);
//! # Ok::<(), skil_core::spec::SpecErrors>(())
//! ```
//!
//! The framework defines `[task]`, `[robot]`, `[camera]`, `[features]`, `[keypoints]`,
//! `[policy]` and `[safety]` ([`TaskSpec::SECTIONS`]). Any other top-level section belongs to
//! the environment: it is kept as written and read by the environment with
//! [`TaskSpec::section`], whose errors are located like these (the simulator's `[scene]`,
//! `[expert]` and `[success]` are parsed and checked by `skil-sim`). The environment reports
//! the sections it does not read ([`TaskSpec::unclaimed_sections`]).
//!
//! Every number is checked where the spec is read: floats must be finite (anywhere, plugin
//! `params` included) and the typed keys must lie within the documented [`limits`].
//!
//! Relative paths inside a spec (`extends`, `keypoints.reference.image`, library plugins) are
//! resolved against the directory of the file that names them; a library plugin path that does
//! not exist there is tried against the current directory, so `plugin =
//! "target/release/libmy_plugin.so"` works from the workspace root.

mod check;
mod error;
mod finite;
pub mod limits;
mod load;
mod overrides;
mod sections;
mod source;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

pub use check::SpecChecks;
pub use error::{SpecError, SpecErrors};
pub use overrides::SpecOverride;
pub use sections::*;
pub use source::{KeySegment, MAX_SPEC_BYTES, SourceFile, format_path, parse_path};

use crate::types::{CameraExtrinsics, CameraIntrinsics};

/// Whether a plugin name in a spec is a path to a shared library rather than a registered name.
pub fn is_library_path(name: &str) -> bool {
    let p = Path::new(name);
    name.contains('/')
        || name.contains('\\')
        || matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("so" | "dylib" | "dll")
        )
}

/// A parsed, merged and structurally checked task spec.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// `[task]` (required).
    pub task: TaskSection,
    /// `[robot]` (required): the robot plugin and its parameters.
    pub robot: PluginRef,
    /// `[camera]`.
    #[serde(default)]
    pub camera: Option<CameraSection>,
    /// `[features]`: the feature extractor plugin.
    #[serde(default)]
    pub features: Option<PluginRef>,
    /// `[keypoints]`.
    #[serde(default)]
    pub keypoints: Option<KeypointsSection>,
    /// `[policy]`.
    #[serde(default)]
    pub policy: Option<PolicySection>,
    /// `[safety]`.
    #[serde(default)]
    pub safety: Option<SafetySection>,
    /// `[tracker]`: the point tracker that follows keypoints through videos (`skil track`).
    #[serde(default)]
    pub tracker: Option<PluginRef>,
    /// The top-level sections the framework does not define, as written: the environment's
    /// own (the simulator's `[scene]`, `[expert]`, `[success]`), read with [`TaskSpec::section`].
    #[serde(skip)]
    sections: toml::Table,
    #[serde(skip)]
    sources: Sources,
}

/// The sources a spec was read from, most derived first (kept to locate later errors): its
/// `--set` overrides (the first `overrides` entries, last given first), then its files; and the
/// merged table they make.
#[derive(Debug, Clone, Default)]
struct Sources {
    files: Arc<Vec<SourceFile>>,
    overrides: usize,
    content: Arc<toml::Table>,
}

impl PartialEq for Sources {
    fn eq(&self, _: &Self) -> bool {
        // Two specs are equal when their contents are, wherever they were read from.
        true
    }
}

impl TaskSpec {
    /// The top-level sections the framework defines; any other belongs to the environment.
    pub const SECTIONS: &'static [&'static str] = &[
        "task",
        "robot",
        "camera",
        "features",
        "keypoints",
        "policy",
        "safety",
        "tracker",
    ];

    /// Reads, merges and structurally checks the spec at `path` (no plugin lookups; see
    /// [`TaskSpec::check_plugins`]). Returns every problem found.
    pub fn load(path: &Path) -> Result<Self, SpecErrors> {
        Self::load_with(path, &[])
    }

    /// [`TaskSpec::load`] with `overrides` merged over the files, in order (a later override of
    /// the same key wins). They are checked as the files are; an error in one names it
    /// (`--set policy.train.epochs=x: …`).
    pub fn load_with(path: &Path, overrides: &[SpecOverride]) -> Result<Self, SpecErrors> {
        let mut merged = load::read_chain(path)?;
        load::apply_overrides(&mut merged, overrides)?;
        Self::finish(merged)
    }

    /// Like [`TaskSpec::load`] for a spec held in memory; `path` is used in messages and to
    /// resolve relative paths.
    pub fn parse_str(text: &str, path: &Path) -> Result<Self, SpecErrors> {
        if text.len() as u64 > MAX_SPEC_BYTES {
            return Err(SpecError::file(
                path,
                format!(
                    "spec is {} bytes, larger than the {MAX_SPEC_BYTES} byte limit",
                    text.len()
                ),
            )
            .into());
        }
        let first = SourceFile {
            path: path.to_path_buf(),
            text: text.to_string(),
        };
        Self::finish(load::read_chain_from(path.to_path_buf(), Some(first))?)
    }

    fn finish(merged: load::Merged) -> Result<Self, SpecErrors> {
        // A non-finite number would make later checks fail at the wrong key (a NaN camera
        // position reads as a camera that sees nothing), so nothing else is checked until every
        // number is finite.
        let non_finite = finite::non_finite(&merged.table, &merged.files);
        if !non_finite.is_empty() {
            return Err(SpecErrors(non_finite));
        }
        let content = Arc::new(merged.table.clone());
        let overrides = merged.overrides;
        let (mut spec, files) = load::deserialize(merged)?;
        spec.sources = Sources {
            files: Arc::new(files),
            overrides,
            content,
        };
        let errors = check::structure(&spec);
        if errors.is_empty() {
            Ok(spec)
        } else {
            Err(SpecErrors(errors))
        }
    }

    /// The file the spec was loaded from (the most derived one).
    pub fn path(&self) -> &Path {
        self.files().next().unwrap_or(Path::new(""))
    }

    /// Every file of the `extends` chain, most derived first.
    pub fn files(&self) -> impl Iterator<Item = &Path> {
        self.sources
            .files
            .iter()
            .skip(self.sources.overrides)
            .map(|f| f.path.as_path())
    }

    /// The `--set` overrides the spec was loaded with, as given (`KEY=VALUE`), in order.
    pub fn overrides(&self) -> impl Iterator<Item = &str> {
        self.sources.files[..self.sources.overrides]
            .iter()
            .rev()
            .filter_map(|f| f.path.to_str())
            .map(|p| p.strip_prefix(overrides::OVERRIDE_PREFIX).unwrap_or(p))
    }

    /// The merged table the spec was read from: every file of the chain with the overrides
    /// applied, `extends` removed. Comments and formatting are gone, so it is what content
    /// hashes of a spec are computed over.
    pub fn content(&self) -> &toml::Table {
        &self.sources.content
    }

    /// Resolves a path written in the spec: relative to the spec's directory when it exists
    /// there, else as given (relative to the current directory).
    pub fn resolve_path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            return p.to_path_buf();
        }
        let beside = self.path().parent().unwrap_or(Path::new(".")).join(p);
        if beside.exists() {
            beside
        } else {
            p.to_path_buf()
        }
    }

    /// A plugin name as the registry should see it: library paths resolved with
    /// [`TaskSpec::resolve_path`], registered names unchanged.
    pub fn plugin_name(&self, name: &str) -> String {
        if is_library_path(name) {
            self.resolve_path(Path::new(name)).display().to_string()
        } else {
            name.to_string()
        }
    }

    /// An error about `key` (a dotted path), located in the file that sets it.
    pub fn error_at(&self, key: &str, message: impl Into<String>) -> SpecError {
        load::locate_error(&self.sources.files, &parse_path(key), message.into())
    }

    /// The environment's section `[name]`, deserialized into `T`; `None` when the spec has no
    /// such section. A type error names the file, line, column and full key path, as the
    /// framework's own sections' errors do.
    pub fn section<T: serde::de::DeserializeOwned>(
        &self,
        name: &str,
    ) -> Result<Option<T>, SpecError> {
        match self.sections.get(name) {
            None => Ok(None),
            Some(v) => load::deserialize_at(
                v.clone(),
                &[KeySegment::Key(name.to_string())],
                &self.sources.files,
            )
            .map(Some),
        }
    }

    /// The raw value at dotted key path `key` of an environment section (`scene.table`), for a
    /// part of the framework that needs one number of the environment's world without parsing
    /// its section.
    pub fn section_value(&self, key: &str) -> Option<&toml::Value> {
        let mut path = parse_path(key).into_iter();
        let Some(KeySegment::Key(first)) = path.next() else {
            return None;
        };
        let mut value = self.sections.get(&first)?;
        for seg in path {
            value = match seg {
                KeySegment::Key(k) => value.as_table()?.get(&k)?,
                KeySegment::Index(i) => value.as_array()?.get(i)?,
            };
        }
        Some(value)
    }

    /// The names of the environment's sections in the spec.
    pub fn section_names(&self) -> impl Iterator<Item = &str> {
        self.sections.keys().map(String::as_str)
    }

    /// An error for every environment section not in `claimed` (the sections the environment
    /// reads), located at the section: a misspelt `[polciy]` is reported, not ignored.
    pub fn unclaimed_sections(&self, environment: &str, claimed: &[&str]) -> Vec<SpecError> {
        self.section_names()
            .filter(|name| !claimed.contains(name))
            .map(|name| {
                self.error_at(
                    name,
                    format!(
                        "unknown section `[{name}]`: the framework reads {} and the environment \
                         `{environment}` reads {}",
                        Self::SECTIONS.join(", "),
                        if claimed.is_empty() {
                            "none".to_string()
                        } else {
                            claimed.join(", ")
                        }
                    ),
                )
            })
            .collect()
    }

    /// The camera model of `[camera]`, if the section exists.
    pub fn camera_model(&self) -> Option<(CameraIntrinsics, CameraExtrinsics)> {
        self.camera.as_ref().and_then(check::camera_model)
    }
}

#[cfg(test)]
mod tests;
