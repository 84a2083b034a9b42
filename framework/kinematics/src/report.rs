//! Text reports of a model for `skil robot NAME [--fk q…] [--ik x y z qw qx qy qz]`, so the CLI is a
//! thin wrapper and users can check a new URDF.

use std::fmt::Write as _;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::error::KinematicsError;
use super::ik::{IkError, IkMode, IkOptions};
use super::model::RobotModel;

fn fmt_pose(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector;
    let q = p.rotation; // w, i, j, k
    let (r, pi, y) = q.euler_angles();
    format!(
        "xyz ({:+.4}, {:+.4}, {:+.4}) m  quat wxyz ({:+.4}, {:+.4}, {:+.4}, {:+.4})  rpy ({:+.4}, {:+.4}, {:+.4}) rad",
        t.x, t.y, t.z, q.w, q.i, q.j, q.k, r, pi, y
    )
}

fn fmt_limit(x: f64) -> String {
    if x.is_finite() {
        format!("{x:+.4}")
    } else {
        "∞".into()
    }
}

/// The model as text: joints with type, limits and role, links with their collision solids,
/// named frames and the TCP, and the dimensions of full configurations.
pub fn describe(model: &RobotModel) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "robot `{}` from {}", model.name(), model.source());
    let _ = writeln!(
        s,
        "base link `{}`, TCP `{}`; {} arm joints, {} gripper joints, {} hand joints",
        model.base_link(),
        model.tcp_link(),
        model.arm_dof(),
        model.gripper().map_or(0, |g| g.joints.len()),
        model.hand_joints().len()
    );
    if let Some(g) = model.gripper() {
        let _ = writeln!(s, "gripper: opening 0 – {:.4} m", g.max_width);
    }
    let _ = writeln!(s, "joints (type, limits, velocity limit, role):");
    for (j, joint) in model.joints().iter().enumerate() {
        let role = match model.config_index(j) {
            None => "fixed".to_owned(),
            Some(i) if i < model.arm_dof() => format!("arm #{}", i + 1),
            Some(_) if model.gripper().is_some_and(|g| g.joints.contains(&j)) => "gripper".into(),
            Some(_) => "hand".into(),
        };
        let limits = joint.limits.map_or(String::new(), |l| {
            format!(
                "[{}, {}], {} /s",
                fmt_limit(l.lower),
                fmt_limit(l.upper),
                fmt_limit(l.velocity)
            )
        });
        let _ = writeln!(
            s,
            "  {:<28} {:<10} {:<36} {}  ({} → {})",
            joint.name,
            joint.kind.as_str(),
            limits,
            role,
            model.links()[joint.parent].name,
            model.links()[joint.child].name
        );
    }
    let _ = writeln!(s, "links (collision solids; links without any are frames):");
    for link in model.links() {
        let shapes: Vec<String> = link
            .collisions
            .iter()
            .map(|c| format!("{:?}", c.primitive))
            .collect();
        let _ = writeln!(
            s,
            "  {:<28} mass {:.3} kg  {}",
            link.name,
            link.mass,
            if shapes.is_empty() {
                "frame".to_owned()
            } else {
                shapes.join(", ")
            }
        );
    }
    let zero = model.zero_configuration();
    if let Ok(p) = model.frame_pose(model.tcp_link(), &zero) {
        let _ = writeln!(
            s,
            "TCP at the zero configuration (clamped into limits): {}",
            fmt_pose(&p)
        );
    }
    s
}

