//! The typed sections of a task spec. Every struct rejects unknown keys; plugin-specific settings
//! live in `params` tables that the plugin's factory validates.

use std::path::PathBuf;

use serde::Deserialize;
use toml::Table;

/// `[task]`: what the task is and how fast the control loop runs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// Short identifier, used for output folders.
    pub name: String,
    /// One sentence for people.
    #[serde(default)]
    pub description: String,
    /// Episode length cap in control ticks.
    #[serde(default = "defaults::max_steps")]
    pub max_steps: u32,
    /// Control rate in Hz (ticks per second).
    #[serde(default = "defaults::control_hz")]
    pub control_hz: f64,
    /// Base seed of everything random in the task.
    #[serde(default)]
    pub seed: u64,
    /// Environment plugin (e.g. `sim`); absent for specs that only describe perception/policy.
    #[serde(default)]
    pub environment: Option<String>,
    /// Settings the environment plugin's factory validates (`[task.params]`; the remote
    /// environment's address and launch command). The simulator takes none.
    #[serde(default)]
    pub params: Table,
}

/// A plugin reference with its parameters: `plugin = "name" | "path/to/lib.so"`, `params = {…}`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginRef {
    /// Registered name, or a path to a shared library.
    pub plugin: String,
    /// Settings the plugin's factory validates.
    #[serde(default)]
    pub params: Table,
}

/// `[camera]`: image size, intrinsics (or vertical field of view) and pose in the robot base frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Vertical field of view in degrees (square pixels, centred principal point).
    #[serde(default)]
    pub fov_y_deg: Option<f64>,
    /// Explicit pinhole intrinsics, instead of `fov_y_deg`.
    #[serde(default)]
    pub intrinsics: Option<IntrinsicsSpec>,
    /// Camera position in the base frame, metres (with `look_at`).
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Point the optical axis passes through, metres.
    #[serde(default)]
    pub look_at: Option<[f64; 3]>,
    /// World direction that appears "up" in the image (default +z).
    #[serde(default = "defaults::up")]
    pub up: [f64; 3],
    /// Full camera pose instead of `position` + `look_at`.
    #[serde(default)]
    pub pose: Option<PoseSpec>,
    /// Depth noise for robustness tests.
    #[serde(default)]
    pub depth_noise: Option<DepthNoiseSpec>,
}

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsSpec {
    /// Focal length along u.
    pub fx: f64,
    /// Focal length along v.
    pub fy: f64,
    /// Principal point column.
    pub cx: f64,
    /// Principal point row.
    pub cy: f64,
}

/// A pose: position in metres and orientation as a unit quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position, metres.
    pub position: [f64; 3],
    /// Orientation quaternion `[w, x, y, z]` (normalised on use).
    pub quaternion: [f64; 4],
}

/// Depth corruption applied by simulated cameras.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthNoiseSpec {
    /// Standard deviation of Gaussian noise, metres.
    #[serde(default)]
    pub std: f64,
    /// Fraction of pixels set to 0 (no return), in [0, 1].
    #[serde(default)]
    pub dropout: f64,
}

/// `[keypoints]`: how the reference keypoints are proposed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointsSection {
    /// Proposer plugin (`kmeans`, `random`, `manual`, or a library path).
    pub proposer: String,
    /// Number of keypoints N.
    pub count: usize,
    /// Proposer parameters.
    #[serde(default)]
    pub params: Table,
    /// Where the object mask comes from.
    #[serde(default)]
    pub mask: Option<MaskSpec>,
    /// The reference image.
    #[serde(default)]
    pub reference: Option<ReferenceSpec>,
    /// Where each frame's keypoints come from: matched by their features (the method), or the
    /// simulator's true tracks of the reference points (a diagnostic that takes perception's
    /// errors out of an experiment).
    #[serde(default)]
    pub source: KeypointSource,
}

