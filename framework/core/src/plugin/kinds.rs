//! The plugin traits, one per kind.
//!
//! Every plugin is `Send` so the runtime can hold it in an ECS resource; none needs to be `Sync`
//! (the runtime serialises calls).

use super::PluginResult;
use crate::types::{
    ActionChunk, CameraExtrinsics, CameraFrame, CameraIntrinsics, Command, FeatureMap, Mask,
    ObsWindow, Pixel, RgbImage, RobotDescription, RobotState, TcpTarget, Tracks, Video,
};

/// Identifies the features a backbone produces, so a reference made with one backbone is never
/// matched against another's features.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct BackboneId {
    /// Model name, e.g. `dinov2-vits14`.
    pub model: String,
    /// Hex sha256 of the weights file, or another stable fingerprint of the weights.
    pub weights: String,
}

/// Turns an RGB image into a dense feature map (the vision backbone).
pub trait FeatureExtractor: Send {
    /// Which model and weights produce the features.
    fn backbone_id(&self) -> BackboneId;
    /// Feature dimension D of the maps this extractor returns.
    fn feature_dim(&self) -> usize;
    /// Extracts the patch-grid feature map of `image`.
    fn extract(&mut self, image: &RgbImage) -> PluginResult<FeatureMap>;
}

/// Chooses N keypoint pixels on the reference image.
pub trait KeypointProposer: Send {
    /// Proposes `count` pixels inside `mask` from the reference image's `features`; `seed` makes
    /// stochastic proposers reproducible.
    fn propose(
        &mut self,
        features: &FeatureMap,
        mask: &Mask,
        count: usize,
        seed: u64,
    ) -> PluginResult<Vec<Pixel>>;
}

/// Picks the pixels of the objects of interest in a camera frame.
pub trait MaskSource: Send {
    /// The mask of the task's objects in `frame`.
    fn mask(&mut self, frame: &CameraFrame) -> PluginResult<Mask>;
}

/// Follows points through a video: SKIL-H's trajectory labels are the reference keypoints of a
/// video's first frame tracked through every later frame (robot and human videos alike).
///
/// A tracker sees the whole video at once, so offline trackers (which look at later frames to
/// place earlier ones) fit the same interface as frame-to-frame ones.
pub trait PointTracker: Send {
    /// Whether [`PointTracker::track`] wants the backbone's feature map of every frame in
    /// [`Video::features`] (the caller computes them only then). The default is `false`.
    fn needs_features(&self) -> bool {
        false
    }
    /// Tracks `queries`, pixels of the video's first frame, through every frame. The result has
    /// one frame per video frame; its frame 0 holds the queries.
    fn track(&mut self, video: &Video<'_>, queries: &[Pixel]) -> PluginResult<Tracks>;
}

/// Static facts about a policy that the runtime needs to drive it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PolicyInfo {
    /// Observation horizon T_o: frames in the window the policy acts on.
    pub obs_horizon: usize,
    /// Action horizon T_a: actions of each predicted chunk that are executed.
    pub action_horizon: usize,
    /// Action dimension A.
    pub action_dim: usize,
}

/// Maps an observation window to a chunk of actions.
pub trait Policy: Send {
    /// Horizons and dimensions.
    fn info(&self) -> PolicyInfo;
    /// Clears per-episode state (called at every episode start), random generators included:
    /// after it, the actions depend only on the episode's observations, so an evaluation may
    /// run its episodes in any order and on several copies of the policy at once.
    fn reset(&mut self);
    /// The actions to execute next, `action_horizon × action_dim`, oldest first.
    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk>;
    /// Seconds the last [`act`](Self::act) spent in the policy's own named stages (e.g. the
    /// two diffusion models of SKIL-H), for latency reports: the runtime records each as stage
    /// `policy/<name>`. None by default.
    fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// Paths of base-frame 3-D points (metres) that the last [`act`](Self::act) predicted, e.g.
    /// SKIL-H's keypoint trajectories (one path per keypoint, oldest point first), for drawing
    /// onto evaluation videos. None by default.
    fn predicted_paths(&self) -> Vec<Vec<[f64; 3]>> {
        Vec::new()
    }
}

/// Lifecycle states of a robot's HAL, after ros2_control's hardware components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Lifecycle {
    /// Created, not yet connected or configured.
    Unconfigured,
    /// Configured (connections open, parameters applied); reports state, ignores commands.
    Inactive,
    /// Accepts commands.
    Active,
    /// A fault occurred; must be configured again.
    Failed,
}

/// Static facts about a robot plugin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotInfo {
    /// Robot name, e.g. `franka`.
    pub name: String,
    /// Length of [`RobotState::vector`].
    pub state_dim: usize,
    /// Length of the actions [`Robot::action_to_command`] accepts.
    pub action_dim: usize,
}

