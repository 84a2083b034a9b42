//! The allegro-sim plugin in the HAL, against its kinematic backend.

use nalgebra::Vector3;
use proptest::prelude::*;
use skil_core::plugin::{Registry, kind};
use skil_core::types::Command;
use skil_hal::Hal;
use skil_safety::{CommandGuard, SafetyConfig, SafetyGuard, Verdict};

use super::*;

fn active() -> Hal {
    let mut a = Hal::new(Box::new(Allegro::new(AllegroConfig::default()).unwrap())).unwrap();
    a.configure().unwrap();
    a.activate().unwrap();
    a
}

fn action(palm: [f32; 6], hand: f32) -> Vec<f32> {
    let mut a = palm.to_vec();
    a.extend([hand; 16]);
    a
}

#[test]
fn home_puts_the_palm_above_the_table_pointing_down() {
    let mut a = active();
    let s = a.state().unwrap();
    let p = s.ee_pose.translation.vector;
    assert!((p - Vector3::new(0.4, 0.0, 0.45)).norm() < 1e-6, "{p}");
    assert!((s.ee_pose.rotation * Vector3::z() + Vector3::z()).norm() < 1e-6);
    assert_eq!(s.hand_joints.len(), 16);
    assert_eq!(s.gripper_width, None);
    let info = a.info();
    assert_eq!((info.state_dim, info.action_dim), (23, 22));
    assert_eq!(info.state_dim, s.vector().len());
    assert_eq!(a.joint_names().len(), 6);
}

