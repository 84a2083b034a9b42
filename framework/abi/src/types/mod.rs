//! The `#[repr(C)]` types that cross the boundary: strings, buffers, images, masks, feature maps,
//! pixels, observation windows, parameters, vtables and the plugin declaration (the robot's
//! types are in `robot_types`).
//!
//! Naming: `…Ref`-like types whose pointers are `*const` are **lent** by the caller for the
//! duration of one call; types holding `*mut` buffers ([`AbiString`], [`AbiF32Buf`],
//! [`AbiPixelBuf`]) are **owned by the plugin** and go back through the declaration's `free_*`
//! functions.

use core::ffi::c_void;

use crate::env_types::{
    AbiCameraFrame, AbiEnvRobot, AbiEpisodeSetup, AbiIntrinsics, AbiJointBackend, AbiLabelBuf,
    AbiSegmentLabel, AbiSplit, AbiTaskStatus, AbiU8Buf, AbiU16Buf, EnvironmentVTable,
    JointBackendVTable,
};
use crate::robot_types::{
    AbiCommand, AbiF64Buf, AbiFingerLayout, AbiGripperMode, AbiPose, AbiRobotDescription,
    AbiRobotState, AbiTcpTarget, RobotVTable,
};

abi_code! {
    /// Result code of every vtable call. Anything but [`AbiStatus::OK`] comes with an
    /// [`AbiError`] filled in by the plugin.
    pub struct AbiStatus {
        /// Success; the output arguments are filled in.
        const OK = 0;
        /// The plugin returned an error.
        const FAILED = 1;
        /// A parameter was invalid; [`AbiError::key`] names it.
        const INVALID_PARAM = 2;
        /// The input the host passed was malformed (wrong buffer length, null pointer...).
        const INVALID_INPUT = 3;
        /// The plugin panicked; the panic was caught at the boundary.
        const PANICKED = 4;
    }
}

abi_code! {
    /// Type tag of an [`AbiParam`].
    pub struct AbiParamKind {
        /// [`AbiParam::boolean`] holds the value (0 or 1).
        const BOOL = 0;
        /// [`AbiParam::integer`] holds the value.
        const INTEGER = 1;
        /// [`AbiParam::float`] holds the value.
        const FLOAT = 2;
        /// [`AbiParam::text`] holds the string.
        const STRING = 3;
        /// An array, table or date: [`AbiParam::text`] holds its TOML text (e.g. `[1, 2]`).
        const OTHER = 4;
    }
}

abi_struct! {
    /// A string lent by its owner: `len` bytes of UTF-8 at `ptr` (`ptr` may be null when `len`
    /// is 0). Strings of the declaration and vtables are `'static` in the plugin; strings the
    /// host passes in a call are valid for that call only.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiStr {
        /// First byte.
        pub ptr: *const u8,
        /// Length in bytes.
        pub len: usize,
    }
}

abi_struct! {
    /// A string allocated by the plugin (error messages, backbone names); the host copies it and
    /// hands it back to [`PluginDeclaration::free_string`]. Null when empty.
    #[derive(Debug)]
    pub struct AbiString {
        /// First byte (from a `Box<[u8]>` of the plugin).
        pub ptr: *mut u8,
        /// Length in bytes.
        pub len: usize,
    }
}

abi_struct! {
    /// A buffer of `f32` allocated by the plugin, freed by [`PluginDeclaration::free_f32`].
    #[derive(Debug)]
    pub struct AbiF32Buf {
        /// First element (from a `Box<[f32]>` of the plugin); null when empty.
        pub ptr: *mut f32,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// A pixel position: column `u`, row `v`, from the top-left corner.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
    pub struct AbiPixel {
        /// Column, `0..width`.
        pub u: u32,
        /// Row, `0..height`.
        pub v: u32,
    }
}

abi_struct! {
    /// A buffer of pixels allocated by the plugin, freed by [`PluginDeclaration::free_pixels`].
    #[derive(Debug)]
    pub struct AbiPixelBuf {
        /// First element (from a `Box<[AbiPixel]>` of the plugin); null when empty.
        pub ptr: *mut AbiPixel,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// The error a plugin reports with a status other than [`AbiStatus::OK`]. The host passes
    /// it zeroed ([`AbiError::EMPTY`]); the plugin fills in strings it allocated.
    #[derive(Debug)]
    pub struct AbiError {
        /// What went wrong (for panics, the panic message).
        pub message: AbiString,
        /// For [`AbiStatus::INVALID_PARAM`], the parameter's key; empty otherwise.
        pub key: AbiString,
    }
}

abi_struct! {
    /// One parameter of a plugin's `params` table (top-level keys only; nested tables and
    /// arrays arrive as [`AbiParamKind::OTHER`] with their TOML text). Lent by the host.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParam {
        /// The key.
        pub key: AbiStr,
        /// Which of the value fields is meaningful.
        pub kind: AbiParamKind,
        /// Value of a [`AbiParamKind::BOOL`]: 0 or 1.
        pub boolean: u8,
        /// Value of an [`AbiParamKind::INTEGER`].
        pub integer: i64,
        /// Value of a [`AbiParamKind::FLOAT`].
        pub float: f64,
        /// Value of a [`AbiParamKind::STRING`], or TOML text of an [`AbiParamKind::OTHER`].
        pub text: AbiStr,
    }
}

abi_struct! {
    /// A plugin's parameters, lent by the host for the `create` call: the flat entries, and the
    /// whole table as TOML text for plugins that parse it themselves.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParams {
        /// First entry.
        pub entries: *const AbiParam,
        /// Number of entries.
        pub len: usize,
        /// The `params` table serialised as a TOML document.
        pub toml: AbiStr,
    }
}

