//! # skil-abi
//!
//! The C ABI of SKIL dynamic plugins: a third-party crate builds a `cdylib` that depends on this
//! crate alone (no features, no other dependencies), implements safe traits
//! ([`FeatureExtractor`], [`KeypointProposer`], [`Policy`], [`Robot`], [`Environment`]) and calls
//! [`export_plugin!`]; the
//! framework (feature `host`) opens the library with `host::Library::open`, checks it, and
//! wraps its vtables in skil-core's plugin traits. A task spec names such a plugin by path:
//! `plugin = "target/release/libmy_plugin.so"`.
//!
//! A [`Robot`] crosses as its URDF text, its TCP and gripper layout (static data of the
//! vtable), its defaults (home configuration, control period) and its action space
//! (`action_to_command`, `action_towards`); the host builds its HAL, its kinematic model and
//! its safety guard from the URDF, as for the robots compiled into SKIL.
//!
//! An [`Environment`] is reset, rendered ([`AbiCameraFrame`]: RGB `u8`, depth `f32`, optional
//! `u16` segmentation with its labels, intrinsics and camera pose; freed by the vtable's `free_frame`), stepped
//! and asked for its task status each tick; its `connect_robot` may hand back a
//! [`JointBackend`] (its own vtable and handle, destroyed once by the host) so that the robot's
//! commands move the joints of the plugin's world.
//!
//! ## What crosses the boundary
//!
//! Only the `#[repr(C)]` types of this crate: flat buffers (RGB images `u8` H×W×3, masks `u8`
//! H×W, feature maps `f32` grid_h×grid_w×D with patch and image size, pixel lists, `f32`
//! state/action slices, `f64` joint vectors and poses), strings as pointer + length, `u32` status codes and vtables of
//! `extern "C"` functions. No Rust trait objects, `Vec`, `String`, tensors or ECS types cross it,
//! so host and plugin may be built by different compilers.
//!
//! ## Versioning
//!
//! The library exports one symbol, [`DECLARATION_SYMBOL`] (`skil_plugin_declaration`), returning
//! a pointer to a static [`PluginDeclaration`]. Its first field, [`DeclarationHeader`], is frozen
//! for all versions: [`ABI_VERSION`] (bumped on any change of meaning) and [`LAYOUT_HASH`] (a
//! compile-time fingerprint of the name, size, alignment, field names, field types and field
//! offsets of every ABI type, so a layout change that forgot the version bump is still caught).
//! The host reads the header alone, refuses a mismatch with an error naming the file and both
//! values, and only then reads the rest.
//!
//! ## Ownership rules
//!
//! - **Host memory is only lent.** Every `*const` pointer the host passes (images, masks, feature
//!   maps, observations, parameters, strings) is valid for the duration of that one call; the
//!   plugin copies what it wants to keep.
//! - **Plugin memory is freed by the plugin.** Buffers the plugin returns ([`AbiString`],
//!   [`AbiF32Buf`], [`AbiPixelBuf`]: outputs and error messages) are copied by the host and handed
//!   back, once, to the declaration's `free_string` / `free_f32` / `free_pixels` / `free_f64`, which free them
//!   with the allocator that made them. The host never frees plugin memory itself, and vice
//!   versa.
//! - **Instances are opaque handles.** `create` returns a `*mut c_void` owned by the plugin; the
//!   host calls `destroy` exactly once. Calls on one instance are never concurrent; distinct
//!   instances may live on different threads (the plugin traits require `Send`).
//! - **Static data is static.** Names, descriptions, parameter docs and vtables are static data
//!   of the plugin. Libraries are never unloaded, so they stay valid for the process.
//!
//! ## Errors and panics
//!
//! Every call returns an [`AbiStatus`] and, on failure, fills the host's [`AbiError`] (message,
//! and the key for [`AbiStatus::INVALID_PARAM`]). Every generated `extern "C"` function runs the
//! plugin's code inside [`std::panic::catch_unwind`]: a panic becomes [`AbiStatus::PANICKED`]
//! with the panic message, never an unwind across the boundary, and the host keeps running. (A
//! plugin built with `panic = "abort"` aborts instead; leave the default `unwind`.)
//!
//! ## Parameters
//!
//! A plugin's `[section.params]` table crosses as [`AbiParams`]: the top-level keys as typed flat
//! entries ([`AbiParam`]: boolean, integer, float, string; arrays, tables and dates as their TOML
//! text) **and** the whole table as TOML text. The plugin side reads them with [`Params`], which
//! mirrors skil-core's `ParamReader` (typed getters with defaults, [`Params::finish`] rejects
//! unknown keys, errors name the key) so a plugin needs no TOML parser; a plugin that wants one
//! can parse [`Params::toml`] itself.
//!
//! ## Example
//!
//! ```
//! use skil_abi::{AbiParamDoc, Error, FeaturesRef, KeypointProposer, MaskRef, Params, Pixel};
//!
//! /// Every `stride`-th masked pixel.
//! struct Strided { stride: usize }
//!
//! impl KeypointProposer for Strided {
//!     const NAME: &'static str = "strided";
//!     const DESCRIPTION: &'static str = "every stride-th masked pixel in row-major order";
//!     const PARAMS: &'static [AbiParamDoc] =
//!         &[AbiParamDoc::new("stride", "integer ≥ 1", "1", "pixels between keypoints")];
//!     fn create(mut params: Params<'_>) -> Result<Self, Error> {
//!         let stride = params.usize("stride", 1)?;
//!         if stride == 0 {
//!             return Err(Error::param("stride", "expected an integer ≥ 1, found 0"));
//!         }
//!         params.finish()?;
//!         Ok(Self { stride })
//!     }
//!     fn propose(&mut self, _: FeaturesRef<'_>, mask: MaskRef<'_>, n: usize, _: u64)
//!         -> Result<Vec<Pixel>, Error> {
//!         Ok(mask.pixels().step_by(self.stride).take(n).collect())
//!     }
//! }
//!
//! skil_abi::export_keypoint_proposer_plugin!(Strided);
//! ```

