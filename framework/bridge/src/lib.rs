//! # skil-bridge
//!
//! The SKIL wire protocol (`proto/skil/v1`) on gRPC (tonic; the `.proto` files are compiled by
//! protox at build time, so no system `protoc` is needed):
//!
//! - [`RemoteEnvironment`], the environment plugin `remote`: `[task] environment = "remote"`
//!   drives an `EnvService` server (`python/skil_bridge` wraps any gymnasium env and MetaWorld),
//!   with its scripted expert as [`RemoteExpert`].
//! - [`PolicyServer`], the `PolicyService` that `skil serve` runs: a trained policy with its
//!   keypoint perception, for a Python robot stack (`skil_bridge.PolicyClient`).
//! - [`convert`]: messages to and from the framework's types, checked field by field.

pub mod client;
pub mod convert;
pub mod error;
pub mod expert;
pub mod launch;
pub mod policy_server;
pub mod remote_env;

/// The generated messages and services of package `skil.v1`.
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod proto {
    tonic::include_proto!("skil.v1");
}

pub use convert::{EnvInfo, PROTOCOL};
pub use error::{BridgeError, BridgeResult};
pub use expert::RemoteExpert;
pub use policy_server::{PolicyLoader, PolicyServer, ServedPolicy};
pub use remote_env::{PLUGIN_NAME, RemoteEnvironment, RemoteHandle, RemoteJoints, RemoteSettings};

use skil_core::plugin::{PluginError, PluginResult, Registry, kind};

/// Registers the environment plugin `remote`. Its factory reads `[task.params]` and connects to
/// (or launches) the server.
pub fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Env>(
        PLUGIN_NAME,
        "an EnvService server over gRPC (a Python gymnasium or MetaWorld env, a robot stack)",
        RemoteSettings::docs(),
        |ctx| {
            let settings = RemoteSettings::from_params(ctx, "task.params")?;
            let env = RemoteEnvironment::connect(settings)
                .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?;
            Ok(Box::new(env))
        },
    )
}
