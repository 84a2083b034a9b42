//! Typed access to a plugin's `params` table, with errors that name the full key path and a record
//! of every key read so unknown keys can be rejected.

use std::collections::BTreeSet;

use toml::{Table, Value};

use super::{PluginError, PluginResult};

/// Documents one parameter of a plugin for `skil plugins`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamDoc {
    /// Key inside the plugin's `params` table.
    pub name: String,
    /// TOML type and unit, e.g. `integer ≥ 1` or `float, metres`.
    pub ty: String,
    /// Default value as TOML text, or `required`.
    pub default: String,
    /// One line on what it does.
    pub doc: String,
}

impl ParamDoc {
    /// Documents parameter `name` of type `ty` with a `default` and a one-line `doc`.
    pub fn new(name: &str, ty: &str, default: &str, doc: &str) -> Self {
        Self {
            name: name.into(),
            ty: ty.into(),
            default: default.into(),
            doc: doc.into(),
        }
    }
}

/// Reads a plugin's `params` table. Each getter records its key; [`ParamReader::finish`] then fails
/// on keys the plugin never asked for, so a typo is an error rather than a silent default.
#[derive(Debug)]
pub struct ParamReader<'a> {
    table: &'a Table,
    prefix: String,
    seen: BTreeSet<&'a str>,
}

impl<'a> ParamReader<'a> {
    /// Reads `table`, reporting keys as `{prefix}.{key}` (e.g. prefix `keypoints.params`).
    pub fn new(table: &'a Table, prefix: impl Into<String>) -> Self {
        Self {
            table,
            prefix: prefix.into(),
            seen: BTreeSet::new(),
        }
    }

    fn error(&self, key: &str, message: impl Into<String>) -> PluginError {
        PluginError::Param {
            key: format!("{}.{key}", self.prefix),
            message: message.into(),
        }
    }

    fn get(&mut self, key: &'a str) -> Option<&'a Value> {
        self.seen.insert(key);
        self.table.get(key)
    }

    /// An optional float (integers are accepted too).
    pub fn f64_opt(&mut self, key: &'a str) -> PluginResult<Option<f64>> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::Float(x)) => Ok(Some(*x)),
            Some(Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(v) => Err(self.error(key, format!("expected a number, found {}", v.type_str()))),
        }
    }

    /// A float with a default.
    pub fn f64(&mut self, key: &'a str, default: f64) -> PluginResult<f64> {
        Ok(self.f64_opt(key)?.unwrap_or(default))
    }

    /// An optional non-negative integer.
    pub fn usize_opt(&mut self, key: &'a str) -> PluginResult<Option<usize>> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::Integer(i)) if *i >= 0 => Ok(Some(*i as usize)),
            Some(Value::Integer(i)) => {
                Err(self.error(key, format!("expected an integer ≥ 0, found {i}")))
            }
            Some(v) => Err(self.error(key, format!("expected an integer, found {}", v.type_str()))),
        }
    }

    /// A non-negative integer with a default.
    pub fn usize(&mut self, key: &'a str, default: usize) -> PluginResult<usize> {
        Ok(self.usize_opt(key)?.unwrap_or(default))
    }

    /// An optional string.
    pub fn str_opt(&mut self, key: &'a str) -> PluginResult<Option<&'a str>> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(self.error(key, format!("expected a string, found {}", v.type_str()))),
        }
    }

    /// A string with a default.
    pub fn str(&mut self, key: &'a str, default: &'a str) -> PluginResult<&'a str> {
        Ok(self.str_opt(key)?.unwrap_or(default))
    }

    /// An optional boolean.
    pub fn bool(&mut self, key: &'a str, default: bool) -> PluginResult<bool> {
        match self.get(key) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(*b),
            Some(v) => Err(self.error(
                key,
                format!("expected true or false, found {}", v.type_str()),
            )),
        }
    }

    /// An optional array of numbers.
    pub fn f64_array_opt(&mut self, key: &'a str) -> PluginResult<Option<Vec<f64>>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let Value::Array(items) = v else {
            return Err(self.error(
                key,
                format!("expected an array of numbers, found {}", v.type_str()),
            ));
        };
        items
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                Value::Float(f) => Ok(*f),
                Value::Integer(n) => Ok(*n as f64),
                other => Err(self.error(
                    &format!("{key}[{i}]"),
                    format!("expected a number, found {}", other.type_str()),
                )),
            })
            .collect::<PluginResult<Vec<_>>>()
            .map(Some)
    }

    /// The raw value of a key, for structured parameters the getters above do not cover.
    pub fn value(&mut self, key: &'a str) -> Option<&'a Value> {
        self.get(key)
    }

    /// An error about `key` with the reader's prefix, for checks of values already read.
    pub fn invalid(&self, key: &str, message: impl Into<String>) -> PluginError {
        self.error(key, message)
    }

    /// Fails on the first key of the table that no getter asked for.
    pub fn finish(self) -> PluginResult<()> {
        match self.table.keys().find(|k| !self.seen.contains(k.as_str())) {
            None => Ok(()),
            Some(k) => {
                let known: Vec<_> = self.seen.iter().copied().collect();
                Err(self.error(
                    k,
                    format!("unknown parameter (known: {})", known.join(", ")),
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> Table {
        s.parse().unwrap()
    }

    #[test]
    fn reads_typed_values_and_defaults() {
        let t = table("k = 3\ntol = 1\nname = \"x\"");
        let mut r = ParamReader::new(&t, "keypoints.params");
        assert_eq!(r.usize("k", 1).unwrap(), 3);
        assert_eq!(r.f64("tol", 0.5).unwrap(), 1.0);
        assert_eq!(r.str("name", "y").unwrap(), "x");
        assert!(!r.bool("flag", false).unwrap());
        r.finish().unwrap();
    }

    #[test]
    fn wrong_type_names_the_full_key() {
        let t = table("k = \"three\"");
        let mut r = ParamReader::new(&t, "keypoints.params");
        let err = r.usize("k", 1).unwrap_err().to_string();
        assert_eq!(
            err,
            "`keypoints.params.k`: expected an integer, found string"
        );
    }

    #[test]
    fn unknown_key_is_rejected_with_known_ones() {
        let t = table("k = 3\nkk = 4");
        let mut r = ParamReader::new(&t, "p");
        r.usize("k", 1).unwrap();
        let err = r.finish().unwrap_err().to_string();
        assert_eq!(err, "`p.kk`: unknown parameter (known: k)");
    }
}