/// The pose of every link for joint values `q`: either the arm joints only (gripper closed, hand
/// at zero clamped into limits) or a full configuration.
pub fn fk_report(model: &RobotModel, q: &[f64]) -> Result<String, KinematicsError> {
    let full = if q.len() == model.arm_dof() && q.len() != model.full_dof() {
        let zero = model.zero_configuration();
        let (_, _, hand) = model.split_configuration(&zero);
        model.full_configuration(q, Some(0.0), hand)?
    } else if q.len() == model.full_dof() {
        q.to_vec()
    } else {
        return Err(KinematicsError::WrongLength {
            what: format!(
                "--fk values (the {} arm joints, or all {} movable joints)",
                model.arm_dof(),
                model.full_dof()
            ),
            expected: model.arm_dof(),
            actual: q.len(),
        });
    };
    let poses = model.link_poses(&full)?;
    let limits = model.full_limits();
    let mut s = String::new();
    for (i, (&j, l)) in model.movable_joints().iter().zip(&limits).enumerate() {
        if !l.contains(full[i]) {
            let _ = writeln!(
                s,
                "warning: joint `{}` = {} is outside its limits [{}, {}]",
                model.joints()[j].name,
                full[i],
                fmt_limit(l.lower),
                fmt_limit(l.upper)
            );
        }
    }
    for (link, pose) in model.links().iter().zip(&poses) {
        let _ = writeln!(s, "{:<28} {}", link.name, fmt_pose(pose));
    }
    Ok(s)
}

/// A pose from `x y z qw qx qy qz` (the quaternion is normalised; it must not be zero).
pub fn pose_from_xyz_wxyz(v: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
    if v.len() != 7 {
        return Err(KinematicsError::WrongLength {
            what: "pose (x y z qw qx qy qz)".into(),
            expected: 7,
            actual: v.len(),
        });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(KinematicsError::NotFinite {
            what: format!("pose value #{}", i + 1),
        });
    }
    // Scaled by the largest component first so that huge values do not overflow the norm (which
    // would normalise to a zero, directionless quaternion).
    let scale = v[3..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let q = Quaternion::new(v[3], v[4], v[5], v[6]) / scale.max(f64::MIN_POSITIVE);
    if scale < 1e-9 {
        return Err(KinematicsError::NotFinite {
            what: "pose quaternion (it is zero, so it has no direction)".into(),
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// What [`ik_report`] found: the text to print and whether IK reached the full pose.
#[derive(Debug, Clone, PartialEq)]
pub struct IkReport {
    /// The report.
    pub text: String,
    /// Whether a solution for the full pose was found.
    pub solved: bool,
}

/// An IK solution for `target` from `seed` (the zero configuration clamped into limits when
/// `None`), or why there is none; tries the full pose and, when that does not converge, says
/// whether the position alone is reachable.
///
/// A malformed seed (wrong length, not finite) or target is an error, not a report of an
/// unreachable pose.
pub fn ik_report(
    model: &RobotModel,
    target: &Isometry3<f64>,
    seed: Option<&[f64]>,
) -> Result<IkReport, KinematicsError> {
    let zero = model.zero_configuration();
    let seed = seed.unwrap_or(&zero[..model.arm_dof()]);
    let options = IkOptions::default();
    let mut s = String::new();
    let _ = writeln!(s, "target {}", fmt_pose(target));
    let e = match model.solve_ik(target, seed, &options) {
        Ok(sol) => {
            let _ = writeln!(
                s,
                "solution after {} attempt(s), error {:.2e} m, {:.2e} rad:",
                sol.attempts, sol.position_error, sol.angle_error
            );
            for (name, q) in model.arm_joint_names().iter().zip(&sol.joints) {
                let _ = writeln!(s, "  {name:<28} {q:+.6}");
            }
            return Ok(IkReport {
                text: s,
                solved: true,
            });
        }
        Err(IkError::Input(e)) => return Err(e),
        Err(e) => e,
    };
    let _ = writeln!(s, "no solution: {e}");
    if matches!(e, IkError::OutOfReach { .. }) {
        let _ = writeln!(s, "the position alone is not reachable either");
    } else {
        let position_only = IkOptions {
            mode: IkMode::Position,
            ..options
        };
        match model.solve_ik(target, seed, &position_only) {
            Ok(sol) => {
                let _ = writeln!(
                    s,
                    "the position alone is reachable (orientation off by {:.3} rad), e.g. {:?}",
                    sol.angle_error, sol.joints
                );
            }
            Err(IkError::Input(e)) => return Err(e),
            Err(_) => {
                let _ = writeln!(s, "the position alone is not reachable either");
            }
        }
    }
    Ok(IkReport {
        text: s,
        solved: false,
    })
}