#![warn(missing_docs)]

#[macro_use]
mod layout;
mod env;
mod env_shims;
mod export;
mod plugin;
mod robot;
mod robot_shims;
mod shims;
mod types;

#[cfg(any(feature = "host", test))]
pub mod host;

#[cfg(test)]
mod env_tests;
#[cfg(test)]
mod robot_tests;
#[cfg(test)]
mod tests;

pub use env::{
    CameraFrame, Environment, EpisodeSetup, Intrinsics, JointBackend, NoBackend, RobotRef,
    SegmentLabel, Split, TaskStatus,
};
pub use plugin::{
    ActionChunkBuf, BackboneId, Error, ErrorKind, FeatureBuf, FeatureExtractor, FeaturesRef,
    ImageRef, KeypointProposer, MaskRef, ObsRef, ParamValue, Params, Pixel, Policy, PolicyInfo,
};
pub use robot::{
    FingerLayout, GripperCommand, Pose, Robot, RobotCommand, RobotDefaults, StateRef, TcpTarget,
};
pub use types::env::{
    AbiCameraFrame, AbiEnvRobot, AbiEpisodeSetup, AbiIntrinsics, AbiJointBackend, AbiLabelBuf,
    AbiSegmentLabel, AbiSplit, AbiTaskStatus, AbiU8Buf, AbiU16Buf, EnvironmentVTable,
    JointBackendVTable,
};
pub use types::robot::{
    AbiCommand, AbiF64Buf, AbiFingerLayout, AbiGripperMode, AbiPose, AbiRobotDescription,
    AbiRobotState, AbiTcpTarget, RobotVTable,
};
pub use types::{
    AbiActionChunk, AbiError, AbiExtractorInfo, AbiF32Buf, AbiFeatureShape, AbiFeatureView,
    AbiFeatures, AbiImage, AbiMask, AbiObsWindow, AbiParam, AbiParamDoc, AbiParamKind, AbiParams,
    AbiPixel, AbiPixelBuf, AbiPolicyInfo, AbiStatus, AbiStr, AbiString, DeclarationHeader,
    FeatureExtractorVTable, KeypointProposerVTable, PluginDeclaration, PolicyVTable,
};

/// Version of this ABI. Bump it whenever the meaning of any type, field, function or status
/// changes; the layout hash catches layout changes on its own. Version 2 added robot plugins
/// ([`RobotVTable`], `free_f64`) and environment plugins ([`EnvironmentVTable`],
/// [`JointBackendVTable`], the `environment` slot of the declaration). Version 2 was never
/// released with robots alone, so environments extend it rather than bumping to 3; once a
/// version has shipped, any further change bumps it.
pub const ABI_VERSION: u32 = 2;

/// Fingerprint of the layout of every `#[repr(C)]` type of this crate (see the crate doc).
pub const LAYOUT_HASH: u64 = types::LAYOUT_HASH;

/// The symbol every plugin library exports: `extern "C" fn() -> *const PluginDeclaration`.
pub const DECLARATION_SYMBOL: &str = "skil_plugin_declaration";
