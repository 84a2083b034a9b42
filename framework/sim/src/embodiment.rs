//! Who performs a simulated task: the spec's robot, or a human hand (the demonstrator of
//! SKIL-H's action-free videos).

use nalgebra::Isometry3;
use skil_core::spec::{PluginRef, TaskSpec};

/// The robot plugin that embodies a human demonstrator (crate `skil-robot-human`).
pub const HUMAN_HAND_PLUGIN: &str = "human-hand";
/// The hand's widest pinch, metres (its `home_width` limit).
const HUMAN_MAX_WIDTH: f64 = 0.09;

/// Who acts in a simulated episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Embodiment {
    /// The spec's robot, whose episodes record state and actions.
    #[default]
    Robot,
    /// A human hand in place of the robot, moving in a human style: its episodes are videos
    /// without robot state or actions.
    Human,
}

impl Embodiment {
    /// `robot` or `human`.
    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "robot" => Ok(Self::Robot),
            "human" => Ok(Self::Human),
            other => Err(format!(
                "unknown embodiment `{other}` (expected `robot` or `human`)"
            )),
        }
    }

    /// What a dataset records as the episode's embodiment: the robot plugin's name, or `human`.
    pub fn recorded_name(&self, robot_plugin: &str) -> String {
        match self {
            Self::Robot => robot_plugin.to_string(),
            Self::Human => "human".into(),
        }
    }
}

/// `spec` with the human hand in place of its robot (same scene, camera, expert program and
/// safety limits), its pinch point starting at `start` (the pose where the spec's robot starts
/// its TCP, in the base frame) opened `width` metres.
pub fn human_spec(spec: &TaskSpec, start: &Isometry3<f64>, width: Option<f64>) -> TaskSpec {
    let t = start.translation.vector;
    let q = start.rotation.coords; // [i, j, k, w]
    let pose: toml::value::Array = [t.x, t.y, t.z, q[0], q[1], q[2], q[3]]
        .into_iter()
        .map(toml::Value::Float)
        .collect();
    let mut params = toml::Table::new();
    params.insert("home_pose".into(), toml::Value::Array(pose));
    if let Some(w) = width {
        params.insert(
            "home_width".into(),
            toml::Value::Float(w.clamp(0.0, HUMAN_MAX_WIDTH)),
        );
    }
    let mut human = spec.clone();
    human.robot = PluginRef {
        plugin: HUMAN_HAND_PLUGIN.into(),
        params,
    };
    human
}