/// `[keypoints] source`: how the keypoints of a frame are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KeypointSource {
    /// Each reference feature's best match in the frame's feature map, its 3D point from depth
    /// (the paper's method; works on any camera).
    #[default]
    Matched,
    /// Each reference keypoint as a point fixed on the segment it was proposed on, moved with
    /// the segment's body and projected into the camera; similarities are still read from the
    /// frame's features at the projected pixel. Needs segment poses (the simulator, or a dataset
    /// it recorded) and a reference made on such a frame.
    GroundTruth,
}

impl KeypointSource {
    /// The spec's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Matched => "matched",
            Self::GroundTruth => "ground-truth",
        }
    }
}

/// `mask = { source = "...", ... }`: the mask source plugin and its parameters (every key other
/// than `source` goes to the plugin).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MaskSpec {
    /// Mask source plugin (`sim-segmentation`, `depth-plane`, `file`, or a library path).
    pub source: String,
    /// The remaining keys, validated by the mask source.
    #[serde(flatten)]
    pub params: Table,
}

/// Which image the reference keypoints are proposed on: exactly one of `image`, `episode`
/// (+ `frame`), or `render_seed`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// A PNG file, relative to the spec.
    #[serde(default)]
    pub image: Option<PathBuf>,
    /// Episode of the dataset.
    #[serde(default)]
    pub episode: Option<u32>,
    /// Frame of that episode (default 0).
    #[serde(default)]
    pub frame: Option<u32>,
    /// A fresh simulator render with this seed.
    #[serde(default)]
    pub render_seed: Option<u64>,
}

/// `[policy]`: the policy plugin, its horizons, sizes and training settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySection {
    /// Policy plugin (`skil`, `skil-h`, or a library path).
    pub plugin: String,
    /// Model-size preset, `cpu` or `paper`.
    #[serde(default)]
    pub preset: Option<String>,
    /// Observation horizon T_o.
    pub obs_horizon: usize,
    /// Prediction horizon T_p.
    pub prediction_horizon: usize,
    /// Action horizon T_a (executed actions per chunk).
    pub action_horizon: usize,
    /// Plugin-specific settings (model widths …).
    #[serde(default)]
    pub params: Table,
    /// Training settings.
    #[serde(default)]
    pub train: Option<TrainSpec>,
    /// Evaluation settings.
    #[serde(default)]
    pub eval: Option<EvalSpec>,
}

/// `[policy.train]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSpec {
    /// Demonstrations to collect / use.
    #[serde(default = "defaults::demos")]
    pub demos: usize,
    /// Robot demonstrations a policy that also learns from videos (SKIL-H) trains on: the
    /// first this many of the dataset (default: all; `skil train --demos` overrides it).
    #[serde(default)]
    pub robot_demos: Option<usize>,
    /// Action-free videos of another embodiment (human demonstrations) such a policy trains
    /// on: the first this many of the dataset (default: all). Policies that read only robot
    /// demonstrations ignore it.
    #[serde(default)]
    pub human_demos: Option<usize>,
    /// Passes over the training windows.
    #[serde(default = "defaults::epochs")]
    pub epochs: usize,
    /// Windows per optimiser step.
    #[serde(default = "defaults::batch_size")]
    pub batch_size: usize,
    /// Peak learning rate.
    #[serde(default = "defaults::lr")]
    pub lr: f64,
    /// AdamW weight decay.
    #[serde(default = "defaults::weight_decay")]
    pub weight_decay: f64,
    /// Linear warm-up steps before the cosine schedule.
    #[serde(default = "defaults::warmup_steps")]
    pub warmup_steps: usize,
    /// Fraction of episodes held out for validation.
    #[serde(default = "defaults::validation_fraction")]
    pub validation_fraction: f64,
    /// Write a checkpoint every this many steps.
    #[serde(default = "defaults::checkpoint_every")]
    pub checkpoint_every: usize,
}

