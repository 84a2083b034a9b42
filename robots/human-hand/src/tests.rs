//! The human hand: its model, the closed-form joint mapping against forward kinematics, and its
//! action space in the HAL.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use skil_core::plugin::Registry;
use skil_core::types::GripperCommand;
use skil_hal::Hal;

use super::plugin::joints_for;
use super::*;

fn active() -> Hal {
    let mut h = Hal::new(Box::new(
        HumanHand::new(HumanHandConfig::default()).unwrap(),
    ))
    .unwrap();
    h.configure().unwrap();
    h.activate().unwrap();
    h
}

fn pose_action(p: &Isometry3<f64>, width: f64) -> Vec<f32> {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w, width]
        .iter()
        .map(|x| *x as f32)
        .collect()
}

#[test]
fn the_hand_floats_fingertips_down_with_a_pinch_gripper_in_skin_colour() {
    let m = model().unwrap();
    assert_eq!(m.arm_dof(), 6);
    assert_eq!(m.gripper().map(|g| g.joints.len()), Some(2));
    let home = m.tcp_pose(&HOME).unwrap();
    assert!((home.translation.vector - Vector3::new(0.30, 0.05, 0.45)).norm() < 1e-12);
    // The hand's z axis (palm to fingertips) points down.
    assert!((home.rotation * Vector3::z() + Vector3::z()).norm() < 1e-9);
    let colour = |name: &str| {
        m.links()
            .iter()
            .find(|l| l.name == name)
            .and_then(|l| l.colour)
    };
    assert_eq!(colour("hand"), Some([0.86, 0.67, 0.55]));
    assert_eq!(colour("thumb"), colour("hand"));
    assert_eq!(colour("forearm"), Some([0.22, 0.32, 0.52]));
    assert_eq!(colour("hand_x"), None);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// FK(joints_for(pose)) = pose for any position and any tilt the wrist's limits allow, and
    /// the yaw lands on the turn nearest the current one.
    #[test]
    fn closed_form_joints_reproduce_the_pose(
        x in -0.8..0.8f64, y in -0.8..0.8f64, z in 0.0..1.0f64,
        yaw in -3.1..3.1f64, pitch in -1.3..1.3f64, roll in -1.3..1.3f64,
        turns in -1i32..=1,
    ) {
        let m = model().unwrap();
        let pose = m.tcp_pose(&[x, y, z, yaw, pitch, roll]).unwrap();
        let current = yaw + f64::from(turns) * std::f64::consts::TAU;
        let q = joints_for(&pose, current);
        let back = m.tcp_pose(&q).unwrap();
        prop_assert!((back.translation.vector - pose.translation.vector).norm() < 1e-9);
        prop_assert!(back.rotation.angle_to(&pose.rotation) < 1e-9);
        prop_assert!((q[3] - current).abs() <= std::f64::consts::PI + 1e-9);
        prop_assert!((q[4] - pitch).abs() < 1e-6 && (q[5] - roll).abs() < 1e-6);
    }
}

#[test]
fn an_action_moves_the_pinch_point_and_sets_the_opening() {
    let mut h = active();
    let s = h.state().unwrap();
    let target = Translation3::new(0.1, -0.2, -0.3)
        * s.ee_pose
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
    let c = h
        .action_to_command(&pose_action(&target, 0.03), &s)
        .unwrap();
    assert_eq!(c.gripper, Some(GripperCommand::Width(0.03f32 as f64)));
    h.command(&c).unwrap();
    let after = h.state().unwrap();
    let dp = (after.ee_pose.translation.vector - target.translation.vector).norm();
    assert!(dp < 1e-6, "{dp}");
    assert!(after.ee_pose.rotation.angle_to(&target.rotation) < 1e-6);
    assert!((after.gripper_width.unwrap() - 0.03).abs() < 1e-6);
    // action_towards is the inverse of the mapping.
    let tcp = skil_core::types::TcpTarget {
        pose: target,
        grip: 1.0,
    };
    let a = h.action_towards(&after, &tcp).unwrap();
    assert_eq!(a[7], 0.0);
}

#[test]
fn bad_actions_and_params_are_errors_that_name_them() {
    let mut h = active();
    let s = h.state().unwrap();
    let err = |a: &[f32], h: &mut Hal| h.action_to_command(a, &s).unwrap_err().to_string();
    assert!(err(&[0.0; 3], &mut h).contains("3 values, expected 8"));
    let mut a = pose_action(&s.ee_pose, 0.05);
    a[2] = f32::NAN;
    assert!(err(&a, &mut h).contains("action[2] is NaN"));
    let mut a = pose_action(&s.ee_pose, 0.05);
    a[7] = 0.2;
    assert!(err(&a, &mut h).contains("gripper width"));
    // A home built in code is checked as one read from the spec.
    let e = HumanHand::new(HumanHandConfig {
        home: [0.3, 0.0, 3.0, 0.0, 0.0, 0.0],
        ..HumanHandConfig::default()
    })
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("robot.params.home[2]") && e.contains("joint limits"),
        "{e}"
    );
    let registry = Registry::new();
    register(&registry).unwrap();
    let params: toml::Table = toml::from_str("home = [0, 0, 2.5, 0, 0, 0]").unwrap();
    let e = registry
        .create::<skil_core::plugin::kind::RobotKind>(NAME, &params)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("robot.params.home"), "{e}");
    let params: toml::Table = toml::from_str("grip = 1").unwrap();
    let e = registry
        .create::<skil_core::plugin::kind::RobotKind>(NAME, &params)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("grip"), "{e}");
}
