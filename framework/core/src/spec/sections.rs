//! The typed sections of a task spec. Every struct rejects unknown keys; plugin-specific settings
//! live in `params` tables that the plugin's factory validates.

use std::collections::BTreeMap;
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

/// An RGB colour with components in [0, 1], or `"random"` (drawn per episode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColourSpec {
    /// A fixed colour.
    Rgb([f64; 3]),
    /// A colour drawn from the episode's seed.
    Random,
}

impl<'de> Deserialize<'de> for ColourSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = ColourSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("[r, g, b] with components in [0, 1], or \"random\"")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<ColourSpec, E> {
                match s {
                    "random" => Ok(ColourSpec::Random),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(s), &self)),
                }
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                seq: A,
            ) -> Result<ColourSpec, A::Error> {
                let rgb =
                    <[f64; 3]>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))?;
                Ok(ColourSpec::Rgb(rgb))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[scene]`: the simulated world.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SceneSection {
    /// Background colour.
    #[serde(default)]
    pub background: Option<ColourSpec>,
    /// The table.
    #[serde(default)]
    pub table: Option<TableSpec>,
    /// Physics step settings.
    #[serde(default)]
    pub physics: Option<PhysicsSpec>,
    /// Objects, each from a procedural category.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// Categories distractors are drawn from (situations 1 and 3).
    #[serde(default)]
    pub distractor_categories: Vec<String>,
    /// The paper's environment changes, by situation number (`"1"`, `"2"`, `"3"`).
    #[serde(default)]
    pub situations: BTreeMap<String, SituationSpec>,
}

/// The table top.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Extent `[x, y, thickness]`, metres.
    pub size: [f64; 3],
    /// Colour.
    #[serde(default)]
    pub colour: Option<ColourSpec>,
    /// Centre of the table top surface in the base frame, metres (default: `[0.5, 0, 0]`).
    #[serde(default)]
    pub position: Option<[f64; 3]>,
}

/// Physics integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSpec {
    /// Physics time step, seconds.
    pub dt: f64,
    /// Physics steps per control tick.
    pub substeps: u32,
}

/// An object of the scene, drawn from a procedural category.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Name the expert, success predicates and masks refer to.
    pub name: String,
    /// Procedural category (`cup`, `mouse`, `laptop`, `button_box`, `zone`, …).
    pub category: String,
    /// Category-specific parameter ranges.
    #[serde(default)]
    pub params: Table,
    /// Generator seeds of the training instances.
    #[serde(default)]
    pub train_instances: Vec<u64>,
    /// Generator seeds of the unseen test instances. Empty: the test split reuses the training
    /// instances (benchmarks such as MetaWorld test on new poses, not new objects).
    #[serde(default)]
    pub test_instances: Vec<u64>,
    /// Position ranges on the table, metres.
    #[serde(default)]
    pub position: Option<PositionRange>,
    /// Yaw range in degrees.
    #[serde(default)]
    pub yaw_deg: Option<[f64; 2]>,
}

impl ObjectSpec {
    /// The instance seeds of `split`.
    pub fn instances(&self, split: crate::plugin::Split) -> &[u64] {
        split_instances(&self.train_instances, &self.test_instances, split)
    }
}

/// The instance seeds of `split` given an object's lists: the test split falls back to the
/// training instances when it lists none, and an object with no list is instance 0.
pub fn split_instances<'a>(
    train: &'a [u64],
    test: &'a [u64],
    split: crate::plugin::Split,
) -> &'a [u64] {
    match split {
        crate::plugin::Split::Test if !test.is_empty() => test,
        _ if !train.is_empty() => train,
        _ => &[0],
    }
}

/// The instance an episode whose setup names instance `index` takes from `list`, a split's
/// list as [`split_instances`] gives it (never empty): the index wraps around the list.
pub fn instance_at(list: &[u64], index: usize) -> u64 {
    list[index % list.len()]
}

/// `[min, max]` ranges of an object's position.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionRange {
    /// x range, metres.
    pub x: [f64; 2],
    /// y range, metres.
    pub y: [f64; 2],
    /// z range, metres (default: resting on the table).
    #[serde(default)]
    pub z: Option<[f64; 2]>,
}

/// One situation's environment changes.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SituationSpec {
    /// Number of distractor objects.
    #[serde(default)]
    pub distractors: u32,
    /// Table colour for this situation.
    #[serde(default)]
    pub table_colour: Option<ColourSpec>,
    /// Background colour for this situation.
    #[serde(default)]
    pub background: Option<ColourSpec>,
}

/// `[expert]`: the scripted demonstrator, a list of phases run in order.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ExpertSection {
    /// The phases (`[[expert.phase]]`).
    #[serde(default)]
    pub phase: Vec<PhaseSpec>,
}

/// One phase of the expert's program.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// Name shown in logs.
    pub name: String,
    /// Move the TCP to a pose relative to an object (part) frame.
    #[serde(default)]
    pub move_to: Option<MoveToSpec>,
    /// Move the TCP by an offset in the base frame, metres.
    #[serde(default)]
    pub move_by: Option<[f64; 3]>,
    /// Open or close the gripper.
    #[serde(default)]
    pub gripper: Option<GripperSpec>,
    /// TCP speed, m/s.
    #[serde(default)]
    pub speed: Option<f64>,
    /// Position tolerance that ends a move, metres.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Wait until a condition holds.
    #[serde(default)]
    pub wait: Option<WaitSpec>,
}

/// A target relative to a frame: `frame = "cup.handle"` (object, optionally `.part`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoveToSpec {
    /// `object` or `object.part`.
    pub frame: String,
    /// Offset in that frame, metres.
    #[serde(default)]
    pub offset: [f64; 3],
    /// Extra TCP rotation about the frame's z axis, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Read `offset` along the base frame's axes instead of the target frame's (for frames that
    /// tilt, such as a lid's edge).
    #[serde(default)]
    pub offset_in_base: bool,
    /// A held object (or `object.part`) to bring to the target instead of the TCP: the TCP
    /// goes wherever puts that frame's origin at `frame` + `offset`.
    #[serde(default)]
    pub carried: Option<String>,
}

/// Gripper state to command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperSpec {
    /// Fully open.
    Open,
    /// Close until contact or fully closed.
    Close,
}

/// A wait condition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaitSpec {
    /// `grasped`, `released`, `settled` or `steps`.
    pub until: WaitCondition,
    /// The object the condition is about (for `grasped` / `released`).
    #[serde(default)]
    pub object: Option<String>,
    /// Give up (the expert fails) after this many ticks; for `steps`, the ticks to wait.
    pub timeout_steps: u32,
}

/// What a wait phase waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaitCondition {
    /// The object is held between the fingers.
    Grasped,
    /// The object is no longer held.
    Released,
    /// Every body is at rest.
    Settled,
    /// A fixed number of ticks.
    Steps,
}

/// `[success]`: predicates that must all hold (`all`) or of which one must hold (`any`).
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SuccessSection {
    /// Every predicate must hold.
    #[serde(default)]
    pub all: Vec<Predicate>,
    /// At least one predicate must hold.
    #[serde(default)]
    pub any: Vec<Predicate>,
}

/// A success condition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Predicate {
    /// An object's (part's) origin is inside another object's region (e.g. a zone), with a margin.
    ObjectInRegion {
        /// `object` or `object.part`.
        object: String,
        /// The region object.
        region: String,
        /// Allowed overhang, metres.
        #[serde(default)]
        margin: f64,
    },
    /// An object's (part's) origin is inside a box of the base frame.
    PartInBox {
        /// `object` or `object.part`.
        part: String,
        /// Box minimum corner, metres.
        min: [f64; 3],
        /// Box maximum corner, metres.
        max: [f64; 3],
    },
    /// A joint of an articulated object is at or above a threshold (e.g. lid progress).
    JointAbove {
        /// The object.
        object: String,
        /// Joint name within the object.
        joint: String,
        /// Threshold: radians or metres, or normalised progress in [0, 1] when `normalised`.
        threshold: f64,
        /// Compare the joint's progress through its limits instead of its raw value.
        #[serde(default)]
        normalised: bool,
    },
    /// A joint is within `tolerance` of its limit (e.g. a button pressed home).
    JointAtLimit {
        /// The object.
        object: String,
        /// Joint name within the object.
        joint: String,
        /// `upper` or `lower`.
        limit: JointLimitSide,
        /// Distance from the limit, radians or metres.
        tolerance: f64,
    },
    /// The object was raised by at least `height` metres from its start.
    Lifted {
        /// The object.
        object: String,
        /// Height, metres.
        height: f64,
    },
    /// The object is held by the gripper/hand.
    Grasped(String),
    /// The object is not held.
    NotGrasped(String),
}

/// Which end of a joint's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointLimitSide {
    /// The lower limit.
    Lower,
    /// The upper limit.
    Upper,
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
    /// Samples of the batched action ensemble.
    #[serde(default = "defaults::ensemble")]
    pub ensemble: usize,
}

impl Default for EvalSpec {
    fn default() -> Self {
        Self {
            episodes_per_instance: defaults::episodes_per_instance(),
            ensemble: defaults::ensemble(),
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
    pub fn ensemble() -> usize {
        20
    }
    pub fn margin() -> f64 {
        0.01
    }
}
