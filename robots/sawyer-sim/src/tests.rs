//! The sawyer-sim plugin in the HAL, against its kinematic backend.

use nalgebra::Vector3;
use proptest::prelude::*;
use skil_core::plugin::{Lifecycle, Registry, kind};
use skil_core::types::Command;
use skil_hal::Hal;
use skil_safety::{CommandGuard, SafetyConfig, SafetyGuard, Verdict};

use super::*;

fn active() -> Hal {
    let mut s = Hal::new(Box::new(Sawyer::new(SawyerConfig::default()).unwrap())).unwrap();
    s.configure().unwrap();
    s.activate().unwrap();
    s
}

#[test]
fn home_is_metaworlds_hand_start_pointing_down() {
    let mut s = active();
    let st = s.state().unwrap();
    let p = st.ee_pose.translation.vector;
    assert!((p - Vector3::new(0.0, 0.6, 0.2)).norm() < 1e-6, "{p}");
    assert!(st.ee_pose.rotation.angle_to(&hand_rotation()) < 1e-5);
    assert!((st.ee_pose.rotation * Vector3::z() + Vector3::z()).norm() < 1e-5);
    assert_eq!(st.gripper_width, Some(MAX_WIDTH));
    let info = s.info();
    assert_eq!((info.state_dim, info.action_dim), (8, 4));
    assert_eq!(info.state_dim, st.vector().len());
    assert_eq!(s.lifecycle(), Lifecycle::Active);
}

#[test]
fn action_moves_the_tcp_by_a_hundredth_and_drives_the_fingers() {
    let mut s = active();
    let st = s.state().unwrap();
    let c = s.action_to_command(&[1.0, -0.5, 0.25, 1.0], &st).unwrap();
    s.command(&c).unwrap();
    let after = s.state().unwrap();
    let d = after.ee_pose.translation.vector - st.ee_pose.translation.vector;
    assert!(
        (d - Vector3::new(0.01, -0.005, 0.0025)).norm() < 1e-3,
        "{d}"
    );
    // a[3] = +1 closes as far as MetaWorld's finger ranges go: r 0.04, l −0.03 → 0.01 m.
    assert!((after.gripper_width.unwrap() - 0.01).abs() < 1e-9);
    let c = s.action_to_command(&[0.0, 0.0, 0.0, -1.0], &after).unwrap();
    s.command(&c).unwrap();
    assert!((s.state().unwrap().gripper_width.unwrap() - MAX_WIDTH).abs() < 1e-9);
}

#[test]
fn targets_are_clipped_to_the_workspace() {
    let mut s = active();
    for _ in 0..40 {
        let st = s.state().unwrap();
        let c = s.action_to_command(&[0.0, 1.0, -1.0, 0.0], &st).unwrap();
        s.command(&c).unwrap();
    }
    let p = s.state().unwrap().ee_pose.translation.vector;
    // y reaches the 0.7 bound after 10 steps; z the 0.06 floor after 14.
    assert!((p.y - 0.7).abs() < 1e-3 && (p.z - 0.06).abs() < 1e-3, "{p}");
}

#[test]
fn bad_actions_and_params_are_errors() {
    let mut s = active();
    let st = s.state().unwrap();
    let e = s.action_to_command(&[0.0; 3], &st).unwrap_err().to_string();
    assert!(e.contains("3 values, expected 4"), "{e}");
    let e = s
        .action_to_command(&[0.0, f32::NAN, 0.0, 0.0], &st)
        .unwrap_err()
        .to_string();
    assert!(e.contains("action[1]"), "{e}");
    assert!(s.action_to_command(&[1.5, 0.0, 0.0, 0.0], &st).is_err());
    let mut bad = Command::hold(&st);
    bad.joint_targets[0] = 10.0;
    assert!(
        s.command(&bad)
            .unwrap_err()
            .to_string()
            .contains("right_j0")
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
    assert!(err("action_scale = 0").contains("`robot.params.action_scale`"));
    assert!(err("workspace_min = [0, 0]").contains("`robot.params.workspace_min`"));
    assert!(err("workspace_max = [-1, 0, 0]").contains("`robot.params.workspace_max`"));
    assert!(err("scale = 1").contains("unknown parameter"));
    assert!(err("home = [9, 0, 0, 0, 0, 0, 0]").contains("`robot.params.home[0]`"));
    let ok: toml::Table = "action_scale = 0.02".parse().unwrap();
    assert_eq!(
        registry
            .create::<kind::RobotKind>(NAME, &ok)
            .unwrap()
            .info()
            .action_dim,
        4
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random episodes of MetaWorld actions: every command reaches its clipped target within
    /// 1 mm, the TCP stays in the workspace, and the guard (table, limits, speeds) accepts it.
    /// The guard ticks at 20 Hz here: MetaWorld's mocap moves the hand 1 cm per 12.5 ms, faster
    /// than the real Sawyer's joint velocity limits allow, which the guard would clamp.
    #[test]
    fn random_episodes_track_the_target(actions in prop::collection::vec(prop::array::uniform4(-1.0f32..=1.0), 12)) {
        let mut s = active();
        let mut guard = SafetyGuard::new(
            s.model().clone(),
            SafetyConfig { tick_period: 0.05, max_ee_speed: Some(1.0), ..SafetyConfig::default() },
        ).unwrap();
        for a in actions {
            let st = s.state().unwrap();
            let c = s.action_to_command(&a, &st).unwrap();
            let target = c.ee_target.unwrap();
            prop_assert_eq!(guard.check(&st, &c), Verdict::Accept);
            s.command(&c).unwrap();
            let p = s.state().unwrap().ee_pose.translation.vector;
            prop_assert!((p - target.translation.vector).norm() < 1e-3);
            for i in 0..3 {
                prop_assert!(p[i] >= WORKSPACE_MIN[i] - 1e-3 && p[i] <= WORKSPACE_MAX[i] + 1e-3);
            }
        }
    }
}
