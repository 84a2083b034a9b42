//! The simulator's sections of a task spec: `[scene]` (table, physics, objects and their
//! instances, the paper's situations), `[expert]` (the scripted demonstrator's phases) and
//! `[success]` (predicates). Every struct rejects unknown keys.

use std::collections::BTreeMap;

use serde::Deserialize;
use skil_core::plugin::Split;
use toml::Table;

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
    pub fn instances(&self, split: Split) -> &[u64] {
        split_instances(&self.train_instances, &self.test_instances, split)
    }
}

/// The instance seeds of `split` given an object's lists: the test split falls back to the
/// training instances when it lists none, and an object with no list is instance 0.
pub fn split_instances<'a>(train: &'a [u64], test: &'a [u64], split: Split) -> &'a [u64] {
    match split {
        Split::Test if !test.is_empty() => test,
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
    /// Noise injected into what the expert executes, for demonstrations that show recoveries
    /// (DART); the recorded actions are the expert's clean ones.
    #[serde(default)]
    pub noise: Option<ExpertNoiseSpec>,
}

/// `[expert] noise = { position = 0.01 }`: each tick the TCP target the expert executes is moved
/// by a Gaussian offset of this standard deviation per axis (metres), while the demonstration
/// records the action towards the unperturbed target. The expert plans from the state it is in,
/// so the next tick's action corrects the perturbation: the recorded label is the correction.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertNoiseSpec {
    /// Standard deviation per axis of the TCP target's offset, metres.
    pub position: f64,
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