abi_struct! {
    /// Documents one parameter (static data of the plugin).
    #[derive(Clone, Copy, Debug)]
    pub struct AbiParamDoc {
        /// Key inside the plugin's `params` table.
        pub name: AbiStr,
        /// TOML type and unit, e.g. `integer ≥ 1`.
        pub ty: AbiStr,
        /// Default as TOML text, or `required`.
        pub default: AbiStr,
        /// One line on what it does.
        pub doc: AbiStr,
    }
}

abi_struct! {
    /// An 8-bit RGB image lent by the host: `height × width × 3` bytes, row-major.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiImage {
        /// Width in pixels.
        pub width: u32,
        /// Height in pixels.
        pub height: u32,
        /// First byte.
        pub data: *const u8,
        /// Number of bytes (`width × height × 3`).
        pub len: usize,
    }
}

abi_struct! {
    /// A binary mask lent by the host: `height × width` bytes, row-major, non-zero = selected.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiMask {
        /// Width in pixels.
        pub width: u32,
        /// Height in pixels.
        pub height: u32,
        /// First byte.
        pub data: *const u8,
        /// Number of bytes (`width × height`).
        pub len: usize,
    }
}

abi_struct! {
    /// Shape of a feature map: a `grid_h × grid_w × dim` grid of `patch_size`-pixel patches
    /// describing an `image_width × image_height` image.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct AbiFeatureShape {
        /// Rows of the patch grid.
        pub grid_h: usize,
        /// Columns of the patch grid.
        pub grid_w: usize,
        /// Feature dimension D.
        pub dim: usize,
        /// Patch size in input pixels.
        pub patch_size: u32,
        /// Width of the image the map describes.
        pub image_width: u32,
        /// Height of the image the map describes.
        pub image_height: u32,
    }
}

abi_struct! {
    /// A feature map lent by the host (input of a keypoint proposer).
    #[derive(Clone, Copy, Debug)]
    pub struct AbiFeatureView {
        /// The shape.
        pub shape: AbiFeatureShape,
        /// First value of the row-major `grid_h × grid_w × dim` buffer.
        pub data: *const f32,
        /// Number of values.
        pub len: usize,
    }
}

abi_struct! {
    /// A feature map produced by the plugin (output of a feature extractor); `data` goes back
    /// through [`PluginDeclaration::free_f32`].
    #[derive(Debug)]
    pub struct AbiFeatures {
        /// The shape.
        pub shape: AbiFeatureShape,
        /// The row-major `grid_h × grid_w × dim` values.
        pub data: AbiF32Buf,
    }
}

abi_struct! {
    /// Static facts about a feature extractor instance; the strings go back through
    /// [`PluginDeclaration::free_string`].
    #[derive(Debug)]
    pub struct AbiExtractorInfo {
        /// Model name.
        pub model: AbiString,
        /// Fingerprint of the weights.
        pub weights: AbiString,
        /// Feature dimension D.
        pub feature_dim: usize,
    }
}

abi_struct! {
    /// Horizons and dimensions of a policy instance.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub struct AbiPolicyInfo {
        /// Observation horizon T_o.
        pub obs_horizon: usize,
        /// Action horizon T_a.
        pub action_horizon: usize,
        /// Action dimension A.
        pub action_dim: usize,
    }
}