/// A robot plugin: its body ([`Robot::description`]: URDF, TCP and gripper layout, home, control
/// period) and its action space. Lifecycle, state and command interfaces and the joint backend
/// are the host's one HAL (`skil_hal::Hal`), built around the plugin from its description.
pub trait Robot: Send {
    /// Name and dimensions.
    fn info(&self) -> RobotInfo;
    /// The URDF and defaults the host builds the HAL, the safety guard and the simulated robot
    /// from.
    fn description(&self) -> RobotDescription;
    /// Maps one action of the robot's action space to a command, given the current state.
    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command>;
    /// One action of this robot's action space that moves towards `target` within one control
    /// tick, from `state`: the inverse of [`Robot::action_to_command`], used by scripted experts
    /// and teleoperation so their commands take the same path (action → command → guard) as a
    /// policy's. Robots without such a mapping refuse.
    fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        let _ = (state, target);
        Err(super::PluginError::failed(
            &self.info().name,
            "this robot plugin cannot turn a TCP target into an action (no scripted experts)",
        ))
    }
}

/// Joint-level I/O of one robot, in full-configuration order (arm joints, then the gripper's
/// finger joints, then the other movable joints in URDF order): what executes a HAL's commands,
/// e.g. a kinematic stand-in, a simulator's joints or a real robot's driver.
pub trait JointBackend: Send {
    /// A short name for messages, e.g. `kinematic`.
    fn name(&self) -> &str;
    /// Current joint positions and velocities.
    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)>;
    /// Drives the joints towards `targets` for one control tick of `dt` seconds.
    fn write(&mut self, targets: &[f64], dt: f64) -> PluginResult<()>;
    /// Puts the joints at `positions` at rest (a new episode).
    fn reset(&mut self, positions: &[f64]) -> PluginResult<()>;
    /// Whether `read` gives joint positions fitted to a measured TCP pose (by IK) rather than
    /// measured ones. The guard then checks the hand alone, along the TCP's straight path: the
    /// fit's joint speeds, other links and joint path are not the robot's.
    fn joints_are_fitted(&self) -> bool {
        false
    }
}

/// How an episode is set up: which objects and which environment changes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EpisodeSetup {
    /// Seed of the episode's randomisation (object poses, distractors, colours).
    pub seed: u64,
    /// Which instance set the objects come from.
    pub split: Split,
    /// The paper's situation: 0 none, 1 distractors, 2 background change, 3 both.
    pub situation: u8,
    /// Which of the split's instances every task object takes: an index into its instance
    /// list, modulo the list's length (an evaluation runs each instance in turn). `None` draws
    /// the instance from `seed`.
    pub instance: Option<usize>,
}

/// Training or test instances of the task's objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Split {
    /// The instances demonstrations are collected on.
    #[default]
    Train,
    /// Unseen instances for evaluation.
    Test,
}

/// Progress of the task in the current episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TaskStatus {
    /// The success predicate holds now.
    pub success: bool,
    /// The episode cannot succeed any more (e.g. the object fell off the table).
    pub failed: bool,
}

/// The camera an environment renders with ([`Environment::camera`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvironmentCamera {
    /// Intrinsics, with the image size.
    pub intrinsics: CameraIntrinsics,
    /// Pose in the robot base frame.
    pub extrinsics: CameraExtrinsics,
    /// Whether its frames carry a segmentation image.
    pub segmentation: bool,
}

/// The world a robot acts in: a simulator, or a bridge to another one.
pub trait Environment: Send {
    /// Builds the scene of a new episode.
    fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<()>;
    /// Captures the camera frame for this tick.
    fn render(&mut self) -> PluginResult<CameraFrame>;
    /// Advances the world by `dt` seconds.
    fn step(&mut self, dt: f64) -> PluginResult<()>;
    /// Evaluates the task's success predicate.
    fn status(&mut self) -> PluginResult<TaskStatus>;
    /// Puts the robot `robot` describes into the environment and returns the joint backend that
    /// should execute its commands (a simulator's own joints), or `None` to keep the HAL's
    /// backend. Called once by `skil_runtime::Runtime::from_spec`; the default changes
    /// nothing.
    fn connect_robot(
        &mut self,
        robot: &RobotDescription,
    ) -> PluginResult<Option<Box<dyn JointBackend>>> {
        let _ = robot;
        Ok(None)
    }
    /// The camera the environment renders with, when it knows it before the first frame: what
    /// a dataset's header records. The default is `None`.
    fn camera(&self) -> Option<EnvironmentCamera> {
        None
    }
    /// Whether the environment executes the robot plugin's actions itself (a remote simulator
    /// whose robot follows its own controller, such as MetaWorld's mocap hand) instead of, or
    /// besides, the joint commands its backend receives. The runtime then hands it each tick's
    /// executed action through [`Environment::apply_action`]. The default is `false`.
    fn takes_actions(&self) -> bool {
        false
    }
    /// The action this tick executes, after the guard, for an environment that
    /// [`Environment::takes_actions`]; called in `Act`, before [`Environment::step`]. The
    /// default ignores it.
    fn apply_action(&mut self, action: &[f32]) -> PluginResult<()> {
        let _ = action;
        Ok(())
    }
}