#[test]
fn palm_velocities_move_the_palm_through_the_jacobian() {
    let mut a = active();
    let s = a.state().unwrap();
    let c = a
        .action_to_command(&action([1.0, 0.0, -0.5, 0.0, 0.0, 0.0], 0.0), &s)
        .unwrap();
    a.command(&c).unwrap();
    let after = a.state().unwrap();
    // 0.2 m/s for 0.1 s along x, 0.1 m/s down: first order, so within a millimetre.
    let d = after.ee_pose.translation.vector - s.ee_pose.translation.vector;
    assert!((d - Vector3::new(0.02, 0.0, -0.01)).norm() < 1e-3, "{d}");
    assert!(after.ee_pose.rotation.angle_to(&s.ee_pose.rotation) < 1e-3);
    // Angular: 0.6 rad/s about z for 0.1 s.
    let c = a
        .action_to_command(&action([0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0), &after)
        .unwrap();
    a.command(&c).unwrap();
    let turned = a.state().unwrap();
    let r = turned.ee_pose.rotation * after.ee_pose.rotation.inverse();
    let axis_angle = r.scaled_axis();
    assert!(
        (axis_angle - Vector3::new(0.0, 0.0, 0.06)).norm() < 2e-3,
        "{axis_angle}"
    );
    let moved = (turned.ee_pose.translation.vector - after.ee_pose.translation.vector).norm();
    assert!(moved < 1e-3, "{moved}");
}

#[test]
fn hand_actions_span_the_joint_limits() {
    let mut a = active();
    let s = a.state().unwrap();
    let limits = a.model().hand_limits();
    let c = a.action_to_command(&action([0.0; 6], -1.0), &s).unwrap();
    assert!(
        c.hand_targets
            .iter()
            .zip(&limits)
            .all(|(q, l)| (q - l.lower).abs() < 1e-12)
    );
    let c = a.action_to_command(&action([0.0; 6], 1.0), &s).unwrap();
    assert!(
        c.hand_targets
            .iter()
            .zip(&limits)
            .all(|(q, l)| (q - l.upper).abs() < 1e-12)
    );
    let c = a.action_to_command(&action([0.0; 6], 0.0), &s).unwrap();
    a.command(&c).unwrap();
    let mid: Vec<f64> = limits.iter().map(|l| 0.5 * (l.lower + l.upper)).collect();
    let after = a.state().unwrap();
    assert!(
        after
            .hand_joints
            .iter()
            .zip(&mid)
            .all(|(q, m)| (q - m).abs() < 1e-6)
    );
}

#[test]
fn bad_actions_commands_and_params_are_errors() {
    let mut a = active();
    let s = a.state().unwrap();
    let e = a.action_to_command(&[0.0; 21], &s).unwrap_err().to_string();
    assert!(e.contains("21 values, expected 22"), "{e}");
    let mut nan = action([0.0; 6], 0.0);
    nan[10] = f32::NAN;
    assert!(
        a.action_to_command(&nan, &s)
            .unwrap_err()
            .to_string()
            .contains("action[10]")
    );
    let mut big = action([0.0; 6], 0.0);
    big[0] = -1.5;
    assert!(a.action_to_command(&big, &s).is_err());
    let mut hand = Command::hold(&s);
    hand.hand_targets = vec![0.0; 15];
    assert!(
        a.command(&hand)
            .unwrap_err()
            .to_string()
            .contains("15 hand targets")
    );
    let mut out = Command::hold(&s);
    out.hand_targets[12] = 3.0;
    assert!(
        a.command(&out)
            .unwrap_err()
            .to_string()
            .contains("joint_12")
    );
    let mut grip = Command::hold(&s);
    grip.gripper = Some(skil_core::types::GripperCommand::Width(0.01));
    assert!(
        a.command(&grip)
            .unwrap_err()
            .to_string()
            .contains("no gripper")
    );
    let registry = Registry::new();
    register(&registry).unwrap();
    let err = |text: &str| {
        let t: toml::Table = text.parse().unwrap();
        registry
            .create::<kind::RobotKind>(NAME, &t)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(err("max_palm_speed = -0.1").contains("`robot.params.max_palm_speed`"));
    assert!(err("home = [0, 0, 0]").contains("expected 6 joint values"));
    assert!(err("fingers = 4").contains("unknown parameter"));
    let ok: toml::Table = "max_palm_speed = 0.1".parse().unwrap();
    assert_eq!(
        registry
            .create::<kind::RobotKind>(NAME, &ok)
            .unwrap()
            .info()
            .action_dim,
        22
    );
}

#[test]
fn guard_accepts_small_palm_motions() {
    let mut a = active();
    let mut guard = SafetyGuard::new(a.model().clone(), SafetyConfig::default()).unwrap();
    // Hand actions that hold the home hand (fingers straight): the thumb runs alongside the
    // palm, so other hand poses may legitimately come within the margin of it.
    let hand: Vec<f32> = a
        .model()
        .hand_limits()
        .iter()
        .map(|l| (2.0 * (l.clamp(0.0) - l.lower) / (l.upper - l.lower) - 1.0) as f32)
        .collect();
    for i in 0..10 {
        let s = a.state().unwrap();
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let mut act = vec![0.3 * sign, 0.2, -0.1, 0.0, 0.1, 0.2];
        act.extend(&hand);
        let c = a.action_to_command(&act, &s).unwrap();
        assert_eq!(guard.check(&s, &c), Verdict::Accept, "tick {i}");
        a.command(&c).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any action in [-1, 1]^22 gives a command within the joint limits that the HAL executes.
    #[test]
    fn in_range_actions_give_valid_commands(a in prop::collection::vec(-1.0f32..=1.0, 22)) {
        let mut r = active();
        let s = r.state().unwrap();
        let c = r.action_to_command(&a, &s).unwrap();
        let m = r.model();
        prop_assert!(c.joint_targets.iter().zip(m.arm_limits()).all(|(q, l)| l.contains(*q)));
        prop_assert!(c.hand_targets.iter().zip(m.hand_limits()).all(|(q, l)| l.contains(*q)));
        prop_assert!(r.command(&c).is_ok());
    }

    /// Arbitrary (also NaN, infinite, wrong-length) actions never panic.
    #[test]
    fn arbitrary_actions_never_panic(a in prop::collection::vec(prop::num::f32::ANY, 0..30)) {
        let mut r = active();
        let s = r.state().unwrap();
        let _ = r.action_to_command(&a, &s);
    }
}
