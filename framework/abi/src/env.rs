//! The plugin side of environment plugins: the safe [`Environment`] trait, the values its
//! methods take and return, and the [`JointBackend`] an environment hands back so that the
//! robot's commands move the joints of its own world.

use crate::plugin::{Error, Params, lent_slice};
use crate::robot::Pose;
use crate::types::env::{AbiEnvRobot, AbiEpisodeSetup, AbiSplit};
use crate::types::{AbiParamDoc, AbiStr};

/// Which instance set an episode's objects come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Split {
    /// The instances demonstrations are collected on.
    #[default]
    Train,
    /// Unseen instances for evaluation.
    Test,
}

/// How an episode is set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeSetup {
    /// Seed of the episode's randomisation.
    pub seed: u64,
    /// Which instance set the objects come from.
    pub split: Split,
    /// 0 none, 1 distractors, 2 background change, 3 both.
    pub situation: u8,
    /// Index into the split's instance list; `None` draws it from `seed`.
    pub instance: Option<u64>,
}

impl EpisodeSetup {
    /// # Safety
    /// `setup`, if non-null and aligned, must point at a value lent for the call.
    pub(crate) unsafe fn from_abi(setup: *const AbiEpisodeSetup) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let s = unsafe { crate::plugin::lent_ref(setup, "setup") }?;
        let split = match s.split {
            AbiSplit::TRAIN => Split::Train,
            AbiSplit::TEST => Split::Test,
            AbiSplit(other) => {
                return Err(Error::invalid_input(format!("unknown split code {other}")));
            }
        };
        Ok(Self {
            seed: s.seed,
            split,
            situation: s.situation,
            instance: (s.has_instance != 0).then_some(s.instance),
        })
    }
}

/// Pinhole intrinsics in pixels.
pub type Intrinsics = crate::types::env::AbiIntrinsics;

/// What one segment id is: an object and one of its parts (`cup` / `handle`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SegmentLabel {
    /// Object name.
    pub object: String,
    /// Part within the object.
    pub part: String,
}

/// One RGB-D capture of an environment.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Row-major RGB bytes, `height × width × 3`.
    pub rgb: Vec<u8>,
    /// Row-major depth in metres, `height × width` (0: no return).
    pub depth: Vec<f32>,
    /// Row-major segment ids, `height × width`, when the world has them.
    pub segmentation: Option<Vec<u16>>,
    /// The names of segment ids `1..=len`, when the world knows them.
    pub labels: Option<Vec<SegmentLabel>>,
    /// The camera's intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose of the camera frame (OpenCV axes) in the robot base frame.
    pub camera_to_base: Pose,
    /// Capture time, seconds since the episode start.
    pub stamp: f64,
}

/// Progress of the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TaskStatus {
    /// The success predicate holds now.
    pub success: bool,
    /// The episode cannot succeed any more.
    pub failed: bool,
}

/// The robot the host puts into the environment, lent for [`Environment::connect_robot`].
#[derive(Debug, Clone, Copy)]
pub struct RobotRef<'a> {
    /// The URDF document.
    pub urdf: &'a str,
    /// Where the URDF came from.
    pub urdf_source: &'a str,
    /// The TCP link; empty: the end of the longest chain.
    pub tcp_link: &'a str,
    /// Home arm joint positions, root first.
    pub home_arm: &'a [f64],
    /// Home hand joint positions.
    pub home_hand: &'a [f64],
    /// Home gripper opening, metres, for robots with a gripper.
    pub home_width: Option<f64>,
    /// Seconds per control tick.
    pub control_period: f64,
}

/// # Safety
/// `s` must lend `len` bytes at `ptr` (or be empty) for `'a`.
unsafe fn lent_str<'a>(s: &AbiStr, what: &str) -> Result<&'a str, Error> {
    // SAFETY: forwarded contract.
    let bytes = unsafe { lent_slice(s.ptr, s.len, what) }?;
    std::str::from_utf8(bytes).map_err(|e| Error::invalid_input(format!("{what}: {e}")))
}

impl<'a> RobotRef<'a> {
    /// # Safety
    /// `robot`, if non-null and aligned, must point at a value whose buffers live for `'a`.
    pub(crate) unsafe fn from_abi(robot: *const AbiEnvRobot) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let r = unsafe { crate::plugin::lent_ref(robot, "robot") }?;
        // SAFETY: the host lends every buffer with its length for the call.
        unsafe {
            Ok(Self {
                urdf: lent_str(&r.urdf, "robot.urdf")?,
                urdf_source: lent_str(&r.urdf_source, "robot.urdf_source")?,
                tcp_link: lent_str(&r.tcp_link, "robot.tcp_link")?,
                home_arm: lent_slice(r.home_arm, r.home_arm_len, "robot.home_arm")?,
                home_hand: lent_slice(r.home_hand, r.home_hand_len, "robot.home_hand")?,
                home_width: (r.has_home_width != 0).then_some(r.home_width),
                control_period: r.control_period,
            })
        }
    }
}

/// The joints of an environment's world that execute the robot's commands (a simulator's own
/// arm), handed to the host by [`Environment::connect_robot`].
pub trait JointBackend: Sized + Send + 'static {
    /// A short name for messages, e.g. `kinematic`.
    const NAME: &'static str;
    /// Current joint positions and velocities.
    fn read(&mut self) -> Result<(Vec<f64>, Vec<f64>), Error>;
    /// Drives the joints towards `targets` for one control tick of `dt` seconds.
    fn write(&mut self, targets: &[f64], dt: f64) -> Result<(), Error>;
    /// Puts the joints at `positions`, at rest (a new episode).
    fn reset(&mut self, positions: &[f64]) -> Result<(), Error>;
}

/// The backend of environments that never hand one back (the HAL keeps its own).
#[derive(Debug)]
pub enum NoBackend {}

impl JointBackend for NoBackend {
    const NAME: &'static str = "none";
    fn read(&mut self) -> Result<(Vec<f64>, Vec<f64>), Error> {
        match *self {}
    }
    fn write(&mut self, _: &[f64], _: f64) -> Result<(), Error> {
        match *self {}
    }
    fn reset(&mut self, _: &[f64]) -> Result<(), Error> {
        match *self {}
    }
}

/// An environment plugin, implemented safely by a plugin and exported with
/// [`export_plugin!`](crate::export_plugin). The host wraps it in skil-core's `Environment`
/// trait; the runtime resets, renders, steps and asks it for the task status each tick.
pub trait Environment: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// The joint backend [`Environment::connect_robot`] returns ([`NoBackend`] for none).
    type Backend: JointBackend;
    /// Builds an instance from its parameters (call [`Params::finish`] to reject unknown keys).
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Builds the scene of a new episode.
    fn reset(&mut self, setup: EpisodeSetup) -> Result<(), Error>;
    /// Captures the camera frame for this tick.
    fn render(&mut self) -> Result<CameraFrame, Error>;
    /// Advances the world by `dt` seconds.
    fn step(&mut self, dt: f64) -> Result<(), Error>;
    /// Evaluates the task's success predicate.
    fn status(&mut self) -> Result<TaskStatus, Error>;
    /// Puts `robot` into the world and returns the backend that should move its joints, or
    /// `None` to keep the HAL's (the default). Called once, before the first episode.
    fn connect_robot(&mut self, robot: RobotRef<'_>) -> Result<Option<Self::Backend>, Error> {
        let _ = robot;
        Ok(None)
    }
}
