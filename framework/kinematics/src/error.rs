//! Errors of URDF loading and of the kinematic queries.

/// What went wrong while loading a robot description or evaluating its kinematics.
///
/// Every variant that comes from a URDF names the file (or `<string>` for in-memory text) and,
/// where it applies, the link or joint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The file could not be read.
    #[error("cannot read URDF {source_name}: {message}")]
    Io {
        /// The path that was read.
        source_name: String,
        /// The operating system's message.
        message: String,
    },
    /// The XML is not a URDF urdf-rs can read (syntax error, unknown joint type, missing tag).
    #[error("URDF {source_name} is malformed: {message}")]
    Parse {
        /// The file or `<string>`.
        source_name: String,
        /// urdf-rs's message.
        message: String,
    },
    /// The URDF exceeds a size limit ([`super::MAX_URDF_BYTES`], [`super::MAX_URDF_LINKS`],
    /// [`super::MAX_URDF_JOINTS`]).
    #[error("URDF {source_name} is too large: {actual} {what} (the limit is {limit})")]
    TooLarge {
        /// The file or `<string>`.
        source_name: String,
        /// What was counted, e.g. `bytes` or `<link> elements`.
        what: String,
        /// The limit.
        limit: usize,
        /// How many there are (or `over N` when counting stopped at the limit).
        actual: String,
    },
    /// The URDF parsed but describes something this framework cannot use.
    #[error("URDF {source_name}: {what}: {message}")]
    Invalid {
        /// The file or `<string>`.
        source_name: String,
        /// The element at fault, e.g. ``joint `panda_joint2` `` or ``link `panda_hand` ``.
        what: String,
        /// What is wrong with it.
        message: String,
    },
    /// A joint-space argument has the wrong number of values.
    #[error("{what}: expected {expected} joint values, got {actual}")]
    WrongLength {
        /// Which argument, e.g. `arm joint positions`.
        what: String,
        /// How many the model needs.
        expected: usize,
        /// How many were given.
        actual: usize,
    },
    /// A number is NaN or infinite.
    #[error("{what} is not finite")]
    NotFinite {
        /// Which argument.
        what: String,
    },
    /// A value is finite but unusable, e.g. an IK target farther than the arm can reach.
    #[error("{what}: {message}")]
    OutOfRange {
        /// Which argument.
        what: String,
        /// What is wrong with it.
        message: String,
    },
    /// A frame or link name that the model does not have.
    #[error("robot `{robot}` has no link or frame named `{name}`")]
    UnknownFrame {
        /// The robot's name.
        robot: String,
        /// The name that was asked for.
        name: String,
    },
}

impl KinematicsError {
    /// An [`KinematicsError::Invalid`] about `what` in `source`.
    pub(crate) fn invalid(
        source: &str,
        what: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            source_name: source.to_owned(),
            what: what.into(),
            message: message.into(),
        }
    }
}

/// Checks that `values` has `expected` entries, all finite.
pub(crate) fn check_vector(
    what: &str,
    values: &[f64],
    expected: usize,
) -> Result<(), KinematicsError> {
    if values.len() != expected {
        return Err(KinematicsError::WrongLength {
            what: what.to_owned(),
            expected,
            actual: values.len(),
        });
    }
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(KinematicsError::NotFinite {
            what: format!("{what}[{i}]"),
        });
    }
    Ok(())
}
