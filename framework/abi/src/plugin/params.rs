//! The parameter reader of a plugin's `create` ([`Params`]) and the values it reads
//! ([`ParamValue`]).

use std::collections::BTreeSet;

use super::error::{Error, lent_ref, lent_slice};
use crate::types::{AbiParamKind, AbiParams};

/// A parameter value, as the host passes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue<'a> {
    /// `true` or `false`.
    Bool(bool),
    /// An integer.
    Integer(i64),
    /// A float.
    Float(f64),
    /// A string.
    String(&'a str),
    /// An array, table or date, as TOML text (e.g. `[1, 2, 3]`).
    Other(&'a str),
}

impl ParamValue<'_> {
    /// The TOML type name, for error messages.
    pub fn type_str(&self) -> &'static str {
        match self {
            Self::Bool(_) => "boolean",
            Self::Integer(_) => "integer",
            Self::Float(_) => "float",
            Self::String(_) => "string",
            Self::Other(_) => "array, table or date",
        }
    }
}

/// A plugin's parameters: the top-level keys of its `params` table as typed values, plus the
/// whole table as TOML text ([`Params::toml`]) for plugins that bring their own TOML parser.
///
/// Like skil-core's `ParamReader`, every getter records its key and [`Params::finish`] fails on
/// keys nobody asked for, so a typo in a spec is an error rather than a silent default.
#[derive(Debug, Clone)]
pub struct Params<'a> {
    entries: Vec<(&'a str, ParamValue<'a>)>,
    toml: &'a str,
    seen: BTreeSet<String>,
}

impl<'a> Params<'a> {
    /// Parameters from explicit entries and their TOML text (for tests of a plugin without a
    /// host; `toml` may be empty).
    pub fn from_entries(entries: Vec<(&'a str, ParamValue<'a>)>, toml: &'a str) -> Self {
        Self {
            entries,
            toml,
            seen: BTreeSet::new(),
        }
    }

    /// Reads the parameters the host lent for a `create` call.
    ///
    /// # Safety
    /// `params`, if non-null and aligned, must point at an [`AbiParams`] whose pointers are
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(params: *const AbiParams) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let p = unsafe { lent_ref(params, "params") }?;
        // SAFETY: `entries`/`len` describe the host's array, valid for the call.
        let raw = unsafe { lent_slice(p.entries, p.len, "params.entries") }?;
        let text = |s: &crate::AbiStr, what: &str| -> Result<&'a str, Error> {
            // SAFETY: the host lends its strings for the call.
            let bytes = unsafe { lent_slice(s.ptr, s.len, what) }?;
            std::str::from_utf8(bytes)
                .map_err(|e| Error::invalid_input(format!("{what}: not UTF-8: {e}")))
        };
        let mut entries = Vec::with_capacity(raw.len());
        for e in raw {
            let key = text(&e.key, "parameter key")?;
            let value = match e.kind {
                AbiParamKind::BOOL => ParamValue::Bool(e.boolean != 0),
                AbiParamKind::INTEGER => ParamValue::Integer(e.integer),
                AbiParamKind::FLOAT => ParamValue::Float(e.float),
                AbiParamKind::STRING => ParamValue::String(text(&e.text, key)?),
                AbiParamKind::OTHER => ParamValue::Other(text(&e.text, key)?),
                AbiParamKind(other) => {
                    return Err(Error::invalid_input(format!(
                        "parameter `{key}`: unknown type tag {other}"
                    )));
                }
            };
            entries.push((key, value));
        }
        Ok(Self::from_entries(entries, text(&p.toml, "params.toml")?))
    }

    /// The whole `params` table as a TOML document.
    pub fn toml(&self) -> &'a str {
        self.toml
    }

    /// Every entry, in the host's order (reading them this way marks nothing as used).
    pub fn entries(&self) -> impl Iterator<Item = (&'a str, ParamValue<'a>)> + '_ {
        self.entries.iter().copied()
    }

    /// Marks `key` as used and returns its value.
    pub fn get(&mut self, key: &str) -> Option<ParamValue<'a>> {
        self.seen.insert(key.to_string());
        self.entries
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| *v)
    }

    fn wrong(key: &str, expected: &str, found: ParamValue<'_>) -> Error {
        Error::param(
            key,
            format!("expected {expected}, found {}", found.type_str()),
        )
    }

    /// A boolean with a default.
    pub fn bool(&mut self, key: &str, default: bool) -> Result<bool, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Bool(b)) => Ok(b),
            Some(v) => Err(Self::wrong(key, "true or false", v)),
        }
    }

    /// An integer with a default.
    pub fn i64(&mut self, key: &str, default: i64) -> Result<i64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Integer(i)) => Ok(i),
            Some(v) => Err(Self::wrong(key, "an integer", v)),
        }
    }

    /// A non-negative integer with a default.
    pub fn u64(&mut self, key: &str, default: u64) -> Result<u64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Integer(i)) => u64::try_from(i)
                .map_err(|_| Error::param(key, format!("expected an integer ≥ 0, found {i}"))),
            Some(v) => Err(Self::wrong(key, "an integer", v)),
        }
    }

    /// A non-negative integer that fits a `usize`, with a default.
    pub fn usize(&mut self, key: &str, default: usize) -> Result<usize, Error> {
        let v = self.u64(key, default as u64)?;
        usize::try_from(v).map_err(|_| Error::param(key, format!("{v} is too large")))
    }

    /// A number (integers are accepted) with a default.
    pub fn f64(&mut self, key: &str, default: f64) -> Result<f64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Float(x)) => Ok(x),
            Some(ParamValue::Integer(i)) => Ok(i as f64),
            Some(v) => Err(Self::wrong(key, "a number", v)),
        }
    }

    /// A string with a default.
    pub fn str(&mut self, key: &str, default: &'a str) -> Result<&'a str, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::String(s)) => Ok(s),
            Some(v) => Err(Self::wrong(key, "a string", v)),
        }
    }

    /// Fails on the first key that no getter asked for, listing the known ones.
    pub fn finish(self) -> Result<(), Error> {
        match self.entries.iter().find(|(k, _)| !self.seen.contains(*k)) {
            None => Ok(()),
            Some((k, _)) => {
                let known: Vec<&str> = self.seen.iter().map(String::as_str).collect();
                Err(Error::param(
                    *k,
                    format!("unknown parameter (known: {})", known.join(", ")),
                ))
            }
        }
    }
}
