//! Command-line overrides of spec keys: `--set policy.train.epochs=100`. Each override is read
//! as a one-line TOML source laid over the spec's files, most derived of all, so it is checked
//! exactly like the file — by the same deserializer, limits and plugin checks — and an error in
//! it names the override instead of a file. An override sets its key to its value: an inline
//! table (`--set 'keypoints.mask={ source = "depth-plane" }'`) replaces the table there, keys it
//! does not list included; `--set keypoints.mask.source=…` changes one key of it.

use std::path::PathBuf;

use toml::Value;

use super::{SourceFile, SpecError};

/// What the "file" of an override is called in errors: `--set KEY=VALUE`.
pub(crate) const OVERRIDE_PREFIX: &str = "--set ";

/// One `KEY=VALUE` override of a spec key.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecOverride {
    key: String,
    value: Value,
    text: String,
}

/// Whether `segment` is a TOML bare key (letters, digits, `_`, `-`).
fn bare_key(segment: &str) -> bool {
    !segment.is_empty()
        && segment
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl SpecOverride {
    /// Parses `KEY=VALUE`: KEY is a dotted path of bare keys (`policy.train.epochs`), VALUE a TOML
    /// value (`100`, `1e-4`, `true`, `"x"`, `[0, 1]`, `{ a = 1 }`); a VALUE that is not TOML is
    /// a string, so `--set keypoints.proposer=kmeans` needs no quotes.
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        let fail = |message: String| SpecError::file(format!("{OVERRIDE_PREFIX}{text}"), message);
        let (key, raw) = text
            .split_once('=')
            .ok_or_else(|| fail("expected KEY=VALUE, e.g. policy.train.epochs=100".into()))?;
        let key = key.trim();
        if key.contains('[') {
            return Err(fail(format!(
                "`{key}`: array items cannot be set one by one; set the whole array, e.g. \
                 scene.objects=[…] in the file"
            )));
        }
        if !key.split('.').all(bare_key) {
            return Err(fail(format!(
                "`{key}` is not a dotted key of letters, digits, `_` and `-` such as \
                 policy.train.epochs"
            )));
        }
        if key == "extends" {
            return Err(fail(
                "`extends` names a file and cannot be overridden".into(),
            ));
        }
        let raw = raw.trim();
        if raw.is_empty() {
            return Err(fail(format!("no value after `{key}=`")));
        }
        let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(raw.to_string()));
        Ok(Self {
            key: key.to_string(),
            value,
            text: text.trim().to_string(),
        })
    }

    /// The dotted key.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// The value, as TOML.
    pub fn value(&self) -> &Value {
        &self.value
    }

    /// The override as it was given, `KEY=VALUE`.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The override as a spec source: `KEY = VALUE` in TOML, named `--set KEY=VALUE`.
    pub(crate) fn source(&self) -> SourceFile {
        SourceFile {
            path: PathBuf::from(format!("{OVERRIDE_PREFIX}{}", self.text)),
            text: format!("{} = {}\n", self.key, self.value),
        }
    }
}

impl std::str::FromStr for SpecOverride {
    type Err = SpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Self::parse(text)
    }
}
