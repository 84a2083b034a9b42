//! The franka plugin in the HAL, against its kinematic backend.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use skil_core::plugin::{Lifecycle, Registry, kind};
use skil_core::types::{Command, GripperCommand};
use skil_hal::Hal;
use skil_safety::{CommandGuard, SafetyConfig, SafetyGuard, Verdict};

use super::*;

fn hal(config: FrankaConfig) -> Hal {
    Hal::new(Box::new(Franka::new(config).unwrap())).unwrap()
}

fn active(mode: ActionMode) -> Hal {
    let mut f = hal(FrankaConfig {
        mode,
        ..FrankaConfig::default()
    });
    f.configure().unwrap();
    f.activate().unwrap();
    f
}

fn pose_action(p: &Isometry3<f64>, width: f64) -> Vec<f32> {
    let t = p.translation.vector;
    let q = p.rotation.coords; // i, j, k, w
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w, width]
        .iter()
        .map(|x| *x as f32)
        .collect()
}

#[test]
fn model_matches_the_published_flange_figure() {
    let m = model().unwrap();
    let flange = m.frame_pose("panda_link8", &[0.0; 9]).unwrap();
    assert!((flange.translation.vector - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-6);
    assert_eq!(m.arm_dof(), 7);
    assert_eq!(m.tcp_link(), "panda_hand_tcp");
}

#[test]
fn lifecycle_follows_ros2_control() {
    let mut f = hal(FrankaConfig::default());
    assert_eq!(f.lifecycle(), Lifecycle::Unconfigured);
    assert!(f.state().is_err());
    assert!(f.activate().is_err());
    f.configure().unwrap();
    assert_eq!(f.lifecycle(), Lifecycle::Inactive);
    let s = f.state().unwrap();
    assert_eq!(s.joint_positions, HOME.to_vec());
    assert_eq!(s.gripper_width, Some(MAX_WIDTH));
    let hold = Command::hold(&s);
    let e = f.command(&hold).unwrap_err().to_string();
    assert!(e.contains("Active"), "{e}");
    f.activate().unwrap();
    f.command(&hold).unwrap();
    f.deactivate().unwrap();
    assert!(f.command(&hold).is_err());
    f.reset().unwrap();
    assert_eq!(f.state().unwrap().stamp, 0.0);
    let info = f.info();
    assert_eq!((info.state_dim, info.action_dim), (8, 8));
    assert_eq!(info.state_dim, s.vector().len());
    assert_eq!(f.joint_names().len(), 7);
    assert_eq!(f.model().tcp_link(), "panda_hand_tcp");
}

#[test]
fn absolute_action_reaches_the_pose_and_width() {
    let mut f = active(ActionMode::Absolute);
    let s = f.state().unwrap();
    let target = Translation3::new(0.05, -0.03, -0.04)
        * s.ee_pose
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2);
    let action = pose_action(&target, 0.05);
    let c = f.action_to_command(&action, &s).unwrap();
    assert_eq!(c.gripper, Some(GripperCommand::Width(0.05f32 as f64)));
    f.command(&c).unwrap();
    let after = f.state().unwrap();
    let dp = (after.ee_pose.translation.vector - target.translation.vector).norm();
    assert!(dp < 1e-3, "{dp}");
    assert!(after.ee_pose.rotation.angle_to(&target.rotation) < 1e-2);
    assert!((after.gripper_width.unwrap() - 0.05).abs() < 1e-6);
    // The kinematic backend reports the velocity of the tick.
    let v = &after.joint_velocities;
    let expected: Vec<f64> = after
        .joint_positions
        .iter()
        .zip(&s.joint_positions)
        .map(|(a, b)| (a - b) / 0.1)
        .collect();
    assert!(v.iter().zip(&expected).all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn delta_action_moves_relative_to_the_tcp() {
    let mut f = active(ActionMode::Delta);
    assert_eq!(f.info().action_dim, 7);
    let s = f.state().unwrap();
    let c = f
        .action_to_command(&[1.0, 0.0, -0.5, 0.0, 0.0, 1.0, 1.0], &s)
        .unwrap();
    assert_eq!(c.gripper, Some(GripperCommand::Effort(1.0)));
    f.command(&c).unwrap();
    let after = f.state().unwrap();
    let d = after.ee_pose.translation.vector - s.ee_pose.translation.vector;
    assert!((d - Vector3::new(0.01, 0.0, -0.005)).norm() < 1e-3, "{d}");
    let turn = after.ee_pose.rotation * s.ee_pose.rotation.inverse();
    assert!((turn.angle() - 0.05).abs() < 1e-2);
    // Effort +1 closes the gripper.
    assert!(after.gripper_width.unwrap() < 1e-9);
}

#[test]
fn bad_actions_and_commands_are_errors() {
    let mut f = active(ActionMode::Absolute);
    let s = f.state().unwrap();
    let mut ok = pose_action(&s.ee_pose, 0.04);
    assert!(f.action_to_command(&ok, &s).is_ok());
    let e = f.action_to_command(&ok[..5], &s).unwrap_err().to_string();
    assert!(e.contains("5 values, expected 8"), "{e}");
    ok[2] = f32::NAN;
    assert!(
        f.action_to_command(&ok, &s)
            .unwrap_err()
            .to_string()
            .contains("action[2]")
    );
    let mut zero_q = pose_action(&s.ee_pose, 0.04);
    zero_q[3..7].copy_from_slice(&[0.0; 4]);
    assert!(
        f.action_to_command(&zero_q, &s)
            .unwrap_err()
            .to_string()
            .contains("quaternion")
    );
    let wide = pose_action(&s.ee_pose, 0.2);
    assert!(
        f.action_to_command(&wide, &s)
            .unwrap_err()
            .to_string()
            .contains("gripper width")
    );
    let mut d = active(ActionMode::Delta);
    let e = d
        .action_to_command(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside [-1, 1]"), "{e}");
    // An unreachable pose gives a hold command that keeps the target, which the guard refuses.
    let far = pose_action(&Isometry3::translation(2.0, 0.0, 0.5), 0.04);
    let c = f.action_to_command(&far, &s).unwrap();
    assert_eq!(c.joint_targets, s.joint_positions);
    let mut guard = SafetyGuard::new(f.model().clone(), SafetyConfig::default()).unwrap();
    let Verdict::Reject { reason } = guard.check(&s, &c) else {
        panic!("IK failure accepted")
    };
    assert!(
        matches!(reason, skil_safety::Rejection::IkFailed { .. }),
        "{reason:?}"
    );
    assert!(reason.to_string().starts_with("IK failed"), "{reason}");
    // Commands: NaN, wrong length, outside the limits.
    let mut nan = Command::hold(&s);
    nan.joint_targets[0] = f64::NAN;
    assert!(f.command(&nan).is_err());
    let mut short = Command::hold(&s);
    short.joint_targets.pop();
    assert!(
        f.command(&short)
            .unwrap_err()
            .to_string()
            .contains("6 joint targets")
    );
    let mut out = Command::hold(&s);
    out.joint_targets[3] = 0.5;
    let e = f.command(&out).unwrap_err().to_string();
    assert!(e.contains("panda_joint4") && e.contains("limits"), "{e}");
    let mut hand = Command::hold(&s);
    hand.hand_targets = vec![0.0];
    assert!(f.command(&hand).is_err());
    // A bad command does not move the robot or change its lifecycle.
    assert_eq!(f.state().unwrap().joint_positions, s.joint_positions);
    assert_eq!(f.lifecycle(), Lifecycle::Active);
}

#[test]
fn registry_builds_it_and_checks_params() {
    let registry = Registry::new();
    register(&registry).unwrap();
    let params: toml::Table = "mode = \"delta\"\ncontrol_period = 0.05".parse().unwrap();
    let robot = registry.create::<kind::RobotKind>(NAME, &params).unwrap();
    assert_eq!(robot.info().action_dim, 7);
    let bad = |text: &str| {
        let t: toml::Table = text.parse().unwrap();
        registry
            .create::<kind::RobotKind>(NAME, &t)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(bad("mdoe = \"delta\"").contains("`robot.params.mdoe`: unknown parameter"));
    assert!(bad("mode = \"joint\"").contains("`robot.params.mode`"));
    assert!(bad("control_period = -1").contains("`robot.params.control_period`"));
    assert!(bad("home = [0, 0]").contains("expected 7 joint values"));
    assert!(bad("home = [0, 0, 0, 0, 0, 0, 0]").contains("`robot.params.home[3]`"));
    assert!(bad("backend = \"real\"").contains("`robot.params.backend`"));
    let info = registry
        .plugins()
        .into_iter()
        .find(|p| p.name == NAME)
        .unwrap();
    assert!(info.params.iter().any(|d| d.name == "mode"));
}

#[test]
fn guard_accepts_commands_of_small_actions() {
    let mut f = active(ActionMode::Delta);
    let mut guard = SafetyGuard::new(
        f.model().clone(),
        SafetyConfig {
            max_joint_speed: Some(1.5),
            max_ee_speed: Some(0.5),
            ..SafetyConfig::default()
        },
    )
    .unwrap();
    for i in 0..20 {
        let s = f.state().unwrap();
        let a = [
            0.5,
            -0.3,
            if i % 2 == 0 { 0.4 } else { -0.4 },
            0.1,
            0.0,
            -0.2,
            -1.0,
        ];
        let c = f.action_to_command(&a, &s).unwrap();
        assert_eq!(guard.check(&s, &c), Verdict::Accept, "tick {i}");
        f.command(&c).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary actions (including NaN, huge and zero values) give a command or an error, never
    /// a panic; a command's joint targets are within the limits.
    #[test]
    fn arbitrary_actions_never_panic(a in prop::collection::vec(prop::num::f32::ANY, 0..10)) {
        let mut f = active(ActionMode::Absolute);
        let s = f.state().unwrap();
        if let Ok(c) = f.action_to_command(&a, &s) {
            let limits = f.model().arm_limits();
            prop_assert!(c.joint_targets.iter().zip(&limits).all(|(q, l)| l.contains(*q)));
            prop_assert!(f.command(&c).is_ok());
        }
    }
}
