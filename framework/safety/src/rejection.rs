//! [`Rejection`]: why a guard refused a command, one variant per check, so callers and tests
//! match on the kind instead of on the message.

use skil_kinematics::KinematicsError;

/// Why a command was refused. `Display` gives the message the runtime logs and the CLI prints.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// A number of the command is NaN or infinite.
    #[error("command contains NaN or infinite values")]
    NonFinite,
    /// The command's joint-target count is not the robot's.
    #[error("command has {got} joint targets, the robot has {expected} joints")]
    JointCount {
        /// Joint targets in the command.
        got: usize,
        /// Joints of the robot.
        expected: usize,
    },
    /// The command's hand-target count is not the hand's.
    #[error("command has {got} hand targets, the hand has {expected} joints")]
    HandCount {
        /// Hand targets in the command.
        got: usize,
        /// Joints of the hand.
        expected: usize,
    },
    /// The robot's reported state does not fit its model.
    #[error("robot state: {0}")]
    State(KinematicsError),
    /// The command does not fit the robot's model.
    #[error("command: {0}")]
    Command(KinematicsError),
    /// Forward kinematics of a configuration on the way failed.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A gripper command for a robot without a gripper.
    #[error("robot `{robot}` has no gripper")]
    NoGripper {
        /// The robot's name.
        robot: String,
    },
    /// A gripper width beyond the gripper's range (and the tolerance).
    #[error("gripper width {width} m is outside [0, {max}]")]
    GripperWidth {
        /// The commanded width, metres.
        width: f64,
        /// The gripper's largest width, metres.
        max: f64,
    },
    /// A gripper effort outside [-1, 1].
    #[error("gripper effort {0} is outside [-1, 1]")]
    GripperEffort(f64),
    /// A joint target beyond the joint's limits (and the tolerance).
    #[error("joint `{joint}` target {target:.4} is outside its limits [{lower:.4}, {upper:.4}]")]
    JointLimit {
        /// The joint's name.
        joint: String,
        /// The commanded position.
        target: f64,
        /// The lower limit.
        lower: f64,
        /// The upper limit.
        upper: f64,
    },
    /// The joint targets do not put the TCP at the command's `ee_target`.
    #[error(
        "IK failed: the joint targets put the TCP {:.1} mm and {angle_error:.3} rad from the \
         commanded pose",
        .position_error * 1e3
    )]
    IkFailed {
        /// Distance of the reached from the commanded TCP position, metres.
        position_error: f64,
        /// Angle between the reached and the commanded TCP orientation, radians.
        angle_error: f64,
    },
    /// Scaling the motion down could not bring the TCP under its speed limit.
    #[error("TCP speed limit {limit} m/s cannot be met ({speed:.3} m/s after scaling)")]
    TcpSpeed {
        /// The limit, m/s.
        limit: f64,
        /// The speed after scaling, m/s.
        speed: f64,
    },
    /// Two solids touch at the start of the motion.
    #[error("collision: {what} are in contact already; move the robot clear by other means")]
    InContact {
        /// e.g. ``link `panda_hand` and the table``.
        what: String,
    },
    /// The path needs more samples than the guard checks in one tick.
    #[error(
        "motion too large to check in one tick ({steps} samples needed, at most {max}); send \
         smaller steps"
    )]
    MotionTooLarge {
        /// Samples the path would need.
        steps: usize,
        /// The most the guard takes ([`MAX_SWEEP_STEPS`](super::MAX_SWEEP_STEPS)).
        max: usize,
    },
    /// The TCP would leave the workspace box.
    #[error(
        "TCP would leave the workspace box {min:?} – {max:?} at ({:.3}, {:.3}, {:.3}) ({:.0} % of \
         the motion)",
        .at[0],
        .at[1],
        .at[2],
        100.0 * .fraction
    )]
    Workspace {
        /// The box's minimum corner.
        min: [f64; 3],
        /// The box's maximum corner.
        max: [f64; 3],
        /// Where the TCP would be, metres.
        at: [f64; 3],
        /// How far along the motion, in [0, 1].
        fraction: f64,
    },
    /// Two solids would come closer than the margin along the path.
    #[error(
        "collision: {what} would be {distance:.4} m apart, margin {margin} m ({:.0} % of the \
         motion)",
        100.0 * .fraction
    )]
    Collision {
        /// e.g. ``link `panda_hand` and obstacle #2 (box)``.
        what: String,
        /// Their distance, metres.
        distance: f64,
        /// The margin, metres.
        margin: f64,
        /// How far along the motion, in [0, 1].
        fraction: f64,
    },
    /// A guard outside this crate refused for its own reason.
    #[error("{0}")]
    Other(String),
}

impl Rejection {
    /// A short name of the kind of refusal, for counting rejections by reason
    /// (`collision`, `workspace`, `joint_limit`, …).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::NonFinite => "non_finite",
            Self::JointCount { .. } => "joint_count",
            Self::HandCount { .. } => "hand_count",
            Self::State(_) => "state",
            Self::Command(_) => "command",
            Self::Kinematics(_) => "kinematics",
            Self::NoGripper { .. } => "no_gripper",
            Self::GripperWidth { .. } => "gripper_width",
            Self::GripperEffort(_) => "gripper_effort",
            Self::JointLimit { .. } => "joint_limit",
            Self::IkFailed { .. } => "ik_failed",
            Self::TcpSpeed { .. } => "tcp_speed",
            Self::InContact { .. } => "in_contact",
            Self::MotionTooLarge { .. } => "motion_too_large",
            Self::Workspace { .. } => "workspace",
            Self::Collision { .. } => "collision",
            Self::Other(_) => "other",
        }
    }

    /// Whether the refusal is about solids touching or coming within the margin.
    pub fn is_collision(&self) -> bool {
        matches!(self, Self::InContact { .. } | Self::Collision { .. })
    }
}
