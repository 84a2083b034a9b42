//! The in-tree robots' models, for tests of this crate and of the crates above it (enabled by
//! the `fixtures` feature): the Panda, the Sawyer and the xArm6 + Allegro, with the layouts
//! their robot plugins use.

use crate::{FingerLayout, GripperLayout, ModelLayout, RobotModel};

/// The Panda URDF of `robots/franka` and its layout (as the franka plugin builds it).
pub fn panda() -> RobotModel {
    let urdf = include_str!("../../../robots/franka/urdf/panda.urdf");
    let layout = ModelLayout {
        tcp_link: Some("panda_hand_tcp".into()),
        gripper: Some(GripperLayout {
            fingers: vec![
                FingerLayout {
                    joint: "panda_finger_joint1".into(),
                    offset: 0.0,
                    per_width: 0.5,
                },
                FingerLayout {
                    joint: "panda_finger_joint2".into(),
                    offset: 0.0,
                    per_width: 0.5,
                },
            ],
            max_width: 0.08,
        }),
    };
    RobotModel::from_urdf_str(urdf, "robots/franka/urdf/panda.urdf", &layout)
        .expect("the in-tree URDF loads")
}

/// The Sawyer URDF of `robots/sawyer-sim`.
pub fn sawyer() -> RobotModel {
    let urdf = include_str!("../../../robots/sawyer-sim/urdf/sawyer.urdf");
    let layout = ModelLayout {
        tcp_link: Some("right_gripper_tcp".into()),
        gripper: Some(GripperLayout {
            fingers: vec![
                FingerLayout {
                    joint: "r_close".into(),
                    offset: 0.04,
                    per_width: -0.5,
                },
                FingerLayout {
                    joint: "l_close".into(),
                    offset: -0.04,
                    per_width: 0.5,
                },
            ],
            max_width: 0.08,
        }),
    };
    RobotModel::from_urdf_str(urdf, "robots/sawyer-sim/urdf/sawyer.urdf", &layout)
        .expect("the in-tree URDF loads")
}

/// The xArm6 + Allegro URDF of `robots/allegro-sim`.
pub fn xarm_allegro() -> RobotModel {
    let urdf = include_str!("../../../robots/allegro-sim/urdf/xarm6_allegro.urdf");
    let layout = ModelLayout {
        tcp_link: Some("palm".into()),
        gripper: None,
    };
    RobotModel::from_urdf_str(urdf, "robots/allegro-sim/urdf/xarm6_allegro.urdf", &layout)
        .expect("the in-tree URDF loads")
}
