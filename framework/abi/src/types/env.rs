//! The `#[repr(C)]` types of environment plugins: the episode setup, the camera frame, the task
//! status, the robot the host puts into the world, and the vtables of the environment and of
//! the joint backend it may hand back. Part of ABI version 2 (see [`ABI_VERSION`](crate::ABI_VERSION)).

use core::ffi::c_void;

use crate::types::robot::{AbiF64Buf, AbiPose};
use crate::types::{AbiError, AbiF32Buf, AbiParamDoc, AbiParams, AbiStatus, AbiStr, AbiString};

abi_code! {
    /// Which instance set an episode's objects come from.
    pub struct AbiSplit {
        /// The instances demonstrations are collected on.
        const TRAIN = 0;
        /// Unseen instances for evaluation.
        const TEST = 1;
    }
}

abi_struct! {
    /// How an episode is set up; lent by the host.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct AbiEpisodeSetup {
        /// Seed of the episode's randomisation.
        pub seed: u64,
        /// Which instance set the objects come from.
        pub split: AbiSplit,
        /// 0 none, 1 distractors, 2 background change, 3 both.
        pub situation: u8,
        /// 1 when `instance` names the instance every task object takes.
        pub has_instance: u8,
        /// Index into the split's instance list (modulo its length).
        pub instance: u64,
    }
}

