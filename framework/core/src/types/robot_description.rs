//! What a robot plugin tells the host about its body: the URDF text, where the TCP and the
//! gripper are (what the URDF alone does not say), its home configuration and its control
//! period. The host turns it into a kinematic model for the HAL, the safety guard and the
//! simulator, so the plugin API needs nothing of the kinematics module.

/// How one finger joint follows the gripper opening: `position = offset + per_width · width`,
/// clamped into the joint's limits.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerLayout {
    /// The URDF joint name.
    pub joint: String,
    /// Joint position at width 0, metres.
    pub offset: f64,
    /// Joint metres per metre of opening (0.5 for each finger of a symmetric gripper).
    pub per_width: f64,
}

/// Which joints form a parallel gripper and how they map to its opening.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperLayout {
    /// The finger joints.
    pub fingers: Vec<FingerLayout>,
    /// Largest opening between the fingers, metres.
    pub max_width: f64,
}

/// What the URDF alone does not say: where the TCP is and which joints form the gripper.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelLayout {
    /// The link (frame) that is the TCP; `None` picks the leaf link with the most movable joints
    /// above it (the end of the longest chain).
    pub tcp_link: Option<String>,
    /// The parallel gripper, if the robot has one.
    pub gripper: Option<GripperLayout>,
}

/// The configuration a robot starts every episode at, in the parts a plugin knows without a
/// kinematic model: arm joints (root to TCP), the gripper opening, the other (hand) joints.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotHome {
    /// Arm joint positions, root first (radians or metres).
    pub arm: Vec<f64>,
    /// Gripper opening in metres; ignored without a gripper, `None` closes it.
    pub gripper_width: Option<f64>,
    /// Hand joint positions (every movable joint that is neither arm nor finger), URDF order;
    /// empty when the robot has none.
    pub hand: Vec<f64>,
}

/// A robot plugin's body and defaults: everything the host needs to build the HAL around the
/// plugin's action space.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotDescription {
    /// The URDF document.
    pub urdf: String,
    /// Where the URDF came from (a path, or `<name>`), for error messages.
    pub urdf_source: String,
    /// TCP link and gripper joints.
    pub layout: ModelLayout,
    /// The configuration at configure and reset.
    pub home: RobotHome,
    /// Seconds per control tick.
    pub control_period: f64,
}
