//! The types of policies: horizons and dimensions, the observation window, the action chunk,
//! and the policy vtable.

use core::ffi::c_void;

#[cfg(doc)]
use super::PluginDeclaration;
use super::common::{AbiError, AbiF32Buf, AbiParamDoc, AbiParams, AbiStatus, AbiStr};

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
