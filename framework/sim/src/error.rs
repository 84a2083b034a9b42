//! Simulator errors. Each names what was wrong: the object, category, part, frame or parameter.

/// Why the simulator could not build or run a scene.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A spec value is unusable; `key` is its dotted path in the task spec.
    #[error("`{key}`: {message}")]
    Spec {
        /// Dotted key path, e.g. `scene.objects[0].category`.
        key: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A name (object, part, frame, joint) does not exist in the scene.
    #[error("{what} `{name}` does not exist ({known})")]
    Unknown {
        /// What kind of thing was looked up, e.g. `frame`.
        what: &'static str,
        /// The name that was asked for.
        name: String,
        /// The names that do exist.
        known: String,
    },
    /// A procedural generator could not build an instance (e.g. degenerate parameters).
    #[error("category `{category}`: {message}")]
    Generator {
        /// The category.
        category: String,
        /// What went wrong.
        message: String,
    },
    /// The robot model could not be turned into bodies, or a command did not fit it.
    #[error("robot: {0}")]
    Robot(String),
    /// Writing an image failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's or encoder's message.
        message: String,
    },
}

impl SimError {
    /// A spec error at `key`.
    pub fn spec(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Spec {
            key: key.into(),
            message: message.into(),
        }
    }

    /// An unknown-name error listing the known names.
    pub fn unknown<'a>(
        what: &'static str,
        name: &str,
        known: impl IntoIterator<Item = &'a str>,
    ) -> Self {
        let known: Vec<&str> = known.into_iter().collect();
        Self::Unknown {
            what,
            name: name.to_string(),
            known: if known.is_empty() {
                "there are none".to_string()
            } else {
                format!("known: {}", known.join(", "))
            },
        }
    }

    /// A generator error of `category`.
    pub fn generator(category: &str, message: impl Into<String>) -> Self {
        Self::Generator {
            category: category.to_string(),
            message: message.into(),
        }
    }
}

impl From<SimError> for skil_core::plugin::PluginError {
    fn from(e: SimError) -> Self {
        skil_core::plugin::PluginError::failed("sim", e)
    }
}

/// Result of simulator calls.
pub type SimResult<T> = Result<T, SimError>;