abi_struct! {
    /// An observation window lent by the host, flattened, oldest frame first.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiObsWindow {
        /// Number of frames T.
        pub frames: usize,
        /// Length S of each frame's robot state vector.
        pub state_dim: usize,
        /// `T × S` robot states.
        pub state: *const f32,
        /// Number of values at `state`.
        pub state_len: usize,
        /// Number of keypoints N (0 when the frames carry no descriptors).
        pub keypoints: usize,
        /// `T × N × (N + 3)` descriptor values (each row `[s_i, x, y, z]`).
        pub descriptors: *const f32,
        /// Number of values at `descriptors`.
        pub descriptors_len: usize,
        /// `T` time stamps in seconds since the episode start.
        pub stamps: *const f64,
        /// Number of values at `stamps`.
        pub stamps_len: usize,
    }
}

abi_struct! {
    /// A chunk of actions produced by a policy: `data.len / dim` steps of `dim` values.
    #[derive(Debug)]
    pub struct AbiActionChunk {
        /// Action dimension A.
        pub dim: usize,
        /// The row-major values; freed by [`PluginDeclaration::free_f32`].
        pub data: AbiF32Buf,
    }
}

abi_struct! {
    /// The vtable of a feature extractor. Instances are opaque handles made by `create` and
    /// released by `destroy`.
    #[derive(Debug)]
    pub struct FeatureExtractorVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Writes the instance's backbone id and feature dimension into `*out`.
        pub info: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiExtractorInfo,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Extracts the feature map of `*image` into `*out`.
        pub extract: unsafe extern "C" fn(
            instance: *mut c_void,
            image: *const AbiImage,
            out: *mut AbiFeatures,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

abi_struct! {
    /// The vtable of a keypoint proposer.
    #[derive(Debug)]
    pub struct KeypointProposerVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Proposes `count` pixels inside `*mask` from `*features`, seeded by `seed`, into `*out`.
        pub propose: unsafe extern "C" fn(
            instance: *mut c_void,
            features: *const AbiFeatureView,
            mask: *const AbiMask,
            count: usize,
            seed: u64,
            out: *mut AbiPixelBuf,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

abi_struct! {
    /// The vtable of a policy.
    #[derive(Debug)]
    pub struct PolicyVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Writes the instance's horizons and dimensions into `*out`.
        pub info: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiPolicyInfo,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Clears per-episode state.
        pub reset: unsafe extern "C" fn(instance: *mut c_void, error: *mut AbiError) -> AbiStatus,
        /// Maps `*obs` to the actions to execute next, into `*out`.
        pub act: unsafe extern "C" fn(
            instance: *mut c_void,
            obs: *const AbiObsWindow,
            out: *mut AbiActionChunk,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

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

impl AbiStr {
    /// The empty string.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null(),
        len: 0,
    };

    /// Lends `s`; the caller keeps `s` alive while the `AbiStr` is used (`'static` for
    /// declaration data).
    pub const fn new(s: &str) -> Self {
        Self {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// The bytes.
    ///
    /// # Safety
    /// `ptr` must point at `len` readable bytes (or `len` be 0) that stay valid and unchanged
    /// for `'a`.
    pub unsafe fn as_bytes<'a>(&self) -> &'a [u8] {
        if self.len == 0 || self.ptr.is_null() {
            return &[];
        }
        // SAFETY: non-null and `len` readable bytes by this function's contract.
        unsafe { core::slice::from_raw_parts(self.ptr, self.len) }
    }

    /// The text, with invalid UTF-8 replaced.
    ///
    /// # Safety
    /// As for [`AbiStr::as_bytes`].
    pub unsafe fn to_string_lossy(&self) -> String {
        // SAFETY: forwarded contract.
        String::from_utf8_lossy(unsafe { self.as_bytes() }).into_owned()
    }
}

impl AbiString {
    /// The empty string (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiF32Buf {
    /// The empty buffer (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiPixelBuf {
    /// The empty buffer (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiError {
    /// No error: both strings empty. Hosts pass this in.
    pub const EMPTY: Self = Self {
        message: AbiString::EMPTY,
        key: AbiString::EMPTY,
    };
}

impl AbiPixel {
    /// The pixel at column `u`, row `v`.
    pub const fn new(u: u32, v: u32) -> Self {
        Self { u, v }
    }
}

impl AbiParamDoc {
    /// Documents parameter `name` of type `ty` with a `default` and a one-line `doc`.
    pub const fn new(
        name: &'static str,
        ty: &'static str,
        default: &'static str,
        doc: &'static str,
    ) -> Self {
        Self {
            name: AbiStr::new(name),
            ty: AbiStr::new(ty),
            default: AbiStr::new(default),
            doc: AbiStr::new(doc),
        }
    }
}

impl AbiFeatureShape {
    /// `grid_h × grid_w × dim`, or `None` on overflow.
    pub fn values(&self) -> Option<usize> {
        self.grid_h.checked_mul(self.grid_w)?.checked_mul(self.dim)
    }
}
