//! The host side: opening a plugin library, checking its declaration, and calling its vtables
//! through safe wrappers that copy every plugin-owned result into host memory and free the
//! plugin's buffers with the plugin's own `free_*` functions.
//!
//! [`Library::open`] needs the `host` feature (it uses libloading); everything else works on an
//! in-process declaration too ([`Library::from_declaration`]), which is how this crate tests the
//! whole boundary without building a shared library.

mod calls;
mod env;
mod error;
mod extractor;
mod library;
mod params;
mod policy;
mod proposer;
mod robot;

#[cfg(all(test, feature = "host"))]
mod tests;

pub use env::{BackendInstance, EnvironmentFactory, EnvironmentInstance};
pub use error::{CallError, CallErrorKind, LoadError};
pub use extractor::{FeatureExtractorFactory, FeatureExtractorInstance, Features};
pub use library::{ExportInfo, Library};
pub use params::{HostParam, HostParams, ParamDocInfo};
pub use policy::{ActionOutput, ObsInput, PolicyFactory, PolicyInstance};
pub use proposer::{FeatureInput, KeypointProposerFactory, KeypointProposerInstance, MaskInput};
pub use robot::{FingerInfo, RobotBody, RobotFactory, RobotInstance};