abi_struct! {
    /// A buffer of `u8` allocated by the plugin (freed with the frame that holds it).
    #[derive(Debug)]
    pub struct AbiU8Buf {
        /// First element; null when empty.
        pub ptr: *mut u8,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// A buffer of `u16` allocated by the plugin (freed with the frame that holds it).
    #[derive(Debug)]
    pub struct AbiU16Buf {
        /// First element; null when empty.
        pub ptr: *mut u16,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// What one segment id is: an object and one of its parts (strings of the plugin, freed
    /// with the frame that holds them).
    #[derive(Debug)]
    pub struct AbiSegmentLabel {
        /// Object name, e.g. `cup`.
        pub object: AbiString,
        /// Part within the object, e.g. `handle`.
        pub part: AbiString,
    }
}

abi_struct! {
    /// The labels of segment ids `1..=len`, allocated by the plugin (freed with the frame).
    #[derive(Debug)]
    pub struct AbiLabelBuf {
        /// The label of id 1; null when empty.
        pub ptr: *mut AbiSegmentLabel,
        /// Number of labels.
        pub len: usize,
    }
}

abi_struct! {
    /// Pinhole intrinsics in pixels (the image size is the frame's).
    #[derive(Clone, Copy, Debug, PartialEq, Default)]
    pub struct AbiIntrinsics {
        /// Focal length along u.
        pub fx: f64,
        /// Focal length along v.
        pub fy: f64,
        /// Principal point column.
        pub cx: f64,
        /// Principal point row.
        pub cy: f64,
    }
}

abi_struct! {
    /// One RGB-D capture made by the plugin; its buffers go back, once, through the
    /// environment vtable's `free_frame`.
    #[derive(Debug)]
    pub struct AbiCameraFrame {
        /// Image width, pixels.
        pub width: u32,
        /// Image height, pixels.
        pub height: u32,
        /// Row-major RGB bytes, `height × width × 3`.
        pub rgb: AbiU8Buf,
        /// Row-major depth in metres along the optical axis, `height × width` (0: no return).
        pub depth: AbiF32Buf,
        /// Row-major segment ids, `height × width`, or empty when the world has none.
        pub segmentation: AbiU16Buf,
        /// 1 when `labels` names the segment ids (an empty list included).
        pub has_labels: u8,
        /// The names of segment ids `1..=len`.
        pub labels: AbiLabelBuf,
        /// The camera's intrinsics.
        pub intrinsics: AbiIntrinsics,
        /// Pose of the camera frame (OpenCV axes) in the robot base frame.
        pub camera_to_base: AbiPose,
        /// Capture time, seconds since the episode start.
        pub stamp: f64,
    }
}

abi_struct! {
    /// Progress of the task.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
    pub struct AbiTaskStatus {
        /// 1 when the success predicate holds now.
        pub success: u8,
        /// 1 when the episode cannot succeed any more.
        pub failed: u8,
    }
}

abi_struct! {
    /// The robot the host puts into the environment; lent for the `connect_robot` call.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiEnvRobot {
        /// The URDF document.
        pub urdf: AbiStr,
        /// Where the URDF came from.
        pub urdf_source: AbiStr,
        /// The TCP link; empty: the end of the longest chain.
        pub tcp_link: AbiStr,
        /// Home arm joint positions, root first.
        pub home_arm: *const f64,
        /// Number of values at `home_arm`.
        pub home_arm_len: usize,
        /// Home hand joint positions.
        pub home_hand: *const f64,
        /// Number of values at `home_hand`.
        pub home_hand_len: usize,
        /// 1 when `home_width` holds the home gripper opening.
        pub has_home_width: u8,
        /// Home gripper opening, metres.
        pub home_width: f64,
        /// Seconds per control tick.
        pub control_period: f64,
    }
}

abi_struct! {
    /// The static vtable of a joint backend type of the plugin.
    #[derive(Debug)]
    pub struct JointBackendVTable {
        /// A short name for messages.
        pub name: AbiStr,
        /// Releases a backend.
        pub destroy: unsafe extern "C" fn(backend: *mut c_void),
        /// Current joint positions and velocities into `*positions` / `*velocities` (freed by
        /// the declaration's `free_f64`).
        pub read: unsafe extern "C" fn(
            backend: *mut c_void,
            positions: *mut AbiF64Buf,
            velocities: *mut AbiF64Buf,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Drives the joints towards the `len` targets at `targets` for `dt` seconds.
        pub write: unsafe extern "C" fn(
            backend: *mut c_void,
            targets: *const f64,
            len: usize,
            dt: f64,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Puts the joints at the `len` positions at `positions`, at rest.
        pub reset: unsafe extern "C" fn(
            backend: *mut c_void,
            positions: *const f64,
            len: usize,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

abi_struct! {
    /// A joint backend handed to the host by `connect_robot`: an opaque handle owned by the
    /// plugin and its static vtable. A null handle means "keep the HAL's own backend"; the host
    /// calls `destroy` once on a non-null one.
    #[derive(Debug)]
    pub struct AbiJointBackend {
        /// The backend; null: none.
        pub handle: *mut c_void,
        /// Its vtable (static data of the plugin).
        pub vtable: *const JointBackendVTable,
    }
}

abi_struct! {
    /// The vtable of an environment plugin; instances are opaque handles made by `create` and
    /// released by `destroy`.
    #[derive(Debug)]
    pub struct EnvironmentVTable {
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
        /// Builds the scene of a new episode.
        pub reset: unsafe extern "C" fn(
            instance: *mut c_void,
            setup: *const AbiEpisodeSetup,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Captures this tick's camera frame into `*out`.
        pub render: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiCameraFrame,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Frees the buffers of a frame `render` made.
        pub free_frame: unsafe extern "C" fn(frame: AbiCameraFrame),
        /// Advances the world by `dt` seconds.
        pub step: unsafe extern "C" fn(instance: *mut c_void, dt: f64, error: *mut AbiError) -> AbiStatus,
        /// Evaluates the task's success predicate into `*out`.
        pub status: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiTaskStatus,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Puts `*robot` into the world; writes the joint backend that should move it into
        /// `*out` (a null handle keeps the HAL's backend).
        pub connect_robot: unsafe extern "C" fn(
            instance: *mut c_void,
            robot: *const AbiEnvRobot,
            out: *mut AbiJointBackend,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

// SAFETY: immutable static data of the plugin, as for `PluginDeclaration`.
unsafe impl Sync for EnvironmentVTable {}
// SAFETY: as above.
unsafe impl Sync for JointBackendVTable {}

impl AbiU8Buf {
    /// The empty buffer.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiU16Buf {
    /// The empty buffer.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiCameraFrame {
    /// A frame with no buffers (what the host passes `render` to fill).
    pub const EMPTY: Self = Self {
        width: 0,
        height: 0,
        rgb: AbiU8Buf::EMPTY,
        depth: AbiF32Buf::EMPTY,
        segmentation: AbiU16Buf::EMPTY,
        has_labels: 0,
        labels: AbiLabelBuf {
            ptr: core::ptr::null_mut(),
            len: 0,
        },
        intrinsics: AbiIntrinsics {
            fx: 0.0,
            fy: 0.0,
            cx: 0.0,
            cy: 0.0,
        },
        camera_to_base: AbiPose {
            position: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
        },
        stamp: 0.0,
    };
}