/// `[policy.eval]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSpec {
    /// Trials per object instance.
    #[serde(default = "defaults::episodes_per_instance")]
    pub episodes_per_instance: usize,
    /// Not read: a test-time ensemble belongs to the policy that has one (`[policy.params]
    /// ensemble` of `skil` and `skil-h`). Parsed only so that a spec setting it gets an error
    /// naming that key, where it was once accepted and silently ignored.
    #[serde(default)]
    pub ensemble: Option<toml::Value>,
}

impl Default for EvalSpec {
    fn default() -> Self {
        Self {
            episodes_per_instance: defaults::episodes_per_instance(),
            ensemble: None,
        }
    }
}

/// `[safety]`: limits the guard enforces.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SafetySection {
    /// Box the TCP must stay in, base frame, metres.
    #[serde(default)]
    pub workspace: Option<WorkspaceBox>,
    /// Clearance kept from obstacles and between links, metres.
    #[serde(default = "defaults::margin")]
    pub margin: f64,
    /// TCP speed limit, m/s.
    #[serde(default)]
    pub max_ee_speed: Option<f64>,
    /// Joint speed limit, rad/s (or m/s for prismatic joints).
    #[serde(default)]
    pub max_joint_speed: Option<f64>,
    /// Static obstacles besides the table.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// Cut a command whose path would break the margin or leave the workspace box at its last
    /// safe point (the guard clamps it) instead of refusing it (the robot then holds its last
    /// safe command). Default `false`.
    #[serde(default)]
    pub stop_before_collision: bool,
}

/// An axis-aligned box `{ min, max }` in the robot base frame, metres: `[safety] workspace`,
/// the box the guard keeps the TCP in (`skil_safety` adds its geometry).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceBox {
    /// Minimum corner, metres.
    pub min: [f64; 3],
    /// Maximum corner, metres.
    pub max: [f64; 3],
}

/// A static primitive obstacle in the robot base frame: an entry of `[safety] obstacles`, as
/// the guard uses it (`skil_safety` adds its solid and pose).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Obstacle {
    /// A box of full extents `size` centred at `position`, rotated by `rpy` (radians).
    Box {
        /// Full extents, metres.
        size: [f64; 3],
        /// Centre, metres.
        position: [f64; 3],
        /// Roll, pitch, yaw (URDF convention), radians.
        #[serde(default)]
        rpy: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius, metres.
        radius: f64,
        /// Centre, metres.
        position: [f64; 3],
    },
    /// A cylinder along its local z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Full length, metres.
        length: f64,
        /// Centre, metres.
        position: [f64; 3],
        /// Roll, pitch, yaw, radians.
        #[serde(default)]
        rpy: [f64; 3],
    },
}

impl WorkspaceBox {
    /// Whether point `p` lies inside or on the box.
    pub fn contains(&self, p: &nalgebra::Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

impl Obstacle {
    /// `box`, `sphere` or `cylinder`, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Obstacle::Box { .. } => "box",
            Obstacle::Sphere { .. } => "sphere",
            Obstacle::Cylinder { .. } => "cylinder",
        }
    }
}

mod defaults {
    pub fn max_steps() -> u32 {
        200
    }
    pub fn control_hz() -> f64 {
        10.0
    }
    pub fn up() -> [f64; 3] {
        [0.0, 0.0, 1.0]
    }
    pub fn demos() -> usize {
        20
    }
    pub fn epochs() -> usize {
        300
    }
    pub fn batch_size() -> usize {
        256
    }
    pub fn lr() -> f64 {
        1e-4
    }
    pub fn weight_decay() -> f64 {
        1e-6
    }
    pub fn warmup_steps() -> usize {
        500
    }
    pub fn validation_fraction() -> f64 {
        0.1
    }
    pub fn checkpoint_every() -> usize {
        1000
    }
    pub fn episodes_per_instance() -> usize {
        5
    }
    pub fn margin() -> f64 {
        0.01
    }
}
