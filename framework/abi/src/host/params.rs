//! The parameters the host passes to a plugin's `create` ([`HostParams`]) and the parameter
//! docs it reads back ([`ParamDocInfo`]).

use crate::types::{AbiParam, AbiParamKind, AbiStr};

/// A parameter value to pass to a plugin's `create`.
#[derive(Debug, Clone, PartialEq)]
pub enum HostParam {
    /// A boolean.
    Bool(bool),
    /// An integer.
    Integer(i64),
    /// A float.
    Float(f64),
    /// A string.
    String(String),
    /// An array, table or date as TOML text.
    Other(String),
}

/// The parameters of a `create` call, owned by the host and lent to the plugin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostParams {
    pub(super) toml: String,
    entries: Vec<(String, HostParam)>,
}

impl HostParams {
    /// No parameters.
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets the TOML text of the whole table (what [`crate::Params::toml`] returns).
    pub fn set_toml(&mut self, toml: impl Into<String>) {
        self.toml = toml.into();
    }
    /// Adds a top-level entry.
    pub fn push(&mut self, key: impl Into<String>, value: HostParam) {
        self.entries.push((key.into(), value));
    }
    /// The entries, in order.
    pub fn entries(&self) -> &[(String, HostParam)] {
        &self.entries
    }

    /// The flat entries, borrowing `self`.
    pub(super) fn abi_entries(&self) -> Vec<AbiParam> {
        self.entries
            .iter()
            .map(|(key, value)| {
                let mut p = AbiParam {
                    key: AbiStr::new(key),
                    kind: AbiParamKind::BOOL,
                    boolean: 0,
                    integer: 0,
                    float: 0.0,
                    text: AbiStr::EMPTY,
                };
                match value {
                    HostParam::Bool(b) => p.boolean = u8::from(*b),
                    HostParam::Integer(i) => {
                        p.kind = AbiParamKind::INTEGER;
                        p.integer = *i;
                    }
                    HostParam::Float(x) => {
                        p.kind = AbiParamKind::FLOAT;
                        p.float = *x;
                    }
                    HostParam::String(s) => {
                        p.kind = AbiParamKind::STRING;
                        p.text = AbiStr::new(s);
                    }
                    HostParam::Other(s) => {
                        p.kind = AbiParamKind::OTHER;
                        p.text = AbiStr::new(s);
                    }
                }
                p
            })
            .collect()
    }
}

/// One parameter doc, copied from the plugin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamDocInfo {
    /// Key inside the plugin's `params` table.
    pub name: String,
    /// TOML type and unit.
    pub ty: String,
    /// Default as TOML text, or `required`.
    pub default: String,
    /// One line on what it does.
    pub doc: String,
}
