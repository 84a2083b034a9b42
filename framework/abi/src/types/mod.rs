//! The `#[repr(C)]` types that cross the boundary: strings, buffers, images, masks, feature maps,
//! pixels, observation windows, parameters, vtables and the plugin declaration.
//!
//! Naming: `…Ref`-like types whose pointers are `*const` are **lent** by the caller for the
//! duration of one call; types holding `*mut` buffers ([`AbiString`], [`AbiF32Buf`],
//! [`AbiPixelBuf`]) are **owned by the plugin** and go back through the declaration's `free_*`
//! functions.
//!
//! `common` holds what every plugin kind shares, `perception` the feature extractor's and
//! keypoint proposer's types, `policy` the policy's, `robot` the robot's and `env` the
//! environment's; the declaration and the layout hash of all of them are here.

mod common;
pub(crate) mod env;
mod perception;
mod policy;
pub(crate) mod robot;

pub use common::{
    AbiError, AbiF32Buf, AbiParam, AbiParamDoc, AbiParamKind, AbiParams, AbiPixel, AbiPixelBuf,
    AbiStatus, AbiStr, AbiString,
};
pub use perception::{
    AbiExtractorInfo, AbiFeatureShape, AbiFeatureView, AbiFeatures, AbiImage, AbiMask,
    FeatureExtractorVTable, KeypointProposerVTable,
};
pub use policy::{AbiActionChunk, AbiObsWindow, AbiPolicyInfo, PolicyVTable};

use env::{
    AbiCameraFrame, AbiEnvRobot, AbiEpisodeSetup, AbiIntrinsics, AbiJointBackend, AbiLabelBuf,
    AbiSegmentLabel, AbiSplit, AbiTaskStatus, AbiU8Buf, AbiU16Buf, EnvironmentVTable,
    JointBackendVTable,
};
use robot::{
    AbiCommand, AbiF64Buf, AbiFingerLayout, AbiGripperMode, AbiPose, AbiRobotDescription,
    AbiRobotState, AbiTcpTarget, RobotVTable,
};

abi_struct! {
    /// The first fields of every [`PluginDeclaration`], frozen for all ABI versions so that a
    /// host can read them from a library of any version and refuse it cleanly.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct DeclarationHeader {
        /// The plugin's [`ABI_VERSION`](crate::ABI_VERSION).
        pub abi_version: u32,
        /// The plugin's [`LAYOUT_HASH`](crate::LAYOUT_HASH).
        pub layout_hash: u64,
    }
}

abi_struct! {
    /// What a plugin library exports, returned by its `skil_plugin_declaration` symbol. Static
    /// data of the plugin; null vtable pointers mean the kind is not exported.
    #[derive(Debug)]
    pub struct PluginDeclaration {
        /// ABI version and layout hash; must stay the first field.
        pub header: DeclarationHeader,
        /// Library name.
        pub name: AbiStr,
        /// One line on what the library provides.
        pub description: AbiStr,
        /// The plugin crate's version.
        pub version: AbiStr,
        /// Frees a string the plugin allocated.
        pub free_string: unsafe extern "C" fn(s: AbiString),
        /// Frees an `f32` buffer the plugin allocated.
        pub free_f32: unsafe extern "C" fn(buf: AbiF32Buf),
        /// Frees a pixel buffer the plugin allocated.
        pub free_pixels: unsafe extern "C" fn(buf: AbiPixelBuf),
        /// Frees an `f64` buffer the plugin allocated.
        pub free_f64: unsafe extern "C" fn(buf: AbiF64Buf),
        /// The feature extractor, or null.
        pub feature_extractor: *const FeatureExtractorVTable,
        /// The keypoint proposer, or null.
        pub keypoint_proposer: *const KeypointProposerVTable,
        /// The policy, or null.
        pub policy: *const PolicyVTable,
        /// The robot, or null.
        pub robot: *const RobotVTable,
        /// The environment, or null.
        pub environment: *const EnvironmentVTable,
    }
}

// SAFETY: the declaration, the vtables and the parameter docs are immutable static data of the
// plugin; their pointers point at other immutable statics (string literals, vtables, doc arrays),
// so sharing references between threads cannot cause a data race.
unsafe impl Sync for PluginDeclaration {}
// SAFETY: as for `PluginDeclaration`: immutable static data.
unsafe impl Sync for FeatureExtractorVTable {}
// SAFETY: as for `PluginDeclaration`: immutable static data.
unsafe impl Sync for KeypointProposerVTable {}
// SAFETY: as for `PluginDeclaration`: immutable static data.
unsafe impl Sync for PolicyVTable {}

/// The layout hash of this version of the ABI: every type of this module, in declaration order.
pub(crate) const LAYOUT_HASH: u64 = crate::layout::combine(&[
    AbiStatus::LAYOUT,
    AbiParamKind::LAYOUT,
    AbiStr::LAYOUT,
    AbiString::LAYOUT,
    AbiF32Buf::LAYOUT,
    AbiPixel::LAYOUT,
    AbiPixelBuf::LAYOUT,
    AbiError::LAYOUT,
    AbiParam::LAYOUT,
    AbiParams::LAYOUT,
    AbiParamDoc::LAYOUT,
    AbiImage::LAYOUT,
    AbiMask::LAYOUT,
    AbiFeatureShape::LAYOUT,
    AbiFeatureView::LAYOUT,
    AbiFeatures::LAYOUT,
    AbiExtractorInfo::LAYOUT,
    AbiPolicyInfo::LAYOUT,
    AbiObsWindow::LAYOUT,
    AbiActionChunk::LAYOUT,
    FeatureExtractorVTable::LAYOUT,
    KeypointProposerVTable::LAYOUT,
    PolicyVTable::LAYOUT,
    AbiGripperMode::LAYOUT,
    AbiF64Buf::LAYOUT,
    AbiPose::LAYOUT,
    AbiFingerLayout::LAYOUT,
    AbiRobotDescription::LAYOUT,
    AbiRobotState::LAYOUT,
    AbiCommand::LAYOUT,
    AbiTcpTarget::LAYOUT,
    RobotVTable::LAYOUT,
    AbiSplit::LAYOUT,
    AbiEpisodeSetup::LAYOUT,
    AbiU8Buf::LAYOUT,
    AbiU16Buf::LAYOUT,
    AbiSegmentLabel::LAYOUT,
    AbiLabelBuf::LAYOUT,
    AbiIntrinsics::LAYOUT,
    AbiCameraFrame::LAYOUT,
    AbiTaskStatus::LAYOUT,
    AbiEnvRobot::LAYOUT,
    JointBackendVTable::LAYOUT,
    AbiJointBackend::LAYOUT,
    EnvironmentVTable::LAYOUT,
    DeclarationHeader::LAYOUT,
    PluginDeclaration::LAYOUT,
]);
