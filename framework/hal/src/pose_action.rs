//! The absolute TCP-pose action that robots with a parallel grip share (the Franka's absolute
//! mode, the human hand): `[x, y, z, qx, qy, qz, qw, width]`, the TCP pose in the base frame
//! (metres, a quaternion normalised here) and the opening in metres — the layout of
//! `RobotState::vector`, so a policy can predict future states directly.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use skil_core::plugin::{PluginError, PluginResult};
use skil_core::types::TcpTarget;

use crate::LIMIT_SLACK;

/// Values of a pose action.
pub const POSE_ACTION_DIM: usize = 8;

/// Its layout, for error messages.
pub const POSE_ACTION_LAYOUT: &str = "[x, y, z, qx, qy, qz, qw, width]";

/// The TCP pose and opening (clamped into `[0, max_width]`) that `action` asks of `robot`;
/// errors name the robot and the offending value.
pub fn read_pose_action(
    robot: &str,
    action: &[f32],
    max_width: f64,
) -> PluginResult<(Isometry3<f64>, f64)> {
    let fail = |m: String| PluginError::failed(robot, m);
    if action.len() != POSE_ACTION_DIM {
        return Err(fail(format!(
            "action has {} values, expected {POSE_ACTION_DIM} ({POSE_ACTION_LAYOUT})",
            action.len()
        )));
    }
    if let Some((i, a)) = action.iter().enumerate().find(|(_, a)| !a.is_finite()) {
        return Err(fail(format!("action[{i}] is {a}")));
    }
    let a: Vec<f64> = action.iter().map(|x| f64::from(*x)).collect();
    let q = Quaternion::new(a[6], a[3], a[4], a[5]);
    if q.norm() < 1e-6 {
        return Err(fail("action quaternion (action[3..7]) is zero".into()));
    }
    if a[7] < -LIMIT_SLACK || a[7] > max_width + LIMIT_SLACK {
        return Err(fail(format!(
            "action[7] = gripper width {} m is outside [0, {max_width}]",
            a[7]
        )));
    }
    let pose = Isometry3::from_parts(
        Translation3::new(a[0], a[1], a[2]),
        UnitQuaternion::from_quaternion(q),
    );
    Ok((pose, a[7].clamp(0.0, max_width)))
}

/// The pose action towards `target`: its pose and the opening `(1 − grip) × max_width`.
pub fn pose_action(target: &TcpTarget, max_width: f64) -> Vec<f32> {
    let grip = target.grip.clamp(0.0, 1.0);
    let p = target.pose.translation.vector;
    let q = target.pose.rotation.coords; // [i, j, k, w]
    [
        p.x,
        p.y,
        p.z,
        q[0],
        q[1],
        q[2],
        q[3],
        (1.0 - grip) * max_width,
    ]
    .iter()
    .map(|x| *x as f32)
    .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;

    #[test]
    fn a_pose_action_reads_back_as_its_target() {
        let target = TcpTarget {
            pose: Isometry3::new(Vector3::new(0.4, -0.1, 0.2), Vector3::new(0.3, -2.0, 0.5)),
            grip: 0.25,
        };
        let action = pose_action(&target, 0.08);
        assert_eq!(action.len(), POSE_ACTION_DIM);
        let (pose, width) = read_pose_action("arm", &action, 0.08).unwrap();
        assert!((pose.translation.vector - target.pose.translation.vector).norm() < 1e-6);
        assert!(pose.rotation.angle_to(&target.pose.rotation) < 1e-6);
        assert!((width - 0.06).abs() < 1e-7);
        let err = |a: &[f32]| read_pose_action("arm", a, 0.08).unwrap_err().to_string();
        assert!(err(&action[..5]).contains("5 values, expected 8"));
        let mut bad = action.clone();
        bad[1] = f32::INFINITY;
        assert!(err(&bad).contains("action[1] is inf"));
        let mut bad = action.clone();
        bad[3..7].fill(0.0);
        assert!(err(&bad).contains("quaternion"));
        let mut bad = action;
        bad[7] = 0.1;
        assert!(err(&bad).contains("gripper width 0.1"));
    }
}
