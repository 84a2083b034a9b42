//! The robot half of the boundary, in process: a robot's declaration is checked, its URDF and
//! layout are read back, and states, commands and targets make the round trip intact.

use crate::host::{FingerInfo, HostParams, Library};
use crate::{
    AbiParamDoc, AbiPose, AbiTcpTarget, Error, FingerLayout, GripperCommand, Params,
    PluginDeclaration, Robot, RobotCommand, RobotDefaults, RobotVTable, StateRef, TcpTarget,
};

/// A two-joint "robot" with a one-finger gripper whose command echoes what it was given.
struct Echo {
    period: f64,
}

impl Robot for Echo {
    const NAME: &'static str = "echo-robot";
    const DESCRIPTION: &'static str = "echoes states into commands";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new("period", "float", "0.1", "tick")];
    const URDF: &'static str = "<robot name=\"echo\"/>";
    const URDF_SOURCE: &'static str = "<echo>";
    const TCP_LINK: &'static str = "tip";
    const FINGERS: &'static [FingerLayout] = &[FingerLayout::new("finger", 0.01, 0.5)];
    const MAX_WIDTH: f64 = 0.06;

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let period = params.f64("period", 0.1)?;
        params.finish()?;
        Ok(Self { period })
    }

    fn defaults(&self) -> RobotDefaults {
        RobotDefaults {
            state_dim: 8,
            action_dim: 2,
            control_period: self.period,
            home_arm: vec![0.5, -0.5],
            home_width: Some(0.04),
            home_hand: Vec::new(),
        }
    }

    fn action_to_command(
        &mut self,
        action: &[f32],
        state: StateRef<'_>,
    ) -> Result<RobotCommand, Error> {
        if action.len() != 2 {
            return Err(Error::new("two values, please"));
        }
        Ok(RobotCommand {
            joint_targets: state
                .joint_positions
                .iter()
                .zip(action)
                .map(|(q, a)| q + f64::from(*a))
                .collect(),
            hand_targets: state.hand_joints.to_vec(),
            ee_target: Some(state.ee_pose),
            gripper: state.gripper_width.map(GripperCommand::Width),
        })
    }

    fn action_towards(&self, state: StateRef<'_>, target: TcpTarget) -> Result<Vec<f32>, Error> {
        if target.grip > 1.0 {
            panic!("grip {} > 1", target.grip);
        }
        Ok(vec![
            (target.pose.position[0] - state.ee_pose.position[0]) as f32,
            target.grip as f32,
        ])
    }
}

static VTABLE: RobotVTable = RobotVTable::of::<Echo>();

static DECLARATION: PluginDeclaration = PluginDeclaration::new(
    "echo-robot",
    "a robot of the skil-abi tests",
    "0",
    core::ptr::null(),
    core::ptr::null(),
    core::ptr::null(),
    &VTABLE,
    core::ptr::null(),
);

fn library() -> Library {
    // SAFETY: a static declaration of this test binary.
    unsafe { Library::from_declaration(&DECLARATION, "in-process") }.expect("loads")
}

#[test]
fn robot_declaration_carries_the_urdf_and_the_layout() {
    let lib = library();
    assert!(lib.policy().is_none());
    let factory = lib.robot().expect("robot");
    assert_eq!(factory.info().name, "echo-robot");
    assert_eq!(factory.info().params[0].name, "period");
    let body = factory.body();
    assert_eq!(body.urdf, "<robot name=\"echo\"/>");
    assert_eq!(
        (body.urdf_source.as_str(), body.tcp_link.as_str()),
        ("<echo>", "tip")
    );
    assert_eq!(
        body.fingers,
        vec![FingerInfo {
            joint: "finger".into(),
            offset: 0.01,
            per_width: 0.5
        }]
    );
    assert_eq!(body.max_width, 0.06);
    let mut params = HostParams::new();
    params.push("period", crate::host::HostParam::Float(0.05));
    let robot = factory.create(&params).expect("create");
    let d = robot.defaults();
    assert_eq!((d.state_dim, d.action_dim, d.control_period), (8, 2, 0.05));
    assert_eq!(
        (d.home_arm.as_slice(), d.home_width),
        (&[0.5, -0.5][..], Some(0.04))
    );
    assert!(d.home_hand.is_empty());
}

#[test]
fn states_commands_and_targets_cross_intact() {
    let mut robot = library()
        .robot()
        .expect("robot")
        .create(&HostParams::new())
        .expect("create");
    let pose = AbiPose::new([0.1, 0.2, 0.3], [0.0, 0.0, 0.6, 0.8]);
    let state = StateRef {
        joint_positions: &[1.0, 2.0],
        joint_velocities: &[0.0, 0.0],
        hand_joints: &[7.0],
        ee_pose: pose,
        gripper_width: Some(0.03),
        stamp: 1.5,
    };
    let c = robot
        .action_to_command(&[0.5, -1.0], &state)
        .expect("command");
    assert_eq!(
        c,
        RobotCommand {
            joint_targets: vec![1.5, 1.0],
            hand_targets: vec![7.0],
            ee_target: Some(pose),
            gripper: Some(GripperCommand::Width(0.03)),
        }
    );
    let err = robot.action_to_command(&[0.5], &state).unwrap_err();
    assert_eq!(err.message, "two values, please");
    let target = AbiTcpTarget {
        pose: AbiPose::new([0.6, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        grip: 0.25,
    };
    let a = robot.action_towards(&state, &target).expect("towards");
    assert!((a[0] - 0.5).abs() < 1e-6 && a[1] == 0.25, "{a:?}");
    // A panic in the plugin is an error of the call, and the instance keeps working.
    let err = robot
        .action_towards(
            &state,
            &AbiTcpTarget {
                grip: 2.0,
                ..target
            },
        )
        .unwrap_err();
    assert_eq!(err.to_string(), "panicked: grip 2 > 1");
    assert!(robot.action_towards(&state, &target).is_ok());
}
